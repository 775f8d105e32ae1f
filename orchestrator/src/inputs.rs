//! What the commands that run the env take from the command line and resolve before any work: the
//! config layers (`--config`, `--preset`, `--set`), the reference a config asks for, the policy or the
//! demonstration with its run directory, and the push-test flags; and the call of a bridge command
//! on such a source.

use crate::config::{ConfigBuilder, Resolved};
use crate::python::{self, json_to_py, reference_to_py};
use anyhow::{bail, Context, Result};
use kick_engine::engine::KickGoal;
use kick_engine::reference::ReferenceTrajectory;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Config selection shared by the commands that run the env.
#[derive(clap::Args, Debug, Clone)]
pub struct ConfigArgs {
    /// Config file (TOML) layered over the built-in defaults (configs/default.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Preset layered over the config: quick (a few CPU minutes, checks the pipeline), kick_cpu (learns
    /// the headline kick in converged physics on a 2-core CPU: the recipe of
    /// policies/residual-kick-comprehensive-cpu), kick_gpu (the same recipe on one GPU in MuJoCo Warp,
    /// about 4 minutes on an H100), kick_cpu_elliptic (its fine-tune in the elliptic
    /// friction cone: policies/residual-kick-elliptic-cpu), kick_cpu_phase (the phase-only recipe of
    /// policies/residual-kick-converged-cpu, about 4 minutes), residual_quick (the recipe of
    /// policies/residual-kick-quick), thesis (thesis hyperparameters), thesis_cartesian, gpu
    /// (thousands of envs for one GPU). Files in configs/presets/.
    #[arg(long)]
    pub preset: Option<String>,
    /// Override one key, e.g. --set ppo.num_envs=64 --set env.observation=GyroState (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Physics backend (sets sim.backend, after --set): mjx (MuJoCo XLA, the physics inside the jitted
    /// env; fast on a GPU) or mujoco (MuJoCo C worlds on the CPU's threads, MuJoCo's converged
    /// solver sim.mujoco_*; on a CPU several times faster) or warp (MuJoCo Warp through MJX, on a
    /// GPU with the warp-lang package: MJX's solver keys, a solver that stops per world). `train`, `study` and `bench` default to the
    /// config's sim.backend; `eval` and `render` to mujoco, the physics every kick figure is given in.
    #[arg(long, value_name = "NAME", value_parser = crate::config::BACKENDS.to_vec())]
    pub backend: Option<String>,
}

#[cfg(test)]
impl ConfigArgs {
    /// A command line that names only a config file and a preset.
    pub fn of(config: Option<PathBuf>, preset: Option<&str>) -> ConfigArgs {
        ConfigArgs {
            config,
            preset: preset.map(String::from),
            set: vec![],
            backend: None,
        }
    }
}

impl ConfigArgs {
    /// Layer defaults <- --config <- --preset <- --set and validate.
    pub fn resolve(&self, seed: Option<u64>) -> Result<Resolved> {
        let mut b = ConfigBuilder::new();
        if let Some(c) = &self.config {
            b.layer_file(c)?;
        }
        if let Some(p) = &self.preset {
            let path = crate::paths::project_root()
                .join("configs/presets")
                .join(format!("{p}.toml"));
            if !path.exists() {
                let known: Vec<String> =
                    std::fs::read_dir(crate::paths::project_root().join("configs/presets"))
                        .map(|d| {
                            d.filter_map(|e| e.ok())
                                .filter_map(|e| {
                                    e.path()
                                        .file_stem()
                                        .map(|s| s.to_string_lossy().into_owned())
                                })
                                .collect()
                        })
                        .unwrap_or_default();
                bail!("unknown preset {p:?}; presets are {}", known.join(", "));
            }
            b.layer_file(&path)?;
        }
        for s in &self.set {
            b.set_arg(s)?;
        }
        if let Some(seed) = seed {
            b.set_arg(&format!("train.seed={seed}"))?;
        }
        if let Some(backend) = &self.backend {
            b.set_arg(&format!("sim.backend={backend:?}"))?;
        }
        Ok(b.build()?)
    }
}

/// The backend `eval` and `render` run when no --backend is given: converged MuJoCo C, the one physics
/// whose kick figures hold (MJX at training's few solver iterations lets a policy use an unconverged
/// ball contact).
pub const EVAL_BACKEND: &str = "mujoco";

/// Build the reference trajectory a config asks for.
pub fn reference_for(cfg: &Resolved) -> Result<kick_engine::reference::ReferenceTrajectory> {
    let k = &cfg.config.kick;
    let goal = KickGoal {
        ball: k.ball,
        direction: k.direction,
        speed: k.speed,
    };
    // `build` resolves the project-relative parameter path itself.
    crate::demonstration::build(
        &k.params,
        &goal,
        cfg.config.sim.control_hz as f64,
        k.walkready.as_str(),
    )
}

/// Push-test options shared by `eval` and `render`.
#[derive(clap::Args, Debug, Clone)]
pub struct PushArgs {
    /// Push test: per episode, at a random time during the kick, push the trunk horizontally in a
    /// random direction with this force [N] for 1/3 s (10 policy steps, every physics substep).
    #[arg(long, value_name = "NEWTONS", value_parser = parse_force)]
    pub push: Option<f64>,
    /// Apply the push force on one physics substep per policy step only, as the thesis code did
    /// (PyBullet clears external forces after each step): 1/8 of the impulse.
    #[arg(long, requires = "push")]
    pub thesis_push: bool,
    /// Seed of the push times and directions.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

impl PushArgs {
    /// The push mode name `jax_env.evaluation.evaluate` uses.
    pub fn mode(&self) -> &'static str {
        if self.thesis_push {
            "thesis"
        } else {
            "window"
        }
    }
}

pub fn parse_force(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !v.is_finite() || v < 0.0 {
        return Err(format!("the push force must be >= 0 newtons, got {s}"));
    }
    Ok(v)
}

/// What to evaluate: a policy file with its run directory, or the demonstration.
#[derive(clap::Args, Debug, Clone)]
pub struct SourceArgs {
    /// Policy file (runs/X/policy.safetensors); its run directory provides config.toml (or config.json)
    /// and reference/reference.safetensors.
    #[arg(long, value_name = "FILE")]
    pub policy: Option<PathBuf>,
    /// Use the demonstration replay (the reference joint targets) instead of the policy. Without
    /// --policy the reference is planned from --config/--preset/--set, as `train` does.
    #[arg(long)]
    pub demonstration: bool,
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// The resolved source: config and reference, and the policy file unless the demonstration is run.
pub struct Source {
    /// The policy to run; None runs the demonstration replay.
    pub policy: Option<PathBuf>,
    /// The policy's run directory, when --policy was given.
    pub run_dir: Option<PathBuf>,
    /// The configuration the env is built from.
    pub cfg: Resolved,
    /// The demonstration (reference trajectory).
    pub traj: ReferenceTrajectory,
    /// The physics that trained the policy (its run config's [sim]), before --backend chose the one
    /// that runs it; for the demonstration alone, the config's own [sim].
    pub trained: Option<crate::config::SimSection>,
}

impl Source {
    /// The physics that runs these episodes, and the one that trained the policy when they differ,
    /// e.g. "physics: MuJoCo C, Newton 100 / 50 (the policy was trained in MJX, Newton 5 / 5)".
    pub fn physics_note(&self) -> String {
        let runs = self.cfg.config.sim.physics_label();
        match &self.trained {
            Some(t) if self.policy.is_some() && t.physics_label() != runs => {
                format!(
                    "physics: {runs} (the policy was trained in {})",
                    t.physics_label()
                )
            }
            Some(_) if self.policy.is_some() => format!("physics: {runs} (as in training)"),
            _ => format!("physics: {runs}"),
        }
    }

    /// The JSON record of `physics_note`: {"physics": label, "trained_physics": label or null}.
    pub fn physics_json(&self) -> (Value, Value) {
        let trained = match (&self.trained, &self.policy) {
            (Some(t), Some(_)) => Value::from(t.physics_label()),
            _ => Value::Null,
        };
        (Value::from(self.cfg.config.sim.physics_label()), trained)
    }
}

fn layer_run_config(b: &mut ConfigBuilder, run_dir: &Path) -> Result<PathBuf> {
    let toml_path = run_dir.join("config.toml");
    if toml_path.is_file() {
        b.layer_file(&toml_path)?;
        return Ok(toml_path);
    }
    let json_path = run_dir.join("config.json");
    if json_path.is_file() {
        let text = std::fs::read_to_string(&json_path)
            .with_context(|| format!("cannot read {}", json_path.display()))?;
        let v: toml::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not valid JSON", json_path.display()))?;
        let as_toml = toml::to_string(&v)
            .with_context(|| format!("{} is not a config", json_path.display()))?;
        b.layer_str(&as_toml, &json_path.display().to_string())?;
        return Ok(json_path);
    }
    bail!(
        "the policy's run directory {} has no config.toml or config.json (written by `orchestrator \
         train`): evaluation needs the configuration the policy was trained with",
        run_dir.display()
    )
}

impl SourceArgs {
    /// The backend to force on the episodes: --backend, else [`EVAL_BACKEND`] unless a --set chose
    /// sim.backend (then None: the config's own).
    fn eval_backend(&self) -> Option<&str> {
        match &self.config.backend {
            Some(b) => Some(b.as_str()),
            None if self
                .config
                .set
                .iter()
                .any(|s| s.trim_start().starts_with("sim.backend")) =>
            {
                None
            }
            None => Some(EVAL_BACKEND),
        }
    }

    /// Resolve config and reference (no Python involved).
    pub fn resolve(&self) -> Result<Source> {
        let Some(policy) = &self.policy else {
            if !self.demonstration {
                bail!("nothing to run: give --policy runs/X/policy.safetensors, or --demonstration for the demonstration replay");
            }
            // The config's own physics (a user's --backend included) is the demonstration's "training"
            // physics: `play` replays it there by default.
            let own = self.config.resolve(None)?.config.sim;
            let mut args = self.config.clone();
            args.backend = self.eval_backend().map(String::from);
            let cfg = args.resolve(None)?;
            let traj = reference_for(&cfg)?;
            return Ok(Source {
                policy: None,
                run_dir: None,
                cfg,
                traj,
                trained: Some(own),
            });
        };
        if !policy.is_file() {
            bail!("policy file not found: {}", policy.display());
        }
        if self.config.config.is_some() || self.config.preset.is_some() {
            bail!(
                "--config/--preset cannot be combined with --policy: the run's own config is used \
                 (--set still applies on top of it)"
            );
        }
        let run_dir = match policy.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut b = ConfigBuilder::new();
        layer_run_config(&mut b, &run_dir)?;
        // The physics that trained the policy: its run config alone, before --set.
        let run_cfg = b.build()?;
        check_run_config(policy, &run_dir, &run_cfg)?;
        let trained = run_cfg.config.sim;
        for s in &self.config.set {
            b.set_arg(s)?;
        }
        if let Some(backend) = self.eval_backend() {
            b.set_arg(&format!("sim.backend={backend:?}"))?;
        }
        let cfg = b.build()?;
        let ref_path = run_dir.join("reference").join("reference.safetensors");
        if !ref_path.is_file() {
            bail!(
                "the policy's run directory {} has no reference/reference.safetensors (the demonstration \
                 the policy was trained on, written by `orchestrator train`)",
                run_dir.display()
            );
        }
        let traj = ReferenceTrajectory::read_safetensors(&ref_path)?;
        Ok(Source {
            policy: (!self.demonstration).then(|| policy.clone()),
            run_dir: Some(run_dir),
            cfg,
            traj,
            trained: Some(trained),
        })
    }
}

/// A policy file names the config it was trained with (its `config_digest`), and the episodes are built
/// from its run directory's config.toml: say so when the two differ. (Policies exported before some
/// config keys existed resolve to another digest for the same training, so this warns rather than
/// refuses; a file that does not load is left to the evaluation, which says what is wrong with it.)
fn check_run_config(policy: &Path, run_dir: &Path, run_cfg: &Resolved) -> Result<()> {
    let Ok(p) = kick_policy::Policy::load(policy) else {
        return Ok(());
    };
    let trained = &p.metadata().config_digest;
    if !trained.is_empty() && *trained != run_cfg.digest() {
        eprintln!(
            "warning: {} was trained with config digest {trained}, but its run directory {} holds \
             config {}: the episodes are built from that config.toml, which may not be the policy's",
            policy.display(),
            run_dir.display(),
            run_cfg.digest()
        );
    }
    Ok(())
}

/// Start Python and call `jax_env.bridge.<function>(reference, config, policy, *args, **kw)`; returns
/// the result as JSON (errors as [`python::call`] maps them).
pub fn call_python(
    src: &Source,
    function: &str,
    args: &[Value],
    kwargs: &serde_json::Map<String, Value>,
) -> Result<Value> {
    let root = crate::paths::project_root();
    let env = python::ensure_env(&root)?;
    python::start(&env, &root)?;
    python::allow_warp_for(&src.cfg.config.sim)?;
    let value = Python::attach(|py| -> Result<Value, python::PythonError> {
        let reference = reference_to_py(py, &src.traj)?;
        let config = json_to_py(py, &src.cfg.to_json())?;
        let policy = src
            .policy
            .as_ref()
            .map(|p| p.to_string_lossy().into_owned());
        let Ok(policy) = policy.into_pyobject(py); // converting an Option<String> cannot fail
        let mut call_args: Vec<Bound<'_, PyAny>> = vec![reference, config, policy.into_any()];
        for a in args {
            call_args.push(json_to_py(py, &a.to_string())?);
        }
        let kw = PyDict::new(py);
        for (k, v) in kwargs {
            kw.set_item(k, json_to_py(py, &v.to_string())?)?;
        }
        let tuple = pyo3::types::PyTuple::new(py, call_args)?;
        python::call_json(py, function, tuple, Some(&kw))
    })?;
    Ok(value)
}
