//! `orchestrator bench` as a user runs it: the real binary on the real scene (tiny sizes, CPU).
//! It is the tool behind the GPU figures of BENCHMARKS.md, so its figures must hang together.
//! Slow: three XLA programs (physics, env step, the wrapped training step).
mod common;

use common::root;
use std::process::Command;

#[test]
fn bench_measures_every_variant_and_its_figures_agree() {
    let tmp = std::env::temp_dir().join(format!("deepkick-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let json = tmp.join("bench.json");
    let started = std::time::Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .env("TF_CPP_MIN_LOG_LEVEL", "3")
        .args([
            "bench",
            // The bench's figures and their bookkeeping are the same for both backends; MuJoCo C
            // needs no minute of XLA compile (the GPU figures come from --backend mjx).
            "--backend",
            "mujoco",
            "--envs",
            "4",
            "--steps",
            "3",
            "--repeats",
            "3",
            "--json",
        ])
        .arg(&json)
        .output()
        .unwrap();
    let wall = started.elapsed().as_secs_f64();
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(
        o.status.success(),
        "bench failed\nstdout: {out}\nstderr: {err}"
    );
    for line in [
        "physics steps/s",
        "from RSI states",
        "env / physics",
        "training env / physics",
    ] {
        assert!(out.contains(line), "bench output lacks {line:?}:\n{out}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let f = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("bench.json lacks {k}: {v}"))
    };
    assert_eq!(f("num_envs"), 4.0);
    assert_eq!(f("policy_steps"), 3.0);
    assert_eq!(f("substeps"), 8.0); // 240 Hz physics, 30 Hz policy
    assert_eq!(f("repeats"), 3.0);
    assert!(out.contains("median of 3 runs"), "{out}");
    // Every throughput is its median run's, inside the range of the timed runs.
    for k in [
        "physics_policy_steps_per_s",
        "physics_rsi_policy_steps_per_s",
        "env_steps_per_s",
        "train_env_steps_per_s",
    ] {
        let r = &v[format!("{k}_range")];
        let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
        assert!(
            0.0 < lo && lo <= f(k) && f(k) <= hi,
            "{k}: {lo} {} {hi}",
            f(k)
        );
    }
    // Physics steps are policy steps times substeps.
    let physics = f("physics_policy_steps_per_s");
    let physics_rsi = f("physics_rsi_policy_steps_per_s");
    assert!((f("physics_steps_per_s") / physics - 8.0).abs() < 1e-9);
    assert!((f("physics_rsi_steps_per_s") / physics_rsi - 8.0).abs() < 1e-9);
    // Checked against a clock of its own: the timed runs the figures imply (3 repeats of 4 envs x 3
    // steps at no more than each measure's fastest rate) and the compiles fit in the command's wall
    // time. A throughput reported too low, or a time counted twice, breaks this.
    let n = 4.0 * 3.0;
    let mut implied = 0.0;
    for k in [
        "physics_policy_steps_per_s",
        "physics_rsi_policy_steps_per_s",
        "env_steps_per_s",
        "train_env_steps_per_s",
    ] {
        implied += 3.0 * n / v[format!("{k}_range")][1].as_f64().unwrap();
    }
    for k in ["physics_compile_s", "env_compile_s", "train_env_compile_s"] {
        assert!(f(k) > 0.0, "{k}");
        implied += f(k);
    }
    assert!(
        implied <= wall,
        "the figures imply {implied} s of a {wall} s command"
    );
    for variant in ["env", "train_env"] {
        let sps = f(&format!("{variant}_steps_per_s"));
        assert!(sps > 0.0 && sps.is_finite(), "{variant}: {sps}");
        for suffix in ["physics", "physics_rsi"] {
            assert!(f(&format!("{variant}_over_{suffix}")) > 0.0);
        }
    }
    assert!(f("physics_compile_s") > 0.0);
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn bench_refuses_zero_envs_or_steps_before_any_work() {
    for args in [["--envs", "0"], ["--steps", "0"], ["--repeats", "0"]] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .arg("bench")
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(
            err.contains(args[0]) && err.contains("not in 1.."),
            "{args:?}: {err}"
        );
        // Refused by the argument parser: no Python started, nothing compiled.
        assert!(!err.contains("measuring"), "{err}");
    }
}
