//! `orchestrator tune-kick`: multi-objective optimisation of the kick-engine parameters (Optuna's
//! TPE) against batched MuJoCo C replays of the planned kicks, as the Bit-Bots tuned this engine.
//!
//! Rust owns the loop: it asks the study (`jax_env.evaluation.tuning`: Optuna, its trials kept in the run
//! directory) for a batch of parameter sets, plans each with `kick_engine` (a set the engine or the
//! IK rejects is a failed trial with its reason), hands the batch's references to one batched
//! replay (nominal + pushed draws on all CPU threads), and after the study computes the Pareto
//! front, chooses a kick, checks it again (more pushes, and in the MJX env that training uses) and
//! writes it as a kick-parameter file that `reference` and `train` read.

use crate::config::{project_path, Resolved};
use crate::inputs::ConfigArgs;
use crate::plot::{front_png, TrialPoint};
use crate::python::{self, json_to_py, py_to_json, reference_to_py};
use anyhow::{bail, Context, Result};
use kick_engine::engine::KickGoal;
use kick_engine::model::RobotModel;
use kick_engine::params::KickParams;
use kick_engine::reference::{generate, ReferenceTrajectory, SamplingOptions};
use pyo3::prelude::*;
use serde::Deserialize;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `orchestrator tune-kick`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Search space (TOML): the base parameter file, the parameters to vary and their ranges, the
    /// longest kick allowed (configs/tuning/kick_space.toml explains each key).
    #[arg(long, default_value = "configs/tuning/kick_space.toml")]
    pub space: String,
    /// Run directory. Receives trials.jsonl (the study's finished trials; resumable), trials.csv (every trial's
    /// parameters and measures), front.csv and front.png (the Pareto front), kick_params.toml (the
    /// chosen parameters), kick.toml (a config overlay: `train --config <out>/kick.toml`) and
    /// summary.json (the chosen kick's checks).
    #[arg(long)]
    pub out: PathBuf,
    /// Finished trials the study should hold; a resumed study continues up to this number.
    #[arg(long, default_value_t = 2000)]
    pub trials: usize,
    /// Trials asked for and replayed together (one batched rollout).
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Pushed replays per trial besides the nominal one; the pushes (force --push-force for 1/3 s,
    /// random time during the kick and random direction, as in `eval --push`) enter the instability.
    #[arg(long, default_value_t = 2)]
    pub pushes: usize,
    /// Force of those pushes [N]. 10 N for 1/3 s is an impulse of 3.3 N s (0.45 m/s on the 7.4 kg
    /// robot); at 30 N (the push test's usual force) no open-loop kick of the default space stood,
    /// so every trial fell in its pushes and they told the study nothing.
    #[arg(long, default_value_t = 10.0)]
    pub push_force: f64,
    /// Apply those pushes on the first physics substep of each control step only, as the thesis
    /// code did (its push test: 1/8 of the impulse, 30 N -> 1.25 N s). A robot that just stands falls
    /// under 20 of 20 sustained 30 N pushes, but under none of these (BENCHMARKS.md).
    #[arg(long)]
    pub thesis_push: bool,
    /// How far each pushed replay also moves the ball from its place (uniform in a disc) [m]: the
    /// ball distance objective is the least over the replays, so a kick whose distance hangs on the
    /// exact contact (as it does between MuJoCo C and the float32 MJX env) scores low.
    #[arg(long, default_value_t = 0.01)]
    pub ball_jitter: f64,
    /// Optuna sampler: "nsga2" (NSGA-II, one generation per batch of --batch trials) or "tpe"
    /// (multi-objective TPE, multivariate). Measured on the default space (BENCHMARKS.md), TPE found
    /// standing kicks early and then drifted away from them (its multi-objective "good" set weighs only
    /// the few front trials); NSGA-II raised the share of standing kicks generation by generation.
    #[arg(long, default_value = "nsga2", value_parser = ["tpe", "nsga2"])]
    pub sampler: String,
    /// Seed of the sampler and of the push draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// CPU threads of the replays (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Largest launch-direction error of the chosen kick [deg].
    #[arg(long, default_value_t = 5.0)]
    pub max_direction_error: f64,
    /// Ball distance the chosen kick should reach [m]: among the standing kicks within the direction
    /// error that reach it, the steadiest is chosen; if none does, the farthest standing one.
    #[arg(long, default_value_t = 1.0)]
    pub min_ball: f64,
    /// Pushed episodes of the chosen kick's final check in MuJoCo C (push test, --push-force).
    #[arg(long, default_value_t = 20)]
    pub verify_pushes: usize,
    /// Screen this many of the leading candidates (in the order of the choice) with
    /// --verify-pushes pushed replays each (own push draws, not those of the final check) and
    /// prefer the ones that fell least: a study's few pushes per trial rank standing kicks mostly
    /// by luck. 0 = no screening.
    #[arg(long, default_value_t = 0)]
    pub push_candidates: usize,
    /// Replay this many of the leading candidates (in the order of the choice) in the MJX env that
    /// training uses, and choose among them by their MJX replays (each costs an XLA compile, about a
    /// minute on a CPU): float32 MJX and MuJoCo C part ways where a kick is marginal.
    #[arg(long, default_value_t = 3)]
    pub mjx_candidates: usize,
    /// Skip the MJX replays (the choice then rests on the MuJoCo C replays alone).
    #[arg(long)]
    pub no_mjx_check: bool,
    /// Continue the study in --out (its finished trials are kept; the trials of a batch that was
    /// interrupted before its replay ended are drawn anew).
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Delete --out first and start a new study.
    #[arg(long)]
    pub force: bool,
}

/// The search-space file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Space {
    base: String,
    max_duration: f64,
    #[serde(default)]
    startup_trials: Option<usize>,
    search: BTreeMap<String, [f64; 2]>,
}

/// The goal parameter a space may search besides the engine's.
const GOAL_SPEED: &str = "speed";

fn load_space(path: &Path) -> Result<(Space, KickParams, String)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read search space {}", path.display()))?;
    let space: Space = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("search space {}: {}", path.display(), e.message()))?;
    let base = KickParams::load(project_path(&space.base))
        .with_context(|| format!("search space {}: base parameters", path.display()))?;
    let known = KickParams::numeric_names();
    if space.search.is_empty() {
        bail!(
            "search space {}: [search] lists no parameter",
            path.display()
        );
    }
    for (name, [lo, hi]) in &space.search {
        if name != GOAL_SPEED && !known.contains(name) {
            bail!(
                "search space {}: '{name}' is not a numeric kick parameter (known: {}, and {GOAL_SPEED})",
                path.display(),
                known.join(", ")
            );
        }
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            bail!(
                "search space {}: {name} = [{lo}, {hi}] must be two finite numbers, low < high",
                path.display()
            );
        }
    }
    if !(space.max_duration.is_finite() && space.max_duration > 0.0) {
        bail!(
            "search space {}: max_duration = {} must be a positive number of seconds",
            path.display(),
            space.max_duration
        );
    }
    Ok((space, base, text))
}

/// A trial's kick: parameters and goal from the sampled values.
fn trial_kick(
    base: &KickParams,
    goal: &KickGoal,
    values: &BTreeMap<String, f64>,
) -> Result<(KickParams, KickGoal)> {
    let mut goal = *goal;
    let mut engine = Vec::new();
    for (k, v) in values {
        if k == GOAL_SPEED {
            goal.speed = *v;
        } else {
            engine.push((k.clone(), *v));
        }
    }
    Ok((base.with_values(&engine)?, goal))
}

/// Everything needed to plan a trial's reference.
struct Planner {
    model: RobotModel,
    opts: SamplingOptions,
    base: KickParams,
    goal: KickGoal,
    max_duration: f64,
}

impl Planner {
    fn plan(&self, values: &BTreeMap<String, f64>) -> Result<ReferenceTrajectory> {
        let (params, goal) = trial_kick(&self.base, &self.goal, values)?;
        let duration: f64 = params.phase_durations().iter().sum();
        if duration > self.max_duration + 1e-9 {
            bail!(
                "the kick lasts {duration:.3} s, longer than max_duration {} s",
                self.max_duration
            );
        }
        Ok(generate(&self.model, &params, &goal, &self.opts)?)
    }
}

/// One finished or failed trial as the study reports it.
#[derive(Debug, Clone)]
struct Trial {
    number: u64,
    state: String,
    base: bool,
    error: Option<String>,
    params: BTreeMap<String, f64>,
    measures: Option<serde_json::Map<String, Value>>,
}

/// The numeric entries of a JSON object (a trial's parameter values).
fn float_map(v: &Value) -> BTreeMap<String, f64> {
    v.as_object()
        .map(|o| {
            o.iter()
                .filter_map(|(k, x)| x.as_f64().map(|f| (k.clone(), f)))
                .collect()
        })
        .unwrap_or_default()
}

impl Trial {
    fn from_json(v: &Value) -> Trial {
        Trial {
            number: v["number"].as_u64().unwrap_or(0),
            state: v["state"].as_str().unwrap_or("").to_string(),
            base: v["base"].as_bool().unwrap_or(false),
            error: v["error"].as_str().map(str::to_string),
            params: float_map(&v["params"]),
            measures: v["measures"].as_object().cloned(),
        }
    }

    fn m(&self, key: &str) -> Option<f64> {
        self.measures.as_ref().and_then(|m| m.get(key)?.as_f64())
    }

    /// (ball distance, instability, direction error) of a complete trial.
    fn objectives(&self) -> Option<[f64; 3]> {
        Some([
            self.m("ball_distance")?,
            self.m("instability")?,
            self.m("direction_error")?,
        ])
    }

    fn point(&self, front: bool) -> Option<TrialPoint> {
        let [ball, instability, direction_error] = self.objectives()?;
        Some(TrialPoint {
            ball,
            instability,
            direction_error,
            front,
        })
    }
}

/// Whether objectives `a` dominate `b` (ball maximised, the other two minimised).
fn dominates(a: &[f64; 3], b: &[f64; 3]) -> bool {
    let no_worse = a[0] >= b[0] && a[1] <= b[1] && a[2] <= b[2];
    let better = a[0] > b[0] || a[1] < b[1] || a[2] < b[2];
    no_worse && better
}

/// Numbers of the trials on the Pareto front.
fn pareto_front(trials: &[Trial]) -> Vec<u64> {
    let objs: Vec<(u64, [f64; 3])> = trials
        .iter()
        .filter_map(|t| t.objectives().map(|o| (t.number, o)))
        .collect();
    objs.iter()
        .filter(|(_, o)| !objs.iter().any(|(_, p)| dominates(p, o)))
        .map(|(n, _)| *n)
        .collect()
}

/// Every complete trial in the order the choice prefers them, each with the rule that placed it:
/// first the trials that stood in every draw, launched the ball within `max_dir` degrees and reached
/// `min_ball`, steadiest first; then the other standing ones within `max_dir`, farthest first; then
/// the rest, steadiest first.
fn ranked(trials: &[Trial], max_dir: f64, min_ball: f64) -> Vec<(u64, String)> {
    let cmp = |a: f64, b: f64| a.partial_cmp(&b).unwrap_or(std::cmp::Ordering::Equal);
    let mut groups: [Vec<(u64, [f64; 3])>; 3] = Default::default();
    for t in trials {
        if let Some(o) = t.objectives() {
            let ok = o[1] < 1.0 && o[2] <= max_dir;
            let g = match (ok, o[0] >= min_ball) {
                (true, true) => 0,
                (true, false) => 1,
                _ => 2,
            };
            groups[g].push((t.number, o));
        }
    }
    groups[0].sort_by(|a, b| cmp(a.1[1], b.1[1]));
    groups[1].sort_by(|a, b| cmp(b.1[0], a.1[0]));
    groups[2].sort_by(|a, b| cmp(a.1[1], b.1[1]));
    let rules = [
        format!("the steadiest kick that stood in every draw, launched within {max_dir} deg and kicked >= {min_ball} m"),
        format!("no standing kick within {max_dir} deg reached {min_ball} m: the farthest standing one within {max_dir} deg"),
        format!("no trial stood in every draw within {max_dir} deg: the steadiest trial"),
    ];
    groups
        .iter()
        .zip(rules)
        .flat_map(|(g, r)| g.iter().map(move |(n, _)| (*n, r.clone())))
        .collect()
}

/// `order` with its first `screened.len()` entries sorted by their falls in the push screening
/// (fewest first) within each of [`ranked`]'s groups (a kick that stood in the study's draws stays
/// ahead of one that did not; ties keep the ranked order); the rest follow unchanged. `screened`
/// holds (trial number, falls) for a prefix of `order`.
fn rerank_by_screening(
    order: &[(u64, String)],
    screened: &[(u64, usize)],
    pushes: usize,
) -> Vec<(u64, String)> {
    let k = screened.len().min(order.len());
    let falls = |n: u64| {
        screened
            .iter()
            .find(|s| s.0 == n)
            .map_or(usize::MAX, |s| s.1)
    };
    // A group is the run of entries with the same rule; its key is where it starts.
    let group = |r: &String| order.iter().position(|o| &o.1 == r).unwrap_or(0);
    let mut head: Vec<(u64, String)> = order[..k].to_vec();
    head.sort_by_key(|(n, r)| (group(r), falls(*n))); // stable: ties stay in ranked order
    for (n, r) in head.iter_mut() {
        *r = format!(
            "{r}; the {k} best so ranked screened with {pushes} pushes each, fewest falls first (this one: {} fell)",
            falls(*n)
        );
    }
    head.extend(order[k..].iter().cloned());
    head
}

/// The trial the choice prefers (the first of [`ranked`]).
#[cfg(test)]
fn choose(trials: &[Trial], max_dir: f64, min_ball: f64) -> Option<(u64, String)> {
    ranked(trials, max_dir, min_ball).into_iter().next()
}

/// Among the MJX checks of the leading candidates (in ranked order), the index to keep: the first
/// that stood in the MJX env, launched within `max_dir` and reached `min_ball` there; else the
/// farthest that stood within `max_dir`; else the first candidate.
fn pick_by_mjx(checks: &[Value], max_dir: f64, min_ball: f64) -> (usize, &'static str) {
    let good = |c: &Value| {
        c["fell"] == Value::Bool(false)
            && c["direction_error"].as_f64().is_some_and(|d| d <= max_dir)
    };
    let ball = |c: &Value| c["ball_distance"].as_f64().unwrap_or(0.0);
    if let Some(i) = checks.iter().position(|c| good(c) && ball(c) >= min_ball) {
        return (i, "the first candidate that also did so in the MJX env");
    }
    let best = checks
        .iter()
        .enumerate()
        .filter(|(_, c)| good(c))
        .max_by(|a, b| {
            ball(a.1)
                .partial_cmp(&ball(b.1))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
    match best {
        Some((i, _)) => (
            i,
            "the candidate that kicked farthest standing in the MJX env",
        ),
        None => (
            0,
            "no candidate stood within the direction error in the MJX env: the first",
        ),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

const MEASURES: [&str; 12] = [
    "ball_distance",
    "mean_ball_distance",
    "nominal_ball_distance",
    "instability",
    "direction_error",
    "end_direction_error",
    "fell",
    "fall_time",
    "pushed_falls",
    "draws",
    "max_tilt_deg",
    "duration",
];

fn trials_csv(
    trials: &[Trial],
    names: &[String],
    front: &[u64],
    chosen: Option<u64>,
    only_front: bool,
) -> String {
    let mut out = String::from("number,state,base,front,chosen");
    for m in MEASURES {
        out += &format!(",{m}");
    }
    for n in names {
        out += &format!(",{n}");
    }
    out += ",error\n";
    for t in trials {
        let on_front = front.contains(&t.number);
        if only_front && !on_front {
            continue;
        }
        out += &format!(
            "{},{},{},{},{}",
            t.number,
            t.state,
            t.base as u8,
            on_front as u8,
            (chosen == Some(t.number)) as u8
        );
        for m in MEASURES {
            let v = t.measures.as_ref().and_then(|x| x.get(m));
            out += &match v {
                Some(Value::Bool(b)) => format!(",{}", *b as u8),
                Some(Value::Number(x)) => format!(",{x}"),
                _ => ",".to_string(),
            };
        }
        for n in names {
            out += &t
                .params
                .get(n)
                .map(|v| format!(",{v}"))
                .unwrap_or_else(|| ",".into());
        }
        out += &format!(",{}\n", csv_field(t.error.as_deref().unwrap_or("")));
    }
    out
}

fn digest(space_text: &str, cfg: &Resolved, args: &Args) -> String {
    let mut h = Sha256::new();
    h.update(space_text.as_bytes());
    h.update(cfg.to_json().as_bytes());
    h.update(
        format!(
            "{} {} {} {} {} {}",
            args.pushes,
            args.push_force,
            args.seed,
            args.ball_jitter,
            args.sampler,
            // NSGA-II's population is the batch; TPE's batches do not change its model.
            if args.sampler == "nsga2" {
                args.batch
            } else {
                0
            }
        )
        .as_bytes(),
    );
    // Only a thesis push changes the digest, so studies made before the option resume as before.
    if args.thesis_push {
        h.update(b" thesis-push");
    }
    format!("{:x}", h.finalize())
}

/// The push mode name of jax_env.env.replay.
fn push_mode(args: &Args) -> &'static str {
    if args.thesis_push {
        "thesis"
    } else {
        "window"
    }
}

fn check_args(a: &Args) -> Result<()> {
    if a.trials == 0 || a.batch == 0 {
        bail!("--trials and --batch must be at least 1");
    }
    if !(a.push_force.is_finite() && a.push_force >= 0.0) {
        bail!("--push-force {} must be a force >= 0 [N]", a.push_force);
    }
    if !(a.max_direction_error.is_finite() && a.max_direction_error >= 0.0) {
        bail!("--max-direction-error must be >= 0 degrees");
    }
    if !(a.ball_jitter.is_finite() && (0.0..=0.1).contains(&a.ball_jitter)) {
        bail!("--ball-jitter {} must be in [0, 0.1] m", a.ball_jitter);
    }
    if !a.min_ball.is_finite() {
        bail!("--min-ball must be a number of metres");
    }
    if a.mjx_candidates == 0 && !a.no_mjx_check {
        bail!("--mjx-candidates must be at least 1 (or pass --no-mjx-check)");
    }
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    Ok(())
}

fn progress_bar(total: u64, done: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30.cyan/blue} {pos}/{len} trials  ETA {eta}  {msg}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    bar.set_position(done);
    bar
}

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    check_args(args)?;
    let cfg = args.config.resolve(None)?;
    let (space, base, space_text) = load_space(&project_path(&args.space))?;
    let k = &cfg.config.kick;
    let model = RobotModel::load_default()?;
    let start = crate::demonstration::start_pose(&model, &k.walkready)?;
    let planner = Planner {
        model,
        opts: SamplingOptions {
            rate_hz: cfg.config.sim.control_hz as f64,
            start,
        },
        base: base.clone(),
        goal: KickGoal {
            ball: k.ball,
            direction: k.direction,
            speed: k.speed,
        },
        max_duration: space.max_duration,
    };
    let names: Vec<String> = space.search.keys().cloned().collect();
    let mut base_values = serde_json::Map::new();
    let base_toml = toml::Value::try_from(&base)?;
    for n in &names {
        let v = if n == GOAL_SPEED {
            Some(k.speed)
        } else {
            base_toml.get(n).and_then(|v| v.as_float())
        };
        if let Some(v) = v {
            base_values.insert(n.clone(), json!(v));
        }
    }

    let mode = if args.resume {
        crate::run_dir::Mode::Resume
    } else if args.force {
        crate::run_dir::Mode::Force
    } else {
        crate::run_dir::Mode::Fresh
    };
    crate::run_dir::check(&args.out, crate::run_dir::Kind::TuneKick, mode)?;
    let env = python::ensure_env(&crate::paths::project_root())?;
    let dig = digest(&space_text, &cfg, args);
    let crate::run_dir::Prepared {
        lock: _lock,
        resumed,
    } = crate::run_dir::prepare(&args.out, crate::run_dir::Kind::TuneKick, mode, &dig, false)?;
    let result = study(
        args,
        &cfg,
        &planner,
        &space,
        &names,
        &base_values,
        &env,
        &dig,
    );
    if let Err(e) = &result {
        // A new study that finished no trial leaves nothing worth keeping.
        if !resumed && !has_finished_trial(&args.out) {
            let _ = std::fs::remove_dir_all(&args.out);
        }
        return Err(anyhow::anyhow!("{e:#}"));
    }
    result
}

/// Whether the study log in `dir` holds a replayed trial (then the directory is worth keeping).
fn has_finished_trial(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("trials.jsonl"))
        .map(|s| s.contains("\"state\": \"complete\""))
        .unwrap_or(false)
}

#[allow(clippy::too_many_arguments)]
fn study(
    args: &Args,
    cfg: &Resolved,
    planner: &Planner,
    space: &Space,
    names: &[String],
    base_values: &serde_json::Map<String, Value>,
    env: &python::PythonEnv,
    dig: &str,
) -> Result<()> {
    let out = &args.out;
    kick_engine::atomic::write_atomic(&out.join("config.digest"), dig.as_bytes())?;
    kick_engine::atomic::write_atomic(&out.join("config.toml"), cfg.to_toml().as_bytes())?;
    python::start(env, &crate::paths::project_root())?;
    crate::interrupt::install("stopping after this batch; its finished trials are kept");
    let t0 = Instant::now();
    let space_json = json!({
        "search": space.search,
        "base_values": base_values,
        "startup_trials": space.startup_trials.unwrap_or(32),
    });
    Python::attach(|py| -> Result<()> {
        let pyerr = |e: PyErr| anyhow::Error::from(python::python_error(py, "tune-kick", &e));
        let kw = pyo3::types::PyDict::new(py);
        kw.set_item("seed", args.seed).map_err(pyerr)?;
        kw.set_item("pushes", args.pushes).map_err(pyerr)?;
        kw.set_item("push_force", args.push_force).map_err(pyerr)?;
        kw.set_item("push_mode", push_mode(args)).map_err(pyerr)?;
        kw.set_item("threads", args.threads).map_err(pyerr)?;
        kw.set_item("ball_jitter", args.ball_jitter)
            .map_err(pyerr)?;
        kw.set_item("sampler", &args.sampler).map_err(pyerr)?;
        kw.set_item("population", args.batch).map_err(pyerr)?;
        let study = python::call(
            py,
            "tune_study",
            (
                json_to_py(py, &cfg.to_json()).map_err(pyerr)?,
                json_to_py(py, &space_json.to_string()).map_err(pyerr)?,
                out.join("trials.jsonl").to_string_lossy().into_owned(),
            ),
            Some(&kw),
        )?;
        let all_trials = |py: Python<'_>| -> Result<Vec<Trial>> {
            let v = study.call_method0("trials").map_err(pyerr)?;
            let v: Value = serde_json::from_str(&py_to_json(py, &v).map_err(pyerr)?)?;
            Ok(v.as_array()
                .map(|a| a.iter().map(Trial::from_json).collect())
                .unwrap_or_default())
        };
        let count = |ts: &[Trial]| ts.iter().filter(|t| t.state != "running").count();
        let mut trials = all_trials(py)?;
        let mut done = count(&trials);
        let bar = progress_bar(args.trials as u64, done.min(args.trials) as u64);
        let visible = !bar.is_hidden();
        let mut last_line = Instant::now();
        let mut secs = [0.0f64; 3]; // ask, plan, replay
        while done < args.trials && !crate::interrupt::requested() {
            let n = args.batch.min(args.trials - done);
            let t_ask = Instant::now();
            let asked = study.call_method1("ask", (n,)).map_err(pyerr)?;
            let asked: Value = serde_json::from_str(&py_to_json(py, &asked).map_err(pyerr)?)?;
            let mut numbers = Vec::new();
            let refs = pyo3::types::PyList::empty(py);
            let t_plan = Instant::now();
            secs[0] += (t_plan - t_ask).as_secs_f64();
            for a in asked.as_array().into_iter().flatten() {
                let number = a["number"].as_u64().unwrap_or(0);
                let values = float_map(&a["params"]);
                match planner.plan(&values) {
                    Ok(traj) => {
                        refs.append(reference_to_py(py, &traj)?).map_err(pyerr)?;
                        numbers.push(number);
                    }
                    Err(e) => {
                        study
                            .call_method1("fail", (number, format!("{e:#}")))
                            .map_err(pyerr)?;
                    }
                }
            }
            let t_replay = Instant::now();
            secs[1] += (t_replay - t_plan).as_secs_f64();
            if !numbers.is_empty() {
                study
                    .call_method1("replay", (numbers.clone(), refs))
                    .map_err(pyerr)?;
            }
            secs[2] += t_replay.elapsed().as_secs_f64();
            trials = all_trials(py)?;
            done = count(&trials);
            // The table after every batch: an interrupted or crashed study keeps it up to date.
            let front = pareto_front(&trials);
            kick_engine::atomic::write_atomic(
                &out.join("trials.csv"),
                trials_csv(&trials, names, &front, None, false).as_bytes(),
            )?;
            let msg = batch_message(&trials, args.max_direction_error);
            bar.set_position(done.min(args.trials) as u64);
            bar.set_message(msg.clone());
            if !visible && (last_line.elapsed().as_secs_f64() > 10.0 || done >= args.trials) {
                eprintln!("trials {done}/{}  {msg}", args.trials);
                last_line = Instant::now();
            }
        }
        bar.finish_and_clear();
        let interrupted = done < args.trials;
        let study_s = t0.elapsed().as_secs_f64();
        let timing = json!({"total": study_s, "ask": secs[0], "plan": secs[1], "replay": secs[2]});
        finish(
            py,
            args,
            cfg,
            planner,
            names,
            &study,
            &trials,
            interrupted,
            timing,
        )
    })
}

fn batch_message(trials: &[Trial], max_dir: f64) -> String {
    let standing: Vec<&Trial> = trials
        .iter()
        .filter(|t| t.objectives().is_some_and(|o| o[1] < 1.0))
        .collect();
    let best = standing
        .iter()
        .filter(|t| t.m("direction_error").is_some_and(|d| d <= max_dir))
        .filter_map(|t| t.m("ball_distance"))
        .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
    let failed = trials.iter().filter(|t| t.state == "fail").count();
    match best {
        Some(b) => format!(
            "{} standing, {failed} rejected; farthest standing within {max_dir} deg: {b:.2} m",
            standing.len()
        ),
        None => format!("{} standing, {failed} rejected", standing.len()),
    }
}

#[allow(clippy::too_many_arguments)]
fn finish(
    py: Python<'_>,
    args: &Args,
    cfg: &Resolved,
    planner: &Planner,
    names: &[String],
    study: &Bound<'_, PyAny>,
    trials: &[Trial],
    interrupted: bool,
    timing: Value,
) -> Result<()> {
    let study_s = timing["total"].as_f64().unwrap_or(0.0);
    let pyerr = |e: PyErr| anyhow::Error::from(python::python_error(py, "tune-kick", &e));
    let out = &args.out;
    if !trials.iter().any(|t| t.state == "complete") {
        let first = trials
            .iter()
            .find_map(|t| t.error.clone())
            .unwrap_or_default();
        bail!(
            "no trial could be replayed: all {} were rejected before the physics (the first: {first}); \
             widen the search space or max_duration",
            trials.len()
        );
    }
    let front = pareto_front(trials);
    let mut order = ranked(trials, args.max_direction_error, args.min_ball);
    // The push screening of the leading candidates: its draws come from another seed than the final
    // check's, so the check stays an independent measure of the kick chosen.
    let mut screening: Vec<Value> = Vec::new();
    let k = args.push_candidates.min(order.len());
    if k > 0 {
        eprintln!(
            "screening the {k} leading candidates with {} pushes each (MuJoCo C)",
            args.verify_pushes
        );
        let mut screened = Vec::new();
        for (n, _) in order.iter().take(k) {
            let t = trials
                .iter()
                .find(|t| t.number == *n)
                .expect("ranked trial exists");
            let reference = reference_to_py(py, &planner.plan(&t.params)?)?;
            let v = study
                .call_method1(
                    "verify",
                    (
                        reference,
                        args.verify_pushes,
                        args.push_force,
                        args.seed.wrapping_add(1),
                    ),
                )
                .map_err(pyerr)?;
            let v: Value = serde_json::from_str(&py_to_json(py, &v).map_err(pyerr)?)?;
            let pushed = v["push"]["falls"]
                .as_u64()
                .context("the screening replay returned no fall count")?;
            let falls = pushed as usize + usize::from(v["nominal"]["fell"] == Value::Bool(true));
            screened.push((*n, falls));
            screening.push(json!({"number": n, "falls": falls, "ball_distance": v["nominal"]["ball_distance"]}));
        }
        order = rerank_by_screening(&order, &screened, args.verify_pushes);
    }
    // The leading candidates in the MJX env of training: float32 MJX and float64 MuJoCo C part ways
    // where a kick is marginal, and training sees MJX.
    let mut mjx_checks: Vec<Value> = Vec::new();
    let k = if args.no_mjx_check {
        0
    } else {
        args.mjx_candidates.min(order.len())
    };
    for (i, (n, _)) in order.iter().take(k).enumerate() {
        let t = trials
            .iter()
            .find(|t| t.number == *n)
            .expect("ranked trial exists");
        eprintln!(
            "checking candidate {}/{k} (trial {n}) in the MJX env (XLA compile; about a minute on a CPU)",
            i + 1
        );
        let reference = reference_to_py(py, &planner.plan(&t.params)?)?;
        let config = json_to_py(py, &cfg.to_json()).map_err(pyerr)?;
        let mut v = python::call_json(py, "tune_mjx_check", (reference, config), None)?;
        v["number"] = json!(n);
        mjx_checks.push(v);
    }
    let (pick, mjx_rule) = if mjx_checks.is_empty() {
        (0, "")
    } else {
        pick_by_mjx(&mjx_checks, args.max_direction_error, args.min_ball)
    };
    let chosen = order.get(pick).map(|(n, r)| {
        let rule = if mjx_rule.is_empty() {
            r.clone()
        } else {
            format!("{r}; of the {k} best so ranked, {mjx_rule}")
        };
        (*n, rule)
    });
    let chosen_n = chosen.as_ref().map(|c| c.0);
    kick_engine::atomic::write_atomic(
        &out.join("trials.csv"),
        trials_csv(trials, names, &front, chosen_n, false).as_bytes(),
    )?;
    kick_engine::atomic::write_atomic(
        &out.join("front.csv"),
        trials_csv(trials, names, &front, chosen_n, true).as_bytes(),
    )?;
    let points: Vec<TrialPoint> = trials
        .iter()
        .filter_map(|t| t.point(front.contains(&t.number)))
        .collect();
    let base_pt = trials.iter().find(|t| t.base).and_then(|t| t.point(false));
    let chosen_t = chosen_n.and_then(|n| trials.iter().find(|t| t.number == n));
    let chosen_pt = chosen_t.and_then(|t| t.point(front.contains(&t.number)));
    front_png(&points, base_pt, chosen_pt, &out.join("front.png"))?;

    let complete = trials.iter().filter(|t| t.state == "complete").count();
    let failed = trials.iter().filter(|t| t.state == "fail").count();
    let mut summary = json!({
        "trials": {"complete": complete, "failed": failed, "front": front.len()},
        "interrupted": interrupted,
        "seconds": timing,
        "pushes_per_trial": args.pushes,
        "push_force": args.push_force,
        "push_mode": push_mode(args),
        "base": trials.iter().find(|t| t.base).map(|t| json!({"number": t.number, "measures": t.measures})),
    });
    let (number, rule) = chosen.clone().expect("a complete trial exists");
    let t = chosen_t.expect("chosen trial exists");
    let (params, goal) = trial_kick(&planner.base, &planner.goal, &t.params)?;
    let traj = planner.plan(&t.params)?;
    let header = format!(
        "# Kick-engine parameters chosen by `orchestrator tune-kick` (study {}, trial {number}).\n\
         # Rule: {rule}.\n\
         # Measured in MuJoCo C: ball {:.3} m, launch direction error {:.1} deg, instability {:.3}\n\
         # (< 1: no fall in {} replays), kick duration {:.3} s. Use it with kick.speed = {} (kick.toml).\n\n",
        out.display(),
        t.m("ball_distance").unwrap_or(f64::NAN),
        t.m("direction_error").unwrap_or(f64::NAN),
        t.m("instability").unwrap_or(f64::NAN),
        t.m("draws").unwrap_or(0.0),
        traj.meta.duration,
        goal.speed
    );
    let params_path = out.join("kick_params.toml");
    kick_engine::atomic::write_atomic(&params_path, (header + &params.to_toml()).as_bytes())?;
    let abs = std::fs::canonicalize(&params_path).unwrap_or(params_path.clone());
    let overlay = format!(
        "# Config overlay of the kick chosen by `orchestrator tune-kick` (trial {number}):\n\
         #   orchestrator train --config {0}/kick.toml   (or reference --kick-params ... --speed ...)\n\
         [kick]\nparams = {1:?}\nspeed = {2}\n",
        out.display(),
        abs.display().to_string(),
        goal.speed
    );
    kick_engine::atomic::write_atomic(&out.join("kick.toml"), overlay.as_bytes())?;

    // The chosen kick again: more pushed replays (MuJoCo C), then the MJX env of training.
    let reference = reference_to_py(py, &traj)?;
    let verify = study
        .call_method1(
            "verify",
            (reference, args.verify_pushes, args.push_force, args.seed),
        )
        .map_err(pyerr)?;
    let verify: Value = serde_json::from_str(&py_to_json(py, &verify).map_err(pyerr)?)?;
    let mjx = mjx_checks.get(pick).cloned().unwrap_or(Value::Null);
    summary["mjx_candidates"] = json!(mjx_checks);
    summary["push_screening"] = json!(screening);
    summary["chosen"] = json!({
        "number": number, "rule": rule, "params": t.params, "measures": t.measures,
        "on_front": front.contains(&number),
        "duration": traj.meta.duration, "speed": goal.speed,
        "mujoco_check": verify, "mjx_check": mjx,
        "kick_params": params_path, "config_overlay": out.join("kick.toml"),
    });
    kick_engine::atomic::write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    print_summary(
        args,
        &summary,
        complete,
        failed,
        front.len(),
        interrupted,
        study_s,
    );
    Ok(())
}

fn print_summary(
    args: &Args,
    s: &Value,
    complete: usize,
    failed: usize,
    front: usize,
    interrupted: bool,
    study_s: f64,
) {
    let c = &s["chosen"];
    let f = |v: &Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.3}"));
    println!(
        "{complete} trials replayed, {failed} rejected, {front} on the Pareto front ({study_s:.0} s{})",
        if interrupted { "; interrupted" } else { "" }
    );
    if let Some(b) = s["base"].as_object() {
        let m = &b["measures"];
        println!(
            "base parameters   ball {} m, direction error {} deg, fell {}",
            f(&m["ball_distance"]),
            f(&m["direction_error"]),
            m["fell"]
        );
    }
    let m = &c["measures"];
    println!(
        "chosen trial {}    ball {} m, direction error {} deg, instability {} ({})",
        c["number"],
        f(&m["ball_distance"]),
        f(&m["direction_error"]),
        f(&m["instability"]),
        c["rule"].as_str().unwrap_or("")
    );
    let v = &c["mujoco_check"];
    println!(
        "check (MuJoCo C)  nominal: fell {}, ball {} m; {} N {}pushes: {} of {} fell",
        v["nominal"]["fell"],
        f(&v["nominal"]["ball_distance"]),
        v["push"]["force"],
        if v["push"]["mode"] == "thesis" {
            "thesis "
        } else {
            ""
        },
        v["push"]["falls"],
        v["push"]["episodes"]
    );
    if !c["mjx_check"].is_null() {
        println!(
            "check (MJX env)   fell {}, ball {} m, direction error {} deg",
            c["mjx_check"]["fell"],
            f(&c["mjx_check"]["ball_distance"]),
            f(&c["mjx_check"]["direction_error"])
        );
    }
    println!(
        "wrote {0}/kick_params.toml and {0}/kick.toml (train --config {0}/kick.toml), front.png, front.csv, trials.csv, summary.json",
        args.out.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(number: u64, ball: f64, instability: f64, dir: f64) -> Trial {
        let measures =
            json!({"ball_distance": ball, "instability": instability, "direction_error": dir});
        Trial {
            number,
            state: "complete".into(),
            base: false,
            error: None,
            params: BTreeMap::new(),
            measures: measures.as_object().cloned(),
        }
    }

    #[test]
    fn the_front_keeps_exactly_the_non_dominated_trials() {
        let ts = vec![
            trial(0, 1.0, 0.5, 3.0),
            trial(1, 0.8, 0.6, 4.0), // dominated by 0
            trial(2, 1.2, 2.1, 1.0), // farther and straighter, falls: on the front
            trial(3, 0.5, 0.1, 10.0),
            trial(4, 1.0, 0.5, 3.0), // equal to 0: neither dominates
            Trial {
                state: "fail".into(),
                measures: None,
                ..trial(5, 9.0, 0.0, 0.0)
            },
        ];
        let mut f = pareto_front(&ts);
        f.sort();
        assert_eq!(f, vec![0, 2, 3, 4]);
    }

    #[test]
    fn the_choice_prefers_standing_straight_far_kicks_then_relaxes() {
        let ts = vec![
            trial(0, 1.3, 1.2, 1.0), // falls
            trial(1, 1.1, 0.4, 2.0),
            trial(2, 1.05, 0.2, 4.0), // steadiest of the standing >= 1 m within 5 deg
            trial(3, 1.5, 0.1, 9.0),  // too crooked
            trial(4, 0.7, 0.05, 1.0),
        ];
        assert_eq!(choose(&ts, 5.0, 1.0).unwrap().0, 2);
        // Nobody reaches 2 m: the farthest standing kick within 5 deg.
        assert_eq!(choose(&ts, 5.0, 2.0).unwrap().0, 1);
        // Nothing stands within 0.5 deg: the steadiest trial overall.
        assert_eq!(choose(&ts, 0.5, 1.0).unwrap().0, 4);
        assert!(choose(&[], 5.0, 1.0).is_none());
    }

    #[test]
    fn the_mjx_replays_decide_among_the_candidates() {
        let c = |fell: bool, ball: f64, dir: f64| json!({"fell": fell, "ball_distance": ball, "direction_error": dir});
        // The first candidate falls in MJX, the second kicks 1.1 m straight: the second.
        let checks = [c(true, 1.5, 1.0), c(false, 1.1, 2.0), c(false, 1.3, 3.0)];
        assert_eq!(pick_by_mjx(&checks, 5.0, 1.0).0, 1);
        // Nobody reaches 2 m: the farthest standing straight one.
        assert_eq!(pick_by_mjx(&checks, 5.0, 2.0).0, 2);
        // A crooked kick does not count; none left: the first.
        assert_eq!(
            pick_by_mjx(&[c(false, 1.2, 9.0), c(true, 1.0, 1.0)], 5.0, 1.0).0,
            0
        );
        // No launch at all (direction null) does not count either.
        let none = json!({"fell": false, "ball_distance": 0.0, "direction_error": null});
        assert_eq!(pick_by_mjx(&[c(true, 0.5, 1.0), none], 5.0, 1.0).0, 0);
    }

    #[test]
    fn the_push_screening_reorders_only_the_screened_candidates() {
        let order: Vec<(u64, String)> = [7, 3, 9, 1, 5].iter().map(|n| (*n, "r".into())).collect();
        // 7 fell 4 times, 3 once, 9 once (ties keep the ranked order: 3 before 9); 1 and 5 unscreened.
        let out = rerank_by_screening(&order, &[(7, 4), (3, 1), (9, 1)], 20);
        let numbers: Vec<u64> = out.iter().map(|o| o.0).collect();
        assert_eq!(numbers, vec![3, 9, 7, 1, 5]);
        assert!(
            out[0].1.contains("the 3 best") && out[0].1.contains("this one: 1 fell"),
            "{}",
            out[0].1
        );
        assert!(out[2].1.contains("this one: 4 fell"), "{}", out[2].1);
        assert_eq!(out[3].1, "r");
        // No screening: the order as it was.
        assert_eq!(rerank_by_screening(&order, &[], 20), order);
        // A kick of a later group (it fell in the study's draws) stays behind, however few screening
        // falls it has.
        let mixed: Vec<(u64, String)> = vec![(1, "a".into()), (2, "a".into()), (3, "b".into())];
        let out = rerank_by_screening(&mixed, &[(1, 5), (2, 3), (3, 0)], 20);
        assert_eq!(out.iter().map(|o| o.0).collect::<Vec<_>>(), vec![2, 1, 3]);
    }

    #[test]
    fn csv_fields_with_commas_or_quotes_are_quoted() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"no\""), "\"say \"\"no\"\"\"");
    }

    #[test]
    fn trial_values_reach_the_engine_parameters_and_the_goal() {
        let base = KickParams::thesis();
        let goal = KickGoal::thesis();
        let values: BTreeMap<String, f64> =
            [("kick_time".to_string(), 0.2), ("speed".to_string(), 1.5)].into();
        let (p, g) = trial_kick(&base, &goal, &values).unwrap();
        assert_eq!((p.kick_time, g.speed), (0.2, 1.5));
        assert_eq!(p.foot_rise, base.foot_rise);
        assert_eq!(g.ball, goal.ball);
    }
}
