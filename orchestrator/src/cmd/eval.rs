//! `orchestrator eval`: evaluate a trained policy (or the demonstration replay) the way the thesis did
//! (Table 5.1: time to stability, ball distance, falls, timesteps until the reward reached 35), with the
//! optional push test of its section 5.2. The episodes run in `jax_env.evaluation.evaluate` (batched MJX).

use crate::evaluation::{format_sweep, format_table};
use crate::inputs::{call_python, PushArgs, Source, SourceArgs};
use crate::sweep::{parse_sweep, sweep_curves, ForceSweep};
use anyhow::{Context, Result};
use serde_json::Value;
use std::path::PathBuf;

/// How "time to stability" decides that the robot still moves.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StableRule {
    /// Some trunk angular velocity component exceeds 0.1 rad/s in magnitude.
    Abs,
    /// The thesis code: a component exceeds +0.1 rad/s (signed; negative rotations never count), and
    /// the time is one control step later.
    Thesis,
}

impl StableRule {
    /// The name `jax_env.evaluation.evaluate` uses.
    pub fn as_str(self) -> &'static str {
        match self {
            StableRule::Abs => "abs",
            StableRule::Thesis => "thesis",
        }
    }
}

/// Arguments of `orchestrator eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub source: SourceArgs,
    /// Number of episodes, run in parallel. Without --push they are all identical (deterministic
    /// policy, every episode starts at kick time 0).
    #[arg(long, default_value_t = 100, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..))]
    pub episodes: u32,
    #[command(flatten)]
    pub push: PushArgs,
    /// Rule for the time to stability: abs (|w_i| > 0.1 rad/s) or thesis (signed w_i > 0.1, as the
    /// thesis code compared).
    #[arg(long, value_enum, default_value_t = StableRule::Abs)]
    pub stable_rule: StableRule,
    /// Perturbed episodes, as the config's [perturb] draws them (seeded by --seed): the ball start
    /// moved by up to perturb.ball_offset_m, sensor noise of std perturb.obs_noise, one-step latency of
    /// the servo targets with probability perturb.latency, and one thesis push of up to
    /// perturb.push_force N (--push replaces it). Training's evaluations run these episodes with
    /// perturb.evaluation = true.
    #[arg(long)]
    pub perturbed: bool,
    /// Gaussian noise of this std on every action, in action units (for the residual action:
    /// times env.residual_scale rad), as training explores with ppo.action_std: how much of the
    /// kick survives the trainer's own exploration. Seeded by --seed.
    #[arg(long, value_name = "STD", value_parser = parse_std, conflicts_with = "push_sweep")]
    pub action_noise: Option<f64>,
    /// Episode reward whose first training step is reported (read from the run's metrics.csv).
    #[arg(long, default_value_t = 35.0, value_name = "REWARD")]
    pub reward_threshold: f64,
    /// Also write the full result (per-episode values included) as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Push-robustness curve instead of one evaluation: forces START:STOP:STEP [N] (e.g. 0:250:25),
    /// each with --episodes pushed episodes, in both push modes (sustained and the thesis's one
    /// substep), the policy and the demonstration side by side in one batched run (every force sees
    /// the same push times and directions). Writes push.json and push.png into --out.
    #[arg(long, value_name = "START:STOP:STEP", value_parser = parse_sweep,
          conflicts_with_all = ["push", "thesis_push", "json", "perturbed"])]
    pub push_sweep: Option<ForceSweep>,
    /// Folder for push.json and push.png of --push-sweep (default: the policy's run directory when
    /// `train` made it, else runs/push-<the policy's folder>, e.g. for a shipped policy under
    /// policies/; runs/push-demonstration for the demonstration alone), or for commands.json and
    /// commands.png of --command-grid (default runs/commands-demonstration).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Kicks on command: the demonstration planned by the kick engine for every commanded direction
    /// START:STOP:STEP [deg] (0 = straight ahead, positive to the robot's left; e.g. -30:30:15) and
    /// every --command-speeds, each evaluated in --episodes episodes (--perturbed applies). Prints
    /// the direction each command achieved, its error and the ball distance; a command the engine
    /// cannot plan (the ball out of the kicking leg's reach) is reported, not fatal. Writes
    /// commands.json and commands.png (a top view: commanded rays, where each ball stopped) into --out.
    #[arg(long, value_name = "START:STOP:STEP", value_parser = crate::commands::parse_directions,
          allow_hyphen_values = true, requires = "demonstration",
          conflicts_with_all = ["push_sweep", "push", "thesis_push", "json", "action_noise"])]
    pub command_grid: Option<crate::commands::DirectionGrid>,
    /// Commanded flying-foot speeds [m/s] of --command-grid, comma-separated (the ball goes farther
    /// the faster the foot; default: the config's kick.speed).
    #[arg(long, value_name = "V,V,...", value_parser = crate::commands::parse_speeds,
          requires = "command_grid")]
    pub command_speeds: Option<crate::commands::SpeedList>,
}

fn parse_std(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=10.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?}: expected a std in [0, 10] (action units)")),
    }
}

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    if let Some(grid) = &args.command_grid {
        return run_commands(args, grid);
    }
    if args.out.is_some() && args.push_sweep.is_none() {
        anyhow::bail!("--out names the folder of --push-sweep or --command-grid; give one of them");
    }
    let src = args.source.resolve()?;
    if let Some(ForceSweep(forces)) = &args.push_sweep {
        return run_sweep(args, &src, forces);
    }
    if let Some(p) = &args.json {
        // Before minutes of compile and simulation, not after them.
        kick_engine::atomic::check_writable(p).context("--json: cannot write the result")?;
    }
    let what = match &src.policy {
        Some(p) => p.display().to_string(),
        None => "the demonstration replay".to_string(),
    };
    eprintln!(
        "evaluating {what}: {} episodes from kick time 0 (compiling first; about a minute on CPU) ...",
        args.episodes
    );
    eprintln!("{}", src.physics_note());
    let kw = crate::evaluation::EvaluateOptions {
        seed: args.push.seed,
        push: args.push.push,
        push_mode: args.push.mode(),
        stable_rule: args.stable_rule.as_str(),
        reward_threshold: args.reward_threshold,
        perturbed: args.perturbed,
        action_noise: args.action_noise.unwrap_or(0.0),
    }
    .kwargs();
    let mut result = call_python(&src, "evaluate", &[args.episodes.into()], &kw)?;
    if let Some(obj) = result.as_object_mut() {
        obj.insert(
            "run_dir".into(),
            src.run_dir
                .as_ref()
                .map(|d| Value::from(d.display().to_string()))
                .unwrap_or(Value::Null),
        );
        obj.insert("config_digest".into(), src.cfg.digest().into());
        let (runs, trained) = src.physics_json();
        obj.insert("physics".into(), runs);
        obj.insert("trained_physics".into(), trained);
    }
    println!("{}", format_table(&result));
    println!("{}", src.physics_note());
    if let Some(p) = &args.json {
        kick_engine::atomic::write_atomic(p, serde_json::to_string_pretty(&result)?.as_bytes())
            .context("--json: cannot write the result")?;
        println!("result: {}", p.display());
    }
    Ok(())
}

fn run_commands(args: &Args, grid: &crate::commands::DirectionGrid) -> Result<()> {
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join("commands-demonstration"));
    let (json_path, png_path) = (out_dir.join("commands.json"), out_dir.join("commands.png"));
    crate::paths::write_into(&out_dir, "--out", || {
        for p in [&json_path, &png_path] {
            kick_engine::atomic::check_writable(p).context("--out: cannot write the commands")?;
        }
        let speeds = match &args.command_speeds {
            Some(v) => v.0.clone(),
            None => vec![args.source.config.resolve(None)?.config.kick.speed],
        };
        eprintln!(
            "kicks on command: {} directions x {} speeds, {} episodes each (one evaluation per command; \
             seconds each in MuJoCo C) ...",
            grid.0.len(),
            speeds.len(),
            args.episodes
        );
        let crate::commands::Grid {
            results,
            summary,
            physics,
        } = crate::commands::evaluate_grid(
            &args.source,
            grid,
            &speeds,
            args.episodes,
            args.perturbed,
            args.push.seed,
        )?;
        println!("{}", crate::commands::format_commands(&results, &summary));
        println!("{physics}");
        let json = serde_json::to_string_pretty(&serde_json::json!({
            "format": "deepkick.commands",
            "version": 1,
            "episodes": args.episodes,
            "perturbed": args.perturbed,
            "physics": physics,
            "commands": results,
            "summary": summary,
        }))?;
        let png = crate::plot::commands_png_bytes(&results)?;
        kick_engine::atomic::write_atomic_all(&[(&json_path, json.as_bytes()), (&png_path, &png)])
            .context("--out: cannot write the commands")?;
        println!("wrote {} and {}", json_path.display(), png_path.display());
        Ok(())
    })
}

fn default_sweep_dir(
    policy: Option<&std::path::Path>,
    run_dir: Option<&std::path::Path>,
) -> PathBuf {
    match (policy, run_dir) {
        (Some(_), Some(run)) if run.join(crate::run_dir::MARKER).is_file() => run.to_path_buf(),
        (Some(p), run) => {
            let name = run
                .and_then(|r| std::fs::canonicalize(r).ok())
                .and_then(|r| r.file_name().map(|n| n.to_string_lossy().into_owned()))
                .or_else(|| p.file_stem().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "policy".into());
            PathBuf::from("runs").join(format!("push-{name}"))
        }
        (None, _) => PathBuf::from("runs").join("push-demonstration"),
    }
}

fn run_sweep(args: &Args, src: &Source, forces: &[f64]) -> Result<()> {
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_sweep_dir(src.policy.as_deref(), src.run_dir.as_deref()));
    // A new --out folder is made now and removed again if the sweep fails before writing into it.
    crate::paths::write_into(&out_dir, "--out", || {
        sweep_into(args, src, forces, &out_dir)
    })
}

fn sweep_into(args: &Args, src: &Source, forces: &[f64], out_dir: &std::path::Path) -> Result<()> {
    let (json_path, png_path) = (out_dir.join("push.json"), out_dir.join("push.png"));
    for p in [&json_path, &png_path] {
        kick_engine::atomic::check_writable(p).context("--out: cannot write the sweep")?;
    }
    let who = if src.policy.is_some() {
        "the policy and the demonstration"
    } else {
        "the demonstration"
    };
    eprintln!(
        "push sweep of {who}: {} forces x 2 push modes x {} episodes in one batched run (compiling first; \
         minutes on a CPU) ...",
        forces.len(),
        args.episodes
    );
    let mut kw = serde_json::Map::new();
    kw.insert("seed".into(), args.push.seed.into());
    kw.insert("stable_rule".into(), args.stable_rule.as_str().into());
    let forces_json: Vec<Value> = forces.iter().map(|&f| Value::from(f)).collect();
    let mut result = call_python(
        src,
        "push_sweep",
        &[Value::Array(forces_json), args.episodes.into()],
        &kw,
    )?;
    if let Some(obj) = result.as_object_mut() {
        obj.insert("config_digest".into(), src.cfg.digest().into());
        let (runs, trained) = src.physics_json();
        obj.insert("physics".into(), runs);
        obj.insert("trained_physics".into(), trained);
    }
    let sweep: crate::sweep::Sweep = serde_json::from_value(result.clone())
        .map_err(|e| anyhow::anyhow!("the push sweep's result is malformed: {e}"))?;
    println!("{}", format_sweep(&sweep));
    println!("{}", src.physics_note());
    // Both or neither: push.json never lands without the push.png drawn from it.
    let json = serde_json::to_string_pretty(&result)?;
    let png = crate::plot::push_png_bytes(&sweep_curves(&sweep), sweep.episodes.unwrap_or(0))?;
    kick_engine::atomic::write_atomic_all(&[(&json_path, json.as_bytes()), (&png_path, &png)])
        .context("--out: cannot write the sweep")?;
    println!("wrote {} and {}", json_path.display(), png_path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweep_writes_into_a_train_run_but_never_into_a_shipped_policys_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("my-run");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join(crate::run_dir::MARKER), "train\n").unwrap();
        let policy = run.join("policy.safetensors");
        assert_eq!(default_sweep_dir(Some(&policy), Some(&run)), run);
        // A shipped policy's folder (no marker: made by hand from a run) stays as it shipped.
        let shipped = crate::paths::project_root().join("policies/residual-kick-converged-cpu");
        let p = shipped.join("policy.safetensors");
        assert_eq!(
            default_sweep_dir(Some(&p), Some(&shipped)),
            std::path::Path::new("runs/push-residual-kick-converged-cpu")
        );
        assert_eq!(
            default_sweep_dir(None, None),
            std::path::Path::new("runs/push-demonstration")
        );
    }
}
