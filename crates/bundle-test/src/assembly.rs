//! Bundle assembly: hexagonal rows of tubes laid end to end, their bonds,
//! end contacts and cross-links, and the pair law between rows.

use cnt_calib::ModelParams;
use dem_contacts::{
    different_groups, CrosslinkParams, CrosslinkState, EndContactParams, EvmParams, EvmState, ParallelBondParams,
    ParallelBondState, VdwDashpotLaw, VdwLaw, ViscousParams,
};
use dem_contacts::{CrosslinkLaw, EndContactLaw, EvmBondLaw, ModeSlots, ParallelBondLaw};
use dem_core::domain::{Decomposition, Slabs};
use dem_core::sim::{Part, View};
use dem_core::{BodyState, BondLaw, BondList, BondSet, BondSetId, Elements, Simulation, StepParams, Vec3};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{choice_name, BondChoice, ConfigError, LinkBasis, LinkProfile, RunConfig, Stagger};
use crate::specimen::{Chain, Counts, OwnChains, Specimen};

/// Ledger slot names.
pub mod slot {
    /// Parallel-bond stretch energy.
    pub const STRETCH: &str = "tube_stretch";
    /// Parallel-bond shear energy.
    pub const SHEAR: &str = "tube_shear";
    /// Parallel-bond bending energy.
    pub const BEND: &str = "tube_bend";
    /// Parallel-bond twist energy.
    pub const TWIST: &str = "tube_twist";
    /// Cross-link elastic energy.
    pub const CROSSLINK: &str = "crosslinks";
    /// vdW energy between rows.
    pub const VDW: &str = "vdw";
    /// End-contact energy.
    pub const END: &str = "end_contacts";
}

/// What the assembly produced, besides the simulation.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Layout {
    /// Tubes per side N.
    pub tubes_per_side: u32,
    /// Number of rows (tubes in the cross-section), 1 + 3N(N − 1).
    pub rows: usize,
    /// Segments per row.
    pub per_row: usize,
    /// Tubes in the bundle.
    pub tubes: usize,
    /// Row axis positions (y, z), Å.
    pub row_yz: Vec<(f64, f64)>,
    /// Pairs of adjacent rows (centre distance r0).
    pub adjacent_rows: Vec<(usize, usize)>,
    /// Segment length T, Å.
    pub segment_length_a: f64,
    /// Tube radius R, Å.
    pub radius_a: f64,
    /// Stress area S = 0.75√3[1 + 3N(N − 1)] r0², Å².
    pub stress_area_a2: f64,
    /// Nominal bundle length (segments per row × T), Å.
    pub nominal_length_a: f64,
    /// Face-to-face pairs N_ff (same-index segments of adjacent rows).
    pub n_face_to_face: usize,
    /// The paper's count N_vdw = 4P[3 + 9(N − 1)²] (P = segments per row; 800 for P = 200).
    pub n_vdw_paper: usize,
    /// Cross-links placed.
    pub crosslinks: usize,
    /// Intra-tube bonds.
    pub bonds: usize,
    /// End contacts between abutting tubes.
    pub end_contacts: usize,
    /// Total mass, eV·fs²/Å².
    pub total_mass: f64,
    /// Left-grip element ids.
    pub grip_left: Vec<usize>,
    /// Right-grip element ids.
    pub grip_right: Vec<usize>,
    /// Segments per tube.
    pub segments_per_tube: usize,
    /// Per row: the offset of its tube joints (its first tube has
    /// `segments_per_tube − offset` segments when the offset is above 0).
    pub row_offset: Vec<usize>,
    /// Per row: the id of its first tube (tubes are numbered row by row).
    pub row_first_tube: Vec<u32>,
}

impl Layout {
    /// Element id of segment `p` of row `r`.
    pub fn id(&self, r: usize, p: usize) -> usize {
        element_id(self.rows, r, p)
    }

    /// The elements a stress–strain or relaxation sample reads: the grips
    /// and the first and last segment of every row, ascending.
    pub fn probes(&self) -> Vec<usize> {
        let ends = (0..self.rows).flat_map(|r| [self.id(r, 0), self.id(r, self.per_row - 1)]);
        let mut ids: Vec<usize> = self.grip_left.iter().chain(&self.grip_right).copied().chain(ends).collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// Row of element `id` (its group in the simulation).
    pub fn row_of(&self, id: usize) -> usize {
        id % self.rows
    }

    /// Tube of element `id`.
    pub fn tube_of(&self, id: usize) -> u32 {
        tube_of(id, self.rows, self.segments_per_tube, (&self.row_offset, &self.row_first_tube))
    }

    /// Index of element `id` along its tube, 0 at the tube's first segment.
    pub fn index_of(&self, id: usize) -> u32 {
        let (s, offset) = (self.segments_per_tube, self.row_offset[self.row_of(id)]);
        ((id / self.rows + s - offset) % s) as u32
    }
}

/// Which piece of its row segment `p` lies in (0 = a partial first tube
/// when the row's joints are offset), for `s` segments per tube.
fn tube_piece(p: usize, offset: usize, s: usize) -> u32 {
    let first = u32::from(offset > 0);
    ((p + s - offset) / s) as u32 - (1 - first)
}

/// Tube of element `id` of a bundle of `rows` rows and `s` segments per
/// tube, from each row's joint offset and first tube.
fn tube_of(id: usize, rows: usize, s: usize, (offset, first_tube): (&[usize], &[u32])) -> u32 {
    let r = id % rows;
    first_tube[r] + tube_piece(id / rows, offset[r], s)
}

/// Element id of segment `p` of row `r` in a bundle of `rows` rows.
///
/// Numbered slab by slab along the bundle axis (segment-major), so that a
/// segment's vdW partners have nearby ids: the step loop's chunks then touch
/// few elements each (memory, cache) instead of a stretch of every row.
pub fn element_id(rows: usize, r: usize, p: usize) -> usize {
    p * rows + r
}

/// The bond lists of the bundle in the simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sets {
    /// Intra-tube bonds.
    pub bonds: TubeBonds,
    /// End contacts.
    pub ends: BondSetId<EndContactLaw>,
    /// Cross-links.
    pub links: BondSetId<CrosslinkLaw>,
}

/// The intra-tube bond lists, by bond law: every bond, and apart from them
/// the weakened bonds of cross-linked segments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TubeBonds {
    /// Parallel bonds.
    Parallel {
        /// Bonds at full stiffness.
        normal: BondSetId<ParallelBondLaw>,
        /// Weakened bonds.
        weakened: BondSetId<ParallelBondLaw>,
    },
    /// EVM bonds.
    Evm {
        /// Bonds at full stiffness.
        normal: BondSetId<EvmBondLaw>,
        /// Weakened bonds.
        weakened: BondSetId<EvmBondLaw>,
    },
}

impl TubeBonds {
    /// The indices of the two lists in the simulation: normal, weakened.
    pub fn ids(&self) -> [usize; 2] {
        match *self {
            TubeBonds::Parallel { normal, weakened } => [normal.into(), weakened.into()],
            TubeBonds::Evm { normal, weakened } => [normal.into(), weakened.into()],
        }
    }
}

/// An assembled bundle.
pub struct Bundle {
    /// The simulation.
    pub sim: Simulation,
    /// Geometry and counts.
    pub layout: Layout,
    /// The bond lists.
    pub sets: Sets,
}

/// Hexagonal positions with max(|q|, |r|, |q + r|) ≤ N − 1, ordered by (r, q).
pub fn hex_rows(n: u32, r0: f64) -> Vec<(f64, f64, u32)> {
    let k = n as i64 - 1;
    let mut v = Vec::new();
    for r in -k..=k {
        for q in -k..=k {
            let ring = q.abs().max(r.abs()).max((q + r).abs());
            if ring <= k {
                v.push((r0 * (q as f64 + r as f64 / 2.0), r0 * r as f64 * 3f64.sqrt() / 2.0, ring as u32));
            }
        }
    }
    v
}

/// Rows, tubes and the place of every element, before any law.
struct Geometry {
    /// Row axis positions (y, z, hexagon ring).
    hex: Vec<(f64, f64, u32)>,
    rows: usize,
    per_row: usize,
    /// Segments per tube.
    s: usize,
    /// Per row: the offset of its tube joints, and its first tube's id.
    offset: Vec<usize>,
    first_tube: Vec<u32>,
    tubes: usize,
    /// Pairs of rows one spacing apart.
    adjacent: Vec<(usize, usize)>,
}

impl Geometry {
    fn new(cfg: &RunConfig) -> Self {
        let b = &cfg.bundle;
        let r0 = b.spacing_a;
        let hex = hex_rows(b.tubes_per_side, r0);
        let rows = hex.len();
        let s = b.segments_per_tube as usize;
        let per_row = s * b.tubes_per_row as usize;
        let offset = row_offsets(cfg, rows);
        // Tubes are numbered row by row (a row's first tube may be partial when offset).
        let mut first_tube = Vec::with_capacity(rows);
        let mut tubes = 0u32;
        for &o in &offset {
            first_tube.push(tubes);
            tubes += tube_piece(per_row - 1, o, s) + 1;
        }
        let mut adjacent = Vec::new();
        for i in 0..rows {
            for j in i + 1..rows {
                let d = ((hex[i].0 - hex[j].0).powi(2) + (hex[i].1 - hex[j].1).powi(2)).sqrt();
                if (d - r0).abs() < 1e-6 * r0 {
                    adjacent.push((i, j));
                }
            }
        }
        Self { hex, rows, per_row, s, offset, first_tube, tubes: tubes as usize, adjacent }
    }

    fn id(&self, r: usize, p: usize) -> usize {
        element_id(self.rows, r, p)
    }

    /// Element `id` as built: a straight segment at rest along x; its row
    /// is its group, so the pair law leaves pairs within a row out.
    fn element(&self, id: usize, params: &ModelParams) -> dem_core::ElementInit {
        let (p, r) = (id / self.rows, id % self.rows);
        let (y, z, _) = self.hex[r];
        params.segment_at(Vec3::new(p as f64 * params.segment.length_a, y, z), Vec3::x(), r as u32)
    }

    /// The state of element `id` as built.
    fn state(&self, id: usize, params: &ModelParams) -> BodyState {
        let e = self.element(id, params);
        BodyState::at_rest(e.pos, e.orient)
    }

    /// The elements `keep` takes, in id order (slab by slab).
    fn elements(&self, params: &ModelParams, keep: &Keep) -> Elements {
        let mut el = Elements::new();
        for id in (0..self.rows * self.per_row).filter(|&id| keep.has(id)) {
            el.push(self.element(id, params));
        }
        el
    }

    /// Consecutive segments (i, j) of row `r`, and whether they are of one tube.
    fn neighbours_in_rows(&self) -> impl Iterator<Item = (usize, usize, bool)> + '_ {
        let tube = move |e| tube_of(e, self.rows, self.s, (&self.offset, &self.first_tube));
        (0..self.rows).flat_map(move |r| {
            (0..self.per_row - 1).map(move |p| {
                let (i, j) = (self.id(r, p), self.id(r, p + 1));
                (i, j, tube(i) == tube(j))
            })
        })
    }
}

/// Which elements a build makes: all, or the blocks of one rank.
enum Keep {
    /// Every element.
    All,
    /// The elements of the blocks `owner` gives to `rank`.
    Rank {
        /// Owner rank of every block of [`dem_core::BLOCK_ELEMENTS`] elements.
        owner: Vec<u32>,
        /// This rank.
        rank: u32,
    },
}

impl Keep {
    fn has(&self, id: usize) -> bool {
        self.has_block(id / dem_core::BLOCK_ELEMENTS)
    }

    fn has_block(&self, b: usize) -> bool {
        match self {
            Keep::All => true,
            Keep::Rank { owner, rank } => owner[b] == *rank,
        }
    }
}

/// A bond list as built, with the index of each kept bond in the whole
/// list (or in its block, with the blocks' counts: [`Part::block_counts`]).
struct Built<L: BondLaw> {
    list: BondList<L>,
    ids: Vec<u32>,
    total: usize,
    block_counts: Option<Vec<(u32, u32)>>,
}

impl<L: BondLaw> Built<L> {
    fn new(name: &str, law: L) -> Self {
        Self { list: BondList::new(name, law), ids: Vec::new(), total: 0, block_counts: None }
    }

    /// The next bond of the whole list, (i, j) by global id; kept when it
    /// touches an element `keep` takes.
    fn push(&mut self, keep: &Keep, i: usize, j: usize, state: impl FnOnce() -> L::State) {
        if keep.has(i) || keep.has(j) {
            self.list.push(i, j, state());
            self.ids.push(self.total as u32);
        }
        self.total += 1;
    }

    /// Adds the list to `sim` and its indices to `part`.
    fn add_to(self, sim: &mut Simulation, part: &mut PartLists) -> BondSetId<L> {
        part.ids.push(self.ids);
        part.totals.push(self.total);
        part.block_counts.push(self.block_counts);
        sim.add_bond_set(self.list)
    }
}

/// The bond lists' indices in the whole run, in the order added.
#[derive(Default)]
struct PartLists {
    ids: Vec<Vec<u32>>,
    totals: Vec<usize>,
    block_counts: Vec<Option<Vec<(u32, u32)>>>,
}

fn row_offsets(cfg: &RunConfig, rows: usize) -> Vec<usize> {
    let s = cfg.bundle.segments_per_tube as usize;
    match cfg.bundle.stagger {
        Stagger::Regular => (0..rows).map(|k| (k * s) / rows).collect(),
        Stagger::Random => {
            use rand::Rng;
            let mut rng = ChaCha8Rng::seed_from_u64(cfg.crosslinks.seed ^ 0x5747_4745);
            (0..rows).map(|_| rng.gen_range(0..s)).collect()
        }
        Stagger::None => vec![0; rows],
    }
}

/// The counting bases of γ: N_ff (face-to-face pairs) and the paper's N_vdw.
fn link_bases(cfg: &RunConfig, g: &Geometry) -> (usize, usize) {
    let n_ff = g.adjacent.len() * g.per_row;
    let bracket = 3 + 9 * (cfg.bundle.tubes_per_side as usize - 1).pow(2);
    (n_ff, 4 * g.per_row * bracket)
}

/// The drawn cross-links a build needs, (i, j) by element id, sorted.
struct Chosen {
    /// Every link (a whole build), or for a part every link whose first
    /// element lies in a block the part owns or in which one of the links
    /// touching its elements starts.
    pairs: Vec<(usize, usize)>,
    /// Links in the whole run.
    total: usize,
    /// `pairs` is a part's: its links are numbered within the block of
    /// their first element.
    by_block: bool,
}

/// The face-to-face pairs that get a cross-link: round(γ·basis) of the
/// admissible ones, drawn with the link seed, those `keep` needs. A part
/// replays the whole bundle's draw for the candidates it needs only
/// ([`drawn_among`]), unless weakened bonds make every link matter to
/// every rank (`crosslinks.bond_weakening` < 1: which list a bond joins
/// depends on the links of its elements).
fn place_crosslinks(cfg: &RunConfig, g: &Geometry, keep: &Keep) -> Result<Chosen, ConfigError> {
    let c = &cfg.crosslinks;
    let (n_ff, n_vdw) = link_bases(cfg, g);
    let basis = match c.basis {
        LinkBasis::PaperNvdw => n_vdw,
        LinkBasis::FaceToFace => n_ff,
    };
    let n_links = (c.gamma * basis as f64).round() as usize;
    let n = cfg.bundle.tubes_per_side as f64;
    let apothem = cfg.bundle.spacing_a * 3f64.sqrt() / 2.0;
    let in_shell =
        |r: usize| c.profile != LinkProfile::Shell || ((n - 1.0 - g.hex[r].2 as f64) * apothem) < c.shell_depth_a;
    // Candidates by number (4 bytes each): adjacent pair a of the shell's
    // pairs at segment p is a × per_row + p.
    let pairs: Vec<(usize, usize)> = g.adjacent.iter().copied().filter(|&(i, j)| in_shell(i) && in_shell(j)).collect();
    let count = u32::try_from(pairs.len() * g.per_row).expect("face-to-face pairs fit 32 bits");
    if n_links > count as usize {
        return Err(ConfigError {
            key: "crosslinks.gamma".into(),
            msg: format!(
                "γ = {} on the {} basis ({basis}) asks for {n_links} links, but only {count} face-to-face pairs are available{}",
                c.gamma,
                choice_name(&c.basis),
                if c.profile == LinkProfile::Shell { " in the shell" } else { "" }
            ),
        });
    }
    let pair = |k: u32| {
        let (a, p) = (k as usize / g.per_row, k as usize % g.per_row);
        (g.id(pairs[a].0, p), g.id(pairs[a].1, p))
    };
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
    let block = |e: usize| e / dem_core::BLOCK_ELEMENTS;
    // The blocks whose links a part numbers: its own, and those in which a
    // link touching its elements starts.
    let mut starts: Vec<usize> = Vec::new();
    if matches!(keep, Keep::Rank { .. }) && c.bond_weakening >= 1.0 {
        starts = (0..(g.rows * g.per_row).div_ceil(dem_core::BLOCK_ELEMENTS))
            .filter(|&b| keep.has_block(b))
            .chain((0..count).map(pair).filter(|&(i, j)| keep.has(i) || keep.has(j)).map(|(i, _)| block(i)))
            .collect();
        starts.sort_unstable();
        starts.dedup();
    }
    let needed = |k: u32| starts.binary_search(&block(pair(k).0)).is_ok();
    let by_block = !starts.is_empty();
    let mut chosen: Vec<(usize, usize)> = if by_block {
        drawn_among(count, n_links as u32, &mut rng, needed).into_iter().map(pair).collect()
    } else {
        let mut candidates: Vec<u32> = (0..count).collect();
        candidates.shuffle(&mut rng);
        candidates[..n_links].iter().map(|&k| pair(k)).collect()
    };
    chosen.sort_unstable();
    Ok(Chosen { pairs: chosen, total: n_links, by_block })
}

/// The candidates for which `needed` holds among those in the first `m`
/// places of `0..n` after rand's `SliceRandom::shuffle` with `rng` (a
/// Fisher–Yates pass from the end, drawing each swap's partner with
/// `gen_range(0..i + 1)`), without the shuffled array: only the places of
/// the needed candidates are followed, in a map, with one bit per place to
/// pass over the rest. The pass stops once the last `n − m` places are
/// fixed; the first `m` then hold the drawn set.
fn drawn_among(n: u32, m: u32, rng: &mut ChaCha8Rng, needed: impl Fn(u32) -> bool) -> Vec<u32> {
    use rand::Rng;
    if m == 0 {
        return Vec::new();
    }
    let mut places = Places { held: vec![0; (n as usize).div_ceil(64)], at: Default::default() };
    for k in (0..n).filter(|&k| needed(k)) {
        places.put(k, k);
    }
    for i in (m..n).rev() {
        let j = rng.gen_range(0..i + 1);
        // Place i keeps what was at j, for good; what was at i goes to j.
        let from_i = places.take(i);
        if j != i {
            places.take(j);
            if let Some(k) = from_i {
                places.put(j, k);
            }
        }
    }
    places.at.into_values().collect()
}

/// The places [`drawn_among`] follows: which candidate is at each, and a
/// bit per place for whether one is.
struct Places {
    held: Vec<u64>,
    at: std::collections::HashMap<u32, u32>,
}

impl Places {
    fn put(&mut self, p: u32, k: u32) {
        self.held[p as usize / 64] |= 1 << (p % 64);
        self.at.insert(p, k);
    }

    fn take(&mut self, p: u32) -> Option<u32> {
        let bit = 1 << (p % 64);
        let word = &mut self.held[p as usize / 64];
        (*word & bit != 0).then(|| {
            *word &= !bit;
            self.at.remove(&p).expect("a held place is in the map")
        })
    }
}

/// The vdW law the config names.
fn vdw_law(cfg: &RunConfig, params: &ModelParams) -> Result<VdwLaw, ConfigError> {
    params.vdw_law(cfg.model.vdw).map_err(|e| match e {
        cnt_calib::CalibError::Input { flag, msg } => ConfigError { key: flag, msg },
        e => ConfigError { key: "model.vdw".into(), msg: e.to_string() },
    })
}

/// The model's step settings with the run's time step, damping and skin.
fn step_params(cfg: &RunConfig, params: &ModelParams, vdw: &VdwLaw) -> StepParams {
    StepParams {
        dt_fs: cfg.protocol.dt_fs,
        local_damping: cfg.protocol.local_damping,
        pair_every: cfg.protocol.pair_every,
        break_substeps: cfg.protocol.break_substeps,
        break_window_fs: 1e3 * cfg.protocol.break_window_ps,
        skin_a: cfg.model.skin_a,
        ..params.step_params(vdw)
    }
}

/// Energy slots of the ledger, registered in report order.
struct Slots {
    modes: ModeSlots,
    link: usize,
    vdw: usize,
    end: usize,
}

fn add_slots(sim: &mut Simulation) -> Slots {
    let modes = ModeSlots {
        stretch: sim.add_energy_category(slot::STRETCH),
        shear: sim.add_energy_category(slot::SHEAR),
        bend: sim.add_energy_category(slot::BEND),
        twist: sim.add_energy_category(slot::TWIST),
    };
    let link = sim.add_energy_category(slot::CROSSLINK);
    let vdw = sim.add_energy_category(slot::VDW);
    let end = sim.add_energy_category(slot::END);
    Slots { modes, link, vdw, end }
}

/// Bonds between consecutive segments of one tube: into the weakened list
/// when `weak(i, j)`, else the normal one. Returns both lists' handles and the count.
fn add_bond_pair<L: BondLaw + 'static>(
    sim: &mut Simulation,
    (g, params, keep): (&Geometry, &ModelParams, &Keep),
    part: &mut PartLists,
    (normal, weakened): (L, L),
    weak: &dyn Fn(usize, usize) -> bool,
    state: fn(&BodyState, &BodyState) -> L::State,
) -> (BondSetId<L>, BondSetId<L>, usize) {
    let mut lists = (Built::new("tubes", normal), Built::new("tubes_weakened", weakened));
    let mut n = 0;
    for (i, j, same_tube) in g.neighbours_in_rows() {
        if same_tube {
            let list = if weak(i, j) { &mut lists.1 } else { &mut lists.0 };
            list.push(keep, i, j, || state(&g.state(i, params), &g.state(j, params)));
            n += 1;
        }
    }
    (lists.0.add_to(sim, part), lists.1.add_to(sim, part), n)
}

/// The intra-tube bonds of the configured law, weakened next to cross-links
/// by `crosslinks.bond_weakening`; returns them and their count.
fn add_tube_bonds(
    sim: &mut Simulation,
    (cfg, params, g, keep): (&RunConfig, &ModelParams, &Geometry, &Keep),
    part: &mut PartLists,
    chosen: &[(usize, usize)],
    slots: ModeSlots,
) -> (TubeBonds, usize) {
    let mut linked: Vec<usize> = chosen.iter().flat_map(|&(i, j)| [i, j]).collect();
    linked.sort_unstable();
    let is_linked = |e: usize| linked.binary_search(&e).is_ok();
    let w = cfg.crosslinks.bond_weakening;
    let weak = |i: usize, j: usize| w < 1.0 && (is_linked(i) || is_linked(j));
    match cfg.model.bond {
        BondChoice::Evm => {
            let p = params.evm_bond;
            let wp = EvmParams {
                b1_ev_per_a2: p.b1_ev_per_a2 * w,
                b2_ev: p.b2_ev * w,
                b3_ev: p.b3_ev * w,
                b4_ev: p.b4_ev * w,
                ..p
            };
            let laws = (EvmBondLaw { params: p, slots }, EvmBondLaw { params: wp, slots });
            let (normal, weakened, n) = add_bond_pair(sim, (g, params, keep), part, laws, &weak, EvmState::new);
            (TubeBonds::Evm { normal, weakened }, n)
        }
        BondChoice::Parallel => {
            let p = params.parallel_bond;
            let wp = ParallelBondParams {
                k_axial_ev_per_a2: p.k_axial_ev_per_a2 * w,
                k_shear_ev_per_a2: p.k_shear_ev_per_a2 * w,
                k_bend_ev_per_rad2: p.k_bend_ev_per_rad2 * w,
                k_twist_ev_per_rad2: p.k_twist_ev_per_rad2 * w,
                ..p
            };
            let laws = (ParallelBondLaw { params: p, slots }, ParallelBondLaw { params: wp, slots });
            let (normal, weakened, n) =
                add_bond_pair(sim, (g, params, keep), part, laws, &weak, ParallelBondState::new);
            (TubeBonds::Parallel { normal, weakened }, n)
        }
    }
}

/// Compression-only contacts between the abutting ends of consecutive tubes
/// in a row; returns them and their count.
fn add_end_contacts(
    sim: &mut Simulation,
    (params, g, keep): (&ModelParams, &Geometry, &Keep),
    part: &mut PartLists,
    slot: usize,
) -> (BondSetId<EndContactLaw>, usize) {
    let law = EndContactLaw {
        params: EndContactParams {
            k_ev_per_a2: params.parallel_bond.k_axial_ev_per_a2,
            rest_a: params.segment.length_a,
        },
        slot,
    };
    let mut ends = Built::new("end_contacts", law);
    for (i, j, same_tube) in g.neighbours_in_rows() {
        if !same_tube {
            ends.push(keep, i, j, || ());
        }
    }
    let n = ends.total;
    (ends.add_to(sim, part), n)
}

/// The cross-links, unstrained in the present state.
fn add_crosslinks(
    sim: &mut Simulation,
    (params, g, keep): (&ModelParams, &Geometry, &Keep),
    part: &mut PartLists,
    (xl, slot): (CrosslinkParams, usize),
    chosen: &Chosen,
) -> BondSetId<CrosslinkLaw> {
    let radius_a = params.segment.radius_a;
    let mut links = Built::new("crosslinks", CrosslinkLaw { params: xl, slot });
    let state = |i: usize, j: usize| CrosslinkState::new(&g.state(i, params), &g.state(j, params), radius_a);
    if !chosen.by_block {
        for &(i, j) in &chosen.pairs {
            links.push(keep, i, j, || state(i, j));
        }
        return links.add_to(sim, part);
    }
    // Numbered from the first link of each block of first elements.
    let mut counts: Vec<(u32, u32)> = Vec::new();
    let block = |e: usize| e / dem_core::BLOCK_ELEMENTS;
    for run in chosen.pairs.chunk_by(|a, b| block(a.0) == block(b.0)) {
        let b = block(run[0].0);
        if keep.has_block(b) {
            counts.push((b as u32, run.len() as u32));
        }
        for (within, &(i, j)) in run.iter().enumerate() {
            if keep.has(i) || keep.has(j) {
                links.list.push(i, j, state(i, j));
                links.ids.push(within as u32);
            }
        }
    }
    links.total = chosen.total;
    links.block_counts = Some(counts);
    links.add_to(sim, part)
}

/// The first and last `protocol.grip_layers` segments of every row, tagged
/// "grip"; returns (left, right) element ids.
fn set_grips(sim: &mut Simulation, cfg: &RunConfig, g: &Geometry, keep: &Keep) -> (Vec<usize>, Vec<usize>) {
    let layers = cfg.protocol.grip_layers as usize;
    let (rows, per_row) = (g.rows, g.per_row);
    let left: Vec<usize> = (0..rows).flat_map(|r| (0..layers).map(move |p| element_id(rows, r, p))).collect();
    let right: Vec<usize> =
        (0..rows).flat_map(|r| (per_row - layers..per_row).map(move |p| element_id(rows, r, p))).collect();
    let grip = sim.elements.intern_tag("grip");
    // The kept elements are stored in id order.
    let stored: Vec<usize> = (0..rows * per_row).filter(|&id| keep.has(id)).collect();
    for &k in left.iter().chain(&right) {
        if let Ok(l) = stored.binary_search(&k) {
            sim.elements.tag[l] = grip;
        }
    }
    (left, right)
}

/// Refuses a time step at or above the stability limit of the parameters.
fn check_time_step(cfg: &RunConfig, params: &ModelParams) -> Result<(), ConfigError> {
    let (limit, mode) = params.stability_limit_fs();
    let dt = cfg.protocol.dt_fs;
    if dt < limit {
        return Ok(());
    }
    Err(ConfigError {
        key: "protocol.dt_fs".into(),
        msg: format!("{dt} fs is at or above the stability limit of these parameters, {limit:.3} fs = {mode}; allowed < {limit:.3} fs"),
    })
}

/// Refuses rows closer than two radii plus 2 Å, where the walls of
/// neighbouring tubes would overlap (the vdW gap is about 3.4 Å).
fn check_spacing(cfg: &RunConfig, params: &ModelParams) -> Result<(), ConfigError> {
    let (r0, r) = (cfg.bundle.spacing_a, params.segment.radius_a);
    if r0 >= 2.0 * r + 2.0 {
        return Ok(());
    }
    Err(ConfigError {
        key: "bundle.spacing_a".into(),
        msg: format!(
            "{r0} Å puts the walls of tubes of radius {r:.3} Å within {:.2} Å of each other; allowed ≥ 2R + 2 Å = {:.2} Å{}",
            r0 - 2.0 * r,
            2.0 * r + 2.0,
            crate::config::set_spacing(params, cfg.model.vdw)
                .map_or(" (cnt-calib's table gives the tubes' equilibrium distance)".into(), |(d, key)| format!(
                    " (the parameter file's {key}, the equilibrium of two tubes under this set, is {d:.3} Å)"
                ))
        ),
    })
}

/// Refuses rows so far apart that the vdW law never reaches from one to the
/// next: the "bundle" would be separate tubes.
fn check_rows_within_reach(cfg: &RunConfig, params: &ModelParams, vdw: &VdwLaw) -> Result<(), ConfigError> {
    let (r0, cut) = (cfg.bundle.spacing_a, vdw.cutoff_a());
    if r0 < cut {
        return Ok(());
    }
    Err(ConfigError {
        key: "bundle.spacing_a".into(),
        msg: format!(
            "{r0} Å is beyond the vdW law's cutoff of {cut} Å, so neighbouring rows never interact; allowed below {cut} Å{}",
            crate::config::set_spacing(params, cfg.model.vdw)
                .map_or(String::new(), |(d, key)| format!(" (the parameter file's {key} is {d:.3} Å)"))
        ),
    })
}

/// Refuses a time step the dashpot cannot take. Stepped explicitly, the
/// dashpots on an element damp its velocity relative to its N partners at
/// a rate of up to 2cN/m (the largest eigenvalue of c times the partner
/// graph's Laplacian over m is at most twice the largest degree), and the
/// step is stable below 2 over that rate: Δt < m/(cN). N is counted from
/// the rows' axes: a row at lateral distance d holds 2√(r_c² − d²)/T + 1
/// segments within the cutoff r_c.
fn check_dashpot_step(cfg: &RunConfig, params: &ModelParams, g: &Geometry, cutoff_a: f64) -> Result<(), ConfigError> {
    let c = cfg.model.viscous_c;
    if c == 0.0 {
        return Ok(());
    }
    let t = params.segment.length_a;
    let partners = |(y, z): (f64, f64)| -> f64 {
        let lateral = g.hex.iter().map(|&(y2, z2, _)| (y2 - y).hypot(z2 - z)).filter(|&d| d > 1e-9 && d < cutoff_a);
        lateral.map(|d| 2.0 * (cutoff_a * cutoff_a - d * d).sqrt() / t + 1.0).sum()
    };
    let n = g.hex.iter().map(|&(y, z, _)| partners((y, z))).fold(0.0, f64::max);
    let limit = params.segment.mass / (c * n);
    let dt = cfg.protocol.dt_fs;
    if n == 0.0 || dt < limit {
        return Ok(());
    }
    Err(ConfigError {
        key: "protocol.dt_fs".into(),
        msg: format!(
            "{dt} fs is at or above the dashpot's stability limit, m/(cN) = {limit:.3} fs with model.viscous_c = {c} eV·fs/Å² and up to N = {n:.0} partners within the vdW cutoff; allowed < {limit:.3} fs"
        ),
    })
}

/// Assembles the bundle and its simulation.
pub fn build(cfg: &RunConfig, params: &ModelParams) -> Result<Bundle, ConfigError> {
    build_kept(cfg, params, &Keep::All, (1, 1)).map(|(b, _)| b)
}

/// One rank's part of the bundle [`build`] makes, for a run shared between
/// `ranks` processes in slabs along the bundle axis with equal numbers of
/// element blocks: the elements of its blocks, the bonds and cross-links
/// touching them (the same, with the same random draws, as in the whole
/// bundle), and what [`Simulation::adopt_part`] needs to set up the rest.
/// Every rank computes the block centroids of the whole bundle (one per 64
/// elements) and replays its cross-link draw for the links it needs (one
/// bit per face-to-face pair while drawing), and stores only its part;
/// the links are numbered within their first element's block until
/// [`Simulation::adopt_part`] adds the ranks' counts up.
pub fn build_part(
    cfg: &RunConfig,
    params: &ModelParams,
    rank: usize,
    ranks: usize,
) -> Result<(Bundle, Part), ConfigError> {
    let share = (crate::ranks::ranks_here(ranks), ranks);
    cfg.validate_share(share.0, share.1)?;
    let g = Geometry::new(cfg);
    let n = g.rows * g.per_row;
    let centroids: Vec<Vec3> = (0..n.div_ceil(dem_core::BLOCK_ELEMENTS))
        .map(|b| {
            let ids = b * dem_core::BLOCK_ELEMENTS..((b + 1) * dem_core::BLOCK_ELEMENTS).min(n);
            let len = ids.len() as f64;
            ids.map(|id| g.element(id, params).pos).sum::<Vec3>() / len
        })
        .collect();
    let slabs = Slabs::balanced_centroids(&centroids, 0, ranks);
    let owner: Vec<u32> = centroids.iter().map(|c| slabs.owner(c) as u32).collect();
    let keep = Keep::Rank { owner: owner.clone(), rank: rank as u32 };
    let (bundle, lists) = build_kept(cfg, params, &keep, share)?;
    let part = Part {
        n_global: n,
        block_owner: owner,
        bond_ids: lists.ids,
        bond_totals: lists.totals,
        block_counts: lists.block_counts,
        total_mass: bundle.layout.total_mass,
        decomposition: Box::new(slabs),
    };
    Ok((bundle, part))
}

/// The bundle's elements that `keep` takes, with the bonds touching them,
/// for a run of which `share` = (ranks here, ranks) runs on this machine.
fn build_kept(
    cfg: &RunConfig,
    params: &ModelParams,
    keep: &Keep,
    share: (usize, usize),
) -> Result<(Bundle, PartLists), ConfigError> {
    cfg.validate_share(share.0, share.1)?;
    check_time_step(cfg, params)?;
    check_spacing(cfg, params)?;
    let g = Geometry::new(cfg);
    let chosen = place_crosslinks(cfg, &g, keep)?;
    let vdw = vdw_law(cfg, params)?;
    check_rows_within_reach(cfg, params, &vdw)?;
    check_dashpot_step(cfg, params, &g, vdw.cutoff_a())?;
    let mut sim = Simulation::new(g.elements(params, keep), step_params(cfg, params, &vdw));
    let slots = add_slots(&mut sim);
    let dashpot = ViscousParams { c_ev_fs_per_a2: cfg.model.viscous_c, c_rot_ev_fs: cfg.model.viscous_c_rot };
    sim.set_pair_law(Box::new(VdwDashpotLaw::new(vdw, dashpot, slots.vdw, different_groups)))
        .expect("the list cutoff is the law's");
    let mut part = PartLists::default();
    let (bonds, n_bonds) = add_tube_bonds(&mut sim, (cfg, params, &g, keep), &mut part, &chosen.pairs, slots.modes);
    let (ends, n_ends) = add_end_contacts(&mut sim, (params, &g, keep), &mut part, slots.end);
    let xl = (crosslink_params(cfg, params), slots.link);
    let links = add_crosslinks(&mut sim, (params, &g, keep), &mut part, xl, &chosen);
    let (grip_left, grip_right) = set_grips(&mut sim, cfg, &g, keep);
    let (n_ff, n_vdw) = link_bases(cfg, &g);
    let (t, r0) = (params.segment.length_a, cfg.bundle.spacing_a);
    // Summed in id order over the whole bundle, as the whole build's elements are.
    let total_mass = (0..g.rows * g.per_row).map(|id| g.element(id, params).mass).sum();
    let layout = Layout {
        tubes_per_side: cfg.bundle.tubes_per_side,
        rows: g.rows,
        per_row: g.per_row,
        tubes: g.tubes,
        row_yz: g.hex.iter().map(|h| (h.0, h.1)).collect(),
        adjacent_rows: g.adjacent.clone(),
        segment_length_a: t,
        radius_a: params.segment.radius_a,
        stress_area_a2: 0.75 * 3f64.sqrt() * g.rows as f64 * r0 * r0,
        nominal_length_a: g.per_row as f64 * t,
        n_face_to_face: n_ff,
        n_vdw_paper: n_vdw,
        crosslinks: chosen.total,
        bonds: n_bonds,
        end_contacts: n_ends,
        total_mass,
        grip_left,
        grip_right,
        segments_per_tube: g.s,
        row_offset: g.offset,
        row_first_tube: g.first_tube,
    };
    Ok((Bundle { sim, layout, sets: Sets { bonds, ends, links } }, part))
}

/// The links' law parameters: the calibrated k_s and f_c with the run's α,
/// β and stiffness reading (the one place they are combined; forks compare
/// against the same numbers).
pub fn crosslink_params(cfg: &RunConfig, params: &ModelParams) -> CrosslinkParams {
    let c = &cfg.crosslinks;
    let f = c.stiffness.factor();
    let base = params.crosslink;
    CrosslinkParams {
        alpha: c.alpha,
        beta: c.beta,
        k_shear_ev_per_a2: f * base.k_shear_ev_per_a2,
        k_normal_ev_per_a2: f * base.k_normal_ev_per_a2,
        ..base
    }
}

/// The bundle as a [`Specimen`]: the layout and bond lists of [`build`],
/// without the simulation (the protocol owns that).
pub struct BundleSpecimen {
    /// Geometry and counts.
    pub layout: Layout,
    /// The bond lists.
    pub sets: Sets,
    /// Row spacing, Å (the slip vector's neighbourhood is 1.25 of it).
    pub spacing_a: f64,
}

impl Specimen for BundleSpecimen {
    fn grips(&self) -> [&[usize]; 2] {
        [&self.layout.grip_left, &self.layout.grip_right]
    }

    fn probes(&self) -> Vec<usize> {
        self.layout.probes()
    }

    /// Mean over rows of (x_last − x_first) + T.
    fn gauge_length_a(&self, view: &View) -> f64 {
        let l = &self.layout;
        let x = |g: usize| view.elements.pos[view.index(g)].x;
        let span: f64 = (0..l.rows).map(|r| x(l.id(r, l.per_row - 1)) - x(l.id(r, 0))).sum();
        span / l.rows as f64 + l.segment_length_a
    }

    fn nominal_length_a(&self) -> f64 {
        self.layout.nominal_length_a
    }

    fn section_area_a2(&self) -> f64 {
        self.layout.stress_area_a2
    }

    fn slip_range_a(&self) -> f64 {
        1.25 * self.spacing_a
    }

    fn links(&self) -> Option<usize> {
        Some(self.sets.links.into())
    }

    fn element_shape(&self) -> (f64, f64) {
        (self.layout.segment_length_a, self.layout.radius_a)
    }

    fn labels(&self) -> Vec<(&'static str, Vec<i32>)> {
        let l = &self.layout;
        self.labels_of(&(0..l.rows * l.per_row).collect::<Vec<_>>())
    }

    fn labels_of(&self, ids: &[usize]) -> Vec<(&'static str, Vec<i32>)> {
        let l = &self.layout;
        vec![
            ("tube", ids.iter().map(|&i| l.tube_of(i) as i32).collect()),
            ("row", ids.iter().map(|&i| l.row_of(i) as i32).collect()),
            ("index", ids.iter().map(|&i| l.index_of(i) as i32).collect()),
        ]
    }

    /// The intra-tube bonds (axial force; 0 for EVM bonds) and intact links
    /// (shear force) whose first element is this rank's: rows are the
    /// bonds' places in the normal, then the weakened list, then the links.
    fn own_chains(&self, sim: &Simulation) -> OwnChains {
        let el = &sim.elements;
        let chain = |i: usize, j: usize, force_ev_per_a: f64, kind: i32| Chain { i, j, force_ev_per_a, kind };
        let mut chains: Vec<(u64, Chain)> = own_bonds(sim, self.sets.bonds)
            .into_iter()
            .map(|(k, i, j, f)| (k, chain(i, j, f.unwrap_or(0.0), 0)))
            .collect();
        let base = self.sets.bonds.ids().iter().map(|&k| sim.intact_bonds(k) as u64).sum::<u64>();
        let links = sim.bonds(self.sets.links);
        for (m, (&(i, j), st)) in links.pairs().iter().zip(links.states()).enumerate() {
            let (i, j) = (i as usize, j as usize);
            if sim.is_own(i) {
                let o = dem_contacts::crosslink(&links.law.params, st, &el.state(i), &el.state(j));
                chains.push((base + sim.bond_index(self.sets.links.into(), m) as u64, chain(i, j, o.shear_force, 1)));
            }
        }
        OwnChains { chains, rows: base + sim.intact_bonds(self.sets.links) as u64 }
    }

    fn counts(&self) -> Counts {
        Counts { tubes: self.layout.tubes, crosslinks: self.layout.crosslinks, link_sites: self.layout.n_face_to_face }
    }

    /// Tube strain is the four bond modes' energy.
    fn energies_ev(&self, sim: &Simulation) -> [f64; 5] {
        let l = &sim.ledger;
        let strain = [slot::STRETCH, slot::SHEAR, slot::BEND, slot::TWIST].iter().map(|s| l.potential_of(s)).sum();
        [strain, l.potential_of(slot::CROSSLINK), l.potential_of(slot::VDW), l.potential_of(slot::END), l.kinetic()]
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// The axial force of bond (i, j) of `list` with state `st`, eV/Å (the
/// pull on i along i's axis).
fn axial_force(list: &BondList<ParallelBondLaw>, st: &ParallelBondState, el: &Elements, i: usize, j: usize) -> f64 {
    let o = dem_contacts::parallel_bond(&list.law.params, st, &el.state(i), &el.state(j));
    o.forces.force_i.dot(&(el.orient[i] * Vec3::x()))
}

/// The intra-tube bonds this rank stores whose first element is its own,
/// from its storage: each bond's index in the whole run's normal list
/// followed by its weakened list, its elements' local indices, and its
/// axial force (eV/Å, tension > 0: the pull on i along i's axis; None for
/// EVM bonds, which have no such evaluation here).
pub fn own_bonds(sim: &Simulation, bonds: TubeBonds) -> Vec<(u64, usize, usize, Option<f64>)> {
    let (mut out, mut base) = (Vec::new(), 0);
    let mut add = |set: usize, pairs: &[(u32, u32)], force: &dyn Fn(usize, usize, usize) -> Option<f64>| {
        for (m, &(i, j)) in pairs.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            if sim.is_own(i) {
                out.push((base + sim.bond_index(set, m) as u64, i, j, force(m, i, j)));
            }
        }
        base += sim.intact_bonds(set) as u64;
    };
    match bonds {
        TubeBonds::Parallel { normal, weakened } => {
            for id in [normal, weakened] {
                let list = sim.bonds(id);
                let force = |m: usize, i, j| Some(axial_force(list, &list.states()[m], &sim.elements, i, j));
                add(id.into(), list.pairs(), &force);
            }
        }
        TubeBonds::Evm { normal, weakened } => {
            for id in [normal, weakened] {
                add(id.into(), sim.bonds(id).pairs(), &|_, _, _| None);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The replayed draw gives, for any set of needed candidates, the needed
    /// ones among the first `m` places of the shuffled array.
    #[test]
    fn the_replayed_draw_is_the_shuffles_first_places() {
        let sets: [fn(u32) -> bool; 3] = [|k| k % 3 == 0, |k| k < 50, |_| true];
        for (n, m, seed) in [(1, 1, 0), (10, 3, 1), (1000, 140, 7), (5000, 4999, 3), (5000, 0, 2), (777, 777, 5)] {
            let mut all: Vec<u32> = (0..n).collect();
            all.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
            for needed in sets {
                let mut want: Vec<u32> = all[..m as usize].iter().copied().filter(|&k| needed(k)).collect();
                let mut got = drawn_among(n, m, &mut ChaCha8Rng::seed_from_u64(seed), needed);
                want.sort_unstable();
                got.sort_unstable();
                assert_eq!(got, want, "n {n}, m {m}, seed {seed}");
            }
        }
    }
}
