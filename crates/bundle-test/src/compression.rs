//! Uniaxial compression along x: tension with the grips driven towards
//! each other, and strain and stress counted positive in compression.

use dem_core::Simulation;

use crate::loading::{Loading, Measure};
use crate::specimen::Specimen;
use crate::tension::Tension;

/// Compression, the grips approaching at v each.
pub struct Compression;

impl Loading for Compression {
    fn drive(&self, sim: &mut Simulation, grips: [&[usize]; 2], speed_a_per_fs: f64) {
        Tension.drive(sim, grips, -speed_a_per_fs);
    }

    fn grip_coordinates_a(&self, sim: &Simulation, grips: [&[usize]; 2]) -> [f64; 2] {
        Tension.grip_coordinates_a(sim, grips)
    }

    fn measure(&self, sim: &Simulation, specimen: &dyn Specimen, start_a: [f64; 2], length_a: f64) -> Measure {
        let t = Tension.measure(sim, specimen, start_a, length_a);
        Measure {
            strain_percent: -t.strain_percent,
            stress_gpa: -t.stress_gpa,
            force_left_ev_per_a: -t.force_left_ev_per_a,
            force_right_ev_per_a: -t.force_right_ev_per_a,
        }
    }
}
