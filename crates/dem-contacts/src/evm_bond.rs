//! Enhanced vector model (EVM) bond, the second intra-tube bond model
//! (Ostanin et al.; waLBerla `ViscousDamping`/`Bonded` kernels).
//!
//! With s = |x_j − x_i|, d = (x_j − x_i)/s, frame vectors n_i1..3 of i and
//! n_j1..3 of j (n_i1 = +axis_i, n_j1 = −axis_j so both point at the
//! partner; n_j2, n_j3 = body y, z of j after removing the rest relative
//! rotation):
//!
//! * U_tension = ½B1(s − a)²
//! * U_shear   = B2[½(n_j1 − n_i1)·d − ¼ n_i1·n_j1 + ¾]
//! * U_bend    = (¼B2 + B3 + ½B4)(n_i1·n_j1 + 1)
//! * U_twist   = −½B4(n_i1·n_j1 + n_i2·n_j2 + n_i3·n_j3 − 1)
//!
//! B1 = EA/a, B2 = 12EI/a, B3 = −2EI/a − GJ/(2a), B4 = GJ/a: for small
//! strains this is exactly an Euler–Bernoulli beam element of length a.

use dem_core::{BodyState, PairForces, Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::parallel_bond::ModeSlots;
use crate::parallel_bond::{BondEnergy, BondSection};
use crate::units::GPA_IN_EV_PER_A3;
use dem_core::{BondLaw, Elements, Energies, PairOut};

/// EVM stiffness constants.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvmParams {
    /// Rest length a, Å.
    pub rest_length_a: f64,
    /// B1 = EA/a, eV/Å².
    pub b1_ev_per_a2: f64,
    /// B2 = 12EI/a, eV.
    pub b2_ev: f64,
    /// B3 = −2EI/a − GJ/(2a), eV.
    pub b3_ev: f64,
    /// B4 = GJ/a, eV.
    pub b4_ev: f64,
}

impl EvmParams {
    /// Beam-theory constants from E, G (GPa), the section and rest length a (Å).
    pub fn from_moduli(e_gpa: f64, g_gpa: f64, s: BondSection, a: f64) -> Self {
        let e = e_gpa * GPA_IN_EV_PER_A3;
        let g = g_gpa * GPA_IN_EV_PER_A3;
        Self {
            rest_length_a: a,
            b1_ev_per_a2: e * s.area_a2 / a,
            b2_ev: 12.0 * e * s.inertia_a4 / a,
            b3_ev: -2.0 * e * s.inertia_a4 / a - g * s.polar_a4 / (2.0 * a),
            b4_ev: g * s.polar_a4 / a,
        }
    }
}

impl Default for EvmParams {
    /// E = 1029 GPa, G = 459 GPa, wall annulus, a = 13.56 Å
    /// (B1 = 67.6 eV/Å², B2 = 19781 eV, B3 = −4032 eV, B4 = 1471 eV).
    fn default() -> Self {
        Self::from_moduli(1029.0, 459.0, BondSection::default(), 13.56)
    }
}

/// EVM bond reference state: which element is first along the tube, and
/// the rest relative rotation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvmState {
    /// +1 if j lies along +axis of i at rest, −1 otherwise.
    pub sign_i: f64,
    /// Rotation taking j's body frame onto i's at rest: (R_iᵀR_j)⁻¹.
    pub rest_inv: Quat,
}

impl EvmState {
    /// State for an unstrained bond at the present configuration.
    pub fn new(a: &BodyState, b: &BodyState) -> Self {
        let sign_i = if a.axis().dot(&(b.pos - a.pos)) >= 0.0 { 1.0 } else { -1.0 };
        Self { sign_i, rest_inv: (a.orient.inverse() * b.orient).inverse() }
    }
}

/// Evaluates the EVM bond; returns forces and energy by mode (tension is
/// reported as `stretch`).
pub fn evm_bond(p: &EvmParams, st: &EvmState, a: &BodyState, b: &BodyState) -> (PairForces, BondEnergy) {
    let r = b.pos - a.pos;
    let s = r.norm();
    let d = r / s;
    let qj = b.orient * st.rest_inv;
    let ni = [a.orient * Vec3::x() * st.sign_i, a.orient * Vec3::y(), a.orient * Vec3::z()];
    let nj = [qj * Vec3::x() * (-st.sign_i), qj * Vec3::y(), qj * Vec3::z()];
    let c11 = ni[0].dot(&nj[0]);
    let cb = 0.25 * p.b2_ev + p.b3_ev + 0.5 * p.b4_ev;
    let energy = BondEnergy {
        stretch: 0.5 * p.b1_ev_per_a2 * (s - p.rest_length_a).powi(2),
        shear: p.b2_ev * (0.5 * (nj[0] - ni[0]).dot(&d) - 0.25 * c11 + 0.75),
        bend: cb * (c11 + 1.0),
        twist: -0.5 * p.b4_ev * (c11 + ni[1].dot(&nj[1]) + ni[2].dot(&nj[2]) - 1.0),
    };
    let dn = nj[0] - ni[0];
    let fi = d * (p.b1_ev_per_a2 * (s - p.rest_length_a)) + (dn - d * d.dot(&dn)) * (p.b2_ev / (2.0 * s));
    let m_tb = nj[0].cross(&ni[0]) * p.b3_ev - (nj[1].cross(&ni[1]) + nj[2].cross(&ni[2])) * (0.5 * p.b4_ev);
    let ti = -d.cross(&ni[0]) * (0.5 * p.b2_ev) + m_tb;
    let tj = d.cross(&nj[0]) * (0.5 * p.b2_ev) - m_tb;
    (PairForces { force_i: fi, force_j: -fi, torque_i: ti, torque_j: tj }, energy)
}

/// EVM bond as a bond-list law.
#[derive(Clone, Debug)]
pub struct EvmBondLaw {
    /// Parameters.
    pub params: EvmParams,
    /// Ledger slots.
    pub slots: ModeSlots,
}

impl BondLaw for EvmBondLaw {
    type State = EvmState;
    fn eval(&self, el: &Elements, i: usize, j: usize, st: &EvmState, e: &mut Energies) -> (PairOut, bool) {
        let (f, en) = evm_bond(&self.params, st, &el.state(i), &el.state(j));
        self.slots.book(&en, e);
        (PairOut { cons: f, ..PairOut::ZERO }, false)
    }
}
