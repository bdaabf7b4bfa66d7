//! Least-squares fit of the anisotropic vdW law to atomistic energies:
//! Levenberg–Marquardt with each step solved by a faer QR least-squares
//! solve of the damped, column-scaled Jacobian system.

use dem_contacts::vdw_aniso::vdw_aniso_geometry;
use dem_contacts::AnisoVdwParams;
use dem_core::Vec3;
use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::lj::SegmentConfig;
use crate::CalibError;

/// A parameter of the anisotropic law that a fit may vary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FitParam {
    /// ε, eV.
    Eps,
    /// A.
    A,
    /// B.
    B,
    /// C_k, k = 1..5 (index 0..4).
    C(usize),
    /// C_g.
    Cg,
    /// α.
    Alpha,
    /// β.
    Beta,
}

impl FitParam {
    /// Name for reports.
    pub fn name(&self) -> String {
        match self {
            FitParam::Eps => "eps".into(),
            FitParam::A => "A".into(),
            FitParam::B => "B".into(),
            FitParam::C(k) => format!("C{}", k + 1),
            FitParam::Cg => "C_g".into(),
            FitParam::Alpha => "alpha".into(),
            FitParam::Beta => "beta".into(),
        }
    }
    fn get(&self, p: &AnisoVdwParams) -> f64 {
        match self {
            FitParam::Eps => p.eps_ev,
            FitParam::A => p.a,
            FitParam::B => p.b,
            FitParam::C(k) => p.c[*k],
            FitParam::Cg => p.c_g,
            FitParam::Alpha => p.alpha,
            FitParam::Beta => p.beta,
        }
    }
    fn set(&self, p: &mut AnisoVdwParams, v: f64) {
        match self {
            FitParam::Eps => p.eps_ev = v,
            FitParam::A => p.a = v,
            FitParam::B => p.b = v,
            FitParam::C(k) => p.c[*k] = v,
            FitParam::Cg => p.c_g = v,
            FitParam::Alpha => p.alpha = v,
            FitParam::Beta => p.beta = v,
        }
    }
}

/// ε, A and C_1..C_5: the free set of the final stage of [`calibrate`].
pub fn shape_free() -> Vec<FitParam> {
    let mut v = vec![FitParam::Eps, FitParam::A];
    v.extend((0..5).map(FitParam::C));
    v
}

/// Data to fit.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FitData {
    /// Segment length, Å.
    pub segment_length_a: f64,
    /// Segment–segment configurations with target energies, eV.
    pub segments: Vec<(SegmentConfig, f64)>,
    /// Tube–tube (distance Å, energy per length eV/Å) targets.
    pub tube_tube: Vec<(f64, f64)>,
    /// Uncertainty of a segment energy: abs + rel·|U|, eV.
    pub seg_sigma: (f64, f64),
    /// Uncertainty of a tube–tube energy per length, eV/Å.
    pub tt_sigma: f64,
}

/// Law energy of one segment configuration, eV.
pub fn law_segment(p: &AnisoVdwParams, c: &SegmentConfig) -> f64 {
    vdw_aniso_geometry(p, c.centre(), Vec3::x(), c.axis_b())
}

/// Law energy per length (eV/Å) of a segment beside an infinite parallel
/// chain of segments of length `t_a` at distance `d_a`.
pub fn law_tube_tube(p: &AnisoVdwParams, d_a: f64, t_a: f64) -> f64 {
    let k = (p.cutoff_a / t_a).ceil() as i64 + 1;
    (-k..=k).map(|j| vdw_aniso_geometry(p, Vec3::new(j as f64 * t_a, d_a, 0.0), Vec3::x(), Vec3::x())).sum::<f64>()
        / t_a
}

/// Starting θ-coefficients from a linear least-squares solve.
///
/// For each configuration on the attractive side (perpendicular distance at
/// least `d_min_a`, or coaxial, with energy between V_min and 0), invert V on its outer branch to
/// get the gap D the data require, hence the Θ = L/(R(D + 2)) they require;
/// Θ − 1 = Σ C_k[(−1)^(k−1) + T_2k(cos θ)] is linear in C, solved by faer
/// QR. G = 1 there (parallel pairs only).
pub fn linear_theta_guess(p: &AnisoVdwParams, data: &FitData, d_min_a: f64) -> Result<[f64; 5], CalibError> {
    use dem_contacts::vdw_aniso::{radial, theta_norm};
    let v = |d: f64| radial(p.eps_ev, p.a, p.b, p.alpha, p.beta, p.core_d, d).0;
    let d_star = (p.alpha * p.a / (p.beta * p.b)).powf(1.0 / (p.alpha - p.beta));
    let v_min = v(d_star);
    let mut rows: Vec<([f64; 5], f64)> = Vec::new();
    for (c, u) in &data.segments {
        let coaxial = c.distance_a == 0.0;
        if c.crossing_rad != 0.0 || (c.distance_a < d_min_a && !coaxial) || *u >= 0.0 {
            continue;
        }
        let target = u.max(0.999 * v_min);
        // Outer branch: V rises monotonically from V_min to 0 for D > D*.
        let (mut lo, mut hi) = (d_star, d_star + 50.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if v(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let l = c.centre().norm();
        let cos_t = c.offset_a / l;
        let theta_req = l / (p.radius_a * (0.5 * (lo + hi) + 2.0));
        let mut basis = [0.0; 5];
        for (k, b) in basis.iter_mut().enumerate() {
            let mut e = [0.0; 5];
            e[k] = 1.0;
            *b = theta_norm(&e, cos_t).0 - 1.0;
        }
        rows.push((basis, theta_req - 1.0));
    }
    if rows.len() < 5 {
        return Err(CalibError::Fit(format!(
            "{} attractive configurations; need at least 5 for the θ guess",
            rows.len()
        )));
    }
    let mut a = Mat::<f64>::zeros(rows.len(), 5);
    let mut b = Mat::<f64>::zeros(rows.len(), 1);
    for (i, (basis, y)) in rows.iter().enumerate() {
        for k in 0..5 {
            a[(i, k)] = basis[k];
        }
        b[(i, 0)] = *y;
    }
    let x = a.qr().solve_lstsq(&b);
    Ok(std::array::from_fn(|k| x[(k, 0)]))
}

/// Outcome of a fit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FitReport {
    /// Fitted parameters.
    pub params: AnisoVdwParams,
    /// Names of the varied parameters.
    pub free: Vec<String>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// RMS of segment residuals, eV.
    pub seg_rms_ev: f64,
    /// Largest |segment residual|, eV.
    pub seg_max_ev: f64,
    /// RMS of tube–tube residuals, eV/Å.
    pub tt_rms_ev_per_a: f64,
    /// Weighted cost ½Σ(r/σ)² at the start and end.
    pub cost_start: f64,
    /// Weighted cost at the end.
    pub cost_end: f64,
}

fn weighted_residuals(p: &AnisoVdwParams, d: &FitData) -> Vec<f64> {
    let mut r = Vec::with_capacity(d.segments.len() + d.tube_tube.len());
    for (c, u) in &d.segments {
        r.push((law_segment(p, c) - u) / (d.seg_sigma.0 + d.seg_sigma.1 * u.abs()));
    }
    for (dd, e) in &d.tube_tube {
        r.push((law_tube_tube(p, *dd, d.segment_length_a) - e) / d.tt_sigma);
    }
    r
}

fn cost(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|x| x * x).sum::<f64>()
}

/// Fits `free` parameters of `start` to `data` by Levenberg–Marquardt.
/// Fails, naming the parameter, when the data cannot determine one
/// (rank-deficient Jacobian).
pub fn fit(start: &AnisoVdwParams, free: &[FitParam], data: &FitData) -> Result<FitReport, CalibError> {
    let m = data.segments.len() + data.tube_tube.len();
    let k = free.len();
    if m < k {
        return Err(CalibError::Fit(format!("{m} data points cannot determine {k} parameters")));
    }
    let mut p = *start;
    let mut r = weighted_residuals(&p, data);
    let c0 = cost(&r);
    let mut lambda: f64 = 1e-3;
    let mut iterations = 0;
    for it in 0..200 {
        iterations = it + 1;
        let (jac, scale) = scaled_jacobian(&p, free, data)?;
        if it == 0 {
            check_independent(&jac, free)?;
        }
        let c_now = cost(&r);
        let Some((trial, rt)) = damped_step(&p, &r, &jac, &scale, free, data, &mut lambda) else { break };
        p = trial;
        r = rt;
        if (c_now - cost(&r)) < 1e-12 * c_now.max(1e-300) {
            break;
        }
    }
    Ok(report(p, free, data, iterations, c0, cost(&r)))
}

/// The Jacobian of the weighted residuals by central differences, with each
/// column scaled to unit norm, and the scales. Fails, naming the
/// parameter, for a non-finite column or one the data do not see.
fn scaled_jacobian(p: &AnisoVdwParams, free: &[FitParam], data: &FitData) -> Result<(Mat<f64>, Vec<f64>), CalibError> {
    let m = data.segments.len() + data.tube_tube.len();
    let mut jac = Mat::<f64>::zeros(m, free.len());
    let mut scale = vec![0.0; free.len()];
    for (c, fp) in free.iter().enumerate() {
        let x = fp.get(p);
        let h = 1e-6 * x.abs().max(1e-3);
        let mut pp = *p;
        fp.set(&mut pp, x + h);
        let rp = weighted_residuals(&pp, data);
        fp.set(&mut pp, x - h);
        let rm = weighted_residuals(&pp, data);
        let mut norm2 = 0.0;
        for i in 0..m {
            let v = (rp[i] - rm[i]) / (2.0 * h);
            jac[(i, c)] = v;
            norm2 += v * v;
        }
        scale[c] = norm2.sqrt();
        if !scale[c].is_finite() {
            return Err(CalibError::Fit(format!("parameter {} gives a non-finite residual", fp.name())));
        }
    }
    // Sensitivity to a relative change of each parameter; a column at
    // round-off level means the data do not see that parameter. Measured:
    // real parameters ≥ 1.6e-3 of the largest, round-off ≈ 6e-9.
    let sens: Vec<f64> = free.iter().zip(&scale).map(|(fp, sc)| sc * fp.get(p).abs().max(1e-3)).collect();
    let smax = sens.iter().cloned().fold(0.0, f64::max);
    for (c, fp) in free.iter().enumerate() {
        if sens[c].is_nan() || sens[c] <= 1e-6 * smax {
            return Err(CalibError::Fit(format!(
                "the data cannot determine parameter {} (no residual depends on it; relative sensitivity {:.1e})",
                fp.name(),
                sens[c] / smax
            )));
        }
        for i in 0..m {
            jac[(i, c)] /= scale[c];
        }
    }
    Ok((jac, scale))
}

/// Fails, naming the parameter, when a column of the scaled Jacobian is a
/// combination of the others (a small diagonal element of its QR factor).
fn check_independent(jac: &Mat<f64>, free: &[FitParam]) -> Result<(), CalibError> {
    let qr = jac.qr();
    let rr = qr.thin_R();
    let dmax = (0..free.len()).map(|c| rr[(c, c)].abs()).fold(0.0, f64::max);
    for (c, fp) in free.iter().enumerate() {
        if rr[(c, c)].abs() < 1e-7 * dmax {
            return Err(CalibError::Fit(format!(
                "the data cannot determine parameter {} (it is a combination of the others; |R_cc|/max = {:.1e})",
                fp.name(),
                rr[(c, c)].abs() / dmax
            )));
        }
    }
    Ok(())
}

/// One Levenberg–Marquardt step from `p`: solves [J; √λ I] δ = [−r; 0],
/// raising λ until the cost falls (then lowering it for the next step).
/// The new parameters and residuals, or None if no λ tried lowers the cost.
#[allow(clippy::too_many_arguments)]
fn damped_step(
    p: &AnisoVdwParams,
    r: &[f64],
    jac: &Mat<f64>,
    scale: &[f64],
    free: &[FitParam],
    data: &FitData,
    lambda: &mut f64,
) -> Option<(AnisoVdwParams, Vec<f64>)> {
    let (m, k) = (r.len(), free.len());
    let c_now = cost(r);
    for _ in 0..30 {
        let mut a = Mat::<f64>::zeros(m + k, k);
        let mut b = Mat::<f64>::zeros(m + k, 1);
        for i in 0..m {
            for c in 0..k {
                a[(i, c)] = jac[(i, c)];
            }
            b[(i, 0)] = -r[i];
        }
        for c in 0..k {
            a[(m + c, c)] = lambda.sqrt();
        }
        let delta = a.qr().solve_lstsq(&b);
        let mut trial = *p;
        for (c, fp) in free.iter().enumerate() {
            fp.set(&mut trial, fp.get(p) + delta[(c, 0)] / scale[c]);
        }
        let rt = weighted_residuals(&trial, data);
        let ct = cost(&rt);
        if ct.is_finite() && ct < c_now {
            *lambda = (*lambda / 3.0).max(1e-12);
            return Some((trial, rt));
        }
        *lambda *= 4.0;
    }
    None
}

/// The fit's report: residuals of the fitted law against the data.
fn report(
    p: AnisoVdwParams,
    free: &[FitParam],
    data: &FitData,
    iterations: usize,
    cost_start: f64,
    cost_end: f64,
) -> FitReport {
    let seg_res: Vec<f64> = data.segments.iter().map(|(c, u)| law_segment(&p, c) - u).collect();
    let tt_res: Vec<f64> =
        data.tube_tube.iter().map(|(d, e)| law_tube_tube(&p, *d, data.segment_length_a) - e).collect();
    let rms =
        |v: &[f64]| if v.is_empty() { 0.0 } else { (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt() };
    FitReport {
        params: p,
        free: free.iter().map(FitParam::name).collect(),
        iterations,
        seg_rms_ev: rms(&seg_res),
        seg_max_ev: seg_res.iter().fold(0.0, |a: f64, x| a.max(x.abs())),
        tt_rms_ev_per_a: rms(&tt_res),
        cost_start,
        cost_end,
    }
}

/// Result of the staged vdW calibration.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Calibration {
    /// The final fit (its residuals are over the data it was fitted to).
    pub report: FitReport,
    /// What each stage did.
    pub stages: Vec<String>,
    /// RMS of the law minus the atomistic energy over every designed
    /// configuration, including those not fitted, eV.
    pub all_rms_ev: f64,
    /// Largest |law − atomistic| over every designed configuration, eV.
    pub all_max_ev: f64,
}

/// Staged calibration of the anisotropic law for a tube whose atomistic
/// tube–tube equilibrium distance is `d_eq_a`:
///
/// 1. LM on ε, A, α, β to the face-to-face parallel pairs (θ = 90°, where
///    Θ = 1 whatever the C_k);
/// 2. C_1..C_5 from the linear least-squares Θ guess on the parallel pairs
///    beyond d_eq + 0.2 Å;
/// 3. LM on ε, A, C_1..C_5 to those pairs and the tube–tube energies within
///    0.6 Å of d_eq (the adhesion the bundle feels).
///
/// Held: B (ε, A, B enter only as εA and εB), δ and C_g (crossed LJ pairs
/// are less repulsive yet more attractive than parallel ones at the same
/// distance, which the law's single factor G cannot represent: fitted, C_g
/// goes negative), w_switch, the core gap and the taper.
pub fn calibrate(start: &AnisoVdwParams, data: &FitData, d_eq_a: f64) -> Result<Calibration, CalibError> {
    use FitParam::*;
    let parallel = |c: &SegmentConfig| c.crossing_rad == 0.0;
    let face = FitData {
        segments: data.segments.iter().filter(|(c, _)| parallel(c) && c.offset_a == 0.0).cloned().collect(),
        tube_tube: vec![],
        ..data.clone()
    };
    let s1 = fit(&AnisoVdwParams { c: [0.0; 5], ..*start }, &[Eps, A, Alpha, Beta], &face)?;
    let outer = FitData {
        segments: data
            .segments
            .iter()
            .filter(|(c, _)| parallel(c) && (c.distance_a > d_eq_a + 0.2 || c.distance_a == 0.0))
            .cloned()
            .collect(),
        tube_tube: data.tube_tube.iter().filter(|(d, _)| (d - d_eq_a).abs() < 0.6).cloned().collect(),
        ..data.clone()
    };
    let c0 = linear_theta_guess(&s1.params, &outer, d_eq_a + 0.2)?;
    let s3 = fit(&AnisoVdwParams { c: c0, ..s1.params }, &shape_free(), &outer)?;
    let res: Vec<f64> = data.segments.iter().map(|(c, u)| law_segment(&s3.params, c) - u).collect();
    let stages = vec![
        format!(
            "1: LM on eps, A, alpha, beta, {} face-to-face pairs: rms {:.4} eV ({} iterations)",
            face.segments.len(),
            s1.seg_rms_ev,
            s1.iterations
        ),
        format!(
            "2: linear QR guess of C1..C5 from {} parallel pairs beyond {:.2} A or coaxial",
            outer.segments.len(),
            d_eq_a + 0.2
        ),
        format!(
            "3: LM on eps, A, C1..C5, {} pairs + {} tube-tube energies: pair rms {:.4} eV, tube-tube rms {:.2e} eV/A ({} iterations)",
            outer.segments.len(),
            outer.tube_tube.len(),
            s3.seg_rms_ev,
            s3.tt_rms_ev_per_a,
            s3.iterations
        ),
    ];
    Ok(Calibration {
        report: s3,
        stages,
        all_rms_ev: (res.iter().map(|x| x * x).sum::<f64>() / res.len().max(1) as f64).sqrt(),
        all_max_ev: res.iter().fold(0.0, |a: f64, x| a.max(x.abs())),
    })
}
