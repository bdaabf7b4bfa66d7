//! Runs steps of the assembled paper bundle (γ = 0.2) and prints the time
//! per step; a target for `perf record` without the benchmark harness.
//!
//! `cargo run --release -p bundle-test --example profile_step -- [steps]`

use bundle_test::{build, RunConfig};
use cnt_calib::ModelParams;

fn main() {
    let steps: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(500);
    let mut cfg = RunConfig::paper();
    cfg.crosslinks.gamma = 0.2;
    let mut b = build(&cfg, &ModelParams::paper_defaults()).expect("paper bundle");
    b.sim.run(200).expect("warm-up");
    let t = std::time::Instant::now();
    b.sim.run(steps).expect("steps");
    let ms = t.elapsed().as_secs_f64() * 1e3 / steps as f64;
    println!(
        "{steps} steps of {} elements, {} listed pairs, {} list rebuilds: {ms:.2} ms/step",
        b.sim.elements.len(),
        b.sim.neighbours.pairs.len(),
        b.sim.neighbours.builds
    );
}
