//! `orchestrator reference`: plan the kick, sample it, and write reference.safetensors, .csv and .png.

use crate::config::project_path;
use anyhow::Context;
use kick_engine::engine::KickGoal;
use kick_engine::model::RobotModel;
use kick_engine::params::KickParams;
use kick_engine::reference::{generate, ReferenceTrajectory, SamplingOptions};
use std::path::{Path, PathBuf};

/// Arguments of `orchestrator reference`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output folder (created if missing); receives reference.safetensors, reference.csv, reference.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Kick-engine parameter file (TOML) [default: configs/default.toml's kick.params,
    /// configs/kick_params/push_robust.toml; the thesis set is configs/kick_params/thesis.toml].
    #[arg(long)]
    pub kick_params: Option<String>,
    /// Ball centre X,Y in base_footprint [m] [default: kick.ball, the thesis ball 0.2,0.08].
    #[arg(long, value_parser = parse_xy, allow_hyphen_values = true)]
    pub ball: Option<[f64; 2]>,
    /// Kick direction yaw in base_footprint [rad] [default: kick.direction, 0].
    #[arg(long, allow_hyphen_values = true)]
    pub direction: Option<f64>,
    /// Flying-foot speed at the ball [m/s] [default: kick.speed, 0.6724 with the push-robust
    /// parameters (0.653 with tuned.toml); the thesis kick used 1.0].
    #[arg(long, allow_hyphen_values = true)]
    pub speed: Option<f64>,
    /// Sampling rate [Hz] (30 = policy rate, 240 = physics rate).
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    pub rate: f64,
    /// Start pose: "stance" (walkready re-solved on the project model) or "thesis" (the thesis joint
    /// values) [default: kick.walkready, stance].
    #[arg(long, value_parser = ["stance", "thesis"])]
    pub walkready: Option<String>,
}

fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        return Err(format!("expected X,Y, got {s:?}"));
    }
    let x: f64 = parts[0]
        .trim()
        .parse()
        .map_err(|_| format!("bad number {:?}", parts[0]))?;
    let y: f64 = parts[1]
        .trim()
        .parse()
        .map_err(|_| format!("bad number {:?}", parts[1]))?;
    Ok([x, y])
}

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

/// Run the command.
pub fn run(args: &Args) -> anyhow::Result<()> {
    // Unset flags come from the default configuration, so `reference` plans what `train` uses.
    let defaults = crate::config::ConfigBuilder::new().build()?.config.kick;
    let goal = KickGoal {
        ball: args.ball.unwrap_or(defaults.ball),
        direction: args.direction.unwrap_or(defaults.direction),
        speed: args.speed.unwrap_or(defaults.speed),
    };
    let params = args.kick_params.clone().unwrap_or(defaults.params);
    let walkready = args.walkready.clone().unwrap_or(defaults.walkready);
    let traj = build(&params, &goal, args.rate, &walkready)?;
    write_all(&traj, &args.out)?;
    print_summary(&traj);
    println!(
        "wrote {}/reference.{{safetensors,csv,png}}",
        args.out.display()
    );
    Ok(())
}

/// Print the short summary of a reference.
pub fn print_summary(t: &ReferenceTrajectory) {
    let m = &t.meta;
    println!(
        "duration        {:.3} s ({} samples at {} Hz)",
        m.duration,
        t.len(),
        m.rate_hz
    );
    println!("kicking foot    {}", m.kicking_side.name());
    println!("kick time t_k   {:.3} s", m.t_kick);
    println!(
        "windup point    ({:.4}, {:.4}, {:.4}) m",
        m.windup[0], m.windup[1], m.windup[2]
    );
    println!(
        "ball            ({:.4}, {:.4}, {:.4}) m (support-sole frame)",
        t.ball_start.x, t.ball_start.y, t.ball_start.z
    );
    println!(
        "worst IK error  {:.1e} m, {:.1e} rad",
        m.max_ik_residual[0], m.max_ik_residual[1]
    );
}
