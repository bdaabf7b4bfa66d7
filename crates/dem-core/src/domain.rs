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
use crate::{BondSet, Elements, Quat, Vec3, BLOCK_ELEMENTS};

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
        let mut c: Vec<f64> = block_centroids(pos).iter().map(|c| c[axis]).collect();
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

/// This rank's part of a decomposed simulation.
pub(crate) struct Domain {
    pub(crate) comm: Box<dyn Comm>,
    pub(crate) decomp: Box<dyn Decomposition>,
    /// Owner rank of every block.
    pub(crate) block_owner: Vec<u32>,
    /// Per element: in a block of this rank.
    pub(crate) owned: Vec<bool>,
    /// Per element: owned or a ghost here.
    pub(crate) active: Vec<bool>,
    /// This rank's elements, as ascending runs of consecutive ids.
    pub(crate) owned_runs: Vec<std::ops::Range<usize>>,
    /// The elements owned or held as ghosts here, ascending.
    pub(crate) active_ids: Vec<u32>,
    /// Per rank: our elements it holds as ghosts, in the order sent.
    pub(crate) send: Vec<Vec<u32>>,
    /// Per rank: its elements we hold as ghosts, in the order received.
    pub(crate) recv: Vec<Vec<u32>>,
    /// Step at which every element was last made current here.
    pub(crate) synced_step: Option<u64>,
}

impl Domain {
    pub(crate) fn rank(&self) -> usize {
        self.comm.rank()
    }

    /// Whether block `b` is this rank's.
    pub(crate) fn owns_block(&self, b: usize) -> bool {
        self.block_owner[b] as usize == self.rank()
    }

    /// Sets the per-element ownership of `n` elements from `block_owner`
    /// (ghosts are set up afterwards).
    pub(crate) fn set_owned(&mut self, n: usize) {
        let me = self.rank() as u32;
        self.owned = (0..n).map(|e| self.block_owner[e / BLOCK_ELEMENTS] == me).collect();
        self.owned_runs.clear();
        for (b, _) in self.block_owner.iter().enumerate().filter(|(_, &o)| o == me) {
            let run = b * BLOCK_ELEMENTS..((b + 1) * BLOCK_ELEMENTS).min(n);
            match self.owned_runs.last_mut() {
                Some(last) if last.end == run.start => last.end = run.end,
                _ => self.owned_runs.push(run),
            }
        }
    }

    /// Lists the elements owned or received as ghosts, ascending.
    pub(crate) fn list_active(&mut self) {
        let owned = self.owned_runs.iter().flat_map(|r| r.clone().map(|e| e as u32));
        self.active_ids = owned.chain(self.recv.iter().flatten().copied()).collect();
        self.active_ids.sort_unstable();
    }

    /// For each flag, true on every rank if it is true on any (one collective).
    pub(crate) fn any<const K: usize>(&self, flags: [bool; K]) -> [bool; K] {
        let all = self.comm.all_gather(&flags.map(u8::from));
        std::array::from_fn(|k| all.iter().any(|v| v[k] != 0))
    }
}

/// The owner of every block from the centroids the ranks compute for their
/// own blocks.
pub(crate) fn new_owners(d: &Domain, pos: &[Vec3]) -> Vec<u32> {
    let me = d.rank() as u32;
    let mut p = Packer::default();
    for (b, _) in d.block_owner.iter().enumerate().filter(|(_, &o)| o == me) {
        let c = block_centroids(&pos[b * BLOCK_ELEMENTS..((b + 1) * BLOCK_ELEMENTS).min(pos.len())]);
        p.u32(b as u32);
        p.vec3(&c[0]);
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

/// Sends the full state of the blocks leaving this rank to their new owners.
pub(crate) fn migrate(d: &Domain, el: &mut Elements, new_owner: &[u32]) {
    let me = d.rank() as u32;
    let mut out = vec![Packer::default(); d.comm.size()];
    for (b, (&old, &new)) in d.block_owner.iter().zip(new_owner).enumerate() {
        if old == me && new != me {
            for e in b * BLOCK_ELEMENTS..((b + 1) * BLOCK_ELEMENTS).min(el.len()) {
                out[new as usize].u32(e as u32);
                pack_record(&mut out[new as usize], el, e);
            }
        }
    }
    for bytes in d.comm.all_to_all(out.into_iter().map(|p| p.0).collect()) {
        let mut u = Unpacker::new(&bytes);
        while !u.done() {
            let e = u.u32() as usize;
            unpack_record(&mut u, el, e);
        }
    }
}

/// Per rank, the elements of this one it needs as ghosts, ascending: those
/// within `width` (Å) of the box around its elements, and those bonded to one.
pub(crate) fn ghost_lists(d: &Domain, pos: &[Vec3], bonds: &[Box<dyn BondSet>], width: f64) -> Vec<Vec<u32>> {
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
            send[r] = mine.iter().filter(|&&e| box_distance(&pos[e], lo, hi) <= width).map(|&e| e as u32).collect();
        }
    }
    let owner = |e: u32| d.block_owner[e as usize / BLOCK_ELEMENTS] as usize;
    for set in bonds {
        for &(i, j) in set.pairs() {
            for (a, b) in [(i, j), (j, i)] {
                if d.owned[a as usize] && owner(b) != me {
                    send[owner(b)].push(a);
                }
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
