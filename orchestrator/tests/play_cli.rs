//! `orchestrator play` (MuJoCo C in a Rust loop with the kick_policy runtime) against the MJX env
//! that training and `eval` use: the observation play builds at every step equals the env's of the
//! same state; play and eval agree on the demonstration (ball, fall, trunk path) and on the shipped
//! policy's motion until its foot meets the ball (after contact the two physics part: BENCHMARKS.md,
//! "Sim-to-sim"); options and bad input.
mod common;

use common::{python, root};
use kick_policy::{ObservationBuilder, ObservationSpec, Rates, SensorReadings};
use safetensors::SafeTensors;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const POLICY: &str = "policies/residual-kick-quick/policy.safetensors";
const REFERENCE: &str = "policies/residual-kick-quick/reference/reference.safetensors";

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

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn play_json(tmp: &Path, name: &str, args: &[&str]) -> serde_json::Value {
    let out = tmp.join(format!("{name}.json"));
    let mut all = vec!["play"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", out.to_str().unwrap()]);
    ok(&cli(&all));
    json(&out)
}

fn points(v: &serde_json::Value) -> Vec<[f64; 3]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = p.as_array().unwrap();
            [
                p[0].as_f64().unwrap(),
                p[1].as_f64().unwrap(),
                p[2].as_f64().unwrap(),
            ]
        })
        .collect()
}

/// Largest trunk-position difference [m] between play and eval over the kick times <= `until`.
/// play lists the states after each control step, eval the reset state first.
fn trunk_gap(play: &serde_json::Value, eval: &serde_json::Value, until: f64) -> (f64, usize) {
    let p = points(&play["trunk_pos"]);
    let pt: Vec<f64> = play["time"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    let e = points(&eval["trajectory"]["trunk_pos"]);
    let et: Vec<f64> = eval["trajectory"]["time"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    let (mut worst, mut n) = (0.0f64, 0);
    for (k, t) in pt.iter().enumerate() {
        if *t > until + 1e-9 {
            break;
        }
        let j = et
            .iter()
            .position(|s| (s - t).abs() < 1e-4)
            .expect("eval has every step");
        for a in 0..3 {
            worst = worst.max((p[k][a] - e[j][a]).abs());
        }
        n += 1;
    }
    (worst, n)
}

#[test]
fn play_and_eval_agree_on_the_demonstration_and_on_the_policy_until_the_kick() {
    let tmp = tempfile::tempdir().unwrap();
    // eval (converged MuJoCo C, the jax_env backend) of the shipped policy and of its demonstration,
    // with the trunk path of episode 0, against play --full-solver (the Rust MuJoCo C loop with the
    // Rust policy runtime): two implementations of the same converged physics.
    let eval = |name: &str, extra: &[&str]| {
        let path = tmp.path().join(format!("eval_{name}.json"));
        let mut args = vec![
            "eval",
            "--policy",
            POLICY,
            "--episodes",
            "1",
            "--json",
            path.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        ok(&cli(&args));
        json(&path)
    };
    let (ev_demo, ev_pol) = (&eval("demo", &["--demonstration"]), &eval("policy", &[]));
    assert_eq!(ev_demo["demonstration"], true);

    let demo = play_json(
        tmp.path(),
        "demo",
        &["--policy", POLICY, "--demonstration", "--full-solver"],
    );
    assert_eq!(demo["source"], "demonstration");
    assert_eq!(demo["fell"], false, "{demo}");
    assert_eq!(ev_demo["fall_rate"].as_f64().unwrap(), 0.0);
    let (d_play, d_eval) = (
        demo["ball_distance"].as_f64().unwrap(),
        ev_demo["ball_distance"]["mean"].as_f64().unwrap(),
    );
    assert!(
        d_play > 0.5 && (d_play - d_eval).abs() < 0.05,
        "ball: play {d_play} m, eval {d_eval} m"
    );
    let (s_play, s_eval) = (
        demo["time_to_stability"].as_f64().unwrap(),
        ev_demo["time_to_stability"]["mean"].as_f64().unwrap(),
    );
    assert!(
        (s_play - s_eval).abs() <= 0.1 + 1e-6,
        "time to stability: play {s_play}, eval {s_eval}"
    );
    let (gap, n) = trunk_gap(&demo, ev_demo, 3.0);
    assert!(
        n >= 89 && gap < 0.02,
        "demonstration trunk path: {gap} m over {n} steps"
    );

    // The policy: the same motion through the kick and after it (it falls at 2.77 s in both).
    let pol = play_json(tmp.path(), "policy", &["--policy", POLICY, "--full-solver"]);
    assert_eq!(pol["source"], "policy");
    let (gap, n) = trunk_gap(&pol, ev_pol, 1.1);
    assert!(
        n >= 33 && gap < 0.005,
        "policy trunk path until 1.1 s: {gap} m over {n} steps"
    );
    let (gap_late, _) = trunk_gap(&pol, ev_pol, 2.0);
    println!(
        "policy: play ball {} m fell {} / eval ball {} m fall rate {}; trunk gap to 1.1 s {gap} m, to 2 s {gap_late} m",
        pol["ball_distance"], pol["fell"], ev_pol["ball_distance"]["mean"], ev_pol["fall_rate"]
    );
    // The runtime's cost was measured on every step.
    let p50 = pol["runtime_us"]["p50"].as_f64().unwrap();
    assert!(
        p50 > 0.0 && pol["runtime_us"]["p99"].as_f64().unwrap() >= p50,
        "{}",
        pol["runtime_us"]
    );
}

struct States {
    tensors: std::collections::HashMap<String, (Vec<usize>, Vec<f64>)>,
}

fn load_f64s(path: &Path) -> (States, Option<std::collections::HashMap<String, String>>) {
    let bytes = std::fs::read(path).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let mut tensors = std::collections::HashMap::new();
    for (name, t) in st.tensors() {
        let v: Vec<f64> = match t.dtype() {
            safetensors::Dtype::F64 => t
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect(),
            safetensors::Dtype::F32 => t
                .data()
                .chunks_exact(4)
                .map(|c| f64::from(f32::from_le_bytes(c.try_into().unwrap())))
                .collect(),
            d => panic!("{name}: {d:?}"),
        };
        tensors.insert(name, (t.shape().to_vec(), v));
    }
    (States { tensors }, header.metadata().clone())
}

#[test]
fn the_observation_play_builds_equals_the_envs_at_every_step() {
    let tmp = tempfile::tempdir().unwrap();
    let states = tmp.path().join("states.safetensors");
    let csv = tmp.path().join("play.csv");
    let out = ok(&cli(&[
        "play",
        "--policy",
        POLICY,
        "--states",
        states.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]));
    assert!(
        out.contains("ball distance") && out.contains("runtime per control step"),
        "{out}"
    );
    let (st, meta) = load_f64s(&states);
    let meta = meta.unwrap();
    assert!(
        meta["deepkick"].contains("deepkick.play_states"),
        "{meta:?}"
    );
    let t = |n: &str| &st.tensors[n];
    let steps = t("cleats").0[0];
    let substeps = t("cleats").0[1];
    assert!(steps >= 60 && substeps == 8, "{steps} steps x {substeps}");
    // The CSV has a row per control step.
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(rows.lines().count(), steps + 1, "header + one row per step");

    // The policy's own observation (PhaseState) is the kick phase at the step's start.
    let duration =
        kick_engine::reference::ReferenceTrajectory::read_safetensors(&root().join(REFERENCE))
            .unwrap()
            .meta
            .duration;
    let time = &t("time").1;
    for k in 0..steps {
        let phase = t("observation").1[k];
        assert!(
            (phase - (time[k] / duration).clamp(0.0, 1.0)).abs() < 1e-6,
            "step {k}: phase {phase}"
        );
    }

    // The env (MJX) observes the same recorded states as ComprehensiveState (every component).
    let cases = tmp.path().join("env_obs.safetensors");
    let script = "import sys\nfrom jax_env.evaluation import parity\nprint(parity.play_observation_cases(sys.argv[1], sys.argv[2], 'ComprehensiveState', sys.argv[3]))\n";
    let o = Command::new(python())
        .current_dir(root())
        .env("PYTHONPATH", root())
        .env("TF_CPP_MIN_LOG_LEVEL", "3")
        .env(
            "JAX_COMPILATION_CACHE_DIR",
            std::env::var_os("JAX_COMPILATION_CACHE_DIR")
                .map(PathBuf::from)
                .unwrap_or_else(|| root().join(".jax_cache")),
        )
        .args(["-c", script])
        .arg(&states)
        .arg(root().join(REFERENCE))
        .arg(&cases)
        .output()
        .expect("the project venv (scripts/test creates it)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (env_obs, env_meta) = load_f64s(&cases);
    let env_meta = env_meta.unwrap();
    let spec: ObservationSpec = serde_json::from_str(&env_meta["observation"]).unwrap();
    let rates = Rates {
        physics_hz: env_meta["physics_hz"].parse().unwrap(),
        control_hz: env_meta["control_hz"].parse().unwrap(),
    };
    let mut b = ObservationBuilder::new("ComprehensiveState", &spec)
        .unwrap()
        .with_rates(rates)
        .unwrap();
    let n = b.size();
    let want = &env_obs.tensors["obs"].1;
    assert_eq!(want.len(), steps * n);

    // play's readings fed to the robot-side builder as play feeds them: the reset sample sets the
    // pressure filter at rest, then every physics step's sample.
    b.reset();
    let cleats_read = &t("cleats_read").1;
    b.push_pressure(cleats_read[0..8].try_into().unwrap())
        .unwrap();
    let mut got = vec![0f32; n];
    let mut worst: Vec<(String, f64, f64)> = spec
        .components
        .iter()
        .map(|c| (c.name.clone(), 0.0, 0.0))
        .collect();
    for k in 0..steps {
        let r = SensorReadings {
            orientation: t("orientation").1[4 * k..4 * k + 4].try_into().unwrap(),
            gyro: t("gyro").1[3 * k..3 * k + 3].try_into().unwrap(),
            time: time[k],
            duration,
            joint_positions: t("joints").1[12 * k..12 * k + 12].try_into().unwrap(),
            cleat_forces: [f64::NAN; 8],
        };
        b.build(&r, &mut got).unwrap();
        let mut off = 0;
        for (w, c) in worst.iter_mut().zip(&spec.components) {
            for j in off..off + c.size {
                w.1 = w.1.max((f64::from(got[j]) - want[k * n + j]).abs());
                w.2 = w.2.max(want[k * n + j].abs());
            }
            off += c.size;
        }
        for s in 0..substeps {
            let row = &t("cleats").1[(k * substeps + s) * 8..][..8];
            b.push_pressure(row.try_into().unwrap()).unwrap();
        }
    }
    println!("(component, max |play - env|, max |env|): {worst:?}");
    for (name, diff, size) in &worst {
        assert!(
            *diff < 1e-4,
            "component {name} differs by {diff}: {worst:?}"
        );
        assert!(*size > 1e-3, "component {name} is always ~0: {worst:?}");
    }
}

#[test]
fn play_options_change_the_loop_and_bad_input_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let base = play_json(tmp.path(), "base", &["--demonstration"]);
    // A latency of one control step delays every target: the trunk moves differently.
    let late = play_json(tmp.path(), "late", &["--demonstration", "--latency", "8"]);
    assert_eq!(late["settings"]["latency_steps"], 8);
    let (a, b) = (points(&base["trunk_pos"]), points(&late["trunk_pos"]));
    let gap = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (p[1] - q[1]).abs())
        .fold(0.0, f64::max);
    assert!(gap > 1e-3, "latency changed nothing ({gap} m)");
    // The full solver is converged MuJoCo C: the Rust simulator then kicks the default demonstration
    // as far as `orchestrator eval` (Python, another implementation of the loop) measures it, 1.102 m
    // (README; jax_env/tests/test_evaluate.py checks eval's figure), and the default 3 / 5 iterations
    // do not.
    let full = play_json(tmp.path(), "full", &["--demonstration", "--full-solver"]);
    assert_eq!(full["settings"]["solver_iterations"], 100);
    let (converged, default) = (
        full["ball_distance"].as_f64().unwrap(),
        base["ball_distance"].as_f64().unwrap(),
    );
    assert!(
        (converged - 1.102).abs() < 0.002,
        "play --full-solver: {converged} m"
    );
    assert!(
        (default - converged).abs() > 0.002,
        "3 / 5 iterations: {default} m"
    );
    // Sensor noise is on the readings the controller gets (not on the physics): seeded, repeatable.
    let noisy = |seed: &str| {
        let path = tmp.path().join(format!("noisy{seed}.safetensors"));
        ok(&cli(&[
            "play",
            "--demonstration",
            "--noise-gyro",
            "0.5",
            "--seed",
            seed,
            "--states",
            path.to_str().unwrap(),
        ]));
        let (st, _) = load_f64s(&path);
        let (gyro, qvel) = (&st.tensors["gyro"], &st.tensors["qvel"]);
        let nv = qvel.0[1];
        let dev: Vec<f64> = (0..gyro.0[0])
            .flat_map(|k| (0..3).map(move |a| (k, a)))
            .map(|(k, a)| gyro.1[3 * k + a] - qvel.1[k * nv + 3 + a])
            .collect();
        dev
    };
    let (n1, n1b, n2) = (noisy("1"), noisy("1"), noisy("2"));
    assert_eq!(n1, n1b, "same seed, same noise");
    assert_ne!(n1, n2, "another seed, other noise");
    let std = (n1.iter().map(|d| d * d).sum::<f64>() / n1.len() as f64).sqrt();
    assert!((0.4..0.6).contains(&std), "gyro noise std {std}, asked 0.5");
    // The closed-loop demonstration (engine online, CoP stabiliser): with zero gains it is the open
    // loop; with gains the trunk moves and the correction (the CSV's action columns) acts only
    // inside the single-support window.
    let zero = play_json(
        tmp.path(),
        "stab0",
        &[
            "--demonstration",
            "--stabilize",
            "--pid-x=0,0,0",
            "--pid-y=0,0,0",
        ],
    );
    assert_eq!(zero["stabilize"], true);
    let (za, zb) = (points(&zero["trunk_pos"]), points(&base["trunk_pos"]));
    let gap0 = za
        .iter()
        .zip(&zb)
        .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
        .fold(0.0, f64::max);
    assert!(
        gap0 < 1e-6,
        "zero-gain stabiliser differs from the open loop by {gap0} m"
    );
    let stab_csv = tmp.path().join("stab.csv");
    ok(&cli(&[
        "play",
        "--demonstration",
        "--stabilize",
        "--pid-x=0,0,0",
        "--pid-y=0.2,0,0",
        "--csv",
        stab_csv.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&stab_csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let ai = head
        .iter()
        .position(|h| *h == "action_1")
        .expect("correction y column");
    let mut inside = 0.0f64;
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        // The tuned kick's single-support window lies within (0.3, 1.7) s.
        if v[0] < 0.3 || v[0] > 1.7 {
            assert_eq!(v[ai], 0.0, "correction outside the window at {}", v[0]);
        } else {
            inside = inside.max(v[ai].abs());
        }
    }
    assert!(inside > 1e-4, "the stabiliser never acted ({inside} m)");
    let pushed = play_json(
        tmp.path(),
        "pushed",
        &["--demonstration", "--push", "40", "--push-time", "0.5"],
    );
    // The thesis push acts on one physics step of eight: it moves the trunk, by less.
    let thesis = play_json(
        tmp.path(),
        "thesis-push",
        &[
            "--demonstration",
            "--push",
            "40",
            "--push-time",
            "0.5",
            "--thesis-push",
        ],
    );
    assert_eq!(thesis["settings"]["push"]["mode"], "thesis");
    assert_eq!(pushed["settings"]["push"]["mode"], "window");
    // How far the trunk is from the unpushed kick's in the horizontal plane, over the first n
    // control steps (to the push's end: later a fall dominates).
    let off = |v: &serde_json::Value, n: usize| {
        points(&v["trunk_pos"])
            .iter()
            .zip(points(&base["trunk_pos"]))
            .take(n)
            .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
            .fold(0.0, f64::max)
    };
    // The push spans control steps 15..25 (0.5 s + 1/3 s at 30 Hz).
    let (d_thesis, d_window) = (off(&thesis, 26), off(&pushed, 26));
    assert!(
        d_thesis > 1e-4 && d_thesis < 0.5 * d_window,
        "by the push's end: thesis push {d_thesis} m, sustained {d_window} m"
    );
    // --stand: no kick, the start pose held; the ball stays, the trunk does not travel. A sustained
    // 30 N push backwards knows it over, the thesis push of the same force does not.
    let still = play_json(
        tmp.path(),
        "stand",
        &["--demonstration", "--stand", "--horizon", "2"],
    );
    assert_eq!(still["source"], "stand");
    assert!(
        still["ball_distance"].as_f64().unwrap() < 1e-3,
        "{}",
        still["ball_distance"]
    );
    let travel = off(&still, usize::MAX);
    let p = points(&still["trunk_pos"]);
    // (It settles by about 1 cm in its first control steps, then stays.)
    let drift =
        ((p[p.len() - 1][0] - p[5][0]).powi(2) + (p[p.len() - 1][1] - p[5][1]).powi(2)).sqrt();
    assert!(drift < 2e-3, "the standing robot's trunk drifted {drift} m");
    assert!(
        travel > 0.01,
        "standing looks like the kick ({travel} m apart)"
    );
    assert_eq!(still["fell"], false);
    let stand_push = |mode: &[&str]| {
        let mut a = vec![
            "--demonstration",
            "--stand",
            "--horizon",
            "2",
            "--push",
            "30",
            "--push-time",
            "0.5",
            "--push-direction",
            "180",
        ];
        a.extend_from_slice(mode);
        play_json(tmp.path(), &format!("stand-push{}", mode.len()), &a)
    };
    assert_eq!(stand_push(&[])["fell"], true, "a sustained 30 N push");
    assert_eq!(
        stand_push(&["--thesis-push"])["fell"],
        false,
        "the thesis's 30 N push"
    );

    // --episodes: the push test in MuJoCo C, each episode its own seeded push draw.
    let runs: Vec<serde_json::Value> = (0..2)
        .map(|k| {
            play_json(
                tmp.path(),
                &format!("pushes{k}"),
                &["--demonstration", "--push", "20", "--episodes", "4"],
            )
        })
        .collect();
    let m = &runs[0]["episodes"];
    assert_eq!(m, &runs[1]["episodes"], "same seed, same push test");
    let rows = m["per_episode"].as_array().unwrap();
    assert_eq!((m["episodes"].as_u64(), rows.len()), (Some(4), 4));
    let times: Vec<f64> = rows
        .iter()
        .map(|r| r["push_time"].as_f64().unwrap())
        .collect();
    assert!(times.iter().all(|t| (0.0..2.0).contains(t)), "{times:?}");
    assert!(
        times.windows(2).all(|w| w[0] != w[1]),
        "every episode its own push: {times:?}"
    );
    let falls = rows.iter().filter(|r| r["fell"] == true).count();
    assert_eq!(m["falls"].as_u64(), Some(falls as u64));

    // --video films the played states through the renderer.
    let gif = tmp.path().join("kick.gif");
    let out = ok(&cli(&[
        "play",
        "--demonstration",
        "--horizon",
        "0.5",
        "--video",
        gif.to_str().unwrap(),
    ]));
    assert!(out.contains("frames"), "{out}");
    let bytes = std::fs::read(&gif).unwrap();
    assert!(
        bytes.starts_with(b"GIF8") && bytes.len() > 10_000,
        "{} bytes",
        bytes.len()
    );

    // Bad input: a clear message, non-zero exit, nothing written.
    let csv = tmp.path().join("no/such/dir/play.csv");
    for (args, want) in [
        (
            vec!["play", "--policy", "/nonexistent/policy.safetensors"],
            "policy file not found",
        ),
        (vec!["play"], "nothing to run"),
        (vec!["play", "--demonstration", "--horizon=-1"], "--horizon"),
        (
            vec!["play", "--demonstration", "--leg-gain-scale", "0"],
            "--leg-gain-scale",
        ),
        (vec!["play", "--demonstration", "--noise-gyro=-1"], "noise"),
        (
            vec!["play", "--demonstration", "--scene", "/nonexistent.xml"],
            "cannot load the MuJoCo scene",
        ),
        (
            vec!["play", "--demonstration", "--csv", csv.to_str().unwrap()],
            "--csv",
        ),
        (
            vec!["play", "--policy", POLICY, "--stabilize"],
            "--demonstration",
        ),
        (
            vec!["play", "--demonstration", "--video", "kick.avi"],
            ".mp4 or .gif",
        ),
        (
            vec![
                "play",
                "--demonstration",
                "--video",
                "k.gif",
                "--scene",
                "assets/wolfgang/scene.xml",
            ],
            "--scene",
        ),
        (
            vec![
                "play",
                "--demonstration",
                "--push",
                "10",
                "--push-time",
                "nan",
            ],
            "--push-time",
        ),
        (
            vec!["play", "--demonstration", "--horizon", "0.01"],
            "shorter than one control step",
        ),
        (
            vec!["play", "--demonstration", "--stabilize", "--pid-y", "1,2"],
            "P,I,D",
        ),
    ] {
        let o = cli(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    }
    assert!(!csv.exists());
}

/// configs/kick_params/push_robust.toml, the default demonstration, does what its header says: with
/// a converged solve it stands, kicks >= 1 m, and under the thesis's 30 N push test (20 kicks, the
/// same draws for both) it falls less often than the earlier tuned.toml.
#[test]
fn the_push_robust_kick_stands_kicks_a_metre_and_falls_less_under_thesis_pushes() {
    let tmp = tempfile::tempdir().unwrap();
    // Named explicitly, so the test holds what the file says whatever the default becomes.
    let robust = [
        "--set",
        "kick.params=configs/kick_params/push_robust.toml",
        "--set",
        "kick.speed=0.6724",
    ];
    let tuned = [
        "--set",
        "kick.params=configs/kick_params/tuned.toml",
        "--set",
        "kick.speed=0.653",
    ];
    let run = |name: &str, kick: &[&str], push: bool| {
        let mut a = vec!["--demonstration", "--full-solver"];
        a.extend_from_slice(kick);
        if push {
            a.extend_from_slice(&["--push", "30", "--thesis-push", "--episodes", "20"]);
        }
        play_json(tmp.path(), name, &a)
    };
    let nominal = run("robust", &robust, false);
    assert_eq!(nominal["fell"], false);
    let ball = nominal["ball_distance"].as_f64().unwrap();
    assert!(ball >= 1.0, "ball {ball} m");
    let falls = |v: &serde_json::Value| v["episodes"]["falls"].as_u64().unwrap();
    let (r, d) = (
        falls(&run("robust-push", &robust, true)),
        falls(&run("tuned-push", &tuned, true)),
    );
    assert!(
        r < d,
        "thesis 30 N pushes: push_robust fell {r} of 20, tuned.toml {d}"
    );
}

/// policies/residual-kick-gpu (trained on the GPU machine at 5 solver iterations, its README says
/// how) in MuJoCo C: at training's physics it kicks clearly farther than its demonstration, with the
/// converged solver still farther, and it stands in both.
#[test]
fn the_gpu_policy_kicks_farther_than_its_demonstration_in_mujoco_c_and_stands() {
    let tmp = tempfile::tempdir().unwrap();
    let p = "policies/residual-kick-gpu/policy.safetensors";
    for (solver, margin) in [(&[][..], 0.05), (&["--full-solver"][..], 0.005)] {
        let run = |name: &str, demo: bool| {
            let mut a = vec!["--policy", p];
            if demo {
                a.push("--demonstration");
            }
            a.extend_from_slice(solver);
            play_json(tmp.path(), &format!("{name}{}", solver.len()), &a)
        };
        let (pol, demo) = (run("gpu", false), run("gpu-demo", true));
        assert_eq!(
            (pol["fell"].clone(), demo["fell"].clone()),
            (false.into(), false.into())
        );
        let (b, d) = (
            pol["ball_distance"].as_f64().unwrap(),
            demo["ball_distance"].as_f64().unwrap(),
        );
        assert!(
            b > d + margin,
            "{solver:?}: policy {b} m, demonstration {d} m"
        );
    }
}
