//! Errors of the simulation loop.

use thiserror::Error;

/// What went wrong while loading the scene or running a kick.
#[derive(Debug, Error)]
pub enum SimError {
    /// The MJCF scene could not be loaded by MuJoCo.
    #[error("cannot load the MuJoCo scene {path}: {message}")]
    Load {
        /// The scene file.
        path: String,
        /// MuJoCo's message.
        message: String,
    },
    /// A body, joint, site, sensor or actuator the loop needs is not in the scene.
    #[error("the scene has no {kind} named {name:?}")]
    Missing {
        /// Object type (joint, actuator, ...).
        kind: &'static str,
        /// The name looked up.
        name: String,
    },
    /// A setting is out of range.
    #[error("{0}")]
    Setting(String),
    /// The physics state became non-finite or MuJoCo reset a diverging simulation.
    #[error("the simulation diverged at t = {time:.3} s ({what})")]
    Diverged {
        /// Kick time of the control step [s].
        time: f64,
        /// What was seen.
        what: String,
    },
    /// The policy runtime refused its inputs or outputs.
    #[error("policy runtime at t = {time:.3} s: {source}")]
    Policy {
        /// Kick time of the control step [s].
        time: f64,
        /// The runtime's error.
        #[source]
        source: kick_policy::PolicyError,
    },
    /// The policy does not fit the scene or the reference (joint names, rates).
    #[error("{0}")]
    Mismatch(String),
}
