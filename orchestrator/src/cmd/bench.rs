//! `orchestrator bench`: physics-only and env-step throughput of the training scene (either backend), so that
//! training throughput can be compared with what the physics alone allows.

use crate::inputs::{reference_for, ConfigArgs};
use crate::python::{self, json_to_py, reference_to_py};
use anyhow::{Context, Result};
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
    /// Timed runs per figure after a warm-up run: figures are the median run's, printed with the
    /// range of all runs (at least 1).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    pub repeats: u32,
    /// Also write the result as JSON to this file.
    #[arg(long)]
    pub json: Option<std::path::PathBuf>,
}

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    let cfg = args.config.resolve(None)?;
    if let Some(p) = &args.json {
        kick_engine::atomic::check_writable(p).context("--json: cannot write the result")?;
    }
    let traj = reference_for(&cfg)?;
    let root = crate::paths::project_root();
    let env = python::ensure_env(&root)?;
    python::start(&env, &root)?;
    crate::python::allow_warp_for(&cfg.config.sim)?;
    let envs = args.envs.unwrap_or(cfg.config.ppo.num_envs);
    eprintln!(
        "measuring {envs} envs x {} policy steps, {} timed runs each (compiling first) ...",
        args.steps, args.repeats
    );
    let v = Python::attach(|py| -> Result<serde_json::Value, python::PythonError> {
        let reference = reference_to_py(py, &traj)?;
        let config = json_to_py(py, &cfg.to_json())?;
        python::call_json(
            py,
            "bench",
            (reference, config, envs, args.steps, 0, args.repeats),
            None,
        )
    })?;
    let b: Bench = serde_json::from_value(v.clone())
        .map_err(|e| anyhow::anyhow!("the benchmark's result is malformed: {e}"))?;
    let f = |k: &str| b.number(k).unwrap_or(f64::NAN);
    // "min-max" of the timed runs, in policy steps/s.
    let range = |k: &str| {
        let r = b.range(k);
        format!(
            "{:.0}-{:.0}",
            r.map_or(f64::NAN, |r| r[0]),
            r.map_or(f64::NAN, |r| r[1])
        )
    };
    println!("device                 {}", b.device);
    match b.threads {
        Some(t) => println!("physics                {} ({t} threads)", b.physics),
        None => println!("physics                {}", b.physics),
    }
    println!("envs                   {envs}");
    println!(
        "timing                 median of {} runs of {} policy steps (range: slowest-fastest run)",
        args.repeats, args.steps
    );
    println!(
        "physics steps/s        {:.0} ({:.0} policy steps/s, range {}; compile {:.1} s)",
        f("physics_steps_per_s"),
        f("physics_policy_steps_per_s"),
        range("physics_policy_steps_per_s"),
        f("physics_compile_s")
    );
    println!(
        "  from RSI states      {:.0} ({:.0} policy steps/s, range {}; the states training starts from)",
        f("physics_rsi_steps_per_s"),
        f("physics_rsi_policy_steps_per_s"),
        range("physics_rsi_policy_steps_per_s")
    );
    println!(
        "env steps/s            {:.0} (range {}; from RSI states; compile {:.1} s)",
        f("env_steps_per_s"),
        range("env_steps_per_s"),
        f("env_compile_s")
    );
    println!(
        "training env steps/s   {:.0} (range {}; episode bookkeeping, RSI resets from the reset table; compile {:.1} s)",
        f("train_env_steps_per_s"),
        range("train_env_steps_per_s"),
        f("train_env_compile_s")
    );
    println!(
        "env / physics          {:.2} ({:.2} of physics from RSI states)",
        f("env_over_physics"),
        f("env_over_physics_rsi")
    );
    println!(
        "training env / physics {:.2} ({:.2} of physics from RSI states)",
        f("train_env_over_physics"),
        f("train_env_over_physics_rsi")
    );
    let noisy = noisy_figures(&b);
    if !noisy.is_empty() {
        println!(
            "note: the runs of {} spread by more than {:.0} % of the median: too few steps or a busy \
             machine; ratios near 1 are not resolved (more --steps or --repeats)",
            noisy.join(", "),
            NOISE * 100.0
        );
    }
    if let Some(p) = &args.json {
        kick_engine::atomic::write_atomic(p, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    Ok(())
}

/// Relative spread (fastest - slowest run, over the median) above which a figure is called noisy.
const NOISE: f64 = 0.1;

/// What `jax_env.training.bench` returns: the device and physics it ran, and its figures by name
/// (steps/s, compile seconds, ratios), each timed figure with its slowest and fastest run under
/// `<name>_range`.
#[derive(Debug, serde::Deserialize)]
struct Bench {
    device: String,
    physics: String,
    #[serde(default)]
    threads: Option<u64>,
    #[serde(flatten)]
    figures: std::collections::BTreeMap<String, Figure>,
}

/// One of a benchmark's figures: a number, or the (slowest, fastest) runs of a timed one.
#[derive(Debug, serde::Deserialize)]
#[serde(untagged)]
enum Figure {
    Number(f64),
    Range([f64; 2]),
    // Any other record the benchmark adds (names, settings): written to --json, not printed.
    #[allow(dead_code)]
    Other(serde_json::Value),
}

impl Bench {
    fn number(&self, key: &str) -> Option<f64> {
        match self.figures.get(key) {
            Some(Figure::Number(v)) => Some(*v),
            _ => None,
        }
    }

    fn range(&self, key: &str) -> Option<[f64; 2]> {
        match self.figures.get(&format!("{key}_range")) {
            Some(Figure::Range(r)) => Some(*r),
            _ => None,
        }
    }
}

/// The figures of a bench result whose timed runs spread by more than [`NOISE`].
fn noisy_figures(b: &Bench) -> Vec<&'static str> {
    [
        ("physics", "physics_policy_steps_per_s"),
        ("physics from RSI states", "physics_rsi_policy_steps_per_s"),
        ("env steps", "env_steps_per_s"),
        ("training env steps", "train_env_steps_per_s"),
    ]
    .into_iter()
    .filter(|(_, k)| match (b.number(k), b.range(k)) {
        (Some(m), Some([lo, hi])) if m > 0.0 => (hi - lo) / m > NOISE,
        _ => false,
    })
    .map(|(name, _)| name)
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_whose_runs_spread_are_called_noisy() {
        let v = serde_json::json!({
            "physics_policy_steps_per_s": 100.0, "physics_policy_steps_per_s_range": [95.0, 104.0],
            "physics_rsi_policy_steps_per_s": 100.0, "physics_rsi_policy_steps_per_s_range": [80.0, 120.0],
            "env_steps_per_s": 50.0, "env_steps_per_s_range": [49.0, 51.0],
            "train_env_steps_per_s": 40.0, "train_env_steps_per_s_range": [30.0, 41.0],
        });
        let v = v.as_object().unwrap().clone();
        let mut all = serde_json::Map::from_iter([
            ("device".to_string(), "cpu".into()),
            ("physics".to_string(), "MuJoCo C".into()),
        ]);
        all.extend(v);
        let b: Bench = serde_json::from_value(serde_json::Value::Object(all)).unwrap();
        assert_eq!(
            noisy_figures(&b),
            ["physics from RSI states", "training env steps"]
        );
    }
}
