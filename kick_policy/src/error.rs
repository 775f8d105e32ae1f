//! The crate's error type.
//!
//! Loading errors carry the origin (file path, or `<bytes>` for [`crate::Policy::from_bytes`]) so that a
//! message read in a log says which file is broken and why.

use std::path::PathBuf;

/// Everything that can go wrong in this crate.
///
/// [`PolicyError::Io`] does not repeat the OS error in its message: that is its
/// [`std::error::Error::source`] (print the chain, e.g. anyhow's `{:#}`, to see both).
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The policy file could not be read (missing, permissions, ...).
    #[error("cannot read policy file {path}")]
    Io {
        /// The path that was opened.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes were read but do not form a valid `deepkick.policy` file.
    #[error("invalid policy {origin}: {problem}")]
    Invalid {
        /// The file path, or `<bytes>` when loaded from memory.
        origin: String,
        /// What is wrong with it.
        problem: InvalidPolicy,
    },
    /// `act` was given an observation of the wrong length.
    #[error("observation size mismatch: the policy expects {expected} values, got {got}")]
    ObservationSizeMismatch {
        /// The policy's observation size.
        expected: usize,
        /// The length of the slice passed in.
        got: usize,
    },
    /// `act` was given an observation holding NaN or an infinity (a broken sensor must not turn into
    /// a joint command).
    #[error("observation value {index} is not finite ({value})")]
    NonFiniteObservation {
        /// Index of the first offending value.
        index: usize,
        /// The value.
        value: f32,
    },
    /// An action buffer (output of `act`, or input of `joint_targets`) has the wrong length.
    #[error(
        "action size mismatch: the policy has {expected} action values, got a buffer of {got}"
    )]
    ActionSizeMismatch {
        /// The policy's action size.
        expected: usize,
        /// The length of the slice passed in.
        got: usize,
    },
    /// The observation state requested by the caller does not match what the policy was trained on,
    /// or the policy's observation description is not one this crate can build.
    #[error("observation state mismatch: {0}")]
    StateMismatch(String),
    /// Raw sensor readings that cannot produce an observation (NaN, zero quaternion, ...).
    #[error("invalid sensor readings: {0}")]
    InvalidReadings(String),
    /// The policy's joint order differs from the caller's canonical order.
    #[error("joint order mismatch: policy has {policy:?}, expected {expected:?}")]
    JointOrderMismatch {
        /// The joint order stored in the policy metadata.
        policy: Vec<String>,
        /// The order the caller expected.
        expected: Vec<String>,
    },
    /// The action cannot be decoded as asked (a Cartesian spec that does not fit, a Cartesian action
    /// given to the stateless [`crate::Policy::joint_targets`], ...).
    #[error("action: {0}")]
    Action(#[from] crate::action::ActionError),
}

/// The ways a policy file can be malformed. Wrapped in [`PolicyError::Invalid`] with the file name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidPolicy {
    /// Not parseable as safetensors (truncated, garbage, inconsistent header).
    #[error("not a readable safetensors file ({0})")]
    NotSafetensors(String),
    /// The safetensors header has no `__metadata__["deepkick"]` entry.
    #[error("missing `deepkick` metadata in the safetensors header")]
    MissingMetadata,
    /// The `deepkick` metadata is not valid JSON, lacks a key, or holds an inconsistent value.
    #[error("bad metadata: {0}")]
    BadMetadata(String),
    /// The metadata names another format (e.g. a reference trajectory file).
    #[error("unknown format {0:?}, expected \"deepkick.policy\"")]
    UnknownFormat(String),
    /// The format version is not one this reader knows.
    #[error("unknown format version {0} (this reader knows version 1)")]
    UnknownVersion(i64),
    /// A tensor required by the format is absent.
    #[error("missing tensor `{0}`")]
    MissingTensor(String),
    /// A tensor not described by the format is present (usually a layer count that disagrees with
    /// `layers`).
    #[error("unexpected tensor `{0}` (not part of the format for these layer sizes)")]
    UnexpectedTensor(String),
    /// A tensor has a shape other than the metadata implies.
    #[error("tensor `{tensor}` has shape {got:?}, expected {expected:?}")]
    WrongShape {
        /// Tensor name.
        tensor: String,
        /// Shape implied by the metadata.
        expected: Vec<usize>,
        /// Shape found in the file.
        got: Vec<usize>,
    },
    /// A tensor is not F32.
    #[error("tensor `{tensor}` has dtype {got}, expected F32")]
    WrongDtype {
        /// Tensor name.
        tensor: String,
        /// The dtype found, as safetensors names it.
        got: String,
    },
    /// A tensor holds NaN or an infinity, or `obs_std` holds a value that is not > 0.
    #[error("tensor `{tensor}` element {index} is {value}, {reason}")]
    BadValue {
        /// Tensor name.
        tensor: String,
        /// Flat index of the first offending element.
        index: usize,
        /// The value.
        value: f32,
        /// What was required of it.
        reason: &'static str,
    },
}

impl PolicyError {
    /// The [`InvalidPolicy`] problem, when this is a malformed-file error.
    pub fn invalid(&self) -> Option<&InvalidPolicy> {
        match self {
            PolicyError::Invalid { problem, .. } => Some(problem),
            _ => None,
        }
    }
}
