//! The commands: one module each, `Args` (clap) and `run`, the work itself in the library modules
//! beside `cmd/` (config, demonstration, inputs, python, run_dir, report, results, sweep, study_spec,
//! plot) and in the crates.

pub mod bench;
pub mod doctor;
pub mod eval;
pub mod play;
pub mod policy;
pub mod reference;
pub mod render;
pub mod setup;
pub mod study;
pub mod train;
pub mod tune;
