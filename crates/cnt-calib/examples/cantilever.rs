//! A (10,10) cantilever of 21 segments (20 bonds) from the parameter file,
//! clamped at its first segment and loaded across at its last, relaxed to
//! static equilibrium: the tip deflection against Euler–Bernoulli bending
//! plus shear, δ = F L³/(3 E I) + F L/(G A), with the file's E, G and
//! section (checked to 0.2 %; the chain of rigid segments differs from the
//! continuous beam by 1/(4n²) = 0.06 % at n = 20).
use cnt_calib::model::{bond_chain, straight_tube};
use cnt_calib::ModelParams;
use dem_contacts::ModeSlots;
use dem_core::units::GPA_IN_EV_PER_A3;
use dem_core::{statics, BondList, Dof, Elements, Simulation, StepParams, Vec3};

const SEGMENTS: usize = 21;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let p = ModelParams::paper_defaults();
    let mut el = Elements::new();
    straight_tube(&p, Vec3::zeros(), Vec3::x(), SEGMENTS, 0).into_iter().for_each(|e| _ = el.push(e));
    el.trans_dof[0] = [Dof::Fixed; 3];
    el.rot_dof[0] = [Dof::Fixed; 3];
    // No pair law: the list cutoff only needs to be positive. Heavier
    // damping than a dynamic run's settles the beam sooner.
    let steps = StepParams { local_damping: 0.7, ..StepParams::new(p.time_step_fs(), 1.0) };
    let mut sim = Simulation::new(el, steps);
    let mut bonds = BondList::new("tube", p.parallel_bond_law(ModeSlots::all(sim.add_energy_category("bond"))));
    bond_chain(&mut bonds, &sim.elements, &(0..SEGMENTS).collect::<Vec<_>>());
    sim.add_bond_set(bonds);

    let force = 2e-3; // eV/Å (0.32 nN): a deflection well inside the linear regime
    sim.elements.applied_force[SEGMENTS - 1] = Vec3::new(0.0, force, 0.0);
    let taken = statics::relax(&mut sim, 1e-8, p.segment.length_a, 2_000_000)?;

    let l = (SEGMENTS - 1) as f64 * p.segment.length_a;
    let (e, g) = (p.moduli.young_gpa * GPA_IN_EV_PER_A3, p.moduli.shear_gpa * GPA_IN_EV_PER_A3);
    let s = &p.parallel_bond.section;
    let (bending, shear) = (force * l.powi(3) / (3.0 * e * s.inertia_a4), force * l / (g * s.area_a2));
    let got = sim.elements.pos[SEGMENTS - 1].y;
    let rel = (got - bending - shear) / (bending + shear);
    println!("span {l:.2} Å, tip load {force} eV/Å: deflection {got:.5} Å after {taken} steps");
    println!("beam theory {:.5} Å (bending {bending:.5}, shear {shear:.5}): {:+.3} %", bending + shear, 100.0 * rel);
    assert!(rel.abs() < 2e-3, "deflection off beam theory by {:.3} %", 100.0 * rel);
    Ok(())
}
