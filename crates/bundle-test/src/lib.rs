//! # bundle-test
//!
//! The cross-linked CNT bundle tensile test of the seed paper (§III):
//! [`assembly`] builds the bundle, [`run`] drives the protocol (relax,
//! grip, equilibrate, ramp, pull) and records the observables, [`fork`]
//! lets runs share the steps they have in common, [`output`] writes them.
//! The `bundle-test` binary is the command-line front end.
//!
//! Units: Å, eV, fs inside; GPa, %, nN, K in reports.

pub mod assembly;
pub mod config;
pub mod error;
pub mod folder;
pub mod fork;
pub mod interrupt;
pub mod observables;
pub mod observe;
pub mod output;
pub mod provenance;
pub mod pullout;
pub mod ranks;
pub mod records;
pub mod run;
pub mod svg;
pub mod trajectory;

pub use assembly::{build, Bundle, Layout};
pub use config::{ConfigError, RunConfig};
pub use error::RunError;
pub use fork::Fork;
pub use records::Summary;
pub use run::{Observer, TensileTest};
