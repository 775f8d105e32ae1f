//! `orchestrator doctor`: what the Python side looks like, and for anything missing, the fix.

use crate::python;
use anyhow::Result;
use pyo3::prelude::*;

fn pins(root: &std::path::Path) -> Vec<(String, String)> {
    std::fs::read_to_string(root.join("jax_env/requirements.txt"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.split('#').next()?.trim().split_once("=="))
        .map(|(n, v)| (n.trim().to_string(), v.trim().to_string()))
        .collect()
}

/// Packages whose exact version the physics and the trainer depend on (a mismatch is a problem).
const EXACT: &[&str] = &["mujoco", "mujoco-mjx", "brax"];

/// What an optional package is for, or None for a required one.
fn optional_use(name: &str) -> Option<&'static str> {
    match name {
        "imageio" | "imageio-ffmpeg" | "pillow" => Some("for `orchestrator render`"),
        "pytest" => Some("for the test suite"),
        "tensorboardX" => Some("for TensorBoard events (metrics.csv is written anyway)"),
        _ => None,
    }
}

fn dir_size(p: &std::path::Path) -> (u64, u64) {
    let mut out = (0, 0);
    if let Ok(d) = std::fs::read_dir(p) {
        for e in d.flatten() {
            match e.metadata() {
                Ok(m) if m.is_dir() => {
                    let (n, b) = dir_size(&e.path());
                    out = (out.0 + n, out.1 + b);
                }
                Ok(m) => out = (out.0 + 1, out.1 + m.len()),
                Err(_) => {}
            }
        }
    }
    out
}

/// What `jax_env.bridge.doctor` finds: the interpreter, each named package's version (None when
/// missing) and the JAX devices (or why they cannot be listed).
#[derive(serde::Deserialize)]
struct Found {
    python: String,
    packages: std::collections::BTreeMap<String, Option<String>>,
    devices: Vec<String>,
}

/// Run the diagnosis; fails when something needs fixing.
pub fn run() -> Result<()> {
    let root = crate::paths::project_root();
    let mut problems = Vec::new();
    println!("project root      {}", root.display());
    println!("embedded Python   {}", python::EMBEDDED_VERSION);
    let (env, state) = python::locate(&root)?;
    match &env.venv {
        Some(v) => println!("environment       {} ({state})", v.display()),
        None => println!("environment       {state}"),
    }
    if env.venv.is_some() && state != "ready" {
        problems.push(
            "the Python environment is not ready: run `orchestrator setup` (or any train command)"
                .to_string(),
        );
    }
    let cache = std::env::var("JAX_COMPILATION_CACHE_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| root.join(".jax_cache"));
    let (n, bytes) = dir_size(&cache);
    println!(
        "compile cache     {} ({n} files, {:.1} MB)",
        cache.display(),
        bytes as f64 / 1e6
    );
    if state == "ready" || env.venv.is_none() {
        python::start(&env, &root)?;
        let names: Vec<String> = pins(&root).into_iter().map(|(n, _)| n).collect();
        let v = Python::attach(|py| python::call_json(py, "doctor", (names,), None))?;
        let v: Found = serde_json::from_value(v)
            .map_err(|e| anyhow::anyhow!("the environment's report is malformed: {e}"))?;
        println!("interpreter       Python {}", v.python);
        for (name, want) in pins(&root) {
            let have = v.packages.get(&name).and_then(|h| h.as_deref());
            let optional = optional_use(&name);
            let mark = match have {
                Some(h) if h == want => "ok".to_string(),
                Some(h) if EXACT.contains(&name.as_str()) => {
                    problems.push(format!(
                        "{name} {h} is installed, jax_env pins {want}: run `orchestrator setup`"
                    ));
                    format!("differs from the pin {want}")
                }
                Some(_) if name == "jax" || name == "jaxlib" => {
                    format!(
                        "differs from the pin {want} (newer jax works through jax_env/support/compat.py)"
                    )
                }
                // Other libraries with a stable API (e.g. the GPU image's own numpy, flax, optax):
                // reported, not fatal.
                Some(_) => format!("differs from the pin {want} (not the tested set)"),
                None if optional.is_some() => {
                    format!("missing (only needed {})", optional.unwrap_or_default())
                }
                None => {
                    problems.push(format!("{name} is missing: run `orchestrator setup`"));
                    "MISSING".into()
                }
            };
            println!("  {name:<13} {:<10} {mark}", have.unwrap_or("-"));
        }
        println!("JAX devices       {}", v.devices.join(", "));
    }
    if problems.is_empty() {
        println!("everything needed is in place");
        Ok(())
    } else {
        for p in &problems {
            println!("FIX: {p}");
        }
        anyhow::bail!("{} problem(s) found", problems.len())
    }
}
