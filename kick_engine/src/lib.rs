//! # kick_engine
//!
//! Everything DeepKick-RS computes before the physics: the Wolfgang-OP robot model (loaded from the
//! project's URDF), forward kinematics, the 6-DOF leg inverse kinematics, quintic splines, the
//! Bit-Bots dynamic kick engine of the thesis era (the demonstration), and the reference trajectory
//! handed to the trainer, with its versioned file format.
//!
//! Data flows one way: `params` + `engine` plan the kick as spline poses in the support-sole frame,
//! `ik` turns them into joint angles on the `model`, and `reference` samples the result.
//!
//! ```no_run
//! use kick_engine::{model::RobotModel, params::KickParams, engine::KickGoal, reference};
//! let model = RobotModel::load_default().unwrap();
//! let params = KickParams::load("configs/kick_params/thesis.toml").unwrap();
//! let goal = KickGoal::thesis();
//! let traj = reference::generate(&model, &params, &goal, &reference::SamplingOptions::default()).unwrap();
//! println!("{} samples, t_k = {:.3} s", traj.len(), traj.t_kick());
//! ```

pub mod atomic;
pub mod engine;
pub mod error;
pub mod geometry;
pub mod ik;
pub mod joints;
pub mod model;
pub mod online;
pub mod params;
pub mod reference;
pub mod spline;
pub mod stabilizer;

pub use error::{Error, Result};
