//! The deterministic reduction: interactions cut into fixed chunks, each
//! chunk summing into its own dense block of per-element accumulators,
//! and every element adding its accumulators in chunk order, so that the
//! forces have the same bits for any thread count.

use rayon::prelude::*;

use super::{Simulation, BLOCK_ELEMENTS, MAX_CHUNK};
use crate::interaction::ForceSums as Acc;

/// Where each interaction's forces go: chunk blocks of accumulators and,
/// per element, the accumulator slots that hold its contributions.
#[derive(Clone, Debug, Default)]
pub(super) struct ReductionPlan {
    /// Per interaction (pair list, then each bond set): local indices of i and j in its chunk's block.
    pub(super) local: Vec<(u16, u16)>,
    /// Start of each chunk's block in the accumulator array (one past the last at the end).
    pub(super) block_start: Vec<u32>,
    /// CSR over elements into `slots`.
    pub(super) slot_start: Vec<u32>,
    /// Accumulator indices per element, in block order.
    pub(super) slots: Vec<u32>,
    /// Starts of the pair-list chunks in the list, and its length at the end.
    pub(super) pair_starts: Vec<u32>,
    /// The bond lists' chunks, in set order.
    pub(super) bond_chunks: Vec<BondChunk>,
}

/// A chunk of a bond list: its `len` stored bonds from `start`.
#[derive(Clone, Debug, Default)]
pub(super) struct BondChunk {
    pub(super) set: usize,
    pub(super) start: usize,
    pub(super) len: usize,
}

/// Gives each chunk its dense block of accumulators.
#[derive(Default)]
struct PlanBuilder {
    plan: ReductionPlan,
    block_of: Vec<u32>,
    local_of: Vec<u32>,
    owners: Vec<u32>,
}

impl PlanBuilder {
    /// Adds one chunk of interactions.
    fn chunk(&mut self, pairs: impl Iterator<Item = (u32, u32)>) {
        let b = (self.plan.block_start.len() - 1) as u32;
        let base = *self.plan.block_start.last().unwrap_or(&0);
        let mut count = 0u32;
        let (block_of, local_of, owners) = (&mut self.block_of, &mut self.local_of, &mut self.owners);
        let mut local = |e: u32| -> u16 {
            let e = e as usize;
            if block_of[e] != b {
                block_of[e] = b;
                local_of[e] = count;
                owners.push(e as u32);
                count += 1;
            }
            local_of[e] as u16 // < 2 × MAX_CHUNK = 65,536
        };
        for (i, j) in pairs {
            let li = local(i);
            let lj = local(j);
            self.plan.local.push((li, lj));
        }
        self.plan.block_start.push(base + count);
    }
}

/// Starts of the pair list's chunks: a new chunk where the first element's
/// block changes, and every [`MAX_CHUNK`] pairs within a block. The list is
/// sorted by its first element, so a chunk depends on the pairs alone.
fn pair_chunk_starts(pairs: &[(u32, u32)]) -> Vec<u32> {
    let mut starts = Vec::with_capacity(pairs.len() / 1024 + 2);
    let mut block = usize::MAX;
    let mut start = 0usize;
    for (k, &(i, _)) in pairs.iter().enumerate() {
        let b = i as usize / BLOCK_ELEMENTS;
        if b != block || k - start == MAX_CHUNK {
            block = b;
            start = k;
            starts.push(k as u32);
        }
    }
    starts.push(pairs.len() as u32);
    starts
}

impl Simulation {
    /// Cuts the interactions into fixed chunks and gives each chunk a dense
    /// block of accumulators for the elements it touches, so the evaluation
    /// writes into cache-sized blocks instead of one record per interaction.
    pub(super) fn rebuild_plan(&mut self) {
        let n = self.elements.len();
        let mut pb = PlanBuilder { block_of: vec![u32::MAX; n], local_of: vec![0u32; n], ..Default::default() };
        pb.plan.block_start.push(0);
        // Chunk boundaries restart at every interaction set so a chunk never
        // spans a pair list and a bond list.
        let pair_list = &self.neighbours.pairs;
        pb.plan.pair_starts = pair_chunk_starts(pair_list);
        let bond_chunks = self.bond_chunks();
        // Exact capacity: grown by doubling, the list could hold up to twice
        // its size for the whole run.
        pb.plan.local.reserve_exact(pair_list.len() + bond_chunks.iter().map(|c| c.len).sum::<usize>());
        for w in pb.plan.pair_starts.clone().windows(2) {
            pb.chunk(pair_list[w[0] as usize..w[1] as usize].iter().copied());
        }
        for c in &bond_chunks {
            pb.chunk(self.bonds[c.set].pairs()[c.start..c.start + c.len].iter().copied());
        }
        pb.plan.bond_chunks = bond_chunks;
        let (mut plan, owners) = (pb.plan, pb.owners);
        // Element → accumulator slots, in block order (a fixed order).
        let mut start = vec![0u32; n + 1];
        for &e in &owners {
            start[e as usize + 1] += 1;
        }
        for k in 0..n {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut slots = vec![0u32; owners.len()];
        for (s, &e) in owners.iter().enumerate() {
            slots[fill[e as usize] as usize] = s as u32;
            fill[e as usize] += 1;
        }
        plan.slot_start = start;
        plan.slots = slots;
        plan.block_start.shrink_to_fit();
        self.acc = vec![Acc::default(); owners.len()];
        self.plan = plan;
        self.csr_dirty = false;
    }

    /// The bond lists cut into runs of `chunk` bonds of the undivided list;
    /// when decomposed, each run holds the bonds of it stored here (those
    /// touching this rank's elements), which are consecutive.
    pub(super) fn bond_chunks(&self) -> Vec<BondChunk> {
        let chunk = self.chunk();
        let mut out = Vec::new();
        for (set, b) in self.bonds.iter().enumerate() {
            let n = b.pairs().len();
            match self.domain.as_deref() {
                None => {
                    for start in (0..n).step_by(chunk) {
                        out.push(BondChunk { set, start, len: chunk.min(n - start) });
                    }
                }
                Some(d) => {
                    let ids = &d.bond_ids[set];
                    let mut start = 0;
                    while start < n {
                        let c = ids[start] as usize / chunk;
                        let len = ids[start..].partition_point(|&k| k as usize / chunk == c);
                        out.push(BondChunk { set, start, len });
                        start += len;
                    }
                }
            }
        }
        out
    }

    /// Adds each element's accumulators in slot order into its force and
    /// torque (this rank's elements only: ghosts are not integrated here).
    pub(super) fn gather(&mut self) {
        let acc = &self.acc;
        let start = &self.plan.slot_start;
        let slots = &self.plan.slots;
        let runs = self.owned_ranges();
        let el = &mut self.elements;
        let (fa, ta) = (&el.applied_force, &el.applied_torque);
        for r in runs {
            let i0 = r.start;
            (
                &mut el.force[r.clone()],
                &mut el.torque[r.clone()],
                &mut el.force_diss[r.clone()],
                &mut el.torque_diss[r],
            )
                .into_par_iter()
                .enumerate()
                .for_each(|(k, (f, t, fd, td))| {
                    let i = i0 + k;
                    let mut sum = Acc::default();
                    for &s in &slots[start[i] as usize..start[i + 1] as usize] {
                        let a = &acc[s as usize];
                        sum.force += a.force;
                        sum.torque += a.torque;
                        sum.force_diss += a.force_diss;
                        sum.torque_diss += a.torque_diss;
                    }
                    *f = fa[i] + sum.force + sum.force_diss;
                    *t = ta[i] + sum.torque + sum.torque_diss;
                    *fd = sum.force_diss;
                    *td = sum.torque_diss;
                });
        }
    }
}

impl Simulation {
    /// [`Simulation::gather`] with the pair law's conservative sums apart:
    /// the bonds' sums, every dissipative sum and the applied loads into
    /// the resultant, and, when `with_pairs`, the pair law's conservative
    /// sums into the held pair force and torque. An element's pair-law
    /// slots come first (the pair chunks' blocks precede the bond lists'),
    /// so each sum keeps a fixed order.
    pub(super) fn gather_split(&mut self, with_pairs: bool) {
        let acc = &self.acc;
        let start = &self.plan.slot_start;
        let slots = &self.plan.slots;
        let pair_end = self.plan.block_start[self.plan.pair_starts.len() - 1];
        let runs = self.owned_ranges();
        let el = &mut self.elements;
        let (fa, ta) = (&el.applied_force, &el.applied_torque);
        for r in runs {
            let i0 = r.start;
            let resultant = (&mut el.force[r.clone()], &mut el.torque[r.clone()]);
            let diss = (&mut el.force_diss[r.clone()], &mut el.torque_diss[r.clone()]);
            let pair = (&mut el.pair_force[r.clone()], &mut el.pair_torque[r]);
            (resultant.0, resultant.1, diss.0, diss.1, pair.0, pair.1).into_par_iter().enumerate().for_each(
                |(k, (f, t, fd, td, pf, pt))| {
                    let i = i0 + k;
                    let (mut fast, mut pairs) = (Acc::default(), Acc::default());
                    for &s in &slots[start[i] as usize..start[i + 1] as usize] {
                        let a = &acc[s as usize];
                        if s >= pair_end {
                            fast.force += a.force;
                            fast.torque += a.torque;
                        } else if with_pairs {
                            pairs.force += a.force;
                            pairs.torque += a.torque;
                        }
                        fast.force_diss += a.force_diss;
                        fast.torque_diss += a.torque_diss;
                    }
                    *f = fa[i] + fast.force + fast.force_diss;
                    *t = ta[i] + fast.torque + fast.torque_diss;
                    *fd = fast.force_diss;
                    *td = fast.torque_diss;
                    if with_pairs {
                        *pf = pairs.force;
                        *pt = pairs.torque;
                    }
                },
            );
        }
    }
}
