#![allow(dead_code, missing_docs)]
//! Finite-difference and symmetry checks shared by the law tests.

use dem_core::{BodyState, PairForces, Quat, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub fn random_unit(rng: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = Vec3::new(rng.gen::<f64>() * 2.0 - 1.0, rng.gen::<f64>() * 2.0 - 1.0, rng.gen::<f64>() * 2.0 - 1.0);
        if v.norm() > 0.1 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

pub fn random_quat(rng: &mut ChaCha8Rng) -> Quat {
    Quat::from_scaled_axis(random_unit(rng) * (rng.gen::<f64>() * std::f64::consts::PI))
}

fn shift(s: &BodyState, dx: Vec3) -> BodyState {
    BodyState { pos: s.pos + dx, ..*s }
}

fn turn(s: &BodyState, phi: Vec3) -> BodyState {
    BodyState { orient: Quat::from_scaled_axis(phi) * s.orient, ..*s }
}

/// Largest deviation between analytic and central-difference forces and
/// torques, relative to the largest analytic vector (plus `floor`).
pub fn gradient_error(
    energy: &dyn Fn(&BodyState, &BodyState) -> f64,
    f: &PairForces,
    a: &BodyState,
    b: &BodyState,
    h: f64,
    floor: f64,
) -> f64 {
    let mut fd = PairForces::ZERO;
    for k in 0..3 {
        let mut e = Vec3::zeros();
        e[k] = h;
        fd.force_i[k] = -(energy(&shift(a, e), b) - energy(&shift(a, -e), b)) / (2.0 * h);
        fd.force_j[k] = -(energy(a, &shift(b, e)) - energy(a, &shift(b, -e))) / (2.0 * h);
        fd.torque_i[k] = -(energy(&turn(a, e), b) - energy(&turn(a, -e), b)) / (2.0 * h);
        fd.torque_j[k] = -(energy(a, &turn(b, e)) - energy(a, &turn(b, -e))) / (2.0 * h);
    }
    let scale = [f.force_i, f.force_j, f.torque_i, f.torque_j].iter().map(|v| v.norm()).fold(floor, f64::max);
    let err = [
        (f.force_i - fd.force_i).norm(),
        (f.force_j - fd.force_j).norm(),
        (f.torque_i - fd.torque_i).norm(),
        (f.torque_j - fd.torque_j).norm(),
    ]
    .into_iter()
    .fold(0.0, f64::max);
    err / scale
}

/// |F_i + F_j| and |x_i×F_i + x_j×F_j + τ_i + τ_j| (about the origin), relative to the force/torque scale.
pub fn momentum_error(f: &PairForces, a: &BodyState, b: &BodyState) -> (f64, f64) {
    let fs = f.force_i.norm().max(f.force_j.norm()).max(1e-300);
    let ts = [a.pos.cross(&f.force_i).norm(), b.pos.cross(&f.force_j).norm(), f.torque_i.norm(), f.torque_j.norm()]
        .into_iter()
        .fold(1e-300, f64::max);
    let lin = (f.force_i + f.force_j).norm() / fs;
    let ang = (a.pos.cross(&f.force_i) + b.pos.cross(&f.force_j) + f.torque_i + f.torque_j).norm() / ts;
    (lin, ang)
}

/// Applies x → Qx + t to a state (velocities rotated too).
pub fn rigid(s: &BodyState, q: &Quat, t: Vec3) -> BodyState {
    BodyState { pos: q * s.pos + t, vel: q * s.vel, orient: q * s.orient, omega: q * s.omega }
}

/// Relative mismatch of forces after a rigid motion: F(Qa, Qb) vs Q F(a, b).
pub fn objectivity_error(f0: &PairForces, f1: &PairForces, q: &Quat) -> f64 {
    let scale = [f0.force_i, f0.force_j, f0.torque_i, f0.torque_j].iter().map(|v| v.norm()).fold(1e-12, f64::max);
    [
        (q * f0.force_i - f1.force_i).norm(),
        (q * f0.force_j - f1.force_j).norm(),
        (q * f0.torque_i - f1.torque_i).norm(),
        (q * f0.torque_j - f1.torque_j).norm(),
    ]
    .into_iter()
    .fold(0.0, f64::max)
        / scale
}

/// Minimises f on [lo, hi] by golden section; returns (x, f(x)).
pub fn golden_min(f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> (f64, f64) {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let a = hi - g * (hi - lo);
        let b = lo + g * (hi - lo);
        if f(a) < f(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let x = 0.5 * (lo + hi);
    (x, f(x))
}
