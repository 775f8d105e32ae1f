//! Where the project lives on disk.

use std::path::PathBuf;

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
