//! Test helper: writes `deepkick.policy` files with the real safetensors serializer, with every
//! piece (metadata JSON, tensors) open to tampering.
#![allow(dead_code)]

use std::collections::{BTreeMap, HashMap};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use safetensors::tensor::TensorView;
use safetensors::Dtype;
use serde_json::{json, Value};

/// The canonical joint order, from its single definition in kick_engine.
pub const JOINTS: [&str; 12] = kick_engine::joints::LEG_JOINTS;

/// A raw tensor: dtype, shape, little-endian bytes.
#[derive(Clone, Debug)]
pub struct Raw {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
}

pub fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[derive(Clone, Debug)]
pub struct PolicyFile {
    pub meta: Value,
    pub tensors: BTreeMap<String, Raw>,
}

pub fn components_of(state: &str) -> Vec<(&'static str, usize)> {
    match state {
        "PhaseState" => vec![("phase", 1)],
        "OrientationState" => vec![("phase", 1), ("orientation", 2)],
        "GyroState" => vec![("phase", 1), ("orientation", 2), ("angular_velocity", 3)],
        "FootState" => vec![("phase", 1), ("foot_pose", 12)],
        "FootVelocityState" => vec![("phase", 1), ("foot_pose", 12), ("foot_velocity", 12)],
        "OrientationFootState" => vec![("phase", 1), ("foot_pose", 12), ("orientation", 2)],
        "PressureState" => vec![("phase", 1), ("pressure", 8)],
        "PressureFootState" => vec![("phase", 1), ("foot_pose", 12), ("pressure", 8)],
        "ComprehensiveState" => vec![
            ("phase", 1),
            ("foot_pose", 12),
            ("pressure", 8),
            ("foot_velocity", 12),
            ("orientation", 2),
            ("angular_velocity", 3),
        ],
        other => panic!("test helper does not know {other}"),
    }
}

pub fn metadata(state: &str, layers: &[usize], activation: &str) -> Value {
    let comps: Vec<Value> = components_of(state)
        .iter()
        .map(|(n, s)| json!({"name": n, "size": s}))
        .collect();
    let low: Vec<f64> = (0..12).map(|i| -1.0 - 0.1 * i as f64).collect();
    let high: Vec<f64> = (0..12).map(|i| 0.5 + 0.05 * i as f64).collect();
    json!({
        "format": "deepkick.policy",
        "version": 1,
        "observation": {"name": state, "components": comps, "size": layers[0]},
        "obs_clip": 10.0,
        "activation": activation,
        "layers": layers,
        "action": {"type": "joint", "size": 12, "joint_order": JOINTS, "low": low, "high": high},
        "rates": {"physics_hz": 240, "control_hz": 30},
        "config_digest": "0".repeat(64),
        "reference_digest": "1".repeat(64),
        "created_by": "kick_policy tests",
    })
}

impl PolicyFile {
    /// A valid file for `state` with the given hidden widths and random weights from `seed`.
    pub fn random(state: &str, hidden: &[usize], activation: &str, seed: u64) -> PolicyFile {
        let n_obs: usize = components_of(state).iter().map(|c| c.1).sum();
        let mut layers = vec![n_obs];
        layers.extend_from_slice(hidden);
        layers.push(12);
        let mut rng = StdRng::seed_from_u64(seed);
        let mut f = PolicyFile {
            meta: metadata(state, &layers, activation),
            tensors: BTreeMap::new(),
        };
        let mean: Vec<f32> = (0..n_obs).map(|_| rng.random_range(-0.5..0.5)).collect();
        let std: Vec<f32> = (0..n_obs).map(|_| rng.random_range(0.1..2.0)).collect();
        f.set_f32("obs_mean", &[n_obs], &mean);
        f.set_f32("obs_std", &[n_obs], &std);
        for (i, w) in layers.windows(2).enumerate() {
            let scale = 1.0 / (w[0] as f32).sqrt();
            let k: Vec<f32> = (0..w[0] * w[1])
                .map(|_| rng.random_range(-1.5..1.5) * scale)
                .collect();
            let b: Vec<f32> = (0..w[1]).map(|_| rng.random_range(-0.2..0.2)).collect();
            f.set_f32(&format!("policy.layer{i}.kernel"), &[w[0], w[1]], &k);
            f.set_f32(&format!("policy.layer{i}.bias"), &[w[1]], &b);
        }
        f
    }

    pub fn set_f32(&mut self, name: &str, shape: &[usize], v: &[f32]) {
        assert_eq!(shape.iter().product::<usize>(), v.len());
        self.tensors.insert(
            name.into(),
            Raw {
                dtype: Dtype::F32,
                shape: shape.to_vec(),
                bytes: f32_bytes(v),
            },
        );
    }

    pub fn f32s(&self, name: &str) -> Vec<f32> {
        let raw = &self.tensors[name];
        assert_eq!(raw.dtype, Dtype::F32);
        raw.bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect()
    }

    pub fn layer_sizes(&self) -> Vec<usize> {
        self.meta["layers"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect()
    }

    /// Serialises with `meta` as the raw `deepkick` string.
    pub fn to_bytes_with_meta_str(&self, meta: Option<&str>) -> Vec<u8> {
        let views: Vec<(String, TensorView<'_>)> = self
            .tensors
            .iter()
            .map(|(n, r)| {
                (
                    n.clone(),
                    TensorView::new(r.dtype, r.shape.clone(), &r.bytes).unwrap(),
                )
            })
            .collect();
        let info = meta.map(|m| HashMap::from([("deepkick".to_string(), m.to_string())]));
        safetensors::serialize(views, info).unwrap()
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        self.to_bytes_with_meta_str(Some(&self.meta.to_string()))
    }

    /// Forward pass written independently of the crate: f64, plain loops over the stored tensors.
    pub fn reference_mean(&self, obs: &[f32]) -> Vec<f64> {
        let sizes = self.layer_sizes();
        let mean = self.f32s("obs_mean");
        let std = self.f32s("obs_std");
        let clip = self.meta["obs_clip"].as_f64().unwrap();
        let act = self.meta["activation"].as_str().unwrap().to_string();
        let mut x: Vec<f64> = (0..obs.len())
            .map(|i| {
                let v = (obs[i] as f64 - mean[i] as f64) / std[i] as f64;
                if clip > 0.0 {
                    v.clamp(-clip, clip)
                } else {
                    v
                }
            })
            .collect();
        let n_layers = sizes.len() - 1;
        for l in 0..n_layers {
            let k = self.f32s(&format!("policy.layer{l}.kernel"));
            let b = self.f32s(&format!("policy.layer{l}.bias"));
            let (n_in, n_out) = (sizes[l], sizes[l + 1]);
            let mut y = vec![0.0f64; n_out];
            for j in 0..n_out {
                let mut s = b[j] as f64;
                for i in 0..n_in {
                    s += x[i] * k[i * n_out + j] as f64;
                }
                y[j] = if l + 1 < n_layers {
                    match act.as_str() {
                        "relu" => s.max(0.0),
                        "tanh" => s.tanh(),
                        "swish" => s / (1.0 + (-s).exp()),
                        "elu" => {
                            if s > 0.0 {
                                s
                            } else {
                                s.exp_m1()
                            }
                        }
                        _ => unreachable!(),
                    }
                } else {
                    s
                };
            }
            x = y;
        }
        x
    }
}

/// The `action` entry jax_env writes for a Cartesian action with the default [cartesian] box
/// (configs/default.toml), with the given joint limits and URDF digest.
pub fn cartesian_action(low: &[f64], high: &[f64], urdf_digest: &str) -> Value {
    let a = 30f64.to_radians();
    json!({
        "type": "cartesian", "size": 12, "joint_order": JOINTS, "low": low, "high": high,
        "cartesian": {
            "frame": "base_link", "sole_frames": ["l_sole", "r_sole"],
            "coordinates": kick_policy::action::CARTESIAN_COORDINATES,
            "centre": [0.1, 0.1, -0.3, 0.0, 0.0, 0.0, 0.1, -0.1, -0.3, 0.0, 0.0, 0.0],
            "half_range": [0.25, 0.225, -0.14, a, a, a, 0.25, 0.225, -0.14, a, a, a],
            "euler": "sxyz", "on_ik_failure": "keep_previous", "ik_accept": 1e-5,
            "urdf_digest": urdf_digest,
        }
    })
}

/// A quaternion (w, x, y, z) for R = Rz(yaw) Ry(pitch) Rx(roll), composed by quaternion products.
pub fn quat_from_rpy(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let qx = [(roll / 2.0).cos(), (roll / 2.0).sin(), 0.0, 0.0];
    let qy = [(pitch / 2.0).cos(), 0.0, (pitch / 2.0).sin(), 0.0];
    let qz = [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()];
    qmul(qz, qmul(qy, qx))
}

pub fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}
