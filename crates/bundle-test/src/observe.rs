//! The observers of a standard run: checkpoints and progress lines, and
//! [`TensileTest::run`], which runs a test with them and its VTK frames.

use std::io::IsTerminal;
use std::time::Instant;

use crate::output::{LiveCurves, VtkFrames};
use crate::run::{Observer, RunError, Summary, TensileTest};

/// Saves a checkpoint every `protocol.checkpoint_every_ps` and after the
/// last step, when the test has an output folder.
pub struct Checkpoints {
    every_steps: u64,
}

impl Checkpoints {
    /// The checkpoints of `t`'s protocol.
    pub fn new(t: &TensileTest) -> Self {
        Self { every_steps: t.cfg.protocol.steps().checkpoint_every }
    }
}

impl Observer for Checkpoints {
    fn after_step(&mut self, t: &TensileTest, last: bool) -> Result<(), RunError> {
        if last || t.bundle.sim.step.is_multiple_of(self.every_steps) {
            t.checkpoint()?;
        }
        Ok(())
    }
}

/// Progress on stderr: a bar redrawn at most four times a second on a
/// terminal, else a line every 5 % of the estimated steps.
pub struct Progress {
    started: Instant,
    first_step: u64,
    total_steps: u64,
    tty: bool,
    last_draw: Instant,
    last_percent: i64,
}

impl Progress {
    /// Progress of `t` from its present step.
    pub fn new(t: &TensileTest) -> Self {
        Self {
            started: Instant::now(),
            first_step: t.bundle.sim.step,
            total_steps: t.estimated_steps().max(1),
            tty: std::io::stderr().is_terminal(),
            last_draw: Instant::now(),
            last_percent: -1,
        }
    }

    fn line(&self, t: &TensileTest, frac: f64) -> String {
        let step = t.bundle.sim.step;
        let rate = self.started.elapsed().as_secs_f64() / (step - self.first_step).max(1) as f64;
        let eta = rate * self.total_steps.saturating_sub(step) as f64;
        let (e, s) = t.state.samples.last().map_or((0.0, 0.0), |s| (s.strain_percent, s.stress_gpa));
        format!(
            "{:>3}% step {step}/{} {:?} strain {e:.3} % stress {s:.3} GPa, {:.2} ms/step, ETA {}",
            (frac * 100.0) as i64,
            self.total_steps,
            t.state.stage,
            rate * 1e3,
            fmt_eta(eta)
        )
    }
}

impl Observer for Progress {
    fn after_step(&mut self, t: &TensileTest, last: bool) -> Result<(), RunError> {
        let frac = (t.bundle.sim.step as f64 / self.total_steps as f64).min(1.0);
        let pct = (frac * 100.0) as i64;
        if self.tty && self.last_draw.elapsed().as_millis() > 250 {
            let bar = "#".repeat((frac * 30.0) as usize);
            eprint!("\r[{bar:<30}] {}   ", self.line(t, frac));
            self.last_draw = Instant::now();
        } else if !self.tty && (pct / 5 > self.last_percent / 5 || last) {
            eprintln!("bundle-test: {}", self.line(t, frac));
            self.last_percent = pct;
        }
        Ok(())
    }

    fn at_end(&mut self, _t: &TensileTest) -> Result<(), RunError> {
        if self.tty {
            eprintln!();
        }
        Ok(())
    }
}

fn fmt_eta(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

impl TensileTest {
    /// Runs to the end with checkpoints, the curves as they grow and VTK
    /// frames in the output folder (if any), and progress on stderr (if
    /// `progress`).
    pub fn run(&mut self) -> Result<Summary, RunError> {
        self.run_plus(&mut [])
    }

    /// [`TensileTest::run`] with more observers, called after the standard ones.
    pub fn run_plus(&mut self, extra: &mut [&mut dyn Observer]) -> Result<Summary, RunError> {
        let mut checkpoints = Checkpoints::new(self);
        let mut curves = LiveCurves::new();
        let mut frames = VtkFrames::new(self);
        let mut progress = self.progress.then(|| Progress::new(self));
        let mut all: Vec<&mut dyn Observer> = vec![&mut checkpoints, &mut curves, &mut frames];
        if let Some(p) = progress.as_mut() {
            all.push(p);
        }
        all.extend(extra.iter_mut().map(|o| &mut **o as &mut dyn Observer));
        self.run_with(&mut all)
    }
}
