//! Six-DOF leg inverse kinematics: a closed-form seed on the idealised Wolfgang leg, refined by
//! Newton steps on the exact URDF chain.
//!
//! The closed form treats the leg as hip yaw -> hip roll -> a planar three-pitch chain (hip, knee,
//! ankle) -> ankle roll, with the segment lengths and zero-pose angles measured from the model at
//! q = 0. It ignores the millimetre offsets of the real leg (the 1.5 mm left hip-ankle offset, the
//! thigh tilt), so it is only a seed; a few damped Newton iterations on the exact forward kinematics
//! bring the residual below 1e-10 m / 1e-10 rad for reachable poses. An unreachable goal or a
//! solution outside the joint limits is a typed error, never a silent approximation.

use crate::geometry::rotation_error;
use crate::joints::{leg_joints, Side};
use crate::model::LegChain;
use nalgebra::{Isometry3, Matrix6, Point3, UnitQuaternion, Vector3, Vector6};

/// Why a leg pose has no IK solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The goal contains NaN or infinite values.
    #[error("{side} leg goal is not finite")]
    NonFinite {
        /// Which leg.
        side: &'static str,
    },
    /// Newton did not converge: the pose is out of the leg's reach.
    #[error(
        "{side} sole pose out of reach (residual {position_error:.2e} m, {rotation_error:.2e} rad)"
    )]
    Unreachable {
        /// Which leg.
        side: &'static str,
        /// Remaining position error [m].
        position_error: f64,
        /// Remaining orientation error [rad].
        rotation_error: f64,
    },
    /// The exact solution violates a joint limit.
    #[error("{joint} = {value:.4} rad is outside its limits [{lower:.4}, {upper:.4}]")]
    JointLimit {
        /// The joint.
        joint: &'static str,
        /// The solved angle.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
}

/// Convergence tolerance of the Newton refinement (position [m] and rotation [rad]).
pub const TOLERANCE: f64 = 1e-10;
/// Residuals above this after refinement mean "unreachable".
pub const ACCEPT: f64 = 1e-7;
const MAX_ITERATIONS: usize = 30;
const MAX_STEP: f64 = 0.4;

/// Geometry of the idealised leg, measured from the model at q = 0.
#[derive(Debug, Clone)]
struct Seed {
    /// Hip point (hip yaw / hip roll axes meet) in base_link.
    hip: Point3<f64>,
    /// Ankle point (ankle pitch / roll axes meet) in the sole frame.
    ankle_in_sole: Point3<f64>,
    thigh: f64,
    shank: f64,
    /// Sagittal angles at q = 0 of thigh, shank and foot (about +y; 0 = pointing down).
    theta0: [f64; 3],
    /// Sign of each hinge axis along its canonical base axis (-z yaw is -1, etc.).
    sign: [f64; 6],
    /// Offset from the hip point to the hip-pitch axis, in the hip frame.
    pitch_offset: Vector3<f64>,
}

/// Closest point between two lines (point + direction): the midpoint of the common normal.
fn axes_meet(p1: Point3<f64>, d1: Vector3<f64>, p2: Point3<f64>, d2: Vector3<f64>) -> Point3<f64> {
    let w = p1 - p2;
    let (a, b, c, d, e) = (
        d1.dot(&d1),
        d1.dot(&d2),
        d2.dot(&d2),
        d1.dot(&w),
        d2.dot(&w),
    );
    let den = a * c - b * b;
    debug_assert!(den.abs() > 1e-12, "axes_meet needs non-parallel axes");
    let (s, t) = ((b * e - c * d) / den, (a * e - b * d) / den);
    Point3::from(((p1 + d1 * s).coords + (p2 + d2 * t).coords) / 2.0)
}

/// Sagittal angle of a direction: rotation about +y that takes "down" onto it.
fn sagittal(v: &Vector3<f64>) -> f64 {
    f64::atan2(-v.x, -v.z)
}

impl Seed {
    fn measure(chain: &LegChain) -> Seed {
        // Hinge frames at q = 0 in base_link.
        let mut t = chain.base;
        let mut pts = [Point3::origin(); 6];
        let mut axes = [Vector3::zeros(); 6];
        for (k, (origin, axis)) in chain.joints.iter().enumerate() {
            t *= origin;
            pts[k] = Point3::from(t.translation.vector);
            axes[k] = t.rotation * axis.into_inner();
        }
        let sole = t * chain.tip;
        let hip = axes_meet(pts[0], axes[0], pts[1], axes[1]);
        let ankle = axes_meet(pts[4], axes[4], pts[5], axes[5]);
        let pitch_point = axes_meet(hip, axes[1], pts[2], axes[2]);
        // Hip-pitch and knee axes are parallel: any point of the knee axis, projected into the
        // sagittal plane of the hip-pitch point, is the knee.
        let knee = Point3::new(pts[3].x, pitch_point.y, pts[3].z);
        let ankle_s = Point3::new(ankle.x, pitch_point.y, ankle.z);
        let canonical = [
            Vector3::z(),
            Vector3::x(),
            Vector3::y(),
            Vector3::y(),
            Vector3::y(),
            Vector3::x(),
        ];
        let sign = std::array::from_fn(|k| axes[k].dot(&canonical[k]).signum());
        let foot_pitch = crate::geometry::rpy(&sole.rotation).y;
        Seed {
            hip,
            ankle_in_sole: sole.inverse() * ankle,
            thigh: (knee - pitch_point).norm(),
            shank: (ankle_s - knee).norm(),
            theta0: [
                sagittal(&(knee - pitch_point)),
                sagittal(&(ankle_s - knee)),
                foot_pitch,
            ],
            sign,
            pitch_offset: pitch_point - hip,
        }
    }

    fn solve(&self, goal: &Isometry3<f64>) -> [f64; 6] {
        let rpy = crate::geometry::rpy(&goal.rotation);
        let yaw = rpy.z;
        let ankle = goal * self.ankle_in_sole;
        let yaw_rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        let d = yaw_rot.inverse() * (ankle - self.hip);
        let roll = f64::atan2(d.y, -d.z);
        let hip_frame = yaw_rot * UnitQuaternion::from_euler_angles(roll, 0.0, 0.0);
        // Leg vector from the hip-pitch axis to the ankle, in the rolled hip frame.
        let v = hip_frame.inverse() * (ankle - self.hip) - self.pitch_offset;
        let (l1, l2) = (self.thigh, self.shank);
        let len = v.norm().clamp(1e-6, l1 + l2 - 1e-9);
        let knee_inner = ((l1 * l1 + l2 * l2 - len * len) / (2.0 * l1 * l2))
            .clamp(-1.0, 1.0)
            .acos();
        let at_hip = ((l1 * l1 + len * len - l2 * l2) / (2.0 * l1 * len))
            .clamp(-1.0, 1.0)
            .acos();
        let theta_thigh = sagittal(&v) - at_hip;
        let theta_shank = theta_thigh + (std::f64::consts::PI - knee_inner);
        let foot_in_hip = hip_frame.inverse() * goal.rotation;
        let theta_foot = crate::geometry::rpy(&foot_in_hip).y;
        let foot_roll = crate::geometry::rpy(&foot_in_hip).x;
        let [t0, s0, f0] = self.theta0;
        let s = &self.sign;
        [
            yaw / s[0],
            roll / s[1],
            (theta_thigh - t0) / s[2],
            ((theta_shank - theta_thigh) - (s0 - t0)) / s[3],
            ((theta_foot - theta_shank) - (f0 - s0)) / s[4],
            foot_roll / s[5],
        ]
    }
}

/// IK solver of one leg.
#[derive(Debug, Clone)]
pub struct LegIk {
    chain: LegChain,
    seed: Seed,
    names: &'static [&'static str],
}

/// A solution with its residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint angles, hip to ankle.
    pub q: [f64; 6],
    /// Remaining position error [m].
    pub position_error: f64,
    /// Remaining orientation error [rad].
    pub rotation_error: f64,
    /// Newton iterations used.
    pub iterations: usize,
}

fn wrap(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    a - two_pi * ((a + std::f64::consts::PI) / two_pi).floor()
}

impl LegIk {
    /// Build the solver for one leg of a model.
    pub fn new(chain: LegChain) -> LegIk {
        let seed = Seed::measure(&chain);
        let names = leg_joints(chain.side);
        LegIk { chain, seed, names }
    }

    /// The leg.
    pub fn side(&self) -> Side {
        self.chain.side
    }

    /// The chain it solves on.
    pub fn chain(&self) -> &LegChain {
        &self.chain
    }

    /// Solve for the sole pose `goal` (in base_link). `seed` (e.g. the previous solution along a
    /// trajectory) is tried first; the closed form is used when there is none or it fails.
    pub fn solve(
        &self,
        goal: &Isometry3<f64>,
        seed: Option<&[f64; 6]>,
    ) -> Result<IkSolution, IkError> {
        let side = self.chain.side.name();
        let finite = goal
            .translation
            .vector
            .iter()
            .chain(goal.rotation.coords.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(IkError::NonFinite { side });
        }
        let mut best = None::<IkSolution>;
        let mut limit_error = None;
        let starts = seed
            .copied()
            .into_iter()
            .chain(std::iter::once(self.seed.solve(goal)));
        for start in starts {
            let sol = self.refine(goal, start);
            if sol.position_error < ACCEPT && sol.rotation_error < ACCEPT {
                match self.check_limits(sol) {
                    Ok(sol) => return Ok(sol),
                    // Another start may reach the other branch; report the limit if none does.
                    Err(e) => limit_error = Some(e),
                }
            } else if best.is_none_or(|b| {
                sol.position_error + sol.rotation_error < b.position_error + b.rotation_error
            }) {
                best = Some(sol);
            }
        }
        if let Some(e) = limit_error {
            return Err(e);
        }
        let b = best.expect("at least one start");
        Err(IkError::Unreachable {
            side,
            position_error: b.position_error,
            rotation_error: b.rotation_error,
        })
    }

    fn check_limits(&self, sol: IkSolution) -> Result<IkSolution, IkError> {
        for k in 0..6 {
            let (lo, hi) = self.chain.limits[k];
            let v = sol.q[k];
            if v < lo - 1e-9 || v > hi + 1e-9 {
                return Err(IkError::JointLimit {
                    joint: self.names[k],
                    value: v,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        Ok(sol)
    }

    /// Damped Newton iterations on the exact chain.
    fn refine(&self, goal: &Isometry3<f64>, start: [f64; 6]) -> IkSolution {
        let mut q = start;
        for it in 0..MAX_ITERATIONS {
            let (pose, jac) = self.chain.fk_jacobian(&q);
            let ep = goal.translation.vector - pose.translation.vector;
            let er = rotation_error(&pose.rotation, &goal.rotation);
            let err = (ep.norm(), er.norm());
            if err.0 < TOLERANCE && err.1 < TOLERANCE {
                return IkSolution {
                    q,
                    position_error: err.0,
                    rotation_error: err.1,
                    iterations: it,
                };
            }
            let e = Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z);
            let dq = match jac.lu().solve(&e) {
                Some(dq) if dq.iter().all(|v| v.is_finite()) => dq,
                _ => {
                    // Singular: damped least squares.
                    let jt = jac.transpose();
                    let a: Matrix6<f64> = jt * jac + Matrix6::identity() * 1e-4;
                    match a.cholesky() {
                        Some(c) => c.solve(&(jt * e)),
                        None => break,
                    }
                }
            };
            let scale = (MAX_STEP / dq.amax()).min(1.0);
            for k in 0..6 {
                q[k] = wrap(q[k] + scale * dq[k]);
            }
        }
        let pose = self.chain.fk(&q);
        let ep = (goal.translation.vector - pose.translation.vector).norm();
        let er = rotation_error(&pose.rotation, &goal.rotation).norm();
        IkSolution {
            q,
            position_error: ep,
            rotation_error: er,
            iterations: MAX_ITERATIONS,
        }
    }
}

/// The standing pose with both soles flat, `half_width` to each side of base_link, `forward` in front
/// of it and `height` below it (12 leg joints, canonical order).
///
/// The project's walkready is `stance(model, 0.05, 0.10, 0.40)`: the stance the thesis's walkready
/// joint values were solved for, re-solved on the project's model (whose right ankle is fixed, so the
/// thesis's joint values would leave the right sole rolled by 1.3 degrees).
pub fn stance(
    model: &crate::model::RobotModel,
    forward: f64,
    half_width: f64,
    height: f64,
) -> crate::Result<[f64; crate::joints::N_LEG]> {
    let mut q = [0.0; crate::joints::N_LEG];
    for side in [Side::Left, Side::Right] {
        let ik = LegIk::new(model.leg_chain(side)?);
        let goal = Isometry3::translation(forward, side.sign() * half_width, -height);
        let off = side.offset();
        let seed: [f64; 6] = std::array::from_fn(|k| crate::joints::WALKREADY[off + k]);
        let sol = ik.solve(&goal, Some(&seed))?;
        q[off..off + 6].copy_from_slice(&sol.q);
    }
    Ok(q)
}
