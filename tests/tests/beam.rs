//! A 50-segment (67.8 nm) (10,10) tube clamped at segment 0, relaxed to
//! static equilibrium by dem-core with local damping, against beam theory.
//! The load acts on segment 49, so the loaded span is L = 49 T = 664.4 Å.

use dem_contacts::{EvmBondLaw, ModeSlots, ParallelBondLaw};
use dem_contacts::{EvmParams, EvmState, ParallelBondParams, ParallelBondState};
use dem_core::units::{AMU, CARBON_MASS_AMU, GPA_IN_EV_PER_A3};
use dem_core::{BondList, Dof, ElementInit, Elements, Quat, Simulation, StepParams, Vec3};

const T: f64 = 13.56;
const N: usize = 50;

#[derive(Clone, Copy)]
enum Model {
    Parallel,
    Evm,
}

fn chain(model: Model) -> Simulation {
    let m = 220.0 * CARBON_MASS_AMU * AMU;
    let (r1, r2) = (6.78 + 1.675, 6.78 - 1.675);
    let ia = m * (r1 * r1 + r2 * r2) / 2.0;
    let it = m * ((r1 * r1 + r2 * r2) / 4.0 + T * T / 12.0);
    let mut el = Elements::new();
    for k in 0..N {
        el.push(ElementInit {
            pos: Vec3::new(k as f64 * T, 0.0, 0.0),
            orient: Quat::identity(),
            mass: m,
            inertia: Vec3::new(ia, it, it),
            group: 0,
        });
    }
    el.trans_dof[0] = [Dof::Fixed; 3];
    el.rot_dof[0] = [Dof::Fixed; 3];
    let mut sim = Simulation::new(el, StepParams { local_damping: 0.7, ..StepParams::new(20.0, 10.0) });
    let slot = sim.add_energy_category("bond");
    let s = |sim: &Simulation, k: usize| sim.elements.state(k);
    match model {
        Model::Parallel => {
            let mut b = BondList::new(
                "pb",
                ParallelBondLaw { params: ParallelBondParams::default(), slots: ModeSlots::all(slot) },
            );
            for k in 0..N - 1 {
                b.push(k, k + 1, ParallelBondState::new(&s(&sim, k), &s(&sim, k + 1)));
            }
            sim.add_bond_set(b);
        }
        Model::Evm => {
            let mut b = BondList::new("evm", EvmBondLaw { params: EvmParams::default(), slots: ModeSlots::all(slot) });
            for k in 0..N - 1 {
                b.push(k, k + 1, EvmState::new(&s(&sim, k), &s(&sim, k + 1)));
            }
            sim.add_bond_set(b);
        }
    }
    sim
}

/// Relaxes until the largest out-of-balance force and torque fall below
/// `tol` of the load; returns the steps taken.
fn relax(sim: &mut Simulation, load: f64, tol: f64) -> u64 {
    dem_core::statics::relax(sim, tol * load, T, 400_000).expect("static equilibrium")
}

const E: f64 = 1029.0 * GPA_IN_EV_PER_A3;
const G: f64 = 459.0 * GPA_IN_EV_PER_A3;
const A: f64 = 142.7;
const I: f64 = 3480.0;
const J: f64 = 6960.0;

fn span() -> f64 {
    (N - 1) as f64 * T
}

#[test]
fn axial_tip_force_extension() {
    for model in [Model::Parallel, Model::Evm] {
        let mut sim = chain(model);
        let f = 0.1;
        sim.elements.applied_force[N - 1] = Vec3::new(f, 0.0, 0.0);
        let steps = relax(&mut sim, f, 1e-6);
        let got = sim.elements.pos[N - 1].x - span();
        let want = f * span() / (E * A);
        let rel = (got - want).abs() / want;
        println!("axial: extension {got:.6e} Å vs FL/EA {want:.6e} Å (rel {rel:.1e}, {steps} steps)");
        // Geometric nonlinearity at strain 1e-4 stays below 1e-3.
        assert!(rel < 1e-4);
    }
}

#[test]
fn transverse_tip_force_deflection() {
    for model in [Model::Parallel, Model::Evm] {
        let mut sim = chain(model);
        let p = 2e-4; // deflection ≈ 1 Å over 664 Å: linear regime
        sim.elements.applied_force[N - 1] = Vec3::new(0.0, p, 0.0);
        let steps = relax(&mut sim, p, 1e-6);
        let got = sim.elements.pos[N - 1].y;
        let l = span();
        let eb = p * l.powi(3) / (3.0 * E * I);
        // Parallel bond: rigid segments with joint springs EI/T and shear springs GA/T
        // (Timoshenko-like chain; discrete sum Σ(k+½)² = 39212.25 vs 49³/3 = 39216.3).
        // EVM: Euler–Bernoulli beam elements, exact for a tip load.
        let want = match model {
            Model::Parallel => p * T.powi(3) / (E * I) * 39212.25 + p * l / (G * A),
            Model::Evm => eb,
        };
        let rel = (got - want).abs() / want;
        let name = match model {
            Model::Parallel => "parallel bond vs Timoshenko chain",
            Model::Evm => "EVM vs Euler-Bernoulli",
        };
        println!(
            "bending ({name}): tip {got:.6} Å, expected {want:.6} Å (rel {rel:.1e}); EB PL³/3EI = {eb:.6} Å; {steps} steps"
        );
        assert!(rel < 1e-4, "{name}: {rel}");
    }
}

#[test]
fn tip_torque_twist() {
    for model in [Model::Parallel, Model::Evm] {
        let mut sim = chain(model);
        let t = 0.02;
        sim.elements.applied_torque[N - 1] = Vec3::new(t, 0.0, 0.0);
        let steps = relax(&mut sim, t / T, 1e-6);
        let got = sim.elements.orient[N - 1].scaled_axis().x;
        let want = t * span() / (G * J);
        let rel = (got - want).abs() / want;
        println!("twist: {got:.6e} rad vs TL/GJ {want:.6e} rad (rel {rel:.1e}, {steps} steps)");
        assert!(rel < 1e-4);
    }
}
