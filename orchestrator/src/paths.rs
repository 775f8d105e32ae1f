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

/// Run `write` into the folder `dir` (`what` names it in errors, e.g. "--out"), creating it when
/// missing. When `write` fails, a folder made here is removed again with what `write` left in it, so
/// a failed command leaves no half-written output folder; a folder that existed stays.
pub fn write_into(
    dir: &std::path::Path,
    what: &str,
    write: impl FnOnce() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let made = !dir.exists();
    if made {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{what}: cannot create {}", dir.display()))?;
    }
    let written = write();
    if written.is_err() && made {
        let _ = std::fs::remove_dir_all(dir);
    }
    written
}
