//! `orchestrator study` through the real binary: bad study files are refused before any training
//! starts; a real study (MJX physics, Brax PPO) is stopped by its deadline, resumed by a second call
//! to the end, skipped by a third, and reported (study.md / study.csv / study.png). Slow: minutes.
mod common;

use common::root;
use std::path::Path;
use std::process::Command;

fn study(spec: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .arg("study")
        .arg("--spec")
        .arg(spec)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn bad_study_files_are_refused_before_any_run_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (text, expect) in [
        (
            "[[variant]]\nname = \"a\"\n[[variant]]\nname = \"a\"\n",
            "variant \"a\" appears twice",
        ),
        (
            "[[variant]]\nname = \"../x\"\n",
            "must be letters, digits",
        ),
        (
            "preset = \"quick\"\n[[variant]]\nname = \"ok\"\n[[variant]]\nname = \"bad\"\nset = [\"ppo.num_envs=0\"]\n",
            "`ppo.num_envs` = 0 is outside",
        ),
        (
            "preset = \"quick\"\n[[variant]]\nname = \"ok\"\n[[variant]]\nname = \"typo\"\nset = [\"reward.task_wieght=0.7\"]\n",
            "unknown key `reward.task_wieght`",
        ),
        (
            "preset = \"quick\"\n[[variant]]\nname = \"ok\"\n[[variant]]\nname = \"heavy\"\nset = [\"reward.task_weight=11\"]\n",
            "`reward.task_weight` = 11 is outside",
        ),
        ("preset = \"quick\"\n", "variant"),
        ("[[variant]]\nname = \"a\"\nsets = []\n", "unknown field `sets`"),
        // Grids: a value that is no state, names that do not match the values, a results table
        // whose rows are no axis, a sweep that is no sweep.
        (
            "[[axis]]\nkey = \"env.observation\"\nvalues = [\"PhaseState\", \"PhaseStat\"]\n",
            "variant \"PhaseStat\"",
        ),
        (
            "[[axis]]\nkey = \"train.seed\"\nvalues = [0, 1]\nnames = [\"s0\"]\n",
            "has 1 names for 2 values",
        ),
        (
            "[[axis]]\nkey = \"train.seed\"\nvalues = [0]\n[results]\nrows = [\"env.action\"]\n",
            "rows names \"env.action\", which is no [[axis]] key",
        ),
        (
            "[[axis]]\nkey = \"train.seed\"\nvalues = [0]\n[results]\nrows = [\"train.seed\"]\npush_sweep = \"0:250\"\n",
            "push_sweep",
        ),
    ] {
        let spec = tmp.path().join("s.toml");
        std::fs::write(&spec, text).unwrap();
        let o = study(&spec, &out, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{text}");
        assert!(err.contains(expect), "{text}: {err}");
        assert!(!out.exists(), "a refused study created {}", out.display());
    }
}

#[test]
fn a_study_stops_at_its_deadline_resumes_and_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = tmp.path().join("study.toml");
    // Quick preset cut to 2 epochs of one training step (2048 env steps each); the residual action
    // with the best-kick export, the path a GPU study takes. GyroState and the quick preset's 8
    // evaluation envs on the MuJoCo C backend, as train_e2e.rs trains: the two units share their
    // compiled programs. A grid of one cell with a [results] table: the thesis-style report of
    // configs/studies/ablation.toml, built from a real (tiny) study.
    std::fs::write(
        &spec,
        r#"preset = "quick"
set = ["ppo.num_timesteps=4096", "train.num_evals=3", "train.export=best", "sim.backend=mujoco", "env.residual_scale=0.25"]
[[axis]]
key = "env.observation"
values = ["GyroState"]
names = ["gyro"]
[[axis]]
key = "env.action"
values = ["residual"]
names = ["res"]
[results]
rows = ["env.observation", "env.action"]
trials = 2
push_sweep = "0:50:50"
push_episodes = 2
best = 1
"#,
    )
    .unwrap();
    let out = tmp.path().join("out");
    // Deadline 1 s: the run gets SIGINT as it starts or compiles (the study starts it with the signal
    // blocked, so it waits for the run's handler either way), finishes its first epoch, checkpoints.
    let o = study(&spec, &out, &["--deadline", "1", "--grace", "1800"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("deadline: asking 1 run(s)"), "{stdout}");
    let run = out.join("gyro-res");
    assert!(run.join("checkpoints/2048/state.json").exists(), "{stdout}");
    assert!(
        !run.join("policy.safetensors").exists(),
        "interrupted: no policy yet"
    );
    // Stopped before its 2048-step evaluation: the table has the initial one, no final kick.
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    assert!(md.contains("| gyro-res |  | 0 |"), "{md}");
    assert!(md.contains("(unfinished)"), "{md}");

    // No deadline: the second call resumes the run to the end.
    let o = study(&spec, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(out.join("gyro-res.log")).unwrap();
    assert!(log.contains("resumed from"), "{log}");
    // Without a terminal: the setup steps and one line per evaluation, with the ETA once measured.
    assert!(
        log.contains("setting up the env")
            && log.contains("compiling the training step")
            && log.contains("step 4096/4096"),
        "{log}"
    );
    assert!(run.join("policy.safetensors").exists());
    // The exported policy is evaluated over its trials in converged MuJoCo C and reported so.
    let trials: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("trials.json")).unwrap()).unwrap();
    assert_eq!(trials["physics"], "MuJoCo C, Newton 100 / 50", "{trials}");
    assert_eq!(trials["episodes"], 2);
    assert!(trials["perturbed"].is_object(), "{trials}");
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    let row = md.lines().find(|l| l.starts_with("| gyro-res |")).unwrap();
    let ball = trials["ball_distance"]["mean"].as_f64().unwrap();
    assert!(row.contains(&format!("{ball:.3} (mean of 2)")), "{row}");
    // The results: Table 5.1's row from the trials, the demonstration over the same trials, the
    // push sweep of the best row (with the demonstration beside it) and both figures.
    let results = std::fs::read_to_string(out.join("results.md")).unwrap();
    let row = results
        .lines()
        .find(|l| l.starts_with("| GyroState | residual | 1 of 1 |"))
        .unwrap_or_else(|| panic!("{results}"));
    assert!(row.contains(&format!("| {ball:.3} |")), "{row}");
    assert!(results.contains("| demonstration | | |"), "{results}");
    assert!(
        out.join("demonstration.json").exists()
            && out.join("push/GyroState-residual/push.json").exists()
    );
    let push = results
        .lines()
        .find(|l| l.starts_with("| GyroState / residual (gyro-res) | 100 / 100 |"))
        .unwrap_or_else(|| panic!("unpushed, it stands as in its trials: {results}"));
    assert_eq!(push.matches(" / ").count(), 3, "{push}");
    assert!(
        out.join("img/results_curves.png").exists() && out.join("img/results_push.png").exists()
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["interrupted"], false);
    assert_eq!(s["step"], 4096);
    let csv = std::fs::read_to_string(out.join("study.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    // Evaluations at 0 (first call), 2048 (the resumed run's initial one: the first call stopped before
    // it) and 4096.
    let steps: Vec<&str> = rows.iter().map(|r| r.split(',').nth(1).unwrap()).collect();
    assert_eq!(steps, ["0", "2048", "4096"], "{csv}");
    // Each row is the run's own evaluation (metrics.csv, written by the trainer), read back right.
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = metrics.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let evals: Vec<Vec<&str>> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c[col("kind")] == "eval")
        .collect();
    assert_eq!(evals.len(), rows.len(), "{metrics}");
    for (r, e) in rows.iter().zip(&evals) {
        let c: Vec<&str> = r.split(',').collect();
        let num = |s: &str| s.parse::<f64>().unwrap();
        assert_eq!(num(c[1]), num(e[col("step")]), "{r}");
        for (i, key) in [
            (4, "eval/episode_final_ball_distance"),
            (5, "eval/episode_fell"),
        ] {
            assert!((num(c[i]) - num(e[col(key)])).abs() < 1e-4, "{key}: {r}");
        }
    }
    // The untrained residual policy replays the demonstration: the ball goes about 1 m.
    let first_ball: f64 = rows[0].split(',').nth(4).unwrap().parse().unwrap();
    assert!(first_ball > 0.8, "{csv}");
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    assert!(md.contains("| gyro-res |  | 4096 |"), "{md}");
    assert!(!md.contains("(unfinished)"), "{md}");
    assert!(out.join("study.png").exists() && run.join("learning.png").exists());

    // A third call finds it finished and evaluated: nothing runs, the report is the same.
    let o = study(&spec, &out, &[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("gyro-res: finished earlier, skipped"),
        "{stdout}"
    );
    assert!(!stdout.contains("evaluating:"), "{stdout}");
    assert_eq!(
        std::fs::read_to_string(out.join("results.md")).unwrap(),
        results
    );
    let o = study(&spec, &out, &["--only", "nope"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("matches no variant"));
}
