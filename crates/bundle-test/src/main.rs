//! `bundle-test`: the cross-linked CNT bundle tensile test.

use std::path::PathBuf;
use std::process::ExitCode;

use bundle_test::config::VdwChoice;
use bundle_test::output::{summary_table, write_results};
use bundle_test::{RunConfig, RunError, TensileTest};
use cnt_calib::ModelParams;

const HELP: &str = "\
bundle-test: tensile test of a cross-linked (10,10) CNT bundle (DEM)

USAGE:
  bundle-test tension [--gamma G] [--seed S] [--preset paper|small] [--config FILE]
                      [--params FILE] [--out DIR] [--threads N] [--quiet] [--force]
  bundle-test resume DIR [--threads N] [--quiet]
  bundle-test config [--preset paper|small]   the whole configuration as a commented TOML file
  bundle-test pullout [--law paper|fitted|isotropic] [--segments N] [--distance A]
                      [--preset P] [--config FILE] [--params FILE] [--out DIR]
                      the drag force on one tube pulled through a 7-tube bundle

  --gamma G        cross-link density γ in [0, 1]                    [0.2]
  --seed S         seed of the cross-link placement                   [1]
  --preset P       paper (19 tubes x 4 x 50 segments) or small        [paper]
  --config FILE    TOML overriding any parameter (see docs/bundle-test.md)
  --params FILE    model parameters written by cnt-calib --out        [paper values]
  --out DIR        output folder        [runs/tension-<preset>-g<G>-s<S>]
  --threads N      worker threads, 1 to 4 x the cores                 [all cores]
  --quiet          no progress on stderr
  --force          start over in a folder that holds a run

  --version        version and git commit of this build

Exit codes: 0 done, 2 bad input (nothing run), 1 failure during the run.
";

struct Cli {
    cfg: RunConfig,
    params: ModelParams,
    out: PathBuf,
    threads: Option<usize>,
    quiet: bool,
    force: bool,
}

fn value(flag: &str, v: Option<String>) -> Result<String, String> {
    v.ok_or_else(|| format!("{flag} needs a value"))
}

/// The most worker threads allowed: four per core.
fn max_threads() -> usize {
    4 * std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn parse_threads(v: &str) -> Result<usize, String> {
    let most = max_threads();
    v.parse::<usize>()
        .ok()
        .filter(|n| (1..=most).contains(n))
        .ok_or(format!("--threads: '{v}' is out of range; allowed a whole number from 1 to {most} (4 per core)"))
}

/// The flags of `tension`, before any file is read.
#[derive(Default)]
struct Flags {
    gamma: Option<f64>,
    seed: Option<u64>,
    preset: Option<String>,
    config: Option<PathBuf>,
    params: Option<PathBuf>,
    out: Option<PathBuf>,
    threads: Option<usize>,
    quiet: bool,
    force: bool,
}

fn parse_flags(args: Vec<String>) -> Result<Flags, String> {
    let mut f = Flags::default();
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--gamma" => {
                let v = value(&a, it.next())?;
                f.gamma = Some(v.parse::<f64>().map_err(|_| format!("--gamma: '{v}' is not a number"))?);
            }
            "--seed" => {
                let v = value(&a, it.next())?;
                f.seed =
                    Some(v.parse::<u64>().ok().filter(|&s| s <= i64::MAX as u64).ok_or(format!(
                        "--seed: '{v}' is out of range; allowed a whole number from 0 to {}",
                        i64::MAX
                    ))?);
            }
            "--preset" => f.preset = Some(value(&a, it.next())?),
            "--config" => f.config = Some(PathBuf::from(value(&a, it.next())?)),
            "--params" => f.params = Some(PathBuf::from(value(&a, it.next())?)),
            "--out" => {
                let v = value(&a, it.next())?;
                if v.trim().is_empty() {
                    return Err("--out needs a folder, not an empty name".into());
                }
                f.out = Some(PathBuf::from(v));
            }
            "--threads" => f.threads = Some(parse_threads(&value(&a, it.next())?)?),
            "--quiet" => f.quiet = true,
            "--force" => f.force = true,
            other => return Err(format!("unknown argument '{other}' (see bundle-test --help)")),
        }
    }
    Ok(f)
}

fn parse_tension(args: Vec<String>) -> Result<Cli, String> {
    let f = parse_flags(args)?;
    let preset = f.preset.clone().unwrap_or_else(|| "paper".into());
    let mut cfg = RunConfig::preset(&preset).map_err(|e| e.to_string())?;
    if let Some(path) = &f.config {
        let text = std::fs::read_to_string(path).map_err(|e| format!("--config {}: {e}", path.display()))?;
        cfg = RunConfig::from_toml_over(&cfg, &text).map_err(|e| format!("{}: {e}", path.display()))?;
        cfg.validate().map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Some(g) = f.gamma {
        cfg.crosslinks.gamma = g;
    }
    if let Some(s) = f.seed {
        cfg.crosslinks.seed = s;
    }
    cfg.validate().map_err(|e| match e.key.as_str() {
        "crosslinks.gamma" if f.gamma.is_some() => format!("--gamma: {}", e.msg),
        _ => e.to_string(),
    })?;
    let params = match &f.params {
        Some(p) => ModelParams::read(p).map_err(|e| format!("--params: {e}"))?,
        None => ModelParams::paper_defaults(),
    };
    let out = f.out.unwrap_or_else(|| {
        PathBuf::from(format!("runs/tension-{preset}-g{}-s{}", cfg.crosslinks.gamma, cfg.crosslinks.seed))
    });
    Ok(Cli { cfg, params, out, threads: f.threads, quiet: f.quiet, force: f.force })
}

/// Refuses to start over in a folder holding a run unless `force`.
fn check_folder(out: &std::path::Path, force: bool) -> Result<(), String> {
    if force {
        return Ok(());
    }
    if out.join("summary.json").exists() {
        return Err(format!("{} holds a finished run; --force overwrites it", out.display()));
    }
    if out.join("checkpoint.bin").exists() {
        return Err(format!(
            "{} holds an unfinished run; `bundle-test resume {}` continues it, --force starts over",
            out.display(),
            out.display()
        ));
    }
    Ok(())
}

/// `resume DIR [--threads N] [--quiet]`: (folder, threads, quiet).
fn parse_resume(args: Vec<String>) -> Result<(PathBuf, Option<usize>, bool), String> {
    let (mut dir, mut threads, mut quiet) = (None, None, false);
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--threads" => threads = Some(parse_threads(&value(&a, it.next())?)?),
            "--quiet" => quiet = true,
            f if f.starts_with("--") => {
                return Err(format!("resume: '{f}' is not used by resume (the run keeps its own configuration; allowed: --threads N, --quiet)"))
            }
            d if dir.is_none() => dir = Some(PathBuf::from(d)),
            d => return Err(format!("resume: a second folder '{d}'; give one run folder")),
        }
    }
    Ok((dir.ok_or("resume needs the run folder")?, threads, quiet))
}

fn finish(mut test: TensileTest, quiet: bool) -> Result<(), RunError> {
    test.progress = !quiet;
    let summary = test.run()?;
    let dir = test.out_dir().expect("output folder set").to_path_buf();
    write_results(&test, &dir, &summary)?;
    print!("{}", summary_table(&summary, &dir));
    if summary.energy_balance_max_rel_error > 0.01 {
        eprintln!(
            "bundle-test: warning: the energy balance is off by {:.1} % of the external work (above 1 %): the time step protocol.dt_fs = {} fs is too large for this run; results are not reliable",
            100.0 * summary.energy_balance_max_rel_error,
            test.cfg.protocol.dt_fs
        );
    }
    Ok(())
}

/// `pullout [--law L] [--segments N] [--distance A] [--preset P] [--config FILE] [--params FILE] [--out DIR]`:
/// pulls the central tube of a 7-tube bundle and writes its drag-force curve.
fn pullout_command(args: Vec<String>) -> Result<(), String> {
    let (mut law, mut segments, mut distance, mut rest) = (VdwChoice::Paper, 20u32, 3.0 * 13.56, Vec::new());
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--law" => {
                let v = value(&a, it.next())?;
                law = toml::Value::String(v.clone())
                    .try_into()
                    .map_err(|_| format!("--law: '{v}' is not one of paper, fitted, isotropic"))?;
            }
            "--segments" => {
                let v = value(&a, it.next())?;
                segments = v
                    .parse()
                    .ok()
                    .filter(|n| (4..=1000).contains(n))
                    .ok_or(format!("--segments: '{v}' is out of range; allowed a whole number from 4 to 1000"))?;
            }
            "--distance" => {
                let v = value(&a, it.next())?;
                distance = v
                    .parse::<f64>()
                    .ok()
                    .filter(|d| *d > 0.0 && *d <= 1000.0)
                    .ok_or(format!("--distance: '{v}' is out of range; allowed > 0 to 1000 Å"))?;
            }
            _ => rest.push(a),
        }
    }
    let f = parse_flags(rest)?;
    let preset = f.preset.clone().unwrap_or_else(|| "paper".into());
    let mut cfg = RunConfig::preset(&preset).map_err(|e| e.to_string())?;
    if let Some(path) = &f.config {
        let text = std::fs::read_to_string(path).map_err(|e| format!("--config {}: {e}", path.display()))?;
        cfg = RunConfig::from_toml_over(&cfg, &text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let params = match &f.params {
        Some(p) => ModelParams::read(p).map_err(|e| format!("--params: {e}"))?,
        None => ModelParams::paper_defaults(),
    };
    let law_name = bundle_test::config::choice_name(&law);
    let out = f.out.unwrap_or_else(|| PathBuf::from(format!("runs/pullout-{law_name}")));
    let speed = cfg.protocol.grip_speed_a_per_fs;
    let p = bundle_test::pullout::pullout(&cfg, &params, law, segments, speed, distance).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let nn = bundle_test::run::nn;
    let mut csv = String::from("displacement_A,force_nN\n");
    for (u, force) in &p.samples {
        csv += &format!("{u:.4},{:.6}\n", nn(*force));
    }
    let curve: Vec<(f64, f64)> = p.samples.iter().map(|&(u, force)| (u, nn(force))).collect();
    let title = format!("Pulling one tube through a 7-tube bundle ({law_name} vdW)");
    let svg = bundle_test::svg::line_plot(
        &title,
        "displacement (Å)",
        "drag force (nN)",
        &[bundle_test::svg::Series { label: &law_name, points: &curve }],
    );
    for (name, text) in [("pullout.csv", csv), ("pullout.svg", svg)] {
        dem_core::io::atomic_write(&out.join(name), text.as_bytes())
            .map_err(|e| format!("{}: {e}", out.join(name).display()))?;
    }
    println!(
        "bundle-test pullout ({law_name} vdW, {segments}-segment tube, {distance} Å at {speed} Å/fs): mean drag {:.3} nN, peak-to-peak {:.3} nN over the second half\n  results in {}",
        nn(p.mean_force_ev_per_a),
        nn(p.force_span_ev_per_a),
        out.display()
    );
    Ok(())
}

/// `config [--preset P]`: the preset's configuration.
fn parse_config(args: Vec<String>) -> Result<RunConfig, String> {
    let mut it = args.into_iter();
    let mut preset = "paper".to_string();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--preset" => preset = value(&a, it.next())?,
            other => return Err(format!("config: unknown argument '{other}' (allowed: --preset paper|small)")),
        }
    }
    RunConfig::preset(&preset).map_err(|e| e.to_string())
}

fn set_threads(n: Option<usize>) {
    if let Some(n) = n {
        let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
    }
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() || args.iter().any(|a| a == "-h" || a == "--help") {
        print!("{HELP}");
        return if args.is_empty() { ExitCode::from(2) } else { ExitCode::SUCCESS };
    }
    if args.iter().any(|a| a == "-V" || a == "--version") {
        println!("bundle-test {}", bundle_test::provenance::version_line());
        return ExitCode::SUCCESS;
    }
    let cmd = args.remove(0);
    let bad = |e: String| {
        eprintln!("bundle-test: {e}");
        ExitCode::from(2)
    };
    let result = match cmd.as_str() {
        "tension" => {
            let cli = match parse_tension(args).and_then(|c| check_folder(&c.out, c.force).map(|()| c)) {
                Ok(c) => c,
                Err(e) => return bad(e),
            };
            set_threads(cli.threads);
            TensileTest::new(cli.cfg, cli.params)
                .and_then(|t| t.with_output(&cli.out))
                .and_then(|t| finish(t, cli.quiet))
        }
        "resume" => {
            let (dir, threads, quiet) = match parse_resume(args) {
                Ok(x) => x,
                Err(e) => return bad(e),
            };
            set_threads(threads);
            TensileTest::resume(&dir).and_then(|t| finish(t, quiet))
        }
        "pullout" => {
            return match pullout_command(args) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => bad(e),
            };
        }
        "config" => {
            return match parse_config(args) {
                Ok(cfg) => {
                    print!("{}", bundle_test::config::commented_toml(&cfg));
                    ExitCode::SUCCESS
                }
                Err(e) => bad(e),
            };
        }
        other => return bad(format!("unknown command '{other}' (tension, resume, config, pullout)")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bundle-test: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
