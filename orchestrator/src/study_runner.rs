//! A study as `orchestrator study` runs it: each variant an `orchestrator train` process in its own
//! run directory (a few at a time, stopped before a deadline, resumed by the next call), then the
//! `orchestrator eval` processes its finished runs lack, its table and plot, and with a `[results]`
//! table the thesis-style report (`crate::results`).

use crate::study_spec::{load_spec, Spec, Variant};
use anyhow::{bail, Context, Result};
use kick_engine::atomic::write_atomic;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The study's settings: `orchestrator study`'s arguments.
#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// The study (TOML): `preset`, `set` (for every variant), `[[variant]]` tables with `name` and
    /// `set` (configs/studies/learning.toml) and/or `[[axis]]` tables with `key` and `values`, crossed
    /// into a grid, with an optional `[results]` table for the thesis-style report
    /// (configs/studies/ablation.toml).
    #[arg(long)]
    pub spec: PathBuf,
    /// Output folder: one run directory per variant, study.csv, study.md, study.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Seconds after which every unfinished run is sent SIGINT (it checkpoints at its next epoch
    /// and exits; a later call resumes it). 0 = no deadline.
    #[arg(long, default_value_t = 0)]
    pub deadline: u64,
    /// Seconds a run may take after its SIGINT before it is killed (its last checkpoint stays).
    #[arg(long, default_value_t = 60)]
    pub grace: u64,
    /// Only these variants (by name; repeatable). Default: all.
    #[arg(long = "only")]
    pub only: Vec<String>,
    /// No training: report the runs in --out (study.md, and with [results] the thesis-style report),
    /// running only the evaluations they still lack.
    #[arg(long)]
    pub report_only: bool,
    /// Physics backend of every run (mjx, mujoco or warp; default: the study's config, sim.backend). With
    /// mujoco the runs share the CPU's cores: each steps its worlds on cores / runs threads.
    #[arg(long, value_name = "NAME", value_parser = crate::config::BACKENDS.to_vec())]
    pub backend: Option<String>,
    /// At most this many trainings at once; the next starts when one ends (0 = all at once). A
    /// grid of 81 runs on 2 cores: --jobs 2.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub jobs: usize,
    /// Where a study with a [results] table writes its report (Markdown; its figures go to img/
    /// beside it). An existing file keeps everything outside its generated block. Default:
    /// OUT/results.md.
    #[arg(long, value_name = "FILE")]
    pub results: Option<PathBuf>,
}

fn finished(dir: &Path) -> bool {
    crate::evaluation::read::<crate::summary::TrainingSummary>(&dir.join("summary.json"))
        .is_some_and(|s| !s.interrupted)
}

/// The log of the run in `dir`: `<dir>.log` next to it. Not `with_extension`: variant names may hold
/// dots ("res0.25"), and "res0.25" and "res0.25-push30" would both log to "res0.log".
fn log_path(dir: &Path) -> std::path::PathBuf {
    let mut name = dir.as_os_str().to_owned();
    name.push(".log");
    name.into()
}

fn spawn(
    spec: &Spec,
    v: &Variant,
    dir: &Path,
    share: f64,
    backend: Option<&str>,
    threads: usize,
) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot find the orchestrator binary")?;
    let mut cmd = Command::new(exe);
    cmd.arg("train");
    if let Some(b) = backend {
        cmd.arg("--backend").arg(b);
    }
    // MuJoCo C worlds: the runs split the cores (a user's DEEPKICK_MUJOCO_THREADS is kept).
    if std::env::var_os("DEEPKICK_MUJOCO_THREADS").is_none() {
        cmd.env("DEEPKICK_MUJOCO_THREADS", threads.to_string());
    }
    if let Some(p) = &spec.preset {
        cmd.arg("--preset").arg(p);
    }
    for s in spec.set.iter().chain(&v.set) {
        cmd.arg("--set").arg(s);
    }
    cmd.arg("--run-dir").arg(dir);
    if crate::run_dir::has_checkpoint(dir) {
        cmd.arg("--resume");
    } else {
        // A folder without a checkpoint holds nothing worth keeping (a run stopped in its compile).
        cmd.arg("--force");
    }
    std::fs::create_dir_all(dir.parent().unwrap_or(Path::new(".")))?;
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log_path(dir))
        .with_context(|| format!("cannot open the log of {}", v.name))?;
    // The deadline's SIGINT may come while the run is still starting: it waits for its handler.
    crate::interrupt::block_in_child(&mut cmd);
    // Each process gets its share of the accelerator memory (jax preallocates 75 % by default).
    cmd.env("XLA_PYTHON_CLIENT_MEM_FRACTION", format!("{share:.3}"))
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    cmd.spawn()
        .with_context(|| format!("cannot start the training of {}", v.name))
}

/// One evaluation process of a study (`orchestrator eval`), writing `out`.
struct EvalJob {
    label: String,
    args: Vec<std::ffi::OsString>,
    out: PathBuf,
}

/// Whether `out` still has to be made from `policy`: the policy exists and `out` is missing or older.
fn stale(policy: &Path, out: &Path) -> bool {
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    match (modified(policy), modified(out)) {
        (None, _) => false,
        (Some(p), Some(o)) => o < p,
        (Some(_), None) => true,
    }
}

/// `eval --policy dir/policy.safetensors ARGS` into `dir/name`, unless that file is newer than the
/// policy (or there is no policy yet). The study's kick figures are those: converged MuJoCo C,
/// `eval`'s default physics, whatever physics trained the policy.
fn policy_eval(dir: &Path, name: &str, args: &[&str]) -> Option<EvalJob> {
    let policy = dir.join("policy.safetensors");
    let out = dir.join(name);
    if !stale(&policy, &out) {
        return None;
    }
    let mut a: Vec<std::ffi::OsString> = vec!["eval".into(), "--policy".into(), policy.into()];
    a.extend(args.iter().map(Into::into));
    a.push("--json".into());
    a.push(out.clone().into());
    Some(EvalJob {
        label: format!("{} ({name})", dir.display()),
        args: a,
        out,
    })
}

/// The push sweep of the policy in `run` into `dir` (push.json, push.png), unless its push.json is
/// newer than the policy.
fn sweep_job(
    run: &Path,
    dir: &Path,
    r: &crate::study_spec::ResultsSpec,
    label: &str,
) -> Option<EvalJob> {
    let policy = run.join("policy.safetensors");
    let out = dir.join("push.json");
    if !stale(&policy, &out) {
        return None;
    }
    let args = [
        "eval".into(),
        "--policy".into(),
        policy.into(),
        "--push-sweep".into(),
        r.push_sweep.clone().into(),
        "--episodes".into(),
        r.push_episodes.to_string().into(),
        "--out".into(),
        dir.into(),
    ];
    Some(EvalJob {
        label: format!("push sweep of {label} ({})", run.display()),
        args: args.to_vec(),
        out,
    })
}

/// Run the evaluations, `n` at a time, each on its share of the cores; every failure is reported
/// (the others still run) and makes the result an error.
fn run_evals(jobs: Vec<EvalJob>, n: usize) -> Result<()> {
    if jobs.is_empty() {
        return Ok(());
    }
    let exe = std::env::current_exe().context("cannot find the orchestrator binary")?;
    let n = n.clamp(1, jobs.len());
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let threads = (cores / n).max(1).to_string();
    println!("evaluating: {} job(s), {n} at a time", jobs.len());
    let mut queue: std::collections::VecDeque<EvalJob> = jobs.into();
    let mut running: Vec<(EvalJob, Child)> = Vec::new();
    let mut failed = Vec::new();
    loop {
        while running.len() < n {
            let Some(j) = queue.pop_front() else { break };
            let mut cmd = Command::new(&exe);
            cmd.args(&j.args)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::piped());
            if std::env::var_os("DEEPKICK_MUJOCO_THREADS").is_none() {
                cmd.env("DEEPKICK_MUJOCO_THREADS", &threads);
            }
            let child = cmd
                .spawn()
                .with_context(|| format!("cannot start the evaluation of {}", j.label))?;
            running.push((j, child));
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
        let mut i = 0;
        while i < running.len() {
            if let Ok(Some(status)) = running[i].1.try_wait() {
                let (j, mut child) = running.swap_remove(i);
                if status.success() {
                    println!("evaluated {} -> {}", j.label, j.out.display());
                } else {
                    let mut err = String::new();
                    if let Some(mut e) = child.stderr.take() {
                        use std::io::Read;
                        let _ = e.read_to_string(&mut err);
                    }
                    failed.push(format!("{}:\n{}", j.label, err.trim_end()));
                }
            } else {
                i += 1;
            }
        }
    }
    if !failed.is_empty() {
        bail!(
            "{} evaluation(s) failed:\n{}",
            failed.len(),
            failed.join("\n")
        );
    }
    Ok(())
}

fn signal(child: &Child, sig: &str) {
    let _ = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status();
}

/// Runs the study's unfinished variants (a few at a time, to the deadline), the evaluations its
/// finished runs lack, and writes its table, plot and (with `[results]`) the thesis-style report.
pub fn run(args: &StudyArgs) -> Result<()> {
    let spec = load_spec(&args.spec)?;
    let variants: Vec<Variant> = spec
        .variant
        .iter()
        .filter(|v| args.only.is_empty() || args.only.contains(&v.name))
        .cloned()
        .collect();
    if variants.is_empty() {
        bail!(
            "--only {:?} matches no variant of {}",
            args.only,
            args.spec.display()
        );
    }
    // One study per folder at a time: a second call on the same --out would clear or resume the
    // runs the first is training.
    let _lock = crate::run_dir::prepare(
        &args.out,
        crate::run_dir::Kind::Study,
        crate::run_dir::Mode::Open,
        "",
        false,
    )?
    .lock;
    if !args.report_only {
        run_variants(&spec, &variants, args)?;
    }
    let names: Vec<String> = variants.iter().map(|v| v.name.clone()).collect();
    let notes: Vec<String> = variants.iter().map(|v| v.note.clone()).collect();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let n = if args.jobs > 0 { args.jobs } else { cores };
    let evaluated = run_evals(eval_jobs(&spec, &names, &args.out), n);
    crate::report::study_report(&args.out, &names, &notes)?;
    println!(
        "study {}: {}/study.md, study.csv, study.png",
        args.spec.display(),
        args.out.display()
    );
    evaluated?;
    if let Some(r) = &spec.results {
        results(&spec, r, args, n)?;
    }
    Ok(())
}

/// The evaluations the finished runs still lack: a results study's trials of each policy and of the
/// demonstration (converged MuJoCo C, as `eval` runs), otherwise one deterministic episode.
fn eval_jobs(spec: &Spec, names: &[String], out: &Path) -> Vec<EvalJob> {
    let trials: Option<Vec<String>> = spec.results.as_ref().map(|r| {
        let mut a = vec!["--episodes".to_string(), r.trials.to_string()];
        if r.perturbed {
            a.push("--perturbed".into());
        }
        a
    });
    let mut jobs: Vec<EvalJob> = names
        .iter()
        .filter_map(|name| match &trials {
            Some(t) => {
                let t: Vec<&str> = t.iter().map(String::as_str).collect();
                policy_eval(&out.join(name), crate::results::TRIALS, &t)
            }
            None => policy_eval(&out.join(name), "converged.json", &["--episodes", "1"]),
        })
        .collect();
    let demo = out.join(crate::results::DEMO_TRIALS);
    if let (Some(t), false) = (&trials, demo.exists()) {
        // The demonstration over the same trials, in the study's common config.
        let mut a: Vec<std::ffi::OsString> = vec!["eval".into(), "--demonstration".into()];
        a.extend(t.iter().map(Into::into));
        if let Some(p) = &spec.preset {
            a.extend(["--preset".into(), p.into()]);
        }
        for s in &spec.set {
            a.extend(["--set".into(), s.into()]);
        }
        a.extend(["--json".into(), demo.clone().into()]);
        jobs.push(EvalJob {
            label: "the demonstration".into(),
            args: a,
            out: demo,
        });
    }
    jobs
}

/// The push sweeps of the best rows (once every run of the study is evaluated) and the report.
fn results(
    spec: &Spec,
    r: &crate::study_spec::ResultsSpec,
    args: &StudyArgs,
    n: usize,
) -> Result<()> {
    let path = args
        .results
        .clone()
        .unwrap_or_else(|| args.out.join("results.md"));
    // The report is of the whole study, whatever --only ran this time.
    let rows = crate::results::rows(r, &spec.variant);
    let figs = crate::results::figures(&args.out, &rows);
    let sweeps = if figs.iter().all(|f| f.seeds.len() == f.row.runs.len()) {
        crate::results::best_rows(&figs, r.best)
            .iter()
            .filter_map(|f| {
                let run = args.out.join(f.best_seed()?);
                let dir = crate::results::push_dir(&args.out, f.row);
                sweep_job(&run, &dir, r, &f.row.label())
            })
            .collect()
    } else {
        println!("results: push sweeps wait until every run is evaluated");
        vec![]
    };
    let swept = run_evals(sweeps, n);
    crate::results::write(r, &args.spec, &spec.variant, &args.out, &path)?;
    println!("results: {}", path.display());
    swept
}

fn run_variants(spec: &Spec, variants: &[Variant], args: &StudyArgs) -> Result<()> {
    let todo: Vec<&Variant> = variants
        .iter()
        .filter(|v| {
            let done = finished(&args.out.join(&v.name));
            if done {
                println!("{}: finished earlier, skipped", v.name);
            }
            !done
        })
        .collect();
    if todo.is_empty() {
        return Ok(());
    }
    let at_once = match args.jobs {
        0 => todo.len(),
        n => n.min(todo.len()),
    };
    let share = (0.9 / at_once as f64).min(0.75);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / at_once).max(1);
    let start = Instant::now();
    let mut queue: std::collections::VecDeque<&Variant> = todo.iter().copied().collect();
    let mut running: Vec<(String, Child)> = Vec::new();
    let deadline = (args.deadline > 0).then(|| Duration::from_secs(args.deadline));
    let mut interrupted_at: Option<Instant> = None;
    loop {
        // Fill the free slots (none once the deadline has passed: the rest waits for the next call).
        while interrupted_at.is_none() && running.len() < at_once {
            let Some(v) = queue.pop_front() else { break };
            let dir = args.out.join(&v.name);
            let child = spawn(spec, v, &dir, share, args.backend.as_deref(), threads)?;
            println!(
                "{}: started (pid {}, log {})",
                v.name,
                child.id(),
                log_path(&dir).display()
            );
            running.push((v.name.clone(), child));
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
        running.retain_mut(|(name, child)| match child.try_wait() {
            Ok(Some(status)) => {
                println!(
                    "{name}: exit {} after {:.0} s",
                    status
                        .code()
                        .map(|c| c.to_string())
                        .unwrap_or("signal".into()),
                    start.elapsed().as_secs_f64()
                );
                false
            }
            _ => true,
        });
        if let (Some(d), None) = (deadline, interrupted_at) {
            if start.elapsed() >= d {
                println!(
                    "deadline: asking {} run(s) to checkpoint and stop{}",
                    running.len(),
                    if queue.is_empty() {
                        String::new()
                    } else {
                        format!("; {} not started (the next call starts them)", queue.len())
                    }
                );
                for (_, c) in &running {
                    signal(c, "INT");
                }
                interrupted_at = Some(Instant::now());
            }
        }
        if let Some(t) = interrupted_at {
            if t.elapsed() >= Duration::from_secs(args.grace) {
                for (name, c) in &mut running {
                    println!(
                        "{name}: no exit {} s after SIGINT, killed (its last checkpoint stays)",
                        args.grace
                    );
                    let _ = c.kill();
                    let _ = c.wait();
                }
                running.clear();
            }
        }
    }
    let summary = serde_json::json!({"elapsed_s": start.elapsed().as_secs_f64(), "variants": todo.iter().map(|v| &v.name).collect::<Vec<_>>()});
    write_atomic(
        &args.out.join("last_call.json"),
        summary.to_string().as_bytes(),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::log_path;
    use std::path::Path;

    #[test]
    fn every_variant_logs_to_its_own_file_whatever_dots_its_name_holds() {
        let out = Path::new("runs/study");
        let a = log_path(&out.join("res0.25"));
        let b = log_path(&out.join("res0.25-push30"));
        assert_eq!(a, Path::new("runs/study/res0.25.log"));
        assert_eq!(b, Path::new("runs/study/res0.25-push30.log"));
        assert_eq!(
            log_path(&out.join("plain")),
            Path::new("runs/study/plain.log")
        );
    }
}
