//! The bond laws as [`dem_core::BondLaw`]s: each writes its energy into the
//! ledger slots it was given.

use dem_core::{BondLaw, Elements, Energies, PairOut};
use serde::{Deserialize, Serialize};

use crate::parallel_bond::{parallel_bond_lanes, BondLanes, BOND_LANES};
use crate::simd::{self, Isa};
use crate::{crosslink, end_contact, evm_bond, parallel_bond, CrosslinkParams, CrosslinkState, EndContactParams};
use crate::{EvmParams, EvmState};
use crate::{ParallelBondParams, ParallelBondState};

/// Ledger slots for a bond's four modes (may all be the same slot).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModeSlots {
    /// Slot of the stretch energy.
    pub stretch: usize,
    /// Slot of the shear energy.
    pub shear: usize,
    /// Slot of the bending energy.
    pub bend: usize,
    /// Slot of the twist energy.
    pub twist: usize,
}

impl ModeSlots {
    /// All modes into one slot.
    pub fn all(slot: usize) -> Self {
        Self { stretch: slot, shear: slot, bend: slot, twist: slot }
    }
}

/// Parallel bond as a bond-list law.
#[derive(Clone, Debug)]
pub struct ParallelBondLaw {
    /// Parameters.
    pub params: ParallelBondParams,
    /// Ledger slots.
    pub slots: ModeSlots,
}

impl BondLaw for ParallelBondLaw {
    type State = ParallelBondState;
    fn eval(&self, el: &Elements, i: usize, j: usize, st: &ParallelBondState, e: &mut Energies) -> (PairOut, bool) {
        let o = parallel_bond(&self.params, st, &el.state(i), &el.state(j));
        self.book(&o.energy, e);
        (PairOut { cons: o.forces, ..PairOut::ZERO }, o.broken)
    }

    fn eval_many(
        &self,
        el: &Elements,
        pairs: &[(u32, u32)],
        states: &[ParallelBondState],
        e: &mut [Energies],
        out: &mut [(PairOut, bool)],
    ) {
        // Groups of BOND_LANES through the multi-lane kernel; a short last
        // group repeats its final bond and drops the copy. A group with a
        // rotation beyond the kernel's range is evaluated bond by bond.
        let isa = Isa::detect();
        let n = pairs.len();
        for g0 in (0..n).step_by(BOND_LANES) {
            let mut x = BondLanes::<BOND_LANES>::default();
            for k in 0..BOND_LANES {
                let b = (g0 + k).min(n - 1);
                let (i, j) = (pairs[b].0 as usize, pairs[b].1 as usize);
                x.set(k, &states[b], &el.pos[i], &el.orient[i], &el.pos[j], &el.orient[j]);
            }
            let lanes = simd::run(
                isa,
                #[inline(always)]
                || parallel_bond_lanes(&self.params, &x),
            );
            for k in 0..BOND_LANES.min(n - g0) {
                let b = g0 + k;
                out[b] = match &lanes {
                    Some(l) => {
                        self.book(&l.energy(k), &mut e[b]);
                        (PairOut { cons: l.forces(k), ..PairOut::ZERO }, l.broken[k])
                    }
                    None => {
                        let (i, j) = (pairs[b].0 as usize, pairs[b].1 as usize);
                        let o = parallel_bond(&self.params, &states[b], &el.state(i), &el.state(j));
                        self.book(&o.energy, &mut e[b]);
                        (PairOut { cons: o.forces, ..PairOut::ZERO }, o.broken)
                    }
                };
            }
        }
    }
}

impl ParallelBondLaw {
    /// Adds the bond's energy by mode into its ledger slots.
    #[inline]
    fn book(&self, en: &crate::BondEnergy, e: &mut Energies) {
        e[self.slots.stretch] += en.stretch;
        e[self.slots.shear] += en.shear;
        e[self.slots.bend] += en.bend;
        e[self.slots.twist] += en.twist;
    }
}

/// EVM bond as a bond-list law.
#[derive(Clone, Debug)]
pub struct EvmBondLaw {
    /// Parameters.
    pub params: EvmParams,
    /// Ledger slots.
    pub slots: ModeSlots,
}

impl BondLaw for EvmBondLaw {
    type State = EvmState;
    fn eval(&self, el: &Elements, i: usize, j: usize, st: &EvmState, e: &mut Energies) -> (PairOut, bool) {
        let (f, en) = evm_bond(&self.params, st, &el.state(i), &el.state(j));
        e[self.slots.stretch] += en.stretch;
        e[self.slots.shear] += en.shear;
        e[self.slots.bend] += en.bend;
        e[self.slots.twist] += en.twist;
        (PairOut { cons: f, ..PairOut::ZERO }, false)
    }
}

/// Cross-link as a bond-list law.
#[derive(Clone, Debug)]
pub struct CrosslinkLaw {
    /// Parameters.
    pub params: CrosslinkParams,
    /// Ledger slot.
    pub slot: usize,
}

impl BondLaw for CrosslinkLaw {
    type State = CrosslinkState;
    fn eval(&self, el: &Elements, i: usize, j: usize, st: &CrosslinkState, e: &mut Energies) -> (PairOut, bool) {
        let o = crosslink(&self.params, st, &el.state(i), &el.state(j));
        e[self.slot] += o.energy;
        (PairOut { cons: o.forces, ..PairOut::ZERO }, o.broken)
    }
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
