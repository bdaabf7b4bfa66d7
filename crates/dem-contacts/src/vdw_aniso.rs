//! Anisotropic segment–segment van der Waals contact (Ostanin et al.; the
//! published (10,10) parameters as default).
//!
//!   U = G(L, γ) · W(L) · V(D),   D = L/(R Θ(θ)) − 2
//!   V(D) = 4ε[A D^−α − B D^−β]
//!   Θ(θ) = 1 + Σₖ Cₖ[(−1)^(k−1) + cos 2kθ]
//!   G = 1 + 2w(L)(1 − cos²γ),  w = C_g (max(L/R, l_s))^δ
//!   W = cubic smoothstep from 1 at `taper_start_a` to 0 at `cutoff_a`
//!
//! L = centre distance, n = (x_j − x_i)/L, b1, b2 = segment axes with b2
//! flipped so that cos γ = b1·b2 ≥ 0, b3 = (b1 + b2)/|b1 + b2|, cos θ = b3·n.
//!
//! The law is written in cos θ = c and cos γ = g (cos 2kθ = T_2k(c),
//! Chebyshev), so the coaxial limit sin θ → 0 needs no special case.
//! Forces and torques are the full gradient of U, including the torque
//! through θ's dependence on the axes, which the published implementation
//! leaves out.
//!
//! Close range: below D = `core_d` V continues along its tangent,
//! V(D) = V(D_c) + V'(D_c)(D − D_c), so U and F stay continuous and the
//! contact is strongly repulsive (V' ≈ −400 eV at D_c = 0.4). The published
//! code instead sets U = 0 and a constant 1 eV/Å push there.
//!
//! At γ = 90° the flip of b2 changes b3, so U jumps unless
//! (b1·n)(b2·n) = 0 (for example side by side); this is a property of the
//! published model, not of this code.

use dem_core::{BodyState, PairForces, Vec3};
use serde::{Deserialize, Serialize};

/// Parameters of the anisotropic law.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnisoVdwParams {
    /// Energy scale ε, eV.
    pub eps_ev: f64,
    /// Repulsive coefficient A (dimensionless).
    pub a: f64,
    /// Attractive coefficient B (dimensionless).
    pub b: f64,
    /// Repulsive exponent α.
    pub alpha: f64,
    /// Attractive exponent β.
    pub beta: f64,
    /// Alignment prefactor C_g.
    pub c_g: f64,
    /// Alignment exponent δ.
    pub delta: f64,
    /// L/R below which w is constant.
    pub w_switch: f64,
    /// θ-normalisation coefficients C_1..C_5.
    pub c: [f64; 5],
    /// Tube radius R, Å.
    pub radius_a: f64,
    /// Distance where the taper starts, Å.
    pub taper_start_a: f64,
    /// Distance where U reaches 0, Å.
    pub cutoff_a: f64,
    /// Gap D below which V continues linearly.
    pub core_d: f64,
}

impl Default for AnisoVdwParams {
    /// The published (10,10) set: ε = 0.03733 eV, A = 0.0223, B = 1.31,
    /// α = 9.5, β = 4, C_g = 90, δ = −7.5, C = (0.35819, 0.03263, −0.00138,
    /// −0.00017, 0.00024), R = 6.78 Å, taper 40.68 → 54.24 Å, D_c = 0.4.
    fn default() -> Self {
        Self {
            eps_ev: 0.03733,
            a: 0.0223,
            b: 1.31,
            alpha: 9.5,
            beta: 4.0,
            c_g: 90.0,
            delta: -7.5,
            w_switch: 2.75,
            c: [0.35819, 0.03263, -0.00138, -0.00017, 0.00024],
            radius_a: 6.78,
            taper_start_a: 40.68,
            cutoff_a: 54.24,
            core_d: 0.4,
        }
    }
}

/// x^n for n ≥ 0 by repeated squaring (inlined; no library call).
#[inline(always)]
fn pow_u(mut x: f64, mut n: u32) -> f64 {
    let mut r = 1.0;
    while n > 0 {
        if n & 1 == 1 {
            r *= x;
        }
        x *= x;
        n >>= 1;
    }
    r
}

/// x^(−p) for p > 0, without powf when 2p is a small integer.
#[inline]
pub fn pow_neg(x: f64, p: f64) -> f64 {
    let twice = 2.0 * p;
    if twice == twice.round() && twice < 64.0 {
        let n = twice as u32;
        let inv = 1.0 / x;
        let whole = pow_u(inv, n / 2);
        if n.is_multiple_of(2) {
            whole
        } else {
            whole * inv.sqrt()
        }
    } else {
        x.powf(-p)
    }
}

/// x^(−p) with the half-integer test done once (in [`AnisoVdwLaw::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
enum NegPow {
    /// p = n/2 with n < 64.
    Half(u32),
    /// Any other p.
    Real(f64),
}

impl NegPow {
    fn new(p: f64) -> Self {
        let twice = 2.0 * p;
        if twice == twice.round() && (0.0..64.0).contains(&twice) {
            NegPow::Half(twice as u32)
        } else {
            NegPow::Real(p)
        }
    }
    #[inline(always)]
    fn eval(self, x: f64) -> f64 {
        match self {
            NegPow::Half(n) => {
                let inv = 1.0 / x;
                let whole = pow_u(inv, n / 2);
                if n & 1 == 0 {
                    whole
                } else {
                    whole * inv.sqrt()
                }
            }
            NegPow::Real(p) => x.powf(-p),
        }
    }
}

/// V(D) and dV/dD of the radial part (eV), with the linear close-range continuation.
#[inline]
pub fn radial(eps: f64, a: f64, b: f64, alpha: f64, beta: f64, core_d: f64, d: f64) -> (f64, f64) {
    let dd = d.max(core_d);
    let ra = a * pow_neg(dd, alpha);
    let rb = b * pow_neg(dd, beta);
    let v = 4.0 * eps * (ra - rb);
    let dv = 4.0 * eps * (-alpha * ra + beta * rb) / dd;
    if d >= core_d {
        (v, dv)
    } else {
        (v + dv * (d - core_d), dv)
    }
}

/// Cubic smoothstep taper W(L) and dW/dL (1/Å): 1 below `start`, 0 above `end`.
#[inline]
pub fn taper(l: f64, start: f64, end: f64) -> (f64, f64) {
    if l <= start {
        (1.0, 0.0)
    } else if l >= end {
        (0.0, 0.0)
    } else {
        let t = (l - start) / (end - start);
        (1.0 - t * t * (3.0 - 2.0 * t), -6.0 * t * (1.0 - t) / (end - start))
    }
}

/// Θ(c) and dΘ/dc for c = cos θ.
#[inline]
pub fn theta_norm(coef: &[f64; 5], c: f64) -> (f64, f64) {
    // T_n(c) and T'_n(c) = n U_{n−1}(c) by recurrence up to n = 10.
    let mut t = [0.0; 11];
    let mut u = [0.0; 11];
    t[0] = 1.0;
    t[1] = c;
    u[0] = 1.0;
    u[1] = 2.0 * c;
    for n in 1..10 {
        t[n + 1] = 2.0 * c * t[n] - t[n - 1];
        u[n + 1] = 2.0 * c * u[n] - u[n - 1];
    }
    let mut th = 1.0;
    let mut dth = 0.0;
    for (k, ck) in coef.iter().enumerate() {
        let n = 2 * (k + 1);
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        th += ck * (sign + t[n]);
        dth += ck * n as f64 * u[n - 1];
    }
    (th, dth)
}

/// The law with every parameter-only quantity precomputed: Θ as a degree-5
/// polynomial in y = cos²θ (T_2k(c) = T_k(2y − 1)), w at the switch, 1/R.
/// Build once per parameter set; [`vdw_aniso`] builds one per call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnisoVdwLaw {
    /// The parameters.
    pub params: AnisoVdwParams,
    theta_poly: [f64; 6],
    pow_alpha: NegPow,
    pow_beta: NegPow,
    pow_delta: NegPow,
    w_const: f64,
    inv_r: f64,
    cut2: f64,
}

impl AnisoVdwLaw {
    /// Precomputes the law for `p`.
    pub fn new(p: &AnisoVdwParams) -> Self {
        // P_k(y) = T_2k(√y) by P_{k+1} = 2(2y − 1)P_k − P_{k−1}, P_0 = 1, P_1 = 2y − 1.
        let mut polys = vec![[0.0f64; 6]; 6];
        polys[0][0] = 1.0;
        polys[1][0] = -1.0;
        polys[1][1] = 2.0;
        for k in 1..5 {
            let mut next = [0.0; 6];
            for d in 0..6 {
                let pk = polys[k][d];
                if d + 1 < 6 {
                    next[d + 1] += 4.0 * pk;
                }
                next[d] -= 2.0 * pk + polys[k - 1][d];
            }
            polys[k + 1] = next;
        }
        let mut theta_poly = [0.0; 6];
        theta_poly[0] = 1.0;
        for (k, ck) in p.c.iter().enumerate() {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            theta_poly[0] += ck * sign;
            for d in 0..6 {
                theta_poly[d] += ck * polys[k + 1][d];
            }
        }
        Self {
            params: *p,
            theta_poly,
            pow_alpha: NegPow::new(p.alpha),
            pow_beta: NegPow::new(p.beta),
            pow_delta: NegPow::new(-p.delta),
            w_const: p.c_g * pow_neg(p.w_switch, -p.delta),
            inv_r: 1.0 / p.radius_a,
            cut2: p.cutoff_a * p.cutoff_a,
        }
    }

    /// V(D) and dV/dD with the precomputed exponents (same as [`radial`]).
    #[inline(always)]
    fn radial(&self, d: f64) -> (f64, f64) {
        let p = &self.params;
        let dd = d.max(p.core_d);
        let ra = p.a * self.pow_alpha.eval(dd);
        let rb = p.b * self.pow_beta.eval(dd);
        let v = 4.0 * p.eps_ev * (ra - rb);
        let dv = 4.0 * p.eps_ev * (-p.alpha * ra + p.beta * rb) / dd;
        if d >= p.core_d {
            (v, dv)
        } else {
            (v + dv * (d - p.core_d), dv)
        }
    }

    /// Θ and dΘ/dc at c = cos θ.
    #[inline]
    pub fn theta(&self, c: f64) -> (f64, f64) {
        let y = c * c;
        let t = &self.theta_poly;
        let th = t[0] + y * (t[1] + y * (t[2] + y * (t[3] + y * (t[4] + y * t[5]))));
        let dy = t[1] + y * (2.0 * t[2] + y * (3.0 * t[3] + y * (4.0 * t[4] + y * 5.0 * t[5])));
        (th, 2.0 * c * dy)
    }

    /// Evaluates the contact between `a` (i) and `b` (j): forces, torques
    /// and U (eV). Zero beyond the cutoff.
    #[inline]
    pub fn eval(&self, a: &BodyState, b: &BodyState) -> (PairForces, f64) {
        let p = &self.params;
        let r = b.pos - a.pos;
        let l2 = r.norm_squared();
        if l2 >= self.cut2 {
            return (PairForces::ZERO, 0.0);
        }
        let l = l2.sqrt();
        let inv_l = 1.0 / l;
        let n = r * inv_l;
        let b1 = a.axis();
        let mut b2 = b.axis();
        if b1.dot(&b2) < 0.0 {
            b2 = -b2;
        }
        let g = b1.dot(&b2).min(1.0);
        let sum = b1 + b2;
        let inv_m = 1.0 / sum.norm(); // |b1 + b2| ≥ √2 because g ≥ 0
        let b3 = sum * inv_m;
        let c = b3.dot(&n).clamp(-1.0, 1.0);

        let (th, dth_dc) = self.theta(c);
        let inv_rth = self.inv_r / th;
        let dval = l * inv_rth - 2.0;
        let (v, dv) = self.radial(dval);
        let (w_t, dw_t) = taper(l, p.taper_start_a, p.cutoff_a);
        let x = l * self.inv_r;
        let (wa, dwa) = if x > p.w_switch {
            let wa = p.c_g * self.pow_delta.eval(x);
            (wa, p.delta * wa * inv_l)
        } else {
            (self.w_const, 0.0)
        };
        let s2 = 1.0 - g * g;
        let gg = 1.0 + 2.0 * wa * s2;
        let u = gg * w_t * v;

        let u_l = 2.0 * dwa * s2 * w_t * v + gg * dw_t * v + gg * w_t * dv * inv_rth;
        let u_c = gg * w_t * dv * (-l * dth_dc * inv_rth / th);
        let u_g = -4.0 * wa * g * w_t * v;

        // ∂U/∂x_j = U_L n + U_c (b3 − c n)/L
        let grad_j = n * u_l + (b3 - n * c) * (u_c * inv_l);
        let perp = n - b3 * c;
        let b12 = b1.cross(&b2) * u_g;
        let tau_i = -(b1.cross(&perp) * (u_c * inv_m) + b12);
        let tau_j = -(b2.cross(&perp) * (u_c * inv_m) - b12);
        (PairForces { force_i: grad_j, force_j: -grad_j, torque_i: tau_i, torque_j: tau_j }, u)
    }
}

/// Evaluates the anisotropic contact between `a` (i) and `b` (j). Returns
/// forces, torques and the energy U, eV. Zero beyond the cutoff. Builds an
/// [`AnisoVdwLaw`] per call; hot loops should build one once.
pub fn vdw_aniso(p: &AnisoVdwParams, a: &BodyState, b: &BodyState) -> (PairForces, f64) {
    AnisoVdwLaw::new(p).eval(a, b)
}

/// Energy only (same law), eV; for sums over many pairs.
pub fn vdw_aniso_energy(p: &AnisoVdwParams, a: &BodyState, b: &BodyState) -> f64 {
    vdw_aniso(p, a, b).1
}

/// The law for two segments given by centre distance vector r = x_j − x_i
/// (Å) and axes (unit vectors); convenience for calibration sums.
pub fn vdw_aniso_geometry(p: &AnisoVdwParams, r: Vec3, axis_i: Vec3, axis_j: Vec3) -> f64 {
    use dem_core::Quat;
    let qa = Quat::rotation_between(&Vec3::x(), &axis_i)
        .unwrap_or_else(|| Quat::from_axis_angle(&Vec3::z_axis(), std::f64::consts::PI));
    let qb = Quat::rotation_between(&Vec3::x(), &axis_j)
        .unwrap_or_else(|| Quat::from_axis_angle(&Vec3::z_axis(), std::f64::consts::PI));
    vdw_aniso_energy(p, &BodyState::at_rest(Vec3::zeros(), qa), &BodyState::at_rest(r, qb))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_polynomial_equals_chebyshev_sum() {
        let p = AnisoVdwParams::default();
        let law = AnisoVdwLaw::new(&p);
        for k in 0..=200 {
            let c = -1.0 + k as f64 / 100.0;
            let (a, da) = theta_norm(&p.c, c);
            let (b, db) = law.theta(c);
            assert!((a - b).abs() < 1e-13 && (da - db).abs() < 1e-12, "c = {c}: {a} {b}, {da} {db}");
        }
    }

    #[test]
    fn precomputed_radial_equals_radial() {
        for (alpha, beta) in [(9.5, 4.0), (9.5776, 3.8628)] {
            let p = AnisoVdwParams { alpha, beta, ..AnisoVdwParams::default() };
            let law = AnisoVdwLaw::new(&p);
            for k in 0..100 {
                let d = 0.1 + k as f64 * 0.05;
                let (a, da) = radial(p.eps_ev, p.a, p.b, p.alpha, p.beta, p.core_d, d);
                let (b, db) = law.radial(d);
                assert!((a - b).abs() <= 1e-14 * a.abs().max(1.0) && (da - db).abs() <= 1e-13 * da.abs().max(1.0));
            }
        }
    }
}
