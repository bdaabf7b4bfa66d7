//! Parallel bond between consecutive segments of a tube, in a total-strain,
//! potential form.
//!
//! At creation each element stores the bond's interface point in its own
//! body frame (`anchor_i`, `anchor_j`, the midpoint of the two centres) and
//! the rest relative rotation. With R_i, R_j the current rotations:
//!
//! * gap   δ = R_iᵀ [(x_j + R_j a_j) − (x_i + R_i a_i)]   (zero at rest)
//! * twist/bend  θ = log(R_iᵀ R_j C), C = (R_iᵀ R_j)⁻¹ at rest
//!
//! both in element i's body frame (x = tube axis), and
//!
//!   U = ½k_n δ_x² + ½k_s(δ_y² + δ_z²) + ½k_t θ_x² + ½k_b(θ_y² + θ_z²),
//!
//! with k_n = EA/T, k_s = GA/T, k_b = EI/T, k_t = GJ/T. Forces and torques
//! are its exact gradient; both measures are invariant under a rigid motion
//! of the pair, so the law is objective for any rotation.

use dem_core::{BodyState, PairForces, Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::so3;
use crate::units::GPA_IN_EV_PER_A3;

/// Cross-section of the bond (the CNT wall annulus by default).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondSection {
    /// Area A, Å².
    pub area_a2: f64,
    /// Second moment of area I, Å⁴.
    pub inertia_a4: f64,
    /// Polar moment J, Å⁴.
    pub polar_a4: f64,
    /// Outer fibre radius used for peak bending/torsion stress, Å.
    pub outer_radius_a: f64,
}

impl Default for BondSection {
    /// (10,10) wall annulus: R = 6.78 Å, wall 3.35 Å: A = 142.7 Å², I = 3480 Å⁴, J = 2I.
    fn default() -> Self {
        Self { area_a2: 142.7, inertia_a4: 3480.0, polar_a4: 6960.0, outer_radius_a: 6.78 + 1.675 }
    }
}

/// Optional strength that makes a bond breakable (bonded-particle model).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BondStrength {
    /// Tensile strength σ_c: breaks when F_n/A + |M_b| R/I ≥ σ_c, GPa.
    pub tensile_gpa: f64,
    /// Shear strength τ_c: breaks when |F_s|/A + |M_t| R/J ≥ τ_c, GPa.
    pub shear_gpa: f64,
}

/// Parallel-bond parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParallelBondParams {
    /// Axial stiffness EA/T, eV/Å².
    pub k_axial_ev_per_a2: f64,
    /// Shear stiffness GA/T, eV/Å².
    pub k_shear_ev_per_a2: f64,
    /// Bending stiffness EI/T, eV/rad².
    pub k_bend_ev_per_rad2: f64,
    /// Twist stiffness GJ/T, eV/rad².
    pub k_twist_ev_per_rad2: f64,
    /// Section (for stresses).
    pub section: BondSection,
    /// Strength; `None` (default) = unbreakable.
    pub strength: Option<BondStrength>,
}

impl ParallelBondParams {
    /// Stiffnesses from Young's modulus E and shear modulus G (GPa), the
    /// section and the segment length T (Å).
    pub fn from_moduli(e_gpa: f64, g_gpa: f64, section: BondSection, segment_length_a: f64) -> Self {
        let e = e_gpa * GPA_IN_EV_PER_A3;
        let g = g_gpa * GPA_IN_EV_PER_A3;
        let t = segment_length_a;
        Self {
            k_axial_ev_per_a2: e * section.area_a2 / t,
            k_shear_ev_per_a2: g * section.area_a2 / t,
            k_bend_ev_per_rad2: e * section.inertia_a4 / t,
            k_twist_ev_per_rad2: g * section.polar_a4 / t,
            section,
            strength: None,
        }
    }
}

impl Default for ParallelBondParams {
    /// The paper's (10,10) values: E = 1029 GPa, G = 459 GPa, wall annulus, T = 13.56 Å
    /// (k_n A = 67.6 eV/Å², k_s A = 30.2 eV/Å², EI/T = 1648 eV, GJ/T = 1471 eV).
    fn default() -> Self {
        Self::from_moduli(1029.0, 459.0, BondSection::default(), 13.56)
    }
}

/// Reference state of one bond, fixed at creation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParallelBondState {
    /// Interface point in i's body frame, Å.
    pub anchor_i: Vec3,
    /// Interface point in j's body frame, Å.
    pub anchor_j: Vec3,
    /// Inverse of the rest relative rotation R_iᵀR_j.
    pub rest_inv: Quat,
}

impl ParallelBondState {
    /// An unstrained bond at the present states, interface at the midpoint of the centres.
    pub fn new(a: &BodyState, b: &BodyState) -> Self {
        let mid = 0.5 * (a.pos + b.pos);
        Self {
            anchor_i: a.orient.inverse_transform_vector(&(mid - a.pos)),
            anchor_j: b.orient.inverse_transform_vector(&(mid - b.pos)),
            rest_inv: (a.orient.inverse() * b.orient).inverse(),
        }
    }
}

/// Bond energy by mode, eV.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BondEnergy {
    /// Axial stretch, eV.
    pub stretch: f64,
    /// Shear, eV.
    pub shear: f64,
    /// Bending, eV.
    pub bend: f64,
    /// Twist, eV.
    pub twist: f64,
}

impl BondEnergy {
    /// Sum of the modes, eV.
    pub fn total(&self) -> f64 {
        self.stretch + self.shear + self.bend + self.twist
    }
}

/// Result of one parallel-bond evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParallelBondOut {
    /// Forces and torques.
    pub forces: PairForces,
    /// Energy by mode, eV.
    pub energy: BondEnergy,
    /// Interface gap in i's body frame (x axial, y and z shear), Å.
    pub gap_a: Vec3,
    /// Relative rotation vector in i's body frame (x twist, y and z bend), rad.
    pub rotation_rad: Vec3,
    /// True if a strength is set and reached.
    pub broken: bool,
}

impl ParallelBondOut {
    /// Peak normal stress (tension positive) and peak shear stress on the
    /// bond cross-section, both eV/Å³ (×160.2 for GPa). Computed on demand,
    /// because the step loop needs it only when a strength is set.
    pub fn peak_stress_ev_per_a3(&self, p: &ParallelBondParams) -> (f64, f64) {
        let (d, th) = (&self.gap_a, &self.rotation_rad);
        let sec = &p.section;
        let bend_moment = p.k_bend_ev_per_rad2 * th.yz().norm();
        let sigma = p.k_axial_ev_per_a2 * d.x / sec.area_a2 + bend_moment * sec.outer_radius_a / sec.inertia_a4;
        let tau = p.k_shear_ev_per_a2 * d.yz().norm() / sec.area_a2
            + (p.k_twist_ev_per_rad2 * th.x).abs() * sec.outer_radius_a / sec.polar_a4;
        (sigma, tau)
    }
}

/// Evaluates the parallel bond between i (`a`) and j (`b`).
pub fn parallel_bond(p: &ParallelBondParams, s: &ParallelBondState, a: &BodyState, b: &BodyState) -> ParallelBondOut {
    // Rotation matrices once; five products below.
    let rot_i = a.orient.to_rotation_matrix();
    let rot_i = rot_i.matrix();
    let ri = rot_i * s.anchor_i;
    let rj = b.orient.to_rotation_matrix().matrix() * s.anchor_j;
    let gap_w = (b.pos + rj) - (a.pos + ri);
    let d = rot_i.tr_mul(&gap_w);
    let kd = Vec3::new(p.k_axial_ev_per_a2 * d.x, p.k_shear_ev_per_a2 * d.y, p.k_shear_ev_per_a2 * d.z);
    let g = rot_i * kd; // ∂U/∂x_j, world
    let q_rel = a.orient.inverse() * b.orient * s.rest_inv;
    let th = so3::log(&q_rel);
    let kt = Vec3::new(p.k_twist_ev_per_rad2 * th.x, p.k_bend_ev_per_rad2 * th.y, p.k_bend_ev_per_rad2 * th.z);
    let m = rot_i * so3::inv_left_jacobian_t_mul(&th, &kt);
    let forces =
        PairForces { force_i: g, force_j: -g, torque_i: (gap_w + ri).cross(&g) + m, torque_j: -rj.cross(&g) - m };
    let energy = BondEnergy {
        stretch: 0.5 * p.k_axial_ev_per_a2 * d.x * d.x,
        shear: 0.5 * p.k_shear_ev_per_a2 * (d.y * d.y + d.z * d.z),
        bend: 0.5 * p.k_bend_ev_per_rad2 * (th.y * th.y + th.z * th.z),
        twist: 0.5 * p.k_twist_ev_per_rad2 * th.x * th.x,
    };
    let mut out = ParallelBondOut { forces, energy, gap_a: d, rotation_rad: th, broken: false };
    if let Some(st) = p.strength {
        let (sigma, tau) = out.peak_stress_ev_per_a3(p);
        out.broken = sigma >= st.tensile_gpa * GPA_IN_EV_PER_A3 || tau >= st.shear_gpa * GPA_IN_EV_PER_A3;
    }
    out
}
