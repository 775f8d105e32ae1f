//! Run a DeepKick policy from Rust, without Python.
//!
//! A `policy.safetensors` file (format `deepkick.policy` version 1, see `docs/contracts.md`) holds
//! an observation normaliser, an MLP and the action decoding. This crate
//!
//! * loads and validates it ([`Policy::load`], [`Policy::from_bytes`]): every problem is a typed
//!   [`PolicyError`] naming the file and what is wrong;
//! * builds the observation from raw sensor readings exactly as training did
//!   ([`ObservationBuilder`], [`SensorReadings`]): IMU, kick time, leg joint positions (foot poses
//!   and velocities by forward kinematics) and cleat forces (low-passed at the physics rate);
//! * runs the network without allocating ([`Actor::act`], [`Policy::act_with`]): normalise
//!   `(obs - mean) / std`, clip to `±obs_clip` when it is > 0, hidden layers with the activation,
//!   linear output, clip to [-1, 1];
//! * decodes the action into 12 joint targets: [`ActionDecoder`] for both action types (joint
//!   targets on the limits, or Cartesian sole poses through `kick_engine`'s leg IK, keeping the
//!   previous targets when the IK fails), or [`Policy::joint_targets`] for joint actions.
//!
//! ```no_run
//! use kick_policy::{Actor, ObservationBuilder, Policy, SensorReadings};
//!
//! # fn main() -> Result<(), kick_policy::PolicyError> {
//! let policy = Policy::load("runs/example/policy.safetensors")?;
//! let mut builder = ObservationBuilder::for_policy(&policy)?;
//! let mut actor = Actor::new(policy);
//! let mut obs = vec![0.0f32; builder.size()];
//! let mut action = vec![0.0f32; actor.policy().action_size()];
//!
//! builder.reset(); // at the start of every kick
//! // After every physics-rate pressure sample (optional; else cleat_forces below is held):
//! builder.push_pressure(&[5.0; 8])?;
//! // Once per control step (metadata().rates.control_hz):
//! let readings = SensorReadings {
//!     orientation: [1.0, 0.0, 0.0, 0.0], // IMU quaternion (w, x, y, z)
//!     gyro: [0.0, 0.0, 0.0],             // rad/s, trunk frame
//!     time: 0.4,                         // elapsed kick time (s)
//!     duration: 2.2,                     // reference duration (s)
//!     joint_positions: [0.0; 12],        // rad, kick_engine::joints::LEG_JOINTS order
//!     cleat_forces: [5.0; 8],            // N, kick_policy::observation::CLEATS order
//! };
//! builder.build(&readings, &mut obs)?;
//! actor.act(&obs, &mut action)?;
//! let targets: [f64; 12] = actor.joint_targets(&action)?; // radians, in policy.joint_order()
//! # let _ = targets;
//! # Ok(())
//! # }
//! ```

pub mod action;
pub mod activation;
pub mod error;
pub mod metadata;
pub mod network;
pub mod observation;
pub mod orientation;
pub mod policy;

pub use action::{ActionDecoder, ActionError, ActionKind, CartesianSpec, Decoded};
pub use activation::Activation;
pub use error::{InvalidPolicy, PolicyError};
pub use metadata::{
    ActionSpec, ComponentSpec, ObservationSpec, PolicyMetadata, Rates, NUM_LEG_JOINTS,
    POLICY_FORMAT, POLICY_VERSION,
};
pub use network::{Dense, Mlp, Scratch};
pub use observation::{
    rpy_sxyz, state_components, Component, ObservationBuilder, PressureFilter, SensorReadings,
    CLEATS, NUM_CLEATS, STATES, THESIS_RATES,
};
pub use orientation::roll_pitch;
pub use policy::{bias_name, kernel_name, Actor, Policy};
