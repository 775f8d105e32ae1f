//! Run a DeepKick policy from Rust, without Python.
//!
//! A `policy.safetensors` file (format `deepkick.policy` version 1, see `docs/contracts.md`) holds
//! an observation normaliser, an MLP and the action decoding. This crate
//!
//! * loads and validates it ([`Policy::load`], [`Policy::from_bytes`]): every problem is a typed
//!   [`PolicyError`] naming the file and what is wrong;
//! * builds the observation from raw sensor readings exactly as training did
//!   ([`ObservationBuilder`], [`SensorReadings`]);
//! * runs the network without allocating ([`Actor::act`], [`Policy::act_with`]): normalise
//!   `(obs - mean) / std`, clip to `±obs_clip` when it is > 0, hidden layers with the activation,
//!   linear output, clip to [-1, 1];
//! * decodes the action into 12 joint targets ([`Policy::joint_targets`]).
//!
//! ```no_run
//! use kick_policy::{Actor, ObservationBuilder, Policy, SensorReadings};
//!
//! # fn main() -> Result<(), kick_policy::PolicyError> {
//! let policy = Policy::load("runs/example/policy.safetensors")?;
//! let builder = ObservationBuilder::new("OrientationState", &policy.metadata().observation)?;
//! let mut actor = Actor::new(policy);
//! let mut obs = vec![0.0f32; builder.size()];
//! let mut action = vec![0.0f32; actor.policy().action_size()];
//!
//! // Once per control step (metadata().rates.control_hz):
//! let readings = SensorReadings {
//!     orientation: [1.0, 0.0, 0.0, 0.0], // IMU quaternion (w, x, y, z)
//!     gyro: [0.0, 0.0, 0.0],             // rad/s, trunk frame
//!     time: 0.4,                         // elapsed kick time (s)
//!     duration: 2.2,                     // reference duration (s)
//! };
//! builder.build(&readings, &mut obs)?;
//! actor.act(&obs, &mut action)?;
//! let targets: [f64; 12] = actor.joint_targets(&action)?; // radians, in policy.joint_order()
//! # let _ = targets;
//! # Ok(())
//! # }
//! ```

pub mod activation;
pub mod error;
pub mod metadata;
pub mod network;
pub mod observation;
pub mod orientation;
pub mod policy;

pub use activation::Activation;
pub use error::{InvalidPolicy, PolicyError};
pub use metadata::{
    ActionSpec, ComponentSpec, ObservationSpec, PolicyMetadata, Rates, NUM_LEG_JOINTS,
    POLICY_FORMAT, POLICY_VERSION,
};
pub use network::{Dense, Mlp, Scratch};
pub use observation::{state_components, Component, ObservationBuilder, SensorReadings, STATES};
pub use orientation::roll_pitch;
pub use policy::{bias_name, kernel_name, Actor, Policy};
