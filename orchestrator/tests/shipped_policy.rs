//! The policy shipped in policies/residual-kick-quick (the project's first learned kick, trained on
//! the CPU; its README says how): a user without a GPU loads it in the Rust runtime and evaluates it
//! through real MJX physics. What it must keep doing: kick the ball more than twice as far as the
//! demonstration (0.91 m) and stay up through the 3 s episode.
mod common;

use common::root;
use std::process::{Command, Output};

const DIR: &str = "policies/residual-kick-quick";

fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .env("TF_CPP_MIN_LOG_LEVEL", "3")
        .args(args)
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert!(o.status.success(), "{out}\n{err}");
    out
}

#[test]
fn the_shipped_policy_runs_in_rust_and_kicks_farther_than_the_demonstration_without_falling() {
    let policy = format!("{DIR}/policy.safetensors");
    let info = ok(&cli(&["policy", "info", &policy]));
    assert!(
        info.contains("PhaseState") && info.contains("residual"),
        "{info}"
    );

    // The Rust runtime: finite targets inside the joint limits over the kick (residual decoding
    // needs the kick time).
    for (phase, t) in [(0.0, 0.0333), (0.5, 0.9), (0.99, 1.75)] {
        let out = ok(&cli(&[
            "policy",
            "act",
            &policy,
            "--obs",
            &format!("[{phase}]"),
            "--time",
            &t.to_string(),
        ]));
        let v: serde_json::Value = serde_json::from_str(&out).expect("policy act prints JSON");
        let targets = v["joint_targets"].as_object().unwrap();
        assert_eq!(targets.len(), 12, "{out}");
        assert!(
            targets
                .values()
                .all(|q| q.as_f64().is_some_and(|q| q.is_finite() && q.abs() < 3.0)),
            "{out}"
        );
        assert!(
            v["action"]
                .as_array()
                .unwrap()
                .iter()
                .all(|a| a.as_f64().unwrap().abs() <= 1.0),
            "{out}"
        );
    }

    // The kick, evaluated as `orchestrator eval` does, from the shipped run directory's config and
    // reference (nothing is written into it).
    let tmp = tempfile::tempdir().unwrap();
    let json = tmp.path().join("eval.json");
    let out = ok(&cli(&[
        "eval",
        "--policy",
        &policy,
        "--episodes",
        "1",
        "--json",
        json.to_str().unwrap(),
    ]));
    assert!(out.contains("Residual"), "{out}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let ball = r["ball_distance"]["mean"].as_f64().unwrap();
    assert_eq!(r["fall_rate"], 0.0, "the shipped kick fell: {r}");
    assert!(ball > 2.0, "the shipped kick moved the ball {ball} m");
    // Its training log ships with it: the exported evaluation is in metrics.csv.
    let shipped: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root().join(DIR).join("eval.json")).unwrap())
            .unwrap();
    let demo = shipped["demonstration"]["ball_distance"]["mean"]
        .as_f64()
        .unwrap();
    assert!(ball > 2.0 * demo, "policy {ball} m, demonstration {demo} m");
}
