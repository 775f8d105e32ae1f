//! `orchestrator eval` and `orchestrator render` as a user runs them: the real binary on the
//! demonstration and on a tiny policy run directory (a policy that holds walkready, written by
//! jax_env.evaluation.evaluate.write_constant_policy, with a hand-written metrics.csv), through real MJX physics.
//! Slow (XLA compile of the evaluation rollout: about a minute per variant on 2 cores; the persistent
//! cache in .jax_cache is shared by the invocations), so the Python runs sit in one sequential test.
mod common;

use common::{python, root};
use std::path::Path;
use std::process::{Command, Output};

fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .env("TF_CPP_MIN_LOG_LEVEL", "3")
        .args(args)
        .output()
        .unwrap()
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Run the CLI, assert it fails with `needle` in its stderr, and return the stderr.
fn fails_with(args: &[&str], needle: &str) -> String {
    let o = cli(args);
    let (out, err) = text(&o);
    assert!(
        !o.status.success() && err.contains(needle),
        "{args:?}: expected an error containing {needle:?}\nstdout: {out}\nstderr: {err}"
    );
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A run directory as `train` leaves it, with a constant walkready policy and a hand-written metrics.csv.
fn tiny_run(dir: &Path) {
    let o = cli(&["reference", "--out", s(&dir.join("reference"))]);
    assert!(o.status.success(), "{:?}", text(&o));
    std::fs::write(
        dir.join("config.toml"),
        "# the built-in defaults (a run of `train` writes its resolved config here)\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("metrics.csv"),
        "step,kind,elapsed_s,eval/episode_reward\n0,eval,1,12.0\n1000,train,2,\n2000,eval,3,33.5\n3000,eval,4,36.25\n4000,eval,5,30.0\n",
    )
    .unwrap();
    let code = format!(
        "import tomllib\n\
         from jax_env.evaluation import evaluate\n\
         from jax_env.env import reference\n\
         from jax_env.env.kick import KickEnv\n\
         cfg = tomllib.load(open('configs/default.toml', 'rb'))\n\
         env = KickEnv(reference.load_reference({:?}), cfg)\n\
         evaluate.write_constant_policy(env, {:?})\n",
        s(&dir.join("reference/reference.safetensors")),
        s(&dir.join("policy.safetensors"))
    );
    let o = Command::new(python())
        .current_dir(root())
        .env("TF_CPP_MIN_LOG_LEVEL", "3")
        .args(["-c", &code])
        .output()
        .expect("the project venv (scripts/test creates it)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn argument_and_run_directory_errors_are_clear() {
    let tmp = tempfile::tempdir().unwrap();
    fails_with(&["eval"], "give --policy");
    fails_with(
        &["eval", "--episodes", "0", "--demonstration"],
        "--episodes",
    );
    fails_with(
        &["eval", "--demonstration", "--thesis-push"],
        "--push <NEWTONS>",
    );
    fails_with(
        &["eval", "--demonstration", "--push=-3"],
        "the push force must be >= 0",
    );
    fails_with(
        &["eval", "--demonstration", "--stable-rule", "max"],
        "possible values: abs, thesis",
    );
    fails_with(
        &["eval", "--demonstration", "--action-noise=-0.1"],
        "expected a std in [0, 10]",
    );
    let missing = tmp.path().join("nope/policy.safetensors");
    fails_with(
        &["eval", "--policy", s(&missing)],
        &format!("policy file not found: {}", missing.display()),
    );
    // A policy file outside a run directory: no config next to it.
    let lonely = tmp.path().join("policy.safetensors");
    std::fs::write(&lonely, b"whatever").unwrap();
    fails_with(
        &["eval", "--policy", s(&lonely)],
        "has no config.toml or config.json",
    );
    std::fs::write(tmp.path().join("config.toml"), "[sim]\nhorizon_s = 3.0\n").unwrap();
    fails_with(
        &["eval", "--policy", s(&lonely)],
        "has no reference/reference.safetensors",
    );
    fails_with(
        &["eval", "--policy", s(&lonely), "--preset", "quick"],
        "cannot be combined with --policy",
    );
    std::fs::write(tmp.path().join("config.toml"), "[sim]\nbogus = 1\n").unwrap();
    fails_with(&["eval", "--policy", s(&lonely)], "bogus");
    fails_with(
        &["render", "--demonstration", "--out", "kick.avi"],
        ".mp4 or .gif",
    );
    fails_with(
        &[
            "render",
            "--demonstration",
            "--out",
            "kick.gif",
            "--fps",
            "0",
        ],
        "--fps must be in (0, 240]",
    );
    fails_with(&["render", "--out", "kick.gif"], "give --policy");
    fails_with(
        &[
            "render",
            "--demonstration",
            "--out",
            "k.gif",
            "--camera",
            "drone",
        ],
        "possible values: kick, robot",
    );
    // Checked in Rust before any compile, in the user's words (no Python class names).
    let err = fails_with(
        &[
            "render",
            "--demonstration",
            "--out",
            "k.mp4",
            "--width",
            "321",
        ],
        "mp4 (H.264) needs an even width and height",
    );
    assert!(!err.contains("RenderError"), "{err}");
    let file = tmp.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let under_file = file.join("result.json");
    let err = fails_with(
        &["eval", "--demonstration", "--json", s(&under_file)],
        "--json: cannot write the result",
    );
    // The path once, the OS error once, and no evaluation before the refusal.
    assert_eq!(err.matches(s(&under_file)).count(), 1, "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    assert!(!err.contains("evaluating"), "{err}");
    let err = fails_with(
        &["render", "--demonstration", "--out", s(&file.join("k.gif"))],
        "--out: cannot write the video",
    );
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    // The push sweep: its range and its output folder are checked before any work.
    for (sweep, needle) in [
        ("0:100", "expected START:STOP:STEP"),
        ("100:0:10", "STOP >= START"),
        ("0:100:0", "STEP > 0"),
        ("0:1000:1", "at most 64"),
        ("0:x:10", "is not a number"),
    ] {
        fails_with(&["eval", "--demonstration", "--push-sweep", sweep], needle);
    }
    fails_with(
        &[
            "eval",
            "--demonstration",
            "--push-sweep",
            "0:50:25",
            "--push",
            "10",
        ],
        "cannot be used with",
    );
    fails_with(&["eval", "--demonstration", "--out", "x"], "--push-sweep");
    let err = fails_with(
        &[
            "eval",
            "--demonstration",
            "--push-sweep",
            "0:50:25",
            "--out",
            s(&file),
        ],
        "--out: cannot write the sweep",
    );
    assert!(!err.contains("push sweep of"), "{err}");
    for (args, path) in [
        (
            vec!["policy", "info", "/nonexistent/policy.safetensors"],
            "/nonexistent/policy.safetensors",
        ),
        (vec!["policy", "info", s(tmp.path())], s(tmp.path())),
        (
            vec![
                "reference",
                "--kick-params",
                "/nonexistent.toml",
                "--out",
                s(&tmp.path().join("r")),
            ],
            "/nonexistent.toml",
        ),
    ] {
        let err = fails_with(&args, path);
        assert_eq!(err.matches("os error").count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn eval_and_render_the_demonstration_and_a_tiny_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    std::fs::create_dir(&run).unwrap();
    tiny_run(&run);
    let policy = run.join("policy.safetensors");

    // 1. The demonstration replay: kicks the ball about 1 m and stays up through the kick.
    let json = tmp.path().join("demo.json");
    let o = cli(&[
        "eval",
        "--demonstration",
        "--episodes",
        "1",
        "--json",
        s(&json),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    // The table: its header line, then the row (Python libraries may print notes before it).
    let mut table = out.lines().skip_while(|l| !l.starts_with("State"));
    let head = table.next().unwrap_or("");
    for col in [
        "State",
        "Action",
        "Time to stability [s]",
        "Distance [m]",
        "Fallen",
        "Timesteps (r = 35, thesis criterion)",
    ] {
        assert!(head.contains(col), "table header lacks {col:?}:\n{out}");
    }
    assert!(
        table.next().unwrap_or("").starts_with("Demonstration"),
        "{out}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r["episodes"], 1);
    assert!(r["ball_distance"]["mean"].as_f64().unwrap() > 0.5, "{r}");
    let kick = r["kick_duration"].as_f64().unwrap();
    match r["per_episode"]["fall_time"][0].as_f64() {
        Some(t) => assert!(t > kick, "the demonstration fell during the kick, at {t} s"),
        None => assert_eq!(r["fall_rate"], 0.0),
    }
    assert!(r["push"].is_null() && r["run_dir"].is_null());
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");

    // 1b. Perturbed episodes ([perturb]): they differ from one another (the ball starts up to 1 cm
    //     off, a push, latency), the table says what they drew from, and the seed repeats them.
    let perturbed = |seed: &str, json: &Path| {
        let o = cli(&[
            "eval",
            "--demonstration",
            "--perturbed",
            "--action-noise",
            "0.05",
            "--episodes",
            "8",
            "--seed",
            seed,
            "--json",
            s(json),
        ]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}\n{err}");
        assert!(out.contains("perturbed episodes (seed"), "{out}");
        assert!(out.contains("action noise: Gaussian, std 0.050"), "{out}");
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
        r
    };
    let (a, b) = (tmp.path().join("p1.json"), tmp.path().join("p2.json"));
    let (r1, r2) = (perturbed("4", &a), perturbed("4", &b));
    assert_eq!(r1["perturbed"]["ball_offset_m"], 0.01, "{r1}");
    let d1 = r1["per_episode"]["ball_distance"].as_array().unwrap();
    assert!(
        d1.iter().any(|d| d != &d1[0]),
        "the perturbed episodes are identical: {d1:?}"
    );
    assert_eq!(r1["per_episode"], r2["per_episode"]);

    // 2. The walkready policy of the tiny run: the ball stays put; metrics.csv gives the first
    //    evaluation step with reward >= 35.
    let json = tmp.path().join("policy.json");
    let o = cli(&[
        "eval",
        "--policy",
        s(&policy),
        "--episodes",
        "1",
        "--json",
        s(&json),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    let row = out
        .lines()
        .skip_while(|l| !l.starts_with("State"))
        .nth(1)
        .unwrap_or("");
    assert!(
        row.contains("Joint") && row.split_whitespace().any(|t| t == "3000"),
        "{out}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let dist = r["ball_distance"]["max"].as_f64().unwrap();
    assert!(
        dist < 0.1,
        "a policy holding walkready moved the ball {dist} m:\n{out}"
    );
    assert_eq!(r["timesteps_to_reward"]["step"], 3000);
    assert_eq!(r["run_dir"].as_str(), Some(s(&run)));
    // (A threshold never reached prints "not reached": cmd::eval's unit tests and test_evaluate.py.)

    // 3. A broken policy file in a good run directory: Python's loader names it.
    let broken = run.join("broken.safetensors");
    std::fs::write(&broken, b"garbage, not safetensors").unwrap();
    let o = cli(&["eval", "--policy", s(&broken), "--episodes", "1"]);
    let (_, err) = text(&o);
    assert!(
        !o.status.success() && err.contains("broken.safetensors") && !err.contains("Traceback"),
        "{err}"
    );

    // 4. The push sweep of the tiny run: policy and demonstration, both push modes, 0 and 150 N,
    //    2 episodes each, in one batched run; push.json and push.png land in --out, made for them.
    let sweeps = tmp.path().join("sweeps").join("tiny");
    let o = cli(&[
        "eval",
        "--policy",
        s(&policy),
        "--push-sweep",
        "0:150:150",
        "--episodes",
        "2",
        "--out",
        s(&sweeps),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(
        out.contains("policy, sustained push") && out.contains("demonstration, thesis push"),
        "{out}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sweeps.join("push.json")).unwrap()).unwrap();
    assert_eq!(r["forces"], serde_json::json!([0.0, 150.0]));
    assert_eq!(r["episodes"], 2);
    let demo = &r["curves"]["demonstration"]["window"];
    assert_eq!(demo["fall_rate"][0], 0.0, "{r}");
    assert!(demo["ball_distance_mean"][0].as_f64().unwrap() > 0.5, "{r}");
    // 150 N for 1/3 s (50 N s) knocks the 7 kg robot over.
    assert_eq!(demo["fall_rate"][1], 1.0, "{r}");
    let held = r["curves"]["policy"]["window"]["ball_distance_mean"][0]
        .as_f64()
        .unwrap();
    assert!(held < 0.1, "the walkready policy moved the ball {held} m");
    let png = std::fs::read(sweeps.join("push.png")).unwrap();
    assert!(png.len() > 1000 && png.starts_with(b"\x89PNG"), "push.png");

    // 5. Render the demonstration (same compiled rollout as step 1) to mp4 (the gif writer:
    //    test_render.py).
    for (ext, frames) in [("mp4", 6)] {
        let video = tmp.path().join(format!("kick.{ext}"));
        let o = cli(&[
            "render",
            "--demonstration",
            "--out",
            s(&video),
            "--width",
            "64",
            "--height",
            "48",
            "--fps",
            "10",
            "--duration",
            "0.5",
            "--camera",
            "robot",
        ]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{out}\n{err}");
        assert!(
            out.contains(&format!("({frames} frames, 64x48")) && out.contains("ghost"),
            "{out}"
        );
        let code = format!(
            "import imageio.v3 as iio; print(iio.imread({:?}, index=None).shape)",
            s(&video)
        );
        let o = Command::new(python())
            .current_dir(root())
            .args(["-c", &code])
            .output()
            .unwrap();
        let shape = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && shape.trim() == format!("({frames}, 48, 64, 3)"),
            "{ext}: {shape} {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn eval_kicks_the_demonstration_on_command_over_a_grid() {
    let tmp = tempfile::tempdir().unwrap();
    fails_with(&["eval", "--command-grid", "-30:30:15"], "--demonstration");
    fails_with(
        &["eval", "--demonstration", "--command-grid", "30:-30:15"],
        "STOP >= START",
    );
    fails_with(
        &["eval", "--demonstration", "--command-speeds", "0.5"],
        "--command-grid",
    );
    // Commands the engine can plan for none of: an error, and no --out folder left behind.
    let none = tmp.path().join("none");
    fails_with(
        &[
            "eval",
            "--demonstration",
            "--command-grid",
            "-75:-60:15",
            "--episodes",
            "1",
            "--out",
            s(&none),
        ],
        "could plan none of the commands",
    );
    assert!(!none.exists());

    // -45 deg is out of the left leg's reach at the thesis ball; 0 deg is the default kick.
    let out = tmp.path().join("commands");
    let o = cli(&[
        "eval",
        "--demonstration",
        "--command-grid",
        "-45:0:45",
        "--episodes",
        "1",
        "--out",
        s(&out),
    ]);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{stdout}\n{err}");
    assert!(stdout.contains("not plannable"), "{stdout}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("commands.json")).unwrap()).unwrap();
    assert_eq!(r["format"], "deepkick.commands");
    assert_eq!(r["summary"]["evaluated"], 1);
    assert_eq!(r["summary"]["unplannable"], 1);
    let c = &r["commands"];
    assert_eq!(c[0]["direction_deg"], -45.0);
    assert!(
        c[0]["unplannable"]
            .as_str()
            .unwrap()
            .contains("cannot be kicked"),
        "{r}"
    );
    assert!(c[1]["ball_distance"].as_f64().unwrap() > 0.5, "{r}");
    assert_eq!(c[1]["fall_rate"], 0.0);
    // The default kick launches within 15 deg of straight ahead (6 deg measured).
    assert!(
        c[1]["abs_direction_error_deg"].as_f64().unwrap() < 15.0,
        "{r}"
    );
    assert!(r["physics"].as_str().unwrap().contains("MuJoCo C"), "{r}");
    let png = std::fs::read(out.join("commands.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
}
