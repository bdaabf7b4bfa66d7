//! The paper-reproduction suite behind `cargo xtask reproduce`.
//!
//! One parameter set for every case: Table I over several seeds, the α and
//! β sweeps of Fig. 4b,c, the MD comparison, the paper vs fitted vdW sets,
//! sensitivity runs (grip speed, viscosity, counting basis, stagger) and the
//! isotropic-versus-anisotropic pull-out. Writes `table1.csv`, `report.md`
//! with SVG figures, and every run's own outputs under `runs/`.
//! Cases that differ only in α or in the loading protocol compute their
//! common first steps once (`fork_bases`, bundle_test::fork).

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Instant;

use bundle_test::config::{LinkBasis, Stagger, VdwChoice};
use bundle_test::fork::{comparable, latest_admitted, ForkRecorder};
use bundle_test::output::{chains_projection, energy_plot, slip_map, write_results};
use bundle_test::pullout::{pullout, Pullout};
use bundle_test::svg::{line_plot, Series};
use bundle_test::{Fork, RunConfig, Summary, TensileTest};
use cnt_calib::{CalibInputs, ModelParams};
use dem_core::io::atomic_write;

pub mod study;
pub use study::{study, StudyOptions};

/// Suite options.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Small preset, for a check in minutes.
    pub quick: bool,
    /// Output folder (default `docs/reproduction`, or `target/reproduction-quick` with --quick).
    pub out: Option<PathBuf>,
    /// Rebuild `table1.csv`, the figures and `report.md` from the runs
    /// already in the output folder, without running them again.
    pub report_only: bool,
    /// Read back the cases already finished in the output folder (same
    /// configuration) and run only the others.
    pub resume: bool,
    /// Cases run at a time, each on its own share of the threads; 0 (the
    /// default): one case per thread.
    pub jobs: usize,
    /// Run every case from the start, sharing no steps between cases
    /// (the results are the same bits; this only costs more time).
    pub no_share: bool,
}

/// One case of the suite.
#[derive(Clone, Debug)]
struct Case {
    id: String,
    group: &'static str,
    cfg: RunConfig,
}

/// A finished case.
struct Done {
    case: Case,
    summary: Summary,
    curve: Vec<(f64, f64)>,
    energy_svg: String,
    slip_svg: String,
    chains_svg: String,
}

const SEEDS: [u64; 3] = [1, 2, 3];
const GAMMAS: [f64; 4] = [0.0, 0.1, 0.2, 0.5];
const MULTIPLIERS: [f64; 4] = [0.5, 1.0, 2.0, 4.0];

fn cases(base: &RunConfig) -> Vec<Case> {
    let mk = |id: String, group: &'static str, f: &dyn Fn(&mut RunConfig)| {
        let mut cfg = base.clone();
        f(&mut cfg);
        Case { id, group, cfg }
    };
    let mut v = Vec::new();
    for g in GAMMAS {
        // Without cross-links the seed changes nothing (the stagger is
        // regular), so γ = 0 runs once; its spread is 0 by construction.
        let seeds: &[u64] = if g == 0.0 { &SEEDS[..1] } else { &SEEDS };
        for &s in seeds {
            v.push(mk(format!("table1-g{g}-s{s}"), "table1", &|c| {
                c.crosslinks.gamma = g;
                c.crosslinks.seed = s;
            }));
        }
    }
    for a in MULTIPLIERS.iter().filter(|&&a| a != 1.0) {
        v.push(mk(format!("fig4b-alpha{a}"), "fig4b", &|c| {
            c.crosslinks.gamma = 0.2;
            c.crosslinks.alpha = *a;
        }));
    }
    for b in MULTIPLIERS.iter().filter(|&&b| b != 1.0) {
        v.push(mk(format!("fig4c-beta{b}"), "fig4c", &|c| {
            c.crosslinks.gamma = 0.2;
            c.crosslinks.beta = *b;
        }));
    }
    v.push(mk("md-g0.5-alpha2".into(), "md", &|c| {
        c.crosslinks.gamma = 0.5;
        c.crosslinks.alpha = 2.0;
    }));
    // Grip speed at γ = 0.2 only: at γ = 0 the peak is set by vdW sliding,
    // which the viscous run below probes.
    v.push(mk("sens-g0.2-halfspeed".into(), "sensitivity", &|c| {
        c.crosslinks.gamma = 0.2;
        c.protocol.grip_speed_a_per_fs *= 0.5;
    }));
    for g in [0.0, 0.2] {
        v.push(mk(format!("sens-g{g}-viscous10x"), "sensitivity", &|c| {
            c.crosslinks.gamma = g;
            c.model.viscous_c *= 10.0;
        }));
    }
    v.push(mk("sens-g0.2-nvdw-basis".into(), "sensitivity", &|c| {
        c.crosslinks.gamma = 0.2;
        c.crosslinks.basis = LinkBasis::PaperNvdw;
    }));
    v.push(mk("sens-g0.2-no-stagger".into(), "sensitivity", &|c| {
        c.crosslinks.gamma = 0.2;
        c.bundle.stagger = Stagger::None;
    }));
    for g in [0.0, 0.2] {
        v.push(mk(format!("fitted-g{g}"), "vdw_sets", &|c| {
            c.crosslinks.gamma = g;
            c.model.vdw = VdwChoice::Fitted;
        }));
    }
    // Sensitivity: each changes one thing against the γ = 0.2 (and γ = 0) seed-1 runs.
    v
}

fn paper_table(root: &Path) -> Result<Vec<[f64; 4]>, String> {
    let p = root.join("data/paper/table1.csv");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("gamma") && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| format!("{}: {e}", p.display()))?;
            v.try_into().map_err(|_| format!("{}: expected 4 columns", p.display()))
        })
        .collect()
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 { (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    (m, sd)
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), String> {
    atomic_write(&dir.join(name), text.as_bytes()).map_err(|e| format!("{}: {e}", dir.join(name).display()))
}

fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace").to_path_buf()
}

/// Jiffies of all CPUs since boot, (all states, steal), from Linux's
/// /proc/stat; None elsewhere. Steal is time the VM's host ran other work
/// on these CPUs, which slows every run on a shared machine.
fn cpu_jiffies() -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    // user nice system idle iowait irq softirq steal (guest time is within user).
    let v: Vec<u64> = line.split_whitespace().skip(1).take(8).map(|x| x.parse().ok()).collect::<Option<_>>()?;
    (v.len() == 8).then(|| (v.iter().sum(), v[7]))
}

/// The fraction of CPU time stolen between two [`cpu_jiffies`] readings.
fn steal_fraction(before: Option<(u64, u64)>, after: Option<(u64, u64)>) -> Option<f64> {
    let ((t0, s0), (t1, s1)) = (before?, after?);
    (t1 > t0).then(|| s1.saturating_sub(s0) as f64 / (t1 - t0) as f64)
}

/// How the cases of a measured suite ran.
#[derive(Clone, Copy)]
struct Exec {
    /// Cases at a time.
    jobs: usize,
    /// Threads per case.
    threads: usize,
    /// Fraction of CPU time stolen by the VM's host during the suite.
    steal: Option<f64>,
}

/// Runs the suite; returns the output folder.
pub fn reproduce(opts: &Options) -> Result<PathBuf, String> {
    let t_suite = Instant::now();
    let cpu0 = cpu_jiffies();
    let root = workspace_root();
    let out = opts.out.clone().unwrap_or_else(|| {
        if opts.quick {
            root.join("target/reproduction-quick")
        } else {
            root.join("docs/reproduction")
        }
    });
    std::fs::create_dir_all(out.join("runs")).map_err(|e| format!("{}: {e}", out.display()))?;
    let paper = paper_table(&root)?;
    let (calib, params) = suite_params()?;
    let base = if opts.quick { RunConfig::small() } else { RunConfig::paper() };
    let list = cases(&base);
    let pulls = pullouts(&out, &base, &params, opts)?;
    // A case already finished in this folder (same configuration) is read
    // back instead of run again, so an interrupted suite resumes.
    let mut slots: Vec<Option<CaseResult>> = list
        .iter()
        .map(|case| {
            let d = (opts.resume || opts.report_only).then(|| load_done(&out, case).ok()).flatten();
            match d {
                Some(d) => Some(Ok(d)),
                None if opts.report_only => Some(Err(
                    "not run yet: the suite was stopped before it; `cargo xtask reproduce --resume` runs it".into(),
                )),
                None => None,
            }
        })
        .collect();
    for (k, (case, slot)) in list.iter().zip(&slots).enumerate() {
        if let Some(Ok(_)) = slot {
            eprintln!(
                "reproduce: [{}/{}] {:<26} read from {}",
                k + 1,
                list.len(),
                case.id,
                out.join("runs").join(&case.id).display()
            );
        }
    }
    let pending: Vec<usize> = (0..list.len()).filter(|&k| slots[k].is_none()).collect();
    // RAYON_NUM_THREADS or the core count: the threads the cases share out.
    let threads = rayon::current_num_threads();
    // By default one case per thread: two one-thread cases at once took 6–31 %
    // less machine time per step than one two-thread case (docs/performance.md).
    let jobs = if opts.jobs == 0 { threads } else { opts.jobs };
    let jobs = jobs.clamp(1, pending.len().max(1));
    let per_job = (threads / jobs).max(1);
    eprintln!(
        "reproduce: {} cases to run, {jobs} at a time with {per_job} thread(s) each (--jobs sets the cases, RAYON_NUM_THREADS the threads)",
        pending.len(),
    );
    let bases = if opts.no_share { vec![None; list.len()] } else { fork_bases(&list) };
    let ran = run_cases(&list, &bases, &pending, &out, &params, (jobs, per_job))?;
    let steal = steal_fraction(cpu0, cpu_jiffies());
    let exec = (!pending.is_empty()).then_some(Exec { jobs, threads: per_job, steal });
    for (k, r) in ran {
        slots[k] = Some(r);
    }
    let mut done: Vec<Done> = Vec::new();
    let mut failed: Vec<(String, String)> = Vec::new();
    for (case, slot) in list.iter().zip(slots) {
        match slot {
            Some(Ok(d)) => done.push(d),
            Some(Err(e)) => failed.push((case.id.clone(), e)),
            None => failed.push((case.id.clone(), "not run: the suite stopped on an earlier error".into())),
        }
    }
    if done.is_empty() {
        return Err("no case finished".into());
    }
    let suite_seconds = if opts.report_only {
        done.iter().map(|d| d.summary.wall_seconds).sum::<f64>()
    } else {
        t_suite.elapsed().as_secs_f64()
    };
    report(&out, opts, &paper, Outcome { done: &done, failed: &failed, pulls: &pulls }, &calib, suite_seconds, exec)?;
    Ok(out)
}

/// The one parameter set of every case: the paper's values for
/// everything, plus cnt-calib's fitted vdW set; with the calibration report.
fn suite_params() -> Result<(cnt_calib::CalibReport, ModelParams), String> {
    eprintln!("calibrating (cnt-calib) ...");
    let calib = cnt_calib::run(&CalibInputs::default()).map_err(|e| e.to_string())?;
    let params = ModelParams { vdw_fitted: calib.model.vdw_fitted, ..ModelParams::paper_defaults() };
    Ok((calib, params))
}

/// A finished case, or why it failed.
type CaseResult = Result<Done, String>;

/// For each case of `list`, the case whose forks it continues from
/// (bundle_test::fork): among cases equal but for α and the loading
/// protocol, the one with the largest α (the first on a tie) runs from the
/// start and records forks; the others continue from the latest fork they
/// would have passed through themselves, so the relaxation and early
/// loading they share is computed once, with the same bits.
fn fork_bases(list: &[Case]) -> Vec<Option<usize>> {
    let key: Vec<RunConfig> = list.iter().map(|c| comparable(&c.cfg, true)).collect();
    (0..list.len())
        .map(|k| {
            let group = (0..list.len()).filter(|&j| key[j] == key[k]);
            let base = group
                .reduce(|b, j| if list[j].cfg.crosslinks.alpha > list[b].cfg.crosslinks.alpha { j } else { b })
                .expect("k is in its own group");
            (base != k).then_some(base)
        })
        .collect()
}

/// Steps between the forks a base case records during loading.
const FORK_EVERY: u64 = 500;

/// Runs the cases `pending` (indices into `list`; `bases` from
/// [`fork_bases`]), `jobs` at a time, each worker on its own pool of
/// `per_job` threads, so a case keeps its own
/// data in its core's cache. (One pool shared by all cases was tried: an
/// idle thread then picks up a whole other case inside a wait, and the
/// case it left stalls until that one ends.) Results do not depend on the
/// threads (fixed chunks, fixed reduction order). Bases of forks
/// ([`fork_bases`]) go first; a case with a pending base waits for it.
/// Returns each case's result by index; Err only for an output that could
/// not be written.
fn run_cases(
    list: &[Case],
    bases: &[Option<usize>],
    pending: &[usize],
    out: &Path,
    params: &ModelParams,
    (jobs, per_job): (usize, usize),
) -> Result<Vec<(usize, CaseResult)>, String> {
    // A base already finished (read back) left no forks: its cases run from the start.
    let base_of: Vec<Option<usize>> = bases.iter().map(|b| b.filter(|b| pending.contains(b))).collect();
    let mut order: Vec<usize> = pending.iter().copied().filter(|&k| base_of.contains(&Some(k))).collect();
    order.extend(pending.iter().copied().filter(|&k| !base_of.contains(&Some(k))));
    let queue = Queue {
        list,
        base_of,
        sched: Mutex::new(Sched { waiting: order, forks: Vec::new() }),
        wake: Condvar::new(),
        of: pending.len(),
        finished: AtomicUsize::new(0),
        results: Mutex::new(Vec::new()),
        fatal: Mutex::new(None),
    };
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| queue.work(out, params, per_job));
        }
    });
    if let Some(e) = queue.fatal.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    Ok(queue.results.into_inner().unwrap_or_else(|e| e.into_inner()))
}

/// Which cases are still to start, and the forks of the finished bases.
struct Sched {
    /// Cases not started, in the order they are handed out.
    waiting: Vec<usize>,
    /// Forks of each finished base case, by index.
    forks: Vec<(usize, Arc<Vec<Fork>>)>,
}

/// The cases still to run, shared by the workers of [`run_cases`].
struct Queue<'a> {
    list: &'a [Case],
    /// Each case's base among the pending cases ([`fork_bases`]).
    base_of: Vec<Option<usize>>,
    sched: Mutex<Sched>,
    /// Signalled when a case ends (its forks may be what another waits for).
    wake: Condvar,
    /// Cases to run, for the progress count.
    of: usize,
    /// Cases finished, for the progress count.
    finished: AtomicUsize,
    results: Mutex<Vec<(usize, CaseResult)>>,
    /// An output that could not be written: the workers stop.
    fatal: Mutex<Option<String>>,
}

/// What a case starts from: nothing, or the forks of its base.
type Start = Option<Arc<Vec<Fork>>>;

impl Queue<'_> {
    fn stop(&self, e: String) {
        *self.fatal.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
        self.wake.notify_all();
    }

    fn stopped(&self) -> bool {
        self.fatal.lock().unwrap_or_else(|e| e.into_inner()).is_some()
    }

    /// The next case whose base (if any) has finished, with that base's
    /// forks; waits while only cases with a running base are left. None
    /// when nothing is left (or the suite stopped).
    fn next(&self) -> Option<(usize, Start)> {
        let mut s = self.sched.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if self.stopped() || s.waiting.is_empty() {
                return None;
            }
            // Ready: no base, or a base whose forks are in.
            let ready = s.waiting.iter().enumerate().find_map(|(pos, &k)| match self.base_of[k] {
                None => Some((pos, None)),
                Some(b) => s.forks.iter().find(|(j, _)| *j == b).map(|(_, f)| (pos, Some(f.clone()))),
            });
            if let Some((pos, start)) = ready {
                return Some((s.waiting.remove(pos), start));
            }
            s = self.wake.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    /// A case ended: its forks (empty unless it is a base) become available.
    fn ended(&self, k: usize, forks: Vec<Fork>) {
        let mut s = self.sched.lock().unwrap_or_else(|e| e.into_inner());
        if self.base_of.contains(&Some(k)) {
            s.forks.push((k, Arc::new(forks)));
        }
        // The forks are dropped once no waiting case needs them.
        let needed: Vec<usize> = s.waiting.iter().filter_map(|&j| self.base_of[j]).collect();
        s.forks.retain(|(b, _)| needed.contains(b));
        self.wake.notify_all();
    }

    /// One worker: its own pool of `per_job` threads, then cases until none is left.
    fn work(&self, out: &Path, params: &ModelParams, per_job: usize) {
        let pool = match rayon::ThreadPoolBuilder::new().num_threads(per_job).build() {
            Ok(p) => p,
            Err(e) => return self.stop(format!("thread pool: {e}")),
        };
        while let Some((k, start)) = self.next() {
            let case = &self.list[k];
            // A base keeps only the saved states its cases will start from.
            let followers: Vec<RunConfig> = (0..self.list.len())
                .filter(|&j| self.base_of[j] == Some(k))
                .map(|j| self.list[j].cfg.clone())
                .collect();
            let is_base = !followers.is_empty();
            let record = is_base.then_some(followers);
            let t0 = Instant::now();
            let r = pool.install(|| run_case(case, out, params, start.as_deref().map(Vec::as_slice), record));
            let n = self.finished.fetch_add(1, Ordering::Relaxed) + 1;
            let of = self.of;
            let (r, forks) = match r {
                Ok(r) => r,
                Err(e) => {
                    self.ended(k, Vec::new());
                    return self.stop(e);
                }
            };
            match &r {
                Ok(d) => eprintln!(
                    "reproduce: [{n}/{of}] {:<26} E {:>7} GPa  σ_c {:6.3} GPa  ε_c {:5.2} %  ({:.0} s, {:.2} ms/step{})",
                    case.id,
                    d.summary.E_GPa.map_or("n/a".into(), |e| format!("{e:.1}")),
                    d.summary.sigma_c_GPa,
                    d.summary.eps_c_percent,
                    t0.elapsed().as_secs_f64(),
                    d.summary.ms_per_step,
                    match self.base_of[k] {
                        Some(b) if d.summary.inherited_steps > 0 => format!(
                            "; its first {} of {} steps from {}",
                            d.summary.inherited_steps, d.summary.steps, self.list[b].id
                        ),
                        _ => String::new(),
                    }
                ),
                // One failed case is reported, not allowed to sink the suite.
                Err(e) => eprintln!("reproduce: [{n}/{of}] {:<26} FAILED: {e}", case.id),
            }
            if is_base {
                let steps: Vec<u64> = forks.iter().map(|f| f.step).collect();
                eprintln!(
                    "reproduce: {} kept its saved states at steps {steps:?} for the cases that continue from it",
                    case.id
                );
            }
            self.results.lock().unwrap_or_else(|e| e.into_inner()).push((k, r));
            self.ended(k, forks);
        }
    }
}

/// Runs one case into `out/runs/<id>` and writes its results and figures:
/// from the latest of `forks` that admits it, else from the start;
/// recording the forks that the runs in `record` will start from. Ok(Err)
/// is a failed run (reported in the suite); Err is an output that could
/// not be written (stops the suite).
fn run_case(
    case: &Case,
    out: &Path,
    params: &ModelParams,
    forks: Option<&[Fork]>,
    record: Option<Vec<RunConfig>>,
) -> Result<(CaseResult, Vec<Fork>), String> {
    let dir = out.join("runs").join(&case.id);
    let fork = forks.and_then(|f| latest_admitted(f, &case.cfg, params));
    let result = match fork {
        Some(f) => TensileTest::from_fork(case.cfg.clone(), params.clone(), f),
        None => TensileTest::new(case.cfg.clone(), params.clone()),
    }
    .and_then(|t| t.with_output(&dir))
    .and_then(|mut t| {
        let mut recorder = match record {
            Some(runs) => Some(ForkRecorder::new(&t, FORK_EVERY)?.keep_only_for(runs)),
            None => None,
        };
        let summary = match recorder.as_mut() {
            Some(r) => t.run_plus(&mut [r])?,
            None => t.run()?,
        };
        Ok((t, summary, recorder.map_or_else(Vec::new, ForkRecorder::into_forks)))
    });
    let (t, summary, forks) = match result {
        Ok(x) => x,
        Err(e) => return Ok((Err(e.to_string()), Vec::new())),
    };
    write_results(&t, &dir, &summary).map_err(|e| format!("{}: {e}", case.id))?;
    let d = Done {
        case: case.clone(),
        curve: t.state.samples.iter().map(|s| (s.strain_percent, s.stress_gpa)).collect(),
        energy_svg: energy_plot(&t),
        slip_svg: slip_map(&t),
        chains_svg: chains_projection(&t),
        summary,
    };
    for (name, svg) in [("energy.svg", &d.energy_svg), ("slip.svg", &d.slip_svg), ("chains.svg", &d.chains_svg)] {
        write(&dir, name, svg)?;
    }
    let _ = std::fs::remove_file(dir.join("checkpoint.bin"));
    Ok((Ok(d), forks))
}

/// The two pull-outs (anisotropic and isotropic law), read from
/// `pullout.json` in report-only mode when present, else run and saved there.
fn pullouts(out: &Path, base: &RunConfig, params: &ModelParams, opts: &Options) -> Result<Vec<Pullout>, String> {
    let file = out.join("pullout.json");
    if opts.report_only || opts.resume {
        if let Ok(text) = std::fs::read_to_string(&file) {
            return serde_json::from_str(&text).map_err(|e| format!("{}: {e}", file.display()));
        }
    }
    eprintln!("reproduce: pulling one tube out of a 7-tube bundle (anisotropic, then isotropic law) ...");
    let pull_speed = base.protocol.grip_speed_a_per_fs;
    let pulls: Vec<Pullout> = [VdwChoice::Paper, VdwChoice::Isotropic]
        .iter()
        .map(|&law| pullout(base, params, law, if opts.quick { 12 } else { 20 }, pull_speed, 3.0 * 13.56))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    write(out, "pullout.json", &serde_json::to_string(&pulls).expect("pull-outs serialise"))?;
    Ok(pulls)
}

/// A finished case read back from its folder: the summary and the
/// stress-strain curve; its figures are the ones the suite already wrote.
fn load_done(out: &Path, case: &Case) -> Result<Done, String> {
    let dir = out.join("runs").join(&case.id);
    let read = |name: &str| -> Result<String, String> {
        std::fs::read_to_string(dir.join(name))
            .map_err(|e| format!("{}: {e} (run the suite first)", dir.join(name).display()))
    };
    let saved: RunConfig =
        toml::from_str(&read("config.toml")?).map_err(|e| format!("{}/config.toml: {e}", dir.display()))?;
    if saved != case.cfg {
        return Err(format!("{}: saved configuration differs from the case", dir.display()));
    }
    let summary: Summary =
        serde_json::from_str(&read("summary.json")?).map_err(|e| format!("{}/summary.json: {e}", dir.display()))?;
    let csv = read("stress_strain.csv")?;
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        head.iter().position(|h| *h == name).ok_or(format!("{}/stress_strain.csv: no column {name}", dir.display()))
    };
    let (ce, cs) = (col("strain_percent")?, col("stress_GPa")?);
    let mut curve = Vec::new();
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        let num = |k: usize| v.get(k).and_then(|x| x.parse::<f64>().ok());
        if let (Some(e), Some(st)) = (num(ce), num(cs)) {
            curve.push((e, st));
        }
    }
    Ok(Done {
        case: case.clone(),
        summary,
        curve,
        energy_svg: read("energy.svg").unwrap_or_default(),
        slip_svg: read("slip.svg").unwrap_or_default(),
        chains_svg: read("chains.svg").unwrap_or_default(),
    })
}

fn find<'a>(done: &'a [Done], id: &str) -> Option<&'a Done> {
    done.iter().find(|d| d.case.id == id)
}

/// What the suite produced: finished cases, cases missing with the reason,
/// and the pull-outs.
struct Outcome<'a> {
    done: &'a [Done],
    failed: &'a [(String, String)],
    pulls: &'a [Pullout],
}

fn report(
    out: &Path,
    opts: &Options,
    paper: &[[f64; 4]],
    outcome: Outcome,
    calib: &cnt_calib::CalibReport,
    suite_seconds: f64,
    exec: Option<Exec>,
) -> Result<(), String> {
    let Outcome { done, failed, pulls } = outcome;
    // Table I over seeds.
    let mut csv = String::from("gamma,E_GPa_mean,E_GPa_sd,sigma_c_GPa_mean,sigma_c_GPa_sd,eps_c_percent_mean,eps_c_percent_sd,E_GPa_paper,sigma_c_GPa_paper,eps_c_percent_paper,E_rel_err,sigma_c_rel_err,eps_c_rel_err,E_secant_GPa_mean\n");
    let mut md_rows = String::new();
    let mut score = Table1Score::default();
    for row in paper {
        let g = row[0];
        let runs: Vec<&Done> =
            done.iter().filter(|d| d.case.group == "table1" && d.case.cfg.crosslinks.gamma == g).collect();
        if runs.is_empty() {
            continue;
        }
        let e: Vec<f64> = runs.iter().filter_map(|d| d.summary.E_GPa).collect();
        let s: Vec<f64> = runs.iter().map(|d| d.summary.sigma_c_GPa).collect();
        let p: Vec<f64> = runs.iter().map(|d| d.summary.eps_c_percent).collect();
        let ((em, es), (sm, ss), (pm, ps)) = (mean_sd(&e), mean_sd(&s), mean_sd(&p));
        let sec: Vec<f64> = runs.iter().filter_map(|d| d.summary.E_secant_GPa).collect();
        let (secm, _) = mean_sd(&sec);
        let rel = |a: f64, b: f64| (a - b) / b;
        let _ = writeln!(
            csv,
            "{g},{em:.3},{es:.3},{sm:.4},{ss:.4},{pm:.4},{ps:.4},{},{},{},{:.4},{:.4},{:.4},{secm:.3}",
            row[1],
            row[2],
            row[3],
            rel(em, row[1]),
            rel(sm, row[2]),
            rel(pm, row[3])
        );
        for (name, ours, theirs) in [("E", em, row[1]), ("σ_c", sm, row[2]), ("ε_c", pm, row[3])] {
            score.add(name, g, ours, theirs);
        }
        let _ = writeln!(md_rows, "| {g} | {em:.1} ± {es:.1} ({secm:.0}) | {} | {:+.0} % | {sm:.2} ± {ss:.2} | {} | {:+.0} % | {pm:.2} ± {ps:.2} | {} | {:+.0} % |", row[1], 100.0 * rel(em, row[1]), row[2], 100.0 * rel(sm, row[2]), row[3], 100.0 * rel(pm, row[3]));
    }
    write(out, "table1.csv", &csv)?;

    // Figures.
    let curves = |group: &str, ids: &[(&str, String)]| -> String {
        let series: Vec<(String, &Vec<(f64, f64)>)> =
            ids.iter().filter_map(|(id, label)| find(done, id).map(|d| (label.clone(), &d.curve))).collect();
        let s: Vec<Series> = series.iter().map(|(l, c)| Series { label: l, points: c }).collect();
        line_plot(group, "strain (%)", "stress (GPa)", &s)
    };
    let fig4a: Vec<(&str, String)> = vec![
        ("table1-g0-s1", "γ = 0".into()),
        ("table1-g0.1-s1", "γ = 0.1".into()),
        ("table1-g0.2-s1", "γ = 0.2".into()),
        ("table1-g0.5-s1", "γ = 0.5".into()),
    ];
    write(out, "fig4a.svg", &curves("Fig. 4a: cross-link density", &fig4a))?;
    let ids_b: Vec<(String, String)> = MULTIPLIERS
        .iter()
        .map(|&a| (if a == 1.0 { "table1-g0.2-s1".into() } else { format!("fig4b-alpha{a}") }, format!("α = {a}")))
        .collect();
    let ids_b: Vec<(&str, String)> = ids_b.iter().map(|(a, b)| (a.as_str(), b.clone())).collect();
    write(out, "fig4b.svg", &curves("Fig. 4b: cross-link strength α (γ = 0.2)", &ids_b))?;
    let ids_c: Vec<(String, String)> = MULTIPLIERS
        .iter()
        .map(|&b| (if b == 1.0 { "table1-g0.2-s1".into() } else { format!("fig4c-beta{b}") }, format!("β = {b}")))
        .collect();
    let ids_c: Vec<(&str, String)> = ids_c.iter().map(|(a, b)| (a.as_str(), b.clone())).collect();
    write(out, "fig4c.svg", &curves("Fig. 4c: cross-link stiffness β (γ = 0.2)", &ids_c))?;
    for g in ["0", "0.1", "0.2"] {
        if let Some(d) = find(done, &format!("table1-g{g}-s1")) {
            // Empty when rebuilt from disk: the figures written by the runs stay.
            for (name, svg) in [
                (format!("fig3-energy-g{g}.svg"), &d.energy_svg),
                (format!("fig3-slip-g{g}.svg"), &d.slip_svg),
                (format!("fig2-chains-g{g}.svg"), &d.chains_svg),
            ] {
                if !svg.is_empty() {
                    write(out, &name, svg)?;
                }
            }
        }
    }
    let pull_series: Vec<Series> = pulls
        .iter()
        .map(|p| Series {
            label: if p.law == VdwChoice::Paper { "anisotropic" } else { "isotropic" },
            points: &p.samples,
        })
        .collect();
    write(
        out,
        "pullout.svg",
        &line_plot("Pulling one tube through a 7-tube bundle", "displacement (Å)", "drag force (eV/Å)", &pull_series),
    )?;

    // Report.
    let mut r = String::new();
    let mode = if opts.quick {
        "QUICK (small preset: 7 tubes, 2 x 10 segments per row; not the paper's bundle)"
    } else {
        "full (the paper's bundle: 19 tubes, 4 x 50 segments per row)"
    };
    let _ = writeln!(r, "# Reproduction report\n\nGenerated by `cargo xtask reproduce{}`; mode: {mode}. Every number below is computed from the runs in `runs/`; nothing is typed in except the paper's values (`data/paper/table1.csv`).\n", if opts.quick { " --quick" } else { "" });
    let _ = writeln!(r, "## Table I (mean ± sample standard deviation over seeds {:?}, γ = 0 once because without cross-links the seed changes nothing; in brackets the secant modulus σ_c/ε_c)\n\n| γ | E (GPa) | paper | Δ | σ_c (GPa) | paper | Δ | ε_c (%) | paper | Δ |\n|---|---|---|---|---|---|---|---|---|---|\n{md_rows}", SEEDS);
    let _ = writeln!(r, "{}", table1_score(&score));
    let _ = writeln!(r, "![Fig. 4a](fig4a.svg)\n![Fig. 4b](fig4b.svg)\n![Fig. 4c](fig4c.svg)\n");
    let line = |d: &Done| {
        let bound = if peak_at_end(d) { "≥ " } else { "" };
        format!(
            "| {} | {} | {bound}{:.3} | {bound}{:.2} | {}/{} | {:.1} | {:.1e} | {:.0} | {:.2} | {} |",
            d.case.id,
            d.summary.E_GPa.map_or("n/a".into(), |e| format!("{e:.1}")),
            d.summary.sigma_c_GPa,
            d.summary.eps_c_percent,
            d.summary.crosslinks_broken,
            d.summary.crosslinks,
            d.summary.temperature_rise_K,
            d.summary.energy_balance_max_rel_error,
            d.summary.wall_seconds,
            d.summary.ms_per_step,
            d.summary.inherited_steps,
        )
    };
    let _ = writeln!(r, "## Every run\n\n| case | E (GPa) | σ_c (GPa) | ε_c (%) | links broken/placed | ΔT (K) | balance error | wall (s) | ms/step | shared steps |\n|---|---|---|---|---|---|---|---|---|---|");
    for d in done {
        let _ = writeln!(r, "{}", line(d));
    }
    let at_end: Vec<String> = done
        .iter()
        .filter(|d| peak_at_end(d))
        .map(|d| format!("{} ({:.2} % of {:.0} %)", d.case.id, d.summary.eps_c_percent, d.summary.final_strain_percent))
        .collect();
    if !at_end.is_empty() {
        let _ = writeln!(
            r,
            "\n≥: the stress was still rising when the test stopped at its final strain, so σ_c and ε_c are lower bounds: {}.",
            at_end.join(", ")
        );
    }
    if !failed.is_empty() {
        let _ = writeln!(r, "\n## Cases missing from this report\n\n| case | why |\n|---|---|");
        for (id, why) in failed {
            let _ = writeln!(r, "| {id} | {why} |");
        }
    }
    sensitivity_section(&mut r, done, paper);
    if let Some(md) = find(done, "md-g0.5-alpha2") {
        let _ = writeln!(r, "\n## MD comparison\n\nγ = 0.5 with α = 2: E = {} GPa, σ_c = {:.2} GPa at ε_c = {:.2} %. The paper's MD of (5,5) bundles with dense links gives E on the order of 50 GPa and a fracture strain of 8 %, and it extrapolates a strength of ≈ 18 GPa for (10,10) tubes.", md.summary.E_GPa.map_or("n/a".into(), |e| format!("{e:.0}")), md.summary.sigma_c_GPa, md.summary.eps_c_percent);
    }
    let _ = writeln!(r, "\n## vdW parameter sets\n\nTwo parallel (10,10) tubes: atomistic LJ {:.3} Å, {:.4} eV/Å; paper set {:.3} Å, {:.4} eV/Å; fitted set {} (docs/calibration.md).\n", calib.tt_atomistic.d_eq_a, calib.tt_atomistic.e_min_ev_per_a, calib.tt_paper.d_eq_a, calib.tt_paper.e_min_ev_per_a, calib.tt_fitted.map_or("n/a".into(), |t| format!("{:.3} Å, {:.4} eV/Å", t.d_eq_a, t.e_min_ev_per_a)));
    let _ = writeln!(r, "| γ | E paper set | E fitted set | σ_c paper set | σ_c fitted set |\n|---|---|---|---|---|");
    for g in ["0", "0.2"] {
        if let (Some(a), Some(b)) = (find(done, &format!("table1-g{g}-s1")), find(done, &format!("fitted-g{g}"))) {
            let f = |e: Option<f64>| e.map_or("n/a".into(), |e| format!("{e:.1}"));
            let _ = writeln!(
                r,
                "| {g} | {} | {} | {:.3} | {:.3} |",
                f(a.summary.E_GPa),
                f(b.summary.E_GPa),
                a.summary.sigma_c_GPa,
                b.summary.sigma_c_GPa
            );
        }
    }
    let _ = writeln!(
        r,
        "\n## Isotropic versus anisotropic vdW: pulling one tube through a 7-tube bundle\n\n![pull-out](pullout.svg)\n"
    );
    for p in pulls {
        let _ = writeln!(
            r,
            "- {}: mean drag {:.3} eV/Å, peak-to-peak {:.3} eV/Å over the second half",
            if p.law == VdwChoice::Paper { "anisotropic" } else { "isotropic" },
            p.mean_force_ev_per_a,
            p.force_span_ev_per_a
        );
    }
    let _ = writeln!(r, "\n## Energy components (Fig. 3, below), slip (Fig. 3, above), force chains (Fig. 2)\n");
    for g in ["0", "0.1", "0.2"] {
        for (label, file) in [
            ("energy", format!("fig3-energy-g{g}.svg")),
            ("slip", format!("fig3-slip-g{g}.svg")),
            ("chains", format!("fig2-chains-g{g}.svg")),
        ] {
            if out.join(&file).exists() {
                let _ = writeln!(r, "![{label} γ={g}]({file})");
            } else {
                let _ = writeln!(
                    r,
                    "({label} figure for γ = {g}: not drawn; its run finished before the suite saved per-run figures)"
                );
            }
        }
        let _ = writeln!(r);
    }
    let _ = writeln!(
        r,
        "3-D views: `runs/<case>/vtk/elements_final.vtk` and `chains_final.vtk` (ParaView; not committed).\n"
    );
    if let Some(d) = find(done, "table1-g0.2-s1") {
        if let Some(rel) = &d.summary.relaxation {
            let _ = writeln!(r, "## Relaxation (γ = 0.2, seed 1)\n\nLength change {:+.3} % (paper ≈ −0.3 %); strain energy of the tubes {:+.3} kJ/kg, total potential energy {:+.3} kJ/kg (paper: elastic energy −0.5 kJ/kg). Temperature rise of the test {:.0} K (paper ≈ 120 K for γ = 0.2).\n", rel.length_change_percent, rel.strain_energy_change_kj_per_kg, rel.potential_change_kj_per_kg, d.summary.temperature_rise_K);
        }
    }
    let e_cnt = 1029.0;
    let st = 142.7;
    let r0 = done.first().map_or(17.1, |d| d.case.cfg.bundle.spacing_a);
    let sc = 0.75 * 3f64.sqrt() * r0 * r0; // area per tube in the hexagonal bundle, Å²
    let _ = writeln!(r, "## Ideal bundle\n\nE_CNT·S_t/S_c = {e_cnt} GPa × {st} / {sc:.1} = {:.0} GPa (paper 385 GPa); ideal strength 150 GPa × S_t/S_c = {:.0} GPa (paper 56 GPa).\n", e_cnt * st / sc, 150.0 * st / sc);
    let _ = writeln!(r, "## Parameters and where they come from\n\n- segment, bonds, cross-link: the paper's values (`ModelParams::paper_defaults`; docs/calibration.md derives each);\n- vdW: the published anisotropic set, and the set fitted by cnt-calib to a 12-6 LJ reference;\n- protocol and damping: `RunConfig::{}` (docs/bundle-test.md gives the studies behind the defaults; the grip speed and the inter-tube viscosity c are the two parameters calibrated on Table I values, ε_c and σ_c at γ = 0).\n\n```toml\n{}```\n", if opts.quick { "small" } else { "paper" }, toml_of(&done[0].case.cfg));
    let total_steps: u64 = done.iter().map(|d| d.summary.steps).sum();
    let shared: u64 = done.iter().map(|d| d.summary.inherited_steps).sum();
    let run_seconds: f64 = done.iter().map(|d| d.summary.wall_seconds - d.summary.inherited_wall_seconds).sum();
    let steps = total_steps.max(1) as f64;
    let _ = write!(
        r,
        "## Cost\n\n{} runs, {} steps in all, {} of them computed: {shared} are shared (column \"shared steps\": a run that differs from another only in α or in the loading protocol continues from that run's saved state at the latest step the two trajectories are bit for bit the same, bundle_test::fork). The runs' own wall times (without the shared steps) add up to {:.0} s ({:.2} ms per computed step). A run's wall (s) and ms/step count its shared steps at the time the other run took for them. ",
        done.len(),
        total_steps,
        total_steps - shared,
        run_seconds,
        1e3 * run_seconds / (total_steps - shared).max(1) as f64,
    );
    let _ = match exec {
        Some(Exec { jobs, threads, steal }) => writeln!(
            r,
            "Suite wall time, calibration and pull-outs included: {suite_seconds:.0} s ({:.1} min), {jobs} run(s) at a time with {threads} thread(s) each, so {:.2} ms of suite time per step ({:.2} per computed step). A run's own ms/step (table \"Every run\") is measured with {threads} thread(s) per run. CPU steal during the suite (/proc/stat: time the virtual machine's host took these CPUs for other work, which slows every run on a shared machine): {}. docs/performance.md has the benchmarks.",
            suite_seconds / 60.0,
            1e3 * suite_seconds / steps,
            1e3 * suite_seconds / (total_steps - shared).max(1) as f64,
            steal.map_or("not available on this system".into(), |f| format!("{:.1} %", 100.0 * f)),
        ),
        None => writeln!(
            r,
            "The suite wall time was not measured (report rebuilt from saved runs); the runs' thread pools had {} threads. docs/performance.md has the benchmarks.",
            done.iter().map(|d| d.summary.threads).max().unwrap_or(0)
        ),
    };
    write(out, "report.md", &r)
}

/// Each sensitivity run against the seed-1 Table I run at its γ, and what
/// that says about the gaps to the paper.
fn sensitivity_section(r: &mut String, done: &[Done], paper: &[[f64; 4]]) {
    let pct = |a: f64, b: f64| 100.0 * (a - b) / b;
    let e = |d: &Done| d.summary.E_GPa.unwrap_or(f64::NAN);
    let _ = writeln!(
        r,
        "\n## Sensitivity: one change at a time against the seed-1 run at the same γ\n\n| run | changed | E (GPa) | ΔE | σ_c (GPa) | Δσ_c | ε_c (%) | Δε_c | links placed |\n|---|---|---|---|---|---|---|---|---|"
    );
    let what = |id: &str| {
        if id.contains("halfspeed") {
            "grip speed ÷ 2"
        } else if id.contains("viscous10x") {
            "viscous c × 10"
        } else if id.contains("nvdw") {
            "γ counted on the paper's N_vdw basis"
        } else if id.contains("no-stagger") {
            "tube ends all in the same planes"
        } else {
            "?"
        }
    };
    let mut by_id = Vec::new();
    for d in done.iter().filter(|d| d.case.group == "sensitivity") {
        let g = d.case.cfg.crosslinks.gamma;
        let Some(b) = find(done, &format!("table1-g{g}-s1")) else { continue };
        let _ = writeln!(
            r,
            "| {} | {} | {:.1} | {:+.1} % | {:.3} | {:+.1} % | {:.2} | {:+.1} % | {} (base {}) |",
            d.case.id,
            what(&d.case.id),
            e(d),
            pct(e(d), e(b)),
            d.summary.sigma_c_GPa,
            pct(d.summary.sigma_c_GPa, b.summary.sigma_c_GPa),
            d.summary.eps_c_percent,
            pct(d.summary.eps_c_percent, b.summary.eps_c_percent),
            d.summary.crosslinks,
            b.summary.crosslinks
        );
        by_id.push((d.case.id.clone(), d, b));
    }
    let get = |id: &str| by_id.iter().find(|(k, _, _)| k == id).map(|(_, d, b)| (*d, *b));
    let paper_at = |g: f64| paper.iter().find(|row| row[0] == g);
    let mut notes = Vec::new();
    if let (Some(b), Some(row)) = (find(done, "table1-g0.2-s1"), paper_at(0.2)) {
        notes.push(format!(
            "At γ = 0.2 the seed-1 run gives E {:.0} GPa (paper {}, {:+.0} %), σ_c {:.2} GPa (paper {}, {:+.0} %), ε_c {:.2} % (paper {}, {:+.0} %).",
            e(b),
            row[1],
            pct(e(b), row[1]),
            b.summary.sigma_c_GPa,
            row[2],
            pct(b.summary.sigma_c_GPa, row[2]),
            b.summary.eps_c_percent,
            row[3],
            pct(b.summary.eps_c_percent, row[3])
        ));
    }
    if let Some((d, b)) = get("sens-g0.2-halfspeed") {
        let ds = pct(d.summary.sigma_c_GPa, b.summary.sigma_c_GPa);
        notes.push(format!(
            "Rate: halving the grip speed moves σ_c by {ds:+.1} % and E by {:+.1} %{}.",
            pct(e(d), e(b)),
            if ds.abs() < 5.0 {
                "; the loading rate accounts for a few per cent of σ_c"
            } else {
                "; the loading rate matters at this size"
            }
        ));
    }
    for g in [0.0, 0.2] {
        if let Some((d, b)) = get(&format!("sens-g{g}-viscous10x")) {
            let ds = pct(d.summary.sigma_c_GPa, b.summary.sigma_c_GPa);
            notes.push(format!(
                "Damping at γ = {g}: ten times the inter-tube viscosity moves σ_c by {ds:+.0} % and E by {:+.1} %{}.",
                pct(e(d), e(b)),
                if ds.abs() > 20.0 {
                    "; σ_c depends strongly on c, which the paper does not give (it cites a calibration to experiments); c is calibrated here once, on σ_c of γ = 0 at the default grip speed (docs/bundle-test.md)"
                } else {
                    ""
                }
            ));
        }
    }
    if let Some((d, b)) = get("sens-g0.2-nvdw-basis") {
        notes.push(format!(
            "Counting basis: counting γ on the paper's N_vdw instead of face-to-face pairs places {} instead of {} links and moves σ_c by {:+.0} %, E by {:+.1} %.",
            d.summary.crosslinks,
            b.summary.crosslinks,
            pct(d.summary.sigma_c_GPa, b.summary.sigma_c_GPa),
            pct(e(d), e(b))
        ));
    }
    if let Some((d, b)) = get("sens-g0.2-no-stagger") {
        notes.push(format!(
            "Stagger: with all tube ends in the same planes σ_c is {:.2} GPa instead of {:.2} GPa ({:+.0} %){}.",
            d.summary.sigma_c_GPa,
            b.summary.sigma_c_GPa,
            pct(d.summary.sigma_c_GPa, b.summary.sigma_c_GPa),
            if d.summary.sigma_c_GPa < b.summary.sigma_c_GPa {
                ": aligned ends make cross-sections that only vdW and cross-links bridge"
            } else {
                ""
            }
        ));
    }
    if !notes.is_empty() {
        let _ = writeln!(r, "\n{}", notes.iter().map(|n| format!("- {n}")).collect::<Vec<_>>().join("\n"));
    }
}

/// How far a set of Table I numbers lies from the paper: ln(ours/paper) of
/// each, named (the readings' criterion, docs/bundle-test.md).
#[derive(Default)]
pub(crate) struct Table1Score {
    logs: Vec<(String, f64)>,
}

impl Table1Score {
    /// Adds quantity `name` at `gamma`, ours against the paper's (skipped if ours is not positive).
    pub(crate) fn add(&mut self, name: &str, gamma: f64, ours: f64, paper: f64) {
        if ours > 0.0 {
            self.logs.push((format!("{name} at γ = {gamma}"), (ours / paper).ln()));
        }
    }

    /// Numbers compared.
    pub(crate) fn len(&self) -> usize {
        self.logs.len()
    }

    /// rms of ln(ours/paper).
    pub(crate) fn rms(&self) -> f64 {
        (self.logs.iter().map(|(_, l)| l * l).sum::<f64>() / self.logs.len() as f64).sqrt()
    }

    /// The numbers farthest from the paper first, with their ln(ours/paper).
    pub(crate) fn farthest(&self) -> Vec<&(String, f64)> {
        let mut v: Vec<&(String, f64)> = self.logs.iter().collect();
        v.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        v
    }

    /// How many lie within `percent` of the paper.
    fn within(&self, percent: f64) -> usize {
        self.logs.iter().filter(|(_, l)| (100.0 * (l.exp() - 1.0)).abs() <= percent).count()
    }
}

/// The score line under the report's Table I.
fn table1_score(score: &Table1Score) -> String {
    if score.len() == 0 {
        return String::new();
    }
    let misses: Vec<String> =
        score.farthest().iter().take(3).map(|(n, l)| format!("{n} {:+.0} %", 100.0 * (l.exp() - 1.0))).collect();
    format!(
        "Score: rms of ln(ours/paper) over these {} numbers {:.3}; {} within 10 % of the paper, {} within 15 %; farthest: {}. The readings behind the defaults and the scores of the others tried are in [studies/table1-readings](studies/table1-readings/study.md).\n",
        score.len(),
        score.rms(),
        score.within(10.0),
        score.within(15.0),
        misses.join(", ")
    )
}

/// True when the peak is at the end of the test (within 2 % of the final strain).
fn peak_at_end(d: &Done) -> bool {
    d.summary.eps_c_percent >= 0.98 * d.summary.final_strain_percent
}

fn toml_of(cfg: &RunConfig) -> String {
    toml::to_string_pretty(cfg).expect("config serialises")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steal_is_the_stolen_share_of_all_cpu_time() {
        assert_eq!(steal_fraction(Some((1000, 10)), Some((3000, 210))), Some(0.1));
        assert_eq!(steal_fraction(None, Some((3000, 210))), None);
        assert_eq!(steal_fraction(Some((3000, 10)), Some((3000, 10))), None);
        // This machine: a reading, with steal no larger than the total.
        if let Some((total, steal)) = cpu_jiffies() {
            assert!(steal <= total && total > 0);
        }
    }
}
