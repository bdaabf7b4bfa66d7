//! Spatial domain decomposition: one [`crate::Simulation`] per process
//! (rank), each owning whole blocks of [`crate::BLOCK_ELEMENTS`] elements.
//!
//! Every rank keeps the arrays of all elements and the full bond lists,
//! but only its own elements and its ghosts (elements of other ranks
//! within the cutoff plus skin of its own, or bonded to one of them) are
//! current; it evaluates only the interactions that touch its elements, and
//! every element loop of a step (integration, force gather, damping,
//! kinetic energy, the rebuild test, the pair law's cache) runs over its
//! own blocks (and its ghosts) only. Ghost states are exchanged every step; at
//! every neighbour rebuild each block goes to the rank its centroid now
//! falls to (migration) and the ghost lists are rebuilt. The step's
//! energies, work and dissipation are exact sums ([`crate::exact`]) of
//! per-rank parts, so every rank books the same bits, and those bits are
//! the single-process ones: a run gives the same result on any number of
//! ranks.
//!
//! Transport is behind [`Comm`]: [`ThreadComm`] runs ranks as threads of
//! one process (tests), and an MPI communicator implements it with the
//! `mpi` feature.

use std::sync::{Arc, Barrier, Mutex};

use crate::exact::ExactSum;
use crate::{Dof, Elements, Quat, Vec3, BLOCK_ELEMENTS};

/// Collective byte exchange between the ranks of one run.
pub trait Comm: Send + Sync {
    /// This process's rank, 0-based.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Every rank's `data`, in rank order, on every rank.
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>>;
    /// Sends `data[r]` to rank r; returns what each rank sent to this one, in rank order.
    fn all_to_all(&self, data: Vec<Vec<u8>>) -> Vec<Vec<u8>>;
}

/// Which rank owns a block of elements, from the block's centroid.
pub trait Decomposition: Send + Sync {
    /// Owner rank (below `ranks`) of a block whose centroid is `c`, Å.
    fn owner(&self, c: &Vec3) -> usize;
}

/// Slabs along one axis: rank r owns the blocks whose centroid lies
/// between `bounds[r − 1]` and `bounds[r]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Slabs {
    /// Axis across which the slabs are cut (0 = x).
    pub axis: usize,
    /// Ascending slab boundaries, Å; one fewer than the ranks.
    pub bounds: Vec<f64>,
}

impl Slabs {
    /// Slabs along `axis` holding equal numbers of the blocks of `pos`.
    pub fn balanced(pos: &[Vec3], axis: usize, ranks: usize) -> Self {
        Self::balanced_centroids(&block_centroids(pos), axis, ranks)
    }

    /// Slabs along `axis` holding equal numbers of the blocks whose
    /// centroids (Å) are `centroids`.
    pub fn balanced_centroids(centroids: &[Vec3], axis: usize, ranks: usize) -> Self {
        let mut c: Vec<f64> = centroids.iter().map(|c| c[axis]).collect();
        c.sort_by(f64::total_cmp);
        let bounds = (1..ranks)
            .map(|r| {
                let k = (r * c.len() / ranks).min(c.len().saturating_sub(1));
                // Half-way between neighbouring centroids, so no block sits on a boundary.
                if k == 0 {
                    f64::NEG_INFINITY
                } else {
                    0.5 * (c[k - 1] + c[k])
                }
            })
            .collect();
        Self { axis, bounds }
    }
}

impl Decomposition for Slabs {
    fn owner(&self, c: &Vec3) -> usize {
        self.bounds.partition_point(|&b| b <= c[self.axis])
    }
}

/// Centroid of every block of `pos`, Å.
pub fn block_centroids(pos: &[Vec3]) -> Vec<Vec3> {
    pos.chunks(BLOCK_ELEMENTS).map(|b| b.iter().sum::<Vec3>() / b.len() as f64).collect()
}

/// Ranks as threads of one process, for tests: each call blocks until
/// every rank has made it.
pub struct ThreadComm {
    rank: usize,
    shared: Arc<ThreadShared>,
}

struct ThreadShared {
    size: usize,
    barrier: Barrier,
    /// Per sender, per receiver.
    slots: Mutex<Vec<Vec<Vec<u8>>>>,
}

impl ThreadComm {
    /// Communicators for `size` ranks, one per thread.
    pub fn group(size: usize) -> Vec<ThreadComm> {
        let shared = Arc::new(ThreadShared {
            size,
            barrier: Barrier::new(size),
            slots: Mutex::new(vec![vec![Vec::new(); size]; size]),
        });
        (0..size).map(|rank| ThreadComm { rank, shared: shared.clone() }).collect()
    }

    fn slots(&self) -> std::sync::MutexGuard<'_, Vec<Vec<Vec<u8>>>> {
        // A rank that panicked poisons the lock; the others then fail too.
        self.shared.slots.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.shared.size
    }
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        self.all_to_all(vec![data.to_vec(); self.size()])
    }
    fn all_to_all(&self, data: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        self.slots()[self.rank] = data;
        self.shared.barrier.wait();
        let got = (0..self.size()).map(|s| std::mem::take(&mut self.slots()[s][self.rank])).collect();
        self.shared.barrier.wait();
        got
    }
}

/// The one-rank communicator.
pub struct SingleComm;

impl Comm for SingleComm {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        vec![data.to_vec()]
    }
    fn all_to_all(&self, data: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        data
    }
}

/// This rank's part of a decomposed simulation. The rank stores whole
/// blocks: its own and those holding its ghosts, in ascending order of
/// their global ids, so a local index maps to a global id by the block and
/// the order of the undivided run is kept.
pub(crate) struct Domain {
    pub(crate) comm: Box<dyn Comm>,
    pub(crate) decomp: Box<dyn Decomposition>,
    /// Elements of the whole run.
    pub(crate) n_global: usize,
    /// Owner rank of every block of the whole run (4 bytes per 64 elements).
    pub(crate) block_owner: Vec<u32>,
    /// Global ids of the blocks stored here, ascending.
    pub(crate) held: Vec<u32>,
    /// Per local element: in a block of this rank.
    pub(crate) owned: Vec<bool>,
    /// Per local element: owned or a ghost here.
    pub(crate) active: Vec<bool>,
    /// This rank's elements, as ascending runs of consecutive local ids.
    pub(crate) owned_runs: Vec<std::ops::Range<usize>>,
    /// The local elements owned or held as ghosts here, ascending.
    pub(crate) active_ids: Vec<u32>,
    /// Per rank: local ids of our elements it holds as ghosts, in the order sent.
    pub(crate) send: Vec<Vec<u32>>,
    /// Per rank: local ids of its elements we hold as ghosts, in the order received.
    pub(crate) recv: Vec<Vec<u32>>,
    /// Per bond list: the global index of each bond stored here (those
    /// touching this rank's elements), ascending.
    pub(crate) bond_ids: Vec<Vec<u32>>,
    /// Per bond list: intact bonds of the whole run.
    pub(crate) bond_totals: Vec<usize>,
    /// Mass of the whole run, eV·fs²/Å².
    pub(crate) total_mass: f64,
}

impl Domain {
    pub(crate) fn rank(&self) -> usize {
        self.comm.rank()
    }

    /// Elements of global block `b`.
    pub(crate) fn block_len(&self, b: usize) -> usize {
        BLOCK_ELEMENTS.min(self.n_global - b * BLOCK_ELEMENTS)
    }

    /// Global id of local element `l`.
    pub(crate) fn global(&self, l: usize) -> usize {
        self.held[l / BLOCK_ELEMENTS] as usize * BLOCK_ELEMENTS + l % BLOCK_ELEMENTS
    }

    /// Local index of global element `g`, if its block is stored here.
    pub(crate) fn local(&self, g: usize) -> Option<usize> {
        let b = (g / BLOCK_ELEMENTS) as u32;
        self.held.binary_search(&b).ok().map(|k| k * BLOCK_ELEMENTS + g % BLOCK_ELEMENTS)
    }

    /// Owner rank of global element `g`.
    pub(crate) fn owner_of(&self, g: usize) -> usize {
        self.block_owner[g / BLOCK_ELEMENTS] as usize
    }

    /// The local storage's length for the blocks `held`.
    pub(crate) fn stored_len(&self, held: &[u32]) -> usize {
        held.iter().map(|&b| self.block_len(b as usize)).sum()
    }

    /// For each local element of the blocks `new_held`, its index in the
    /// present storage (None where its block is not stored now).
    pub(crate) fn carried(&self, new_held: &[u32]) -> Vec<Option<u32>> {
        let mut from = Vec::with_capacity(self.stored_len(new_held));
        for &b in new_held {
            let base = self.held.binary_search(&b).ok().map(|k| k * BLOCK_ELEMENTS);
            from.extend((0..self.block_len(b as usize)).map(|m| base.map(|x| (x + m) as u32)));
        }
        from
    }

    /// Sets the ownership flags and runs of the stored blocks from
    /// `block_owner` (ghosts are set up afterwards).
    pub(crate) fn set_owned(&mut self) {
        let me = self.rank() as u32;
        self.owned.clear();
        self.owned_runs.clear();
        let mut at = 0;
        for &b in &self.held {
            let len = self.block_len(b as usize);
            let mine = self.block_owner[b as usize] == me;
            self.owned.extend(std::iter::repeat_n(mine, len));
            if mine {
                match self.owned_runs.last_mut() {
                    Some(last) if last.end == at => last.end = at + len,
                    _ => self.owned_runs.push(at..at + len),
                }
            }
            at += len;
        }
    }

    /// Lists the elements owned or received as ghosts, ascending, and flags them.
    pub(crate) fn list_active(&mut self) {
        let owned = self.owned_runs.iter().flat_map(|r| r.clone().map(|e| e as u32));
        self.active_ids = owned.chain(self.recv.iter().flatten().copied()).collect();
        self.active_ids.sort_unstable();
        self.active = vec![false; self.owned.len()];
        self.active_ids.iter().for_each(|&e| self.active[e as usize] = true);
    }

    /// Removes the bonds `gone` (undivided indices, ascending) from list
    /// `set`: returns the stored indices of those stored here and renumbers
    /// the rest as the undivided list, which closes up, does.
    pub(crate) fn forget_bonds(&mut self, set: usize, gone: &[u32]) -> Vec<usize> {
        let ids = &mut self.bond_ids[set];
        let ks: Vec<usize> = gone.iter().filter_map(|k| ids.binary_search(k).ok()).collect();
        let mut k = 0;
        ids.retain(|_| {
            k += 1;
            ks.binary_search(&(k - 1)).is_err()
        });
        for id in ids.iter_mut() {
            *id -= gone.partition_point(|&g| g < *id) as u32;
        }
        self.bond_totals[set] -= gone.len();
        ks
    }

    /// Global ids of this rank's blocks, ascending.
    pub(crate) fn my_blocks(&self) -> Vec<u32> {
        let me = self.rank() as u32;
        self.held.iter().copied().filter(|&b| self.block_owner[b as usize] == me).collect()
    }

    /// For each flag, true on every rank if it is true on any (one collective).
    pub(crate) fn any<const K: usize>(&self, flags: [bool; K]) -> [bool; K] {
        let all = self.comm.all_gather(&flags.map(u8::from));
        std::array::from_fn(|k| all.iter().any(|v| v[k] != 0))
    }
}

/// The owner of every block from the centroids the ranks compute for their
/// own blocks (local positions `pos`).
pub(crate) fn new_owners(d: &Domain, pos: &[Vec3]) -> Vec<u32> {
    let mut p = Packer::default();
    for r in &d.owned_runs {
        for start in r.clone().step_by(BLOCK_ELEMENTS) {
            let end = (start + BLOCK_ELEMENTS).min(r.end);
            p.u32((d.global(start) / BLOCK_ELEMENTS) as u32);
            p.vec3(&block_centroids(&pos[start..end])[0]);
        }
    }
    let mut owner = d.block_owner.clone();
    for bytes in d.comm.all_gather(&p.0) {
        let mut u = Unpacker::new(&bytes);
        while !u.done() {
            let b = u.u32() as usize;
            owner[b] = d.decomp.owner(&u.vec3()) as u32;
        }
    }
    owner
}

/// Per rank, the global ids of this rank's elements it needs as ghosts,
/// ascending: those within `width` (Å) of the box around its elements
/// (local positions `pos`), and those bonded to one (`bonded`: global pairs
/// of the bonds that touch this rank's elements).
pub(crate) fn ghost_lists(d: &Domain, pos: &[Vec3], bonded: &[(u32, u32)], width: f64) -> Vec<Vec<u32>> {
    let me = d.rank();
    let mut p = Packer::default();
    let mine: Vec<usize> = d.owned_runs.iter().flat_map(|r| r.clone()).collect();
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for &e in &mine {
        lo = lo.inf(&pos[e]);
        hi = hi.sup(&pos[e]);
    }
    p.vec3(&lo);
    p.vec3(&hi);
    let boxes: Vec<(Vec3, Vec3)> = d
        .comm
        .all_gather(&p.0)
        .iter()
        .map(|b| {
            let mut u = Unpacker::new(b);
            (u.vec3(), u.vec3())
        })
        .collect();
    let mut send: Vec<Vec<u32>> = vec![Vec::new(); d.comm.size()];
    for (r, (lo, hi)) in boxes.iter().enumerate() {
        if r != me && lo.x <= hi.x {
            send[r] =
                mine.iter().filter(|&&e| box_distance(&pos[e], lo, hi) <= width).map(|&e| d.global(e) as u32).collect();
        }
    }
    for &(i, j) in bonded {
        for (a, b) in [(i, j), (j, i)] {
            let to = d.owner_of(b as usize);
            if d.owner_of(a as usize) == me && to != me {
                send[to].push(a);
            }
        }
    }
    for s in &mut send {
        s.sort_unstable();
        s.dedup();
    }
    send
}

/// What a ghost needs each step: position, velocity, orientation, spin.
pub(crate) fn pack_state(p: &mut Packer, el: &Elements, e: usize) {
    p.vec3(&el.pos[e]);
    p.vec3(&el.vel[e]);
    p.quat(&el.orient[e]);
    p.vec3(&el.omega[e]);
}

pub(crate) fn unpack_state(u: &mut Unpacker, el: &mut Elements, e: usize) {
    el.pos[e] = u.vec3();
    el.vel[e] = u.vec3();
    el.orient[e] = u.quat();
    el.omega[e] = u.vec3();
}

/// Everything of an element that changes as the run goes.
pub(crate) fn pack_record(p: &mut Packer, el: &Elements, e: usize) {
    pack_state(p, el, e);
    for v in [
        &el.force,
        &el.torque,
        &el.force_diss,
        &el.torque_diss,
        &el.force_local,
        &el.torque_local,
        &el.pair_force,
        &el.pair_torque,
        &el.reaction_force,
        &el.reaction_torque,
    ] {
        p.vec3(&v[e]);
    }
}

pub(crate) fn unpack_record(u: &mut Unpacker, el: &mut Elements, e: usize) {
    unpack_state(u, el, e);
    for v in [
        &mut el.force,
        &mut el.torque,
        &mut el.force_diss,
        &mut el.torque_diss,
        &mut el.force_local,
        &mut el.torque_local,
        &mut el.pair_force,
        &mut el.pair_torque,
        &mut el.reaction_force,
        &mut el.reaction_torque,
    ] {
        v[e] = u.vec3();
    }
}

/// The whole of an element: its record, what it is (mass, inertia, group,
/// tag), its loads, anchor and constraints; for a rank that did not hold it.
pub(crate) fn pack_full(p: &mut Packer, el: &Elements, e: usize) {
    pack_record(p, el, e);
    p.f64(el.mass[e]);
    for v in [&el.inertia, &el.applied_force, &el.applied_torque, &el.anchor] {
        p.vec3(&v[e]);
    }
    for d in el.trans_dof[e].iter().chain(&el.rot_dof[e]) {
        let (kind, v) = match *d {
            Dof::Free => (0, 0.0),
            Dof::Fixed => (1, 0.0),
            Dof::Driven(v) => (2, v),
        };
        p.u32(kind);
        p.f64(v);
    }
    p.u32(el.group[e]);
    p.u32(u32::from(el.tag[e]));
}

/// Reads what `Simulation::pack_elements` wrote: a count, then each
/// element's global id and full record, put at the index `place` gives the
/// id, with its reference position into `ref_pos` when `with_ref`.
pub(crate) fn unpack_elements(
    u: &mut Unpacker,
    el: &mut Elements,
    ref_pos: &mut [Vec3],
    place: impl Fn(u32) -> usize,
    with_ref: bool,
) {
    for _ in 0..u.u32() {
        let e = place(u.u32());
        unpack_full(u, el, e);
        if with_ref {
            ref_pos[e] = u.vec3();
        }
    }
}

pub(crate) fn unpack_full(u: &mut Unpacker, el: &mut Elements, e: usize) {
    unpack_record(u, el, e);
    el.mass[e] = u.f64();
    for v in [&mut el.inertia, &mut el.applied_force, &mut el.applied_torque, &mut el.anchor] {
        v[e] = u.vec3();
    }
    let mut dof = || match (u.u32(), u.f64()) {
        (0, _) => Dof::Free,
        (1, _) => Dof::Fixed,
        (_, v) => Dof::Driven(v),
    };
    let dofs: [Dof; 6] = std::array::from_fn(|_| dof());
    el.trans_dof[e] = [dofs[0], dofs[1], dofs[2]];
    el.rot_dof[e] = [dofs[3], dofs[4], dofs[5]];
    el.group[e] = u.u32();
    el.tag[e] = u.u32() as u16;
}

/// Little-endian byte packing of element records.
#[derive(Clone, Default)]
pub(crate) struct Packer(pub(crate) Vec<u8>);

impl Packer {
    pub(crate) fn f64(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, x: u32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    pub(crate) fn vec3(&mut self, v: &Vec3) {
        v.iter().for_each(|&x| self.f64(x));
    }
    pub(crate) fn quat(&mut self, q: &Quat) {
        let q = q.quaternion();
        [q.w, q.i, q.j, q.k].iter().for_each(|&x| self.f64(x));
    }
    pub(crate) fn exact(&mut self, s: &ExactSum) {
        s.to_words().iter().for_each(|&w| self.u64(w));
    }
    /// A length and the bytes.
    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.0.extend_from_slice(b);
    }
}

/// Reads what [`Packer`] wrote.
pub(crate) struct Unpacker<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Unpacker<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, at: 0 }
    }
    pub(crate) fn done(&self) -> bool {
        self.at >= self.bytes.len()
    }
    fn take8(&mut self) -> [u8; 8] {
        let b: [u8; 8] = self.bytes[self.at..self.at + 8].try_into().expect("8 bytes");
        self.at += 8;
        b
    }
    pub(crate) fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take8())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take8())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        let b: [u8; 4] = self.bytes[self.at..self.at + 4].try_into().expect("4 bytes");
        self.at += 4;
        u32::from_le_bytes(b)
    }
    pub(crate) fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.f64(), self.f64(), self.f64())
    }
    pub(crate) fn quat(&mut self) -> Quat {
        let (w, i, j, k) = (self.f64(), self.f64(), self.f64(), self.f64());
        Quat::new_unchecked(nalgebra::Quaternion::new(w, i, j, k))
    }
    pub(crate) fn exact(&mut self) -> ExactSum {
        ExactSum::from_words([self.u64(), self.u64(), self.u64()])
    }
    pub(crate) fn skip(&mut self, n: usize) {
        self.at += n;
    }
    pub(crate) fn bytes(&mut self) -> &'a [u8] {
        let n = self.u64() as usize;
        let b = &self.bytes[self.at..self.at + n];
        self.at += n;
        b
    }
}

/// Distance from `p` to the axis-aligned box `lo..hi`, Å (0 inside).
pub(crate) fn box_distance(p: &Vec3, lo: &Vec3, hi: &Vec3) -> f64 {
    let d = Vec3::from_fn(|a, _| (lo[a] - p[a]).max(p[a] - hi[a]).max(0.0));
    d.norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slabs_split_blocks_evenly_and_own_every_block_once() {
        let pos: Vec<Vec3> = (0..1000).map(|i| Vec3::new(i as f64 * 0.5, (i % 7) as f64, 0.0)).collect();
        for ranks in 1..=5 {
            let s = Slabs::balanced(&pos, 0, ranks);
            let owners: Vec<usize> = block_centroids(&pos).iter().map(|c| s.owner(c)).collect();
            let mut count = vec![0; ranks];
            owners.iter().for_each(|&o| count[o] += 1);
            let blocks = owners.len();
            assert!(count.iter().all(|&c| c >= blocks / ranks && c <= blocks / ranks + 1), "{ranks}: {count:?}");
            assert!(owners.windows(2).all(|w| w[0] <= w[1]));
        }
    }

    #[test]
    fn thread_ranks_exchange_in_rank_order() {
        let comms = ThreadComm::group(3);
        type Got = (Vec<Vec<u8>>, Vec<Vec<u8>>);
        let out: Vec<Got> = std::thread::scope(|s| {
            let hs: Vec<_> = comms
                .iter()
                .map(|c| {
                    s.spawn(move || {
                        let r = c.rank() as u8;
                        (c.all_gather(&[r]), c.all_to_all((0..3u8).map(|to| vec![r, to]).collect()))
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (r, (g, a)) in out.iter().enumerate() {
            assert_eq!(g, &vec![vec![0], vec![1], vec![2]]);
            assert_eq!(a, &(0..3u8).map(|from| vec![from, r as u8]).collect::<Vec<_>>());
        }
    }
}
