//! Viscous damping on a pair (dashpot in parallel with the vdW contact),
//! on centre velocities: F_i = −c(v_i − v_j), τ_i = −c_r(ω_i − ω_j).

use dem_core::{BodyState, PairForces, Vec3};
use serde::{Deserialize, Serialize};

/// Dashpot coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ViscousParams {
    /// Translational coefficient c, eV·fs/Å².
    pub c_ev_fs_per_a2: f64,
    /// Rotational coefficient c_r, eV·fs/rad².
    pub c_rot_ev_fs: f64,
}

/// Returns the dashpot forces and the power they dissipate (≥ 0), eV/fs.
pub fn viscous(p: &ViscousParams, a: &BodyState, b: &BodyState) -> (PairForces, f64) {
    viscous_relative(p, &(a.vel - b.vel), &(a.omega - b.omega))
}

/// [`viscous`] from the relative velocity v_i − v_j (Å/fs) and relative
/// angular velocity ω_i − ω_j (rad/fs).
#[inline]
pub fn viscous_relative(p: &ViscousParams, dv: &Vec3, dw: &Vec3) -> (PairForces, f64) {
    let f = -dv * p.c_ev_fs_per_a2;
    let t = -dw * p.c_rot_ev_fs;
    let power = p.c_ev_fs_per_a2 * dv.norm_squared() + p.c_rot_ev_fs * dw.norm_squared();
    (PairForces { force_i: f, torque_i: t, force_j: -f, torque_j: -t }, power)
}
