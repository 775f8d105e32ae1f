//! `orchestrator`: the DeepKick-RS command line. A thin layer over the crates: it parses arguments,
//! resolves the configuration, and hands work to `kick_engine`, the Python trainer (`jax_env`,
//! through pyo3) and `kick_policy`.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cmd;
mod commands;
mod config;
mod curves;
mod demonstration;
mod evaluation;
mod inputs;
mod interrupt;
mod paths;
mod play_loop;
mod plot;
mod python;
mod report;
mod results;
mod run_dir;
mod study_runner;
mod study_spec;
mod summary;
mod sweep;
mod training;
mod tune;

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
    Reference(cmd::reference::Args),
    /// Train a kick policy with Brax PPO on the MJX model (sets up the Python environment on first use).
    Train(cmd::train::Args),
    /// Inspect a policy.safetensors or run the Rust inference on an observation.
    #[command(subcommand)]
    Policy(cmd::policy::Cmd),
    /// Measure physics-only and env-step throughput of the training scene (MJX).
    Bench(cmd::bench::Args),
    /// Evaluate a policy (or the demonstration) as the thesis did: ball distance, falls, time to
    /// stability, timesteps to reward 35 (Table 5.1); optional push test.
    Eval(cmd::eval::Args),
    /// Run several trainings side by side (one GPU shared, or --jobs at a time), stop them before a
    /// deadline, resume them on the next call, and collect their learning curves into one table and
    /// plot; a grid study with [results] also writes the thesis's Table 5.1 and Figure 5.2.
    Study(cmd::study::Args),
    /// Tune the kick-engine parameters (multi-objective Optuna study: NSGA-II or TPE) against batched
    /// MuJoCo C replays: ball distance, stability under pushes, kick direction; writes the Pareto
    /// front and the chosen parameters for `reference` and `train`.
    TuneKick(cmd::tune::Args),
    /// Play a kick in MuJoCo C with the robot-side policy runtime in a Rust loop (no Python): the
    /// deployment rehearsal. Needs the `play` build (see README); options for sensor noise, latency,
    /// solver and servo gains; measures as `eval`, per-step CSV, the runtime's cost per step.
    Play(cmd::play::Args),
    /// Film a kick (policy or demonstration) headless to .mp4 or .gif, the reference as a ghost robot.
    Render(cmd::render::Args),
    /// Check the Python environment, package versions, JAX devices and the compile cache; say how to fix.
    Doctor,
    /// Create (or check) the Python environment with jax_env's pinned dependencies, then exit.
    Setup,
}

fn main() -> ExitCode {
    // Before any thread exists (see the function).
    python::set_process_env(&paths::project_root());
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
        Command::Reference(args) => cmd::reference::run(&args),
        Command::Train(args) => cmd::train::run(&args),
        Command::Policy(cmd) => cmd::policy::run(&cmd),
        Command::Bench(args) => cmd::bench::run(&args),
        Command::Eval(args) => cmd::eval::run(&args),
        Command::Render(args) => cmd::render::run(&args),
        Command::Play(args) => cmd::play::run(&args),
        Command::Study(args) => cmd::study::run(&args),
        Command::TuneKick(args) => cmd::tune::run(&args),
        Command::Doctor => cmd::doctor::run(),
        Command::Setup => cmd::setup::run(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
