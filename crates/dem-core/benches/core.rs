//! Neighbour-list build and one full step for 1e4 and 1e5 elements.
#![allow(missing_docs)] // criterion macros generate undocumented items

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use dem_core::{
    neighbour::cell_list_pairs, ElementInit, Elements, Energies, PairForces, PairLaw, PairOut, Quat, Simulation,
    StepParams, Vec3,
};

/// Harmonic repulsion within 1.2 Å: enough work per pair to be a realistic step.
struct Soft;
impl PairLaw for Soft {
    fn is_candidate(&self, _: &Elements, _: usize, _: usize) -> bool {
        true
    }
    fn cutoff_a(&self) -> f64 {
        1.2
    }
    fn eval(&self, el: &Elements, i: usize, j: usize, e: &mut Energies, out: &mut PairOut) {
        let d = el.pos[j] - el.pos[i];
        let r = d.norm();
        let s = 1.2 - r;
        if s <= 0.0 {
            return;
        }
        e[0] += 0.5 * s * s;
        let f = d / r * s;
        out.cons = PairForces { force_i: -f, force_j: f, ..PairForces::ZERO };
    }
}

fn lattice(n: usize) -> Elements {
    let side = (n as f64).cbrt().ceil() as usize;
    let mut el = Elements::new();
    for k in 0..n {
        let p = Vec3::new((k % side) as f64, ((k / side) % side) as f64, (k / (side * side)) as f64);
        let jitter =
            Vec3::new(((k * 7919) % 97) as f64, ((k * 104729) % 89) as f64, ((k * 1299709) % 83) as f64) * 1e-3;
        el.push(ElementInit {
            pos: p + jitter,
            orient: Quat::identity(),
            mass: 1.0,
            inertia: Vec3::new(2.0, 1.0, 1.0),
            group: 0,
        });
    }
    el
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("dem_core");
    g.sample_size(10);
    for n in [10_000usize, 100_000] {
        let el = lattice(n);
        g.bench_with_input(BenchmarkId::new("neighbour_build", n), &el, |b, el| {
            b.iter(|| cell_list_pairs(&el.pos, 1.5, &|_, _| true).len())
        });
        let mut sim =
            Simulation::new(el.clone(), StepParams { skin_a: 0.3, chunk: 1024, ..StepParams::new(0.01, 1.2) });
        sim.add_energy_category("soft");
        sim.set_pair_law(Box::new(Soft)).expect("the list reaches the law's cutoff");
        sim.refresh();
        g.bench_function(BenchmarkId::new("step", n), |b| b.iter(|| sim.step().unwrap()));
    }
    g.finish();
}

criterion_group!(core, benches);
criterion_main!(core);
