//! A training run's summary (`summary.json`, what `jax_env.training.train` returns), typed for what the
//! orchestrator reads of it.

use crate::evaluation::RunEvaluation;
use serde::Deserialize;

/// The summary of a training run.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct TrainingSummary {
    /// The run stopped early (a checkpoint was saved).
    pub interrupted: bool,
    /// Env steps reached.
    pub step: u64,
    /// Wall time of the run [s].
    pub wall_time_s: Option<f64>,
    /// Estimated XLA compile time [s].
    pub compile_s: Option<f64>,
    /// Median steps/s of the training epochs after the first.
    pub steady_steps_per_sec: Option<f64>,
    /// The checkpoint a resume started from.
    pub resumed_from: Option<String>,
    /// Damaged checkpoints a resume passed over, and why.
    pub skipped_checkpoints: Vec<String>,
    /// The final evaluation (absent when interrupted).
    pub eval: Option<RunEvaluation>,
}
