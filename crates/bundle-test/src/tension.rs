//! Uniaxial tension along x: the left grip moves along −x, the right
//! along +x; strain from their separation, stress from the mean of the
//! two grips' reactions over the specimen's section.

use dem_core::units::ev_per_a3_to_gpa;
use dem_core::{Dof, Simulation};

use crate::loading::{mean_x, reaction_x, Loading, Measure};
use crate::specimen::Specimen;

/// Tension, the first loading mode.
pub struct Tension;

impl Loading for Tension {
    fn drive(&self, sim: &mut Simulation, grips: [&[usize]; 2], speed_a_per_fs: f64) {
        for (side, ids) in [(-1.0, grips[0]), (1.0, grips[1])] {
            // A decomposed run sets the grips it stores.
            let stored: Vec<usize> = ids.iter().filter_map(|&g| sim.local_index(g)).collect();
            for l in stored {
                sim.elements.trans_dof[l][0] = Dof::Driven(side * speed_a_per_fs);
            }
        }
    }

    fn grip_coordinates_a(&self, sim: &Simulation, grips: [&[usize]; 2]) -> [f64; 2] {
        [mean_x(sim, grips[0]), mean_x(sim, grips[1])]
    }

    fn measure(&self, sim: &Simulation, specimen: &dyn Specimen, start_a: [f64; 2], length_a: f64) -> Measure {
        let [left, right] = specimen.grips();
        let u = (mean_x(sim, right) - start_a[1]) + (start_a[0] - mean_x(sim, left));
        let (fl, fr) = (-reaction_x(sim, left), reaction_x(sim, right));
        Measure {
            strain_percent: 100.0 * u / length_a,
            stress_gpa: ev_per_a3_to_gpa(0.5 * (fr + fl) / specimen.section_area_a2()),
            force_left_ev_per_a: fl,
            force_right_ev_per_a: fr,
        }
    }
}
