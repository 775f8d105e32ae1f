//! `orchestrator bench`: physics-only and env-step throughput of the training scene (MJX), so that
//! training throughput can be compared with what the physics alone allows.

use crate::python::{self, format_py_err, json_to_py, py_to_json, reference_to_py};
use crate::train_cmd::{reference_for, ConfigArgs};
use anyhow::Result;
use pyo3::prelude::*;

/// Arguments of `orchestrator bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Parallel environments (default: ppo.num_envs of the config; at least 1).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub envs: Option<u32>,
    /// Policy steps per measurement (each is physics_hz / control_hz physics steps; at least 1).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..))]
    pub steps: u32,
    /// Also write the result as JSON to this file.
    #[arg(long)]
    pub json: Option<std::path::PathBuf>,
}

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    let cfg = args.config.resolve(None)?;
    let traj = reference_for(&cfg)?;
    let root = crate::project_root();
    let env = python::ensure_env(&root)?;
    python::start(&env, &root)?;
    let envs = args.envs.unwrap_or(cfg.config.ppo.num_envs);
    eprintln!(
        "measuring {envs} envs x {} policy steps (compiling first) ...",
        args.steps
    );
    let json = Python::attach(|py| -> PyResult<String> {
        let reference = reference_to_py(py, &traj)?;
        let config = json_to_py(py, &cfg.to_json())?;
        let out = py
            .import("jax_env.bench")?
            .getattr("throughput")?
            .call1((reference, config, envs, args.steps))?;
        py_to_json(py, &out)
    })
    .map_err(|e| anyhow::anyhow!("bench failed in Python:\n{}", format_py_err(&e)))?;
    let v: serde_json::Value = serde_json::from_str(&json)?;
    println!(
        "device                 {}",
        v["device"].as_str().unwrap_or("?")
    );
    println!("envs                   {envs}");
    println!(
        "physics steps/s        {:.0} ({:.0} policy steps/s; compile {:.1} s)",
        v["physics_steps_per_s"].as_f64().unwrap_or(0.0),
        v["physics_policy_steps_per_s"].as_f64().unwrap_or(0.0),
        v["physics_compile_s"].as_f64().unwrap_or(0.0)
    );
    println!(
        "  from RSI states      {:.0} ({:.0} policy steps/s; the states training starts from)",
        v["physics_rsi_steps_per_s"].as_f64().unwrap_or(0.0),
        v["physics_rsi_policy_steps_per_s"].as_f64().unwrap_or(0.0)
    );
    println!(
        "env steps/s            {:.0} (from RSI states; compile {:.1} s)",
        v["env_steps_per_s"].as_f64().unwrap_or(0.0),
        v["env_compile_s"].as_f64().unwrap_or(0.0)
    );
    println!(
        "training env steps/s   {:.0} (episode bookkeeping, RSI resets from the reset table; compile {:.1} s)",
        v["train_env_steps_per_s"].as_f64().unwrap_or(0.0),
        v["train_env_compile_s"].as_f64().unwrap_or(0.0)
    );
    println!(
        "env / physics          {:.2} ({:.2} of physics from RSI states)",
        v["env_over_physics"].as_f64().unwrap_or(0.0),
        v["env_over_physics_rsi"].as_f64().unwrap_or(0.0)
    );
    println!(
        "training env / physics {:.2} ({:.2} of physics from RSI states)",
        v["train_env_over_physics"].as_f64().unwrap_or(0.0),
        v["train_env_over_physics_rsi"].as_f64().unwrap_or(0.0)
    );
    if let Some(p) = &args.json {
        kick_engine::atomic::write_atomic(p, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    Ok(())
}
