//! `orchestrator train`: resolve the config, build the reference, prepare the run
//! directory, and drive `jax_env` (Brax PPO on MJX) through pyo3 with a progress bar; Ctrl-C saves a
//! checkpoint and exits cleanly.

use crate::inputs::{reference_for, ConfigArgs};
use crate::run_dir::Mode;
use crate::training::TrainOptions;
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `orchestrator train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Run directory (default: runs/<preset>-<unix time>).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue the run in --run-dir from its newest valid checkpoint, to the same total steps.
    #[arg(long, requires = "run_dir")]
    pub resume: bool,
    /// Overwrite an existing run directory (or, with --resume, accept a changed config).
    #[arg(long)]
    pub force: bool,
    /// Random seed (overrides train.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Episodes of the final evaluation, each of the policy and of the demonstration (default:
    /// train.num_eval_envs, the periodic evaluations' count, whose compiled program it then reuses;
    /// another count compiles its own while training runs).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub eval_episodes: Option<u32>,
    /// Local accelerators (GPUs) to spread the parallel envs over, in this one process (default: all
    /// that JAX sees). ppo.num_envs and ppo.batch_size must be multiples of it.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub devices: Option<u32>,
}

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    // First thing: a SIGINT that comes during setup or compile (e.g. from `orchestrator study`'s
    // deadline) must stop the run at its first update, not kill it without a checkpoint.
    crate::interrupt::install("saving a checkpoint at the next update");
    let cfg = args.config.resolve(args.seed)?;
    let traj = reference_for(&cfg)?;
    let preset = args
        .config
        .preset
        .clone()
        .unwrap_or_else(|| "default".into());
    let dir = args.run_dir.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from("runs").join(format!("{preset}-{secs}"))
    });
    let mode = if args.resume {
        Mode::Resume
    } else if args.force {
        Mode::Force
    } else {
        Mode::Fresh
    };
    let opts = TrainOptions {
        eval_episodes: args.eval_episodes,
        devices: args.devices,
        force: args.force,
    };
    crate::training::train(&dir, mode, &cfg, traj, &opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_resolves_and_the_kick_cpu_presets_are_the_shipped_policies_recipes() {
        let dir = crate::paths::project_root().join("configs/presets");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let path = e.unwrap().path();
            if path.extension().and_then(|x| x.to_str()) != Some("toml") {
                continue;
            }
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            ConfigArgs::of(None, Some(&name))
                .resolve(None)
                .unwrap_or_else(|e| panic!("preset {name}: {e}"));
            n += 1;
        }
        assert!(n >= 5, "{n} presets");
        // kick_cpu reproduces the headline policy's resolved configuration key for key.
        let root = crate::paths::project_root();
        let headline = root.join("policies/residual-kick-comprehensive-cpu/config.toml");
        let a = ConfigArgs::of(Some(headline), None).resolve(None).unwrap();
        let b = ConfigArgs::of(None, Some("kick_cpu"))
            .resolve(None)
            .unwrap();
        assert_eq!(b.config.sim.backend, crate::config::Backend::Mujoco);
        assert_eq!(a.to_json(), b.to_json());
        // kick_gpu is kick_cpu on MuJoCo Warp at 256 envs, as it was measured on the H100.
        let mut gpu_run = ConfigArgs::of(None, Some("kick_cpu"));
        gpu_run.set = [
            "sim.backend=warp",
            "sim.solver_iterations=100",
            "sim.ls_iterations=50",
            "ppo.num_envs=256",
            "ppo.batch_size=64",
            "ppo.num_minibatches=4",
            "ppo.num_timesteps=3_145_728",
            "train.num_evals=13",
        ]
        .map(String::from)
        .to_vec();
        let gpu = ConfigArgs::of(None, Some("kick_gpu"))
            .resolve(None)
            .unwrap();
        assert_eq!(gpu_run.resolve(None).unwrap().to_json(), gpu.to_json());
        assert_eq!(gpu.config.sim.backend, crate::config::Backend::Warp);
        // kick_cpu_elliptic its fine-tune's (the elliptic-cone policy's second stage).
        let elliptic = root.join("policies/residual-kick-elliptic-cpu/config.toml");
        let a = ConfigArgs::of(Some(elliptic), None).resolve(None).unwrap();
        let b = ConfigArgs::of(None, Some("kick_cpu_elliptic"))
            .resolve(None)
            .unwrap();
        assert_eq!(a.to_json(), b.to_json());
        // kick_cpu_phase the earlier phase-only one's, but for the export's evaluations: the shipped
        // run chose on one deterministic episode, the preset on 64 perturbed ones.
        let shipped = root.join("policies/residual-kick-converged-cpu/config.toml");
        let mut a = ConfigArgs::of(Some(shipped), None);
        a.set = vec![
            "perturb.evaluation=true".into(),
            "train.num_eval_envs=64".into(),
        ];
        let a = a.resolve(None).unwrap();
        let b = ConfigArgs::of(None, Some("kick_cpu_phase"))
            .resolve(None)
            .unwrap();
        assert_eq!(a.to_json(), b.to_json());
        // The earlier recipe (residual_quick) reproduces residual-kick-quick, but for the physics: that
        // policy trained on MJX, the preset trains on MuJoCo C.
        let quick = crate::paths::project_root().join("policies/residual-kick-quick/config.toml");
        let a = ConfigArgs::of(Some(quick), None).resolve(None).unwrap();
        let mut on_mjx = ConfigArgs::of(None, Some("residual_quick"));
        on_mjx.backend = Some("mjx".into());
        assert_eq!(a.to_json(), on_mjx.resolve(None).unwrap().to_json());
        assert!(ConfigArgs::of(None, Some("nope")).resolve(None).is_err());
    }
}
