//! ns per call of each law over a set of varied configurations (near
//! contact, nearly parallel axes, as in a bundle).
#![allow(missing_docs)] // criterion macros generate undocumented items

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use dem_contacts::*;
use dem_core::{BodyState, Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn small_rot(rng: &mut ChaCha8Rng, a: f64) -> Quat {
    Quat::from_scaled_axis(Vec3::new(rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5) * a)
}

fn benches(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = 4096;
    let pairs: Vec<(BodyState, BodyState)> = (0..n)
        .map(|_| {
            let a = BodyState::at_rest(Vec3::zeros(), small_rot(&mut rng, 0.1));
            let d = Vec3::new((rng.gen::<f64>() - 0.5) * 60.0, 15.0 + rng.gen::<f64>() * 25.0, rng.gen::<f64>() * 10.0);
            (a, BodyState { vel: Vec3::new(1e-4, 0.0, 0.0), ..BodyState::at_rest(d, small_rot(&mut rng, 0.1)) })
        })
        .collect();
    let bonded: Vec<(BodyState, BodyState, ParallelBondState, EvmState)> = (0..n)
        .map(|_| {
            let a0 = BodyState::at_rest(Vec3::zeros(), Quat::identity());
            let b0 = BodyState::at_rest(Vec3::new(13.56, 0.0, 0.0), Quat::identity());
            let (ps, es) = (ParallelBondState::new(&a0, &b0), EvmState::new(&a0, &b0));
            let b = BodyState { pos: b0.pos + Vec3::new(0.01, 0.02, -0.01), orient: small_rot(&mut rng, 0.02), ..b0 };
            (a0, b, ps, es)
        })
        .collect();
    let links: Vec<(BodyState, BodyState, CrosslinkState)> = (0..n)
        .map(|_| {
            let a = BodyState::at_rest(Vec3::zeros(), Quat::identity());
            let b0 = BodyState::at_rest(Vec3::new(0.0, 17.1, 0.0), Quat::identity());
            let st = CrosslinkState::new(&a, &b0, 6.78);
            (a, BodyState { pos: b0.pos + Vec3::new(rng.gen::<f64>(), 0.0, 0.0), ..b0 }, st)
        })
        .collect();
    let pa = AnisoVdwParams::default();
    let pi = IsoVdwParams::default();
    let pb = ParallelBondParams::default();
    let pe = EvmParams::default();
    let pc = CrosslinkParams::default();
    let pv = ViscousParams { c_ev_fs_per_a2: 100.0, c_rot_ev_fs: 100.0 };
    let mut g = c.benchmark_group("laws");
    g.throughput(Throughput::Elements(n as u64));
    let law = AnisoVdwLaw::new(&pa);
    g.bench_function("vdw_aniso_pair", |b| b.iter(|| pairs.iter().map(|(x, y)| consume(law.eval(x, y))).sum::<f64>()));
    g.bench_function("vdw_iso_pair", |b| {
        b.iter(|| pairs.iter().map(|(x, y)| consume(vdw_iso(&pi, x, y))).sum::<f64>())
    });
    g.bench_function("viscous_pair", |b| {
        b.iter(|| pairs.iter().map(|(x, y)| consume(viscous(&pv, x, y))).sum::<f64>())
    });
    g.bench_function("parallel_bond", |b| {
        b.iter(|| {
            bonded
                .iter()
                .map(|(x, y, s, _)| {
                    let o = parallel_bond(&pb, s, x, y);
                    consume((o.forces, o.energy.total()))
                })
                .sum::<f64>()
        })
    });
    g.bench_function("evm_bond", |b| {
        b.iter(|| {
            bonded
                .iter()
                .map(|(x, y, _, s)| {
                    let (f, e) = evm_bond(&pe, s, x, y);
                    consume((f, e.total()))
                })
                .sum::<f64>()
        })
    });
    g.bench_function("crosslink", |b| {
        b.iter(|| {
            links
                .iter()
                .map(|(x, y, s)| {
                    let o = crosslink(&pc, s, x, y);
                    consume((o.forces, o.energy))
                })
                .sum::<f64>()
        })
    });
    g.finish();
    black_box(());
}

/// Keeps the forces alive: timing only the energy would let the compiler drop
/// the force and torque arithmetic.
fn consume((f, u): (dem_core::PairForces, f64)) -> f64 {
    black_box(f);
    u
}

criterion_group!(laws, benches);
criterion_main!(laws);
