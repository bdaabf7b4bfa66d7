//! Torque-free rigid bodies: symmetric-top precession, conservation, and
//! the observed order of the RK4 rotation scheme.

use dem_core::{integrate::rk4_rotation, Dof, ElementInit, Elements, Quat, Simulation, StepParams, Vec3};

fn one_body(inertia: Vec3, omega_w: Vec3, q: Quat) -> Simulation {
    let mut el = Elements::new();
    el.push(ElementInit { pos: Vec3::zeros(), orient: q, mass: 1.0, inertia, group: 0 });
    el.omega[0] = omega_w;
    Simulation::new(el, StepParams::new(1.0, 10.0))
}

/// A symmetric top (I_x = 2, I_y = I_z = 1) spun off-axis: its symmetry axis
/// precesses about L at Ω = |L| / I_⊥; energy and L are conserved.
#[test]
fn symmetric_top_precession_rate_and_conservation() {
    let inertia = Vec3::new(2.0, 1.0, 1.0);
    let q0 = Quat::from_euler_angles(0.2, 0.4, -0.3);
    let wb = Vec3::new(0.02, 0.01, 0.0);
    let mut sim = one_body(inertia, q0 * wb, q0);
    sim.set_params(dem_core::StepParams { dt_fs: 2.0, ..sim.params().clone() }).unwrap();
    sim.refresh();
    let l0 = sim.elements.spin_angular_momentum(0);
    let e0 = sim.ledger.kinetic();
    let lhat = l0.normalize();
    let omega_prec = l0.norm() / 1.0;
    let perp = |a: Vec3| (a - lhat * a.dot(&lhat)).normalize();
    let a0 = perp(sim.elements.orient[0] * Vec3::x());
    // Unwrap the precession angle over many periods.
    let steps = 20_000u64; // 40,000 fs ≈ 14 precession periods
    let mut angle = 0.0;
    let mut prev = a0;
    let mut max_de: f64 = 0.0;
    let mut max_dl: f64 = 0.0;
    for _ in 0..steps {
        sim.step().unwrap();
        let a = perp(sim.elements.orient[0] * Vec3::x());
        angle += prev.cross(&a).dot(&lhat).atan2(prev.dot(&a));
        prev = a;
        max_de = max_de.max((sim.ledger.kinetic() - e0).abs() / e0);
        max_dl = max_dl.max((sim.elements.spin_angular_momentum(0) - l0).norm() / l0.norm());
    }
    let rate = angle / (steps as f64 * sim.params().dt_fs);
    let rel = (rate - omega_prec).abs() / omega_prec;
    println!("precession {rate:.8e} vs {omega_prec:.8e} rad/fs (rel {rel:.2e}); max dE/E {max_de:.2e}, max dL/L {max_dl:.2e}");
    assert!(rel < 1e-6, "precession rate off by {rel}");
    // ω·dt = 0.08 rad: RK4 keeps E and L to ~1e-7 over 20,000 steps.
    assert!(max_de < 1e-6 && max_dl < 1e-6);
}

fn spin_asymmetric(dt: f64, t_end: f64) -> (Quat, Vec3) {
    let inertia = Vec3::new(3.0, 2.0, 1.0);
    let mut q = Quat::from_euler_angles(0.1, -0.2, 0.3);
    // Near the (stable) largest axis, with a sizeable wobble.
    let mut w = q * Vec3::new(0.05, 0.01, 0.015);
    let n = (t_end / dt).round() as usize;
    for _ in 0..n {
        let (q1, w1, _) = rk4_rotation(&q, &w, &inertia, &Vec3::zeros(), &[Dof::Free; 3], dt);
        q = q1;
        w = w1;
    }
    (q, w)
}

/// Asymmetric body near its major axis: energy and world L conserved, and
/// the orientation error falls as dt^p. Observed p ≈ 4.0 (classical RK4).
#[test]
fn asymmetric_body_conservation_and_order() {
    let inertia = Vec3::new(3.0, 2.0, 1.0);
    let t_end = 2000.0;
    let (q_ref, _) = spin_asymmetric(0.25, t_end);
    let mut errs = Vec::new();
    for dt in [8.0, 4.0, 2.0] {
        let (q, w) = spin_asymmetric(dt, t_end);
        errs.push(q.angle_to(&q_ref));
        // Conservation along the way.
        let q0 = Quat::from_euler_angles(0.1, -0.2, 0.3);
        let w0 = q0 * Vec3::new(0.05, 0.01, 0.015);
        let ke = |q: &Quat, w: &Vec3| {
            let wb = q.inverse_transform_vector(w);
            0.5 * wb.component_mul(&inertia).dot(&wb)
        };
        let lw = |q: &Quat, w: &Vec3| *q * q.inverse_transform_vector(w).component_mul(&inertia);
        let de = (ke(&q, &w) - ke(&q0, &w0)).abs() / ke(&q0, &w0);
        let dl = (lw(&q, &w) - lw(&q0, &w0)).norm() / lw(&q0, &w0).norm();
        // ω·dt up to 0.4 rad at dt = 8: observed 8.5e-4 there, 1e-5 at dt = 4.
        assert!(de < 2e-3 && dl < 2e-3, "dt {dt}: dE/E {de:e}, dL/L {dl:e}");
    }
    let p1 = (errs[0] / errs[1]).log2();
    let p2 = (errs[1] / errs[2]).log2();
    println!("orientation errors {errs:?}; observed orders {p1:.2}, {p2:.2}");
    assert!(p1 > 3.5 && p2 > 3.5, "observed order {p1}, {p2}");
}

/// A body with all rotation DOFs driven turns at exactly that rate.
#[test]
fn driven_rotation_follows_prescription() {
    let mut sim = one_body(Vec3::new(3.0, 2.0, 1.0), Vec3::zeros(), Quat::identity());
    sim.elements.rot_dof[0] = [Dof::Fixed, Dof::Fixed, Dof::Driven(0.001)];
    sim.elements.omega[0] = Vec3::new(0.0, 0.0, 0.001);
    sim.run(1000).unwrap();
    let angle = sim.elements.orient[0].angle();
    assert!((angle - 1.0).abs() < 1e-9, "angle {angle}");
    let axis = sim.elements.orient[0].axis().unwrap();
    assert!((axis.z - 1.0).abs() < 1e-12);
}
