//! `orchestrator study`: several trainings side by side on one machine (one GPU shared, each
//! process with its share of the accelerator memory), stopped cleanly before a deadline and resumed
//! by the next call, then one table and one plot of their learning curves.
//!
//! Made for scarce GPU time: a study is a TOML file of variants (`configs/studies/`); each variant
//! is an `orchestrator train` run in `OUT/<name>`, so every run is resumable (`train --resume`) and
//! a second `study` call continues the unfinished ones and skips the finished ones.

use anyhow::{bail, Context, Result};
use kick_engine::atomic::write_atomic;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Arguments of `orchestrator study`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The study (TOML): `preset`, `set` (for every variant) and `[[variant]]` tables with `name`
    /// and `set` (see configs/studies/learning.toml).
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
    /// Only collect the curves of the runs in --out (no training).
    #[arg(long)]
    pub report_only: bool,
    /// Physics backend of every run (mjx or mujoco; default: the study's config, sim.backend). With
    /// mujoco the runs share the CPU's cores: each steps its worlds on cores / runs threads.
    #[arg(long, value_name = "NAME", value_parser = crate::config::BACKENDS.to_vec())]
    pub backend: Option<String>,
}

/// A study file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Preset every variant starts from.
    #[serde(default)]
    pub preset: Option<String>,
    /// `--set` overrides for every variant (before the variant's own).
    #[serde(default)]
    pub set: Vec<String>,
    /// The variants.
    pub variant: Vec<Variant>,
}

/// One training of a study.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Name = run directory under --out.
    pub name: String,
    /// Its `--set` overrides.
    #[serde(default)]
    pub set: Vec<String>,
    /// A short description for the table.
    #[serde(default)]
    pub note: String,
}

/// Read and check a study file: names unique and usable as folder names, every variant's config
/// valid (so that no run starts when one would fail at once).
pub fn load_spec(path: &Path) -> Result<Spec> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read study {}", path.display()))?;
    let spec: Spec = toml::from_str(&text).with_context(|| format!("study {}", path.display()))?;
    if spec.variant.is_empty() {
        bail!("study {}: no [[variant]]", path.display());
    }
    let mut seen = std::collections::HashSet::new();
    for v in &spec.variant {
        let ok = !v.name.is_empty()
            && v.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            && !v.name.starts_with('.');
        if !ok {
            bail!(
                "study {}: variant name {:?} must be letters, digits, '-', '_' or '.'",
                path.display(),
                v.name
            );
        }
        if !seen.insert(v.name.clone()) {
            bail!(
                "study {}: variant {:?} appears twice",
                path.display(),
                v.name
            );
        }
        let args = crate::inputs::ConfigArgs {
            config: None,
            preset: spec.preset.clone(),
            set: spec.set.iter().chain(&v.set).cloned().collect(),
            backend: None,
        };
        args.resolve(None)
            .with_context(|| format!("study {}: variant {:?}", path.display(), v.name))?;
    }
    Ok(spec)
}

fn finished(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .map(|v| v["interrupted"] == serde_json::Value::Bool(false))
        .unwrap_or(false)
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
    // Each process gets its share of the accelerator memory (jax preallocates 75 % by default).
    cmd.env("XLA_PYTHON_CLIENT_MEM_FRACTION", format!("{share:.3}"))
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    cmd.spawn()
        .with_context(|| format!("cannot start the training of {}", v.name))
}

/// The exported policy of the finished run in `dir`, evaluated in converged MuJoCo C (`eval`'s
/// default physics, one episode from kick time 0) into `dir/converged.json`, whatever physics trained
/// it: the study's kick figures are those. Skipped when that file is newer than the policy.
fn converged_eval(dir: &Path) -> Result<()> {
    let policy = dir.join("policy.safetensors");
    let out = dir.join("converged.json");
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    match (modified(&policy), modified(&out)) {
        (None, _) => return Ok(()),
        (Some(p), Some(o)) if o >= p => return Ok(()),
        _ => {}
    }
    let exe = std::env::current_exe().context("cannot find the orchestrator binary")?;
    let o = Command::new(exe)
        .args(["eval", "--policy"])
        .arg(&policy)
        .args(["--episodes", "1", "--json"])
        .arg(&out)
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("cannot evaluate {}", policy.display()))?;
    if !o.status.success() {
        bail!(
            "evaluating {} in converged MuJoCo C failed:\n{}",
            policy.display(),
            String::from_utf8_lossy(&o.stderr)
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

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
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
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    if !args.report_only {
        run_variants(&spec, &variants, args)?;
    }
    let names: Vec<String> = variants.iter().map(|v| v.name.clone()).collect();
    let notes: Vec<String> = variants.iter().map(|v| v.note.clone()).collect();
    for name in &names {
        converged_eval(&args.out.join(name))?;
    }
    crate::report::study_report(&args.out, &names, &notes)?;
    println!(
        "study {}: {}/study.md, study.csv, study.png",
        args.spec.display(),
        args.out.display()
    );
    Ok(())
}

fn run_variants(spec: &Spec, variants: &[Variant], args: &Args) -> Result<()> {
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
    let share = (0.9 / todo.len() as f64).min(0.75);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / todo.len()).max(1);
    let start = Instant::now();
    let mut running: Vec<(String, Child)> = Vec::new();
    for v in &todo {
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
    let deadline = (args.deadline > 0).then(|| Duration::from_secs(args.deadline));
    let mut interrupted_at: Option<Instant> = None;
    while !running.is_empty() {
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
                    "deadline: asking {} run(s) to checkpoint and stop",
                    running.len()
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
