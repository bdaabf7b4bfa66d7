//! Cell lists and a Verlet pair list with a skin.
//!
//! The list holds every candidate pair (i < j) whose centre distance is
//! below `cutoff + skin` at build time. It stays valid while no element has
//! moved more than `skin / 2` since that build: two elements then approach
//! by less than `skin`, so every pair now inside `cutoff` is listed.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Vec3;

/// Verlet list of candidate pairs, rebuilt from cell lists when needed.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct VerletList {
    /// Interaction cutoff on the centre distance, Å.
    pub cutoff: f64,
    /// Skin added to the cutoff when the list is built, Å.
    pub skin: f64,
    /// Candidate pairs (i < j), sorted by i then j.
    pub pairs: Vec<(u32, u32)>,
    /// Positions at the last build, Å.
    ref_pos: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
}

impl VerletList {
    /// An empty list that needs a build.
    pub fn new(cutoff_a: f64, skin_a: f64) -> Self {
        Self { cutoff: cutoff_a, skin: skin_a, pairs: Vec::new(), ref_pos: Vec::new(), builds: 0 }
    }

    /// Largest displacement since the last build, Å (infinite before the first).
    pub fn max_displacement(&self, pos: &[Vec3]) -> f64 {
        self.max_displacement_in(pos, std::slice::from_ref(&(0..pos.len())))
    }

    /// Largest displacement since the last build among the elements in
    /// `runs` (ranges of ids), Å (infinite before the first build).
    pub fn max_displacement_in(&self, pos: &[Vec3], runs: &[std::ops::Range<usize>]) -> f64 {
        if self.ref_pos.len() != pos.len() {
            return f64::INFINITY;
        }
        let moved = |r: &std::ops::Range<usize>| {
            pos[r.clone()]
                .par_iter()
                .zip(&self.ref_pos[r.clone()])
                .map(|(p, q)| (p - q).norm_squared())
                .reduce(|| 0.0, f64::max)
        };
        runs.iter().map(moved).fold(0.0, f64::max).sqrt()
    }

    /// True when some element moved more than half the skin since the last build.
    pub fn needs_rebuild(&self, pos: &[Vec3]) -> bool {
        self.max_displacement(pos) > 0.5 * self.skin
    }

    /// Lists the pairs again at the positions of the last build (what a
    /// checkpoint keeps instead of the list): the same list that build made
    /// for the same `among` and `filter`.
    pub fn relist_at_reference(&mut self, among: Option<&[u32]>, filter: &(dyn Fn(usize, usize) -> bool + Sync)) {
        self.pairs = cell_list_pairs_among(&self.ref_pos, among, self.cutoff + self.skin, filter);
    }

    /// Positions at the last build, Å (empty before the first).
    pub fn reference_positions(&self) -> &[Vec3] {
        &self.ref_pos
    }

    pub(crate) fn reference_positions_mut(&mut self) -> &mut Vec<Vec3> {
        &mut self.ref_pos
    }

    /// Rebuilds from cell lists over the elements `among` (ascending ids;
    /// None: all); `filter(i, j)` (i < j) admits candidates.
    pub fn build(&mut self, pos: &[Vec3], among: Option<&[u32]>, filter: &(dyn Fn(usize, usize) -> bool + Sync)) {
        self.pairs = cell_list_pairs_among(pos, among, self.cutoff + self.skin, filter);
        self.ref_pos = pos.to_vec();
        self.builds += 1;
    }
}

/// All pairs (i < j) with |x_i − x_j| < `range` admitted by `filter`, found
/// through a uniform cell grid: O(n) for bounded density. Sorted by (i, j).
// One function of about 90 lines: split into a grid type and its search,
// the rebuild was 5 % faster but every step of the paper bundle 5–8 %
// slower (profile_step, 4 paired rounds), from code placement in dem-core.
pub fn cell_list_pairs(pos: &[Vec3], range: f64, filter: &(dyn Fn(usize, usize) -> bool + Sync)) -> Vec<(u32, u32)> {
    cell_list_pairs_among(pos, None, range, filter)
}

/// [`cell_list_pairs`] among the elements `among` (ascending ids; None:
/// all): the grid holds only those, so a rank of a decomposed run searches
/// its own elements and ghosts, not the whole run.
pub fn cell_list_pairs_among(
    pos: &[Vec3],
    among: Option<&[u32]>,
    range: f64,
    filter: &(dyn Fn(usize, usize) -> bool + Sync),
) -> Vec<(u32, u32)> {
    let all: Vec<u32>;
    let ids = match among {
        Some(ids) => ids,
        None => {
            all = (0..pos.len() as u32).collect();
            &all
        }
    };
    let n = ids.len();
    if n < 2 {
        return Vec::new();
    }
    let mut lo = pos[ids[0] as usize];
    let mut hi = lo;
    for &i in ids {
        lo = lo.inf(&pos[i as usize]);
        hi = hi.sup(&pos[i as usize]);
    }
    // Cells at least `range` wide; grow them if the grid would be far larger than n.
    let mut size = range.max(1e-9);
    let dims = |s: f64| -> [usize; 3] { std::array::from_fn(|a| ((hi[a] - lo[a]) / s).floor() as usize + 1) };
    let mut d = dims(size);
    while (d[0] * d[1] * d[2]) > 4 * n + 64 {
        size *= 1.26;
        d = dims(size);
    }
    let cell_of =
        |p: &Vec3| -> [usize; 3] { std::array::from_fn(|a| (((p[a] - lo[a]) / size).floor() as usize).min(d[a] - 1)) };
    let flat = |c: [usize; 3]| c[0] + d[0] * (c[1] + d[1] * c[2]);
    let ncell = d[0] * d[1] * d[2];
    // Counting sort of elements into cells.
    let mut start = vec![0u32; ncell + 1];
    let cells: Vec<usize> = ids.iter().map(|&i| flat(cell_of(&pos[i as usize]))).collect();
    for &c in &cells {
        start[c + 1] += 1;
    }
    for c in 0..ncell {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut members = vec![0u32; n];
    for (&i, &c) in ids.iter().zip(&cells) {
        members[fill[c] as usize] = i;
        fill[c] += 1;
    }
    let r2 = range * range;
    // Partners j > i of element i, in cell order.
    let partners = |i: usize, out: &mut dyn FnMut(u32)| {
        let c = cell_of(&pos[i]);
        for dz in -1i64..=1 {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let cc = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                    if (0..3).any(|a| cc[a] < 0 || cc[a] >= d[a] as i64) {
                        continue;
                    }
                    let f = flat([cc[0] as usize, cc[1] as usize, cc[2] as usize]);
                    for &j in &members[start[f] as usize..start[f + 1] as usize] {
                        let ju = j as usize;
                        if ju > i && (pos[ju] - pos[i]).norm_squared() < r2 && filter(i, ju) {
                            out(j);
                        }
                    }
                }
            }
        }
    };
    // Two passes (count, then fill each element's own slice of the list),
    // so the only allocation is the list itself: no per-element vectors
    // that would stay in the resident set after the build.
    let counts: Vec<usize> = ids
        .par_iter()
        .map(|&i| {
            let mut k = 0;
            partners(i as usize, &mut |_| k += 1);
            k
        })
        .collect();
    let mut pairs = vec![(0u32, 0u32); counts.iter().sum()];
    let mut slices: Vec<&mut [(u32, u32)]> = Vec::with_capacity(n);
    let mut rest: &mut [(u32, u32)] = &mut pairs;
    for &k in &counts {
        let (head, tail) = rest.split_at_mut(k);
        slices.push(head);
        rest = tail;
    }
    slices.into_par_iter().zip(ids).for_each(|(slot, &i)| {
        let mut m = 0;
        partners(i as usize, &mut |j| {
            slot[m] = (i, j);
            m += 1;
        });
        slot.sort_unstable();
    });
    pairs
}

/// Reference O(n²) search, for tests.
pub fn brute_force_pairs(pos: &[Vec3], range: f64, filter: &dyn Fn(usize, usize) -> bool) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            if (pos[j] - pos[i]).norm_squared() < range * range && filter(i, j) {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_positions(rng: &mut ChaCha8Rng, n: usize, box_a: Vec3) -> Vec<Vec3> {
        (0..n)
            .map(|_| Vec3::new(rng.gen::<f64>() * box_a.x, rng.gen::<f64>() * box_a.y, rng.gen::<f64>() * box_a.z))
            .collect()
    }

    #[test]
    fn cell_list_equals_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let filter = |i: usize, j: usize| !(i + j).is_multiple_of(7);
        for trial in 0..20 {
            let n = 50 + trial * 40;
            let pos = random_positions(&mut rng, n, Vec3::new(200.0, 60.0 + trial as f64, 40.0));
            let range = 5.0 + trial as f64 * 2.0;
            assert_eq!(cell_list_pairs(&pos, range, &filter), brute_force_pairs(&pos, range, &filter));
        }
    }

    #[test]
    fn a_search_among_some_elements_finds_their_pairs_only() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut pos = random_positions(&mut rng, 600, Vec3::new(150.0, 50.0, 40.0));
        let among: Vec<u32> = (0..600).filter(|i| i % 3 != 1).collect();
        // The others sit far away, as stale states of another rank would.
        for i in (1..600).step_by(3) {
            pos[i] = Vec3::new(1e6 + i as f64, -3e5, 0.0);
        }
        let keep = |i: usize, j: usize| i % 3 != 1 && j % 3 != 1;
        let want = brute_force_pairs(&pos, 9.0, &keep);
        assert!(want.len() > 300, "{}", want.len());
        assert_eq!(cell_list_pairs_among(&pos, Some(&among), 9.0, &|_, _| true), want);
    }

    #[test]
    fn sparse_and_degenerate_layouts() {
        let filter = |_: usize, _: usize| true;
        // All on a line, far apart: the grid must stay small.
        let pos: Vec<Vec3> = (0..300).map(|i| Vec3::new(i as f64 * 1000.0, 0.0, 0.0)).collect();
        assert!(cell_list_pairs(&pos, 1500.0, &filter).len() == 299);
        // Coincident points.
        let pos = vec![Vec3::zeros(); 5];
        assert_eq!(cell_list_pairs(&pos, 1.0, &filter).len(), 10);
    }

    #[test]
    fn verlet_list_stays_exact_between_rebuilds() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let cutoff = 8.0;
        let skin = 2.0;
        let filter = |i: usize, j: usize| (i * 3 + j) % 5 != 1;
        let mut pos = random_positions(&mut rng, 800, Vec3::new(80.0, 80.0, 80.0));
        let mut list = VerletList::new(cutoff, skin);
        let mut rebuilt = 0;
        let mut kept = 0;
        for _ in 0..60 {
            if list.needs_rebuild(&pos) {
                list.build(&pos, None, &filter);
                rebuilt += 1;
            } else {
                kept += 1;
            }
            // Pairs within cutoff now must all be in the list.
            let truth = brute_force_pairs(&pos, cutoff, &filter);
            let within: Vec<(u32, u32)> = list
                .pairs
                .iter()
                .copied()
                .filter(|&(i, j)| (pos[j as usize] - pos[i as usize]).norm() < cutoff)
                .collect();
            assert_eq!(within, truth);
            for p in pos.iter_mut() {
                *p += Vec3::new(rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5) * 0.3;
            }
        }
        assert!(rebuilt >= 3 && kept >= 10, "rebuilt {rebuilt}, kept {kept}");
    }
}
