//! The demonstration: the Bit-Bots dynamic kick engine of the thesis era, as a pure planner.
//!
//! [`plan`] turns a goal (ball position, kick direction and speed in `base_footprint`) and the start
//! joint state into a [`KickPlan`]: the kicking side, the seven phase end times, and two pose splines
//! in the support-sole frame, one for the flying sole and one for the trunk (base_link). Sampling the
//! plan is side-effect free; the thesis engine's update-order lag is a sampling option
//! (`Quirks::thesis_sample_lag`, applied in `reference`).

use crate::error::{Error, Result};
use crate::geometry::rpy;
use crate::joints::{Side, N_LEG};
use crate::model::RobotModel;
use crate::params::KickParams;
use crate::spline::{Key, PoseSpline};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// What to kick: the ball position and kick direction in base_footprint, and the foot speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KickGoal {
    /// Ball centre (x, y) in base_footprint [m].
    pub ball: [f64; 2],
    /// Kick direction yaw in base_footprint [rad].
    pub direction: f64,
    /// Flying-foot speed at the ball [m/s].
    pub speed: f64,
}

impl KickGoal {
    /// The thesis goal: ball (0.2, 0.08), straight ahead, 1 m/s.
    pub fn thesis() -> KickGoal {
        KickGoal {
            ball: [0.2, 0.08],
            direction: 0.0,
            speed: 1.0,
        }
    }

    /// Reject non-finite values and speeds outside (0, 10] m/s.
    pub fn validate(&self) -> Result<()> {
        let vals = [
            ("ball x", self.ball[0]),
            ("ball y", self.ball[1]),
            ("direction", self.direction),
            ("speed", self.speed),
        ];
        for (n, v) in vals {
            if !v.is_finite() {
                return Err(Error::Goal(format!("{n} = {v} is not a finite number")));
            }
        }
        if self.speed <= 0.0 || self.speed > 10.0 {
            return Err(Error::Goal(format!(
                "speed = {} m/s must be in (0, 10]",
                self.speed
            )));
        }
        if self.direction.abs() > std::f64::consts::PI {
            return Err(Error::Goal(format!(
                "direction = {} rad must be in [-pi, pi]",
                self.direction
            )));
        }
        Ok(())
    }
}

/// The seven phases of the kick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Phase {
    /// Shift the trunk over the support foot.
    MoveTrunk,
    /// Lift the flying foot.
    RaiseFoot,
    /// Move the raised foot behind the ball.
    Windup,
    /// Swing through the ball.
    Kick,
    /// Bring the foot back.
    MoveBack,
    /// Lower the foot.
    LowerFoot,
    /// Trunk back to double support.
    MoveTrunkBack,
}

impl Phase {
    /// All phases, in order.
    pub const ALL: [Phase; 7] = [
        Phase::MoveTrunk,
        Phase::RaiseFoot,
        Phase::Windup,
        Phase::Kick,
        Phase::MoveBack,
        Phase::LowerFoot,
        Phase::MoveTrunkBack,
    ];

    /// Upper-case name as in the engine.
    pub fn name(self) -> &'static str {
        [
            "MOVE_TRUNK",
            "RAISE_FOOT",
            "WINDUP",
            "KICK",
            "MOVE_BACK",
            "LOWER_FOOT",
            "MOVE_TRUNK_BACK",
        ][self as usize]
    }
}

/// A planned kick: splines in the support-sole frame plus the quantities the engine derived.
#[derive(Debug, Clone)]
pub struct KickPlan {
    /// The kicking (flying) foot.
    pub side: Side,
    /// Cumulative phase end times T1..T7 [s].
    pub phase_ends: [f64; 7],
    /// base_footprint in the trunk frame at the start.
    pub base_footprint: Isometry3<f64>,
    /// Ball centre in the support-sole frame (z as transformed; the engine ignores it).
    pub ball: Point3<f64>,
    /// Kick direction yaw in the support frame [rad].
    pub kick_yaw: f64,
    /// Windup point (support frame).
    pub windup: Point3<f64>,
    /// Flying sole start pose (support frame).
    pub flying_start: Isometry3<f64>,
    /// Measured trunk start pose (support frame).
    pub trunk_start: Isometry3<f64>,
    flying: PoseSpline,
    trunk: PoseSpline,
}

impl KickPlan {
    /// Total duration T7 [s].
    pub fn duration(&self) -> f64 {
        self.phase_ends[6]
    }

    /// Kick time t_k: the middle of the KICK phase.
    pub fn t_kick(&self) -> f64 {
        0.5 * (self.phase_ends[2] + self.phase_ends[3])
    }

    /// The phase at time `t` (times past the end report the last phase).
    pub fn phase_at(&self, t: f64) -> Phase {
        let i = self.phase_ends.iter().position(|&end| t < end).unwrap_or(6);
        Phase::ALL[i]
    }

    /// Flying sole pose in the support frame at `t`.
    pub fn flying_foot(&self, t: f64) -> Isometry3<f64> {
        self.flying.pose(t)
    }

    /// Flying sole linear velocity in the support frame at `t`.
    pub fn flying_velocity(&self, t: f64) -> Vector3<f64> {
        self.flying.velocity(t)
    }

    /// Trunk (base_link) pose in the support frame at `t`.
    pub fn trunk(&self, t: f64) -> Isometry3<f64> {
        self.trunk.pose(t)
    }
}

/// The engine's foot choice: outside the corridor by the ball's side, inside by the angle rule.
pub fn choose_kicking_foot(ball: [f64; 2], direction: f64, corridor: f64) -> Side {
    if ball[1] > corridor / 2.0 {
        Side::Left
    } else if ball[1] < -corridor / 2.0 {
        Side::Right
    } else {
        let a1 = ball[1].atan2(ball[0]);
        if direction - a1 < 0.0 {
            Side::Left
        } else {
            Side::Right
        }
    }
}

/// Yaw the kicking foot turns to: straight for |psi| <= 45 deg, a side kick (90 deg turn) beyond.
pub fn kick_foot_yaw(psi: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    if psi > FRAC_PI_4 {
        psi - FRAC_PI_2
    } else if psi < -FRAC_PI_4 {
        psi + FRAC_PI_2
    } else {
        psi
    }
}

fn keys(list: &[(f64, f64)]) -> Vec<Key> {
    list.iter().map(|&(t, v)| Key::rest(t, v)).collect()
}

/// Plan a kick from the start joint state `start` (12 leg joints, canonical order).
pub fn plan(
    model: &RobotModel,
    params: &KickParams,
    goal: &KickGoal,
    start: &[f64; N_LEG],
) -> Result<KickPlan> {
    params.validate().map_err(|message| Error::Params {
        path: "<in memory>".into(),
        message,
    })?;
    goal.validate()?;
    if start.iter().any(|v| !v.is_finite()) {
        return Err(Error::Goal(
            "start joint state contains non-finite values".into(),
        ));
    }
    let q = model.with_legs(start);
    let trunk_to_l = model.fk("l_sole", &q)?;
    let trunk_to_r = model.fk("r_sole", &q)?;
    // base_footprint: the left sole's x, z and rotation, with y midway between the soles.
    let bf_t = Vector3::new(
        trunk_to_l.translation.x,
        0.5 * (trunk_to_l.translation.y + trunk_to_r.translation.y),
        trunk_to_l.translation.z,
    );
    let trunk_to_bf = Isometry3::from_parts(Translation3::from(bf_t), trunk_to_l.rotation);

    let side = choose_kicking_foot(goal.ball, goal.direction, params.choose_foot_corridor_width);
    let s = side.sign();
    let (trunk_to_sup, trunk_to_fly) = match side {
        Side::Left => (trunk_to_r, trunk_to_l),
        Side::Right => (trunk_to_l, trunk_to_r),
    };
    let bf_to_sup = trunk_to_bf.inverse() * trunk_to_sup;
    let sup_from_bf = bf_to_sup.inverse();
    let ball = sup_from_bf * Point3::new(goal.ball[0], goal.ball[1], 0.0);
    let dir = sup_from_bf.rotation * UnitQuaternion::from_euler_angles(0.0, 0.0, goal.direction);
    let psi = rpy(&dir).z;
    let windup = Point3::new(
        ball.x - params.kick_windup_distance * psi.cos(),
        ball.y - params.kick_windup_distance * psi.sin(),
        params.foot_rise,
    );
    let foot_yaw = kick_foot_yaw(psi);

    let flying_start = trunk_to_sup.inverse() * trunk_to_fly;
    let trunk_start = trunk_to_sup.inverse();
    let f0 = flying_start.translation.vector;
    let fr = rpy(&flying_start.rotation);

    let d = params.phase_durations();
    let mut ends = [0.0; 7];
    let mut acc = 0.0;
    for (i, di) in d.iter().enumerate() {
        acc += di;
        ends[i] = acc;
    }
    let [t1, t2, t3, t4, t5, t6, t7] = ends;
    let fd = s * params.foot_distance;
    let rise = params.foot_rise;

    let mut fx = keys(&[
        (0.0, f0.x),
        (t1, 0.0),
        (t2, 0.0),
        (t3, windup.x),
        (t5, 0.0),
        (t6, 0.0),
        (t7, 0.0),
    ]);
    let mut fy = keys(&[
        (0.0, f0.y),
        (t1, f0.y),
        (t2, fd),
        (t3, windup.y),
        (t5, fd),
        (t6, fd),
        (t7, f0.y),
    ]);
    // The kick velocity is imposed at the ball keyframe.
    fx.push(Key {
        t: t4,
        pos: ball.x,
        vel: goal.speed * psi.cos(),
        acc: 0.0,
    });
    fy.push(Key {
        t: t4,
        pos: ball.y,
        vel: goal.speed * psi.sin(),
        acc: 0.0,
    });
    let fz = keys(&[
        (0.0, f0.z),
        (t1, 0.0),
        (t2, rise),
        (t3, rise),
        (t4, rise),
        (t5, rise),
        (t6, 0.4 * rise),
        (t7, 0.0),
    ]);
    // Roll and pitch are held at their start values (engine behaviour, kept: see deviations.md).
    let froll = keys(&[(0.0, fr.x), (t3, fr.x), (t7, fr.x)]);
    let fpitch = keys(&[(0.0, fr.y), (t3, fr.y), (t7, fr.y)]);
    let fyaw = keys(&[
        (0.0, fr.z),
        (t2, fr.z),
        (t3, foot_yaw),
        (t4, foot_yaw),
        (t5, fr.z),
        (t7, fr.z),
    ]);
    let flying = PoseSpline::new([fx, fy, fz, froll, fpitch, fyaw]);

    // Trunk start/end: the measured pose (default) or the 2021 engine's assumption.
    let (tx0, ty0, tr0) = if params.quirks.thesis_trunk_start {
        (0.0, s * params.foot_distance / 2.0, fr)
    } else {
        (
            trunk_start.translation.x,
            trunk_start.translation.y,
            rpy(&trunk_start.rotation),
        )
    };
    let tz0 = trunk_start.translation.z;
    let (sx, sy) = (params.stabilizing_point_x, -s * params.stabilizing_point_y);
    let tx = keys(&[
        (0.0, tx0),
        (t1, sx),
        (t2, sx),
        (t3, sx),
        (t4, sx),
        (t5, sx),
        (t6, sx),
        (t7, tx0),
    ]);
    let ty = keys(&[
        (0.0, ty0),
        (t1, sy),
        (t2, sy),
        (t3, sy),
        (t4, sy),
        (t5, sy),
        (t6, sy),
        (t7, ty0),
    ]);
    let tz = keys(&[
        (0.0, tz0),
        (t1, params.trunk_height),
        (t6, params.trunk_height),
        (t7, tz0),
    ]);
    let (roll, pitch, yaw) = (
        s * params.trunk_roll,
        params.trunk_pitch,
        s * params.trunk_yaw,
    );
    let troll = keys(&[(0.0, tr0.x), (t2, roll), (t6, roll), (t7, tr0.x)]);
    let tpitch = keys(&[(0.0, tr0.y), (t2, pitch), (t6, pitch), (t7, tr0.y)]);
    let tyaw = keys(&[(0.0, tr0.z), (t2, yaw), (t6, yaw), (t7, tr0.z)]);
    let trunk = PoseSpline::new([tx, ty, tz, troll, tpitch, tyaw]);

    Ok(KickPlan {
        side,
        phase_ends: ends,
        base_footprint: trunk_to_bf,
        ball,
        kick_yaw: psi,
        windup,
        flying_start,
        trunk_start,
        flying,
        trunk,
    })
}
