//! `orchestrator tune-kick`: multi-objective optimisation of the kick-engine parameters (Optuna's
//! TPE) against batched MuJoCo C replays of the planned kicks, as the Bit-Bots tuned this engine.
//!
//! Rust owns the loop: it asks the study (`jax_env.evaluation.tuning`: Optuna, its trials kept in the run
//! directory) for a batch of parameter sets, plans each with `kick_engine` (a set the engine or the
//! IK rejects is a failed trial with its reason), hands the batch's references to one batched
//! replay (nominal + pushed draws on all CPU threads), and after the study computes the Pareto
//! front, chooses a kick, checks it again (more pushes, and in the MJX env that training uses) and
//! writes it as a kick-parameter file that `reference` and `train` read.

use crate::inputs::ConfigArgs;
use crate::tune::study::StudyArgs;
use anyhow::Result;

/// Arguments of `orchestrator tune-kick`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub study: StudyArgs,
}

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    let cfg = args.config.resolve(None)?;
    crate::tune::study::run(&cfg, &args.study)
}
