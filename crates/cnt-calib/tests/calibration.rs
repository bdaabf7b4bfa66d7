//! Derivations, the atom generator, the LJ reference and the fit.

use cnt_calib::derive::{annulus, crosslink};
use cnt_calib::fit::{fit, law_segment, shape_free, theta_min, FitData, FitParam, THETA_MIN};
use cnt_calib::lj::{
    continuum_tube_tube, golden_min, pair_sum, tube_tube_energy, tube_tube_energy_at, LjParams, SegmentConfig,
};
use cnt_calib::report::{corrugation, design_configs};
use cnt_calib::{run, CalibInputs, Chirality, SegmentParams, TubeGeometry};
use dem_contacts::AnisoVdwParams;
use dem_core::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn tube(n: u32, m: u32) -> TubeGeometry {
    TubeGeometry::new(Chirality { n, m }, 1.42).unwrap()
}

#[test]
fn paper_crosslink_numbers() {
    let x = crosslink(3.35, 0.5, 3.6).unwrap();
    // Unrounded: 3.7454 Å, 1.0265 eV/Å², 3.8447 eV/Å.
    assert!((x.delta_x_a - 3.7454).abs() < 1e-4);
    // The paper's rounding chain is mixed: Δx = 3.745 is shown as 3.75, k_s = 1.02
    // follows from the rounded 3.75, and f_c = 3.82 is 1.02 × the unrounded 3.745.
    let r2 = |v: f64| (v * 100.0).round() / 100.0;
    let dx = r2(x.delta_x_a);
    let ks = r2(4.0 * 3.6 / (dx * dx));
    let fc = r2(ks * x.delta_x_a);
    assert_eq!((dx, ks, fc), (3.75, 1.02, 3.82));
    // Unrounded values within 1 % of the paper's.
    assert!((x.k_s_ev_per_a2 / 1.02 - 1.0).abs() < 0.01 && (x.f_c_ev_per_a / 3.82 - 1.0).abs() < 0.01);
}

#[test]
fn ten_ten_segment_and_section() {
    let t = tube(10, 10);
    assert!((t.radius_a - 6.78).abs() < 5e-3, "R = {}", t.radius_a);
    assert_eq!(t.atoms_per_period, 40);
    let s = SegmentParams::new(&t, Some(13.56), 3.35).unwrap();
    assert_eq!(s.atoms, 220);
    assert!((s.mass_amu - 220.0 * 12.011).abs() < 1e-9);
    let a = annulus(6.78, 3.35);
    assert!((a.area_a2 - 142.7).abs() < 0.05 && (a.inertia_a4 - 3480.0).abs() < 1.0, "{a:?}");
    // Inertia per mass (model-facts): 48.77 and 39.71 Å².
    assert!((s.inertia_axial / s.mass - 48.77).abs() < 0.01 && (s.inertia_transverse / s.mass - 39.71).abs() < 0.01);
}

#[test]
fn atom_generator_for_armchair_zigzag_chiral() {
    for (n, m) in [(10, 10), (17, 0), (12, 6), (6, 5)] {
        let t = tube(n, m);
        let atoms = t.period_atoms();
        let nn = n * n + n * m + m * m;
        let d_r = {
            let (mut a, mut b) = (2 * n + m, 2 * m + n);
            while b != 0 {
                (a, b) = (b, a % b);
            }
            a
        };
        assert_eq!(atoms.len(), (4 * nn / d_r) as usize, "({n},{m}) count");
        for p in &atoms {
            assert!(((p.y * p.y + p.z * p.z).sqrt() - t.radius_a).abs() < 1e-9);
        }
        // With periodic images along the axis, every atom has exactly three
        // neighbours at a_cc (chord on the cylinder: within 1.5 %).
        let ext = t.atoms_in(-t.period_a, 2.0 * t.period_a);
        for p in &atoms {
            let mut d: Vec<f64> = ext.iter().map(|q| (q - p).norm()).filter(|&x| x > 1e-6).collect();
            d.sort_by(f64::total_cmp);
            for (k, dk) in d.iter().take(3).enumerate() {
                assert!((dk / 1.42 - 1.0).abs() < 0.015, "({n},{m}) neighbour {k}: {dk}");
            }
            assert!(d[3] > 1.42 * 1.5, "({n},{m}) a fourth neighbour at {}", d[3]);
        }
    }
}

#[test]
fn lj_pair_sum_matches_brute_force() {
    let lj = LjParams { cutoff_a: 1e9, ..LjParams::default() };
    let t = tube(5, 5);
    let a = t.atoms_in(0.0, 10.0);
    let b: Vec<Vec3> = a.iter().map(|p| p + Vec3::new(1.0, 10.0, 0.5)).collect();
    let mut brute = 0.0;
    for p in &a {
        for q in &b {
            let r = (p - q).norm();
            brute += 4.0 * 2.84e-3 * ((3.4 / r).powi(12) - (3.4 / r).powi(6));
        }
    }
    assert!((pair_sum(&lj, &a, &b) - brute).abs() < 1e-12 * brute.abs());
}

#[test]
fn tube_tube_sum_against_finite_brute_force_and_continuum() {
    let lj = LjParams::default();
    let t = tube(10, 10);
    let d = 16.7;
    let periodic = tube_tube_energy_at(&lj, &t, d, 0.0, 0.0);
    // Independent evaluation at the same registry: the period of A against a
    // 200 Å finite tube B, no cutoff.
    let far = LjParams { cutoff_a: 1e9, ..lj };
    let a = t.period_atoms();
    let b: Vec<Vec3> = t.atoms_in(-100.0, 100.0).iter().map(|p| p + Vec3::new(0.0, d, 0.0)).collect();
    let brute = pair_sum(&far, &a, &b) / t.period_a;
    let rel = (periodic - brute).abs() / brute.abs();
    println!("periodic+cutoff {periodic:.6} vs brute force {brute:.6} eV/Å ({:.3} %)", rel * 100.0);
    assert!(rel < 1e-3);
    let avg = tube_tube_energy(&lj, &t, d, 4);
    println!("registry average {avg:.6} eV/Å ({:.2} % from registry 0)", (avg / periodic - 1.0) * 100.0);
    // Smeared continuum: same minimum within a few per cent.
    let nu = t.atoms_per_length / (std::f64::consts::TAU * t.radius_a);
    let (dc, ec) = golden_min(&|x| continuum_tube_tube(&lj, t.radius_a, nu, x, 256), 15.0, 19.0, 1e-4);
    let (da, ea) = golden_min(&|x| tube_tube_energy(&lj, &t, x, 4), 15.0, 19.0, 1e-4);
    println!("atomistic {da:.4} Å {ea:.5} eV/Å; continuum {dc:.4} Å {ec:.5} eV/Å");
    assert!((da - dc).abs() / dc < 0.01 && (ea - ec).abs() / ec.abs() < 0.03);
    // Converged cutoff: the default against 1.6 times it.
    let e_far = tube_tube_energy(&LjParams { cutoff_a: 1.6 * lj.cutoff_a, ..lj }, &t, da, 4);
    println!("cutoff {} Å: {ea:.6}, {} Å: {e_far:.6}", lj.cutoff_a, 1.6 * lj.cutoff_a);
    assert!((ea - e_far).abs() / e_far.abs() < 1e-3, "cutoff tail {ea} vs {e_far}");
}

fn synthetic(truth: &AnisoVdwParams, noise: f64, seed: u64) -> FitData {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let segments = design_configs(13.56, 6.78)
        .into_iter()
        .filter(|c| c.crossing_rad == 0.0)
        .map(|c| {
            let u = law_segment(truth, &c);
            (c, u * (1.0 + noise * (2.0 * rng.gen::<f64>() - 1.0)))
        })
        .filter(|(_, u)| *u < 3.0)
        .collect();
    FitData { segment_length_a: 13.56, segments, chain: vec![], seg_sigma: (0.01, 0.05), chain_sigma_ev_per_a: 5e-4 }
}

#[test]
fn fit_recovers_known_parameters() {
    let truth =
        AnisoVdwParams { eps_ev: 0.03, a: 0.02, c: [0.30, 0.05, 0.01, -0.002, 0.001], ..AnisoVdwParams::default() };
    let start = AnisoVdwParams::default();
    let free = shape_free();
    let exact = fit(&start, &free, &synthetic(&truth, 0.0, 1)).unwrap();
    let p = exact.params;
    println!("noise-free: eps {:.6} A {:.6} C {:?}, rms {:.2e}", p.eps_ev, p.a, p.c, exact.seg_rms_ev);
    assert!((p.eps_ev / truth.eps_ev - 1.0).abs() < 1e-5 && (p.a / truth.a - 1.0).abs() < 1e-5);
    assert!((0..3).all(|k| (p.c[k] - truth.c[k]).abs() < 1e-5));
    assert!(exact.seg_rms_ev < 1e-8);
    // 1 % multiplicative noise: within a few per cent on the leading parameters.
    let noisy = fit(&start, &free, &synthetic(&truth, 0.01, 2)).unwrap().params;
    println!("1 % noise: eps {:.5} A {:.5} C1 {:.4}", noisy.eps_ev, noisy.a, noisy.c[0]);
    assert!((noisy.eps_ev / truth.eps_ev - 1.0).abs() < 0.05 && (noisy.a / truth.a - 1.0).abs() < 0.05);
    assert!((noisy.c[0] - truth.c[0]).abs() < 0.03);
}

#[test]
fn fit_rejects_undetermined_parameters() {
    let start = AnisoVdwParams::default();
    // Face-to-face pairs only: θ = 90° for all, where Θ = 1 whatever C_1 is.
    let face: Vec<(SegmentConfig, f64)> = (0..8)
        .map(|k| {
            let c = SegmentConfig { distance_a: 16.6 + 0.3 * k as f64, offset_a: 0.0, crossing_rad: 0.0 };
            (c, law_segment(&start, &c))
        })
        .collect();
    let data = FitData {
        segment_length_a: 13.56,
        segments: face,
        chain: vec![],
        seg_sigma: (0.01, 0.05),
        chain_sigma_ev_per_a: 1.0,
    };
    let e = fit(&start, &[FitParam::Eps, FitParam::C(0)], &data).unwrap_err().to_string();
    assert!(e.contains("C1"), "{e}");
    // ε, A and B only enter as εA and εB.
    let e = fit(&start, &[FitParam::Eps, FitParam::A, FitParam::B], &data).unwrap_err().to_string();
    assert!(e.contains("cannot determine parameter B"), "{e}");
}

#[test]
fn default_calibration_meets_the_targets() {
    let rep = run(&CalibInputs::default()).unwrap();
    let (at, paper) = (rep.tt_atomistic, rep.tt_paper);
    println!("atomistic {at:?}\npaper {paper:?}\n({:.2} s)", rep.wall_seconds);
    fitted_law_meets_the_targets(&rep, 0.01);
    // The paper set binds about twice as strongly as this LJ reference.
    let ratio = paper.e_min_ev_per_a / at.e_min_ev_per_a;
    assert!(ratio > 1.8 && ratio < 2.2, "paper/atomistic adhesion {ratio}");
}

/// The fitted law meets the report's targets for the tube–tube distance
/// (0.1 %) and adhesion (1 %), slides along the tube with a registry
/// corrugation of at most `max_corrugation` of its binding (printed beside
/// the atomistic path's own: 0.003–0.2 % for armchair and chiral tubes,
/// 0.8 % for two commensurate zigzag tubes), and its Θ stays above the
/// fit's wall at every angle. Every check is printed with its verdict.
fn fitted_law_meets_the_targets(rep: &cnt_calib::CalibReport, max_corrugation: f64) {
    let (at, fit) = (rep.tt_atomistic, rep.tt_fitted.unwrap());
    let (n, m) = (rep.inputs.chirality.n, rep.inputs.chirality.m);
    let f = rep.fit.as_ref().unwrap();
    let corr = corrugation(rep.registry_fitted.as_ref().unwrap());
    println!(
        "({n},{m}) atomistic {:.4} Å {:.5} eV/Å, fitted {:.4} Å {:.5} eV/Å, corrugation {:.3} % (atomistic {:.3} %), all pairs rms/max {:.3}/{:.3} eV",
        at.d_eq_a,
        at.e_min_ev_per_a,
        fit.d_eq_a,
        fit.e_min_ev_per_a,
        100.0 * corr,
        100.0 * corrugation(&rep.registry_atomistic),
        f.all_rms_ev,
        f.all_max_ev
    );
    let checks = rep.checks();
    for c in &checks {
        println!("  ({n},{m}) {}: {} (target {}) {}", c.name, c.value, c.target, c.verdict.word());
    }
    for c in &checks[..2] {
        assert_eq!(c.verdict, cnt_calib::report::Verdict::Met, "({n},{m}) {}: {}", c.name, c.value);
    }
    assert!(corr <= max_corrugation, "({n},{m}) registry corrugation {:.3} %", 100.0 * corr);
    assert!(theta_min(&f.report.params.c) >= 0.99 * THETA_MIN, "({n},{m}) Θ");
    assert!(f.all_rms_ev.is_finite() && f.all_max_ev >= f.all_rms_ev);
    assert_eq!(rep.model.tube_spacing.and_then(|s| s.fitted_a), Some(fit.d_eq_a));
}

#[test]
fn calibration_fits_thin_and_thick_tubes() {
    // Radii 5.4 to 16.9 Å, armchair, zigzag and chiral: the design samples
    // the same wall gaps for each.
    for (n, m) in [(8, 8), (11, 11), (12, 12), (14, 14), (17, 0), (12, 6), (20, 20), (25, 25)] {
        let inputs = CalibInputs { chirality: Chirality { n, m }, ..CalibInputs::default() };
        fitted_law_meets_the_targets(&run(&inputs).unwrap_or_else(|e| panic!("({n},{m}): {e}")), 0.01);
    }
}
