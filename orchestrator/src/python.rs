//! The Python side: find or create the environment with jax_env's pinned dependencies, start the
//! embedded interpreter on it, and call into `jax_env.bridge` (the only Python module it calls).
//!
//! Where the packages come from, in order:
//! 1. `DEEPKICK_NO_VENV=1`: the interpreter's own `sys.path` (plus `PYTHONPATH`), e.g. on the GPU machine;
//! 2. `$VIRTUAL_ENV`, if set;
//! 3. `<project>/.venv`, created on first use (`python3 -m venv` + `pip install -r jax_env/requirements.txt`).
//!
//! A venv counts as ready only when its marker file records the digest of the requirements it was
//! built from; a half-created venv (interrupted install, no marker) is rebuilt, and a complete one
//! whose requirements changed since (marker with another digest) is upgraded in place by pip.

use anyhow::{bail, Context, Result};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const MARKER: &str = ".deepkick-ready";
/// Python minor version the binary embeds.
pub const EMBEDDED_VERSION: &str = env!("DEEPKICK_BUILD_PYTHON_VERSION");

/// The environment the embedded interpreter uses.
#[derive(Debug, Clone)]
pub struct PythonEnv {
    /// The venv, when one is used.
    pub venv: Option<PathBuf>,
    /// Its site-packages folder.
    pub site_packages: Option<PathBuf>,
}

fn requirements(root: &Path) -> PathBuf {
    root.join("jax_env").join("requirements.txt")
}

fn requirements_digest(root: &Path) -> Result<String> {
    let p = requirements(root);
    let text = std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?;
    Ok(format!("{:x}", Sha256::digest(&text)))
}

fn site_packages(venv: &Path) -> Result<PathBuf> {
    let lib = venv.join("lib");
    let want = format!("python{EMBEDDED_VERSION}");
    let dir = lib.join(&want).join("site-packages");
    if dir.is_dir() {
        return Ok(dir);
    }
    let found: Vec<String> = std::fs::read_dir(&lib)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    bail!(
        "the Python environment {} is for {:?}, but this binary embeds Python {EMBEDDED_VERSION}; \
         remove it (or unset VIRTUAL_ENV) and run again to recreate it",
        venv.display(),
        found
    )
}

/// The interpreter used to create a venv: `$DEEPKICK_PYTHON`, else the one the binary was built
/// against, else `python3` from PATH.
fn base_python() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("DEEPKICK_PYTHON") {
        let p = PathBuf::from(p);
        if !p.exists() {
            bail!("DEEPKICK_PYTHON={} was not found: point it at a CPython {EMBEDDED_VERSION} interpreter", p.display());
        }
        return Ok(p);
    }
    let built = env!("DEEPKICK_BUILD_PYTHON");
    if !built.is_empty() && Path::new(built).exists() {
        return Ok(PathBuf::from(built));
    }
    let ok = Command::new("python3")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        bail!(
            "python3 was not found: DeepKick-RS needs CPython {EMBEDDED_VERSION} with venv and pip \
             (Debian/Ubuntu: apt install python3 python3-venv python3-pip)"
        );
    }
    Ok(PathBuf::from("python3"))
}

fn run(cmd: &mut Command, what: &str) -> Result<()> {
    let out = cmd
        .output()
        .with_context(|| format!("{what}: cannot start {:?}", cmd.get_program()))?;
    if !out.status.success() {
        let tail: String = String::from_utf8_lossy(&out.stderr)
            .lines()
            .rev()
            .take(15)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect::<Vec<_>>()
            .join("\n");
        bail!("{what} failed ({}):\n{tail}", out.status);
    }
    Ok(())
}

/// Where the environment would come from and whether it is ready, without creating anything.
pub fn locate(root: &Path) -> Result<(PythonEnv, &'static str)> {
    if std::env::var("DEEPKICK_NO_VENV").is_ok_and(|v| v == "1") {
        return Ok((
            PythonEnv {
                venv: None,
                site_packages: None,
            },
            "interpreter sys.path (DEEPKICK_NO_VENV=1)",
        ));
    }
    let digest = requirements_digest(root)?;
    let venv = match std::env::var_os("VIRTUAL_ENV") {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => root.join(".venv"),
    };
    let state = if !venv.join("bin").join("python").exists() {
        "missing"
    } else if std::fs::read_to_string(venv.join(MARKER)).is_ok_and(|m| m.trim() == digest) {
        "ready"
    } else {
        "incomplete or built from other requirements"
    };
    let site_packages = site_packages(&venv).ok();
    Ok((
        PythonEnv {
            venv: Some(venv),
            site_packages,
        },
        state,
    ))
}

/// Find the Python environment, creating `<root>/.venv` if there is none.
pub fn ensure_env(root: &Path) -> Result<PythonEnv> {
    if std::env::var("DEEPKICK_NO_VENV").is_ok_and(|v| v == "1") {
        return Ok(PythonEnv {
            venv: None,
            site_packages: None,
        });
    }
    let digest = requirements_digest(root)?;
    let (venv, user_venv) = match std::env::var_os("VIRTUAL_ENV") {
        Some(v) if !v.is_empty() => (PathBuf::from(v), true),
        _ => (root.join(".venv"), false),
    };
    let marker = venv.join(MARKER);
    if std::fs::read_to_string(&marker).is_ok_and(|m| m.trim() == digest) {
        let sp = site_packages(&venv)?;
        return Ok(PythonEnv {
            venv: Some(venv),
            site_packages: Some(sp),
        });
    }
    let py = venv.join("bin").join("python");
    let spinner = indicatif::ProgressBar::new_spinner();
    spinner.enable_steady_tick(std::time::Duration::from_millis(200));
    // Without a terminal the spinner is hidden: each step is one line instead (minutes of silence
    // on a first run look like a hang in a CI log).
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let phase = |msg: String| {
        if !tty {
            eprintln!("{msg}");
        }
        spinner.set_message(msg);
    };
    // A marker from an older requirements file means a complete venv whose pins changed: pip
    // upgrades it in place (keeps what still fits, and processes using it keep working).
    let outdated = marker.is_file() && py.exists();
    if !outdated && (!py.exists() || !user_venv) {
        if venv.exists() && !user_venv {
            // A venv without the marker was interrupted mid-install: start over.
            phase(format!(
                "removing incomplete Python environment {}",
                venv.display()
            ));
            std::fs::remove_dir_all(&venv)
                .with_context(|| format!("cannot remove {}", venv.display()))?;
        }
        if !py.exists() {
            phase(format!(
                "creating the Python environment {} (first run only)",
                venv.display()
            ));
            run(
                Command::new(base_python()?).args(["-m", "venv"]).arg(&venv),
                "python3 -m venv",
            )?;
        }
    }
    phase(format!(
        "installing jax, mujoco-mjx, brax ... into {} (first run only; minutes, 1.6 GB)",
        venv.display()
    ));
    let req = requirements(root);
    run(
        Command::new(&py)
            .args([
                "-m",
                "pip",
                "install",
                "-q",
                "--disable-pip-version-check",
                "-r",
            ])
            .arg(&req),
        "pip install -r jax_env/requirements.txt",
    )?;
    let sp = site_packages(&venv)?;
    kick_engine::atomic::write_atomic(&marker, digest.as_bytes())?;
    spinner.finish_and_clear();
    eprintln!("Python environment ready: {}", venv.display());
    Ok(PythonEnv {
        venv: Some(venv),
        site_packages: Some(sp),
    })
}

static STARTED: OnceLock<std::result::Result<(), String>> = OnceLock::new();

/// Set the process environment JAX reads (compile cache, log level) where the user has not set it.
/// Called first thing in `main`, while the process has its one thread: `set_var` races with a
/// `getenv` in any other thread (the Ctrl-C handler's, indicatif's ticker, the interpreter's).
pub fn set_process_env(root: &Path) {
    #[cfg(target_os = "linux")]
    debug_assert_eq!(
        std::fs::read_dir("/proc/self/task").map_or(1, |d| d.count()),
        1,
        "set_process_env must run before any other thread starts"
    );
    let set_default = |k: &str, v: &str| {
        if std::env::var_os(k).is_none() {
            // SAFETY: the process has one thread (checked above in debug builds; `main` calls this
            // before anything else), so no other thread reads the environment meanwhile.
            unsafe { std::env::set_var(k, v) };
        }
    };
    set_default("TF_CPP_MIN_LOG_LEVEL", "3");
    set_default(
        "JAX_COMPILATION_CACHE_DIR",
        &root.join(".jax_cache").to_string_lossy(),
    );
    set_default("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0");
    set_default("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "-1");
}

/// Start the embedded interpreter on `env` with `root` importable. Idempotent.
pub fn start(env: &PythonEnv, root: &Path) -> Result<()> {
    let r = STARTED.get_or_init(|| {
        Python::attach(|py| -> PyResult<()> {
            let sys = py.import("sys")?;
            let path = sys.getattr("path")?.cast_into::<PyList>()?;
            if let Some(sp) = &env.site_packages {
                // Only the venv's packages: the base interpreter's site-packages may hold other
                // versions (e.g. mujoco 4), which must not shadow the pinned ones.
                let keep: Vec<String> = path
                    .iter()
                    .filter_map(|p| p.extract::<String>().ok())
                    .filter(|p| !p.ends_with("site-packages") && !p.ends_with("dist-packages"))
                    .collect();
                path.call_method1("clear", ())?;
                for p in keep {
                    path.append(p)?;
                }
                py.import("site")?
                    .call_method1("addsitedir", (sp.to_string_lossy().to_string(),))?;
            }
            path.insert(0, root.to_string_lossy().to_string())?;
            Ok(())
        })
        .map_err(|e| format_py_err(&e))
    });
    r.clone()
        .map_err(|e| anyhow::anyhow!("starting the embedded Python failed: {e}"))
}

/// Let MJX load MuJoCo Warp in this process when `sim` runs on it (`sim.backend = "warp"`). Importing
/// MuJoCo Warp costs seconds in every process, so `jax_env` keeps it out unless asked (this flag, or
/// DEEPKICK_WARP=1); call before the first call into `jax_env`.
pub fn allow_warp_for(sim: &crate::config::SimSection) -> Result<()> {
    if sim.backend != crate::config::Backend::Warp {
        return Ok(());
    }
    Python::attach(|py| -> PyResult<()> { py.import("sys")?.setattr("deepkick_warp", true) })
        .map_err(|e| anyhow::anyhow!("{}", format_py_err(&e)))
}

/// A Python exception as text, with the traceback.
pub fn format_py_err(e: &PyErr) -> String {
    Python::attach(|py| {
        let tb = py
            .import("traceback")
            .and_then(|m| m.call_method1("format_exception", (e.clone_ref(py),)))
            .and_then(|l| l.extract::<Vec<String>>());
        match tb {
            Ok(lines) => lines.concat().trim_end().to_string(),
            Err(_) => e.to_string(),
        }
    })
}

/// What went wrong in a call into Python.
#[derive(Debug)]
pub enum PythonError {
    /// Something the user caused (`jax_env.support.errors.UserError`, the base of the project's own errors):
    /// its message, shown as is.
    User(String),
    /// Anything else is a bug: what was called, and the traceback.
    Failed {
        /// The bridge function (or method) that failed.
        what: String,
        /// The Python traceback.
        traceback: String,
    },
}

impl std::fmt::Display for PythonError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PythonError::User(message) => f.write_str(message),
            PythonError::Failed { what, traceback } => {
                write!(
                    f,
                    "{what} failed in Python with an error that is not about your input: a bug in \
                     DeepKick-RS or a library it uses; please report it with this traceback:\n{traceback}"
                )
            }
        }
    }
}

impl std::error::Error for PythonError {}

impl From<PyErr> for PythonError {
    /// An error of the glue around a bridge call (building its arguments, reading its result).
    fn from(e: PyErr) -> Self {
        Python::attach(|py| python_error(py, "a call into Python", &e))
    }
}

/// A Python exception as a [`PythonError`]: the message alone for a `UserError`, else the traceback.
pub fn python_error(py: Python<'_>, what: &str, e: &PyErr) -> PythonError {
    let user = py
        .import("jax_env.bridge")
        .and_then(|m| m.getattr("UserError"))
        .is_ok_and(|cls| e.is_instance(py, &cls));
    if user {
        // The message only: the Python class name (RenderError, ValueError) means nothing to a user.
        let msg = e.value(py).to_string();
        PythonError::User(if msg.is_empty() {
            "error in the Python side (no message)".into()
        } else {
            msg
        })
    } else {
        PythonError::Failed {
            what: what.to_string(),
            traceback: format_py_err(e),
        }
    }
}

/// Call `jax_env.bridge.<function>(*args, **kwargs)`: the one way the orchestrator runs Python code
/// (one bridge function per command; the interpreter must be started, see [`start`]).
pub fn call<'py, A: pyo3::call::PyCallArgs<'py>>(
    py: Python<'py>,
    function: &str,
    args: A,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyAny>, PythonError> {
    py.import("jax_env.bridge")
        .and_then(|m| m.getattr(function))
        .and_then(|f| f.call(args, kwargs))
        .map_err(|e| python_error(py, function, &e))
}

/// [`call`], with the result as JSON.
pub fn call_json<'py, A: pyo3::call::PyCallArgs<'py>>(
    py: Python<'py>,
    function: &str,
    args: A,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<serde_json::Value, PythonError> {
    let out = call(py, function, args, kwargs)?;
    let text = py_to_json(py, &out).map_err(|e| python_error(py, function, &e))?;
    serde_json::from_str(&text).map_err(|e| PythonError::Failed {
        what: function.to_string(),
        traceback: format!("its result is not JSON: {e}"),
    })
}

/// A reference as the bridge's `Reference` (validated numpy arrays and metadata).
pub fn reference_to_py<'py>(
    py: Python<'py>,
    traj: &kick_engine::reference::ReferenceTrajectory,
) -> Result<Bound<'py, PyAny>, PythonError> {
    use numpy::{PyArray1, PyArrayMethods};
    let arrays = PyDict::new(py);
    for (name, shape, values) in traj.arrays() {
        let a = PyArray1::from_vec(py, values).reshape(shape)?;
        arrays.set_item(name, a)?;
    }
    arrays.set_item("phase", PyArray1::from_vec(py, traj.phase_indices()))?;
    let meta = py
        .import("json")?
        .call_method1("loads", (traj.meta_json(),))?;
    call(py, "reference", (arrays, meta), None)
}

/// A JSON string as a Python object.
pub fn json_to_py<'py>(py: Python<'py>, json: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (json,))
}

/// A Python object as JSON text.
pub fn py_to_json(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let kw = PyDict::new(py);
    kw.set_item("default", py.eval(c"str", None, None)?)?;
    py.import("json")?
        .getattr("dumps")?
        .call((obj,), Some(&kw))?
        .extract()
}

#[cfg(test)]
mod tests {
    /// The orchestrator's sources, to check how they reach Python.
    fn sources() -> Vec<(String, String)> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut out = Vec::new();
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "rs") {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                let text = std::fs::read_to_string(&p).unwrap();
                // The code only: tests (this one included) name what they look for.
                let code = text.split("#[cfg(test)]").next().unwrap().to_string();
                out.push((name, code));
            }
        }
        out
    }

    #[test]
    fn the_bridge_is_the_only_project_module_rust_imports_and_no_python_is_inlined() {
        let mut seen_bridge = false;
        for (name, text) in sources() {
            for (i, _) in text.match_indices("import(\"jax_env") {
                let rest = &text[i + "import(\"".len()..];
                let module = &rest[..rest.find('"').unwrap()];
                assert_eq!(module, "jax_env.bridge", "{name} imports {module}");
                seen_bridge = true;
            }
            for inline in ["py.run(", "py.eval(c\"import", "run_code("] {
                assert!(
                    !text.contains(inline),
                    "{name} runs inline Python ({inline})"
                );
            }
        }
        assert!(seen_bridge);
    }

    #[test]
    fn a_user_error_is_its_message_and_a_bug_keeps_its_traceback() {
        let user = super::PythonError::User("bad episodes".into());
        assert_eq!(user.to_string(), "bad episodes");
        let bug = super::PythonError::Failed {
            what: "evaluate".into(),
            traceback: "Traceback ...\nKeyError: 'x'".into(),
        };
        let text = bug.to_string();
        assert!(text.starts_with("evaluate failed in Python"), "{text}");
        assert!(text.contains("a bug in DeepKick-RS"), "{text}");
        assert!(text.ends_with("Traceback ...\nKeyError: 'x'"), "{text}");
    }
}
