//! The one place specimens are made: a new specimen is its own file
//! implementing [`Specimen`] plus its line here.

use cnt_calib::ModelParams;
use dem_core::Simulation;

use crate::config::{ConfigError, RunConfig};
use crate::specimen::Specimen;

/// Builds the specimen `cfg` describes with its simulation. A new specimen
/// is its own file implementing [`Specimen`] plus its line here.
pub fn build_specimen(cfg: &RunConfig, params: &ModelParams) -> Result<(Simulation, Box<dyn Specimen>), ConfigError> {
    let b = crate::assembly::build(cfg, params)?;
    let specimen = crate::assembly::BundleSpecimen { layout: b.layout, sets: b.sets, spacing_a: cfg.bundle.spacing_a };
    Ok((b.sim, Box::new(specimen)))
}
