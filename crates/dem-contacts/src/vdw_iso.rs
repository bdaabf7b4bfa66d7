//! Isotropic segment–segment vdW contact (Anderson et al. 2010; Ostanin et
//! al. 2013): U = W(L) · 4ε[A D^−α − B D^−β], D = L/R − 2, central force
//! F_j = −(dU/dL) n with dD/dL = 1/R (the published kernel drops the 1/R).
//! Kept to show the staggering-induced corrugation that locks sliding.
//! Same tangent continuation below `core_d` and same taper as the
//! anisotropic law.

use dem_core::{BodyState, PairForces};
use serde::{Deserialize, Serialize};

use crate::vdw_math::{radial, taper};

/// Parameters of the isotropic law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IsoVdwParams {
    /// Energy scale ε, eV.
    pub eps_ev: f64,
    /// Repulsive coefficient A.
    pub a: f64,
    /// Attractive coefficient B.
    pub b: f64,
    /// Repulsive exponent α.
    pub alpha: f64,
    /// Attractive exponent β.
    pub beta: f64,
    /// Tube radius R, Å.
    pub radius_a: f64,
    /// Distance where the taper starts, Å.
    pub taper_start_a: f64,
    /// Distance where U reaches 0, Å.
    pub cutoff_a: f64,
    /// Gap D below which V continues linearly.
    pub core_d: f64,
}

impl Default for IsoVdwParams {
    /// ε = 0.07124 eV, A = 0.0223, B = 1.31, α = 9.5, β = 4, R = 6.78 Å,
    /// taper 40.68 → 54.24 Å, D_c = 0.4 (minimum 17.344 Å, −2.2285 eV).
    fn default() -> Self {
        Self {
            eps_ev: 0.07124,
            a: 0.0223,
            b: 1.31,
            alpha: 9.5,
            beta: 4.0,
            radius_a: 6.78,
            taper_start_a: 40.68,
            cutoff_a: 54.24,
            core_d: 0.4,
        }
    }
}

/// Evaluates the isotropic contact; returns forces (no torques) and U, eV.
pub fn vdw_iso(p: &IsoVdwParams, a: &BodyState, b: &BodyState) -> (PairForces, f64) {
    let r = b.pos - a.pos;
    let l = r.norm();
    if l >= p.cutoff_a {
        return (PairForces::ZERO, 0.0);
    }
    let n = r / l;
    let (v, dv) = radial(p.eps_ev, p.a, p.b, p.alpha, p.beta, p.core_d, l / p.radius_a - 2.0);
    let (w, dw) = taper(l, p.taper_start_a, p.cutoff_a);
    let du_dl = dw * v + w * dv / p.radius_a;
    let f = n * du_dl; // on i
    (PairForces { force_i: f, force_j: -f, ..PairForces::ZERO }, w * v)
}
