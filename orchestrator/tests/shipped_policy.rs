//! The shipped policies as a user without a GPU meets them: loaded in the Rust runtime and evaluated
//! by `orchestrator eval`, which runs converged MuJoCo C (and, for the README's "in training's
//! physics" column, MJX at their training solver). policies/residual-kick-gpu stands and kicks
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
    // The physics that trained a policy, from its file: simulator, solver and timestep (this file
    // predates the record; the converged one has it).
    assert!(
        info.contains("a file written before the physics was recorded"),
        "{info}"
    );
    let info = ok(&cli(&[
        "policy",
        "info",
        "policies/residual-kick-converged-cpu/policy.safetensors",
    ]));
    assert!(
        info.contains("trained in     MuJoCo C, Newton 100 / 50")
            && info.contains(
                "physics 240 Hz (timestep 4.1667 ms), control 30 Hz (8 physics steps each)"
            ),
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
    let eval_with = |dir: &str, extra: &[&str]| -> (String, serde_json::Value) {
        let json = tmp.path().join("eval.json");
        let policy = format!("{dir}/policy.safetensors");
        let mut args = vec![
            "eval",
            "--policy",
            &policy,
            "--json",
            json.to_str().unwrap(),
        ];
        args.extend_from_slice(if extra.is_empty() {
            &["--episodes", "1"]
        } else {
            extra
        });
        let out = ok(&cli(&args));
        let r = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        (out, r)
    };
    let eval = |dir: &str| eval_with(dir, &[]);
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
    // In its training's physics (MJX at 3 / 5 iterations, evaluated here, not read from the shipped
    // log) it kicks more than twice as far and stands: the README's 2.376 m artifact.
    let (out, r) = eval_with(DIR, &["--episodes", "1", "--backend", "mjx"]);
    assert!(out.contains("physics: MJX, Newton 3 / 5"), "{out}");
    let trained = r["ball_distance"]["mean"].as_f64().unwrap();
    assert_eq!(r["fall_rate"], 0.0, "in MJX at 3 / 5: {r}");
    assert!(
        trained > 2.0 * ball && (trained - 2.376).abs() < 0.05,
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
    // The headline figures under perturbations (100 episodes of [perturb]: the ball up to 1 cm off,
    // sensor noise, latency in half of them, a thesis push of up to 20 N), measured 2026-12-22:
    // 1.170 m, 1 fall; the demonstration 1.051 m, 17 falls.
    let perturbed = ["--perturbed", "--episodes", "100"];
    let (out, r) = eval_with("policies/residual-kick-converged-cpu", &perturbed);
    assert!(out.contains("perturbed episodes (seed 0)"), "{out}");
    let (ball, falls) = (
        r["ball_distance"]["mean"].as_f64().unwrap(),
        r["fall_rate"].as_f64().unwrap(),
    );
    assert!(
        ball > 1.14 && falls <= 0.03,
        "perturbed: the converged CPU kick moved the ball {ball} m and fell in {falls} of the episodes"
    );
    let json = tmp.path().join("demo.json");
    ok(&cli(&[
        "eval",
        "--policy",
        "policies/residual-kick-converged-cpu/policy.safetensors",
        "--demonstration",
        "--perturbed",
        "--episodes",
        "100",
        "--json",
        json.to_str().unwrap(),
    ]));
    let d: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let (demo_ball, demo_falls) = (
        d["ball_distance"]["mean"].as_f64().unwrap(),
        d["fall_rate"].as_f64().unwrap(),
    );
    assert!(
        demo_falls > falls + 0.05 && demo_ball < ball,
        "the demonstration under the same perturbations: {demo_ball} m, falls {demo_falls}"
    );

    // The README's push column: 30 N thesis pushes, 50 episodes (seed 0): the learned kick falls in 8 %,
    // its demonstration in 24 %.
    let push = ["--push", "30", "--thesis-push", "--episodes", "50"];
    let (_, r) = eval_with("policies/residual-kick-converged-cpu", &push);
    let policy_falls = r["fall_rate"].as_f64().unwrap();
    let mut demo_push = vec!["--demonstration"];
    demo_push.extend_from_slice(&push);
    let (_, d) = eval_with("policies/residual-kick-converged-cpu", &demo_push);
    let demo_falls = d["fall_rate"].as_f64().unwrap();
    assert!(
        (policy_falls - 0.08).abs() < 0.021 && (demo_falls - 0.24).abs() < 0.021,
        "30 N thesis pushes: policy {policy_falls}, demonstration {demo_falls}"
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
    // And in its training's physics (MJX at 5 / 5), the README's 1.120 m, standing.
    let (out, r) = eval_with(
        "policies/residual-kick-gpu",
        &["--episodes", "1", "--backend", "mjx"],
    );
    assert!(out.contains("physics: MJX, Newton 5 / 5"), "{out}");
    let trained = r["ball_distance"]["mean"].as_f64().unwrap();
    assert!(
        r["fall_rate"] == 0.0 && (trained - 1.120).abs() < 0.01,
        "the GPU kick in MJX at 5 / 5: {trained} m, {r}"
    );
}

/// The headline policy against the learning issue's goals, in converged MuJoCo C on the CPU: a kick
/// at least 1.3x its demonstration's (1.43 m against 1.102 m) from kick time 0 and over 100 perturbed
/// episodes, none of which falls; the Rust runtime in the Rust MuJoCo C loop (`play --full-solver`:
/// the ComprehensiveState observation built from simulated sensors) kicks the same kick.
#[test]
fn the_headline_kick_is_1_3x_its_demonstration_with_no_fall_in_100_perturbed_episodes() {
    const HEADLINE: &str = "policies/residual-kick-comprehensive-cpu";
    let policy = format!("{HEADLINE}/policy.safetensors");
    let info = ok(&cli(&["policy", "info", &policy]));
    assert!(
        info.contains("ComprehensiveState")
            && info.contains("residual")
            && info.contains("trained in     MuJoCo C, Newton 100 / 50"),
        "{info}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let eval = |name: &str, extra: &[&str]| -> serde_json::Value {
        let json = tmp.path().join(format!("{name}.json"));
        let mut args = vec![
            "eval",
            "--policy",
            &policy,
            "--json",
            json.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = ok(&cli(&args));
        assert!(
            out.contains("physics: MuJoCo C, Newton 100 / 50 (as in training)"),
            "{out}"
        );
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
    };
    let goal = 1.3 * 1.102;
    let r = eval("kick", &["--episodes", "1"]);
    let ball = r["ball_distance"]["mean"].as_f64().unwrap();
    assert!(
        r["fall_rate"] == 0.0 && ball >= goal,
        "from kick time 0: {ball} m (goal {goal} m), {r}"
    );
    // README: 1.898 ± 0.210 m, no fall, 19.1 ± 10.6 deg off the goal (2026-12-22).
    let r = eval("perturbed", &["--perturbed", "--episodes", "100"]);
    let (mean, min) = (
        r["ball_distance"]["mean"].as_f64().unwrap(),
        r["ball_distance"]["min"].as_f64().unwrap(),
    );
    assert_eq!(r["fall_rate"], 0.0, "a perturbed episode fell: {r}");
    assert!(
        mean >= goal && min > 1.1,
        "perturbed: mean {mean} m, min {min} m"
    );
    let off = r["launch_direction"]["abs_error_deg"]["mean"]
        .as_f64()
        .unwrap();
    assert!(
        (off - 19.1).abs() < 1.0,
        "perturbed: {off} deg off the goal"
    );

    let json = tmp.path().join("play.json");
    ok(&cli(&[
        "play",
        "--policy",
        &policy,
        "--full-solver",
        "--json",
        json.to_str().unwrap(),
    ]));
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let played = p["ball_distance"].as_f64().unwrap();
    assert!(
        p["fell"] == false && (played - ball).abs() < 0.02,
        "play --full-solver: {played} m (eval {ball} m), {p}"
    );
}

#[test]
fn the_elliptic_cone_kick_plays_in_its_own_cone_at_twice_its_demonstration() {
    // policies/residual-kick-elliptic-cpu trained in MuJoCo's exact friction cone; the Rust loop
    // builds its scene with the cone the policy's run config names (the scene file's is the pyramid).
    const DIR: &str = "policies/residual-kick-elliptic-cpu";
    let policy = format!("{DIR}/policy.safetensors");
    let info = ok(&cli(&["policy", "info", &policy]));
    assert!(
        info.contains("trained in     MuJoCo C, Newton 100 / 50, elliptic cone"),
        "{info}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let play = |name: &str, args: &[&str]| -> serde_json::Value {
        let json = tmp.path().join(format!("{name}.json"));
        let mut all = vec!["play", "--full-solver", "--json", json.to_str().unwrap()];
        all.extend_from_slice(args);
        let out = ok(&cli(&all));
        assert!(out.contains("elliptic cone"), "{out}");
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
    };
    let kick = play("kick", &["--policy", &policy]);
    let demo = play(
        "demo",
        &["--demonstration", "--set", "sim.friction_cone=elliptic"],
    );
    assert_eq!(kick["settings"]["friction_cone"], "elliptic", "{kick}");
    let (k, d) = (
        kick["ball_distance"].as_f64().unwrap(),
        demo["ball_distance"].as_f64().unwrap(),
    );
    // README: 1.946 m against 0.904 m (2026-12-22); the pyramid's demonstration rolls 1.102 m.
    assert!(
        kick["fell"] == false && demo["fell"] == false && k >= 2.0 * d && d < 1.0,
        "policy {k} m, demonstration {d} m"
    );
}

#[test]
fn the_gpu_trained_kick_holds_in_converged_mujoco_c_at_twice_its_demonstration() {
    // policies/residual-kick-warp-gpu trained on one GPU in float32 MuJoCo Warp (--preset kick_gpu);
    // the Rust loop plays it in float64 MuJoCo C at the converged solver.
    const DIR: &str = "policies/residual-kick-warp-gpu";
    let policy = format!("{DIR}/policy.safetensors");
    let info = ok(&cli(&["policy", "info", &policy]));
    assert!(
        info.contains("trained in     MuJoCo Warp, Newton 100 / 50"),
        "{info}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let play = |name: &str, args: &[&str]| -> serde_json::Value {
        let json = tmp.path().join(format!("{name}.json"));
        let mut all = vec!["play", "--full-solver", "--json", json.to_str().unwrap()];
        all.extend_from_slice(args);
        ok(&cli(&all));
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
    };
    let kick = play("kick", &["--policy", &policy]);
    let demo = play("demo", &["--demonstration"]);
    let (k, d) = (
        kick["ball_distance"].as_f64().unwrap(),
        demo["ball_distance"].as_f64().unwrap(),
    );
    // README: 2.321 m against 1.102 m (2026-12-22).
    assert!(
        kick["fell"] == false && demo["fell"] == false && k >= 2.0 * d,
        "policy {k} m, demonstration {d} m"
    );
}
