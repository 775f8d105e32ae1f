//! `orchestrator reference` end to end: real binary, real files, and every bad input.
mod common;

use common::root;
use std::path::Path;
use std::process::Command;

fn orchestrator() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn fails(args: &[&str], needle: &str) -> String {
    let out = orchestrator().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "{args:?} should fail");
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
    err
}

#[test]
fn writes_all_three_files_and_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref");
    let o = orchestrator()
        .args(["reference", "--out", out.to_str().unwrap(), "--rate", "60"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    // Without flags it plans the default configuration's kick: the push-robust parameters at
    // 0.6724 m/s.
    for s in [
        "duration        1.611 s (98 samples at 60 Hz)",
        "kicking foot    left",
        "kick time t_k   0.824 s",
        "windup point",
        "worst IK error",
    ] {
        assert!(stdout.contains(s), "summary lacks {s:?}:\n{stdout}");
    }
    assert_eq!(
        files(&out),
        ["reference.csv", "reference.png", "reference.safetensors"]
    );
    let t = kick_engine::reference::ReferenceTrajectory::read_safetensors(
        &out.join("reference.safetensors"),
    )
    .unwrap();
    assert_eq!(t.len(), 98);
    assert_eq!(t.meta.rate_hz, 60.0);
    assert_eq!(t.meta.goal.speed, 0.6724);
    assert_eq!(
        t.meta.kick_params,
        kick_engine::params::KickParams::load(root().join("configs/kick_params/push_robust.toml"))
            .unwrap()
    );
    let png = std::fs::read(out.join("reference.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(png.len() > 20_000, "the plot has content");
    // A right kick when the ball is on the right.
    let o = orchestrator()
        .args([
            "reference",
            "--out",
            out.to_str().unwrap(),
            "--ball",
            "0.2,-0.08",
        ])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stdout).contains("kicking foot    right"));
    // The thesis kick when asked for.
    let o = orchestrator()
        .args([
            "reference",
            "--out",
            out.to_str().unwrap(),
            "--rate",
            "60",
            "--speed",
            "1",
        ])
        .arg("--kick-params")
        .arg(root().join("configs/kick_params/thesis.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    for s in [
        "duration        1.640 s (100 samples at 60 Hz)",
        "kick time t_k   1.090 s",
    ] {
        assert!(stdout.contains(s), "summary lacks {s:?}:\n{stdout}");
    }
}

#[test]
fn bad_input_fails_cleanly_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref");
    let o = out.to_str().unwrap();
    fails(
        &["reference", "--out", o, "--ball", "0.6,0.08"],
        "ball (0.6, 0.08) with direction 0 rad cannot be kicked",
    );
    fails(
        &["reference", "--out", o, "--ball", "nan,0.08"],
        "ball x = NaN is not a finite number",
    );
    fails(&["reference", "--out", o, "--ball", "0.2"], "expected X,Y");
    fails(&["reference", "--out", o, "--speed", "-1"], "speed");
    fails(&["reference", "--out", o, "--rate", "0"], "sampling rate");
    let params = dir.path().join("p.toml");
    let thesis = kick_engine::params::THESIS_TOML;
    std::fs::write(
        &params,
        thesis.replace("raise_foot_time = 0.24", "raise_foot_time = 0"),
    )
    .unwrap();
    fails(
        &[
            "reference",
            "--out",
            o,
            "--kick-params",
            params.to_str().unwrap(),
        ],
        "raise_foot_time = 0: phase durations must be positive",
    );
    std::fs::write(
        &params,
        thesis.replace("foot_rise = 0.08", "foot_rize = 0.08"),
    )
    .unwrap();
    fails(
        &[
            "reference",
            "--out",
            o,
            "--kick-params",
            params.to_str().unwrap(),
        ],
        "unknown field `foot_rize`",
    );
    std::fs::write(
        &params,
        thesis.replace("kick_time = 0.16", "kick_time = \"fast\""),
    )
    .unwrap();
    fails(
        &[
            "reference",
            "--out",
            o,
            "--kick-params",
            params.to_str().unwrap(),
        ],
        "invalid type: string \"fast\"",
    );
    fails(
        &[
            "reference",
            "--out",
            o,
            "--kick-params",
            "/nonexistent/k.toml",
        ],
        "/nonexistent/k.toml",
    );
    assert!(!out.exists(), "no output folder after failures");
    // Unwritable output: a path below a regular file.
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, "x").unwrap();
    fails(
        &["reference", "--out", blocker.join("sub").to_str().unwrap()],
        "cannot create output folder",
    );
    assert_eq!(files(dir.path()), ["file", "p.toml"]);
}

#[test]
fn a_command_grid_plans_one_reference_per_command_and_lists_the_unplannable() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("refs");
    let o = out.to_str().unwrap();
    // None plannable: an error, and no folder left.
    fails(
        &["reference", "--out", o, "--command-grid", "-75:-60:15"],
        "could plan none of the commands",
    );
    assert!(!out.exists());
    fails(
        &["reference", "--out", o, "--command-speeds", "0.5"],
        "--command-grid",
    );
    let run = orchestrator()
        .args([
            "reference",
            "--out",
            o,
            "--command-grid",
            "-45:30:75",
            "--command-speeds",
            "0.5,0.85",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // -45 deg is out of the left leg's reach; at +30 deg the engine kicks with the right foot.
    assert!(
        stdout.contains("-45.0 deg, 0.500 m/s: not plannable"),
        "{stdout}"
    );
    assert!(
        stdout.contains("+30.0 deg, 0.850 m/s: right foot"),
        "{stdout}"
    );
    assert_eq!(
        files(&out),
        ["commands.json", "dir+30_speed0.500", "dir+30_speed0.850"]
    );
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("commands.json")).unwrap()).unwrap();
    assert_eq!(index["format"], "deepkick.reference_set");
    let commands = index["commands"].as_array().unwrap();
    assert_eq!(commands.len(), 4);
    assert!(commands[0]["unplannable"]
        .as_str()
        .unwrap()
        .contains("out of reach"));
    assert_eq!(commands[1]["folder"], "dir+30_speed0.500");
    let t = kick_engine::reference::ReferenceTrajectory::read_safetensors(
        &out.join("dir+30_speed0.850/reference.safetensors"),
    )
    .unwrap();
    assert!((t.meta.goal.direction - 30f64.to_radians()).abs() < 1e-9);
    assert_eq!(t.meta.goal.speed, 0.85);
}
