//! Orientation maths on known rotations, and the observation builder against policy metadata.

mod common;

use std::f64::consts::PI;

use common::{quat_from_rpy, PolicyFile};
use kick_policy::{roll_pitch, Component, ObservationBuilder, Policy, PolicyError, SensorReadings};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn roll_pitch_of_known_rotations() {
    assert_eq!(roll_pitch([1.0, 0.0, 0.0, 0.0]), Some((0.0, 0.0)));
    // 0.3 rad about x: pure roll. 0.4 rad about y: pure pitch. Half-angle quaternions written out.
    let (r, p) = roll_pitch([(0.15f64).cos(), (0.15f64).sin(), 0.0, 0.0]).unwrap();
    assert!(close(r, 0.3) && close(p, 0.0), "{r} {p}");
    let (r, p) = roll_pitch([(0.2f64).cos(), 0.0, (0.2f64).sin(), 0.0]).unwrap();
    assert!(close(r, 0.0) && close(p, 0.4), "{r} {p}");
    // Pure yaw is no tilt at all.
    let (r, p) = roll_pitch([(1.0f64).cos(), 0.0, 0.0, (1.0f64).sin()]).unwrap();
    assert!(close(r, 0.0) && close(p, 0.0), "{r} {p}");
    // Upside down about x: roll = pi.
    let (r, p) = roll_pitch([0.0, 1.0, 0.0, 0.0]).unwrap();
    assert!(close(r.abs(), PI) && close(p, 0.0), "{r} {p}");
}

#[test]
fn roll_pitch_recovers_zyx_angles_for_any_yaw() {
    for &roll in &[-1.2, -0.3, 0.0, 0.25, 1.0, 2.8] {
        for &pitch in &[-1.4, -0.5, 0.0, 0.1, 0.9, 1.5] {
            for &yaw in &[-3.0, -1.0, 0.0, 0.7, 2.5] {
                let q = quat_from_rpy(roll, pitch, yaw);
                let (r, p) = roll_pitch(q).unwrap();
                assert!(
                    close(r, roll) && close(p, pitch),
                    "rpy ({roll}, {pitch}, {yaw}) -> ({r}, {p})"
                );
                // -q is the same rotation; a scaled q is normalised.
                let neg = q.map(|v| -v);
                let scaled = q.map(|v| 3.7 * v);
                for other in [neg, scaled] {
                    let (r2, p2) = roll_pitch(other).unwrap();
                    assert!(close(r2, roll) && close(p2, pitch));
                }
            }
        }
    }
}

#[test]
fn roll_pitch_rejects_degenerate_quaternions() {
    assert_eq!(roll_pitch([0.0; 4]), None);
    assert_eq!(roll_pitch([f64::NAN, 0.0, 0.0, 0.0]), None);
    assert_eq!(roll_pitch([f64::INFINITY, 0.0, 0.0, 0.0]), None);
}

fn policy(state: &str) -> Policy {
    Policy::from_bytes(&PolicyFile::random(state, &[4], "relu", 5).to_bytes()).unwrap()
}

#[test]
fn gyro_state_values() {
    let p = policy("GyroState");
    let b = ObservationBuilder::for_policy(&p).unwrap();
    assert_eq!(b.name(), "GyroState");
    assert_eq!(
        b.components(),
        &[
            Component::Phase,
            Component::Orientation,
            Component::AngularVelocity
        ]
    );
    assert_eq!(b.size(), 6);
    let r = SensorReadings {
        orientation: quat_from_rpy(0.2, -0.1, 1.3),
        gyro: [1.0, -2.5, 30.0],
        time: 0.5,
        duration: 2.0,
    };
    let mut obs = [0.0f32; 6];
    b.build(&r, &mut obs).unwrap();
    let expected = [0.25, 0.2 / PI, -0.1 / PI, 0.1, -0.25, 3.0];
    for (o, e) in obs.iter().zip(expected) {
        assert!((*o as f64 - e).abs() < 1e-6, "{obs:?}");
    }
    // The observation feeds act() directly.
    let mut actor = kick_policy::Actor::new(p);
    let mut a = [0.0f32; 12];
    actor.act(&obs, &mut a).unwrap();
    assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
}

#[test]
fn phase_is_clamped() {
    let b = ObservationBuilder::new("PhaseState", &policy("PhaseState").metadata().observation)
        .unwrap();
    let mut obs = [0.0f32; 1];
    for (t, e) in [(-0.3, 0.0), (0.0, 0.0), (1.1, 0.5), (2.2, 1.0), (5.0, 1.0)] {
        b.build(
            &SensorReadings {
                time: t,
                duration: 2.2,
                ..Default::default()
            },
            &mut obs,
        )
        .unwrap();
        assert!((obs[0] - e).abs() < 1e-7, "t={t}: {}", obs[0]);
    }
}

#[test]
fn orientation_state_ignores_yaw() {
    let b = ObservationBuilder::for_policy(&policy("OrientationState")).unwrap();
    let mut a = [0.0f32; 3];
    let mut c = [0.0f32; 3];
    let base = SensorReadings {
        time: 0.3,
        duration: 1.0,
        ..Default::default()
    };
    b.build(
        &SensorReadings {
            orientation: quat_from_rpy(0.1, 0.2, 0.0),
            ..base
        },
        &mut a,
    )
    .unwrap();
    b.build(
        &SensorReadings {
            orientation: quat_from_rpy(0.1, 0.2, 2.0),
            ..base
        },
        &mut c,
    )
    .unwrap();
    for (x, y) in a.iter().zip(&c) {
        assert!((x - y).abs() < 1e-6);
    }
    assert!((a[1] as f64 - 0.1 / PI).abs() < 1e-7 && (a[2] as f64 - 0.2 / PI).abs() < 1e-7);
}

#[test]
fn bad_readings_are_errors() {
    let b = ObservationBuilder::for_policy(&policy("GyroState")).unwrap();
    let mut obs = [0.0f32; 6];
    let ok = SensorReadings::default();
    let bad = [
        SensorReadings {
            orientation: [0.0; 4],
            ..ok
        },
        SensorReadings {
            gyro: [0.0, f64::NAN, 0.0],
            ..ok
        },
        SensorReadings {
            duration: 0.0,
            ..ok
        },
        SensorReadings {
            time: f64::INFINITY,
            ..ok
        },
    ];
    for r in bad {
        assert!(
            matches!(b.build(&r, &mut obs), Err(PolicyError::InvalidReadings(_))),
            "{r:?}"
        );
    }
    assert!(matches!(
        b.build(&ok, &mut [0.0; 3]),
        Err(PolicyError::ObservationSizeMismatch {
            expected: 6,
            got: 3
        })
    ));
}

fn state_err(state: &str, spec: &kick_policy::ObservationSpec) -> String {
    match ObservationBuilder::new(state, spec) {
        Err(PolicyError::StateMismatch(msg)) => msg,
        other => panic!("expected StateMismatch, got {other:?}"),
    }
}

#[test]
fn state_must_match_metadata() {
    let spec = policy("PhaseState").metadata().observation.clone();
    // Configured for another state than the policy was trained on.
    let msg = state_err("GyroState", &spec);
    assert!(
        msg.contains("GyroState") && msg.contains("PhaseState"),
        "{msg}"
    );

    // Metadata claims a state whose component list is not that state's definition.
    let mut spec = policy("GyroState").metadata().observation.clone();
    spec.components.swap(1, 2);
    let msg = state_err("GyroState", &spec);
    assert!(msg.contains("angular_velocity"), "{msg}");

    let mut spec = policy("OrientationState").metadata().observation.clone();
    spec.components[1].name = "foot_pressure".into();
    assert!(state_err("OrientationState", &spec)
        .contains("unknown observation component \"foot_pressure\""));

    let mut spec = policy("OrientationState").metadata().observation.clone();
    spec.components[1].size = 3;
    spec.size = 4;
    assert!(state_err("OrientationState", &spec).contains("size 3"));

    let mut spec = policy("PhaseState").metadata().observation.clone();
    spec.name = "ComprehensiveState".into();
    assert!(state_err("ComprehensiveState", &spec).contains("unknown observation state"));
}
