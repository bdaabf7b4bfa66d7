//! `bundle-test`: the cross-linked CNT bundle tensile test.

use std::path::PathBuf;
use std::process::ExitCode;

use bundle_test::output::write_results;
use bundle_test::{RunConfig, RunError, Summary, TensileTest};
use cnt_calib::ModelParams;

const HELP: &str = "\
bundle-test: tensile test of a cross-linked (10,10) CNT bundle (DEM)

USAGE:
  bundle-test tension [--gamma G] [--seed S] [--preset paper|small] [--config FILE]
                      [--params FILE] [--out DIR] [--threads N] [--quiet]
  bundle-test resume DIR

  --gamma G        cross-link density γ in [0, 1]                    [0.2]
  --seed S         seed of the cross-link placement                   [1]
  --preset P       paper (19 tubes x 4 x 50 segments) or small        [paper]
  --config FILE    TOML overriding any parameter (see docs/bundle-test.md)
  --params FILE    model parameters written by cnt-calib --out        [paper values]
  --out DIR        output folder        [runs/tension-<preset>-g<G>-s<S>]
  --threads N      worker threads                                     [all cores]
  --quiet          no progress on stderr
";

struct Cli {
    cfg: RunConfig,
    params: ModelParams,
    out: PathBuf,
    threads: Option<usize>,
    quiet: bool,
}

fn value(flag: &str, v: Option<String>) -> Result<String, String> {
    v.ok_or_else(|| format!("{flag} needs a value"))
}

fn parse_tension(args: Vec<String>) -> Result<Cli, String> {
    let (mut gamma, mut seed, mut preset, mut config, mut params, mut out, mut threads, mut quiet) =
        (None, None, "paper".to_string(), None, None, None, None, false);
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--gamma" => {
                let v = value(&a, it.next())?;
                gamma = Some(v.parse::<f64>().map_err(|_| format!("--gamma: '{v}' is not a number"))?);
            }
            "--seed" => {
                let v = value(&a, it.next())?;
                seed = Some(v.parse::<u64>().map_err(|_| format!("--seed: '{v}' is not a whole number ≥ 0"))?);
            }
            "--preset" => preset = value(&a, it.next())?,
            "--config" => config = Some(PathBuf::from(value(&a, it.next())?)),
            "--params" => params = Some(PathBuf::from(value(&a, it.next())?)),
            "--out" => out = Some(PathBuf::from(value(&a, it.next())?)),
            "--threads" => {
                let v = value(&a, it.next())?;
                threads = Some(
                    v.parse::<usize>()
                        .ok()
                        .filter(|&n| n >= 1)
                        .ok_or(format!("--threads: '{v}' must be a whole number ≥ 1"))?,
                );
            }
            "--quiet" => quiet = true,
            other => return Err(format!("unknown argument '{other}' (see bundle-test --help)")),
        }
    }
    let mut cfg = RunConfig::preset(&preset).map_err(|e| e.to_string())?;
    if let Some(path) = &config {
        let text = std::fs::read_to_string(path).map_err(|e| format!("--config {}: {e}", path.display()))?;
        cfg = RunConfig::from_toml_over(&cfg, &text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Some(g) = gamma {
        cfg.crosslinks.gamma = g;
    }
    if let Some(s) = seed {
        cfg.crosslinks.seed = s;
    }
    cfg.validate().map_err(|e| e.to_string().replace("config: crosslinks.gamma", "--gamma (crosslinks.gamma)"))?;
    let params = match &params {
        Some(p) => ModelParams::read(p).map_err(|e| format!("--params: {e}"))?,
        None => ModelParams::paper_defaults(),
    };
    let out = out.unwrap_or_else(|| {
        PathBuf::from(format!("runs/tension-{preset}-g{}-s{}", cfg.crosslinks.gamma, cfg.crosslinks.seed))
    });
    Ok(Cli { cfg, params, out, threads, quiet })
}

fn table(s: &Summary, dir: &std::path::Path) -> String {
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
    let mut t = String::new();
    t += &format!("bundle-test: γ = {}, seed {}, {} elements, {} tubes\n", s.gamma, s.seed, s.elements, s.tubes);
    t += &format!(
        "  Young's modulus E          {:>10} GPa  (window {} % strain)\n",
        f(s.E_GPa),
        s.E_window_percent.map_or("n/a".into(), |w| format!("{:.3}–{:.3}", w.0, w.1))
    );
    t += &format!("  secant modulus sigma_c/eps_c {:>8} GPa\n", f(s.E_secant_GPa));
    t += &format!("  peak stress sigma_c        {:>10.3} GPa\n", s.sigma_c_GPa);
    t += &format!("  strain at peak eps_c       {:>10.3} %\n", s.eps_c_percent);
    t += &format!("  cross-links (broken)       {:>10} ({})\n", s.crosslinks, s.crosslinks_broken);
    t += &format!("  energy balance max error   {:>10.2e} of external work\n", s.energy_balance_max_rel_error);
    t += &format!("  temperature rise           {:>10.1} K\n", s.temperature_rise_K);
    if let Some(r) = &s.relaxation {
        t += &format!(
            "  relaxation: length {:+.3} %, strain energy {:+.3} kJ/kg, potential {:+.3} kJ/kg\n",
            r.length_change_percent, r.strain_energy_change_kj_per_kg, r.potential_change_kj_per_kg
        );
    }
    t += &format!(
        "  {} steps in {:.1} s ({:.2} ms/step); final strain {:.2} %\n",
        s.steps, s.wall_seconds, s.ms_per_step, s.final_strain_percent
    );
    t += &format!("  results in {}\n", dir.display());
    t
}

fn finish(mut test: TensileTest, quiet: bool) -> Result<(), RunError> {
    test.progress = !quiet;
    let summary = test.run()?;
    let dir = test.out_dir().expect("output folder set").to_path_buf();
    write_results(&test, &dir, &summary)?;
    print!("{}", table(&summary, &dir));
    Ok(())
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() || args.iter().any(|a| a == "-h" || a == "--help") {
        print!("{HELP}");
        return if args.is_empty() { ExitCode::from(2) } else { ExitCode::SUCCESS };
    }
    let cmd = args.remove(0);
    let result = match cmd.as_str() {
        "tension" => match parse_tension(args) {
            Err(e) => {
                eprintln!("bundle-test: {e}");
                return ExitCode::from(2);
            }
            Ok(cli) => {
                if let Some(n) = cli.threads {
                    let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
                }
                TensileTest::new(cli.cfg, cli.params)
                    .and_then(|t| t.with_output(&cli.out))
                    .and_then(|t| finish(t, cli.quiet))
            }
        },
        "resume" => match args.first() {
            None => {
                eprintln!("bundle-test: resume needs the run folder");
                return ExitCode::from(2);
            }
            Some(dir) => TensileTest::resume(std::path::Path::new(dir))
                .and_then(|t| finish(t, args.iter().any(|a| a == "--quiet"))),
        },
        other => {
            eprintln!("bundle-test: unknown command '{other}' (tension, resume)");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bundle-test: {e}");
            ExitCode::from(1)
        }
    }
}
