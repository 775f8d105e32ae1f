//! The kick engine against the reference numbers of kick_engine.md §9 (thesis parameters, DeepKick
//! walkready, 2021 URDF, ball (0.2, 0.08), thesis quirks on), and the fixed default behaviour.
mod common;
use common::{assert_close, model_2021};
use kick_engine::engine::{choose_kicking_foot, kick_foot_yaw, plan, KickGoal, Phase};
use kick_engine::geometry::rpy;
use kick_engine::joints::{Side, WALKREADY};
use kick_engine::model::RobotModel;
use kick_engine::params::KickParams;
use kick_engine::reference::{generate, SamplingOptions};

fn thesis_params() -> KickParams {
    let mut p = KickParams::thesis();
    p.quirks.thesis_trunk_start = true;
    p
}

#[test]
fn goal_processing_matches_reference_numbers() {
    let m = model_2021();
    let plan = plan(&m, &thesis_params(), &KickGoal::thesis(), &WALKREADY).unwrap();
    assert_eq!(plan.side, Side::Left);
    assert_close(
        "base_footprint",
        plan.base_footprint.translation.vector.as_slice(),
        &[0.050, 0.000, -0.400],
        5e-4,
    );
    assert_close(
        "ball",
        plan.ball.coords.as_slice(),
        &[0.1985, 0.1793, -0.0080],
        5e-5,
    );
    assert!((plan.kick_yaw + 0.00354).abs() < 1e-5);
    assert_close(
        "windup",
        plan.windup.coords.as_slice(),
        &[-0.0315, 0.1801, 0.08],
        5e-5,
    );
    assert_close(
        "flying start",
        plan.flying_start.translation.vector.as_slice(),
        &[-0.0013, 0.1999, -0.0008],
        5e-5,
    );
    assert_close(
        "flying start rpy",
        rpy(&plan.flying_start.rotation).as_slice(),
        &[-0.00005, 0.0363, -0.0035],
        5e-5,
    );
    assert_close(
        "trunk measured start",
        plan.trunk_start.translation.vector.as_slice(),
        &[-0.0371, 0.1001, 0.4008],
        5e-5,
    );
    assert_close(
        "phase ends",
        &plan.phase_ends,
        &[0.64, 0.88, 1.01, 1.17, 1.32, 1.52, 1.64],
        1e-12,
    );
    assert!((plan.t_kick() - 1.09).abs() < 1e-12);
}

#[test]
fn spline_poses_match_reference_numbers() {
    let m = model_2021();
    let p = plan(&m, &thesis_params(), &KickGoal::thesis(), &WALKREADY).unwrap();
    let table: [(f64, [f64; 3], [f64; 3]); 9] = [
        (0.0, [-0.0013, 0.1999, -0.0008], [0.0, 0.085, 0.4008]),
        (0.64, [0.0, 0.1999, 0.0], [-0.02, -0.01, 0.36]),
        (0.88, [0.0, 0.17, 0.08], [-0.02, -0.01, 0.36]),
        (1.01, [-0.0315, 0.1801, 0.08], [-0.02, -0.01, 0.36]),
        (1.09, [0.0585, 0.1798, 0.08], [-0.02, -0.01, 0.36]),
        (1.17, [0.1985, 0.1793, 0.08], [-0.02, -0.01, 0.36]),
        (1.32, [0.0, 0.17, 0.08], [-0.02, -0.01, 0.36]),
        (1.52, [0.0, 0.17, 0.032], [-0.02, -0.01, 0.36]),
        (1.64, [0.0, 0.1999, 0.0], [0.0, 0.085, 0.4008]),
    ];
    for (t, fly, trunk) in table {
        assert_close(
            &format!("flying foot at {t}"),
            p.flying_foot(t).translation.vector.as_slice(),
            &fly,
            6e-5,
        );
        assert_close(
            &format!("trunk at {t}"),
            p.trunk(t).translation.vector.as_slice(),
            &trunk,
            6e-5,
        );
    }
    assert_close(
        "trunk rpy 0",
        rpy(&p.trunk(0.0).rotation).as_slice(),
        &[-0.0001, 0.0363, -0.0035],
        6e-5,
    );
    assert_close(
        "trunk rpy 0.64",
        rpy(&p.trunk(0.64).rotation).as_slice(),
        &[-0.1812, 0.1214, -0.0066],
        6e-5,
    );
    assert_close(
        "trunk rpy 0.88",
        rpy(&p.trunk(0.88).rotation).as_slice(),
        &[-0.208, 0.134, -0.007],
        1e-9,
    );
    assert!((p.flying_velocity(1.09).x - 2.26).abs() < 5e-3);
    assert!((p.flying_velocity(1.17).x - 1.0).abs() < 1e-4);
    // Peak foot speed 2.30 m/s near t = 1.099 s; overshoot to x = 0.2133 near 1.193 s.
    let (mut vmax, mut tv, mut xmax, mut tx) = (0.0, 0.0, f64::MIN, 0.0);
    for i in 0..=16400 {
        let t = i as f64 * 1e-4;
        let v = p.flying_velocity(t).x;
        let x = p.flying_foot(t).translation.x;
        if v > vmax {
            (vmax, tv) = (v, t);
        }
        if x > xmax {
            (xmax, tx) = (x, t);
        }
    }
    assert!(
        (vmax - 2.30).abs() < 5e-3 && (tv - 1.099).abs() < 2e-3,
        "peak {vmax} at {tv}"
    );
    assert!(
        (xmax - 0.2133).abs() < 1e-4 && (tx - 1.193).abs() < 2e-3,
        "max x {xmax} at {tx}"
    );
}

#[test]
fn ik_along_the_kick_matches_reference_numbers() {
    let m = model_2021();
    let r = generate(
        &m,
        &thesis_params(),
        &KickGoal::thesis(),
        &SamplingOptions {
            rate_hz: 100.0,
            ..Default::default()
        },
    )
    .unwrap();
    #[rustfmt::skip]
    let table: [(usize, [f64; 12]); 8] = [
        (0, [-0.0000, 0.1495, 0.3262, 1.0903, -0.5023, 0.1495, -0.0018, -0.0482, -0.3450, -1.1331, 0.5626, -0.0707]),
        (64, [-0.0600, 0.7085, 0.6368, 1.3393, -0.5517, 0.5302, -0.0479, 0.4819, -0.6494, -1.4039, 0.6289, 0.2816]),
        (88, [-0.0851, 0.8111, 1.0292, 2.1027, -0.9518, 0.6076, -0.0535, 0.5089, -0.6581, -1.3873, 0.6194, 0.2824]),
        (101, [-0.0923, 0.8453, 0.8523, 2.0241, -1.0554, 0.6421, -0.0535, 0.5089, -0.6581, -1.3873, 0.6194, 0.2824]),
        (109, [-0.0943, 0.8542, 1.2736, 2.0334, -0.6450, 0.6511, -0.0535, 0.5089, -0.6581, -1.3873, 0.6194, 0.2824]),
        (117, [-0.0976, 0.8686, 1.5072, 1.4767, 0.1428, 0.6657, -0.0535, 0.5089, -0.6581, -1.3873, 0.6194, 0.2824]),
        (152, [-0.0652, 0.7035, 0.8632, 1.7707, -0.7722, 0.4989, -0.0535, 0.5089, -0.6581, -1.3873, 0.6194, 0.2824]),
        (164, [-0.0000, 0.1499, 0.3369, 1.1042, -0.5055, 0.1499, -0.0018, -0.0482, -0.3450, -1.1331, 0.5626, -0.0707]),
    ];
    for (i, q) in table {
        assert_close(
            &format!("joints at {}", r.time[i]),
            &r.joint_pos[i],
            &q,
            6e-5,
        );
    }
    assert_close(
        "MOVE_BACK returns to the raised pose",
        &r.joint_pos[132],
        &r.joint_pos[88],
        1e-8,
    );
    assert!(r.meta.max_ik_residual[0] < 1e-6 && r.meta.max_ik_residual[1] < 1e-6);
}

#[test]
fn default_starts_at_the_measured_pose() {
    // Fixed quirk 1: with the default parameters the reference starts and ends exactly at the start state.
    let m = RobotModel::load_default().unwrap();
    let start = kick_engine::ik::stance(&m, 0.05, 0.10, 0.40).unwrap();
    let r = generate(
        &m,
        &KickParams::thesis(),
        &KickGoal::thesis(),
        &SamplingOptions {
            rate_hz: 30.0,
            start,
        },
    )
    .unwrap();
    assert_close("first sample = start", &r.joint_pos[0], &start, 1e-8);
    assert!(
        r.joint_vel[0].iter().all(|v| v.abs() < 1e-4),
        "starts at rest: {:?}",
        r.joint_vel[0]
    );
    // The thesis behaviour jumps: 0.1495 vs 0.1020 on LHipRoll at t = 0.
    let mut tp = KickParams::thesis();
    tp.quirks.thesis_trunk_start = true;
    let rt = generate(
        &m,
        &tp,
        &KickGoal::thesis(),
        &SamplingOptions {
            rate_hz: 30.0,
            start,
        },
    )
    .unwrap();
    assert!((rt.joint_pos[0][1] - start[1]).abs() > 0.03);
}

#[test]
fn foot_choice_and_side_kicks() {
    assert_eq!(choose_kicking_foot([0.2, 0.08], 0.0, 0.4), Side::Left);
    assert_eq!(choose_kicking_foot([0.2, -0.08], 0.0, 0.4), Side::Right);
    assert_eq!(choose_kicking_foot([0.2, 0.0], 0.0, 0.4), Side::Right);
    // Outside the corridor the side wins over the angle rule.
    assert_eq!(choose_kicking_foot([0.2, 0.25], 1.5, 0.4), Side::Left);
    assert_eq!(choose_kicking_foot([0.2, -0.25], -1.5, 0.4), Side::Right);
    // Inside: a kick to the left of the ball direction uses the right foot.
    assert_eq!(choose_kicking_foot([0.2, 0.05], 0.5, 0.4), Side::Right);
    assert_eq!(kick_foot_yaw(0.3), 0.3);
    assert!((kick_foot_yaw(1.2) - (1.2 - std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
    assert!((kick_foot_yaw(-1.2) - (-1.2 + std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
}

#[test]
fn right_kick_mirrors_left_kick() {
    let m = RobotModel::load_default().unwrap();
    let start = kick_engine::ik::stance(&m, 0.05, 0.10, 0.40).unwrap();
    let l = generate(
        &m,
        &KickParams::thesis(),
        &KickGoal::thesis(),
        &SamplingOptions {
            rate_hz: 30.0,
            start,
        },
    )
    .unwrap();
    let goal = KickGoal {
        ball: [0.2, -0.08],
        ..KickGoal::thesis()
    };
    let r = generate(
        &m,
        &KickParams::thesis(),
        &goal,
        &SamplingOptions {
            rate_hz: 30.0,
            start,
        },
    )
    .unwrap();
    assert_eq!(r.meta.kicking_side, Side::Right);
    // The flying foot mirrors in y; the model is symmetric up to the 1.5 mm left-hip offset.
    let k = l.len() / 2 + 3;
    let ly = l.left_sole[k].translation.y - l.right_sole[k].translation.y;
    let ry = r.left_sole[k].translation.y - r.right_sole[k].translation.y;
    assert!((ly - ry).abs() < 5e-3, "{ly} vs {ry}");
    assert_eq!(l.phase[k], r.phase[k]);
    assert!(matches!(
        l.phase[k],
        Phase::Windup | Phase::Kick | Phase::MoveBack
    ));
}
