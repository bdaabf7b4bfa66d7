//! A simulation as one rank's part of a decomposed run ([`crate::domain`]):
//! taking its blocks, keeping ghosts current, migrating blocks at a rebuild,
//! sharing element states for reading, and merging every rank's parts of
//! a step in a fixed order.

use super::{Simulation, StepParts};
use crate::domain::{
    block_centroids, ghost_lists, migrate, new_owners, pack_record, pack_state, unpack_record, unpack_state, Comm,
    Decomposition, Domain, Packer, Unpacker,
};
use crate::exact::ExactSum;
use crate::{Vec3, BLOCK_ELEMENTS};

/// Every rank's parts of a step, merged: exact sums added, breaking
/// bonds united (a bond across ranks is reported by both) in ascending order.
pub(crate) fn combine(d: &Domain, parts: &StepParts) -> StepParts {
    let mut p = Packer::default();
    p.u32(parts.flows.len() as u32);
    parts.flows.iter().flatten().for_each(|x| p.exact(x));
    parts.energy.iter().chain(&parts.kinetic).for_each(|x| p.exact(x));
    p.u32(u32::from(parts.pair_energy.is_some()));
    parts.pair_energy.iter().flatten().for_each(|x| p.exact(x));
    p.u32(parts.broken.len() as u32);
    for &(set, k, e) in &parts.broken {
        p.u32(set);
        p.u32(k);
        p.f64(e);
    }
    let mut out = StepParts { flows: vec![[ExactSum::ZERO; 3]; parts.flows.len()], ..Default::default() };
    for bytes in d.comm.all_gather(&p.0) {
        let mut u = Unpacker::new(&bytes);
        let nf = u.u32() as usize;
        for f in out.flows.iter_mut().take(nf) {
            f.iter_mut().for_each(|x| x.merge(&u.exact()));
        }
        out.energy.iter_mut().chain(out.kinetic.iter_mut()).for_each(|x| x.merge(&u.exact()));
        if u.u32() == 1 {
            out.pair_energy.get_or_insert_with(Default::default).iter_mut().for_each(|x| x.merge(&u.exact()));
        }
        for _ in 0..u.u32() {
            out.broken.push((u.u32(), u.u32(), u.f64()));
        }
    }
    out.broken.sort_by_key(|b| (b.0, b.1));
    out.broken.dedup_by_key(|b| (b.0, b.1));
    out
}

impl Simulation {
    /// Makes this simulation one rank's part of a decomposed run: every rank
    /// must call it on the same full state (built the same way, or restored
    /// from the same checkpoint), and then step together. Each block goes
    /// to the rank `decomp` gives its centroid. A simulation that has not
    /// stepped sets up its ghosts at its first step; one that has (a
    /// resumed run) takes the blocks and ghosts its last neighbour rebuild
    /// would have given, so it continues with the same bits.
    pub fn decompose(&mut self, comm: Box<dyn Comm>, decomp: Box<dyn Decomposition>) {
        let at = self.neighbours.reference_positions().to_vec();
        let resumed = self.is_initialized() && at.len() == self.elements.len();
        let pos = if resumed { at } else { self.elements.pos.clone() };
        let n = self.elements.len();
        let block_owner: Vec<u32> = block_centroids(&pos).iter().map(|c| decomp.owner(c) as u32).collect();
        let size = comm.size();
        let mut d = Domain {
            comm,
            decomp,
            block_owner,
            owned: Vec::new(),
            active: Vec::new(),
            owned_runs: Vec::new(),
            active_ids: Vec::new(),
            send: vec![Vec::new(); size],
            recv: vec![Vec::new(); size],
            synced_step: None,
        };
        d.set_owned(n);
        d.active.clone_from(&d.owned);
        d.list_active();
        self.domain = Some(Box::new(d));
        if resumed {
            self.set_up_ghosts(&pos);
            self.relist();
        } else {
            self.invalidate();
        }
    }

    /// The blocks this rank owns (all when not decomposed).
    pub fn owned_blocks(&self) -> Vec<usize> {
        let blocks = self.elements.len().div_ceil(BLOCK_ELEMENTS);
        (0..blocks).filter(|&b| self.domain.as_ref().is_none_or(|d| d.owns_block(b))).collect()
    }

    /// Ghosts held by this rank: other ranks' elements it keeps current.
    pub fn ghost_count(&self) -> usize {
        self.domain.as_ref().map_or(0, |d| d.recv.iter().map(Vec::len).sum())
    }

    /// The largest of every rank's `value` (a collective call: all ranks
    /// must make it at the same step); `value` itself when not decomposed.
    /// Lets ranks take one decision, such as stopping, at the same step.
    pub fn max_across_ranks(&self, value: f64) -> f64 {
        let Some(d) = &self.domain else { return value };
        let all = d.comm.all_gather(&value.to_le_bytes());
        all.iter().filter_map(|b| Some(f64::from_le_bytes(b.get(..8)?.try_into().ok()?))).fold(value, f64::max)
    }

    /// Rank and number of ranks (0 and 1 when not decomposed).
    pub fn rank(&self) -> (usize, usize) {
        self.domain.as_ref().map_or((0, 1), |d| (d.rank(), d.comm.size()))
    }

    /// Makes every element's state current on every rank (a collective
    /// call: all ranks must make it at the same step). Needed before
    /// reading elements beyond this rank's own; a no-op when not decomposed.
    pub fn sync_view(&mut self) {
        if self.domain.as_ref().is_none_or(|d| d.synced_step == Some(self.step)) {
            return;
        }
        // The positions of the last rebuild too, for a checkpoint.
        self.share_records(0..self.elements.len(), true);
        if let Some(d) = self.domain.as_deref_mut() {
            d.synced_step = Some(self.step);
        }
    }

    /// Makes the elements `ids` current on every rank (a collective call,
    /// like [`Simulation::sync_view`], for reading a few elements, such as
    /// a test's grips, without gathering them all).
    pub fn sync_elements(&mut self, ids: &[usize]) {
        self.share_records(ids.iter().copied(), false);
    }

    /// Sends every rank the full records of this rank's elements among
    /// `ids` (and, with `with_reference`, their positions at the last
    /// rebuild), and takes in theirs.
    fn share_records(&mut self, ids: impl Iterator<Item = usize>, with_reference: bool) {
        let Some(d) = self.domain.as_deref() else { return };
        let el = &mut self.elements;
        let at = self.neighbours.reference_positions_mut();
        let with_at = with_reference && at.len() == el.len();
        let mut p = Packer::default();
        for e in ids.filter(|&e| d.owned[e]) {
            p.u32(e as u32);
            pack_record(&mut p, el, e);
            if with_at {
                p.vec3(&at[e]);
            }
        }
        for bytes in d.comm.all_gather(&p.0) {
            let mut u = Unpacker::new(&bytes);
            while !u.done() {
                let e = u.u32() as usize;
                unpack_record(&mut u, el, e);
                if with_at {
                    at[e] = u.vec3();
                }
            }
        }
    }

    /// Sends this rank's ghosts' states to the ranks that hold them and
    /// takes in its own ghosts'.
    pub(crate) fn exchange_ghosts(&mut self) {
        let Some(d) = self.domain.as_deref_mut() else { return };
        let el = &mut self.elements;
        let out: Vec<Vec<u8>> = d
            .send
            .iter()
            .map(|ids| {
                let mut p = Packer::default();
                ids.iter().for_each(|&e| pack_state(&mut p, el, e as usize));
                p.0
            })
            .collect();
        for (bytes, ids) in d.comm.all_to_all(out).iter().zip(&d.recv) {
            let mut u = Unpacker::new(bytes);
            ids.iter().for_each(|&e| unpack_state(&mut u, el, e as usize));
        }
        d.synced_step = None;
    }

    /// At a neighbour rebuild: each block goes to the rank its centroid now
    /// falls to, with its elements' full state, and the ghost lists are
    /// made anew (elements within cutoff + skin of a rank's own, or bonded
    /// to one of them).
    pub(crate) fn redistribute(&mut self) {
        let Some(d) = self.domain.as_deref_mut() else { return };
        let el = &mut self.elements;
        let new_owner = new_owners(d, &el.pos);
        migrate(d, el, &new_owner);
        d.block_owner = new_owner;
        d.set_owned(el.len());
        let pos = el.pos.clone();
        self.set_up_ghosts(&pos);
    }

    /// Makes the ghost lists for the elements at `pos` (Å) and sends each
    /// rank its ghosts' present states.
    fn set_up_ghosts(&mut self, pos: &[Vec3]) {
        let width = self.params().cutoff_a + self.params().skin_a;
        let Some(d) = self.domain.as_deref_mut() else { return };
        let el = &mut self.elements;
        let send = ghost_lists(d, pos, &self.bonds, width);
        let out: Vec<Vec<u8>> = send
            .iter()
            .map(|ids| {
                let mut p = Packer::default();
                for &e in ids {
                    p.u32(e);
                    pack_state(&mut p, el, e as usize);
                }
                p.0
            })
            .collect();
        d.active.clone_from(&d.owned);
        d.recv = d
            .comm
            .all_to_all(out)
            .iter()
            .map(|bytes| {
                let mut u = Unpacker::new(bytes);
                let mut ids = Vec::new();
                while !u.done() {
                    let e = u.u32();
                    unpack_state(&mut u, el, e as usize);
                    d.active[e as usize] = true;
                    ids.push(e);
                }
                ids
            })
            .collect();
        d.list_active();
        d.send = send;
        d.synced_step = None;
    }
}
