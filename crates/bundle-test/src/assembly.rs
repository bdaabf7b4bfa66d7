//! Bundle assembly: hexagonal rows of tubes laid end to end, their bonds,
//! end contacts and cross-links, and the pair law between rows.

use cnt_calib::ModelParams;
use dem_contacts::adapters::{CrosslinkLaw, EndContactLaw, EvmBondLaw, ModeSlots, ParallelBondLaw};
use dem_contacts::vdw_aniso::{Lanes, LanesOut, LANES};
use dem_contacts::{
    vdw_iso, viscous, viscous_relative, AnisoVdwLaw, CrosslinkParams, CrosslinkState, EndContactParams, EvmState,
    IsoVdwParams, ParallelBondParams, ParallelBondState, ViscousParams,
};
use dem_core::interaction::eval_listed_in_runs;
use dem_core::{
    body_x_axis, BodyState, BondLaw, BondList, ElementInit, Elements, Energies, PairForces, PairLaw, PairOut, PairSink,
    Quat, RotationScheme, Simulation, StepParams, Vec3,
};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{choice_name, BondChoice, ConfigError, LinkBasis, LinkProfile, RunConfig, Stagger, VdwChoice};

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

/// The vdW law between rows.
// One per simulation: a box would only add a pointer to follow per kernel call.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum VdwLaw {
    /// Anisotropic (paper or fitted set), prepared.
    Aniso(AnisoVdwLaw),
    /// Isotropic.
    Iso(IsoVdwParams),
}

impl VdwLaw {
    /// Cutoff on the centre distance, Å.
    pub fn cutoff_a(&self) -> f64 {
        match self {
            VdwLaw::Aniso(p) => p.params.cutoff_a,
            VdwLaw::Iso(p) => p.cutoff_a,
        }
    }
}

/// vdW contact plus viscous damping between segments of different rows.
pub struct InterRowLaw {
    /// vdW law.
    pub vdw: VdwLaw,
    /// Dashpot.
    pub viscous: ViscousParams,
    /// Ledger slot of the vdW energy.
    pub slot: usize,
    /// World axis of every element at the last [`PairLaw::prepare`] (unit);
    /// one quaternion-to-axis conversion per element instead of one per pair.
    axes: Vec<Vec3>,
}

impl InterRowLaw {
    /// The law with an empty axis cache (filled by [`PairLaw::prepare`]).
    pub fn new(vdw: VdwLaw, viscous: ViscousParams, slot: usize) -> Self {
        Self { vdw, viscous, slot, axes: Vec::new() }
    }

    /// World axis of element k (unit), as a function of k: from the cache
    /// [`PairLaw::prepare`] filled, or computed when this element set was
    /// never prepared (the same numbers). The check is made once here,
    /// not per pair.
    #[inline]
    fn axis_fn<'a>(&'a self, el: &'a Elements) -> impl Fn(usize) -> Vec3 + 'a {
        let cached = self.axes.len() == el.len();
        move |k| if cached { self.axes[k] } else { body_x_axis(&el.orient[k]) }
    }
}

impl PairLaw for InterRowLaw {
    fn is_candidate(&self, el: &Elements, i: usize, j: usize) -> bool {
        el.row[i] != el.row[j]
    }

    fn prepare(&mut self, el: &Elements) {
        if matches!(self.vdw, VdwLaw::Aniso(_)) {
            self.axes.clear();
            self.axes.extend(el.orient.iter().map(body_x_axis));
        }
    }
    fn eval(&self, el: &Elements, i: usize, j: usize, e: &mut Energies, out: &mut PairOut) {
        let (a, b) = (el.state(i), el.state(j));
        let (cons, u) = match &self.vdw {
            VdwLaw::Aniso(p) => p.eval(&a, &b),
            VdwLaw::Iso(p) => vdw_iso(p, &a, &b),
        };
        e[self.slot] += u;
        out.cons = cons;
        if self.viscous.c_ev_fs_per_a2 > 0.0 || self.viscous.c_rot_ev_fs > 0.0 {
            out.diss = viscous(&self.viscous, &a, &b).0;
        }
    }

    fn eval_many(&self, el: &Elements, pairs: &[(u32, u32)], e: &mut Energies, out: &mut [PairOut]) {
        let VdwLaw::Aniso(p) = &self.vdw else {
            for (&(i, j), o) in pairs.iter().zip(out.iter_mut()) {
                *o = PairOut::ZERO;
                self.eval(el, i as usize, j as usize, e, o);
            }
            return;
        };
        // Groups of LANES through the multi-lane kernel, read straight from
        // the element arrays; a short last group repeats its final pair and
        // drops the copies. Energy is added in pair order, as eval would.
        let damped = self.viscous.c_ev_fs_per_a2 > 0.0 || self.viscous.c_rot_ev_fs > 0.0;
        let axis = self.axis_fn(el);
        for (group, outs) in pairs.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let mut x = Lanes::<LANES>::default();
            for k in 0..LANES {
                let (i, j) = group[k.min(group.len() - 1)];
                let (i, j) = (i as usize, j as usize);
                x.set(k, &(el.pos[j] - el.pos[i]), &axis(i), &axis(j));
            }
            let f = p.eval_soa(&x);
            for (k, (&(i, j), o)) in group.iter().zip(outs.iter_mut()).enumerate() {
                e[self.slot] += f.energy_ev[k];
                o.cons = f.forces(k);
                o.diss = if damped {
                    let (i, j) = (i as usize, j as usize);
                    viscous_relative(&self.viscous, &(el.vel[i] - el.vel[j]), &(el.omega[i] - el.omega[j])).0
                } else {
                    PairForces::ZERO
                };
            }
        }
    }

    fn eval_listed(
        &self,
        el: &Elements,
        pairs: &[(u32, u32)],
        local: &[(u16, u16)],
        cut2_a2: f64,
        e: &mut Energies,
        sink: &mut PairSink,
    ) {
        let VdwLaw::Aniso(p) = &self.vdw else {
            return eval_listed_in_runs(self, el, pairs, local, cut2_a2, e, sink);
        };
        // One pass: each pair within the cutoff goes straight into the next
        // lane (its offset computed once, for the test and the kernel), and
        // each lane's forces straight into the sink, with no per-pair record
        // in between. Same arithmetic in the same order as eval_many, so the
        // same bits.
        let (damped, rot_damped) = (self.viscous.c_ev_fs_per_a2 > 0.0, self.viscous.c_rot_ev_fs > 0.0);
        let axis = self.axis_fn(el);
        let mut f = LanesOut::<LANES>::default();
        let mut flush =
            |x: &Lanes<LANES>, ids: &[(usize, usize)], lids: &[(u16, u16)], e: &mut Energies, sink: &mut PairSink| {
                p.eval_soa_into(x, &mut f);
                for (k, (&(i, j), &lij)) in ids.iter().zip(lids).enumerate() {
                    e[self.slot] += f.energy_ev[k];
                    if rot_damped {
                        let diss =
                            viscous_relative(&self.viscous, &(el.vel[i] - el.vel[j]), &(el.omega[i] - el.omega[j])).0;
                        sink.add(lij, &PairOut { cons: f.forces(k), diss });
                    } else {
                        // viscous_relative's force, without its torques (zero here).
                        let diss = damped.then(|| -(el.vel[i] - el.vel[j]) * self.viscous.c_ev_fs_per_a2);
                        sink.add_without_diss_torque(lij, &f.forces(k), diss.as_ref());
                    }
                }
            };
        // Two lane buffers: a full buffer goes to the kernel only once the
        // next one is full, so its wide loads do not meet the fill's scalar
        // stores still in flight (4–6 % off the step). Flushed in fill order,
        // so the sums get the same terms in the same order.
        let mut x = [Lanes::<LANES>::default(); 2];
        let mut ids = [[(0usize, 0usize); LANES]; 2];
        let mut lids = [[(0u16, 0u16); LANES]; 2];
        let (mut cur, mut pending) = (0, false);
        let mut len = 0;
        // The list runs by i: i's position and axis are read once per run.
        let (mut last_i, mut pos_i, mut axis_i) = (usize::MAX, Vec3::zeros(), Vec3::zeros());
        for (&(i, j), &lij) in pairs.iter().zip(local) {
            let (i, j) = (i as usize, j as usize);
            if i != last_i {
                (last_i, pos_i, axis_i) = (i, el.pos[i], axis(i));
            }
            let r = el.pos[j] - pos_i;
            if r.norm_squared() < cut2_a2 {
                x[cur].set(len, &r, &axis_i, &axis(j));
                ids[cur][len] = (i, j);
                lids[cur][len] = lij;
                len += 1;
                if len == LANES {
                    if pending {
                        flush(&x[1 - cur], &ids[1 - cur], &lids[1 - cur], e, sink);
                    }
                    pending = true;
                    cur = 1 - cur;
                    len = 0;
                }
            }
        }
        if pending {
            flush(&x[1 - cur], &ids[1 - cur], &lids[1 - cur], e, sink);
        }
        if len > 0 {
            // The lanes past the last pair repeat it; their results are dropped.
            let (i, j) = ids[cur][len - 1];
            for k in len..LANES {
                x[cur].set(k, &(el.pos[j] - el.pos[i]), &axis(i), &axis(j));
            }
            flush(&x[cur], &ids[cur][..len], &lids[cur][..len], e, sink);
        }
    }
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
}

impl Layout {
    /// Element id of segment `p` of row `r`.
    pub fn id(&self, r: usize, p: usize) -> usize {
        element_id(self.rows, r, p)
    }
}

/// Element id of segment `p` of row `r` in a bundle of `rows` rows.
///
/// Numbered slab by slab along the bundle axis (segment-major), so that a
/// segment's vdW partners have nearby ids: the step loop's chunks then touch
/// few elements each (memory, cache) instead of a stretch of every row.
pub fn element_id(rows: usize, r: usize, p: usize) -> usize {
    p * rows + r
}

/// Bond-set indices in the simulation.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct Sets {
    /// Intra-tube bonds.
    pub bonds: usize,
    /// Weakened intra-tube bonds (cross-linked segments).
    pub bonds_weak: usize,
    /// End contacts.
    pub ends: usize,
    /// Cross-links.
    pub links: usize,
}

/// An assembled bundle.
pub struct Bundle {
    /// The simulation.
    pub sim: Simulation,
    /// Geometry and counts.
    pub layout: Layout,
    /// Bond-set indices.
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

/// Bonds between consecutive segments of the same tube, into `weakened`
/// where `split(i, j)` says so and into `normal` otherwise; returns the count.
#[allow(clippy::too_many_arguments)]
fn fill_tube_bonds<L: BondLaw>(
    sim: &Simulation,
    tube_of: &[u32],
    rows: usize,
    per_row: usize,
    split: &dyn Fn(usize, usize) -> bool,
    normal: &mut BondList<L>,
    weakened: &mut BondList<L>,
    state: fn(&BodyState, &BodyState) -> L::State,
) -> usize {
    let mut n = 0;
    for r in 0..rows {
        for p in 0..per_row - 1 {
            let (i, j) = (element_id(rows, r, p), element_id(rows, r, p + 1));
            if tube_of[i] == tube_of[j] {
                let s = state(&sim.elements.state(i), &sim.elements.state(j));
                if split(i, j) {
                    weakened.push(i, j, s);
                } else {
                    normal.push(i, j, s);
                }
                n += 1;
            }
        }
    }
    n
}

/// Assembles the bundle and its simulation.
pub fn build(cfg: &RunConfig, params: &ModelParams) -> Result<Bundle, ConfigError> {
    cfg.validate()?;
    let b = &cfg.bundle;
    let seg = &params.segment;
    let t = seg.length_a;
    let r0 = b.spacing_a;
    let hex = hex_rows(b.tubes_per_side, r0);
    let rows = hex.len();
    let s = b.segments_per_tube as usize;
    let per_row = s * b.tubes_per_row as usize;
    let offsets = row_offsets(cfg, rows);
    // Tube ids row by row (a row's first tube may be partial when offset);
    // elements are then pushed in id order, slab by slab.
    let mut tube_at = vec![0u32; rows * per_row];
    let mut tube_count = 0u32;
    for r in 0..rows {
        let mut last_piece = usize::MAX;
        for p in 0..per_row {
            let piece = (p + s - offsets[r]) / s; // 0 = a partial first tube when offset > 0
            if piece != last_piece {
                last_piece = piece;
                tube_count += 1;
            }
            tube_at[element_id(rows, r, p)] = tube_count - 1;
        }
    }
    let mut el = Elements::new();
    for p in 0..per_row {
        for (r, &(y, z, _)) in hex.iter().enumerate() {
            el.push(ElementInit {
                pos: Vec3::new(p as f64 * t, y, z),
                orient: Quat::identity(),
                mass: seg.mass,
                inertia: seg.inertia(),
                tube: tube_at[element_id(rows, r, p)],
                row: r as u32,
                index: ((p + s - offsets[r]) % s) as u32,
            });
        }
    }
    let tube_of = tube_at;
    let layout_id = |r: usize, p: usize| element_id(rows, r, p);

    // Adjacent rows and face-to-face candidates.
    let mut adjacent = Vec::new();
    for i in 0..rows {
        for j in i + 1..rows {
            let d = ((hex[i].0 - hex[j].0).powi(2) + (hex[i].1 - hex[j].1).powi(2)).sqrt();
            if (d - r0).abs() < 1e-6 * r0 {
                adjacent.push((i, j));
            }
        }
    }
    let n_ff = adjacent.len() * per_row;
    let bracket = 3 + 9 * (b.tubes_per_side as usize - 1).pow(2);
    let n_vdw = 4 * per_row * bracket;
    let c = &cfg.crosslinks;
    let basis = match c.basis {
        LinkBasis::PaperNvdw => n_vdw,
        LinkBasis::FaceToFace => n_ff,
    };
    let n_links = (c.gamma * basis as f64).round() as usize;
    let n = b.tubes_per_side as f64;
    let apothem = r0 * 3f64.sqrt() / 2.0;
    let in_shell =
        |r: usize| c.profile != LinkProfile::Shell || ((n - 1.0 - hex[r].2 as f64) * apothem) < c.shell_depth_a;
    let mut candidates: Vec<(usize, usize)> = Vec::new();
    for &(i, j) in &adjacent {
        if in_shell(i) && in_shell(j) {
            for p in 0..per_row {
                candidates.push((layout_id(i, p), layout_id(j, p)));
            }
        }
    }
    if n_links > candidates.len() {
        return Err(ConfigError {
            key: "crosslinks.gamma".into(),
            msg: format!(
                "γ = {} on the {} basis ({basis}) asks for {n_links} links, but only {} face-to-face pairs are available{}",
                c.gamma,
                choice_name(&c.basis),
                candidates.len(),
                if c.profile == LinkProfile::Shell { " in the shell" } else { "" }
            ),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
    candidates.shuffle(&mut rng);
    let mut chosen: Vec<(usize, usize)> = candidates.into_iter().take(n_links).collect();
    chosen.sort_unstable();

    // Simulation.
    let vdw = match cfg.model.vdw {
        VdwChoice::Isotropic => VdwLaw::Iso(params.vdw_isotropic),
        VdwChoice::Fitted => VdwLaw::Aniso(AnisoVdwLaw::new(&params.vdw_fitted.ok_or_else(|| ConfigError {
            key: "model.vdw".into(),
            msg: "'fitted' needs a params file with a fitted vdW set (cnt-calib --out)".into(),
        })?)),
        VdwChoice::Paper => VdwLaw::Aniso(AnisoVdwLaw::new(&params.vdw_paper)),
    };
    let step = StepParams {
        dt_fs: cfg.protocol.dt_fs,
        local_damping: cfg.protocol.local_damping,
        cutoff_a: vdw.cutoff_a(),
        skin_a: cfg.model.skin_a,
        rotation: RotationScheme::SplitRk4,
        // A chunk's pairs reach ~4 slabs past its own; at 2048 pairs that
        // overlap costs ~4.5 accumulators per element instead of 6.7 at 1024,
        // at the same speed (4096 measured 15 % slower).
        chunk: 2048,
    };
    let mut sim = Simulation::new(el, step);
    let slots = ModeSlots {
        stretch: sim.add_energy_category(slot::STRETCH),
        shear: sim.add_energy_category(slot::SHEAR),
        bend: sim.add_energy_category(slot::BEND),
        twist: sim.add_energy_category(slot::TWIST),
    };
    let s_link = sim.add_energy_category(slot::CROSSLINK);
    let s_vdw = sim.add_energy_category(slot::VDW);
    let s_end = sim.add_energy_category(slot::END);
    sim.set_pair_law(Box::new(InterRowLaw::new(
        vdw,
        ViscousParams { c_ev_fs_per_a2: cfg.model.viscous_c, c_rot_ev_fs: cfg.model.viscous_c_rot },
        s_vdw,
    )));

    let mut linked = vec![false; sim.elements.len()];
    for &(i, j) in &chosen {
        linked[i] = true;
        linked[j] = true;
    }
    let weak = c.bond_weakening;
    let n_bonds;
    let mut n_ends = 0;
    let st = |sim: &Simulation, k: usize| sim.elements.state(k);
    let (sets_bonds, sets_weak) = if cfg.model.bond == BondChoice::Evm {
        let mut normal = BondList::new("tubes", EvmBondLaw { params: params.evm_bond, slots });
        let mut weakened = BondList::new(
            "tubes_weakened",
            EvmBondLaw {
                params: dem_contacts::EvmParams {
                    b1_ev_per_a2: params.evm_bond.b1_ev_per_a2 * weak,
                    b2_ev: params.evm_bond.b2_ev * weak,
                    b3_ev: params.evm_bond.b3_ev * weak,
                    b4_ev: params.evm_bond.b4_ev * weak,
                    ..params.evm_bond
                },
                slots,
            },
        );
        let split = |i: usize, j: usize| weak < 1.0 && (linked[i] || linked[j]);
        n_bonds = fill_tube_bonds(&sim, &tube_of, rows, per_row, &split, &mut normal, &mut weakened, EvmState::new);
        (sim.add_bond_set(Box::new(normal)), sim.add_bond_set(Box::new(weakened)))
    } else {
        let base = params.parallel_bond;
        let wp = ParallelBondParams {
            k_axial_ev_per_a2: base.k_axial_ev_per_a2 * weak,
            k_shear_ev_per_a2: base.k_shear_ev_per_a2 * weak,
            k_bend_ev_per_rad2: base.k_bend_ev_per_rad2 * weak,
            k_twist_ev_per_rad2: base.k_twist_ev_per_rad2 * weak,
            ..base
        };
        let mut normal = BondList::new("tubes", ParallelBondLaw { params: base, slots });
        let mut weakened = BondList::new("tubes_weakened", ParallelBondLaw { params: wp, slots });
        let split = |i: usize, j: usize| weak < 1.0 && (linked[i] || linked[j]);
        n_bonds =
            fill_tube_bonds(&sim, &tube_of, rows, per_row, &split, &mut normal, &mut weakened, ParallelBondState::new);
        (sim.add_bond_set(Box::new(normal)), sim.add_bond_set(Box::new(weakened)))
    };
    let mut ends = BondList::new(
        "end_contacts",
        EndContactLaw {
            params: EndContactParams { k_ev_per_a2: params.parallel_bond.k_axial_ev_per_a2, rest_a: t },
            slot: s_end,
        },
    );
    for r in 0..rows {
        for p in 0..per_row - 1 {
            let (i, j) = (layout_id(r, p), layout_id(r, p + 1));
            if tube_of[i] != tube_of[j] {
                ends.push(i, j, ());
                n_ends += 1;
            }
        }
    }
    let sets_ends = sim.add_bond_set(Box::new(ends));
    let xl = crosslink_params(cfg, params);
    let mut links = BondList::new("crosslinks", CrosslinkLaw { params: xl, slot: s_link });
    for &(i, j) in &chosen {
        links.push(i, j, CrosslinkState::new(&st(&sim, i), &st(&sim, j), seg.radius_a));
    }
    let sets_links = sim.add_bond_set(Box::new(links));

    let layers = cfg.protocol.grip_layers as usize;
    let grip_left: Vec<usize> = (0..rows).flat_map(|r| (0..layers).map(move |p| layout_id(r, p))).collect();
    let grip_right: Vec<usize> =
        (0..rows).flat_map(|r| (per_row - layers..per_row).map(move |p| layout_id(r, p))).collect();
    let grip = sim.elements.intern_tag("grip");
    for &g in grip_left.iter().chain(&grip_right) {
        sim.elements.tag[g] = grip;
    }
    let layout = Layout {
        tubes_per_side: b.tubes_per_side,
        rows,
        per_row,
        tubes: tube_count as usize,
        row_yz: hex.iter().map(|h| (h.0, h.1)).collect(),
        adjacent_rows: adjacent,
        segment_length_a: t,
        radius_a: seg.radius_a,
        stress_area_a2: 0.75 * 3f64.sqrt() * rows as f64 * r0 * r0,
        nominal_length_a: per_row as f64 * t,
        n_face_to_face: n_ff,
        n_vdw_paper: n_vdw,
        crosslinks: chosen.len(),
        bonds: n_bonds,
        end_contacts: n_ends,
        total_mass: sim.elements.total_mass(),
        grip_left,
        grip_right,
    };
    Ok(Bundle {
        sim,
        layout,
        sets: Sets { bonds: sets_bonds, bonds_weak: sets_weak, ends: sets_ends, links: sets_links },
    })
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
