//! The study loop of `tune-kick`: Rust asks the Optuna study (`jax_env.evaluation.tuning`, its
//! trials kept in the run directory) for a batch of parameter sets, plans each with `kick_engine`,
//! hands the batch's references to one batched MuJoCo C replay, and at the end screens, chooses,
//! checks and writes the kick (`choice` decides, `output` writes).

use super::choice::{
    pareto_front, pick_by_mjx, ranked, rerank_by_screening, Asked, Check, MjxCheck, Trial,
};
use super::output::{batch_message, print_summary, trials_csv, Outcome};
use super::space::{load_space, trial_kick, Planner, Space, GOAL_SPEED};
use crate::config::{project_path, Resolved};
use crate::plot::{front_png, TrialPoint};
use crate::python::{self, json_to_py, py_to_json, reference_to_py};
use anyhow::{bail, Result};
use kick_engine::engine::KickGoal;
use kick_engine::model::RobotModel;
use kick_engine::reference::SamplingOptions;
use pyo3::prelude::*;
use serde::de::DeserializeOwned;
use serde_json::{json, Value};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The study's settings: `orchestrator tune-kick`'s arguments besides the config.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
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

fn digest(space_text: &str, cfg: &Resolved, args: &StudyArgs) -> String {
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
fn push_mode(args: &StudyArgs) -> &'static str {
    if args.thesis_push {
        "thesis"
    } else {
        "window"
    }
}

fn check_args(a: &StudyArgs) -> Result<()> {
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

/// A Python result as the typed value it must be.
fn typed<T: DeserializeOwned>(py: Python<'_>, v: &Bound<'_, PyAny>, what: &str) -> Result<T> {
    let text = py_to_json(py, v)
        .map_err(|e| anyhow::Error::from(python::python_error(py, "tune-kick", &e)))?;
    serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("the study's {what} is malformed: {e}"))
}

/// Runs (or resumes) the study in `args.out` with the resolved config `cfg`, then chooses, checks and
/// writes the kick.
pub fn run(cfg: &Resolved, args: &StudyArgs) -> Result<()> {
    check_args(args)?;
    let (space, base, space_text) = load_space(&project_path(&args.space))?;
    let k = &cfg.config.kick;
    let model = RobotModel::load_default()?;
    let start = crate::demonstration::start_pose(&model, k.walkready.as_str())?;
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
    let dig = digest(&space_text, cfg, args);
    let crate::run_dir::Prepared {
        lock: _lock,
        resumed,
    } = crate::run_dir::prepare(&args.out, crate::run_dir::Kind::TuneKick, mode, &dig, false)?;
    let result = study(
        args,
        cfg,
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
    args: &StudyArgs,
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
            typed(
                py,
                &study.call_method0("trials").map_err(pyerr)?,
                "trial list",
            )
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
            let asked: Vec<Asked> = typed(
                py,
                &study.call_method1("ask", (n,)).map_err(pyerr)?,
                "asked trials",
            )?;
            let mut numbers = Vec::new();
            let refs = pyo3::types::PyList::empty(py);
            let t_plan = Instant::now();
            secs[0] += (t_plan - t_ask).as_secs_f64();
            for Asked { number, params } in asked {
                match planner.plan(&params) {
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

#[allow(clippy::too_many_arguments)]
fn finish(
    py: Python<'_>,
    args: &StudyArgs,
    cfg: &Resolved,
    planner: &Planner,
    names: &[String],
    study: &Bound<'_, PyAny>,
    trials: &[Trial],
    interrupted: bool,
    timing: Value,
) -> Result<()> {
    let study_s = timing["total"].as_f64().unwrap_or(0.0); // set just above, by `study`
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
    let mut screening = Vec::new();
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
            let v: Check = typed(py, &v, "screening replay")?;
            screened.push((*n, v.falls()));
            screening.push(
                json!({"number": n, "falls": v.falls(), "ball_distance": v.nominal.ball_distance}),
            );
        }
        order = rerank_by_screening(&order, &screened, args.verify_pushes);
    }
    // The leading candidates in the MJX env of training: float32 MJX and float64 MuJoCo C part ways
    // where a kick is marginal, and training sees MJX.
    let mut mjx_checks: Vec<MjxCheck> = Vec::new();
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
        let v = python::call_json(py, "tune_mjx_check", (reference, config), None)?;
        let mut v: MjxCheck = serde_json::from_value(v)
            .map_err(|e| anyhow::anyhow!("the study's MJX check is malformed: {e}"))?;
        v.number = Some(*n);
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
    let verify: Check = typed(py, &verify, "check of the chosen kick")?;
    let mjx = mjx_checks.get(pick).cloned();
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
    print_summary(&Outcome {
        chosen: t,
        rule: &rule,
        base: trials.iter().find(|t| t.base),
        check: &verify,
        mjx: mjx.as_ref(),
        counts: (complete, failed, front.len()),
        interrupted,
        study_s,
        out,
    });
    Ok(())
}
