//! The vector instruction set of the multi-lane kernels (the anisotropic
//! vdW contact, the parallel bond): dem-core's run-time dispatcher,
//! re-exported, and the one conversion from a kernel's lane outputs to
//! [`PairForces`].

pub use dem_core::simd::{run, run_io, Isa};
use dem_core::{PairForces, Vec3};

/// Lane k of a kernel's structure-of-arrays outputs as forces and torques on
/// both elements: `grad_j` is ∂U/∂x_j, the force on i (eV/Å; the force on j
/// is its negative), `torque_i`, `torque_j` the torques (eV).
#[inline]
pub fn lane_pair_forces<const W: usize>(
    grad_j: &[[f64; W]; 3],
    torque_i: &[[f64; W]; 3],
    torque_j: &[[f64; W]; 3],
    k: usize,
) -> PairForces {
    let v = |a: &[[f64; W]; 3]| Vec3::new(a[0][k], a[1][k], a[2][k]);
    let g = v(grad_j);
    PairForces { force_i: g, force_j: -g, torque_i: v(torque_i), torque_j: v(torque_j) }
}
