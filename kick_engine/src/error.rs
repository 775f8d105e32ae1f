//! One error type for the crate; every variant names what is wrong and where.

use std::path::PathBuf;

/// Errors of the kick engine, the model and the reference files.
///
/// A variant wrapping another error does not repeat it in its message: the cause is its
/// [`std::error::Error::source`] (print the chain, e.g. anyhow's `{:#}`, to see both).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The URDF could not be parsed or lacks something the engine needs.
    #[error("robot model: {0}")]
    Model(String),
    /// A kick parameter file is invalid (unknown key, wrong type, bad value).
    #[error("kick parameters {path}: {message}")]
    Params {
        /// The parameter file (or `<inline>`).
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The kick goal is invalid (non-finite values, speed out of range).
    #[error("kick goal: {0}")]
    Goal(String),
    /// Inverse kinematics failed for a pose (unreachable or outside the joint limits).
    #[error(transparent)]
    Ik(#[from] crate::ik::IkError),
    /// The kick cannot be executed: the IK failed somewhere along the planned motion.
    #[error("kick not executable at t = {time:.3} s (phase {phase}, {leg} leg)")]
    Unreachable {
        /// Kick time of the failing sample.
        time: f64,
        /// Phase name at that time.
        phase: &'static str,
        /// "left" or "right".
        leg: &'static str,
        /// The IK failure.
        source: crate::ik::IkError,
    },
    /// A reference trajectory file is malformed or of an unknown version.
    #[error("reference file {path}: {message}")]
    ReferenceFile {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// Crate result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
