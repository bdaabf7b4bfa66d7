//! Cross-link contact bond between facing segments of two tubes (an
//! interstitial sp³–sp carbon bridging the walls).
//!
//! At creation the two facing surface points become anchors fixed in each
//! element's body frame, and the gap vector between them (length ≈ l0) is
//! stored in i's body frame, so the link starts unstrained. With
//! δ = R_iᵀ[(x_j + R_j a_j) − (x_i + R_i a_i)] − δ₀ split along the stored
//! contact normal ν (i's frame) into δ_n and the shear vector δ_s:
//!
//!   U = ½ β k_s |δ_s|² + ½ β k_n min(δ_n, 0)²
//!
//! (shear spring; normal spring in compression only; no tension, no moment).
//! The link breaks, irreversibly, when β k_s |δ_s| ≥ α f_c; it then reports
//! the energy it held. Torques come from the anchor lever arms: j gets
//! r_j × F_j; i gets (r_i + Δ) × F_i, where Δ is the current anchor gap.
//! A shear force between anchors Δ apart is a couple Δ × F that some body
//! must take for angular momentum to balance; the law measures the gap in
//! i's frame, so i takes it.

use dem_core::{BodyState, PairForces, Vec3};
use dem_core::{BondLaw, Elements, Energies, PairOut};
use serde::{Deserialize, Serialize};

/// Cross-link parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrosslinkParams {
    /// Shear stiffness k_s, eV/Å² (paper: 4E_b/Δx² = 1.02).
    pub k_shear_ev_per_a2: f64,
    /// Shear strength f_c, eV/Å (paper: k_s Δx = 3.82).
    pub f_c_ev_per_a: f64,
    /// Compression stiffness of the normal spring, eV/Å² (not in the
    /// paper; default equal to k_s).
    pub k_normal_ev_per_a2: f64,
    /// Strength multiplier α (paper Fig. 4b).
    pub alpha: f64,
    /// Stiffness multiplier β (paper Fig. 4c), applied to both springs.
    pub beta: f64,
}

impl Default for CrosslinkParams {
    /// The paper's values: k_s = 1.02 eV/Å², f_c = 3.82 eV/Å, α = β = 1.
    fn default() -> Self {
        Self { k_shear_ev_per_a2: 1.02, f_c_ev_per_a: 3.82, k_normal_ev_per_a2: 1.02, alpha: 1.0, beta: 1.0 }
    }
}

impl CrosslinkParams {
    /// Effective shear stiffness β k_s, eV/Å².
    pub fn k_shear_eff(&self) -> f64 {
        self.beta * self.k_shear_ev_per_a2
    }
    /// Effective strength α f_c, eV/Å.
    pub fn f_c_eff(&self) -> f64 {
        self.alpha * self.f_c_ev_per_a
    }
}

/// Reference state of one link.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrosslinkState {
    /// Anchor on i's surface, i's body frame, Å.
    pub anchor_i: Vec3,
    /// Anchor on j's surface, j's body frame, Å.
    pub anchor_j: Vec3,
    /// Rest gap vector (anchor j − anchor i) in i's body frame, Å.
    pub rest_gap_i: Vec3,
    /// Unit contact normal (from i towards j) in i's body frame.
    pub normal_i: Vec3,
}

impl CrosslinkState {
    /// Link between facing surface points of two segments of radius
    /// `radius_a` (Å): the points where the line from i's axis to j's
    /// centre, perpendicular to i's axis, meets each wall.
    pub fn new(a: &BodyState, b: &BodyState, radius_a: f64) -> Self {
        let axis = a.axis();
        let r = b.pos - a.pos;
        let perp = r - axis * axis.dot(&r);
        let nu = if perp.norm() > 1e-9 { perp.normalize() } else { axis.cross(&Vec3::x()).normalize() };
        let pi = a.pos + nu * radius_a;
        let pj = b.pos - nu * radius_a;
        Self {
            anchor_i: a.orient.inverse_transform_vector(&(pi - a.pos)),
            anchor_j: b.orient.inverse_transform_vector(&(pj - b.pos)),
            rest_gap_i: a.orient.inverse_transform_vector(&(pj - pi)),
            normal_i: a.orient.inverse_transform_vector(&nu),
        }
    }
}

/// Result of one cross-link evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrosslinkOut {
    /// Forces and torques (zero if broken).
    pub forces: PairForces,
    /// Elastic energy, eV (the energy released if `broken`).
    pub energy: f64,
    /// Shear force magnitude β k_s |δ_s|, eV/Å.
    pub shear_force: f64,
    /// Normal force (compression negative), eV/Å.
    pub normal_force: f64,
    /// True when the shear force reached α f_c now.
    pub broken: bool,
}

/// Evaluates the link between i (`a`) and j (`b`).
pub fn crosslink(p: &CrosslinkParams, s: &CrosslinkState, a: &BodyState, b: &BodyState) -> CrosslinkOut {
    let ri = a.orient * s.anchor_i;
    let rj = b.orient * s.anchor_j;
    let gap_w = (b.pos + rj) - (a.pos + ri);
    let d = a.orient.inverse_transform_vector(&gap_w) - s.rest_gap_i;
    let dn = d.dot(&s.normal_i);
    let ds = d - s.normal_i * dn;
    let ks = p.k_shear_eff();
    let kn = p.beta * p.k_normal_ev_per_a2;
    let comp = dn.min(0.0);
    let energy = 0.5 * ks * ds.norm_squared() + 0.5 * kn * comp * comp;
    let shear_force = ks * ds.norm();
    let normal_force = kn * comp;
    let broken = shear_force >= p.f_c_eff();
    if broken {
        return CrosslinkOut { forces: PairForces::ZERO, energy, shear_force, normal_force, broken };
    }
    let g = a.orient * (ds * ks + s.normal_i * normal_force); // ∂U/∂x_j, world
    let forces = PairForces { force_i: g, force_j: -g, torque_i: (gap_w + ri).cross(&g), torque_j: -rj.cross(&g) };
    CrosslinkOut { forces, energy, shear_force, normal_force, broken }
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
