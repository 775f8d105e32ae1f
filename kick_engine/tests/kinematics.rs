//! Forward kinematics against the model figures, and the IK round trip.
mod common;
use common::{assert_close, model_2021};
use kick_engine::geometry::rpy;
use kick_engine::ik::{stance, IkError, LegIk};
use kick_engine::joints::{Side, WALKREADY};
use kick_engine::model::RobotModel;
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};

fn pose6(p: &Isometry3<f64>) -> Vec<f64> {
    let t = p.translation.vector;
    let r = rpy(&p.rotation);
    vec![t.x, t.y, t.z, r.x, r.y, r.z]
}

#[test]
fn fk_at_zero_matches_model_figures() {
    // docs/robot_model.md: soles at (0.0974, +-0.069..0.070, -0.420), pitched -15 deg, at q = 0.
    let m = RobotModel::load_default().unwrap();
    let q = m.zero();
    assert_close(
        "l_sole",
        &pose6(&m.fk("l_sole", &q).unwrap()),
        &[0.097365, 0.068721, -0.419889, 0.0, -0.261804, 0.0],
        5e-6,
    );
    assert_close(
        "r_sole",
        &pose6(&m.fk("r_sole", &q).unwrap()),
        &[0.097799, -0.070225, -0.420139, 0.0, -0.261805, 0.0],
        1e-5,
    );
}

#[test]
fn fk_at_thesis_walkready_matches_both_revisions() {
    // wolfgang_model.md §5 (2021 URDF): l_sole (0.05, 0.1, -0.4) flat, r_sole (0.052, -0.0999, -0.3992) pitch -0.0363.
    let m = model_2021();
    let q = m.with_legs(&WALKREADY);
    assert_close(
        "2021 l_sole",
        &pose6(&m.fk("l_sole", &q).unwrap()),
        &[0.05, 0.1, -0.4, 0.0, 0.0, 0.0],
        1e-4,
    );
    let r = pose6(&m.fk("r_sole", &q).unwrap());
    assert_close(
        "2021 r_sole",
        &r[..5],
        &[0.05196, -0.099921, -0.399178, -0.000062, -0.036301],
        1e-5,
    );
    // The project model (2026 right-ankle fix): the right sole is rolled by the 0.0225 rad fix.
    let m = RobotModel::load_default().unwrap();
    let q = m.with_legs(&WALKREADY);
    assert_close(
        "l_sole",
        &pose6(&m.fk("l_sole", &q).unwrap()),
        &[0.050004, 0.100006, -0.400001, 0.000014, -0.00001, 0.000001],
        2e-6,
    );
    assert_close(
        "r_sole",
        &pose6(&m.fk("r_sole", &q).unwrap()),
        &[
            0.051968, -0.098728, -0.399506, 0.022408, -0.036301, 0.003538,
        ],
        2e-6,
    );
    assert_close(
        "imu",
        &pose6(&m.fk("imu_frame", &q).unwrap()),
        &[-0.036975, -0.047461, 0.224, 0.0, 0.0, 0.0],
        2e-6,
    );
}

#[test]
fn cleats_sit_at_the_sole_corners() {
    let m = RobotModel::load_default().unwrap();
    let q = m.with_legs(&WALKREADY);
    let c = m
        .relative("l_sole", "l_cleat_l_front", &q)
        .unwrap()
        .translation
        .vector;
    assert_close(
        "l_cleat_l_front in l_sole",
        c.as_slice(),
        &[0.086232, 0.045278, 0.0049],
        2e-6,
    );
    let c = m
        .relative("r_sole", "r_cleat_r_back", &q)
        .unwrap()
        .translation
        .vector;
    assert_close(
        "r_cleat_r_back in r_sole",
        c.as_slice(),
        &[-0.097768, -0.044278, 0.0049],
        2e-6,
    );
}

#[test]
fn leg_chain_fk_equals_tree_fk() {
    let m = RobotModel::load_default().unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    for side in [Side::Left, Side::Right] {
        let chain = m.leg_chain(side).unwrap();
        for _ in 0..50 {
            let legs: [f64; 12] =
                std::array::from_fn(|k| WALKREADY[k] + rng.random_range(-0.5..0.5));
            let q6: [f64; 6] = std::array::from_fn(|k| legs[side.offset() + k]);
            let a = chain.fk(&q6);
            let b = m.fk(side.sole_frame(), &m.with_legs(&legs)).unwrap();
            assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
            assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
        }
    }
}

#[test]
fn ik_round_trip_on_random_reachable_poses() {
    let m = RobotModel::load_default().unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut worst = (0.0f64, 0.0f64);
    for side in [Side::Left, Side::Right] {
        let ik = LegIk::new(m.leg_chain(side).unwrap());
        let chain = ik.chain().clone();
        let mut n = 0;
        while n < 1000 {
            let q: [f64; 6] = std::array::from_fn(|k| {
                let (lo, hi) = chain.limits[k];
                (WALKREADY[side.offset() + k] + rng.random_range(-0.35..0.35)).clamp(lo, hi)
            });
            let goal = chain.fk(&q);
            // No seed: the closed form alone must lead Newton to the exact pose.
            let sol = ik
                .solve(&goal, None)
                .unwrap_or_else(|e| panic!("{side:?} {q:?}: {e}"));
            let got = chain.fk(&sol.q);
            let ep = (got.translation.vector - goal.translation.vector).norm();
            let er = got.rotation.angle_to(&goal.rotation);
            assert!(ep < 1e-6 && er < 1e-6, "{side:?} residual {ep} m {er} rad");
            worst = (worst.0.max(ep), worst.1.max(er));
            n += 1;
        }
    }
    assert!(worst.0 < 1e-9 && worst.1 < 1e-9, "worst residual {worst:?}");
}

#[test]
fn ik_reports_unreachable_limits_and_nan() {
    let m = RobotModel::load_default().unwrap();
    let ik = LegIk::new(m.leg_chain(Side::Left).unwrap());
    let far = Isometry3::translation(0.5, 0.1, -0.2);
    assert!(matches!(
        ik.solve(&far, None),
        Err(IkError::Unreachable { side: "left", .. })
    ));
    // The walkready sole turned 2 rad about its vertical: only a hip yaw beyond +-pi/2 reaches it.
    let q: [f64; 6] = std::array::from_fn(|k| WALKREADY[k]);
    let goal = ik.chain().fk(&q) * nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 2.0);
    match ik.solve(&goal, Some(&q)) {
        Err(IkError::JointLimit { joint, value, .. }) => {
            assert_eq!(joint, "LHipYaw");
            assert!((value.abs() - 2.0).abs() < 1e-3, "{value}");
        }
        other => panic!("expected a hip-yaw limit error, got {other:?}"),
    }
    let nan = Isometry3::translation(f64::NAN, 0.1, -0.3);
    assert_eq!(
        ik.solve(&nan, None),
        Err(IkError::NonFinite { side: "left" })
    );
}

#[test]
fn stance_is_flat_and_symmetric() {
    let m = RobotModel::load_default().unwrap();
    let q = stance(&m, 0.05, 0.10, 0.40).unwrap();
    let jq = m.with_legs(&q);
    assert_close(
        "l_sole",
        &pose6(&m.fk("l_sole", &jq).unwrap()),
        &[0.05, 0.10, -0.40, 0.0, 0.0, 0.0],
        1e-9,
    );
    assert_close(
        "r_sole",
        &pose6(&m.fk("r_sole", &jq).unwrap()),
        &[0.05, -0.10, -0.40, 0.0, 0.0, 0.0],
        1e-9,
    );
    // Close to the thesis walkready (which was solved for the same stance on the 2021 model).
    for k in 0..12 {
        assert!(
            (q[k] - WALKREADY[k]).abs() < 0.05,
            "joint {k}: {} vs {}",
            q[k],
            WALKREADY[k]
        );
    }
}
