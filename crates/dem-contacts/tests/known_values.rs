//! Published and derived reference numbers of the vdW laws (model-facts
//! §4, §8), the sliding corrugation, cutoff convergence and the cross-link.

mod common;

use common::golden_min;
use dem_contacts::*;
use dem_core::{BodyState, Quat, Vec3};

const T: f64 = 13.56;

fn seg(x: Vec3) -> BodyState {
    BodyState::at_rest(x, Quat::identity())
}

/// Energy (eV) of one segment at axial offset `s` and distance `d` beside an
/// infinite straight parallel chain of segments of length T.
fn chain_energy(law: &dyn Fn(&BodyState, &BodyState) -> f64, d: f64, s: f64) -> f64 {
    (-40..=40).map(|k| law(&seg(Vec3::new(k as f64 * T, 0.0, 0.0)), &seg(Vec3::new(s, d, 0.0)))).sum()
}

#[test]
fn anisotropic_isolated_pair_minimum() {
    let p = AnisoVdwParams::default();
    let (l, u) = golden_min(&|d| vdw_aniso(&p, &seg(Vec3::zeros()), &seg(Vec3::new(0.0, d, 0.0))).1, 15.0, 20.0);
    println!("aniso pair: min at {l:.4} Å, {u:.5} eV");
    assert!((l - 17.344).abs() < 1e-3 && (u + 1.1677).abs() < 1e-4);
}

#[test]
fn anisotropic_chain_minimum() {
    let p = AnisoVdwParams::default();
    let law = |a: &BodyState, b: &BodyState| vdw_aniso(&p, a, b).1;
    let (d, u) = golden_min(&|d| chain_energy(&law, d, 0.0), 15.0, 20.0);
    let per_a = u / T;
    println!("aniso chain: min at {d:.4} Å, {u:.4} eV/segment = {per_a:.5} eV/Å");
    assert!((d - 17.13).abs() < 0.01 && (per_a + 0.2194).abs() < 5e-4);
}

#[test]
fn isotropic_isolated_pair_minimum() {
    let p = IsoVdwParams::default();
    let (l, u) = golden_min(&|d| vdw_iso(&p, &seg(Vec3::zeros()), &seg(Vec3::new(0.0, d, 0.0))).1, 15.0, 20.0);
    println!("iso pair: min at {l:.4} Å, {u:.5} eV");
    assert!((l - 17.344).abs() < 1e-3 && (u + 2.2285).abs() < 1e-4);
}

/// Corrugation max−min over offsets s ∈ [0, T/2], at fixed distance and with
/// the distance relaxed at each offset.
fn corrugation(law: &dyn Fn(&BodyState, &BodyState) -> f64, d_fixed: f64) -> (f64, f64) {
    let offs: Vec<f64> = (0..=40).map(|k| k as f64 * T / 80.0).collect();
    let fixed: Vec<f64> = offs.iter().map(|&s| chain_energy(law, d_fixed, s)).collect();
    let relaxed: Vec<f64> = offs.iter().map(|&s| golden_min(&|d| chain_energy(law, d, s), 14.0, 20.0).1).collect();
    let span = |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
    (span(&fixed), span(&relaxed))
}

#[test]
fn sliding_corrugation_anisotropic_vs_isotropic() {
    let pa = AnisoVdwParams::default();
    let pi = IsoVdwParams::default();
    let aniso = |a: &BodyState, b: &BodyState| vdw_aniso(&pa, a, b).1;
    let iso = |a: &BodyState, b: &BodyState| vdw_iso(&pi, a, b).1;
    let (af, ar) = corrugation(&aniso, 17.13);
    let (isf, isr) = corrugation(&iso, 17.13);
    println!("corrugation at 17.13 Å: aniso {af:.2e} eV, iso {isf:.3} eV; relaxed: aniso {ar:.2e} eV, iso {isr:.3} eV");
    assert!(af < 2e-4 && ar < 2e-4, "anisotropic corrugation {af} {ar}");
    assert!(isr > 1.5 && isr < 2.5, "isotropic relaxed corrugation {isr}");
    assert!(isf > 1000.0 * af && isr > 1000.0 * ar);
}

#[test]
fn default_cutoff_is_converged() {
    let p = AnisoVdwParams::default();
    let far = AnisoVdwParams { taper_start_a: 1e6, cutoff_a: 2e6, ..p };
    let e_cut = |q: &AnisoVdwParams| golden_min(&|d| chain_energy(&|a, b| vdw_aniso(q, a, b).1, d, 0.0), 15.0, 20.0);
    let (d0, u0) = e_cut(&p);
    let (d1, u1) = e_cut(&far);
    let rel = (u0 - u1).abs() / u1.abs();
    println!(
        "chain energy, default cutoff {u0:.5} eV at {d0:.4} Å vs untruncated {u1:.5} eV at {d1:.4} Å: {:.3} %",
        rel * 100.0
    );
    assert!(rel < 0.01);
}

fn facing_pair() -> (BodyState, BodyState, CrosslinkState) {
    let a = seg(Vec3::zeros());
    let b = seg(Vec3::new(0.0, 17.1, 0.0));
    let st = CrosslinkState::new(&a, &b, 6.78);
    (a, b, st)
}

#[test]
fn crosslink_stiffness_breaking_and_normal_response() {
    let p = CrosslinkParams { alpha: 2.0, beta: 0.5, ..CrosslinkParams::default() };
    let (a, b, st) = facing_pair();
    // Unstrained at creation; gap 17.1 − 2·6.78 = 3.54 Å.
    let o0 = crosslink(&p, &st, &a, &b);
    assert!(o0.energy == 0.0 && o0.forces.force_i.norm() == 0.0);
    assert!((st.rest_gap_i.norm() - 3.54).abs() < 1e-12);
    // Shear along the tube axis: F = β k_s u.
    let u = 0.1;
    let o = crosslink(&p, &st, &a, &BodyState { pos: b.pos + Vec3::new(u, 0.0, 0.0), ..b });
    assert!(
        (o.shear_force / u - p.k_shear_eff()).abs() < 1e-12 && (o.forces.force_j.x / u + p.k_shear_eff()).abs() < 1e-12
    );
    // Breaks exactly when the shear force reaches α f_c.
    let u_c = p.f_c_eff() / p.k_shear_eff();
    let at = |s: f64| crosslink(&p, &st, &a, &BodyState { pos: b.pos + Vec3::new(s, 0.0, 0.0), ..b });
    assert!(!at(u_c * (1.0 - 1e-12)).broken && at(u_c).broken);
    assert!((at(u_c).energy - 0.5 * p.f_c_eff() * u_c).abs() < 1e-9);
    // Pulling apart: no force. Pushing together: a restoring force.
    let apart = crosslink(&p, &st, &a, &BodyState { pos: b.pos + Vec3::new(0.0, 0.5, 0.0), ..b });
    assert!(apart.energy == 0.0 && apart.forces.force_j.norm() == 0.0);
    let push = crosslink(&p, &st, &a, &BodyState { pos: b.pos - Vec3::new(0.0, 0.5, 0.0), ..b });
    assert!(push.forces.force_j.y > 0.0 && (push.forces.force_j.y - 0.5 * p.beta * p.k_normal_ev_per_a2).abs() < 1e-12);
    // The paper's multipliers at α = β = 1: break at Δx = f_c/k_s = 3.745 Å.
    let d = CrosslinkParams::default();
    assert!((d.f_c_eff() / d.k_shear_eff() - 3.745).abs() < 1e-3);
}

#[test]
fn crosslink_shear_torques_come_from_lever_arms() {
    let p = CrosslinkParams::default();
    let (a, b, st) = facing_pair();
    let bj = BodyState { pos: b.pos + Vec3::new(0.2, 0.0, 0.0), ..b };
    let o = crosslink(&p, &st, &a, &bj);
    // j: its own anchor arm (−R ŷ). i: its anchor arm plus the gap Δ, i.e. the
    // arm to j's anchor: the couple Δ×F of a shear pair goes to i, whose frame
    // measures the gap. Net torque vanishes (tested in laws.rs).
    let gap = (bj.pos + Vec3::new(0.0, -6.78, 0.0)) - Vec3::new(0.0, 6.78, 0.0);
    let expect_i = (Vec3::new(0.0, 6.78, 0.0) + gap).cross(&o.forces.force_i);
    let expect_j = Vec3::new(0.0, -6.78, 0.0).cross(&o.forces.force_j);
    assert!((o.forces.torque_i - expect_i).norm() < 1e-12 && (o.forces.torque_j - expect_j).norm() < 1e-12);
}
