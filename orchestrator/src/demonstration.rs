//! The demonstration: plan the kick with `kick_engine` for a goal and write its reference files
//! (`reference`, `train` and `tune-kick` all plan it here).

use crate::config::project_path;
use anyhow::Context;
use kick_engine::engine::KickGoal;
use kick_engine::model::RobotModel;
use kick_engine::params::KickParams;
use kick_engine::reference::{generate, ReferenceTrajectory, SamplingOptions};
use std::path::Path;

/// The start joint state named by `walkready`.
pub fn start_pose(model: &RobotModel, walkready: &str) -> kick_engine::Result<[f64; 12]> {
    match walkready {
        "thesis" => Ok(kick_engine::joints::WALKREADY),
        _ => kick_engine::ik::stance(model, 0.05, 0.10, 0.40),
    }
}

/// Build the reference for a goal; the error says which goal could not be kicked.
pub fn build(
    params_path: &str,
    goal: &KickGoal,
    rate: f64,
    walkready: &str,
) -> anyhow::Result<ReferenceTrajectory> {
    let params = KickParams::load(project_path(params_path))?;
    let model = RobotModel::load_default()?;
    let start = start_pose(&model, walkready)?;
    let opts = SamplingOptions {
        rate_hz: rate,
        start,
    };
    generate(&model, &params, goal, &opts).map_err(|e| match e {
        // The chain (printed with `{:#}`) then reads: goal, failing sample, IK reason.
        kick_engine::Error::Unreachable { .. } => anyhow::Error::new(e).context(format!(
            "ball ({}, {}) with direction {} rad cannot be kicked",
            goal.ball[0], goal.ball[1], goal.direction
        )),
        other => other.into(),
    })
}

/// Write the three files into `dir`. Everything is rendered first and each file is written
/// atomically, so a failure leaves no partial file behind.
pub fn write_all(traj: &ReferenceTrajectory, dir: &Path) -> anyhow::Result<()> {
    let files = [
        (dir.join("reference.safetensors"), traj.to_safetensors()?),
        (dir.join("reference.csv"), traj.to_csv().into_bytes()),
        (dir.join("reference.png"), crate::plot::reference_png(traj)?),
    ];
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    // All three or none: a failure never leaves a new .safetensors beside an old .csv and .png.
    let set: Vec<(&Path, &[u8])> = files
        .iter()
        .map(|(p, b)| (p.as_path(), b.as_slice()))
        .collect();
    kick_engine::atomic::write_atomic_all(&set)?;
    Ok(())
}
