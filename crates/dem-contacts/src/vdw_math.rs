//! The arithmetic the vdW laws share: fused multiply-adds, real negative
//! powers (x^−p by squaring when 2p is a small integer, else by lane-wise
//! polynomial ln and exp that give every instruction set the same bits),
//! the radial part V(D) with its linear close-range continuation, and the
//! cubic taper W(L).

/// a·b + c rounded once (a fused multiply-add). One instruction where the
/// kernel is compiled for AVX2 or AVX-512; on the baseline build a libm
/// call, correctly rounded too, so every instruction set gives the same
/// bits. The kernel's time follows its operation count (docs/performance.md).
#[inline(always)]
pub(crate) fn fma(a: f64, b: f64, c: f64) -> f64 {
    a.mul_add(b, c)
}

/// a·b + c·d with the second product fused (the form of the kernel's dot
/// and cross products).
#[inline(always)]
pub(crate) fn fma2(a: f64, b: f64, c: f64, d: f64) -> f64 {
    fma(c, d, a * b)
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
pub(crate) enum NegPow {
    /// p = n/2 with n < 64.
    Half(u32),
    /// Any other p.
    Real(f64),
}

impl NegPow {
    pub(crate) fn new(p: f64) -> Self {
        let twice = 2.0 * p;
        if twice == twice.round() && (0.0..64.0).contains(&twice) {
            NegPow::Half(twice as u32)
        } else {
            NegPow::Real(p)
        }
    }
    /// x^(−p) on every lane from 1/x (so callers share one division between
    /// powers), squaring step by step across the lanes so their
    /// multiplication chains overlap.
    #[inline(always)]
    pub(crate) fn eval_inv_lanes<const W: usize>(self, inv: &[f64; W]) -> [f64; W] {
        match self {
            NegPow::Half(n) => {
                let (mut x, mut r, mut e) = (*inv, [1.0; W], n / 2);
                while e > 0 {
                    if e & 1 == 1 {
                        for (rk, xk) in r.iter_mut().zip(&x) {
                            *rk *= xk;
                        }
                    }
                    for xk in x.iter_mut() {
                        *xk *= *xk;
                    }
                    e >>= 1;
                }
                if n & 1 == 1 {
                    for (rk, ik) in r.iter_mut().zip(inv) {
                        *rk *= ik.sqrt();
                    }
                }
                r
            }
            NegPow::Real(p) => pow_lanes(inv, p),
        }
    }
}

/// x^p on every lane for positive normal x and |p ln x| < 700, as
/// exp(p ln x) from polynomials instead of libm's `powf` (which is a call
/// per lane and stops the vector kernel). Relative error below 1e-14 for
/// |p ln x| ≤ 40, the vdW exponents' range (most of it is the rounding of
/// p ln x itself); every step is a multiply, add, divide, select or bit
/// operation, so each instruction set gives the same bits.
#[inline(always)]
pub fn pow_lanes<const W: usize>(x: &[f64; W], p: f64) -> [f64; W] {
    let ln = ln_lanes(x);
    exp_lanes(&std::array::from_fn(|j| p * ln[j]))
}

// ln 2 split so that k · LN2_HI is exact for |k| < 2^11.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
const TWO52: f64 = 4_503_599_627_370_496.0;

/// ln x on every lane for positive normal x (the first half of
/// [`pow_lanes`]; two powers of one x share it).
#[inline(always)]
pub(crate) fn ln_lanes<const W: usize>(x: &[f64; W]) -> [f64; W] {
    const SQRT2: f64 = std::f64::consts::SQRT_2;
    // 1/3, 1/5, …, 1/21: the series of atanh.
    const ATANH: [f64; 10] = [
        0.3333333333333333,
        0.2,
        0.14285714285714285,
        0.1111111111111111,
        0.09090909090909091,
        0.07692307692307693,
        0.06666666666666667,
        0.058823529411764705,
        0.05263157894736842,
        0.047619047619047616,
    ];
    // ln x = k ln 2 + ln m, m in [1/√2, √2): exponent and mantissa from the bits.
    // A plain loop, not array::from_fn: from_fn's closure is not inlined
    // into the multiversioned kernel, so each fma became a libm call there.
    let mut out = [0.0; W];
    for (j, o) in out.iter_mut().enumerate() {
        let bits = x[j].to_bits();
        let biased = f64::from_bits(0x4330_0000_0000_0000 | (bits >> 52)) - TWO52;
        let m1 = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
        let big = m1 > SQRT2;
        let m = if big { 0.5 * m1 } else { m1 };
        let k = biased - 1023.0 + if big { 1.0 } else { 0.0 };
        // ln m = 2 atanh(s), s = (m − 1)/(m + 1), |s| ≤ 0.1716: series to s^21.
        let s = (m - 1.0) / (m + 1.0);
        let z = s * s;
        let mut q = ATANH[9];
        for &c in ATANH[..9].iter().rev() {
            q = fma(z, q, c);
        }
        let two_s = 2.0 * s;
        let ln_m = fma(two_s * z, q, two_s);
        *o = fma(k, LN2_HI, fma(k, LN2_LO, ln_m));
    }
    out
}

/// e^y on every lane for |y| < 700 (the second half of [`pow_lanes`]).
#[inline(always)]
pub(crate) fn exp_lanes<const W: usize>(y: &[f64; W]) -> [f64; W] {
    // 1/1!, …, 1/13!: the Taylor series of exp.
    const INV_FACT: [f64; 13] = [
        1.0,
        0.5,
        0.16666666666666666,
        0.041666666666666664,
        0.008333333333333333,
        0.001388888888888889,
        0.0001984126984126984,
        2.48015873015873e-05,
        2.7557319223985893e-06,
        2.755731922398589e-07,
        2.505210838544172e-08,
        2.08767569878681e-09,
        1.6059043836821613e-10,
    ];
    // e^y = 2^n e^r, n = round(y / ln 2) by the 1.5·2^52 trick (round to
    // nearest without an SSE4.1 instruction), |r| ≤ ln 2 / 2: Taylor to r^13.
    let mut out = [0.0; W];
    for (j, o) in out.iter_mut().enumerate() {
        let yc = y[j].clamp(-700.0, 700.0);
        let shifted = fma(yc, std::f64::consts::LOG2_E, 1.5 * TWO52);
        let n = shifted - 1.5 * TWO52;
        let r = fma(-n, LN2_LO, fma(-n, LN2_HI, yc));
        let mut e = INV_FACT[12];
        for &c in INV_FACT[..12].iter().rev() {
            e = fma(r, e, c);
        }
        let e = fma(r, e, 1.0);
        // 2^n from n's bits in the shifted sum (n is its low mantissa bits).
        let n_int = shifted.to_bits().wrapping_sub((1.5 * TWO52).to_bits());
        *o = e * f64::from_bits(n_int.wrapping_add(1023) << 52);
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pow_lanes_matches_powf() {
        let mut worst: f64 = 0.0;
        for p in [3.859, 9.588, 0.5001, 12.7, -2.3, 1.0] {
            for k in 0..4000 {
                // x from 0.01 to 3 (1/D over the law's range and below the core).
                let x: [f64; 8] = std::array::from_fn(|j| 0.01 * 300f64.powf((8 * k + j) as f64 / 32_000.0));
                let got = pow_lanes(&x, p);
                for j in 0..8 {
                    let want = x[j].powf(p);
                    let rel = ((got[j] - want) / want).abs();
                    assert!(rel < 1e-14, "x = {} p = {p}: {} vs {want} ({rel:e})", x[j], got[j]);
                    worst = worst.max(rel);
                    assert_eq!(got[j].to_bits(), pow_lanes(&[x[j]], p)[0].to_bits(), "one lane vs eight");
                }
            }
        }
        println!("pow_lanes: largest relative error against powf {worst:e}");
        assert!(pow_lanes(&[2.0], 10.0)[0] == 1024.0 && pow_lanes(&[1.0], 9.588)[0] == 1.0);
    }
}
