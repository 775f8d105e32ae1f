//! The JAX leg IK (jax_env.env.ik, used by the Cartesian action in training) against the Rust IK
//! (kick_engine::ik, used by kick_policy on the robot), and the Cartesian action decoding of both.
//!
//! Rust makes random reachable sole poses (FK of random joint configurations within the limits
//! around walkready), solves them, writes poses and solutions to a safetensors file and runs the
//! project venv's python with jax_env.env.ik on them (one batched, jitted call per leg and dtype).
mod common;

use common::{python, root};
use kick_engine::ik::{stance, LegIk};
use kick_engine::joints::{Side, LEG_JOINTS};
use kick_engine::model::RobotModel;
use kick_policy::{ActionDecoder, ActionKind, ActionSpec};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

/// Runs `script` with the venv's python in the repository root; `args` follow the script.
fn run_python(script: &str, args: &[&Path]) {
    let o = Command::new(python())
        .current_dir(root())
        .env("JAX_PLATFORMS", "cpu")
        .env("TF_CPP_MIN_LOG_LEVEL", "3")
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("the project venv (scripts/test creates it)");
    assert!(
        o.status.success(),
        "python failed:\n{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn read_f64(st: &SafeTensors<'_>, name: &str) -> Vec<f64> {
    let t = st.tensor(name).unwrap_or_else(|_| panic!("missing {name}"));
    assert_eq!(t.dtype(), Dtype::F64, "{name}");
    t.data()
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

fn pose_row(p: &Isometry3<f64>) -> ([f64; 3], [f64; 9]) {
    let t = p.translation.vector;
    let r = p.rotation.to_rotation_matrix();
    let m = r.matrix();
    ([t.x, t.y, t.z], std::array::from_fn(|k| m[(k / 3, k % 3)]))
}

/// Poses per leg.
const N: usize = 1500;
/// Unreachable poses per leg (both solvers must refuse them).
const N_BAD: usize = 100;

const IK_SCRIPT: &str = r#"
import sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
from safetensors.numpy import load_file, save_file
from jax_env.env import ik

src, dst = sys.argv[1], sys.argv[2]
t = load_file(src)
robot = ik.RobotIK()
out = {}
for side in ik.SIDES:
    leg = robot.legs[side]
    solve = jax.jit(leg.solve_batch)
    fk = jax.jit(jax.vmap(leg.fk))
    for dt, tag in ((jnp.float64, "f64"), (jnp.float32, "f32")):
        for kind in ("", "bad_"):
            p = jnp.asarray(t[f"{side}_{kind}p"], dt)
            R = jnp.asarray(t[f"{side}_{kind}R"], dt)
            q, ok, _, _ = solve(p, R)
            assert q.dtype == dt, (q.dtype, dt)
            out[f"{side}_{kind}q_{tag}"] = np.asarray(q, np.float64)
            out[f"{side}_{kind}ok_{tag}"] = np.asarray(ok, np.float64)
            if not kind:
                # JAX FK (float64) of the JAX solution against the goal.
                fp, fR = fk(jnp.asarray(q, jnp.float64))
                out[f"{side}_fk_pos_err_{tag}"] = np.asarray(
                    jnp.linalg.norm(fp - t[f"{side}_p"], axis=-1), np.float64)
                out[f"{side}_fk_rot_err_{tag}"] = np.asarray(
                    jnp.max(jnp.abs(fR - t[f"{side}_R"]), axis=(-2, -1)), np.float64)
save_file(out, dst)
"#;

#[test]
fn jax_ik_agrees_with_rust_ik() {
    let model = RobotModel::load_default().unwrap();
    let walkready = stance(&model, 0.05, 0.10, 0.40).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut arrays: Vec<(String, Vec<usize>, Vec<f64>)> = Vec::new();
    let mut rust_q: HashMap<&str, Vec<[f64; 6]>> = HashMap::new();
    for side in [Side::Left, Side::Right] {
        let ik = LegIk::new(model.leg_chain(side).unwrap());
        let chain = ik.chain();
        let off = side.offset();
        let (mut ps, mut rs, mut qs) = (Vec::new(), Vec::new(), Vec::new());
        let mut refused = 0;
        while qs.len() < N {
            // Within the limits, up to 0.35 rad from walkready on every joint.
            let q: [f64; 6] = std::array::from_fn(|k| {
                let (lo, hi) = chain.limits[k];
                (walkready[off + k] + rng.random_range(-0.35..0.35)).clamp(lo, hi)
            });
            let goal = chain.fk(&q);
            match ik.solve(&goal, None) {
                Ok(sol) => {
                    let (p, r) = pose_row(&goal);
                    ps.extend(p);
                    rs.extend(r);
                    qs.push(sol.q);
                }
                Err(_) => refused += 1,
            }
        }
        // FK of a configuration within the limits is reachable; the IK must solve nearly all
        // (it may find another branch outside the limits for a few).
        assert!(
            refused * 100 < N,
            "{}: Rust IK refused {refused} of {N}",
            side.name()
        );
        let (mut bp, mut br) = (Vec::new(), Vec::new());
        for (i, q) in qs.iter().take(N_BAD).enumerate() {
            // 0.12 m further down or 0.3 m further out than a reachable pose: beyond the leg's length.
            let mut goal = chain.fk(q);
            if i % 2 == 0 {
                goal.translation.vector.z -= 0.12;
            } else {
                goal.translation.vector.x += 0.3;
            }
            assert!(ik.solve(&goal, None).is_err(), "Rust IK solved {goal:?}");
            let (p, r) = pose_row(&goal);
            bp.extend(p);
            br.extend(r);
        }
        let s = side.name();
        arrays.push((format!("{s}_p"), vec![N, 3], ps));
        arrays.push((format!("{s}_R"), vec![N, 3, 3], rs));
        arrays.push((format!("{s}_bad_p"), vec![N_BAD, 3], bp));
        arrays.push((format!("{s}_bad_R"), vec![N_BAD, 3, 3], br));
        rust_q.insert(s, qs);
    }
    let tmp = tempfile::tempdir().unwrap();
    let (src, dst) = (
        tmp.path().join("poses.safetensors"),
        tmp.path().join("jax.safetensors"),
    );
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = arrays
        .into_iter()
        .map(|(n, s, v)| (n, s, f64_bytes(&v)))
        .collect();
    let views: Vec<(String, TensorView<'_>)> = bytes
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F64, s.clone(), b).unwrap(),
            )
        })
        .collect();
    safetensors::serialize_to_file(views, None, &src).unwrap();

    run_python(IK_SCRIPT, &[&src, &dst]);

    let data = std::fs::read(&dst).unwrap();
    let st = SafeTensors::deserialize(&data).unwrap();
    for side in ["left", "right"] {
        let qr = &rust_q[side];
        for tag in ["f64", "f32"] {
            let qj = read_f64(&st, &format!("{side}_q_{tag}"));
            let ok = read_f64(&st, &format!("{side}_ok_{tag}"));
            let pos = read_f64(&st, &format!("{side}_fk_pos_err_{tag}"));
            let rot = read_f64(&st, &format!("{side}_fk_rot_err_{tag}"));
            assert_eq!(qj.len(), 6 * N);
            let n_ok = ok.iter().filter(|&&v| v == 1.0).count();
            let mut worst = 0.0f64;
            for (i, q) in qr.iter().enumerate() {
                for k in 0..6 {
                    worst = worst.max((qj[6 * i + k] - q[k]).abs());
                }
            }
            let pos_max = pos.iter().cloned().fold(0.0, f64::max);
            let rot_max = rot.iter().cloned().fold(0.0, f64::max);
            let bad_ok = read_f64(&st, &format!("{side}_bad_ok_{tag}"));
            let n_bad_ok = bad_ok.iter().filter(|&&v| v == 1.0).count();
            eprintln!(
                "{side} {tag}: {n_ok}/{N} solved, max |q_jax - q_rust| = {worst:.3e} rad, \
                 JAX FK residual {pos_max:.3e} m / {rot_max:.3e}, unreachable accepted {n_bad_ok}/{N_BAD}"
            );
            assert_eq!(n_ok, N, "{side} {tag}: JAX IK failed where Rust succeeded");
            assert_eq!(
                n_bad_ok, 0,
                "{side} {tag}: JAX IK accepted unreachable poses"
            );
            // float32 reaches the 1e-5 rad requirement too (measured about 2e-6), with less margin.
            assert!(
                worst < 1e-5,
                "{side} {tag}: max |q_jax - q_rust| = {worst:e}"
            );
            let (pos_tol, rot_tol) = if tag == "f64" {
                (1e-9, 1e-9)
            } else {
                (2e-6, 2e-6)
            };
            assert!(
                pos_max < pos_tol && rot_max < rot_tol,
                "{side} {tag}: JAX FK of the JAX solution misses the goal by {pos_max:e} m, {rot_max:e}"
            );
        }
    }
}

const ACTION_SCRIPT: &str = r#"
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
from jax_env.env import actions, ik
from jax_env.support.config import load_default

src, dst = sys.argv[1], sys.argv[2]
inp = json.load(open(src))
robot = ik.RobotIK()
act = actions.CartesianAction.from_config(robot.joint_names, load_default().cartesian, robot)
walkready = np.asarray(inp["walkready"])
a = jnp.asarray(inp["actions"], jnp.float64)
targets = jax.jit(act.to_targets)(a, jnp.broadcast_to(jnp.asarray(walkready), a.shape))
_, ok = jax.jit(act.solve)(a)
json.dump({"spec": act.spec(), "bias": act.walkready_bias(walkready).tolist(),
           "targets": np.asarray(targets).tolist(), "ok": np.asarray(ok).tolist()}, open(dst, "w"))
"#;

#[test]
fn cartesian_action_decodes_in_rust_as_in_jax() {
    let model = RobotModel::load_default().unwrap();
    let walkready = stance(&model, 0.05, 0.10, 0.40).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    // Random actions over the whole box: some reachable, some not.
    let actions: Vec<[f32; 12]> = (0..300)
        .map(|_| std::array::from_fn(|_| rng.random_range(-1.0f32..1.0)))
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let (src, dst) = (tmp.path().join("in.json"), tmp.path().join("out.json"));
    let inp = serde_json::json!({"walkready": walkready.to_vec(), "actions": actions});
    std::fs::write(&src, inp.to_string()).unwrap();
    run_python(ACTION_SCRIPT, &[&src, &dst]);
    let out: serde_json::Value = serde_json::from_slice(&std::fs::read(&dst).unwrap()).unwrap();

    // The Python spec is what export writes into the policy file; Rust must accept it as is.
    let spec: ActionSpec = serde_json::from_value(out["spec"].clone()).unwrap();
    // jax_env.env.ik reads the joint order from the URDF chains: it is the canonical one.
    assert_eq!(spec.joint_order, LEG_JOINTS);
    let mut dec = ActionDecoder::new(&spec, walkready).unwrap();
    assert_eq!(dec.kind(), ActionKind::Cartesian);

    // The walkready bias (Python) decodes to walkready (Rust) and encodes back (Rust).
    let bias: Vec<f64> = serde_json::from_value(out["bias"].clone()).unwrap();
    let bias32: [f32; 12] = std::array::from_fn(|i| bias[i] as f32);
    dec.reset([0.0; 12]);
    let d = dec.decode(&bias32).unwrap();
    assert!(d.applied);
    for (k, (t, w)) in d.targets.iter().zip(&walkready).enumerate() {
        assert!((t - w).abs() < 1e-5, "{k}: {:?}", d.targets);
    }
    let enc = dec.encode(&walkready);
    for (k, (e, b)) in enc.iter().zip(&bias).enumerate() {
        assert!((e - b).abs() < 1e-9, "{k}: {enc:?} vs {bias:?}");
    }

    let targets: Vec<Vec<f64>> = serde_json::from_value(out["targets"].clone()).unwrap();
    let ok: Vec<bool> = serde_json::from_value(out["ok"].clone()).unwrap();
    let (mut n_ok, mut worst) = (0, 0.0f64);
    for (i, a) in actions.iter().enumerate() {
        dec.reset(walkready);
        let d = dec.decode(a).unwrap();
        assert_eq!(
            d.applied, ok[i],
            "action {i}: Rust applied {} JAX {}",
            d.applied, ok[i]
        );
        if !d.applied {
            assert_eq!(
                d.targets, walkready,
                "a failed IK keeps the previous targets"
            );
        } else {
            n_ok += 1;
        }
        for (t, j) in d.targets.iter().zip(&targets[i]) {
            worst = worst.max((t - j).abs());
        }
    }
    eprintln!(
        "cartesian decode: {n_ok}/{} applied, max |Rust - JAX| {worst:.3e} rad",
        actions.len()
    );
    assert!(
        n_ok > 20 && n_ok < actions.len(),
        "both outcomes are exercised: {n_ok}"
    );
    assert!(
        worst < 1e-5,
        "Rust vs JAX Cartesian decoding: {worst:e} rad"
    );
}

/// The residual action of a real env (the demonstration scripts/test writes): the spec export writes and
/// the JAX env's targets for random actions at random kick times, including before 0 and past the
/// end of the reference (held there).
const RESIDUAL_SCRIPT: &str = r#"
import json, sys
import jax, jax.numpy as jnp, numpy as np
sys.path.insert(0, "jax_env/tests")
from _common import real_reference_path
from jax_env.env import reference, scene
from jax_env.env.actions import ResidualAction
from jax_env.support.config import load_default
src, dst = sys.argv[1], sys.argv[2]
inp = json.load(open(src))
ref = reference.load_reference(real_reference_path())
act = ResidualAction.from_model(scene.build_model(load_default().sim), ref.joint_order,
                                np.asarray(inp["scale"]), ref)
a = jnp.asarray(inp["actions"], jnp.float32)
t = jnp.asarray(inp["times"], jnp.float32)
q = jax.vmap(lambda tt: ref.at(tt)["joint_pos"])(t)
targets = jax.jit(jax.vmap(lambda ai, qi: act.to_targets(ai, None, qi)))(a, q)
json.dump({"spec": act.spec(), "targets": np.asarray(targets, np.float64).tolist()}, open(dst, "w"))
"#;

#[test]
fn residual_action_decodes_in_rust_as_in_jax() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let scale: Vec<f64> = (0..12).map(|i| 0.2 + 0.05 * i as f64).collect();
    // Actions beyond [-1, 1] too (clamped by both), kick times beyond the table (held by both).
    let actions: Vec<[f32; 12]> = (0..400)
        .map(|_| std::array::from_fn(|_| rng.random_range(-1.3f32..1.3)))
        .collect();
    let times: Vec<f64> = (0..400).map(|_| rng.random_range(-0.2..3.2)).collect();
    let tmp = tempfile::tempdir().unwrap();
    let (src, dst) = (tmp.path().join("in.json"), tmp.path().join("out.json"));
    let inp = serde_json::json!({"scale": scale, "actions": actions, "times": times});
    std::fs::write(&src, inp.to_string()).unwrap();
    run_python(RESIDUAL_SCRIPT, &[&src, &dst]);
    let out: serde_json::Value = serde_json::from_slice(&std::fs::read(&dst).unwrap()).unwrap();
    let spec: ActionSpec = serde_json::from_value(out["spec"].clone()).unwrap();
    kick_policy::action::check_residual(&spec).expect("the exported residual spec is valid");
    let mut dec = ActionDecoder::new(&spec, [0.0; 12]).unwrap();
    assert_eq!(dec.kind(), ActionKind::Residual);
    // Without the kick time a residual action cannot be decoded.
    assert!(dec.decode(&actions[0]).is_err());
    let targets: Vec<Vec<f64>> = serde_json::from_value(out["targets"].clone()).unwrap();
    let mut worst = 0.0f64;
    for (i, (a, t)) in actions.iter().zip(&times).enumerate() {
        let d = dec.decode_at(a, *t).unwrap();
        assert!(d.applied);
        for (k, (r, j)) in d.targets.iter().zip(&targets[i]).enumerate() {
            assert!(
                *r >= spec.low[k] - 1e-12 && *r <= spec.high[k] + 1e-12,
                "target outside the joint limits"
            );
            worst = worst.max((r - j).abs());
        }
    }
    println!("residual decoding, Rust vs JAX: max |dq| {worst:.2e} rad over 400 actions");
    assert!(worst < 1e-5, "max |dq| {worst}");
    // The zero action is the reference itself.
    let r = spec.residual.as_ref().unwrap();
    let d = dec.decode_at(&[0.0; 12], r.time[7]).unwrap();
    for k in 0..12 {
        assert!((d.targets[k] - r.joint_pos[7][k].clamp(spec.low[k], spec.high[k])).abs() < 1e-12);
    }
}
