//! Benchmarks on the assembled paper bundle (issue 7): each law over the
//! bundle's real pair and bond lists, one full step with 1 and 2 threads,
//! and the neighbour rebuild for the paper bundle and one 100 times larger.
#![allow(missing_docs)] // criterion macros generate undocumented items

use bundle_test::{build, RunConfig};
use cnt_calib::ModelParams;
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use dem_contacts::adapters::{CrosslinkLaw, ParallelBondLaw};
use dem_contacts::{crosslink, parallel_bond, vdw_iso, AnisoVdwLaw, CrosslinkParams, IsoVdwParams, ParallelBondParams};
use dem_core::{neighbour::cell_list_pairs, BodyState, BondList};

fn paper(gamma: f64) -> bundle_test::Bundle {
    let mut cfg = RunConfig::paper();
    cfg.crosslinks.gamma = gamma;
    let mut b = build(&cfg, &ModelParams::paper_defaults()).unwrap();
    // A little relaxation so the configuration is not a perfect lattice.
    b.sim.run(200).unwrap();
    b
}

fn laws(c: &mut Criterion) {
    let b = paper(0.2);
    let el = &b.sim.elements;
    let cut = 54.24;
    let pairs: Vec<(BodyState, BodyState)> = b
        .sim
        .neighbours
        .pairs
        .iter()
        .filter(|&&(i, j)| (el.pos[j as usize] - el.pos[i as usize]).norm() < cut)
        .map(|&(i, j)| (el.state(i as usize), el.state(j as usize)))
        .collect();
    let law = AnisoVdwLaw::new(&ModelParams::paper_defaults().vdw_paper);
    let iso = IsoVdwParams::default();
    let mut g = c.benchmark_group("bundle_laws");
    g.sample_size(10);
    g.throughput(Throughput::Elements(pairs.len() as u64));
    g.bench_function("vdw_aniso_pair", |bch| bch.iter(|| pairs.iter().map(|(x, y)| law.eval(x, y).1).sum::<f64>()));
    g.bench_function("vdw_iso_pair", |bch| bch.iter(|| pairs.iter().map(|(x, y)| vdw_iso(&iso, x, y).1).sum::<f64>()));
    let bonds = b.sim.bond_set(b.sets.bonds).as_any().downcast_ref::<BondList<ParallelBondLaw>>().unwrap();
    let pb: ParallelBondParams = bonds.law.params;
    let bl: Vec<_> = dem_core::BondSet::pairs(bonds)
        .iter()
        .zip(bonds.states())
        .map(|(&(i, j), s)| (el.state(i as usize), el.state(j as usize), *s))
        .collect();
    g.throughput(Throughput::Elements(bl.len() as u64));
    g.bench_function("parallel_bond", |bch| {
        bch.iter(|| bl.iter().map(|(x, y, s)| parallel_bond(&pb, s, x, y).energy.total()).sum::<f64>())
    });
    let links = b.sim.bond_set(b.sets.links).as_any().downcast_ref::<BondList<CrosslinkLaw>>().unwrap();
    let xp: CrosslinkParams = links.law.params;
    let ll: Vec<_> = dem_core::BondSet::pairs(links)
        .iter()
        .zip(links.states())
        .map(|(&(i, j), s)| (el.state(i as usize), el.state(j as usize), *s))
        .collect();
    g.throughput(Throughput::Elements(ll.len() as u64));
    g.bench_function("crosslink", |bch| {
        bch.iter(|| ll.iter().map(|(x, y, s)| crosslink(&xp, s, x, y).energy).sum::<f64>())
    });
    g.finish();
    eprintln!("paper bundle at γ = 0.2: {} pairs within {cut} Å, {} bonds, {} links", pairs.len(), bl.len(), ll.len());
}

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("bundle_step_wide");
    g.sample_size(10);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut b = paper(0.2);
        g.bench_function(BenchmarkId::new("threads", threads), |bch| {
            bch.iter(|| pool.install(|| b.sim.step().unwrap()))
        });
    }
    g.finish();
}

fn rebuild(c: &mut Criterion) {
    let mut g = c.benchmark_group("neighbour_rebuild");
    g.sample_size(10);
    for (name, m) in [("paper", 4u32), ("paper_x100", 400)] {
        let mut cfg = RunConfig::paper();
        cfg.bundle.tubes_per_row = m;
        cfg.crosslinks.gamma = 0.0;
        let b = build(&cfg, &ModelParams::paper_defaults()).unwrap();
        let el = &b.sim.elements;
        let range = 54.24 + cfg.model.skin_a;
        g.throughput(Throughput::Elements(el.len() as u64));
        g.bench_function(name, |bch| {
            bch.iter(|| cell_list_pairs(&el.pos, range, &|i, j| el.row[i] != el.row[j]).len())
        });
    }
    g.finish();
}

criterion_group!(benches, laws, steps, rebuild);
criterion_main!(benches);
