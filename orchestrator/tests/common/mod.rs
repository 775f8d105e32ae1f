//! Helpers shared by the orchestrator's integration tests (`mod common;` in each).
#![allow(dead_code)]

use std::path::PathBuf;

/// The repository root (the workspace above this crate).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The project venv's python: `$VIRTUAL_ENV/bin/python`, else `.venv/bin/python` in the root.
pub fn python() -> PathBuf {
    std::env::var("VIRTUAL_ENV")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root().join(".venv"))
        .join("bin/python")
}
