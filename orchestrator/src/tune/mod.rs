//! The kick-parameter study behind `orchestrator tune-kick` (cmd::tune runs it): the search space
//! and the planning of a trial (`space`), how the study chooses a kick (`choice`), what it writes
//! and prints (`output`), and the loop that runs them (`study`).

pub mod choice;
pub mod output;
pub mod space;
pub mod study;
