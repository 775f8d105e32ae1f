//! Run directories lose nothing: `--force` clears only a run directory of the same command, and only
//! after it holds that directory's lock; a study locks its folder. Each case fails before any
//! training starts, so the test costs seconds.
mod common;

use common::root;
use std::path::Path;
use std::process::{Command, Output};

fn orchestrator(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args(args)
        .arg(dir)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Hold `dir`'s lock as another orchestrator process would (an OS file lock on `.lock`, which
/// holds the owner's pid); released when the returned file is dropped.
fn hold_lock(dir: &Path) -> std::fs::File {
    let f = std::fs::File::create(dir.join(".lock")).unwrap();
    f.lock().unwrap();
    std::fs::write(dir.join(".lock"), format!("{}\n", std::process::id())).unwrap();
    f
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn force_refuses_to_delete_a_folder_this_project_did_not_make() {
    let tmp = tempfile::tempdir().unwrap();
    let mine = tmp.path().join("thesis-notes");
    std::fs::create_dir_all(mine.join("chapter1")).unwrap();
    std::fs::write(mine.join("notes.txt"), "my notes").unwrap();
    let before = listing(&mine);
    for args in [
        &["train", "--preset", "quick", "--force", "--run-dir"][..],
        &["tune-kick", "--force", "--out"][..],
    ] {
        let o = orchestrator(args, &mine);
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?} accepted a foreign folder");
        assert!(
            err.contains("is not a run directory of this project") && err.contains("refusing"),
            "{args:?}: {err}"
        );
        assert_eq!(listing(&mine), before, "{args:?} touched the folder");
        assert_eq!(
            std::fs::read_to_string(mine.join("notes.txt")).unwrap(),
            "my notes"
        );
    }
    // Nor does one command clear another's directory: a study folder is not a train run.
    let study = tmp.path().join("study");
    std::fs::create_dir_all(study.join("variant")).unwrap();
    std::fs::write(study.join(".deepkick-run"), "study\n").unwrap();
    let o = orchestrator(
        &["train", "--preset", "quick", "--force", "--run-dir"],
        &study,
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("is a study directory, not a train one"),
        "{}",
        stderr(&o)
    );
    assert!(study.join("variant").is_dir());
}

#[test]
fn force_does_not_clear_a_run_that_another_process_is_writing() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    std::fs::create_dir_all(run.join("checkpoints").join("65536")).unwrap();
    std::fs::write(run.join(".deepkick-run"), "train\n").unwrap();
    std::fs::write(run.join("config.toml"), "# the other process's run\n").unwrap();
    // The lock of a live process: this test's own.
    let _held = hold_lock(&run);
    let before = listing(&run);
    let o = orchestrator(
        &["train", "--preset", "quick", "--force", "--run-dir"],
        &run,
    );
    let err = stderr(&o);
    assert!(!o.status.success(), "a locked run was cleared");
    assert!(
        err.contains(&format!("is in use by process {}", std::process::id())),
        "{err}"
    );
    assert_eq!(listing(&run), before);
    assert!(run.join("checkpoints").join("65536").is_dir());
}

#[test]
fn a_study_locks_its_folder_and_refuses_a_train_run() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = root().join("configs/studies/converged_round5.toml");
    let spec = spec.to_str().unwrap();
    // A second study on the same --out: the first one's lock stops it before any run starts.
    let out = tmp.path().join("study");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join(".deepkick-run"), "study\n").unwrap();
    let held = hold_lock(&out);
    let o = orchestrator(&["study", "--spec", spec, "--out"], &out);
    assert!(!o.status.success(), "two studies shared one folder");
    assert!(
        stderr(&o).contains("is in use by process"),
        "{}",
        stderr(&o)
    );
    assert_eq!(listing(&out), [".deepkick-run", ".lock"]);
    // A released lock (its process ended, or let go) holds nothing: the folder is free again (the study runs
    // its report only here).
    drop(held);
    let o = orchestrator(&["study", "--report-only", "--spec", spec, "--out"], &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join(".lock").exists(), "the study's lock goes with it");
    // A train run is not a study's folder (its variants would be made inside it).
    let run = tmp.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join(".deepkick-run"), "train\n").unwrap();
    let o = orchestrator(&["study", "--report-only", "--spec", spec, "--out"], &run);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("is a train directory, not a study one"),
        "{}",
        stderr(&o)
    );
    assert_eq!(listing(&run), [".deepkick-run"]);
}
