//! The Python side as the orchestrator sets it up: Rust FK equals MuJoCo's compiled scene, and a
//! missing interpreter is a clear error that leaves nothing behind.
mod common;

use common::{python, root};
use kick_engine::model::RobotModel;
use rand::{Rng, SeedableRng};
use std::process::Command;

const FRAMES: [&str; 13] = [
    "l_sole",
    "r_sole",
    "imu_frame",
    "l_toe",
    "r_toe",
    "l_cleat_l_back",
    "l_cleat_l_front",
    "l_cleat_r_front",
    "l_cleat_r_back",
    "r_cleat_l_back",
    "r_cleat_l_front",
    "r_cleat_r_front",
    "r_cleat_r_back",
];

#[test]
fn rust_fk_equals_mujoco_scene() {
    let model = RobotModel::load_default().unwrap();
    let revolute: Vec<&kick_engine::model::Joint> = model
        .joints()
        .iter()
        .filter(|j| j.kind == kick_engine::model::JointKind::Revolute)
        .collect();
    assert_eq!(revolute.len(), 20);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let configs: Vec<Vec<f64>> = (0..30)
        .map(|_| {
            revolute
                .iter()
                .map(|j| rng.random_range(j.lower.max(-1.5)..j.upper.min(1.5)))
                .collect()
        })
        .collect();
    let names: Vec<&str> = revolute.iter().map(|j| j.name.as_str()).collect();
    let input = serde_json::json!({"names": names, "configs": configs, "frames": FRAMES});
    let script = r#"
import json, sys
import mujoco, numpy as np
from jax_env.env import scene
spec = json.loads(sys.stdin.read())
m = scene.build_model(None)
d = mujoco.MjData(m)
root = m.body("base_link").id
out = []
for q in spec["configs"]:
    d.qpos[:] = m.qpos0
    for name, v in zip(spec["names"], q):
        d.qpos[m.joint(name).qposadr[0]] = v
    mujoco.mj_kinematics(m, d)
    R0, p0 = d.xmat[root].reshape(3, 3), d.xpos[root]
    poses = []
    for f in spec["frames"]:
        s = m.site(f).id
        R = R0.T @ d.site_xmat[s].reshape(3, 3)
        p = R0.T @ (d.site_xpos[s] - p0)
        poses.append(list(p) + list(R.reshape(-1)))
    out.append(poses)
print(json.dumps(out))
"#;
    let mut child = Command::new(python())
        .current_dir(root())
        .args(["-c", script])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the project venv (scripts/test creates it)");
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.to_string().as_bytes())
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mj: Vec<Vec<Vec<f64>>> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(mj.len(), configs.len());
    assert!(mj
        .iter()
        .all(|p| p.len() == FRAMES.len() && p.iter().all(|v| v.len() == 12)));
    let mut worst = (0.0f64, 0.0f64);
    for (q, poses) in configs.iter().zip(&mj) {
        let mut jq = model.zero();
        for (j, v) in revolute.iter().zip(q) {
            jq.0[model.joint_index(&j.name).unwrap()] = *v;
        }
        for (f, p) in FRAMES.iter().zip(poses) {
            let rust = model.fk(f, &jq).unwrap();
            let dp = (rust.translation.vector - nalgebra::Vector3::new(p[0], p[1], p[2])).norm();
            let r = rust.rotation.to_rotation_matrix();
            let m = nalgebra::Matrix3::from_row_slice(&p[3..12]);
            let dr = (r.matrix() - m).amax();
            worst = (worst.0.max(dp), worst.1.max(dr));
        }
    }
    assert!(
        worst.0 < 1e-6 && worst.1 < 1e-6,
        "Rust vs MuJoCo FK: {worst:?}"
    );
}

#[test]
fn missing_python_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let venv = tmp.path().join("venv");
    let run = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .env("VIRTUAL_ENV", &venv)
        .env("DEEPKICK_PYTHON", tmp.path().join("no-python3"))
        .args([
            "train",
            "--backend",
            "mjx",
            "--preset",
            "quick",
            "--run-dir",
        ])
        .arg(&run)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("no-python3 was not found") && err.contains("CPython"),
        "{err}"
    );
    assert!(!run.exists() && !venv.exists(), "nothing left behind");
}

/// A first run in a CI log (stderr not a terminal) says each setup step as it starts, instead of
/// minutes of silence; pip gets no package index here, so the install fails at once, clearly.
#[test]
fn a_first_run_without_a_terminal_says_each_setup_step() {
    let tmp = tempfile::tempdir().unwrap();
    let venv = tmp.path().join("venv");
    let run = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .env("VIRTUAL_ENV", &venv)
        .env("PIP_NO_INDEX", "1")
        .env("PIP_FIND_LINKS", tmp.path())
        .args(["train", "--preset", "quick", "--run-dir"])
        .arg(&run)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    let creating = err
        .find(&format!(
            "creating the Python environment {}",
            venv.display()
        ))
        .unwrap_or_else(|| panic!("{err}"));
    let installing = err
        .find("installing jax, mujoco-mjx, brax ... into")
        .unwrap_or_else(|| panic!("{err}"));
    assert!(creating < installing, "{err}");
    assert!(
        err.contains("pip install -r jax_env/requirements.txt failed"),
        "{err}"
    );
    assert!(
        !run.exists(),
        "no run directory without a Python environment"
    );
}

#[test]
fn invalid_config_fails_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let cases: [(&[&str], &str); 5] = [
        (
            &["--set", "ppo.num_envs=7"],
            "`ppo.num_envs` = 7 must divide",
        ),
        (
            &["--set", "env.observation=FeetState"],
            "not one of PhaseState, OrientationState, GyroState",
        ),
        (
            &["--set", "reward.joint_pos_factor=-1"],
            "--set reward.joint_pos_factor=-1",
        ),
        (
            &["--set", "sim.physics_hz=250"],
            "must be a multiple of sim.control_hz",
        ),
        (&["--preset", "fast"], "unknown preset \"fast\""),
    ];
    for (args, needle) in cases {
        let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
            .current_dir(root())
            .args(["train", "--run-dir"])
            .arg(&run)
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains(needle),
            "{args:?}: {err}"
        );
        assert!(!run.exists());
    }
}

#[test]
fn doctor_reports_versions_and_fixes() {
    let bin = env!("CARGO_BIN_EXE_orchestrator");
    let o = Command::new(bin)
        .current_dir(root())
        .arg("doctor")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for s in [
        "(ready)",
        "mujoco-mjx    3.17.0     ok",
        "brax          0.14.2     ok",
        "JAX devices",
        "everything needed is in place",
    ] {
        assert!(out.contains(s), "doctor output lacks {s:?}:\n{out}");
    }
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(bin)
        .current_dir(root())
        .env("VIRTUAL_ENV", tmp.path().join("none"))
        .arg("doctor")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success());
    assert!(
        out.contains("(missing)")
            && out.contains("FIX: the Python environment is not ready: run `orchestrator setup`"),
        "{out}"
    );
}
