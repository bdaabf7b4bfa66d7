//! Compression-only contact between the abutting end segments of two tubes
//! laid end to end in a row (they have no bond and no vdW contact): a
//! central spring that pushes when the centres come closer than the rest
//! distance and does nothing in tension, so the ends cannot pass through
//! each other but the joint opens freely.
//!
//!   U = ½ k (r₀ − r)²  for r < r₀,  0 otherwise.

use dem_core::{BodyState, PairForces};
use dem_core::{BondLaw, Elements, Energies, PairOut};
use serde::{Deserialize, Serialize};

/// End-contact parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndContactParams {
    /// Stiffness k, eV/Å² (default the tube's axial bond stiffness EA/T = 67.6).
    pub k_ev_per_a2: f64,
    /// Rest centre distance r₀, Å (default the segment length 13.56).
    pub rest_a: f64,
}

impl Default for EndContactParams {
    fn default() -> Self {
        Self { k_ev_per_a2: 67.593, rest_a: 13.56 }
    }
}

/// Evaluates the end contact; returns forces (no torques) and U, eV.
pub fn end_contact(p: &EndContactParams, a: &BodyState, b: &BodyState) -> (PairForces, f64) {
    let r = b.pos - a.pos;
    let l = r.norm();
    if l >= p.rest_a || l == 0.0 {
        return (PairForces::ZERO, 0.0);
    }
    let s = p.rest_a - l;
    let f = r / l * (p.k_ev_per_a2 * s); // on j, outward
    (PairForces { force_i: -f, force_j: f, ..PairForces::ZERO }, 0.5 * p.k_ev_per_a2 * s * s)
}

/// End contact as a bond-list law (the state is unused).
#[derive(Clone, Debug)]
pub struct EndContactLaw {
    /// Parameters.
    pub params: EndContactParams,
    /// Ledger slot.
    pub slot: usize,
}

impl BondLaw for EndContactLaw {
    type State = ();
    fn eval(&self, el: &Elements, i: usize, j: usize, _: &(), e: &mut Energies) -> (PairOut, bool) {
        let (f, u) = end_contact(&self.params, &el.state(i), &el.state(j));
        e[self.slot] += u;
        (PairOut { cons: f, ..PairOut::ZERO }, false)
    }
}
