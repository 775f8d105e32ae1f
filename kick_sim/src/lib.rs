//! The kick in MuJoCo C, driven from Rust: a deployment rehearsal with no Python in the loop.
//!
//! The project's scene (`assets/wolfgang/scene.xml`, written by `jax_env.env.scene`) runs in MuJoCo C
//! through the `mujoco-rs` binding; a [`Controller`] closes the loop at the control rate on the
//! sensors a robot has (the IMU's orientation and gyro, the joint encoders, the cleat force sensors
//! at the physics rate):
//!
//! * [`PolicyController`]: the robot-side runtime of `kick_policy` (observation builder, MLP, action
//!   decoding), exactly the code that would run on the robot;
//! * [`Demonstration`]: the reference joint targets, open loop (the env's demonstration replay);
//! * [`StabilizedDemonstration`]: the kick engine run online with its centre-of-pressure
//!   stabiliser fed by the cleat sensors, as the engine runs on the robot.
//!
//! [`run_episode`] plays one kick from kick time 0 with the env's control semantics (the targets of
//! control step n are meant for kick time (n + 1) / control_hz and held for the physics substeps of
//! that step) and measures it as `orchestrator eval` does: ball distance, fall, time to stability.
//! Sensor noise, a control latency in physics steps, the solver iterations and the leg servo gain
//! are options ([`EpisodeOptions`], [`SimSettings`]).
//!
//! Why MuJoCo C and not MJX here: the robot runs the policy on a CPU one step at a time; this crate
//! checks that runtime against a second implementation of the physics (float64, any solver setting)
//! and times it, which a batched float32 MJX rollout cannot do.

pub mod controller;
pub mod episode;
pub mod error;
pub mod noise;
pub mod scene;

pub use controller::{Controller, Demonstration, PolicyController, StabilizedDemonstration};
pub use episode::{run_episode, Episode, EpisodeOptions, Push, StepRecord, Summary};
pub use error::SimError;
pub use noise::SensorNoise;
pub use scene::{FrictionCone, Scene, SimSettings, MUJOCO_VERSION};
