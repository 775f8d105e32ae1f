//! A training run as `orchestrator train` drives it: the run directory (new, overwritten or resumed),
//! the demonstration a resume goes on with, `jax_env`'s Brax PPO through pyo3 with a progress bar and
//! ETA, Ctrl-C as a checkpoint, and the summary, plots and policy at the end.

use crate::config::Resolved;
use crate::python::{self, json_to_py, reference_to_py};
use crate::run_dir::{self, Mode};
use anyhow::Result;
use kick_engine::atomic::write_atomic;
use pyo3::prelude::*;
use pyo3::types::{PyCFunction, PyDict, PyTuple};
use std::path::Path;
use std::sync::Arc;

/// What `train` takes besides the config and the demonstration.
pub struct TrainOptions {
    /// Episodes of the final evaluation (default: the periodic evaluations').
    pub eval_episodes: Option<u32>,
    /// Local accelerators to spread the envs over (default: all).
    pub devices: Option<u32>,
    /// Overwrite a run directory, or resume one whose config or demonstration changed.
    pub force: bool,
}

/// Trains in `dir` (new, overwritten or resumed per `mode`) to the config's step count, writes the
/// summary, the plots and the policy, and prints the summary. A failed new run leaves nothing behind;
/// a failed resumed one keeps its last good checkpoint.
pub fn train(
    dir: &Path,
    mode: Mode,
    cfg: &Resolved,
    traj: kick_engine::reference::ReferenceTrajectory,
    opts: &TrainOptions,
) -> Result<()> {
    // A folder that is not this run's is refused before minutes of setup; the Python environment is
    // checked before the run directory exists.
    run_dir::check(dir, run_dir::Kind::Train, mode)?;
    let root = crate::paths::project_root();
    let env = python::ensure_env(&root)?;
    python::start(&env, &root)?;
    python::allow_warp_for(&cfg.config.sim)?;
    let run_dir::Prepared {
        lock: _lock,
        resumed,
    } = run_dir::prepare(dir, run_dir::Kind::Train, mode, &cfg.digest(), opts.force)?;
    if let Some(step) = resumed
        .then(|| finished(dir, cfg.config.ppo.num_timesteps))
        .flatten()
    {
        // Keep summary.json, the plots and the policy as they are (no retraining, no re-evaluation).
        println!(
            "{} is complete ({step} steps); nothing to resume. Its policy: {}",
            dir.display(),
            dir.join("policy.safetensors").display()
        );
        return Ok(());
    }
    let traj = if resumed {
        own_reference(dir, traj, opts.force)?
    } else {
        traj
    };
    let result = train_in(dir, cfg, &traj, resumed, opts);
    if let Err(e) = &result {
        if !resumed && !run_dir::has_checkpoint(dir) {
            // Nothing worth keeping: leave no half-made run behind (the lock goes with it).
            let _ = std::fs::remove_dir_all(dir);
        } else {
            let status = serde_json::json!({"status": "failed", "error": format!("{e:#}")});
            let _ = write_atomic(&dir.join("status.json"), status.to_string().as_bytes());
            eprintln!(
                "the run directory {} keeps its last good checkpoint; continue with --resume",
                dir.display()
            );
        }
    }
    result
}

fn progress_bar(total: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30.cyan/blue} {human_pos}/{human_len} steps  {msg}  {prefix}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    bar.set_prefix("compiling");
    bar
}

/// ETA from the steady training rate: steps and time since the first training update of this
/// process, so the XLA compile before it (minutes on CPU) and a resume's starting step do not skew it.
/// (indicatif's own estimate counts the compile and decays between the rare updates.)
#[derive(Default)]
struct Eta {
    anchor: Option<(u64, std::time::Instant)>,
}

impl Eta {
    /// The bar's ETA text after a training update at `step` of `total`.
    fn update(&mut self, step: u64, total: u64) -> String {
        let now = std::time::Instant::now();
        let Some((s0, t0)) = self.anchor else {
            self.anchor = Some((step, now));
            return "ETA after the next update".into();
        };
        let dt = now.duration_since(t0).as_secs_f64();
        if step <= s0 || dt <= 0.0 {
            return "ETA after the next update".into();
        }
        let left = total.saturating_sub(step) as f64 / ((step - s0) as f64 / dt);
        format!(
            "ETA {}",
            indicatif::HumanDuration(std::time::Duration::from_secs_f64(left))
        )
    }
}

/// The line printed without a terminal when training enters `phase` (None: nothing to say).
fn phase_line(phase: &str) -> Option<&'static str> {
    match phase {
        "setup" => Some("setting up the env and the networks"),
        "compile" => Some("compiling the training step and the evaluation (XLA; minutes on CPU)"),
        "evaluate" => Some("final evaluation: the policy and the demonstration"),
        _ => None,
    }
}

fn get_f64(d: &Bound<'_, PyDict>, k: &str) -> Option<f64> {
    d.get_item(k)
        .ok()
        .flatten()
        .and_then(|v| v.extract::<f64>().ok())
}

/// The demonstration a resumed run goes on with: its own `reference/`, which its checkpoints and
/// policy metadata describe. When the kick parameters now plan another one (the file behind
/// kick.params was edited; the config digest holds its path only), the resume is refused, or with
/// --force goes on with the run's own.
fn own_reference(
    dir: &Path,
    planned: kick_engine::reference::ReferenceTrajectory,
    force: bool,
) -> Result<kick_engine::reference::ReferenceTrajectory> {
    let path = dir.join("reference").join("reference.safetensors");
    let own = kick_engine::reference::ReferenceTrajectory::read_safetensors(&path)
        .map_err(|e| anyhow::anyhow!("--resume: cannot read the run's demonstration: {e}"))?;
    if !same_plan(&planned, &own) {
        if !force {
            anyhow::bail!(
                "--resume: the kick parameters (kick.params) now plan another demonstration than \
                 the one {} was trained on ({}); restore them, start a new run, or pass --force to \
                 go on with the run's own demonstration",
                dir.display(),
                path.display()
            );
        }
        tracing::warn!(
            "the kick parameters plan another demonstration; going on with the run's own ({})",
            path.display()
        );
    }
    Ok(own)
}

/// Whether two plans are the same kick: equal metadata and arrays, numbers within 1e-9 (a rebuild
/// may move the last bits of a float, which is not another kick).
fn same_plan(
    a: &kick_engine::reference::ReferenceTrajectory,
    b: &kick_engine::reference::ReferenceTrajectory,
) -> bool {
    fn close(x: &serde_json::Value, y: &serde_json::Value) -> bool {
        use serde_json::Value::*;
        match (x, y) {
            (Number(p), Number(q)) => match (p.as_f64(), q.as_f64()) {
                (Some(p), Some(q)) => (p - q).abs() <= 1e-9 * p.abs().max(q.abs()).max(1.0),
                _ => p == q,
            },
            (Array(p), Array(q)) => p.len() == q.len() && p.iter().zip(q).all(|(p, q)| close(p, q)),
            (Object(p), Object(q)) => {
                p.len() == q.len() && p.iter().all(|(k, v)| q.get(k).is_some_and(|w| close(v, w)))
            }
            _ => x == y,
        }
    }
    let meta = |t: &kick_engine::reference::ReferenceTrajectory| {
        serde_json::from_str::<serde_json::Value>(&t.meta_json()).unwrap_or_default()
    };
    close(&meta(a), &meta(b))
        && a.phase_indices() == b.phase_indices()
        && a.arrays().iter().zip(b.arrays()).all(|(x, y)| {
            x.0 == y.0 && x.1 == y.1 && x.2.iter().zip(&y.2).all(|(u, v)| (u - v).abs() <= 1e-9)
        })
}

fn train_in(
    dir: &Path,
    cfg: &Resolved,
    traj: &kick_engine::reference::ReferenceTrajectory,
    resumed: bool,
    opts: &TrainOptions,
) -> Result<()> {
    // A resume with --force may go on with a changed config: the directory then describes the config
    // that trains from here on, the one its policy file will name.
    write_atomic(&dir.join("config.toml"), cfg.to_toml().as_bytes())?;
    write_atomic(&dir.join("config.json"), cfg.to_json().as_bytes())?;
    write_atomic(&dir.join("config.digest"), cfg.digest().as_bytes())?;
    if !resumed {
        crate::demonstration::write_all(traj, &dir.join("reference"))?;
    }
    let total = cfg.config.ppo.num_timesteps;
    let bar = progress_bar(total);
    bar.set_message("starting (XLA compile can take minutes on CPU)");
    let summary = Python::attach(|py| -> Result<serde_json::Value> {
        let run = || -> Result<serde_json::Value, python::PythonError> {
            let reference = reference_to_py(py, traj)?;
            let config = json_to_py(py, &cfg.to_json())?;
            let b = Arc::new(bar.clone());
            let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
            let eta = std::sync::Mutex::new(Eta::default());
            let last_phase = std::sync::Mutex::new(String::new());
            let eta_text = std::sync::Mutex::new(String::new());
            let progress = PyCFunction::new_closure(
                py,
                None,
                None,
                move |a: &Bound<'_, PyTuple>, _k| -> PyResult<()> {
                    let d = a.get_item(0)?.cast_into::<PyDict>()?;
                    if let Some(step) = get_f64(&d, "step") {
                        b.set_position(step as u64);
                    }
                    if let Some(t) = get_f64(&d, "total") {
                        b.set_length(t as u64);
                    }
                    let phase: Option<String> = d
                        .get_item("phase")
                        .ok()
                        .flatten()
                        .and_then(|v| v.extract().ok());
                    let mut msg = String::new();
                    if let Some(p) = phase.as_deref().filter(|p| *p != "train") {
                        msg += &format!("[{p}] ");
                    }
                    if let Some(r) = get_f64(&d, "episode_reward") {
                        msg += &format!("reward {r:.2}  ");
                    }
                    if let Some(s) = get_f64(&d, "steps_per_sec") {
                        msg += &format!("{s:.0} steps/s");
                    }
                    if !msg.is_empty() {
                        b.set_message(msg);
                    }
                    if let (Some("train"), Some(step), Some(total)) =
                        (phase.as_deref(), get_f64(&d, "step"), get_f64(&d, "total"))
                    {
                        let text = eta.lock().unwrap().update(step as u64, total as u64);
                        b.set_prefix(text.clone());
                        *eta_text.lock().unwrap() = text;
                    }
                    if let Some(p) = &phase {
                        let mut last = last_phase.lock().unwrap();
                        if *last != *p {
                            if let (false, Some(line)) = (tty, phase_line(p)) {
                                eprintln!("{line}");
                            }
                            *last = p.clone();
                        }
                    }
                    // Without a terminal the bar is hidden: one log line per evaluation instead.
                    if !tty {
                        if let Ok(Some(ev)) = d.get_item("eval") {
                            if let Ok(ev) = ev.cast_into::<PyDict>() {
                                let f = |k: &str| get_f64(&ev, k);
                                eprintln!(
                                    "step {}/{}  {:.0} s  {} steps/s  reward {}  ball {} m  falls {}  {}",
                                    get_f64(&d, "step").unwrap_or(0.0) as u64,
                                    get_f64(&d, "total").unwrap_or(0.0) as u64,
                                    get_f64(&d, "elapsed").unwrap_or(f64::NAN),
                                    get_f64(&d, "steps_per_sec").map(|v| format!("{v:.0}")).unwrap_or("-".into()),
                                    f("episode_reward").map(|v| format!("{v:.2}")).unwrap_or("-".into()),
                                    f("episode_final_ball_distance").map(|v| format!("{v:.3}")).unwrap_or("-".into()),
                                    f("episode_fell").map(|v| format!("{:.0} %", v * 100.0)).unwrap_or("-".into()),
                                    eta_text.lock().unwrap(),
                                );
                            }
                        }
                    }
                    Ok(())
                },
            )?;
            let stop = PyCFunction::new_closure(
                py,
                None,
                None,
                |_a: &Bound<'_, PyTuple>, _k| -> PyResult<bool> {
                    Ok(crate::interrupt::requested())
                },
            )?;
            let kw = PyDict::new(py);
            kw.set_item("progress", progress)?;
            kw.set_item("stop", stop)?;
            kw.set_item("resume", resumed)?;
            kw.set_item("eval_episodes", opts.eval_episodes)?;
            kw.set_item("devices", opts.devices)?;
            kw.set_item("config_digest", cfg.digest())?;
            python::call_json(
                py,
                "train",
                (reference, config, dir.to_string_lossy().to_string()),
                Some(&kw),
            )
        };
        // Expected failures (bad input, divergence) get their message; anything else the traceback.
        run().map_err(|e| match e {
            python::PythonError::User(msg) => anyhow::anyhow!("training stopped: {msg}"),
            failed => failed.into(),
        })
    });
    bar.finish_and_clear();
    let summary = summary?;
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    crate::report::training_plots(dir)?;
    crate::report::print_training_summary(dir, &summary);
    if summary.get("interrupted").and_then(|v| v.as_bool()) == Some(true) {
        println!("continue with: {}", resume_command(std::env::args()));
    }
    Ok(())
}

/// The command line that continues this run: the same arguments (the configuration must match the
/// run's) with `--resume` instead of `--force`, quoted for a POSIX shell.
fn resume_command(args: impl Iterator<Item = String>) -> String {
    let mut out: Vec<String> = args.filter(|a| a != "--force").collect();
    if !out.iter().any(|a| a == "--resume") {
        out.push("--resume".into());
    }
    out.iter()
        .map(|a| {
            let plain = !a.is_empty()
                && a.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c));
            if plain {
                a.clone()
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// A resumed run that already reached its step count and exported its policy: nothing to train.
fn finished(dir: &Path, total: u64) -> Option<u64> {
    let s: crate::summary::TrainingSummary = crate::evaluation::read(&dir.join("summary.json"))?;
    let done = !s.interrupted && s.step >= total && dir.join("policy.safetensors").is_file();
    done.then_some(s.step)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inputs::{reference_for, ConfigArgs};

    #[test]
    fn a_resume_goes_on_with_the_runs_own_demonstration() {
        let plan = |set: &[&str]| {
            let mut a = ConfigArgs::of(None, None);
            a.set = set.iter().map(|s| s.to_string()).collect();
            reference_for(&a.resolve(None).unwrap()).unwrap()
        };
        // The same kick (a read-back renormalises quaternions to the last bit; nothing more).
        let same_kick = |a: &kick_engine::reference::ReferenceTrajectory,
                         b: &kick_engine::reference::ReferenceTrajectory| {
            a.meta_json() == b.meta_json()
                && a.arrays().iter().zip(b.arrays()).all(|(x, y)| {
                    x.1 == y.1 && x.2.iter().zip(&y.2).all(|(u, v)| (u - v).abs() < 1e-12)
                })
        };
        let own = plan(&[]);
        let edited = plan(&["kick.speed=0.5"]);
        let tmp = tempfile::tempdir().unwrap();
        crate::demonstration::write_all(&own, &tmp.path().join("reference")).unwrap();
        // The same plan: the run's own.
        let same = own_reference(tmp.path(), plan(&[]), false).unwrap();
        assert!(same_kick(&same, &own));
        // The kick parameters now plan another kick: refused, naming the run's reference ...
        let err = own_reference(tmp.path(), edited, false)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("now plan another demonstration") && err.contains("reference.safetensors"),
            "{err}"
        );
        // ... or with --force the run goes on with its own, not with the new plan.
        let forced = own_reference(tmp.path(), plan(&["kick.speed=0.5"]), true).unwrap();
        assert!(same_kick(&forced, &own));
        assert!(!same_kick(&plan(&["kick.speed=0.5"]), &own));
        // A run without its reference cannot be resumed.
        std::fs::remove_dir_all(tmp.path().join("reference")).unwrap();
        let err = own_reference(tmp.path(), own, false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("cannot read the run's demonstration"), "{err}");
    }

    #[test]
    fn resume_command_repeats_the_arguments_with_resume_and_shell_quoting() {
        let args = [
            "orchestrator",
            "train",
            "--preset",
            "quick",
            "--force",
            "--set",
            "ppo.policy_hidden=[64, 64]",
            "--run-dir",
            "runs/it's",
        ]
        .map(String::from);
        assert_eq!(
            resume_command(args.into_iter()),
            r#"orchestrator train --preset quick --set 'ppo.policy_hidden=[64, 64]' --run-dir 'runs/it'\''s' --resume"#
        );
        let again = ["orchestrator", "train", "--resume"].map(String::from);
        assert_eq!(
            resume_command(again.into_iter()),
            "orchestrator train --resume"
        );
    }

    #[test]
    fn eta_comes_from_the_rate_after_the_first_update() {
        let mut eta = Eta::default();
        assert_eq!(eta.update(2048, 12288), "ETA after the next update");
        // Move the anchor back 10 s: 2048 steps in 10 s leaves 8192 steps = 40 s.
        let (s0, t0) = eta.anchor.unwrap();
        eta.anchor = Some((s0, t0 - std::time::Duration::from_secs(10)));
        assert_eq!(eta.update(4096, 12288), "ETA 40 seconds");
    }
}
