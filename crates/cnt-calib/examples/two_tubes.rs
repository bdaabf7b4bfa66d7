//! Two (10,10) tubes of 12 segments under the published vdW set, from the
//! parameter file alone: side by side they settle at the distance of two
//! infinite tubes under that set (to 1 %); crossed at 30°, the law turns them
//! to the same distance and energy, 2.2° apart (the set's registry dependence).
use cnt_calib::model::{bond_chain, straight_tube};
use cnt_calib::report::tube_tube_equilibrium;
use cnt_calib::{ModelParams, VdwSet};
use dem_contacts::{different_groups, ModeSlots};
use dem_core::{statics, BondList, Elements, Simulation, Vec3};

const N: usize = 12;

/// Tube 0 along x at z = 0, tube 1 turned by `angle_deg` about z at z = `d`.
fn pair(p: &ModelParams, angle_deg: f64, d: f64) -> Result<Simulation, Box<dyn std::error::Error>> {
    let (a, b) = (Vec3::x(), Vec3::new(angle_deg.to_radians().cos(), angle_deg.to_radians().sin(), 0.0));
    let half = (N - 1) as f64 / 2.0 * p.segment.length_a;
    let mut el = Elements::new();
    let tubes =
        straight_tube(p, -a * half, a, N, 0).into_iter().chain(straight_tube(p, Vec3::z() * d - b * half, b, N, 1));
    tubes.for_each(|e| _ = el.push(e));
    let law = p.vdw_law(VdwSet::Paper)?;
    let mut sim = Simulation::new(el, p.step_params(&law));
    let vdw = sim.add_energy_category("vdw");
    sim.set_pair_law(Box::new(p.pair_law(VdwSet::Paper, vdw, different_groups)?))?;
    let mut bonds = BondList::new("tubes", p.parallel_bond_law(ModeSlots::all(sim.add_energy_category("bonds"))));
    for ids in [(0..N).collect::<Vec<_>>(), (N..2 * N).collect()] {
        bond_chain(&mut bonds, &sim.elements, &ids);
    }
    sim.add_bond_set(bonds);
    Ok(sim)
}

/// Mean z of tube 1 less that of tube 0 at the middle segments (Å), the
/// vdW energy (eV) and the angle between the tubes' end-to-end lines (°).
fn gap(sim: &Simulation) -> (f64, f64, f64) {
    let pos = &sim.elements.pos;
    let d = 0.5 * (pos[N + N / 2].z + pos[N + N / 2 - 1].z - pos[N / 2].z - pos[N / 2 - 1].z);
    let (a, b) = ((pos[N - 1] - pos[0]).normalize(), (pos[2 * N - 1] - pos[N]).normalize());
    (d, sim.ledger.potential_of("vdw"), a.dot(&b).clamp(-1.0, 1.0).acos().to_degrees())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let p = ModelParams::paper_defaults();
    let want = tube_tube_equilibrium(&p.vdw_paper, p.segment.length_a, p.segment.radius_a).d_eq_a;
    println!("two infinite tubes under this set: {want:.4} Å");
    let mut results = Vec::new();
    for angle in [0.0, 30.0] {
        let mut sim = pair(&p, angle, 18.0)?;
        let steps = statics::relax(&mut sim, 1e-5, p.segment.length_a, 400_000)?;
        let (d, e, turned) = gap(&sim);
        println!("{angle:>4}°: centre distance {d:.4} Å, vdW energy {e:.3} eV, {turned:.3}° apart, {steps} steps");
        results.push((d, e, turned));
    }
    let (parallel, crossed) = (results[0], results[1]);
    assert!((parallel.0 - want).abs() < 0.01 * want, "parallel {:.4} Å against {want:.4} Å", parallel.0);
    let same = (crossed.0 - parallel.0).abs() < 1e-3 * want && (crossed.1 - parallel.1).abs() < 1e-3 * -parallel.1;
    assert!(crossed.2 < 5.0 && same, "crossed {crossed:?} against parallel {parallel:?}");
    Ok(())
}
