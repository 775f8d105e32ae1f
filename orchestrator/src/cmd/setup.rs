//! `orchestrator setup`: create or check the Python environment and copy its MuJoCo library for the
//! `play` build.

use std::path::PathBuf;

/// Run the command.
pub fn run() -> anyhow::Result<()> {
    let root = crate::paths::project_root();
    let env = crate::python::ensure_env(&root)?;
    crate::python::start(&env, &root)?;
    let v = pyo3::Python::attach(|py| crate::python::call_json(py, "versions", (), None))?;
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
        None => crate::paths::project_root()
            .join("target")
            .join("mujoco-lib"),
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
