//! Pure integration kernels for one element. The step loop in [`crate::sim`]
//! applies them to every element.
//!
//! Translation is velocity Verlet (kick h = Δt/2, drift Δt, kick h).
//! Rotation has two schemes (see [`crate::sim::RotationScheme`]); both use
//! [`rk4_rotation`], classical 4th-order Runge–Kutta on the quaternion and
//! the body-frame Euler equations with the gyroscopic term and a torque
//! held constant in the world frame over the RK4 interval.

use nalgebra::Quaternion;

use crate::simd::{cross, qmul};
use crate::{Dof, Mat3, Quat, Vec3};

/// Targets of the three DOFs: `Some(v)` for a constrained axis.
#[inline]
pub fn targets(dofs: &[Dof; 3]) -> [Option<f64>; 3] {
    [dofs[0].target(), dofs[1].target(), dofs[2].target()]
}

/// True when every DOF is free.
#[inline]
pub fn all_free(dofs: &[Dof; 3]) -> bool {
    dofs.iter().all(|d| matches!(d, Dof::Free))
}

/// Constraint multiplier λ, non-zero only on constrained axes, such that
/// `(minv · (b + λ))_c = t_c` on each constrained axis c.
///
/// `minv` is a symmetric positive-definite inverse mass or inertia, `b` the
/// applied impulse (or rate), `t` the targets. Because every principal
/// sub-matrix of an SPD matrix is invertible the solve never fails.
#[must_use]
pub fn constraint_multiplier(minv: &Mat3, b: Vec3, t: [Option<f64>; 3]) -> Vec3 {
    let free_response = minv * b;
    let mut s = Mat3::identity();
    let mut r = Vec3::zeros();
    for a in 0..3 {
        let Some(ta) = t[a] else { continue };
        r[a] = ta - free_response[a];
        for c in 0..3 {
            if t[c].is_some() {
                s[(a, c)] = minv[(a, c)];
            }
        }
    }
    s.try_inverse().map(|si| si * r).unwrap_or_else(Vec3::zeros)
}

/// Translational kick of duration `h_fs`: returns (new velocity, constraint
/// impulse in eV·fs/Å). Driven and fixed axes end at their target velocity.
#[must_use]
#[inline]
pub fn kick_translation(v: Vec3, force: Vec3, mass: f64, h_fs: f64, dofs: &[Dof; 3]) -> (Vec3, Vec3) {
    let mut out = v + force * (h_fs / mass);
    let mut impulse = Vec3::zeros();
    for a in 0..3 {
        if let Some(t) = dofs[a].target() {
            impulse[a] = mass * (t - out[a]);
            out[a] = t;
        }
    }
    (out, impulse)
}

/// Rotational kick of duration `h_fs` at fixed orientation: the world angular
/// momentum changes by τh. Returns (new world ω, constraint angular impulse
/// in eV·fs). Constrained world axes end at their target rates.
#[must_use]
pub fn kick_rotation(
    omega_w: Vec3,
    torque_w: Vec3,
    q: &Quat,
    inertia_b: &Vec3,
    h_fs: f64,
    dofs: &[Dof; 3],
) -> (Vec3, Vec3) {
    let tb = q.inverse_transform_vector(&torque_w);
    let free = omega_w + q.transform_vector(&tb.component_div(inertia_b)) * h_fs;
    if all_free(dofs) {
        return (free, Vec3::zeros());
    }
    let minv = world_inverse_inertia(q, inertia_b);
    // Targets of the increment: Δω_c = t_c − ω_c.
    let t = targets(dofs);
    let dt: [Option<f64>; 3] = std::array::from_fn(|a| t[a].map(|ta| ta - omega_w[a]));
    let lambda = constraint_multiplier(&minv, torque_w * h_fs, dt);
    let mut out = omega_w + minv * (torque_w * h_fs + lambda);
    for a in 0..3 {
        if let Some(ta) = t[a] {
            out[a] = ta; // remove round-off
        }
    }
    (out, lambda)
}

/// World-frame inverse inertia, 1/(eV·fs²).
#[must_use]
pub fn world_inverse_inertia(q: &Quat, inertia_b: &Vec3) -> Mat3 {
    let r = q.to_rotation_matrix().into_inner();
    r * Mat3::from_diagonal(&inertia_b.map(|x| 1.0 / x)) * r.transpose()
}

/// Right-hand side of the rigid-body rotation ODE in body variables.
/// Returns (q̇, ω̇_body, power of the constraint torque in eV/fs).
#[inline]
fn rotation_rhs(
    q: &Quaternion<f64>,
    wb: &Vec3,
    inertia_b: &Vec3,
    torque_w: &Vec3,
    t: &[Option<f64>; 3],
    constrained: bool,
) -> (Quaternion<f64>, Vec3, f64) {
    let gyro = wb.cross(&inertia_b.component_mul(wb));
    if !constrained && *torque_w == Vec3::zeros() {
        // The split scheme's torque-free drift: no frame change is needed
        // (normalising q to rotate a zero torque cost 3 % of a bundle step).
        return (q * Quaternion::from_imag(*wb) * 0.5, (-gyro).component_div(inertia_b), 0.0);
    }
    let qn = Quat::new_normalize(*q);
    let tb = qn.inverse_transform_vector(torque_w);
    let mut wdot_b = (tb - gyro).component_div(inertia_b);
    let mut power = 0.0;
    if constrained {
        // Keep constrained world components of ω constant: dω_w/dt = R dω_b/dt.
        let r = qn.to_rotation_matrix().into_inner();
        let wdot_w = r * wdot_b;
        let minv = r * Mat3::from_diagonal(&inertia_b.map(|x| 1.0 / x)) * r.transpose();
        let zero_rate: [Option<f64>; 3] = std::array::from_fn(|a| t[a].map(|_| 0.0));
        // λ solves (minv λ)_c = −(ω̇_w)_c; express the free response as minv·b with b = I_w ω̇_w.
        let iw = r * Mat3::from_diagonal(inertia_b) * r.transpose();
        let lambda = constraint_multiplier(&minv, iw * wdot_w, zero_rate);
        let wdot_w = wdot_w + minv * lambda;
        wdot_b = r.transpose() * wdot_w;
        power = lambda.dot(&(r * wb));
    }
    let qdot = q * Quaternion::from_imag(*wb) * 0.5;
    (qdot, wdot_b, power)
}

/// Advances orientation and angular velocity over `dt_fs` by classical RK4
/// on (q, ω_body), with the world-frame torque `torque_w` held constant.
/// Constrained world axes of ω are kept at their current value.
///
/// Returns (new orientation, new world ω, work of the constraint torque in eV).
#[must_use]
pub fn rk4_rotation(
    q: &Quat,
    omega_w: &Vec3,
    inertia_b: &Vec3,
    torque_w: &Vec3,
    dofs: &[Dof; 3],
    dt_fs: f64,
) -> (Quat, Vec3, f64) {
    let t = targets(dofs);
    let constrained = !all_free(dofs);
    let q0 = *q.quaternion();
    let w0 = q.inverse_transform_vector(omega_w);
    let f = |qq: &Quaternion<f64>, ww: &Vec3| rotation_rhs(qq, ww, inertia_b, torque_w, &t, constrained);
    let h = dt_fs;
    let (k1q, k1w, p1) = f(&q0, &w0);
    let (k2q, k2w, p2) = f(&(q0 + k1q * (0.5 * h)), &(w0 + k1w * (0.5 * h)));
    let (k3q, k3w, p3) = f(&(q0 + k2q * (0.5 * h)), &(w0 + k2w * (0.5 * h)));
    let (k4q, k4w, p4) = f(&(q0 + k3q * h), &(w0 + k3w * h));
    let q1 = q0 + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
    let w1 = w0 + (k1w + k2w * 2.0 + k3w * 2.0 + k4w) * (h / 6.0);
    let qn = Quat::new_normalize(q1);
    let mut ww = qn.transform_vector(&w1);
    for a in 0..3 {
        if t[a].is_some() {
            ww[a] = omega_w[a];
        }
    }
    (qn, ww, (p1 + 2.0 * p2 + 2.0 * p3 + p4) * (h / 6.0))
}

/// Elements given to the multi-lane rotation kernels at once.
pub const ROT_LANES: usize = 8;

/// W elements' orientations (i, j, k, w), world angular velocities (rad/fs),
/// body inertias (eV·fs²) and, for the kick, world torques (eV), in
/// structure-of-arrays form.
#[derive(Clone, Copy, Debug)]
pub struct RotLanes<const W: usize> {
    /// Unit quaternions, components (i, j, k, w).
    pub q: [[f64; W]; 4],
    /// World angular velocity, rad/fs.
    pub omega_w: [[f64; W]; 3],
    /// Principal moments of inertia, eV·fs².
    pub inertia_b: [[f64; W]; 3],
    /// World torque, eV (read by the kick only).
    pub torque_w: [[f64; W]; 3],
}

impl<const W: usize> Default for RotLanes<W> {
    fn default() -> Self {
        // Identity orientations and unit inertias keep unused lanes finite.
        let mut q = [[0.0; W]; 4];
        q[3] = [1.0; W];
        Self { q, omega_w: [[0.0; W]; 3], inertia_b: [[1.0; W]; 3], torque_w: [[0.0; W]; 3] }
    }
}

impl<const W: usize> RotLanes<W> {
    /// Puts one element in lane k.
    #[inline]
    pub fn set(&mut self, k: usize, q: &Quat, omega_w: &Vec3, inertia_b: &Vec3, torque_w: &Vec3) {
        let c = q.coords;
        for a in 0..4 {
            self.q[a][k] = c[a];
        }
        for a in 0..3 {
            self.omega_w[a][k] = omega_w[a];
            self.inertia_b[a][k] = inertia_b[a];
            self.torque_w[a][k] = torque_w[a];
        }
    }
}

// The lane kernels below repeat nalgebra's arithmetic operation by
// operation (its cross product, its unit-quaternion rotation
// t = 2 u × v, v' = (t w + u × t) + v, its Hamilton product and its
// Vector4 norm (q0² + q2²) + (q1² + q3²)), so each lane gives the bits of
// `kick_rotation` and `rk4_rotation` for a free element.

/// v rotated by the unit quaternion (u, w), nalgebra's formula.
#[inline(always)]
fn rotate1(u: [f64; 3], w: f64, v: [f64; 3]) -> [f64; 3] {
    let c = cross(u, v);
    let t = [c[0] * 2.0, c[1] * 2.0, c[2] * 2.0];
    let ut = cross(u, t);
    [t[0] * w + ut[0] + v[0], t[1] * w + ut[1] + v[1], t[2] * w + ut[2] + v[2]]
}

/// `rotation_rhs` without torque or constraint: (q̇, ω̇_body).
#[inline(always)]
fn free_rhs1(q: [f64; 4], wb: [f64; 3], inertia: [f64; 3]) -> ([f64; 4], [f64; 3]) {
    let iw = [inertia[0] * wb[0], inertia[1] * wb[1], inertia[2] * wb[2]];
    let gyro = cross(wb, iw);
    let p = qmul(q, [wb[0], wb[1], wb[2], 0.0]);
    (
        [p[0] * 0.5, p[1] * 0.5, p[2] * 0.5, p[3] * 0.5],
        [-gyro[0] / inertia[0], -gyro[1] / inertia[1], -gyro[2] / inertia[2]],
    )
}

#[inline(always)]
fn axpy4(x: [f64; 4], k: [f64; 4], s: f64) -> [f64; 4] {
    [x[0] + k[0] * s, x[1] + k[1] * s, x[2] + k[2] * s, x[3] + k[3] * s]
}

#[inline(always)]
fn axpy3(x: [f64; 3], k: [f64; 3], s: f64) -> [f64; 3] {
    [x[0] + k[0] * s, x[1] + k[1] * s, x[2] + k[2] * s]
}

/// [`rk4_rotation`] with zero torque for W free elements: each lane's new
/// orientation and world ω, bit for bit (the constraint work is 0).
#[inline(always)]
pub fn rk4_free_rotation_lanes<const W: usize>(x: &RotLanes<W>, dt_fs: f64) -> ([[f64; W]; 4], [[f64; W]; 3]) {
    let mut q_out = [[0.0; W]; 4];
    let mut w_out = [[0.0; W]; 3];
    let h = dt_fs;
    for k in 0..W {
        let q0 = [x.q[0][k], x.q[1][k], x.q[2][k], x.q[3][k]];
        let ww = [x.omega_w[0][k], x.omega_w[1][k], x.omega_w[2][k]];
        let inertia = [x.inertia_b[0][k], x.inertia_b[1][k], x.inertia_b[2][k]];
        let w0 = rotate1([-q0[0], -q0[1], -q0[2]], q0[3], ww);
        let (k1q, k1w) = free_rhs1(q0, w0, inertia);
        let (k2q, k2w) = free_rhs1(axpy4(q0, k1q, 0.5 * h), axpy3(w0, k1w, 0.5 * h), inertia);
        let (k3q, k3w) = free_rhs1(axpy4(q0, k2q, 0.5 * h), axpy3(w0, k2w, 0.5 * h), inertia);
        let (k4q, k4w) = free_rhs1(axpy4(q0, k3q, h), axpy3(w0, k3w, h), inertia);
        let s = h / 6.0;
        let q1: [f64; 4] = std::array::from_fn(|a| q0[a] + (k1q[a] + k2q[a] * 2.0 + k3q[a] * 2.0 + k4q[a]) * s);
        let w1: [f64; 3] = std::array::from_fn(|a| w0[a] + (k1w[a] + k2w[a] * 2.0 + k3w[a] * 2.0 + k4w[a]) * s);
        let n = ((q1[0] * q1[0] + q1[2] * q1[2]) + (q1[1] * q1[1] + q1[3] * q1[3])).sqrt();
        let qn = [q1[0] / n, q1[1] / n, q1[2] / n, q1[3] / n];
        let wn = rotate1([qn[0], qn[1], qn[2]], qn[3], w1);
        for a in 0..4 {
            q_out[a][k] = qn[a];
        }
        for a in 0..3 {
            w_out[a][k] = wn[a];
        }
    }
    (q_out, w_out)
}

/// [`kick_rotation`] of duration `h_fs` for W free elements: each lane's
/// new world ω, bit for bit (the constraint impulse is 0).
#[inline(always)]
pub fn kick_free_rotation_lanes<const W: usize>(x: &RotLanes<W>, h_fs: f64) -> [[f64; W]; 3] {
    let mut out = [[0.0; W]; 3];
    for k in 0..W {
        let (u, w) = ([x.q[0][k], x.q[1][k], x.q[2][k]], x.q[3][k]);
        let tb = rotate1([-u[0], -u[1], -u[2]], w, [x.torque_w[0][k], x.torque_w[1][k], x.torque_w[2][k]]);
        let a = rotate1(u, w, [tb[0] / x.inertia_b[0][k], tb[1] / x.inertia_b[1][k], tb[2] / x.inertia_b[2][k]]);
        for (c, out_c) in out.iter_mut().enumerate() {
            out_c[k] = x.omega_w[c][k] + a[c] * h_fs;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Isa;

    #[test]
    fn multiplier_enforces_targets() {
        let m = Mat3::new(2.0, 0.3, 0.1, 0.3, 1.5, -0.2, 0.1, -0.2, 1.0);
        let b = Vec3::new(0.4, -1.0, 2.0);
        let t = [Some(0.5), None, Some(-0.25)];
        let l = constraint_multiplier(&m, b, t);
        let resp = m * (b + l);
        assert!((resp[0] - 0.5).abs() < 1e-14 && (resp[2] + 0.25).abs() < 1e-14);
        assert_eq!(l[1], 0.0);
    }

    #[test]
    fn translation_kick_driven_axis() {
        let dofs = [Dof::Driven(0.01), Dof::Free, Dof::Fixed];
        let (v, j) = kick_translation(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 2.0, 3.0), 2.0, 0.5, &dofs);
        assert_eq!(v, Vec3::new(0.01, 0.5, 0.0));
        assert!((j[0] - (2.0 * 0.01 - 0.5)).abs() < 1e-15);
        assert!((j[2] + 1.5).abs() < 1e-15);
    }

    #[test]
    fn fixed_rotation_stays_fixed_under_torque() {
        let q = Quat::from_euler_angles(0.3, -0.2, 1.1);
        let i = Vec3::new(3.0, 1.0, 2.0);
        let dofs = [Dof::Fixed; 3];
        let (w, _) = kick_rotation(Vec3::zeros(), Vec3::new(1.0, 2.0, 3.0), &q, &i, 1.0, &dofs);
        assert_eq!(w, Vec3::zeros());
        let (q1, w1, work) = rk4_rotation(&q, &w, &i, &Vec3::new(1.0, 2.0, 3.0), &dofs, 1.0);
        assert!(q1.angle_to(&q) < 1e-14 && w1 == Vec3::zeros() && work.abs() < 1e-14);
    }

    #[test]
    fn free_rotation_lanes_equal_single_calls_bit_for_bit() {
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let free = [Dof::Free; 3];
        let mut checked = 0;
        for round in 0..300 {
            let mut x = RotLanes::<ROT_LANES>::default();
            let mut e = Vec::new();
            for k in 0..ROT_LANES {
                // Identity and axis-aligned cases first (zeros, signed zeros), then generic ones.
                let q = if round == 0 {
                    Quat::identity()
                } else {
                    Quat::from_scaled_axis(Vec3::new(rnd(), rnd(), rnd()) * 6.0)
                };
                let scale = if round < 2 { 0.0 } else { 0.05 };
                let w = Vec3::new(rnd(), rnd(), rnd()) * scale;
                let i = Vec3::new(1.0 + rnd().abs(), 1.0 + rnd().abs(), 0.2 + rnd().abs()) * 300.0;
                let t = Vec3::new(rnd(), rnd(), rnd()) * if round == 1 { 0.0 } else { 2.0 };
                x.set(k, &q, &w, &i, &t);
                e.push((q, w, i, t));
            }
            for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512] {
                if !isa.available() {
                    continue;
                }
                let (q1, w1) = crate::simd::run(isa, || rk4_free_rotation_lanes(&x, 2.0));
                let wk = crate::simd::run(isa, || kick_free_rotation_lanes(&x, 1.0));
                for (k, (q, w, i, t)) in e.iter().enumerate() {
                    let (qs, ws, work) = rk4_rotation(q, w, i, &Vec3::zeros(), &free, 2.0);
                    assert_eq!(work, 0.0);
                    for (a, q1a) in q1.iter().enumerate() {
                        assert_eq!(q1a[k].to_bits(), qs.coords[a].to_bits(), "{isa:?} round {round} lane {k} q[{a}]");
                    }
                    let (wks, l) = kick_rotation(*w, *t, q, i, 1.0, &free);
                    assert_eq!(l, Vec3::zeros());
                    for a in 0..3 {
                        assert_eq!(w1[a][k].to_bits(), ws[a].to_bits(), "{isa:?} round {round} lane {k} ω[{a}]");
                        assert_eq!(wk[a][k].to_bits(), wks[a].to_bits(), "{isa:?} round {round} lane {k} kick ω[{a}]");
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked >= 300 * ROT_LANES);
    }
}
