//! Bond section, bond stiffnesses and cross-link constants from the
//! atomistic inputs.

use dem_contacts::{BondSection, CrosslinkParams, EvmParams, ParallelBondParams};
use serde::{Deserialize, Serialize};

use crate::CalibError;

/// Wall annulus of a tube of radius R (Å) and wall thickness t (Å):
/// A = π(R1² − R2²), I = π(R1⁴ − R2⁴)/4, J = 2I, R1,2 = R ± t/2.
pub fn annulus(radius_a: f64, wall_a: f64) -> BondSection {
    let (r1, r2) = (radius_a + wall_a / 2.0, radius_a - wall_a / 2.0);
    let pi = std::f64::consts::PI;
    let i = pi * (r1.powi(4) - r2.powi(4)) / 4.0;
    BondSection { area_a2: pi * (r1 * r1 - r2 * r2), inertia_a4: i, polar_a4: 2.0 * i, outer_radius_a: r1 }
}

/// Parallel-bond and EVM constants from E, G (GPa), section and segment length (Å).
pub fn bond_params(
    e_gpa: f64,
    g_gpa: f64,
    section: BondSection,
    segment_length_a: f64,
) -> Result<(ParallelBondParams, EvmParams), CalibError> {
    if !(e_gpa > 0.0 && e_gpa.is_finite()) {
        return Err(CalibError::input("--young", format!("E = {e_gpa} GPa; must be > 0")));
    }
    if !(g_gpa > 0.0 && g_gpa.is_finite()) {
        return Err(CalibError::input("--shear", format!("G = {g_gpa} GPa; must be > 0")));
    }
    Ok((
        ParallelBondParams::from_moduli(e_gpa, g_gpa, section, segment_length_a),
        EvmParams::from_moduli(e_gpa, g_gpa, section, segment_length_a),
    ))
}

/// The cross-link calibration of the paper (its Fig. 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrosslinkCalibration {
    /// Critical shear elongation Δx = l0 √((1 + ε_c)² − 1), Å.
    pub delta_x_a: f64,
    /// Shear stiffness k_s = 4E_b/Δx², eV/Å².
    pub k_s_ev_per_a2: f64,
    /// Strength f_c = k_s Δx, eV/Å.
    pub f_c_ev_per_a: f64,
}

/// Cross-link constants from the rest gap l0 (Å), the critical bond strain
/// ε_c and the covalent bond energy E_b (eV; the link holds two bonds).
pub fn crosslink(l0_a: f64, eps_c: f64, e_b_ev: f64) -> Result<CrosslinkCalibration, CalibError> {
    if !(l0_a > 0.0 && l0_a.is_finite()) {
        return Err(CalibError::input("--l0", format!("l0 = {l0_a} Å; must be > 0")));
    }
    if !(eps_c > 0.0 && eps_c.is_finite()) {
        return Err(CalibError::input("--eps-c", format!("ε_c = {eps_c}; must be > 0")));
    }
    if !(e_b_ev > 0.0 && e_b_ev.is_finite()) {
        return Err(CalibError::input("--eb", format!("E_b = {e_b_ev} eV; must be > 0")));
    }
    let dx = l0_a * ((1.0 + eps_c).powi(2) - 1.0).sqrt();
    let ks = 4.0 * e_b_ev / (dx * dx);
    Ok(CrosslinkCalibration { delta_x_a: dx, k_s_ev_per_a2: ks, f_c_ev_per_a: ks * dx })
}

impl CrosslinkCalibration {
    /// Contact-bond parameters (α = β = 1; compression stiffness = k_s).
    pub fn params(&self) -> CrosslinkParams {
        CrosslinkParams {
            k_shear_ev_per_a2: self.k_s_ev_per_a2,
            f_c_ev_per_a: self.f_c_ev_per_a,
            k_normal_ev_per_a2: self.k_s_ev_per_a2,
            alpha: 1.0,
            beta: 1.0,
        }
    }
}
