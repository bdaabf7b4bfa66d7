//! Step-loop physics: Verlet accuracy, damping and work bookkeeping,
//! determinism across thread counts, checkpoints.

mod common;

use common::{random_elements, Aligning, Spring};
use dem_core::{BondList, Dof, ElementInit, Elements, Quat, RotationScheme, Simulation, StepParams, Vec3};

fn oscillator(dt: f64) -> Simulation {
    let mut el = Elements::new();
    for x in [0.0, 2.0] {
        el.push(ElementInit {
            pos: Vec3::new(x, 0.0, 0.0),
            orient: Quat::identity(),
            mass: 1.0,
            inertia: Vec3::repeat(1.0),
            group: 0,
        });
    }
    el.trans_dof[0] = [Dof::Fixed; 3];
    el.vel[1] = Vec3::new(0.1, 0.0, 0.0);
    let mut sim = Simulation::new(el, StepParams::new(dt, 10.0));
    let slot = sim.add_energy_category("spring");
    let mut bonds = BondList::new("spring", Spring { k: 1.0, slot });
    bonds.push(0, 1, 2.0);
    sim.add_bond_set(bonds);
    sim
}

/// Velocity Verlet on a harmonic oscillator: energy error bounded and ∝ dt².
#[test]
fn harmonic_oscillator_energy_error_scales_as_dt2() {
    let mut errs = Vec::new();
    for dt in [0.2, 0.1, 0.05] {
        let mut sim = oscillator(dt);
        sim.refresh();
        let e0 = sim.ledger.mechanical();
        let mut max_err: f64 = 0.0;
        let n = (200.0 / dt) as u64; // ≈ 32 periods
        for _ in 0..n {
            sim.step().unwrap();
            max_err = max_err.max((sim.ledger.mechanical() - e0).abs() / e0);
        }
        errs.push(max_err);
    }
    let p = (errs[0] / errs[1]).log2();
    let q = (errs[1] / errs[2]).log2();
    println!("max relative energy error {errs:?}; orders {p:.3} {q:.3}");
    assert!((p - 2.0).abs() < 0.1 && (q - 2.0).abs() < 0.1);
    assert!(errs[0] < 0.011);
}

/// Local damping: the energy it removes is exactly the ledger's local dissipation.
#[test]
fn local_damping_dissipation_is_booked() {
    let mut sim = oscillator(0.1);
    sim.set_params(dem_core::StepParams { local_damping: 0.3, ..sim.params().clone() }).unwrap();
    sim.refresh();
    let e0 = sim.ledger.mechanical();
    sim.run(3000).unwrap();
    let lost = e0 - sim.ledger.mechanical();
    let booked = sim.ledger.dissipated_local;
    println!("energy lost {lost:.6e}, booked {booked:.6e}, balance error {:.3e}", sim.ledger.balance_error());
    assert!(lost > 0.9 * e0, "damping removed only {lost} of {e0}");
    assert!((lost - booked).abs() < 1e-3 * e0);
}

/// Local damping is a force, −α|F|sign(v), so the energy it removes per
/// unit time does not depend on Δt to first order: an oscillator (ω = 1
/// rad/fs) with α = 0.2 loses energy at the same rate, ln(E/E₀) per fs over
/// 30 fs (about five periods), within 1 % for ωΔt ≤ 0.3 and 15 % at 0.6
/// and 0.8 (measured 0.2 %, 9.5 % and 11 %; the bundle's stiffest bond mode
/// has ωΔt = 0.39 at its 12.5 fs step). A damping acting per step would
/// differ eightfold.
#[test]
fn local_damping_per_unit_time_is_independent_of_dt() {
    let dts = [0.8, 0.6, 0.3, 0.15, 0.075];
    let rates: Vec<f64> = dts
        .iter()
        .map(|&dt| {
            let mut sim = oscillator(dt);
            sim.set_params(dem_core::StepParams { local_damping: 0.2, ..sim.params().clone() }).unwrap();
            sim.refresh();
            let e0 = sim.ledger.mechanical();
            let n = (30.0 / dt).round() as u64;
            sim.run(n).unwrap();
            (sim.ledger.mechanical() / e0).ln() / (n as f64 * dt)
        })
        .collect();
    println!("decay rate of ln E (1/fs) at ωΔt = {dts:?}: {rates:?}");
    let reference = rates[4];
    assert!(reference < -0.05, "damping too weak to measure: {reference}");
    for (dt, r) in dts.iter().zip(&rates) {
        let tol = if *dt <= 0.3 { 0.01 } else { 0.15 };
        assert!((r / reference - 1.0).abs() < tol, "ωΔt = {dt}: rate {r} against {reference}");
    }
}

/// A driven DOF: the ledger's external work equals Σ F_reaction · v · dt and
/// the energy that ended up in the spring and in motion.
#[test]
fn driven_dof_external_work() {
    let mut sim = oscillator(0.1);
    let v = 0.01;
    sim.elements.vel[1] = Vec3::new(v, 0.0, 0.0);
    sim.elements.trans_dof[1] = [Dof::Driven(v), Dof::Fixed, Dof::Fixed];
    sim.refresh();
    let e0 = sim.ledger.mechanical();
    let mut work = 0.0;
    for _ in 0..2000 {
        sim.step().unwrap();
        work += sim.elements.reaction_force[1].x * v * sim.params().dt_fs;
    }
    let stored = sim.ledger.mechanical() - e0;
    // Spring stretched by 2.0 Å: stored 2.0 eV.
    println!("ledger work {:.9}, F·v·dt {work:.9}, stored {stored:.9}", sim.ledger.external_work);
    assert!((sim.ledger.external_work - work).abs() < 1e-9);
    assert!((sim.ledger.external_work - stored).abs() < 1e-3 * stored);
    assert!((stored - 2.0).abs() < 1e-2);
}

fn many_body(n: usize, rotation: RotationScheme, c_visc: f64, alpha: f64) -> Simulation {
    let el = random_elements(n, 2.7, 5);
    let mut sim = Simulation::new(
        el,
        StepParams { dt_fs: 0.025, local_damping: alpha, cutoff_a: 5.0, skin_a: 0.6, rotation, chunk: 64 },
    );
    let slot = sim.add_energy_category("aligning");
    sim.set_pair_law(Box::new(Aligning { eps: 0.5, kappa: 0.3, rc: 5.0, c_visc, slot })).unwrap();
    sim
}

/// A pair law reaching beyond the list's cutoff is refused, when it is set
/// and when the cutoff is shortened later, naming both lengths.
#[test]
fn a_list_cutoff_short_of_the_pair_law_is_refused() {
    let mut sim = Simulation::new(random_elements(8, 2.7, 5), StepParams::new(0.025, 4.0));
    let law = Aligning { eps: 0.5, kappa: 0.3, rc: 5.0, c_visc: 0.0, slot: 0 };
    let e = sim.set_pair_law(Box::new(law)).unwrap_err().to_string();
    assert!(e.contains("4 Å") && e.contains("5 Å"), "{e}");
    let mut sim = many_body(8, RotationScheme::SplitRk4, 0.0, 0.0);
    let e = sim.set_params(StepParams { cutoff_a: 4.9, ..sim.params().clone() }).unwrap_err().to_string();
    assert!(e.contains("4.9 Å") && e.contains("5 Å"), "{e}");
    assert_eq!(sim.params().cutoff_a, 5.0);
}

/// Undamped many-body system with torques: energy conserved, and the
/// split scheme beats the held-torque scheme.
#[test]
fn nve_energy_conservation_and_scheme_comparison() {
    let mut drift = Vec::new();
    for scheme in [RotationScheme::SplitRk4, RotationScheme::HeldTorqueRk4] {
        let mut sim = many_body(300, scheme, 0.0, 0.0);
        sim.refresh();
        let e0 = sim.ledger.mechanical();
        let scale = sim.ledger.potential_total().abs();
        let mut max_err: f64 = 0.0;
        for _ in 0..4000 {
            sim.step().unwrap();
            max_err = max_err.max((sim.ledger.mechanical() - e0).abs() / scale);
        }
        drift.push(max_err);
    }
    println!("max |ΔE|/|U| split {:.3e}, held-torque {:.3e}", drift[0], drift[1]);
    // Observed 2.6e-4 (split) and 0.45 (held torque) at dt = 0.025.
    assert!(drift[0] < 5e-4, "split scheme energy error {}", drift[0]);
    assert!(drift[0] < drift[1]);
}

/// With viscous pairs and local damping the ledger still balances.
#[test]
fn energy_balance_with_damping() {
    let mut sim = many_body(300, RotationScheme::SplitRk4, 0.05, 0.1);
    sim.run(4000).unwrap();
    let l = &sim.ledger;
    println!(
        "Q_local {:.4e}, Q_visc {:.4e}, balance error {:.3e}, rel {:.3e}",
        l.dissipated_local,
        l.dissipated_interactions,
        l.balance_error(),
        l.relative_balance_error()
    );
    assert!(l.dissipated_local > 0.0 && l.dissipated_interactions > 0.0);
    // The balance closes to the Verlet energy fluctuation (observed 2.5e-4).
    assert!(l.relative_balance_error() < 1e-3);
}

/// Conservative pair forces and torques conserve total linear and angular
/// momentum. (Viscous damping on centre velocities, as the model defines
/// it, conserves p but not L: its force is not central.)
#[test]
fn momentum_conservation() {
    let mut sim = many_body(200, RotationScheme::SplitRk4, 0.0, 0.0);
    let mom = |s: &Simulation| -> (Vec3, Vec3) {
        let el = &s.elements;
        let mut p = Vec3::zeros();
        let mut l = Vec3::zeros();
        for i in 0..el.len() {
            p += el.vel[i] * el.mass[i];
            l += el.pos[i].cross(&(el.vel[i] * el.mass[i])) + el.spin_angular_momentum(i);
        }
        (p, l)
    };
    sim.refresh();
    let (p0, l0) = mom(&sim);
    sim.run(2000).unwrap();
    let (p1, l1) = mom(&sim);
    println!("|Δp| {:.3e}, |ΔL| {:.3e} (|L| {:.3e})", (p1 - p0).norm(), (l1 - l0).norm(), l0.norm());
    assert!((p1 - p0).norm() < 1e-12);
    // Kicks conserve L exactly; RK4 spin drift leaves a small error.
    assert!((l1 - l0).norm() < 1e-5 * l0.norm().max(1.0));
}

fn fingerprint(sim: &Simulation) -> Vec<u64> {
    let el = &sim.elements;
    let mut out = Vec::new();
    for i in 0..el.len() {
        out.extend(el.pos[i].iter().map(|x| x.to_bits()));
        out.extend(el.vel[i].iter().map(|x| x.to_bits()));
        out.extend(el.orient[i].coords.iter().map(|x| x.to_bits()));
        out.extend(el.omega[i].iter().map(|x| x.to_bits()));
    }
    out.push(sim.ledger.mechanical().to_bits());
    out.push(sim.ledger.dissipated_total().to_bits());
    out
}

/// Bit-identical results for 1 and 2 threads.
#[test]
fn deterministic_across_thread_counts() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut sim = many_body(2000, RotationScheme::SplitRk4, 0.05, 0.1);
            sim.run(300).unwrap();
            assert!(sim.neighbours().builds > 1);
            fingerprint(&sim)
        })
    };
    assert!(run(1) == run(2), "1-thread and 2-thread runs differ");
}

/// Save at step k, resume, and match the uninterrupted run bit for bit;
/// a truncated file is rejected.
#[test]
fn checkpoint_resume_is_bit_identical() {
    let dir = std::env::temp_dir().join(format!("demcore-ck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("state.ckpt");
    let with_bonds = |sim: &mut Simulation| {
        let slot = sim.add_energy_category("spring");
        let mut b = BondList::new("springs", Spring { k: 0.5, slot });
        for i in 0..50 {
            b.push(2 * i, 2 * i + 1, 3.0);
        }
        sim.add_bond_set(b);
    };
    let mut a = many_body(400, RotationScheme::SplitRk4, 0.05, 0.1);
    with_bonds(&mut a);
    a.run(150).unwrap();
    a.save_checkpoint(&path, b"user-state").unwrap();
    a.run(150).unwrap();

    let mut b = many_body(400, RotationScheme::SplitRk4, 0.05, 0.1);
    with_bonds(&mut b);
    let user = b.load_checkpoint(&path).unwrap();
    assert_eq!(user, b"user-state");
    b.run(150).unwrap();
    assert!(fingerprint(&a) == fingerprint(&b), "resumed run differs");
    assert_eq!(a.step, b.step);

    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = b.load_checkpoint(&path).unwrap_err().to_string();
    assert!(err.contains("truncated"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
