//! Run configuration: every model and protocol parameter, TOML-settable,
//! validated with errors that name the key and the allowed range.

use serde::{Deserialize, Serialize};

/// Bundle geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BundleConfig {
    /// Tubes per hexagon side N (19 tubes for N = 3).
    pub tubes_per_side: u32,
    /// Tubes per row M, laid end to end.
    pub tubes_per_row: u32,
    /// Segments per tube.
    pub segments_per_tube: u32,
    /// Centre-to-centre spacing r0, Å.
    pub spacing_a: f64,
    /// Tube-end stagger between rows: "none" (all ends at the same planes),
    /// "regular" (row k shifted by k·S/rows segments) or "random" (seeded).
    pub stagger: String,
}

impl Default for BundleConfig {
    fn default() -> Self {
        Self { tubes_per_side: 3, tubes_per_row: 4, segments_per_tube: 50, spacing_a: 17.1, stagger: "regular".into() }
    }
}

/// Cross-links.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrosslinkConfig {
    /// Density γ: links / counting basis, 0 ≤ γ ≤ 1.
    pub gamma: f64,
    /// RNG seed of the link placement.
    pub seed: u64,
    /// Counting basis: "face_to_face" (N_ff, same-index segments of adjacent
    /// tubes) or "paper_nvdw" (N_vdw = 800[3 + 9(N − 1)²]).
    pub basis: String,
    /// Strength multiplier α.
    pub alpha: f64,
    /// Stiffness multiplier β.
    pub beta: f64,
    /// "uniform", or "shell": links only on tubes whose axis lies within
    /// `shell_depth_a` of the outermost tube axes.
    pub profile: String,
    /// Shell depth for profile = "shell", Å.
    pub shell_depth_a: f64,
    /// Factor (0, 1] on the parallel-bond stiffnesses of cross-linked
    /// segments (irradiation damage); 1 = none.
    pub bond_weakening: f64,
}

impl Default for CrosslinkConfig {
    fn default() -> Self {
        Self {
            gamma: 0.2,
            seed: 1,
            basis: "face_to_face".into(),
            alpha: 1.0,
            beta: 1.0,
            profile: "uniform".into(),
            shell_depth_a: 17.1,
            bond_weakening: 1.0,
        }
    }
}

/// Force-law choices.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// vdW law: "paper" (published anisotropic set), "fitted" (cnt-calib fit;
    /// needs a params file with one) or "isotropic".
    pub vdw: String,
    /// Intra-tube bond: "parallel" or "evm".
    pub bond: String,
    /// Viscous coefficient c on every vdW pair, eV·fs/Å².
    pub viscous_c: f64,
    /// Rotational viscous coefficient c_r, eV·fs/rad².
    pub viscous_c_rot: f64,
    /// Verlet skin, Å.
    pub skin_a: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        // c calibrated once on γ = 0 at the default grip speed (σ_c 0.485 / 0.565 GPa
        // at c = 10 / 14, interpolated to the paper's 0.53; docs/bundle-test.md).
        Self { vdw: "paper".into(), bond: "parallel".into(), viscous_c: 12.0, viscous_c_rot: 0.0, skin_a: 3.0 }
    }
}

/// Loading protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolConfig {
    /// Time step, fs.
    pub dt_fs: f64,
    /// Local damping α.
    pub local_damping: f64,
    /// Relaxation steps (no grips).
    pub relax_steps: u64,
    /// Equilibration steps with the grips' x fixed.
    pub equilibrate_steps: u64,
    /// Steps of the linear ramp of the grip speed from 0 to v.
    pub ramp_steps: u64,
    /// Grip speed v of each grip, Å/fs (the grips move apart at 2v).
    pub grip_speed_a_per_fs: f64,
    /// Segment layers per grip.
    pub grip_layers: u32,
    /// Strain at which the test stops, %.
    pub final_strain_percent: f64,
    /// Stop early once past the peak and the stress is below this fraction of it.
    pub stop_fraction: f64,
    /// Record a stress–strain sample every this many steps.
    pub sample_every: u64,
    /// Write VTK frames every this many steps of loading (0 = only the last).
    pub vtk_every: u64,
    /// Checkpoint every this many steps.
    pub checkpoint_every: u64,
}

impl Default for ProtocolConfig {
    fn default() -> Self {
        Self {
            dt_fs: 10.0,
            local_damping: 0.2,
            relax_steps: 10_000,
            equilibrate_steps: 1000,
            ramp_steps: 5000,
            // 2.5e-4 Å/fs = 25 m/s: halving it changes E by +0.6 % and σ_c by −4.1 % at the
            // default c (reproduction suite, sens-g0.2-halfspeed; docs/bundle-test.md).
            grip_speed_a_per_fs: 2.5e-4,
            grip_layers: 2,
            final_strain_percent: 6.0,
            stop_fraction: 0.3,
            sample_every: 100,
            vtk_every: 0,
            checkpoint_every: 10_000,
        }
    }
}

/// Everything a run needs besides the model parameter file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Bundle geometry.
    pub bundle: BundleConfig,
    /// Cross-links.
    pub crosslinks: CrosslinkConfig,
    /// Force laws.
    pub model: ModelConfig,
    /// Protocol.
    pub protocol: ProtocolConfig,
}

/// A configuration error naming the key.
#[derive(Debug, thiserror::Error)]
#[error("config: {key}: {msg}")]
pub struct ConfigError {
    /// Dotted key, e.g. `crosslinks.gamma`.
    pub key: String,
    /// What is wrong and what is allowed.
    pub msg: String,
}

fn err(key: &str, msg: impl Into<String>) -> ConfigError {
    ConfigError { key: key.into(), msg: msg.into() }
}

fn range(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(err(key, format!("{v} is out of range; allowed {lo} to {hi}")))
    }
}

fn one_of(key: &str, v: &str, allowed: &[&str]) -> Result<(), ConfigError> {
    if allowed.contains(&v) {
        Ok(())
    } else {
        Err(err(key, format!("'{v}' is not one of {}", allowed.join(", "))))
    }
}

impl RunConfig {
    /// The paper's bundle and protocol.
    pub fn paper() -> Self {
        Self::default()
    }

    /// A 7-tube bundle of short tubes (2 per row, 10 segments each: 271 Å)
    /// with a short protocol, for tests and quick looks.
    pub fn small() -> Self {
        Self {
            bundle: BundleConfig {
                tubes_per_side: 2,
                tubes_per_row: 2,
                segments_per_tube: 10,
                ..BundleConfig::default()
            },
            protocol: ProtocolConfig {
                relax_steps: 1000,
                equilibrate_steps: 200,
                ramp_steps: 1000,
                grip_speed_a_per_fs: 5.0e-4,
                final_strain_percent: 4.0,
                sample_every: 20,
                checkpoint_every: 2000,
                ..ProtocolConfig::default()
            },
            // Viscous enough that the uncross-linked bundle's response is
            // damping-controlled, as the paper's γ = 0 row is (docs/bundle-test.md).
            model: ModelConfig { viscous_c: 20.0, ..ModelConfig::default() },
            ..Self::default()
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        match name {
            "paper" => Ok(Self::paper()),
            "small" => Ok(Self::small()),
            other => Err(err("--preset", format!("'{other}' is not one of paper, small"))),
        }
    }

    /// Parses TOML on top of `base`: keys present override it; unknown keys are errors.
    pub fn from_toml_over(base: &RunConfig, text: &str) -> Result<Self, ConfigError> {
        let mut merged = toml::Value::try_from(base).map_err(|e| err("config", e.to_string()))?;
        let over: toml::Value = toml::from_str(text).map_err(|e| err("config", e.to_string()))?;
        merge(&mut merged, over, "")?;
        merged.try_into().map_err(|e: toml::de::Error| err("config", e.to_string()))
    }

    /// Checks every value; the error names the key and the allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let b = &self.bundle;
        range("bundle.tubes_per_side", b.tubes_per_side as f64, 2.0, 12.0)?;
        range("bundle.tubes_per_row", b.tubes_per_row as f64, 1.0, 1000.0)?;
        range("bundle.segments_per_tube", b.segments_per_tube as f64, 4.0, 10_000.0)?;
        range("bundle.spacing_a", b.spacing_a, 14.0, 25.0)?;
        one_of("bundle.stagger", &b.stagger, &["none", "regular", "random"])?;
        let c = &self.crosslinks;
        range("crosslinks.gamma", c.gamma, 0.0, 1.0)?;
        one_of("crosslinks.basis", &c.basis, &["face_to_face", "paper_nvdw"])?;
        range("crosslinks.alpha", c.alpha, 1e-3, 1e3)?;
        range("crosslinks.beta", c.beta, 1e-3, 1e3)?;
        one_of("crosslinks.profile", &c.profile, &["uniform", "shell"])?;
        range("crosslinks.shell_depth_a", c.shell_depth_a, 0.0, 1e4)?;
        range("crosslinks.bond_weakening", c.bond_weakening, 1e-3, 1.0)?;
        let m = &self.model;
        one_of("model.vdw", &m.vdw, &["paper", "fitted", "isotropic"])?;
        one_of("model.bond", &m.bond, &["parallel", "evm"])?;
        range("model.viscous_c", m.viscous_c, 0.0, 1e6)?;
        range("model.viscous_c_rot", m.viscous_c_rot, 0.0, 1e9)?;
        range("model.skin_a", m.skin_a, 0.1, 20.0)?;
        let p = &self.protocol;
        range("protocol.dt_fs", p.dt_fs, 0.01, 40.0)?;
        range("protocol.local_damping", p.local_damping, 0.0, 0.99)?;
        range("protocol.relax_steps", p.relax_steps as f64, 0.0, 1e9)?;
        range("protocol.equilibrate_steps", p.equilibrate_steps as f64, 0.0, 1e9)?;
        range("protocol.ramp_steps", p.ramp_steps as f64, 0.0, 1e9)?;
        if !(p.grip_speed_a_per_fs > 0.0 && p.grip_speed_a_per_fs <= 0.1) {
            return Err(err(
                "protocol.grip_speed_a_per_fs",
                format!("{} is out of range; allowed > 0 and ≤ 0.1 Å/fs", p.grip_speed_a_per_fs),
            ));
        }
        range(
            "protocol.grip_layers",
            p.grip_layers as f64,
            1.0,
            (b.segments_per_tube * b.tubes_per_row / 4).max(1) as f64,
        )?;
        range("protocol.final_strain_percent", p.final_strain_percent, 0.01, 100.0)?;
        range("protocol.stop_fraction", p.stop_fraction, 0.0, 1.0)?;
        range("protocol.sample_every", p.sample_every as f64, 1.0, 1e9)?;
        range("protocol.checkpoint_every", p.checkpoint_every as f64, 1.0, 1e12)?;
        Ok(())
    }
}

fn merge(base: &mut toml::Value, over: toml::Value, path: &str) -> Result<(), ConfigError> {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                let key = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match b.get_mut(&k) {
                    Some(slot) if slot.is_table() => merge(slot, v, &key)?,
                    Some(slot) => {
                        // Integers may be given where floats are expected.
                        *slot = match (&*slot, v) {
                            (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
                            (_, v) => v,
                        }
                    }
                    None => return Err(err(&key, "unknown key")),
                }
            }
            Ok(())
        }
        (_, _) => Err(err(path, "expected a table")),
    }
}
