//! Pure integration kernels for one element. The step loop in [`crate::sim`]
//! applies them to every element.
//!
//! Translation is velocity Verlet (kick h = Δt/2, drift Δt, kick h).
//! Rotation has two schemes (see [`crate::sim::RotationScheme`]); both use
//! [`rk4_rotation`], classical 4th-order Runge–Kutta on the quaternion and
//! the body-frame Euler equations with the gyroscopic term and a torque
//! held constant in the world frame over the RK4 interval.

use nalgebra::Quaternion;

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
