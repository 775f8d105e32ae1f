//! Run directories: created only after everything is validated, locked against a second writer,
//! never overwritten without `--force`, and resumable only with the same configuration.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// An exclusive lock on a run directory, released on drop.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn pid_alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// Take the lock of `dir` (which must exist). A lock left by a dead process is taken over.
pub fn lock(dir: &Path) -> Result<RunLock> {
    let path = dir.join(".lock");
    for _ in 0..2 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut f) => {
                use std::io::Write;
                writeln!(f, "{}", std::process::id())?;
                return Ok(RunLock { path });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let owner = std::fs::read_to_string(&path)
                    .ok()
                    .and_then(|s| s.trim().parse::<u32>().ok());
                match owner {
                    Some(pid) if pid_alive(pid) && pid != std::process::id() => {
                        bail!(
                            "run directory {} is in use by process {pid} (lock {})",
                            dir.display(),
                            path.display()
                        )
                    }
                    _ => {
                        tracing::warn!("removing a stale lock in {}", dir.display());
                        std::fs::remove_file(&path)?;
                    }
                }
            }
            Err(e) => return Err(e).with_context(|| format!("cannot lock {}", path.display())),
        }
    }
    bail!("cannot lock {}", path.display())
}

/// What to do with the run directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// A new run: the directory must not exist or be empty.
    Fresh,
    /// Replace whatever is there.
    Force,
    /// Continue the run in the directory.
    Resume,
}

/// Prepare `dir` for a run with config digest `digest`; returns whether it existed before.
pub fn prepare(dir: &Path, mode: Mode, digest: &str, force: bool) -> Result<bool> {
    let existed = dir.exists()
        && std::fs::read_dir(dir)
            .map(|mut d| d.next().is_some())
            .unwrap_or(false);
    match mode {
        Mode::Fresh if existed => bail!(
            "run directory {} already exists; pass --resume to continue it or --force to start over",
            dir.display()
        ),
        Mode::Force if existed => {
            std::fs::remove_dir_all(dir).with_context(|| format!("cannot clear {}", dir.display()))?;
        }
        Mode::Resume => {
            if !existed {
                bail!("--resume: run directory {} does not exist", dir.display());
            }
            let stored = std::fs::read_to_string(dir.join("config.digest")).unwrap_or_default();
            if stored.trim() != digest && !force {
                bail!(
                    "--resume: the configuration differs from the one {} was started with \
                     (compare {}/config.toml); pass --force to resume anyway",
                    dir.display(),
                    dir.display()
                );
            }
        }
        _ => {}
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create run directory {}", dir.display()))?;
    Ok(existed && mode == Mode::Resume)
}

/// True when the run directory holds at least one checkpoint (it is worth keeping).
pub fn has_checkpoint(dir: &Path) -> bool {
    std::fs::read_dir(dir.join("checkpoints"))
        .map(|d| {
            d.filter_map(|e| e.ok()).any(|e| {
                e.file_name()
                    .to_string_lossy()
                    .chars()
                    .all(|c| c.is_ascii_digit())
            })
        })
        .unwrap_or(false)
}
