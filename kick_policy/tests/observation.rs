//! Orientation maths on known rotations, and the observation builder against policy metadata:
//! every state's layout, foot poses against kick_engine's FK, finite-difference foot velocities,
//! the pressure filter (constants equal to jax_env's / scipy's, step response), reset.

mod common;

use std::f64::consts::PI;

use common::{quat_from_rpy, PolicyFile};
use kick_engine::joints::{Side, WALKREADY};
use kick_engine::model::RobotModel;
use kick_policy::{
    roll_pitch, rpy_sxyz, Component, ObservationBuilder, Policy, PolicyError, PressureFilter,
    Rates, SensorReadings, STATES,
};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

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
    let mut b = ObservationBuilder::for_policy(&p).unwrap();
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
        ..Default::default()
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
    let mut b = ObservationBuilder::new("PhaseState", &policy("PhaseState").metadata().observation)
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
    let mut b = ObservationBuilder::for_policy(&policy("OrientationState")).unwrap();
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
    let mut b = ObservationBuilder::for_policy(&policy("GyroState")).unwrap();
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
    spec.name = "NoSuchState".into();
    assert!(state_err("NoSuchState", &spec).contains("unknown observation state"));

    // The thesis foot frame swaps foot_pose for foot_pose_ankle, nothing else.
    let mut spec = policy("FootState").metadata().observation.clone();
    spec.components[1].name = "foot_velocity".into();
    assert!(state_err("FootState", &spec).contains("foot_velocity"));
    spec.components[1].name = "foot_pose_ankle".into();
    assert!(ObservationBuilder::new("FootState", &spec).is_ok());
    let mut spec = policy("PressureState").metadata().observation.clone();
    spec.components[1].name = "foot_pose_ankle".into();
    assert!(state_err("PressureState", &spec).contains("size 8"));
}

// ------------------------------------------------------------------ the full observation set

const DT: f64 = 1.0 / 30.0;
/// The jax_env / scipy.signal.butter(1, 1 / 120) coefficients of the 1 Hz low-pass at 240 Hz.
const B0: f64 = 0.01292156453915951;
const A1: f64 = -0.9741568709216809;

fn builder(state: &str) -> ObservationBuilder {
    ObservationBuilder::for_policy(&policy(state)).unwrap()
}

fn model() -> RobotModel {
    RobotModel::load_default().unwrap()
}

fn readings(q: [f64; 12]) -> SensorReadings {
    SensorReadings {
        joint_positions: q,
        time: 0.2,
        duration: 1.0,
        ..Default::default()
    }
}

fn build(b: &mut ObservationBuilder, r: &SensorReadings) -> Vec<f32> {
    let mut obs = vec![0.0f32; b.size()];
    b.build(r, &mut obs).unwrap();
    obs
}

fn assert_close(got: &[f32], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (*g as f64 - w).abs() <= tol,
            "{what}[{k}]: got {g}, want {w}\n got  {got:?}\n want {want:?}"
        );
    }
}

/// The 12 foot_pose values from kick_engine's FK, rpy by nalgebra's own Euler-angle routine.
fn expected_foot_pose(model: &RobotModel, q: &[f64; 12], frame: [&str; 2]) -> Vec<f64> {
    let jp = model.with_legs(q);
    let mut out = Vec::new();
    for (side, f) in ["l_sole", "r_sole"].iter().zip(frame) {
        let pos = model.fk(f, &jp).unwrap().translation.vector;
        let (r, p, y) = model.fk(side, &jp).unwrap().rotation.euler_angles();
        out.extend([pos.x, pos.y, pos.z, r / PI, p / PI, y / PI]);
    }
    out
}

#[test]
fn every_state_has_its_size_and_layout() {
    let want: &[(&str, usize, &[&str])] = &[
        ("PhaseState", 1, &["phase"]),
        ("OrientationState", 3, &["phase", "orientation"]),
        (
            "GyroState",
            6,
            &["phase", "orientation", "angular_velocity"],
        ),
        ("FootState", 13, &["phase", "foot_pose"]),
        (
            "FootVelocityState",
            25,
            &["phase", "foot_pose", "foot_velocity"],
        ),
        (
            "OrientationFootState",
            15,
            &["phase", "foot_pose", "orientation"],
        ),
        ("PressureState", 9, &["phase", "pressure"]),
        ("PressureFootState", 21, &["phase", "foot_pose", "pressure"]),
        (
            "ComprehensiveState",
            38,
            &[
                "phase",
                "foot_pose",
                "pressure",
                "foot_velocity",
                "orientation",
                "angular_velocity",
            ],
        ),
    ];
    assert_eq!(STATES.len(), want.len());
    for (state, size, comps) in want {
        let b = builder(state);
        assert_eq!(b.size(), *size, "{state}");
        let names: Vec<&str> = b.components().iter().map(|c| c.name()).collect();
        assert_eq!(&names, comps, "{state}");
        assert_eq!(b.substeps(), 8);
    }
}

#[test]
fn foot_pose_at_walkready_is_kick_engine_fk() {
    let m = model();
    let mut b = builder("FootState");
    let obs = build(&mut b, &readings(WALKREADY));
    assert_eq!(obs[0], 0.2);
    assert_close(
        &obs[1..],
        &expected_foot_pose(&m, &WALKREADY, ["l_sole", "r_sole"]),
        1e-6,
        "walkready",
    );
    // The project's walkready ("stance"): soles flat, 0.2 m apart, 0.4 m below and 5 cm in front
    // of base_link, symmetric in y.
    let stance = kick_engine::ik::stance(&m, 0.05, 0.10, 0.40).unwrap();
    let obs = build(&mut b, &readings(stance));
    let want = [
        0.05, 0.1, -0.4, 0.0, 0.0, 0.0, 0.05, -0.1, -0.4, 0.0, 0.0, 0.0,
    ];
    assert_close(&obs[1..], &want, 1e-5, "walkready stance");
    // Any pose: each foot follows its own leg's joints.
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    for _ in 0..20 {
        let q: [f64; 12] = std::array::from_fn(|k| WALKREADY[k] + rng.random_range(-0.4..0.4));
        let obs = build(&mut b, &readings(q));
        assert_close(
            &obs[1..],
            &expected_foot_pose(&m, &q, ["l_sole", "r_sole"]),
            1e-6,
            "random pose",
        );
    }
}

#[test]
fn thesis_foot_frame_reports_the_ankle_position() {
    let m = model();
    let mut spec = policy("FootState").metadata().observation.clone();
    spec.components[1].name = "foot_pose_ankle".into();
    let mut b = ObservationBuilder::new("FootState", &spec).unwrap();
    assert_eq!(b.components()[1], Component::FootPoseAnkle);
    let q = WALKREADY;
    let obs = build(&mut b, &readings(q));
    assert_close(
        &obs[1..],
        &expected_foot_pose(&m, &q, ["l_foot", "r_foot"]),
        1e-6,
        "ankle",
    );
    // The thesis numbers: the ankle lies 0.0529 m above the sole, 9 cm behind it.
    let sole = build(&mut builder("FootState"), &readings(q));
    assert!((obs[3] - sole[3] - 0.0529).abs() < 2e-3, "{obs:?} {sole:?}");
    assert!((sole[1] - obs[1] - 0.0908).abs() < 5e-3, "{obs:?} {sole:?}");
}

#[test]
fn foot_velocity_is_a_finite_difference_over_one_step() {
    let m = model();
    let mut b = builder("FootVelocityState");
    let q0 = WALKREADY;
    // First build after a reset: velocity 0.
    let obs = build(&mut b, &readings(q0));
    assert!(obs[13..].iter().all(|v| *v == 0.0), "{obs:?}");

    // Turn the left hip yaw by d: the left sole turns by d about the hip-yaw axis and swings about
    // the hip-yaw joint; the right sole stays put.
    let d = 0.03;
    let mut q1 = q0;
    q1[0] += d;
    let chain = m.leg_chain(Side::Left).unwrap();
    let joint: Isometry3<f64> = chain.base * chain.joints[0].0;
    let axis = joint.rotation * chain.joints[0].1.into_inner();
    let turn = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), d);
    let p0 = m
        .fk("l_sole", &m.with_legs(&q0))
        .unwrap()
        .translation
        .vector;
    let o = joint.translation.vector;
    let p1: Vector3<f64> = turn * (p0 - o) + o;
    let lin = (p1 - p0) / DT / 5.0;
    let ang = axis * d / DT / (8.0 * PI);
    let obs = build(&mut b, &readings(q1));
    let mut want = vec![lin.x, lin.y, lin.z, ang.x, ang.y, ang.z];
    want.extend([0.0; 6]);
    assert_close(&obs[13..], &want, 1e-6, "hip yaw");
    assert!(ang.norm() > 0.03, "the test must move something: {ang}");

    // The next step is relative to q1, not q0.
    let obs = build(&mut b, &readings(q1));
    assert_close(&obs[13..], &[0.0; 12], 1e-7, "held");
    // reset() forgets the previous pose.
    b.build(&readings(q0), &mut [0.0; 25]).unwrap();
    b.reset();
    let obs = build(&mut b, &readings(q1));
    assert_close(&obs[13..], &[0.0; 12], 0.0, "after reset");
}

#[test]
fn a_failing_build_changes_no_state() {
    let mut b = builder("FootVelocityState");
    let q0 = WALKREADY;
    build(&mut b, &readings(q0));
    let mut bad = readings(q0);
    bad.joint_positions[4] = f64::NAN;
    assert!(matches!(
        b.build(&bad, &mut [0.0; 25]),
        Err(PolicyError::InvalidReadings(_))
    ));
    bad = readings(WALKREADY.map(|v| v + 0.1));
    bad.duration = 0.0; // fails after the feet were computed
    assert!(b.build(&bad, &mut [0.0; 25]).is_err());
    // Still relative to q0.
    let obs = build(&mut b, &readings(q0));
    assert_close(&obs[13..], &[0.0; 12], 1e-7, "after failures");

    let mut p = builder("PressureState");
    assert!(p
        .push_pressure(&[1.0, 2.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0])
        .is_err());
    assert!(!p.pressure_filter().is_started());
}

#[test]
fn filter_constants_match_scipy_and_jax_env() {
    let f = PressureFilter::new(1.0, 240.0).unwrap();
    let (b0, b1, a1) = f.coefficients();
    assert!((b0 - B0).abs() < 1e-15 && (b1 - B0).abs() < 1e-15 && (a1 - A1).abs() < 1e-15);
    // Unit gain at DC: (b0 + b1) / (1 + a1) = 1.
    assert!(((b0 + b1) / (1.0 + a1) - 1.0).abs() < 1e-12);
    assert!(PressureFilter::new(0.0, 240.0).is_err());
    assert!(PressureFilter::new(130.0, 240.0).is_err());
}

#[test]
fn filter_step_response_is_first_order() {
    let mut f = PressureFilter::new(1.0, 240.0).unwrap();
    f.push(&[0.0; 8]); // at rest on 0
    assert_eq!(f.output(), [0.0; 8]);
    let p = -A1;
    let tau_samples = (240.0 / (2.0 * PI)).round() as i32; // one time constant 1 / (2 pi fc)
    for n in 0..2000 {
        f.push(&[1.0; 8]);
        let y = f.output()[3];
        // Closed form of the bilinear first-order step response from rest at 0.
        let want = 1.0 - (1.0 - B0) * p.powi(n);
        assert!((y - want).abs() < 1e-12, "sample {n}: {y} vs {want}");
        if n + 1 == tau_samples {
            assert!(
                (y - (1.0 - (-1.0f64).exp())).abs() < 0.01,
                "{y} after one tau"
            );
        }
    }
    assert!((f.output()[0] - 1.0).abs() < 1e-9, "steady state");
    // At rest on the first sample; negative forces count as 0.
    f.reset();
    f.push(&[5.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    f.push(&[5.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!((f.output()[0] - 5.0).abs() < 1e-12 && f.output()[1] == 0.0);
}

#[test]
fn pressure_state_holds_or_takes_pushed_samples() {
    let p = -A1;
    let reading = |forces: [f64; 8]| SensorReadings {
        cleat_forces: forces,
        time: 0.5,
        duration: 1.0,
        ..Default::default()
    };
    let c: [f64; 8] = std::array::from_fn(|k| 10.0 + k as f64);
    // Hold mode: the first build after a reset rests on the reading.
    let mut b = builder("PressureState");
    let obs = build(&mut b, &reading(c));
    let want: Vec<f64> = std::iter::once(0.5).chain(c.map(|v| v / 100.0)).collect();
    assert_close(&obs, &want, 1e-7, "at rest");
    // Then a step to 0 held for the control step's 8 physics samples: c (1 - b0) p^7.
    let obs = build(&mut b, &reading([0.0; 8]));
    let decay = (1.0 - B0) * p.powi(7);
    let want: Vec<f64> = std::iter::once(0.5)
        .chain(c.map(|v| v * decay / 100.0))
        .collect();
    assert_close(&obs, &want, 1e-7, "held step");

    // Push mode: the same samples pushed; the reading is then ignored.
    let mut b2 = builder("PressureState");
    b2.push_pressure(&c).unwrap();
    build(&mut b2, &reading([1e4; 8]));
    for _ in 0..8 {
        b2.push_pressure(&[0.0; 8]).unwrap();
    }
    let obs2 = build(&mut b2, &reading([1e4; 8]));
    assert_close(&obs2, &want, 1e-7, "pushed step");

    // reset() clears the filter: it rests on the next sample, whatever came before.
    b.reset();
    let obs = build(&mut b, &reading([7.0; 8]));
    assert_close(&obs[1..], &[0.07; 8], 1e-7, "after reset");
}

#[test]
fn comprehensive_state_layout_matches_its_parts() {
    let q = WALKREADY.map(|v| v * 0.9);
    let r = SensorReadings {
        orientation: common::quat_from_rpy(0.1, -0.2, 0.3),
        gyro: [1.0, 2.0, -3.0],
        time: 0.25,
        duration: 1.0,
        joint_positions: q,
        cleat_forces: [3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0],
    };
    let all = build(&mut builder("ComprehensiveState"), &r);
    let gyro = build(&mut builder("GyroState"), &r);
    let feet = build(&mut builder("PressureFootState"), &r);
    assert_eq!(all.len(), 38);
    assert_eq!(&all[0..21], &feet[..]); // phase, foot_pose, pressure
    assert!(all[21..33].iter().all(|v| *v == 0.0)); // foot velocity at the first build
    assert_eq!(&all[33..38], &gyro[1..6]); // orientation, angular velocity
}

#[test]
fn rates_come_from_the_policy_and_are_checked() {
    let b = builder("PressureState");
    assert_eq!(
        b.rates(),
        Rates {
            physics_hz: 240.0,
            control_hz: 30.0
        }
    );
    let spec = policy("PressureState").metadata().observation.clone();
    let b = ObservationBuilder::new("PressureState", &spec)
        .unwrap()
        .with_rates(Rates {
            physics_hz: 500.0,
            control_hz: 50.0,
        })
        .unwrap();
    assert_eq!(b.substeps(), 10);
    let k = (PI / 500.0).tan();
    assert!((b.pressure_filter().coefficients().0 - k / (1.0 + k)).abs() < 1e-15);
    for bad in [(240.0, 70.0), (240.0, 0.0), (20.0, 30.0)] {
        let r = Rates {
            physics_hz: bad.0,
            control_hz: bad.1,
        };
        assert!(matches!(
            ObservationBuilder::new("PressureState", &spec)
                .unwrap()
                .with_rates(r),
            Err(PolicyError::StateMismatch(_))
        ));
    }
}

#[test]
fn rpy_sxyz_inverts_the_composition() {
    for &(r, p, y) in &[(0.1, -0.2, 0.3), (-1.0, 0.5, 2.5), (0.0, 0.0, -3.0)] {
        let m = UnitQuaternion::from_euler_angles(r, p, y).to_rotation_matrix();
        let got = rpy_sxyz(m.matrix());
        assert!(
            (got[0] - r).abs() < 1e-12 && (got[1] - p).abs() < 1e-12 && (got[2] - y).abs() < 1e-12
        );
    }
}
