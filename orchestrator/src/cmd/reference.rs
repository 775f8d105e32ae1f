//! `orchestrator reference`: plan the kick, sample it, and write reference.safetensors, .csv and .png.

use crate::demonstration::{build, write_all};
use kick_engine::engine::KickGoal;
use kick_engine::reference::ReferenceTrajectory;
use std::path::PathBuf;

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
    /// Plan one reference per commanded kick direction START:STOP:STEP [deg] (0 = straight ahead,
    /// positive to the robot's left; e.g. -30:30:15) and per --command-speeds, instead of one: each
    /// into its own folder under --out (dir+15_speed0.672/), with commands.json listing every command,
    /// its folder, or why the engine could not plan it.
    #[arg(long, value_name = "START:STOP:STEP", value_parser = crate::commands::parse_directions,
          allow_hyphen_values = true, conflicts_with = "direction")]
    pub command_grid: Option<crate::commands::DirectionGrid>,
    /// Flying-foot speeds [m/s] of --command-grid, comma-separated [default: --speed].
    #[arg(long, value_name = "V,V,...", value_parser = crate::commands::parse_speeds,
          requires = "command_grid")]
    pub command_speeds: Option<crate::commands::SpeedList>,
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
    let walkready = args
        .walkready
        .clone()
        .unwrap_or_else(|| defaults.walkready.to_string());
    if let Some(grid) = &args.command_grid {
        let speeds = args
            .command_speeds
            .as_ref()
            .map(|v| v.0.clone())
            .unwrap_or_else(|| vec![goal.speed]);
        return crate::commands::plan_grid(
            &params, &goal, grid, &speeds, args.rate, &walkready, &args.out,
        );
    }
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
