//! Pulling the central tube through a 7-tube bundle (the paper's argument for
//! the anisotropic law): the central tube is driven along its axis at a
//! constant speed while the six outer tubes are held in x; the drag force
//! against the displacement shows the isotropic law's stick-slip
//! corrugation and the anisotropic law's smooth sliding.

use cnt_calib::ModelParams;
use dem_core::Dof;
use serde::{Deserialize, Serialize};

use crate::assembly::build;
use crate::config::{RunConfig, Stagger, VdwChoice};
use crate::error::RunError;
use crate::run::nn;

/// Force–displacement record of one pull-out, in report units.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Pullout {
    /// vdW law.
    pub law: VdwChoice,
    /// The drag force against the displacement, every 10 steps.
    pub samples: Vec<PullSample>,
    /// Mean force over the second half, nN.
    #[serde(rename = "mean_force_nN")]
    pub mean_force_nn: f64,
    /// Peak-to-peak force over the second half, nN.
    #[serde(rename = "force_span_nN")]
    pub force_span_nn: f64,
}

/// One point of a pull-out curve.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct PullSample {
    /// Displacement of the pulled tube, Å.
    #[serde(rename = "displacement_A")]
    pub displacement_a: f64,
    /// Drag force on it, nN.
    #[serde(rename = "force_nN")]
    pub force_nn: f64,
}

/// Steps the bundle settles for before the pull.
const SETTLE_STEPS: u64 = 1000;

/// Pulls the central tube of `segments` segments by `distance_a` (Å) at
/// `speed_a_per_fs`, with the damping of `base` and the vdW law `law`.
/// Refuses, before any step, a pull longer than `base.protocol.max_steps`;
/// with `progress`, prints a line on stderr every 10 %.
pub fn pullout(
    base: &RunConfig,
    params: &ModelParams,
    law: VdwChoice,
    segments: u32,
    speed_a_per_fs: f64,
    distance_a: f64,
    progress: bool,
) -> Result<Pullout, RunError> {
    let mut cfg = base.clone();
    cfg.bundle.tubes_per_side = 2;
    cfg.bundle.tubes_per_row = 1;
    cfg.bundle.segments_per_tube = segments;
    cfg.bundle.stagger = Stagger::None;
    // The pull-out holds every x itself; one grip layer fits any tube of 4 segments or more.
    cfg.protocol.grip_layers = 1;
    cfg.crosslinks.gamma = 0.0;
    cfg.model.vdw = law;
    let mut b = build(&cfg, params)?;
    let centre = (0..b.layout.rows)
        .min_by(|&a, &c| {
            let (ya, za) = b.layout.row_yz[a];
            let (yc, zc) = b.layout.row_yz[c];
            (ya * ya + za * za).total_cmp(&(yc * yc + zc * zc))
        })
        .expect("rows");
    let moving: Vec<usize> = (0..b.sim.elements.len()).filter(|&i| b.layout.row_of(i) == centre).collect();
    let ramp = cfg.protocol.steps().ramp.max(1);
    let steps = (distance_a / (speed_a_per_fs * cfg.protocol.dt_fs)).ceil().min(1e18) as u64 + ramp / 2;
    if SETTLE_STEPS + steps > cfg.protocol.max_steps {
        return Err(RunError::Input(format!(
            "protocol.max_steps: the pull-out needs {} steps ({SETTLE_STEPS} to settle, then {distance_a} Å at {speed_a_per_fs} Å/fs), more than {}",
            SETTLE_STEPS + steps,
            cfg.protocol.max_steps
        )));
    }
    let sim = &mut b.sim;
    // Let the cross-section settle first.
    sim.run(SETTLE_STEPS).map_err(|e| RunError::Diverged(format!("pull-out, settling: {e}")))?;
    let n = sim.elements.len();
    for i in 0..n {
        sim.elements.trans_dof[i][0] = Dof::Fixed;
        sim.elements.vel[i].x = 0.0;
    }
    // Ramp the speed over `ramp` steps like the tensile protocol, so no start-up jerk.
    let t0 = std::time::Instant::now();
    let x0: f64 = moving.iter().map(|&i| sim.elements.pos[i].x).sum::<f64>() / moving.len() as f64;
    let mut samples = Vec::new();
    for k in 0..steps {
        let v = speed_a_per_fs * ((k + 1) as f64 / ramp as f64).min(1.0);
        for &i in &moving {
            sim.elements.trans_dof[i][0] = Dof::Driven(v);
        }
        sim.step().map_err(|e| RunError::Diverged(format!("pull-out, pulling: {e}")))?;
        if k % 10 == 0 {
            let x: f64 = moving.iter().map(|&i| sim.elements.pos[i].x).sum::<f64>() / moving.len() as f64;
            let f: f64 = moving.iter().map(|&i| sim.elements.reaction_force[i].x).sum();
            samples.push(PullSample { displacement_a: x - x0, force_nn: nn(f) });
        }
        if progress && (k + 1) % (steps / 10).max(1) == 0 {
            let last = samples.last().map_or((0.0, 0.0), |s| (s.displacement_a, s.force_nn));
            eprintln!(
                "pullout: {:>3}% step {}/{steps}, displacement {:.2} Å, drag {:.3} nN, {:.2} ms/step",
                100 * (k + 1) / steps,
                k + 1,
                last.0,
                last.1,
                1e3 * t0.elapsed().as_secs_f64() / (k + 1) as f64
            );
        }
    }
    let half: Vec<f64> = samples[samples.len() / 2..].iter().map(|s| s.force_nn).collect();
    let mean = half.iter().sum::<f64>() / half.len().max(1) as f64;
    let span = half.iter().cloned().fold(f64::MIN, f64::max) - half.iter().cloned().fold(f64::MAX, f64::min);
    Ok(Pullout { law, samples, mean_force_nn: mean, force_span_nn: span })
}
