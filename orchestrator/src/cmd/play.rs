//! `orchestrator play`: a kick in MuJoCo C with the robot-side policy runtime (kick_policy) in a
//! Rust loop, no Python involved: the deployment rehearsal (crate kick_sim). Built with the cargo
//! feature `play` (it links the MuJoCo library of the Python environment, see README).

use anyhow::Result;

/// Arguments of `orchestrator play`.
pub use crate::play_loop::PlayArgs as Args;

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    crate::play_loop::run(args)
}
