//! The shipped policies as a user without a GPU meets them: loaded in the Rust runtime and evaluated
//! by `orchestrator eval`, which runs converged MuJoCo C. policies/residual-kick-gpu stands and kicks
//! farther than its demonstration (1.036 m) there; policies/residual-kick-quick, whose 2.4 m in MJX at
//! 3 solver iterations came from an unconverged ball contact, kicks about as far as its demonstration
//! and falls: the output says which physics trained each and which ran it.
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
    // reference (nothing is written into it), in converged MuJoCo C.
    let tmp = tempfile::tempdir().unwrap();
    let eval = |dir: &str| -> (String, serde_json::Value) {
        let json = tmp.path().join("eval.json");
        let out = ok(&cli(&[
            "eval",
            "--policy",
            &format!("{dir}/policy.safetensors"),
            "--episodes",
            "1",
            "--json",
            json.to_str().unwrap(),
        ]));
        let r = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        (out, r)
    };
    let (out, r) = eval(DIR);
    assert!(out.contains("Residual"), "{out}");
    assert!(
        out.contains(
            "physics: MuJoCo C, Newton 100 / 50 (the policy was trained in MJX, Newton 3 / 5)"
        ),
        "{out}"
    );
    assert_eq!(r["physics"], "MuJoCo C, Newton 100 / 50", "{r}");
    assert_eq!(r["trained_physics"], "MJX, Newton 3 / 5", "{r}");
    let ball = r["ball_distance"]["mean"].as_f64().unwrap();
    assert_eq!(
        r["fall_rate"], 1.0,
        "the MJX artifact stood in converged physics: {r}"
    );
    assert!(
        (0.9..1.2).contains(&ball),
        "the quick kick moved the ball {ball} m"
    );
    // Its training log ships with it: there it kicked more than twice as far, in MJX at 3 / 5.
    let shipped: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root().join(DIR).join("eval.json")).unwrap())
            .unwrap();
    let trained = shipped["policy"]["ball_distance"]["mean"].as_f64().unwrap();
    assert!(
        trained > 2.0 * ball,
        "in training's physics {trained} m, converged {ball} m"
    );

    // The first kick learned in converged physics (on the CPU, MuJoCo C backend): farther than its
    // demonstration (push_robust.toml, 1.102 m) without a fall.
    let (out, r) = eval("policies/residual-kick-converged-cpu");
    assert!(out.contains("(as in training)"), "{out}");
    let ball = r["ball_distance"]["mean"].as_f64().unwrap();
    assert_eq!(r["fall_rate"], 0.0, "the converged CPU kick fell: {r}");
    assert!(
        ball > 1.18,
        "the converged CPU kick moved the ball {ball} m (demonstration 1.102 m)"
    );

    let (out, r) = eval("policies/residual-kick-gpu");
    assert!(out.contains("trained in MJX, Newton 5 / 5"), "{out}");
    let ball = r["ball_distance"]["mean"].as_f64().unwrap();
    assert_eq!(
        r["fall_rate"], 0.0,
        "the GPU kick fell in converged physics: {r}"
    );
    assert!(
        ball > 1.04,
        "the GPU kick moved the ball {ball} m (its demonstration 1.036 m)"
    );
}
