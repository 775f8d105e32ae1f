//! `orchestrator`: the DeepKick-RS command line. A thin layer over the crates: it parses arguments,
//! resolves the configuration, and hands work to `kick_engine`, the Python trainer (`jax_env`,
//! through pyo3) and `kick_policy`.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

mod bench_cmd;
mod config;
mod doctor_cmd;
mod eval_cmd;
mod inputs;
mod interrupt;
mod play_cmd;
mod plot;
mod policy_cmd;
mod python;
mod reference_cmd;
mod render_cmd;
mod report;
mod results;
mod run_dir;
mod study_cmd;
mod train_cmd;
mod tune_cmd;

/// The project root (where `configs/`, `assets/` and `jax_env/` live): `$DEEPKICK_ROOT`, else the
/// source tree this binary was built from.
pub fn project_root() -> PathBuf {
    if let Ok(root) = std::env::var("DEEPKICK_ROOT") {
        return PathBuf::from(root);
    }
    let built = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    if built.join("jax_env").exists() {
        return built.canonicalize().unwrap_or(built);
    }
    std::env::current_dir().unwrap_or(built)
}

/// DeepKick-RS: learn a humanoid kick from a demonstration (Wolfgang-OP, MJX + Brax PPO).
#[derive(Parser, Debug)]
#[command(name = "orchestrator", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Plan the demonstration kick and write its reference trajectory (safetensors, CSV, PNG plot).
    Reference(reference_cmd::Args),
    /// Train a kick policy with Brax PPO on the MJX model (sets up the Python environment on first use).
    Train(train_cmd::Args),
    /// Inspect a policy.safetensors or run the Rust inference on an observation.
    #[command(subcommand)]
    Policy(policy_cmd::Cmd),
    /// Measure physics-only and env-step throughput of the training scene (MJX).
    Bench(bench_cmd::Args),
    /// Evaluate a policy (or the demonstration) as the thesis did: ball distance, falls, time to
    /// stability, timesteps to reward 35 (Table 5.1); optional push test.
    Eval(eval_cmd::Args),
    /// Run several trainings side by side (one GPU shared, or --jobs at a time), stop them before a
    /// deadline, resume them on the next call, and collect their learning curves into one table and
    /// plot; a grid study with [results] also writes the thesis's Table 5.1 and Figure 5.2.
    Study(study_cmd::Args),
    /// Tune the kick-engine parameters (multi-objective Optuna study: NSGA-II or TPE) against batched
    /// MuJoCo C replays: ball distance, stability under pushes, kick direction; writes the Pareto
    /// front and the chosen parameters for `reference` and `train`.
    TuneKick(tune_cmd::Args),
    /// Play a kick in MuJoCo C with the robot-side policy runtime in a Rust loop (no Python): the
    /// deployment rehearsal. Needs the `play` build (see README); options for sensor noise, latency,
    /// solver and servo gains; measures as `eval`, per-step CSV, the runtime's cost per step.
    Play(play_cmd::Args),
    /// Film a kick (policy or demonstration) headless to .mp4 or .gif, the reference as a ghost robot.
    Render(render_cmd::Args),
    /// Check the Python environment, package versions, JAX devices and the compile cache; say how to fix.
    Doctor,
    /// Create (or check) the Python environment with jax_env's pinned dependencies, then exit.
    Setup,
}

fn setup() -> anyhow::Result<()> {
    let root = project_root();
    let env = python::ensure_env(&root)?;
    python::start(&env, &root)?;
    let v = pyo3::Python::attach(|py| python::call_json(py, "versions", (), None))?;
    let text = |k: &str| v[k].as_str().unwrap_or_default().to_string();
    let (versions, mujoco_lib) = (text("versions"), text("mujoco_lib"));
    let linked = if mujoco_lib.ends_with(&format!("libmujoco.so.{PINNED_MUJOCO}")) {
        Some(link_mujoco(std::path::Path::new(&mujoco_lib))?)
    } else {
        eprintln!(
            "warning: this environment's mujoco is not the pinned {PINNED_MUJOCO} ({mujoco_lib}): \
             `play` (kick_sim, built for {PINNED_MUJOCO}) will not be linked against it"
        );
        None
    };
    println!(
        "Python environment: {}",
        env.venv
            .as_ref()
            .map(|v| v.display().to_string())
            .unwrap_or("interpreter's own sys.path".into())
    );
    println!("{versions}");
    if let Some(dir) = linked {
        println!("MuJoCo C for `play`: {}", dir.display());
    }
    Ok(())
}

/// The MuJoCo release of jax_env/requirements.txt and of kick_sim's binding.
const PINNED_MUJOCO: &str = "3.17.0";

/// Where `play` links MuJoCo C (the workspace's .cargo/config.toml sets it; kick_sim/build.rs).
fn mujoco_lib_dir() -> PathBuf {
    match option_env!("MUJOCO_DYNAMIC_LINK_DIR") {
        Some(d) => PathBuf::from(d),
        None => project_root().join("target").join("mujoco-lib"),
    }
}

/// Copies the wheel's libmujoco into [`mujoco_lib_dir`] (with the unversioned name the linker looks
/// for), so that `cargo build --features play` links the very library the Python side runs, with no
/// download. A copy, not a link: the built binary keeps working when the venv is recreated.
fn link_mujoco(lib: &std::path::Path) -> anyhow::Result<PathBuf> {
    use anyhow::Context;
    let dir = mujoco_lib_dir();
    let name = lib
        .file_name()
        .context("the mujoco package's library path has no file name")?;
    if !lib.is_file() {
        anyhow::bail!(
            "the mujoco wheel has no {} (MuJoCo C for `play` comes from it)",
            lib.display()
        );
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let target = dir.join(name);
    let same = std::fs::metadata(&target)
        .ok()
        .zip(std::fs::metadata(lib).ok())
        .is_some_and(|(a, b)| a.len() == b.len());
    if !same {
        let bytes = std::fs::read(lib).with_context(|| format!("cannot read {}", lib.display()))?;
        kick_engine::atomic::write_atomic(&target, &bytes)?;
    }
    let link = dir.join("libmujoco.so");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(name, &link)
        .with_context(|| format!("cannot create {}", link.display()))?;
    Ok(dir)
}

fn main() -> ExitCode {
    // Before any thread exists (see the function).
    python::set_process_env(&project_root());
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("DEEPKICK_LOG")
                .unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .without_time()
        .with_target(false)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reference(args) => reference_cmd::run(&args),
        Command::Train(args) => train_cmd::run(&args),
        Command::Policy(cmd) => policy_cmd::run(&cmd),
        Command::Bench(args) => bench_cmd::run(&args),
        Command::Eval(args) => eval_cmd::run(&args),
        Command::Render(args) => render_cmd::run(&args),
        Command::Play(args) => play_cmd::run(&args),
        Command::Study(args) => study_cmd::run(&args),
        Command::TuneKick(args) => tune_cmd::run(&args),
        Command::Doctor => doctor_cmd::run(),
        Command::Setup => setup(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
