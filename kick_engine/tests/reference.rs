//! Reference trajectories: sampling, the file format round trip, and bad input.
use kick_engine::engine::{KickGoal, Phase};
use kick_engine::ik::stance;
use kick_engine::model::RobotModel;
use kick_engine::params::KickParams;
use kick_engine::reference::{generate, ReferenceTrajectory, SamplingOptions};
use kick_engine::Error;

fn traj(rate: f64) -> ReferenceTrajectory {
    let m = RobotModel::load_default().unwrap();
    let start = stance(&m, 0.05, 0.10, 0.40).unwrap();
    generate(
        &m,
        &KickParams::thesis(),
        &KickGoal::thesis(),
        &SamplingOptions {
            rate_hz: rate,
            start,
        },
    )
    .unwrap()
}

#[test]
fn sampling_covers_the_kick_at_the_requested_rate() {
    let t = traj(30.0);
    assert_eq!(t.len(), 51, "0 .. 49/30 s at 30 Hz, then 1.64 s");
    assert_eq!(*t.time.last().unwrap(), 1.64_f64.min(t.meta.duration));
    assert_eq!(*t.progress.last().unwrap(), 1.0);
    assert!((t.time[1] - 1.0 / 30.0).abs() < 1e-12);
    assert!((t.meta.t_kick - 1.09).abs() < 1e-12);
    assert_eq!(t.phase[0], Phase::MoveTrunk);
    assert_eq!(t.phase[33], Phase::Kick); // 1.1 s
    assert!(t.progress.windows(2).all(|w| w[1] > w[0]));
    let fast = traj(240.0);
    assert_eq!(fast.len(), 395);
    // Same motion at both rates.
    for (i, k) in [(3usize, 24usize), (33, 264)] {
        assert!((t.time[i] - fast.time[k]).abs() < 1e-12);
        for j in 0..12 {
            assert!(
                (t.joint_pos[i][j] - fast.joint_pos[k][j]).abs() < 1e-8,
                "{} vs {}",
                t.joint_pos[i][j],
                fast.joint_pos[k][j]
            );
        }
    }
    // Joint velocities agree with differences of the 240 Hz positions (in the smooth MOVE_TRUNK phase;
    // 240 Hz differences are too coarse for the kick's accelerations).
    for k in 10..140 {
        for j in 0..12 {
            let fd = (fast.joint_pos[k + 1][j] - fast.joint_pos[k - 1][j]) * 120.0;
            assert!(
                (fd - fast.joint_vel[k][j]).abs() < 0.02 * (1.0 + fd.abs()),
                "k {k} j {j}: {fd} vs {}",
                fast.joint_vel[k][j]
            );
        }
    }
    // The support sole stays at the world origin; the ball rests on the floor in front of the kicking foot.
    for p in &t.right_sole {
        assert!(p.translation.vector.norm() < 1e-9 && p.rotation.angle() < 1e-9);
    }
    assert!(
        (t.ball_start.z - 0.07).abs() < 1e-12 && t.ball_start.x > 0.15 && t.ball_start.y > 0.15
    );
    // The flying sole passes through the ball centre's x/y at the end of the KICK phase.
    let m = RobotModel::load_default().unwrap();
    let plan = kick_engine::engine::plan(
        &m,
        &KickParams::thesis(),
        &KickGoal::thesis(),
        &t.meta.walkready,
    )
    .unwrap();
    let at_ball = plan.flying_foot(plan.phase_ends[3]).translation.vector;
    assert!((at_ball.x - t.ball_start.x).abs() < 1e-9 && (at_ball.y - t.ball_start.y).abs() < 1e-9);
}

#[test]
fn safetensors_round_trip() {
    let t = traj(30.0);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("reference.safetensors");
    t.write_safetensors(&path).unwrap();
    let back = ReferenceTrajectory::read_safetensors(&path).unwrap();
    assert_eq!(back.meta, t.meta);
    assert_eq!(back.time, t.time);
    assert_eq!(back.joint_pos, t.joint_pos);
    assert_eq!(back.joint_vel, t.joint_vel);
    assert_eq!(back.phase, t.phase);
    for i in 0..t.len() {
        assert!((back.trunk[i].translation.vector - t.trunk[i].translation.vector).norm() == 0.0);
        assert!(
            back.left_sole[i]
                .rotation
                .angle_to(&t.left_sole[i].rotation)
                < 1e-12
        );
    }
    // Only the final file exists: no temporary left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1);
}

#[test]
fn csv_has_named_columns_and_one_row_per_sample() {
    let t = traj(30.0);
    let csv = t.to_csv();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "time",
        "progress",
        "phase",
        "LHipYaw",
        "RAnkleRoll",
        "LKnee_vel",
        "trunk_qw",
        "l_sole_z",
        "r_sole_yaw",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), t.len());
    let knee = header.iter().position(|h| *h == "LKnee").unwrap();
    let row: Vec<&str> = rows[30].split(',').collect();
    assert_eq!(row.len(), header.len());
    assert!((row[knee].parse::<f64>().unwrap() - t.joint_pos[30][3]).abs() < 1e-7);
    assert_eq!(row[2], t.phase[30].name());
}

#[test]
fn corrupt_or_foreign_files_are_rejected() {
    let t = traj(30.0);
    let bytes = t.to_safetensors().unwrap();
    let msg = |b: &[u8]| match ReferenceTrajectory::from_safetensors(b) {
        Err(Error::ReferenceFile { message, .. }) => message,
        other => panic!("expected a reference-file error, got {other:?}"),
    };
    let m = msg(&bytes[..bytes.len() / 2]);
    assert!(m.contains("not a safetensors file"), "{m}");
    assert!(msg(b"garbage").contains("not a safetensors file"));
    let mut v7 = t.clone();
    v7.meta.version = 7;
    assert!(msg(&v7.to_safetensors().unwrap()).contains("unknown format version Some(7)"));
    let mut swapped = t.clone();
    swapped.meta.joint_order.swap(0, 1);
    assert!(msg(&swapped.to_safetensors().unwrap()).contains("joint order"));
    let mut nan = t.clone();
    nan.joint_pos[3][2] = f64::NAN;
    assert!(msg(&nan.to_safetensors().unwrap()).contains("joint_pos contains non-finite"));
}

#[test]
fn bad_goals_and_parameters_are_errors() {
    let m = RobotModel::load_default().unwrap();
    let opts = SamplingOptions::default();
    let p = KickParams::thesis();
    // Out of reach: the windup point is far beyond the leg.
    let far = KickGoal {
        ball: [0.6, 0.08],
        ..KickGoal::thesis()
    };
    match generate(&m, &p, &far, &opts) {
        Err(Error::Unreachable { phase, leg, .. }) => {
            assert_eq!(leg, "left");
            assert!(phase == "WINDUP" || phase == "KICK", "{phase}");
        }
        other => panic!("expected unreachable, got {other:?}"),
    }
    let nan = KickGoal {
        ball: [f64::NAN, 0.08],
        ..KickGoal::thesis()
    };
    assert!(matches!(generate(&m, &p, &nan, &opts), Err(Error::Goal(m)) if m.contains("ball x")));
    let slow = KickGoal {
        speed: 0.0,
        ..KickGoal::thesis()
    };
    assert!(matches!(
        generate(&m, &p, &slow, &opts),
        Err(Error::Goal(_))
    ));
    let bad_rate = SamplingOptions {
        rate_hz: f64::INFINITY,
        ..SamplingOptions::default()
    };
    assert!(generate(&m, &p, &KickGoal::thesis(), &bad_rate).is_err());
    let mut start = opts.start;
    start[3] = f64::NAN;
    assert!(generate(
        &m,
        &p,
        &KickGoal::thesis(),
        &SamplingOptions {
            start,
            ..SamplingOptions::default()
        }
    )
    .is_err());

    let text = kick_engine::params::THESIS_TOML;
    let err = |t: &str| {
        KickParams::from_toml_str(t, "k.toml")
            .unwrap_err()
            .to_string()
    };
    let e = err(&text.replace("kick_time = 0.16", "kick_time = 0.0"));
    assert!(
        e.contains("k.toml") && e.contains("kick_time = 0") && e.contains("positive"),
        "{e}"
    );
    let e = err(&text.replace("move_back_time = 0.15", "move_back_time = -0.1"));
    assert!(e.contains("move_back_time"), "{e}");
    let e = err(&text.replace("foot_rise = 0.08", "foot_rise = 0.08\nfoot_raise = 0.1"));
    assert!(
        e.contains("unknown field `foot_raise`") && e.contains("line"),
        "{e}"
    );
    let e = err(&text.replace("trunk_height = 0.36", "trunk_height = \"high\""));
    assert!(e.contains("invalid type") && e.contains("line 11"), "{e}");
    let e = err(&text.replace("trunk_pitch = 0.134", "trunk_pitch = nan"));
    assert!(e.contains("trunk_pitch") && e.contains("finite"), "{e}");
    let e = err(&text.replace("kick_windup_distance = 0.23\n", ""));
    assert!(e.contains("missing field `kick_windup_distance`"), "{e}");
}
