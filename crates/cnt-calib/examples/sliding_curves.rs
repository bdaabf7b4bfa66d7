//! Prints, for the tubes named on the command line (default (10,10),
//! (12,12), (20,20), (17,0)), the atomistic sums beside the fitted law
//! along the paths a bundle takes: a segment sliding beside a tube
//! (registry), tilted beside it, two tubes over distance, and segment
//! pairs over axial offset, crossing angle and end to end. Markdown tables,
//! as in docs/calibration.md.
//!
//! `cargo run --release -p cnt-calib --example sliding_curves -- [n,m ...]`

use cnt_calib::fit::{law_chain, law_segment, law_tube_tube};
use cnt_calib::lj::tube_tube_energy;
use cnt_calib::report::corrugation;
use cnt_calib::{run, CalibInputs, Chirality};

fn main() {
    let mut tubes: Vec<(u32, u32)> = std::env::args()
        .skip(1)
        .filter_map(|a| a.split_once(',').and_then(|(n, m)| Some((n.parse().ok()?, m.parse().ok()?))))
        .collect();
    if tubes.is_empty() {
        tubes = vec![(10, 10), (12, 12), (20, 20), (17, 0)];
    }
    for (n, m) in tubes {
        let rep = run(&CalibInputs { chirality: Chirality { n, m }, ..Default::default() }).expect("calibration");
        let (p, data) = (rep.model.vdw_fitted.expect("fitted set"), rep.fit_data.as_ref().expect("fit data"));
        let (t, d_at) = (rep.segment.length_a, rep.tt_atomistic.d_eq_a);
        println!("\n### ({n},{m}): R = {:.3} Å, T = {t:.3} Å, atomistic d_eq = {d_at:.4} Å\n", rep.tube.radius_a);
        println!("| path | placement | atomistic | fitted law | unit |\n|---|---|---|---|---|");
        let (at, fit) = (&rep.registry_atomistic, rep.registry_fitted.as_ref().expect("profile"));
        for (a, f) in at.iter().zip(fit) {
            let row = format!("registry {:.3} T (law relaxed to {:.3} Å)", a.registry, f.d_eq_a);
            println!("| segment beside tube | {row} | {:.5} | {:.5} | eV/Å |", a.e_min_ev_per_a, f.e_min_ev_per_a);
        }
        println!(
            "| segment beside tube | corrugation (max − min)/mean | {:.3} % | {:.3} % | |",
            100.0 * corrugation(at),
            100.0 * corrugation(fit)
        );
        for c in data.chain.iter().filter(|c| c.config.crossing_rad != 0.0) {
            let cfg = &c.config;
            let row = format!(
                "tilt {:.0}°, d {:.2} Å, registry {:.2} T",
                cfg.crossing_rad.to_degrees(),
                cfg.distance_a,
                cfg.offset_a / t
            );
            println!(
                "| tilted segment beside tube | {row} | {:.5} | {:.5} | eV/Å |",
                c.ev_per_a,
                law_chain(&p, cfg, t)
            );
        }
        for dd in [-0.4, 0.0, 0.5, 1.0, 2.0] {
            let d = d_at + dd;
            let (a, f) = (tube_tube_energy(&rep.inputs.lj, &rep.tube, d, 4), law_tube_tube(&p, d, t));
            println!("| two tubes | d {d:.2} Å | {a:.5} | {f:.5} | eV/Å |");
        }
        let d_pairs = rep.segment.radius_a * 2.0 + 17.0 - 2.0 * cnt_calib::report::DESIGN_RADIUS_A;
        for (c, u) in &data.segments {
            let at_d = (c.distance_a - d_pairs).abs() < 1e-9 && c.crossing_rad == 0.0;
            let crossed = c.crossing_rad != 0.0 && (c.distance_a - (d_pairs - 0.4)).abs() < 1e-9;
            let what = if c.distance_a == 0.0 {
                format!("end to end, gap {:.1} Å", c.offset_a - t)
            } else if at_d {
                format!("d {:.2} Å, offset {:.2} T", c.distance_a, c.offset_a / t)
            } else if crossed {
                format!("d {:.2} Å, crossed {:.0}°", c.distance_a, c.crossing_rad.to_degrees())
            } else {
                continue;
            };
            println!("| segment pair | {what} | {u:.4} | {:.4} | eV |", law_segment(&p, c));
        }
    }
}
