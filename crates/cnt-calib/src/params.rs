//! The model parameter file (TOML) that `cnt-calib --out` writes and
//! `bundle-test --params` reads.

use std::path::Path;

use dem_contacts::{AnisoVdwParams, CrosslinkParams, EvmParams, IsoVdwParams, ParallelBondParams};
use serde::{Deserialize, Serialize};

use crate::geometry::{Chirality, SegmentParams, TubeGeometry};
use crate::CalibError;

/// Every model parameter the simulator needs, with provenance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelParams {
    /// Free-form provenance note (inputs used).
    pub source: String,
    /// Chirality.
    pub chirality: Chirality,
    /// Segment mass and inertia.
    pub segment: SegmentParams,
    /// Parallel bond.
    pub parallel_bond: ParallelBondParams,
    /// EVM bond.
    pub evm_bond: EvmParams,
    /// Cross-link contact bond.
    pub crosslink: CrosslinkParams,
    /// Published ("paper") anisotropic vdW set.
    pub vdw_paper: AnisoVdwParams,
    /// Anisotropic vdW set fitted to the atomistic reference, if a fit was run.
    pub vdw_fitted: Option<AnisoVdwParams>,
    /// Isotropic vdW set.
    pub vdw_isotropic: IsoVdwParams,
}

impl ModelParams {
    /// The paper's (10,10) parameters without running any calibration:
    /// the dem-contacts defaults and the (10,10) segment.
    pub fn paper_defaults() -> Self {
        let tube = TubeGeometry::new(Chirality { n: 10, m: 10 }, 1.42).expect("valid (10,10)");
        // The paper's rounded numbers: R = 6.78 Å, T = 13.56 Å.
        let segment =
            SegmentParams::new(&TubeGeometry { radius_a: 6.78, ..tube }, Some(13.56), 3.35).expect("valid segment");
        Self {
            source: "paper defaults ((10,10), E = 1029 GPa, G = 459 GPa, k_s = 1.02 eV/Å², f_c = 3.82 eV/Å)".into(),
            chirality: tube.chirality,
            segment,
            parallel_bond: ParallelBondParams::default(),
            evm_bond: EvmParams::default(),
            crosslink: CrosslinkParams::default(),
            vdw_paper: AnisoVdwParams::default(),
            vdw_fitted: None,
            vdw_isotropic: IsoVdwParams::default(),
        }
    }

    /// Reads a parameter file; errors name the file and the problem.
    pub fn read(path: &Path) -> Result<Self, CalibError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| CalibError::File { path: path.display().to_string(), msg: e.to_string() })?;
        Self::from_toml(&text).map_err(|msg| CalibError::File { path: path.display().to_string(), msg })
    }

    /// Parses TOML text.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    /// TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("parameters serialise")
    }

    /// Writes the file atomically.
    pub fn write(&self, path: &Path) -> Result<(), CalibError> {
        dem_core::io::atomic_write(path, self.to_toml().as_bytes())
            .map_err(|e| CalibError::File { path: path.display().to_string(), msg: e.to_string() })
    }
}
