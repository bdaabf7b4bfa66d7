//! What can end a run, and the exit code each gives.

use dem_core::SimError;

use crate::config::ConfigError;

/// Errors of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad parameter file or other input file.
    #[error("{0}")]
    Input(String),
    /// The simulation diverged; the last good checkpoint is kept.
    #[error("{0} (the last good checkpoint, if any, is kept)")]
    Diverged(String),
    /// The run reached `protocol.max_steps`; the last checkpoint is kept.
    #[error("{0}")]
    StepLimit(String),
    /// Checkpoint or file error.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Output error.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Stopped on SIGINT or SIGTERM with a checkpoint at the step it ended.
    #[error("stopped by {} at step {step}; checkpoint written: `bundle-test resume {dir}` continues the run", crate::interrupt::name(*.signal))]
    Interrupted {
        /// The signal number.
        signal: i32,
        /// The step the run stopped after.
        step: u64,
        /// The output folder.
        dir: String,
    },
}

impl RunError {
    /// The exit code of a command that failed with this error: 2 for bad
    /// input (refused before any step), 128 + the signal for a run stopped
    /// by SIGINT (130) or SIGTERM (143), 1 for a failure during the run.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::Config(_) | RunError::Input(_) => 2,
            RunError::Interrupted { signal, .. } => (128 + signal).clamp(129, 255) as u8,
            _ => 1,
        }
    }
}
