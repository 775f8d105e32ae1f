//! `orchestrator tune-kick` through the real binary (Optuna TPE, kick_engine, MuJoCo C replays):
//! bad search spaces are refused before any work; a small study is interrupted with SIGINT, keeps
//! its finished trials, is resumed to its end, and writes a chosen kick that `reference` plans; a
//! study whose every trial the engine rejects fails and leaves nothing. About two minutes.
mod common;

use common::root;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn tune(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root())
        .arg("tune-kick")
        .arg("--out")
        .arg(out)
        .args(["--threads", "2"])
        .args(extra);
    c
}

fn run(mut c: Command) -> (bool, String, String) {
    let o = c.output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A space over three parameters (the thesis base), so a short study finds standing kicks.
const SPACE: &str =
    "base = \"configs/kick_params/thesis.toml\"\nmax_duration = 2.4\nstartup_trials = 8\n\
[search]\nmove_trunk_back_time = [0.1, 0.5]\nlower_foot_time = [0.15, 0.35]\nspeed = [0.6, 1.4]\n";

#[test]
fn bad_spaces_and_arguments_are_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (text, expect) in [
        (
            "base = \"configs/kick_params/thesis.toml\"\nmax_duration = 2\n[search]\nkick_tme = [0.1, 0.2]\n",
            "'kick_tme' is not a numeric kick parameter",
        ),
        (
            "base = \"configs/kick_params/thesis.toml\"\nmax_duration = 2\n[search]\nkick_time = [0.3, 0.2]\n",
            "low < high",
        ),
        (
            "base = \"nowhere.toml\"\nmax_duration = 2\n[search]\nkick_time = [0.1, 0.2]\n",
            "nowhere.toml",
        ),
        (
            "base = \"configs/kick_params/thesis.toml\"\nmax_duration = 0\n[search]\nkick_time = [0.1, 0.2]\n",
            "max_duration",
        ),
        (
            "base = \"configs/kick_params/thesis.toml\"\nmax_duration = 2\n[search]\n",
            "lists no parameter",
        ),
        ("base = 3\n", "search space"),
    ] {
        let space = tmp.path().join("space.toml");
        std::fs::write(&space, text).unwrap();
        let (ok, _, err) = run(tune(&out, &["--space", space.to_str().unwrap()]));
        assert!(!ok && err.contains(expect), "{text}: {err}");
        assert!(!out.exists(), "a refused study created {}", out.display());
    }
    let (ok, _, err) = run(tune(&out, &["--trials", "0"]));
    assert!(!ok && err.contains("--trials"), "{err}");
    let (ok, _, err) = run(tune(&out, &["--push-force=-1"]));
    assert!(!ok && err.contains("--push-force"), "{err}");
    assert!(!out.exists());
}

#[test]
fn a_study_whose_every_trial_is_rejected_fails_and_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let space = tmp.path().join("space.toml");
    // The thesis kick lasts 1.64 s: every draw of kick_time is too long for 1 s.
    std::fs::write(
        &space,
        "base = \"configs/kick_params/thesis.toml\"\nmax_duration = 1.0\n[search]\nkick_time = [0.1, 0.2]\n",
    )
    .unwrap();
    let (ok, _, err) = run(tune(
        &out,
        &[
            "--space",
            space.to_str().unwrap(),
            "--trials",
            "6",
            "--batch",
            "3",
        ],
    ));
    assert!(!ok, "{err}");
    assert!(
        err.contains("all 6 were rejected") && err.contains("longer than max_duration 1 s"),
        "{err}"
    );
    assert!(!out.exists(), "{} was left behind", out.display());
}

fn lines(p: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut it = text.lines();
    let head: Vec<String> = it.next().unwrap().split(',').map(str::to_string).collect();
    // The error column is last and may be quoted with commas; the others are plain.
    let rows = it
        .map(|l| {
            let mut v: Vec<String> = l.splitn(head.len(), ',').map(str::to_string).collect();
            v.truncate(head.len());
            v
        })
        .collect();
    (head, rows)
}

#[test]
fn a_study_is_interrupted_resumed_and_chooses_a_kick_that_the_engine_plans() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tune");
    let space = tmp.path().join("space.toml");
    std::fs::write(&space, SPACE).unwrap();
    let sp = space.to_str().unwrap();
    // The check of the leading kicks replays them in the env training uses: on the MuJoCo C backend
    // here (no minute of MJX compile; the check's code is the same for both).
    let common_args = [
        "--backend",
        "mujoco",
        "--space",
        sp,
        "--batch",
        "8",
        "--pushes",
        "1",
        "--verify-pushes",
        "3",
    ];

    // 1. SIGINT once the first batches are in: the process stops after its batch, keeps the trials.
    let mut cmd = tune(&out, &common_args);
    cmd.args(["--trials", "400", "--no-mjx-check"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let child = cmd.spawn().unwrap();
    let log = out.join("trials.jsonl");
    let t0 = Instant::now();
    while std::fs::read_to_string(&log)
        .map(|s| s.lines().count() < 16)
        .unwrap_or(true)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no trials after 300 s"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let o = child.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("stopping after this batch"), "{stderr}");
    assert!(stdout.contains("interrupted"), "{stdout}");
    let first = lines(&log);
    let n = first.len();
    assert!((16..400).contains(&n), "{n} trials after the interrupt");
    assert_eq!(
        first[0]["user_attrs"]["base"], true,
        "trial 0 is not the base parameters"
    );
    let (head, rows) = csv(&out.join("trials.csv"));
    assert_eq!(
        rows.len(),
        n,
        "trials.csv does not list every finished trial"
    );
    assert!(head.contains(&"ball_distance".to_string()) && head.contains(&"speed".to_string()));

    // 2. Starting again without --resume is refused; --resume continues to the new total.
    let (ok, _, err) = run(tune(&out, &["--space", sp, "--trials", "8"]));
    assert!(!ok && err.contains("--resume"), "{err}");
    let total = n + 16;
    let mut c = tune(&out, &common_args);
    c.args([
        "--trials",
        &total.to_string(),
        "--resume",
        "--mjx-candidates",
        "1",
    ]);
    let (ok, stdout, err) = run(c);
    assert!(ok, "{err}");
    assert!(!stdout.contains("interrupted"), "{stdout}");
    let all = lines(&log);
    assert_eq!(all.len(), total);
    let mut numbers: Vec<u64> = all.iter().map(|r| r["number"].as_u64().unwrap()).collect();
    numbers.sort();
    assert_eq!(numbers, (0..total as u64).collect::<Vec<_>>());
    for old in &first {
        let again = all.iter().find(|r| r["number"] == old["number"]).unwrap();
        assert_eq!(
            again["params"], old["params"],
            "a finished trial changed on resume"
        );
    }

    // 3. The outputs: one chosen trial, on the front, whose parameters are the chosen file's.
    let (head, rows) = csv(&out.join("trials.csv"));
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    assert_eq!(rows.len(), total);
    let chosen: Vec<&Vec<String>> = rows.iter().filter(|r| r[col("chosen")] == "1").collect();
    assert_eq!(chosen.len(), 1, "exactly one trial is chosen");
    let c = chosen[0];
    assert_eq!(
        c[col("front")],
        "1",
        "the chosen trial is not on the Pareto front"
    );
    let (fh, front) = csv(&out.join("front.csv"));
    assert_eq!(fh, head);
    assert_eq!(
        front.len(),
        rows.iter().filter(|r| r[col("front")] == "1").count()
    );
    let params = std::fs::read_to_string(out.join("kick_params.toml")).unwrap();
    for name in ["move_trunk_back_time", "lower_foot_time"] {
        let want: f64 = c[col(name)].parse().unwrap();
        let line = params
            .lines()
            .find(|l| l.starts_with(&format!("{name} = ")))
            .unwrap();
        let got: f64 = line.split('=').nth(1).unwrap().trim().parse().unwrap();
        assert!(
            (got - want).abs() < 1e-12,
            "{name}: file {got}, trial {want}"
        );
    }
    let speed: f64 = c[col("speed")].parse().unwrap();
    let overlay = std::fs::read_to_string(out.join("kick.toml")).unwrap();
    assert!(overlay.contains(&format!("speed = {speed}")), "{overlay}");
    let png = std::fs::read(out.join("front.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");

    // The final check replays the chosen kick again: its nominal replay is the trial's.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let ch = &s["chosen"];
    assert_eq!(
        ch["mujoco_check"]["nominal"]["ball_distance"],
        ch["measures"]["nominal_ball_distance"]
    );
    assert_eq!(ch["mujoco_check"]["push"]["episodes"], 3);
    // The MJX env (float32, another implementation of the replay) kicks the same kick about as far as
    // the study's MuJoCo C replay: where a kick is marginal the two part ways, so only a loose band.
    let ball = ch["mjx_check"]["ball_distance"].as_f64().unwrap();
    let nominal = ch["measures"]["nominal_ball_distance"].as_f64().unwrap();
    assert!(
        (ball - nominal).abs() < 0.05 + 0.3 * nominal,
        "MJX {ball} m, MuJoCo C {nominal} m: {}",
        ch["mjx_check"]
    );
    assert_eq!(s["mjx_candidates"].as_array().unwrap().len(), 1);
    assert_eq!(ch["mjx_check"]["number"], ch["number"]);

    // 4. The chosen file is a kick the engine plans (reference with the chosen speed).
    let ref_out = tmp.path().join("ref");
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args([
            "reference",
            "--out",
            ref_out.to_str().unwrap(),
            "--kick-params",
        ])
        .arg(out.join("kick_params.toml"))
        .args(["--speed", &speed.to_string()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let duration: f64 = c[col("duration")].parse().unwrap();
    assert!(
        String::from_utf8_lossy(&o.stdout).contains(&format!("duration        {duration:.3} s"))
    );
}

/// The thesis push and the push screening through the binary: the study and its checks run with
/// the thesis push, the leading kicks are screened with their own pushes and the choice is one of
/// them, and the push mode is part of the study (resuming with another mode is refused).
#[test]
fn a_thesis_push_study_screens_its_leading_kicks() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("tune");
    let space = tmp.path().join("space.toml");
    std::fs::write(&space, SPACE).unwrap();
    let args = [
        "--space",
        space.to_str().unwrap(),
        "--batch",
        "8",
        "--pushes",
        "1",
        "--push-force",
        "30",
        "--verify-pushes",
        "4",
        "--no-mjx-check",
    ];
    let mut c = tune(&out, &args);
    c.args(["--trials", "16", "--thesis-push", "--push-candidates", "3"]);
    let (ok, stdout, err) = run(c);
    assert!(ok, "{stdout}\n{err}");
    assert!(stdout.contains("thesis pushes"), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["push_mode"], "thesis");
    assert_eq!(s["chosen"]["mujoco_check"]["push"]["mode"], "thesis");
    let screened = s["push_screening"].as_array().unwrap();
    assert_eq!(screened.len(), 3, "{s}");
    // The screening replays each kick again (MuJoCo C is deterministic): its nominal replay is the
    // study's measure of that trial.
    let (head, rows) = csv(&out.join("trials.csv"));
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    for e in screened {
        let row = rows
            .iter()
            .find(|r| r[col("number")] == e["number"].to_string())
            .unwrap_or_else(|| panic!("trial {} not in trials.csv", e["number"]));
        let study: f64 = row[col("nominal_ball_distance")].parse().unwrap();
        let again = e["ball_distance"].as_f64().unwrap();
        assert!(
            (study - again).abs() < 1e-9,
            "trial {}: {study} m, screened {again} m",
            e["number"]
        );
    }
    let chosen = &s["chosen"];
    assert!(
        screened.iter().any(|e| e["number"] == chosen["number"]),
        "the choice is one of the screened kicks: {s}"
    );
    let rule = chosen["rule"].as_str().unwrap();
    assert!(rule.contains("screened with 4 pushes each"), "{rule}");
    let own = screened
        .iter()
        .find(|e| e["number"] == chosen["number"])
        .unwrap();
    assert!(
        rule.contains(&format!("(this one: {} fell)", own["falls"])),
        "{rule} / {own}"
    );
    // The push mode belongs to the study: resuming it with the sustained push is refused.
    let mut c = tune(&out, &args);
    c.args(["--trials", "24", "--resume"]);
    let (ok, _, err) = run(c);
    assert!(!ok, "a resume with another push mode went through");
    assert!(err.contains("the configuration differs"), "{err}");
}
