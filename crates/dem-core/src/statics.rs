//! Static equilibrium: how far a simulation is from it, and stepping with
//! its local damping until it is there.

use crate::{Dof, SimError, Simulation};

/// The largest out-of-balance load on a free direction of any element:
/// applied plus interaction forces without the local damping's (zero at
/// static equilibrium), eV/Å; torques (eV) count divided by
/// `torque_arm_a` (Å), so that they compare as forces. On a decomposed
/// run each rank reads its own elements and all take the largest (a
/// collective call).
pub fn out_of_balance_ev_per_a(sim: &Simulation, torque_arm_a: f64) -> f64 {
    let el = &sim.elements;
    let free = |d: &[Dof; 3], k: usize| matches!(d[k], Dof::Free);
    let mut worst: f64 = 0.0;
    for r in sim.owned_ranges() {
        for i in r {
            let (f, t) = (el.force[i] - el.force_local[i], el.torque[i] - el.torque_local[i]);
            for k in 0..3 {
                if free(&el.trans_dof[i], k) {
                    worst = worst.max(f[k].abs());
                }
                if free(&el.rot_dof[i], k) {
                    worst = worst.max(t[k].abs() / torque_arm_a);
                }
            }
        }
    }
    sim.max_across_ranks(worst)
}

/// Steps `sim` (with its own local damping, which must be above zero to
/// settle) in rounds of 100 steps until [`out_of_balance_ev_per_a`] is
/// below `tol_ev_per_a`; returns the steps taken, or an error naming the
/// remaining imbalance after `max_steps`.
pub fn relax(sim: &mut Simulation, tol_ev_per_a: f64, torque_arm_a: f64, max_steps: u64) -> Result<u64, SimError> {
    let mut steps = 0;
    while steps < max_steps {
        let round = 100.min(max_steps - steps);
        sim.run(round)?;
        steps += round;
        if out_of_balance_ev_per_a(sim, torque_arm_a) < tol_ev_per_a {
            return Ok(steps);
        }
    }
    Err(SimError::Unsettled {
        steps,
        out_of_balance_ev_per_a: out_of_balance_ev_per_a(sim, torque_arm_a),
        tol_ev_per_a,
    })
}
