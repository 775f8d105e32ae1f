//! Run directories: created only after everything is validated, locked against a second writer
//! before anything in them changes, cleared by `--force` only when this project made them (a
//! marker file names the command), and resumable only with the same configuration.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The file that marks a directory as made by this project; it holds the command's name.
pub const MARKER: &str = ".deepkick-run";

/// Which command owns a directory (`--force` of one never clears another's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `orchestrator train`.
    Train,
    /// `orchestrator tune-kick`.
    TuneKick,
    /// `orchestrator study` (its folder holds one train run per variant).
    Study,
}

impl Kind {
    /// The name written into the marker.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Train => "train",
            Kind::TuneKick => "tune-kick",
            Kind::Study => "study",
        }
    }
}

/// The owner of `dir` by its marker; directories made before the marker existed are recognised
/// by the files only that command wrote (train: config.digest and config.json; tune-kick:
/// config.digest and trials.jsonl; study: last_call.json, study.csv or a train run inside).
pub fn kind_of(dir: &Path) -> Option<Kind> {
    if let Ok(text) = std::fs::read_to_string(dir.join(MARKER)) {
        return [Kind::Train, Kind::TuneKick, Kind::Study]
            .into_iter()
            .find(|k| k.name() == text.trim());
    }
    let has = |f: &str| dir.join(f).is_file();
    if has("config.digest") && has("config.json") {
        Some(Kind::Train)
    } else if has("config.digest") && has("trials.jsonl") {
        Some(Kind::TuneKick)
    } else if has("last_call.json")
        || has("study.csv")
        || std::fs::read_dir(dir).is_ok_and(|d| {
            d.filter_map(|e| e.ok())
                .any(|e| e.path().is_dir() && kind_of(&e.path()) == Some(Kind::Train))
        })
    {
        // (An older study stopped before its first report: its variants' run directories.)
        Some(Kind::Study)
    } else {
        None
    }
}

/// An exclusive lock on a run directory: an OS file lock (flock) on its `.lock`, held while the
/// file is open, so a process that dies loses it at once (no stale locks, no pid reuse); the file
/// holds the owner's pid for the message others get. Released on drop.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
    file: std::fs::File,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Remove the file only while it is still ours: after a failed run's folder was removed, the
        // path may hold another process's lock by now.
        if same_file(&self.file, &self.path) {
            let _ = std::fs::remove_file(&self.path);
        }
        let _ = self.file.unlock();
    }
}

fn same_file(file: &std::fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Take the lock of `dir` (which must exist).
pub fn lock(dir: &Path) -> Result<RunLock> {
    let path = dir.join(".lock");
    loop {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("cannot lock {}", path.display()))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let owner = std::fs::read_to_string(&path).unwrap_or_default();
                let owner = owner.trim();
                bail!(
                    "run directory {} is in use by process {} (lock {})",
                    dir.display(),
                    if owner.is_empty() { "?" } else { owner },
                    path.display()
                )
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("cannot lock {}", path.display()))
            }
        }
        // The previous owner may have removed the file between our open and our lock: then this
        // lock is on a file nobody else can see; start again on the one at the path.
        if !same_file(&file, &path) {
            continue;
        }
        use std::io::{Seek, Write};
        file.set_len(0)?;
        file.rewind()?;
        writeln!(file, "{}", std::process::id())?;
        return Ok(RunLock { path, file });
    }
}

/// What to do with the run directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// A new run: the directory must not exist or be empty.
    Fresh,
    /// Replace the run that is there (only a run directory of the same command).
    Force,
    /// Continue the run in the directory.
    Resume,
    /// Create it or go on with what is there, without a digest (a study's folder).
    Open,
}

/// A run directory ready for its command: locked, marked, and cleared or checked as the mode asks.
#[derive(Debug)]
pub struct Prepared {
    /// Held until the command ends.
    pub lock: RunLock,
    /// Whether an existing run is continued.
    pub resumed: bool,
}

/// Whether `dir` holds anything but a lock file.
fn non_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).any(|e| e.file_name() != ".lock"))
        .unwrap_or(false)
}

/// Whether `dir` may be used for a run of `kind` in `mode`, without touching it: call before
/// long setup work so that a wrong folder is refused at once. [`prepare`] checks again.
pub fn check(dir: &Path, kind: Kind, mode: Mode) -> Result<()> {
    let existed = non_empty(dir);
    match mode {
        Mode::Fresh if existed => bail!(
            "run directory {} already exists; pass --resume to continue it or --force to start over",
            dir.display()
        ),
        Mode::Resume if !existed => {
            bail!("--resume: run directory {} does not exist", dir.display())
        }
        _ if existed => check_owner(dir, kind, mode),
        _ => Ok(()),
    }
}

/// Prepare `dir` for a run of `kind` with config digest `digest` (`force` with Resume: accept a
/// changed digest). The lock is taken before anything in `dir` changes, so a second process can
/// neither clear nor resume a run that another one is writing.
pub fn prepare(dir: &Path, kind: Kind, mode: Mode, digest: &str, force: bool) -> Result<Prepared> {
    // Checked before the lock too: no lock file goes into somebody else's folder.
    check(dir, kind, mode)?;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create run directory {}", dir.display()))?;
    let lock = lock(dir)?;
    // Under the lock, as the folder is now: what another process did before we held it counts.
    let existed = non_empty(dir);
    check(dir, kind, mode)?;
    match mode {
        Mode::Force if existed => clear(dir)?,
        Mode::Resume => {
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
    kick_engine::atomic::write_atomic(&dir.join(MARKER), format!("{}\n", kind.name()).as_bytes())?;
    Ok(Prepared {
        lock,
        resumed: existed && mode == Mode::Resume,
    })
}

fn check_owner(dir: &Path, kind: Kind, mode: Mode) -> Result<()> {
    match kind_of(dir) {
        Some(k) if k == kind => Ok(()),
        Some(k) => bail!(
            "{} is a {} directory, not a {} one; choose another folder",
            dir.display(),
            k.name(),
            kind.name()
        ),
        None if mode == Mode::Force => bail!(
            "--force: {} is not a run directory of this project (no {MARKER}); refusing to \
             delete it; choose another folder or remove it yourself",
            dir.display()
        ),
        None => bail!(
            "{} is not a {} directory of this project (no {MARKER}); choose another folder",
            dir.display(),
            kind.name()
        ),
    }
}

/// Everything in `dir` but its lock and its marker (so that a clear that fails half way leaves a
/// folder `--force` still recognises).
fn clear(dir: &Path) -> Result<()> {
    for entry in
        std::fs::read_dir(dir).with_context(|| format!("cannot clear {}", dir.display()))?
    {
        let entry = entry?;
        if entry.file_name() == ".lock" || entry.file_name() == MARKER {
            continue;
        }
        let path = entry.path();
        let removed = if entry.file_type()?.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.with_context(|| format!("cannot clear {}", path.display()))?;
    }
    Ok(())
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
