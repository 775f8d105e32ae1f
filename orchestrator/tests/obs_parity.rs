//! Rust vs JAX observation parity: kick_policy's ObservationBuilder, fed the raw readings of simulated
//! env states (IMU, kick time, leg joint positions, the raw cleat force of every physics substep),
//! reproduces the env's observation for all nine states (sole frames: one ComprehensiveState
//! simulation, observed by an env of each state) and for OrientationFootState with the thesis foot
//! frame (ankle positions). The states come from `jax_env.evaluation.parity.write_observation_cases` (RSI resets,
//! then random actions), run with the project's venv on a fresh reference from `orchestrator reference`.
mod common;

use common::{python, root};
use kick_policy::{ObservationBuilder, ObservationSpec, Rates, SensorReadings};
use safetensors::SafeTensors;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The states observed from the ComprehensiveState simulation (docs/observations.toml's other eight).
const DERIVED: [&str; 8] = [
    "PhaseState",
    "OrientationState",
    "GyroState",
    "FootState",
    "FootVelocityState",
    "OrientationFootState",
    "PressureState",
    "PressureFootState",
];

/// (observation, thesis_foot_frame, file name) of the two simulations.
const CASES: [(&str, bool, &str); 2] = [
    ("ComprehensiveState", false, "comprehensive.safetensors"),
    (
        "OrientationFootState",
        true,
        "orientation_foot_ankle.safetensors",
    ),
];

struct Cases {
    spec: ObservationSpec,
    rates: Rates,
    duration: f64,
    steps: usize,
    envs: usize,
    substeps: usize,
    tensors: std::collections::HashMap<String, Vec<f64>>,
    obs: Vec<f32>,
}

fn load(path: &Path) -> Cases {
    let bytes = std::fs::read(path).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let meta = header.metadata().as_ref().unwrap();
    let order: Vec<String> = serde_json::from_str(&meta["joint_order"]).unwrap();
    assert_eq!(
        order,
        kick_engine::joints::LEG_JOINTS,
        "joint order of the cases"
    );
    let f64s = |n: &str| -> Vec<f64> {
        let t = st.tensor(n).unwrap();
        assert_eq!(t.dtype(), safetensors::Dtype::F64, "{n}");
        t.data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let shape = st.tensor("cleat_forces").unwrap().shape().to_vec();
    let obs_t = st.tensor("obs").unwrap();
    assert_eq!(obs_t.dtype(), safetensors::Dtype::F32);
    let obs = obs_t
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let tensors = ["quat", "gyro", "time", "joints", "cleat_forces"]
        .iter()
        .map(|n| (n.to_string(), f64s(n)))
        .collect();
    Cases {
        spec: serde_json::from_str(&meta["observation"]).unwrap(),
        rates: Rates {
            physics_hz: meta["physics_hz"].parse().unwrap(),
            control_hz: meta["control_hz"].parse().unwrap(),
        },
        duration: meta["duration"].parse().unwrap(),
        steps: shape[0],
        envs: shape[1],
        substeps: shape[2],
        tensors,
        obs,
    }
}

/// Rebuilds every observation of the file in Rust; returns the worst difference per component.
fn compare(c: &Cases, state: &str) -> Vec<(String, f32, f32)> {
    let mut b = ObservationBuilder::new(state, &c.spec)
        .unwrap()
        .with_rates(c.rates)
        .unwrap();
    assert_eq!(b.substeps(), c.substeps);
    let n = b.size();
    assert_eq!(c.obs.len(), c.steps * c.envs * n);
    let t = |name: &str| &c.tensors[name];
    // (name, worst difference, largest magnitude): the latter shows the component is not trivially 0.
    let mut worst: Vec<(String, f32, f32)> = c
        .spec
        .components
        .iter()
        .map(|s| (s.name.clone(), 0.0, 0.0))
        .collect();
    let mut got = vec![0f32; n];
    for e in 0..c.envs {
        b.reset();
        for s in 0..c.steps {
            let i = s * c.envs + e;
            for k in 0..c.substeps {
                let row = &t("cleat_forces")[(i * c.substeps + k) * 8..][..8];
                b.push_pressure(row.try_into().unwrap()).unwrap();
            }
            let r = SensorReadings {
                orientation: t("quat")[4 * i..4 * i + 4].try_into().unwrap(),
                gyro: t("gyro")[3 * i..3 * i + 3].try_into().unwrap(),
                time: t("time")[i],
                duration: c.duration,
                joint_positions: t("joints")[12 * i..12 * i + 12].try_into().unwrap(),
                // Ignored: the substep samples were pushed. NaN would make a hold an error.
                cleat_forces: [f64::NAN; 8],
            };
            b.build(&r, &mut got).unwrap();
            let want = &c.obs[i * n..(i + 1) * n];
            let mut off = 0;
            for (w, comp) in worst.iter_mut().zip(&c.spec.components) {
                for j in off..off + comp.size {
                    w.1 = w.1.max((got[j] - want[j]).abs());
                    w.2 = w.2.max(want[j].abs());
                }
                off += comp.size;
            }
        }
    }
    worst
}

#[test]
fn rust_observations_equal_the_env_s() {
    let tmp = tempfile::tempdir().unwrap();
    let refdir = tmp.path().join("ref");
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args(["reference", "--out"])
        .arg(&refdir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let derived_file = |state: &str| tmp.path().join(format!("{state}.safetensors"));
    let derived: Vec<String> = DERIVED
        .iter()
        .map(|st| format!("{st:?}: {:?}", derived_file(st).to_string_lossy()))
        .collect();
    let mut script = String::from("from jax_env.evaluation import parity\nimport sys\n");
    for (k, (state, ankle, _)) in CASES.iter().enumerate() {
        script.push_str(&format!(
            "print(parity.write_observation_cases(sys.argv[1], {state:?}, sys.argv[{}], \
             thesis_foot_frame={}, derived={}))\n",
            k + 2,
            if *ankle { "True" } else { "False" },
            if k == 0 {
                format!("{{{}}}", derived.join(", "))
            } else {
                "None".to_string()
            }
        ));
    }
    let files: Vec<PathBuf> = CASES.iter().map(|c| tmp.path().join(c.2)).collect();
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
        .args(["-c", &script])
        .arg(refdir.join("reference.safetensors"))
        .args(&files)
        .output()
        .expect("the project venv (scripts/test creates it)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let mut all: Vec<(&str, bool, PathBuf)> = CASES
        .iter()
        .zip(&files)
        .map(|((state, ankle, _), f)| (*state, *ankle, f.clone()))
        .collect();
    all.extend(DERIVED.iter().map(|st| (*st, false, derived_file(st))));
    // The simulated state and the derived ones are the contract's nine (docs/observations.toml).
    let table: toml::Table =
        toml::from_str(&std::fs::read_to_string(root().join("docs/observations.toml")).unwrap())
            .unwrap();
    let mut contract: Vec<&str> = table["states"]
        .as_table()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    let mut ours: Vec<&str> = DERIVED.to_vec();
    ours.push(CASES[0].0);
    contract.sort();
    ours.sort();
    assert_eq!(ours, contract);
    for (state, ankle, file) in &all {
        let (state, ankle) = (*state, *ankle);
        let c = load(file);
        assert_eq!(c.spec.name, state, "{:?}", c.spec);
        assert_eq!(
            c.spec
                .components
                .iter()
                .any(|s| s.name == "foot_pose_ankle"),
            ankle,
            "{state}: {:?}",
            c.spec
        );
        assert!(c.steps * c.envs >= 40, "{state}: too few states");
        let worst = compare(&c, state);
        println!("{state}: (component, max |Rust - env|, max |env|) {worst:?}");
        for (name, diff, size) in &worst {
            assert!(
                *diff < 1e-5,
                "{state}: component {name} differs by {diff} (Rust vs env), all: {worst:?}"
            );
            // Every component moves in these states (foot velocities, pressures included).
            assert!(
                *size > 1e-3,
                "{state}: component {name} is always ~0: {worst:?}"
            );
        }
    }
}
