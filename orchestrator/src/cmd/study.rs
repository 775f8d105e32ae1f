//! `orchestrator study`: several trainings side by side on one machine (one GPU shared, each
//! process with its share of the accelerator memory), stopped cleanly before a deadline and resumed
//! by the next call, then one table and one plot of their learning curves.
//!
//! Made for scarce GPU time: a study is a TOML file of variants (`configs/studies/`); each variant
//! is an `orchestrator train` run in `OUT/<name>`, so every run is resumable (`train --resume`) and
//! a second `study` call continues the unfinished ones and skips the finished ones.
//!
//! A study may be a grid (`[[axis]]`: every value of a key crossed with the other axes, e.g. the
//! thesis's nine states x three actions x three seeds), run a few at a time (`--jobs`), and, with a
//! `[results]` table, turned into the thesis's tables by `crate::results`.

use anyhow::Result;

/// Arguments of `orchestrator study`.
pub use crate::study_runner::StudyArgs as Args;

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    crate::study_runner::run(args)
}
