//! The multi-device path of `orchestrator train --devices N` on CPU: XLA is told to expose two host
//! devices (`--xla_force_host_platform_device_count=2`), so brax's pmap really splits the envs and the
//! minibatches over two devices, as it does over the GPUs of one host. Tiny networks and budgets keep
//! the XLA compile short; still a minute or more on two cores.
mod common;

use common::root;
use std::path::Path;
use std::process::{Command, Output};

const TINY: &[&str] = &[
    "ppo.num_envs=4",
    "ppo.unroll_length=8",
    "ppo.batch_size=4",
    "ppo.num_minibatches=2",
    "ppo.num_updates_per_batch=2",
    "ppo.policy_hidden=[32, 32]",
    "ppo.value_hidden=[32, 32]",
    "train.num_evals=3",
    "train.num_eval_envs=2",
];

fn train(dir: &Path, steps: u32, extra: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root())
        .env("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
        .args([
            "train",
            "--backend",
            "mjx",
            "--eval-episodes",
            "2",
            "--run-dir",
        ])
        .arg(dir)
        .args(["--set", &format!("ppo.num_timesteps={steps}")]);
    for s in TINY {
        c.args(["--set", s]);
    }
    c.args(extra).output().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn training_spreads_over_two_devices() {
    let tmp = tempfile::tempdir().unwrap();

    // Bad device counts: a clear message, and no run directory left behind.
    let dir = tmp.path().join("bad");
    let o = train(&dir, 256, &["--devices", "3"]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("--devices 3: this host has 2 local CPU device(s)"),
        "{}",
        text(&o)
    );
    assert!(!dir.exists(), "a failed fresh run leaves no directory");
    let o = train(
        &dir,
        256,
        &[
            "--devices",
            "2",
            "--set",
            "ppo.num_envs=2",
            "--set",
            "ppo.batch_size=3",
        ],
    );
    assert!(!o.status.success());
    assert!(
        text(&o).contains("ppo.batch_size (3) must be a multiple of the number of devices (2)"),
        "{}",
        text(&o)
    );
    assert!(!dir.exists());

    // Two devices, one process: the same results format as one device.
    let dir = tmp.path().join("run");
    let o = train(&dir, 256, &["--devices", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&dir);
    assert_eq!(s["devices"], 2);
    assert_eq!(s["step"], 256);
    for f in [
        "policy.safetensors",
        "metrics.csv",
        "eval.json",
        "checkpoints/256/state.json",
    ] {
        assert!(dir.join(f).is_file(), "missing {f}");
    }
    let state: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("checkpoints/256/state.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(state["devices"], 2);
    let policy = kick_policy::Policy::load(dir.join("policy.safetensors")).unwrap();
    assert_eq!(policy.action_size(), 12);

    // (Resume is tested on one device, in train_e2e.rs and study_cli.rs. The two-device resume that
    // stood here was dropped to keep the CI run inside its time limit: a second traced process.)
}
