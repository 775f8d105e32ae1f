//! The action decoder: joint and Cartesian actions, the IK-failure rule, spec errors.

mod common;

use common::{PolicyFile, JOINTS};
use kick_engine::ik::{stance, IkError};
use kick_engine::model::RobotModel;
use kick_policy::{
    ActionDecoder, ActionError, ActionKind, ActionSpec, InvalidPolicy, Policy, PolicyError,
};
use serde_json::{json, Value};

/// The project's walkready: soles flat, 0.20 m apart, 0.40 m below and 0.05 m in front of base_link.
fn walkready() -> [f64; 12] {
    stance(&RobotModel::load_default().unwrap(), 0.05, 0.10, 0.40).unwrap()
}

/// The `action` entry jax_env writes for the default [cartesian] box (configs/default.toml).
fn cartesian_action() -> Value {
    let model = RobotModel::load_default().unwrap();
    let (low, high): (Vec<f64>, Vec<f64>) = JOINTS
        .iter()
        .map(|n| {
            let j = model.joint(n).unwrap();
            (j.lower, j.upper)
        })
        .unzip();
    common::cartesian_action(&low, &high, model.digest())
}

fn cartesian_file() -> PolicyFile {
    let mut f = PolicyFile::random("PhaseState", &[8], "relu", 4);
    f.meta["action"] = cartesian_action();
    f
}

fn spec() -> ActionSpec {
    serde_json::from_value(cartesian_action()).unwrap()
}

/// The walkready pose in action scale, by hand from the box: x (0.05 - 0.1) / 0.25, y 0,
/// z (-0.40 + 0.30) / -0.14, flat.
fn walkready_action() -> [f32; 12] {
    let z = (-0.40 + 0.30) / -0.14;
    [-0.2, 0.0, z, 0.0, 0.0, 0.0, -0.2, 0.0, z, 0.0, 0.0, 0.0].map(|v: f64| v as f32)
}

fn bad_metadata(f: &PolicyFile) -> String {
    match Policy::from_bytes(&f.to_bytes()) {
        Err(e) => match e.invalid() {
            Some(InvalidPolicy::BadMetadata(msg)) => msg.clone(),
            other => panic!("expected BadMetadata, got {other:?}"),
        },
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn joint_decoder_is_the_joint_mapping() {
    let f = PolicyFile::random("PhaseState", &[4], "relu", 1);
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    let mut dec = p.action_decoder([0.0; 12]).unwrap();
    assert_eq!(dec.kind(), ActionKind::Joint);
    for a in [[-1.0f32; 12], [1.0; 12], [0.3; 12], [7.0; 12]] {
        let d = dec.decode(&a).unwrap();
        assert!(d.applied);
        assert_eq!(d.targets, p.joint_targets(&a).unwrap());
        assert_eq!(dec.previous(), &d.targets);
    }
    // A known pose encodes and decodes back (f32 rounding of the action).
    let low = &p.metadata().action.low;
    let high = &p.metadata().action.high;
    let q: [f64; 12] = std::array::from_fn(|i| low[i] + 0.37 * (high[i] - low[i]));
    let a = dec.encode(&q).map(|v| v as f32);
    let d = dec.decode(&a).unwrap();
    for (i, (t, q)) in d.targets.iter().zip(q).enumerate() {
        assert!((t - q).abs() < 1e-6, "{i}");
    }
    assert!(matches!(
        dec.decode(&[0.0; 11]),
        Err(PolicyError::ActionSizeMismatch {
            expected: 12,
            got: 11
        })
    ));
}

#[test]
fn cartesian_walkready_action_decodes_to_walkready() {
    let p = Policy::from_bytes(&cartesian_file().to_bytes()).unwrap();
    assert_eq!(p.metadata().action.kind, "cartesian");
    let wr = walkready();
    let mut dec = p.action_decoder([0.0; 12]).unwrap();
    assert_eq!(dec.kind(), ActionKind::Cartesian);
    let a = walkready_action();
    let enc = dec.encode(&wr);
    for i in 0..12 {
        assert!((enc[i] - f64::from(a[i])).abs() < 1e-6, "{i}: {enc:?}");
    }
    let goals = dec.sole_goals(&a).unwrap();
    assert!((goals[0].translation.vector - nalgebra::Vector3::new(0.05, 0.1, -0.4)).norm() < 1e-6);
    let d = dec.decode(&a).unwrap();
    assert!(d.applied && dec.last_ik_error().is_none());
    for i in 0..12 {
        assert!(
            (d.targets[i] - wr[i]).abs() < 1e-5,
            "{}: {} vs {}",
            JOINTS[i],
            d.targets[i],
            wr[i]
        );
    }
    // A Cartesian action is stateful: the stateless joint_targets refuses it.
    assert!(matches!(
        p.joint_targets(&a),
        Err(PolicyError::Action(ActionError::NeedsDecoder))
    ));
}

#[test]
fn failed_ik_keeps_the_previous_targets_of_both_legs() {
    let wr = walkready();
    let initial = [0.01; 12];
    let mut dec = ActionDecoder::new(&spec(), initial).unwrap();
    let a = walkready_action();
    // Left sole 0.35 m ahead at the lowest z: out of reach, before anything was applied.
    let mut far = a;
    far[0] = 1.0;
    far[2] = 1.0;
    let d = dec.decode(&far).unwrap();
    assert!(!d.applied);
    assert_eq!(d.targets, initial);
    assert!(matches!(
        dec.last_ik_error(),
        Some(IkError::Unreachable { side: "left", .. })
    ));
    let ok = dec.decode(&a).unwrap();
    assert!(ok.applied);
    // Right leg out of reach, left leg moved but reachable: both keep the walkready targets.
    let mut right_far = a;
    right_far[0] = 0.1;
    right_far[6] = 1.0;
    right_far[8] = 1.0;
    let d = dec.decode(&right_far).unwrap();
    assert!(!d.applied);
    assert_eq!(d.targets, ok.targets);
    assert!(matches!(
        dec.last_ik_error(),
        Some(IkError::Unreachable { side: "right", .. })
    ));
    // A non-finite action is refused the same way.
    let mut nan = a;
    nan[4] = f32::NAN;
    assert!(!dec.decode(&nan).unwrap().applied);
    assert!(matches!(
        dec.last_ik_error(),
        Some(IkError::NonFinite { .. })
    ));
    // A reachable new pose applies again.
    let mut moved = a;
    moved[0] = 0.1;
    let d = dec.decode(&moved).unwrap();
    assert!(d.applied && dec.last_ik_error().is_none());
    assert!(
        (d.targets[2] - wr[2]).abs() > 1e-3,
        "the left hip pitch moved"
    );
    for (t, w) in d.targets[6..].iter().zip(&wr[6..]) {
        assert!((t - w).abs() < 1e-5, "the right leg stayed");
    }
    dec.reset(initial);
    assert_eq!(dec.previous(), &initial);
}

#[test]
fn cartesian_decoder_follows_the_spec_joint_order() {
    let mut s = spec();
    // Right leg first.
    s.joint_order = JOINTS[6..]
        .iter()
        .chain(&JOINTS[..6])
        .map(|n| n.to_string())
        .collect();
    let mut dec = ActionDecoder::new(&s, [0.0; 12]).unwrap();
    let d = dec.decode(&walkready_action()).unwrap();
    let wr = walkready();
    for i in 0..6 {
        assert!((d.targets[i] - wr[6 + i]).abs() < 1e-5);
        assert!((d.targets[6 + i] - wr[i]).abs() < 1e-5);
    }
}

#[test]
fn cartesian_spec_errors_are_clear() {
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "/action/cartesian/centre",
            json!(vec![0.0; 11]),
            "cartesian.centre has 11 values, expected 12",
        ),
        (
            "/action/cartesian/half_range/4",
            json!(0.0),
            "coordinate left_pitch: half_range is 0",
        ),
        (
            "/action/cartesian/half_range/9",
            json!(1.6),
            "coordinate right_roll: |centre| + |half_range| = 1.6 rad must stay below",
        ),
        (
            "/action/cartesian/centre/2",
            json!(-0.9),
            "coordinate left_z: |centre| + |half_range|",
        ),
        (
            "/action/cartesian/centre/0",
            json!(null),
            "invalid type: null",
        ),
        (
            "/action/cartesian/euler",
            json!("szyx"),
            "euler is \"szyx\", expected sxyz",
        ),
        (
            "/action/cartesian/on_ik_failure",
            json!("zero"),
            "on_ik_failure is \"zero\", expected keep_previous",
        ),
        ("/action/cartesian/frame", json!("world"), "frame"),
        ("/action/cartesian/coordinates/0", json!("x"), "coordinates"),
        (
            "/action/cartesian/sole_frames",
            json!(["l_sole"]),
            "sole_frames",
        ),
        ("/action/cartesian/ik_accept", json!(-1.0), "ik_accept"),
        (
            "/action/type",
            json!("polar"),
            "unknown action.type \"polar\"",
        ),
    ];
    for (pointer, value, needle) in cases {
        let mut f = cartesian_file();
        *f.meta.pointer_mut(pointer).unwrap() = value;
        let msg = bad_metadata(&f);
        assert!(msg.contains(needle), "{pointer}: {msg}");
    }
    let mut f = cartesian_file();
    f.meta["action"]
        .as_object_mut()
        .unwrap()
        .remove("cartesian");
    assert!(bad_metadata(&f).contains("needs the `action.cartesian` entry"));

    // Checks only the decoder can make: the joints and the robot model.
    let mut s = spec();
    s.joint_order[3] = "LKnie".into();
    assert_eq!(
        ActionDecoder::new(&s, [0.0; 12]).unwrap_err(),
        ActionError::UnknownJoint("LKnie".into())
    );
    let mut s = spec();
    s.cartesian.as_mut().unwrap().urdf_digest = "0".repeat(64);
    assert!(matches!(
        ActionDecoder::new(&s, [0.0; 12]),
        Err(ActionError::ModelMismatch { .. })
    ));
    let mut s = spec();
    s.cartesian.as_mut().unwrap().half_range[1] = f64::NAN;
    assert!(matches!(
        ActionDecoder::new(&s, [0.0; 12]),
        Err(ActionError::BadBound {
            coordinate: "left_y",
            ..
        })
    ));
    let mut s = spec();
    s.kind = "polar".into();
    assert_eq!(
        ActionDecoder::new(&s, [0.0; 12]).unwrap_err(),
        ActionError::UnknownType("polar".into())
    );
    // The joint entry stays as it was: no `cartesian` key is written for it.
    let f = PolicyFile::random("PhaseState", &[4], "relu", 1);
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    let written = serde_json::to_value(&p.metadata().action).unwrap();
    assert_eq!(written, f.meta["action"]);
}
