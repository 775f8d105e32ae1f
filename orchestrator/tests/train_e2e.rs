//! End to end on CPU: `orchestrator train --preset quick` (real MuJoCo C physics, real Brax PPO, through the
//! pyo3 bridge), stopped by a SIGTERM sent as it starts (at its first epoch), then resumed past a damaged newest
//! checkpoint to the full step count, and resumed once more when finished (nothing to do);
//! then the exported policy runs in Rust (kick_policy) and matches JAX, and the Rust observation builder
//! matches the env. Slow (XLA compile): minutes.
mod common;

use common::root;
use kick_policy::{Actor, ObservationBuilder, Policy, SensorReadings};
use std::path::Path;
use std::process::{Command, Stdio};

fn train(dir: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
    c.current_dir(root())
        .args([
            "train",
            "--backend",
            "mujoco",
            "--preset",
            "quick",
            "--set",
            "env.observation=GyroState",
            // The residual action, as study_cli.rs trains it: the two units share one set of
            // compiled programs (the joint action through the CLI: multi_device.rs).
            "--set",
            "env.action=residual",
            "--set",
            "env.residual_scale=0.25",
            // 6 epochs of one training step (2048 env steps), so that two interruptions still leave
            // work to resume; more steps would only add CPU time, not coverage.
            "--set",
            "train.num_evals=7",
            "--set",
            "ppo.num_timesteps=12288",
            "--run-dir",
        ])
        .arg(dir)
        .args(extra);
    c
}

fn checkpoints(dir: &Path) -> Vec<u64> {
    let mut v: Vec<u64> = std::fs::read_dir(dir.join("checkpoints"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter_map(|e| e.file_name().to_string_lossy().parse().ok())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Spawn `cmd` with SIGINT and SIGTERM blocked (as `orchestrator study` starts its runs), send
/// `signal` at once, and return the finished run's stdout (asserting a clean exit). The signal waits
/// for the run's handler, so wherever the run is when it arrives, it stops at its first chance: the
/// end of its first brax epoch.
fn interrupt_at_start(mut cmd: Command, signal: &str) -> String {
    use std::os::unix::process::CommandExt;
    // SAFETY: only sigprocmask between fork and exec (async-signal-safe).
    unsafe {
        cmd.pre_exec(|| {
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGINT);
            libc::sigaddset(&mut set, libc::SIGTERM);
            libc::sigprocmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
            Ok(())
        });
    }
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args([&format!("-{signal}"), &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "run interrupted by SIG{signal} must exit cleanly:\n{stdout}"
    );
    assert!(stdout.contains("interrupted; checkpoint saved"), "{stdout}");
    assert!(
        stdout.contains("continue with: ")
            && stdout.contains(" --resume")
            && !stdout.contains("NaN"),
        "{stdout}"
    );
    stdout
}

#[test]
fn quick_training_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let total = 12_288;

    // 1. Train; stop it with SIGTERM (what a batch system sends; Ctrl-C's SIGINT takes the same path
    //    and is sent by `orchestrator study`'s deadline in study_cli.rs) as it starts.
    interrupt_at_start(train(&dir, &[]), "TERM");
    let s = summary(&dir);
    assert_eq!(s["interrupted"], true);
    // Its first epoch (one training step of 2048 env steps), checkpointed, and nothing after it.
    let stopped_at = s["step"].as_u64().unwrap();
    assert_eq!(stopped_at, 2048);
    assert_eq!(
        checkpoints(&dir),
        [stopped_at],
        "checkpoint at the interruption step only"
    );
    assert!(
        !dir.join("policy.safetensors").exists(),
        "no policy from an unfinished run"
    );

    // 2. The run directory is protected: a fresh run or a changed config is refused.
    let o = train(&dir, &[]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("already exists; pass --resume"));
    let o = train(&dir, &["--resume", "--set", "ppo.learning_rate=0.001"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("configuration differs"));

    // 3. A damaged newest checkpoint (half written, as on a full disk) is skipped with a warning and
    //    the run resumes from the one before it, to the full step count; with --force it goes on with
    //    a changed config, which the run directory then holds (its policy file names that one).
    let damaged = dir
        .join("checkpoints")
        .join((stopped_at + 4096).to_string());
    std::fs::create_dir(&damaged).unwrap();
    let good = dir.join("checkpoints").join(stopped_at.to_string());
    std::fs::copy(good.join("state.json"), damaged.join("state.json")).unwrap();
    let params = std::fs::read(good.join("params.safetensors")).unwrap();
    std::fs::write(
        damaged.join("params.safetensors"),
        &params[..params.len() / 2],
    )
    .unwrap();
    let changed = ["--resume", "--force", "--set", "ppo.learning_rate=0.0002"];
    let o = train(&dir, &changed).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "resume failed:\n{stdout}\n{stderr}");
    let toml = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(toml.contains("learning_rate = 0.0002"), "{toml}");
    assert!(
        stderr.contains("warning: skipping checkpoint")
            && stderr.contains(&damaged.display().to_string())
            && stderr.contains("resuming from the older checkpoint"),
        "{stderr}"
    );
    assert!(
        stdout.contains(&format!("resumed from {}", good.display())),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!("training done after {total} steps")),
        "{stdout}"
    );
    assert_eq!(summary(&dir)["step"].as_u64().unwrap(), total);

    // 4b. Resuming the finished run changes nothing: no training, no evaluation, same summary.
    let before = std::fs::read(dir.join("summary.json")).unwrap();
    let eval_time = std::fs::metadata(dir.join("eval.json"))
        .unwrap()
        .modified()
        .unwrap();
    let o = train(&dir, &["--resume", "--set", changed[3]])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success()
            && stdout.contains(&format!("is complete ({total} steps); nothing to resume")),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(std::fs::read(dir.join("summary.json")).unwrap(), before);
    assert_eq!(
        std::fs::metadata(dir.join("eval.json"))
            .unwrap()
            .modified()
            .unwrap(),
        eval_time
    );

    // 4. Everything a user expects is there.
    for f in [
        "config.toml",
        "config.json",
        "metrics.csv",
        "eval.json",
        "reward.png",
        "policy.safetensors",
        "reference/reference.safetensors",
        "reference/reference.png",
    ] {
        assert!(dir.join(f).is_file(), "missing {f}");
    }
    let events = std::fs::read_dir(dir.join("tb"))
        .unwrap()
        .filter_map(|e| e.ok())
        .any(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("events.out.tfevents")
        });
    assert!(events, "TensorBoard events");
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let steps: Vec<u64> = metrics
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse().ok())
        .collect();
    assert!(
        steps.len() >= 3
            && steps.windows(2).all(|w| w[0] <= w[1])
            && *steps.last().unwrap() == total,
        "{steps:?}"
    );
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("eval.json")).unwrap()).unwrap();
    for who in ["policy", "demonstration"] {
        assert!(eval[who]["ball_distance"]["mean"]
            .as_f64()
            .unwrap()
            .is_finite());
        assert!(eval[who]["episode_reward"]["mean"].as_f64().unwrap() > 0.0);
    }
    // The demonstration replay in training's physics (converged MuJoCo C): the default kick's 1.102 m
    // without a fall, as the README's example run prints it.
    let demo = &eval["demonstration"];
    assert!(
        (demo["ball_distance"]["mean"].as_f64().unwrap() - 1.102).abs() < 0.002
            && demo["fall_rate"] == 0.0,
        "{demo}"
    );

    // 5. Rust inference equals JAX, and Rust observations equal the env's.
    let policy = Policy::load(dir.join("policy.safetensors")).unwrap();
    policy
        .check_joint_order(&kick_engine::joints::LEG_JOINTS)
        .unwrap();
    assert_eq!(policy.metadata().observation.name, "GyroState");
    assert_eq!(policy.obs_size(), 6);
    // One config digest: the run directory's, the policy file's and the checkpoints' are the same.
    let digest = std::fs::read_to_string(dir.join("config.digest")).unwrap();
    assert_eq!(digest.len(), 64, "{digest}");
    assert_eq!(policy.metadata().config_digest, digest);
    let last = checkpoints(&dir).into_iter().max().unwrap();
    let state: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join(format!("checkpoints/{last}/state.json"))).unwrap(),
    )
    .unwrap();
    assert_eq!(state["config_digest"], digest.as_str());
    let cases = dir.join("parity.safetensors");
    let code = format!(
        "from jax_env.evaluation.parity import write_cases; print(write_cases({:?}, {:?}))",
        dir.to_string_lossy(),
        cases.to_string_lossy()
    );
    let o = Command::new(common::python())
        .current_dir(root())
        .env("TF_CPP_MIN_LOG_LEVEL", "3")
        .args(["-c", &code])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "parity cases: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let bytes = std::fs::read(&cases).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let f32s = |n: &str| -> Vec<f32> {
        st.tensor(n)
            .unwrap()
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let f64s = |n: &str| -> Vec<f64> {
        st.tensor(n)
            .unwrap()
            .data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let (obs, want) = (f32s("obs"), f32s("action"));
    assert_eq!(obs.len(), 1000 * 6);
    let mut actor = Actor::new(policy);
    let mut got = [0f32; 12];
    let mut worst = 0f32;
    for (o, w) in obs.chunks_exact(6).zip(want.chunks_exact(12)) {
        actor.act(o, &mut got).unwrap();
        for k in 0..12 {
            worst = worst.max((got[k] - w[k]).abs());
        }
    }
    assert!(worst < 1e-5, "Rust vs JAX action: max difference {worst}");
    let (q, g, t, env_obs) = (
        f64s("state_quat"),
        f64s("state_gyro"),
        f64s("state_time"),
        f32s("state_obs"),
    );
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let duration: f64 = header.metadata().as_ref().unwrap()["duration"]
        .parse()
        .unwrap();
    let mut builder = ObservationBuilder::for_policy(actor.policy()).unwrap();
    let mut built = [0f32; 6];
    let mut worst_obs = 0f32;
    for i in 0..t.len() {
        let readings = SensorReadings {
            orientation: q[4 * i..4 * i + 4].try_into().unwrap(),
            gyro: g[3 * i..3 * i + 3].try_into().unwrap(),
            time: t[i],
            duration,
            ..Default::default()
        };
        builder.build(&readings, &mut built).unwrap();
        for k in 0..6 {
            worst_obs = worst_obs.max((built[k] - env_obs[6 * i + k]).abs());
        }
    }
    assert!(
        t.len() >= 64 && worst_obs < 1e-5,
        "Rust vs env observation: max difference {worst_obs} over {} states",
        t.len()
    );

    // 6. The policy commands on the real file, and on broken copies of it.
    let bin = env!("CARGO_BIN_EXE_orchestrator");
    let file = dir.join("policy.safetensors");
    let o = Command::new(bin)
        .args(["policy", "info"])
        .arg(&file)
        .output()
        .unwrap();
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && info.contains("GyroState (6 values)") && info.contains("LKnee"),
        "{info}"
    );
    let o = Command::new(bin)
        .args(["policy", "act"])
        .arg(&file)
        .args(["--obs", "[0.5, 0, 0, 0, 0, 0]"])
        .output()
        .unwrap();
    let act: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(act["action"].as_array().unwrap().len(), 12);
    // joint_targets are printed in the policy's joint order (not sorted by name).
    let raw = String::from_utf8_lossy(&o.stdout);
    let at: Vec<usize> = actor
        .policy()
        .joint_order()
        .iter()
        .map(|n| raw.find(&format!("\"{n}\":")).unwrap())
        .collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{raw}");
    let knee = act["joint_targets"]["LKnee"].as_f64().unwrap();
    assert!(
        (-0.2..=2.8).contains(&knee),
        "LKnee target {knee} inside its limits"
    );
    let o = Command::new(bin)
        .args(["policy", "act"])
        .arg(&file)
        .args(["--obs", "[0.5]"])
        .output()
        .unwrap();
    assert!(
        !o.status.success()
            && String::from_utf8_lossy(&o.stderr).contains("the policy expects 6 values, got 1"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let bytes = std::fs::read(&file).unwrap();
    let broken = tmp.path().join("broken.safetensors");
    for (what, data) in [
        ("truncated", bytes[..bytes.len() / 2].to_vec()),
        ("garbage", b"not a policy".to_vec()),
    ] {
        std::fs::write(&broken, data).unwrap();
        let o = Command::new(bin)
            .args(["policy", "info"])
            .arg(&broken)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains("broken.safetensors"),
            "{what}: {err}"
        );
    }
    let o = Command::new(bin)
        .args(["policy", "info", "/nonexistent/policy.safetensors"])
        .output()
        .unwrap();
    assert!(
        !o.status.success()
            && String::from_utf8_lossy(&o.stderr).contains("/nonexistent/policy.safetensors")
    );
}
