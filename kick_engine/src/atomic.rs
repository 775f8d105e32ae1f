//! Atomic file writes: write a temporary sibling, flush it, then rename over the target, so a
//! crash or a full disk never leaves a half-written file under the final name.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Temporary sibling name used while `path` is being written.
pub fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Check, before any long work, that [`write_atomic`] will be able to write `path`: its folder
/// exists and takes a new file (the temporary sibling is created and removed again).
pub fn check_writable(path: &Path) -> Result<()> {
    let tmp = temp_name(path);
    std::fs::File::create(&tmp).map_err(|e| Error::io(path, e))?;
    let _ = std::fs::remove_file(&tmp);
    Ok(())
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_all(&[(path, bytes)])
}

/// Write several files as one: every temporary sibling is written and flushed first, then all are
/// renamed into place, so a failure while writing (a full disk, the likely one) leaves the old set as
/// it was and no temporary behind. (A rename that fails after others succeeded, which takes the
/// folder changing under the command, leaves the files renamed so far new.)
pub fn write_atomic_all(files: &[(&Path, &[u8])]) -> Result<()> {
    let mut written: Vec<(PathBuf, &Path)> = Vec::new();
    let cleanup = |written: &[(PathBuf, &Path)]| {
        for (tmp, _) in written {
            let _ = std::fs::remove_file(tmp);
        }
    };
    for &(path, bytes) in files {
        let tmp = temp_name(path);
        let result = (|| {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(bytes)?;
            f.sync_all()
        })();
        if let Err(e) = result {
            let _ = std::fs::remove_file(&tmp);
            cleanup(&written);
            return Err(Error::io(path, e));
        }
        written.push((tmp, path));
    }
    for (i, (tmp, path)) in written.iter().enumerate() {
        if let Err(e) = std::fs::rename(tmp, path) {
            cleanup(&written[i..]);
            return Err(Error::io(path, e));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_set_leaves_the_old_files_and_no_temporaries() {
        let dir = std::env::temp_dir().join(format!("atomic-all-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a.txt"), dir.join("b.txt"));
        write_atomic_all(&[(&a, b"old a"), (&b, b"old b")]).unwrap();
        // The second file's folder does not exist: nothing of the new set may land.
        let missing = dir.join("no-such-folder").join("b.txt");
        assert!(write_atomic_all(&[(&a, b"new a"), (&missing, b"new b")]).is_err());
        assert_eq!(std::fs::read(&a).unwrap(), b"old a");
        assert_eq!(std::fs::read(&b).unwrap(), b"old b");
        let mut left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["a.txt", "b.txt"], "no temporary may stay behind");
        write_atomic_all(&[(&a, b"new a"), (&b, b"new b")]).unwrap();
        assert_eq!(std::fs::read(&b).unwrap(), b"new b");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
