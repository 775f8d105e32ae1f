//! Decoding a policy's action into the 12 leg-joint position targets, for both action types of the
//! policy file (docs/contracts.md, `action`):
//!
//! * `"joint"`: target = `low + (a + 1) / 2 * (high - low)`, `a` clamped to [-1, 1]; stateless.
//! * `"cartesian"`: `a` = [left xyz, left rpy, right xyz, right rpy]; coordinate `i` =
//!   `centre[i] + half_range[i] * a[i]` (a clamped) is each sole's pose in base_link, rotations
//!   R = Rz(yaw) Ry(pitch) Rx(roll). `kick_engine`'s leg IK solves both legs (closed-form seed, no
//!   previous-solution seed: the training env's JAX IK starts from the same closed form, so both land
//!   on the same branch). When either leg fails (out of reach, joint limit) both legs keep their
//!   previous targets, as in training (the thesis rule); so the decoder is stateful.
//!
//! * `"residual"`: target = `clamp(q_ref(t) + scale * a, low, high)`, `a` clamped to [-1, 1], where
//!   `q_ref(t)` is the reference joint table the file carries (`action.residual.time`, `joint_pos`),
//!   interpolated linearly and held at its ends, at the kick time `t` of the next control instant (the
//!   end of the control step the action is for); so decoding needs the kick time
//!   ([`ActionDecoder::decode_at`]).
//!
//! [`ActionDecoder`] handles all three and allocates nothing per call.

use kick_engine::ik::{IkError, LegIk};
use kick_engine::joints::{Side, LEG_JOINTS};
use kick_engine::model::RobotModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::error::PolicyError;
use crate::metadata::{ActionSpec, NUM_LEG_JOINTS};

/// Pose coordinates of a Cartesian action, in action order.
pub const CARTESIAN_COORDINATES: [&str; NUM_LEG_JOINTS] = [
    "left_x",
    "left_y",
    "left_z",
    "left_roll",
    "left_pitch",
    "left_yaw",
    "right_x",
    "right_y",
    "right_z",
    "right_roll",
    "right_pitch",
    "right_yaw",
];
/// The Euler convention of Cartesian rotations (transforms3d's name): static axes x, y, z, i.e.
/// R = Rz(yaw) Ry(pitch) Rx(roll), nalgebra's `from_euler_angles(roll, pitch, yaw)`.
pub const CARTESIAN_EULER: &str = "sxyz";
/// The IK-failure rule of a Cartesian action: unless both legs solve, both keep their previous targets.
pub const KEEP_PREVIOUS: &str = "keep_previous";
/// The frame of the Cartesian sole poses.
pub const CARTESIAN_FRAME: &str = "base_link";
/// The frames the Cartesian poses place (left, right).
pub const SOLE_FRAMES: [&str; 2] = ["l_sole", "r_sole"];
/// Bound on |centre| + |half_range| of a position coordinate [m]: a leg reaches about 0.45 m.
pub const MAX_POSITION: f64 = 1.0;
/// Bound on |centre| + |half_range| of an angle coordinate [rad]: at +-90 deg pitch the Euler angles
/// of a rotation are no longer unique.
pub const MAX_ANGLE: f64 = std::f64::consts::FRAC_PI_2;

/// `metadata.action.cartesian`: the mapping of a Cartesian action onto sole poses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CartesianSpec {
    /// Frame of the poses; always [`CARTESIAN_FRAME`].
    pub frame: String,
    /// The frames placed, left then right; always [`SOLE_FRAMES`].
    pub sole_frames: Vec<String>,
    /// Coordinate names in action order; always [`CARTESIAN_COORDINATES`].
    pub coordinates: Vec<String>,
    /// Coordinate at action 0 (12 values: m for positions, rad for angles).
    pub centre: Vec<f64>,
    /// Coordinate change per unit action (12 values, signed: the thesis's z is inverted, so a
    /// negative z entry makes a = +1 the lowest sole).
    pub half_range: Vec<f64>,
    /// Euler convention; always [`CARTESIAN_EULER`].
    pub euler: String,
    /// IK-failure rule; always [`KEEP_PREVIOUS`].
    pub on_ik_failure: String,
    /// Residual [m, rad] under which the training IK (float32) accepted a solution (informative; the
    /// Rust IK accepts below `kick_engine::ik::ACCEPT`).
    pub ik_accept: f64,
    /// sha256 of the URDF the policy was trained with ("" = unchecked).
    pub urdf_digest: String,
}

/// The reference-clock rule of a residual action: the table is read at the next control instant.
pub const RESIDUAL_CLOCK: &str = "next_control_instant";
/// The interpolation of the residual reference table: linear, clamped to the first and last sample.
pub const RESIDUAL_INTERPOLATION: &str = "linear_clamped";

/// `metadata.action.residual`: the reference the residual action adds to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResidualSpec {
    /// Joint offset per unit action [rad], one per joint (joint order).
    pub scale: Vec<f64>,
    /// Which kick time the table is read at; always [`RESIDUAL_CLOCK`].
    pub clock: String,
    /// How the table is read between samples; always [`RESIDUAL_INTERPOLATION`].
    pub interpolation: String,
    /// Sample times of the reference [s of kick time], increasing.
    pub time: Vec<f64>,
    /// Reference joint positions [rad] per sample, in joint order.
    pub joint_pos: Vec<[f64; NUM_LEG_JOINTS]>,
}

/// What is wrong with an action spec, or with using it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    /// `action.type` is not `"joint"`, `"cartesian"` or `"residual"`.
    #[error("unknown action.type {0:?} (known: \"joint\", \"cartesian\", \"residual\")")]
    UnknownType(String),
    /// A Cartesian action without its `action.cartesian` entry.
    #[error("action.type \"cartesian\" needs the `action.cartesian` entry")]
    MissingCartesian,
    /// A residual action without its `action.residual` entry.
    #[error("action.type \"residual\" needs the `action.residual` entry")]
    MissingResidual,
    /// The residual reference table or scale is not usable.
    #[error("action.residual: {0}")]
    BadResidual(String),
    /// A residual action was decoded without the kick time it is for.
    #[error("a residual action adds to the reference at the next control instant: decode it with ActionDecoder::decode_at(action, kick_time)")]
    NeedsKickTime,
    /// A list of the wrong length.
    #[error("action.{field} has {got} values, expected {expected}")]
    WrongSize {
        /// The field.
        field: &'static str,
        /// The length required.
        expected: usize,
        /// The length found.
        got: usize,
    },
    /// A field that must hold one fixed value holds another.
    #[error("action.cartesian.{field} is {got}, expected {expected}")]
    Unsupported {
        /// The field.
        field: &'static str,
        /// What this crate implements.
        expected: String,
        /// What the spec says.
        got: String,
    },
    /// A coordinate's range is not usable.
    #[error("action.cartesian coordinate {coordinate}: {reason}")]
    BadBound {
        /// The coordinate name, e.g. `left_z`.
        coordinate: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// A joint of `joint_order` is not one of the robot's leg joints.
    #[error("action.joint_order names {0:?}, which is not a leg joint")]
    UnknownJoint(String),
    /// The policy names another robot model than the one given to the decoder.
    #[error(
        "the policy was trained on another robot model (URDF sha256 {policy}, this model {model})"
    )]
    ModelMismatch {
        /// The digest in the policy.
        policy: String,
        /// The digest of the model given.
        model: String,
    },
    /// The robot model lacks a leg chain.
    #[error("robot model: {0}")]
    Model(String),
    /// [`crate::Policy::joint_targets`] was asked to decode a Cartesian action, which needs state.
    #[error("a cartesian action needs the previous targets (IK-failure rule): decode it with ActionDecoder")]
    NeedsDecoder,
}

/// The two action types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionKind {
    /// Joint targets mapped onto the limits.
    Joint,
    /// Sole poses solved by the leg IK.
    Cartesian,
    /// Offsets from the reference joint positions.
    Residual,
}

/// Checks the residual part of a spec; used when a policy file is loaded.
pub fn check_residual(spec: &ActionSpec) -> Result<&ResidualSpec, ActionError> {
    let r = spec.residual.as_ref().ok_or(ActionError::MissingResidual)?;
    let bad = |m: String| ActionError::BadResidual(m);
    if r.clock != RESIDUAL_CLOCK {
        return Err(bad(format!(
            "clock {:?}, this crate implements {RESIDUAL_CLOCK:?}",
            r.clock
        )));
    }
    if r.interpolation != RESIDUAL_INTERPOLATION {
        return Err(bad(format!(
            "interpolation {:?}, this crate implements {RESIDUAL_INTERPOLATION:?}",
            r.interpolation
        )));
    }
    if r.scale.len() != NUM_LEG_JOINTS || r.scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(bad(format!(
            "scale must be {NUM_LEG_JOINTS} positive finite numbers, got {:?}",
            r.scale
        )));
    }
    if r.time.len() < 2 || r.joint_pos.len() != r.time.len() {
        return Err(bad(format!(
            "{} sample times for {} joint rows (need the same number, at least 2)",
            r.time.len(),
            r.joint_pos.len()
        )));
    }
    if r.time.windows(2).any(|w| !(w[1] > w[0])) || r.time.iter().any(|t| !t.is_finite()) {
        return Err(bad("sample times must be finite and increasing".into()));
    }
    if r.joint_pos.iter().flatten().any(|q| !q.is_finite()) {
        return Err(bad("joint_pos holds a non-finite value".into()));
    }
    Ok(r)
}

/// Checks the Cartesian part of a spec (no model needed); used when a policy file is loaded.
pub fn check_cartesian(spec: &ActionSpec) -> Result<&CartesianSpec, ActionError> {
    let c = spec
        .cartesian
        .as_ref()
        .ok_or(ActionError::MissingCartesian)?;
    let unsupported = |field, expected: &str, got: String| ActionError::Unsupported {
        field,
        expected: expected.to_string(),
        got,
    };
    if c.frame != CARTESIAN_FRAME {
        return Err(unsupported(
            "frame",
            CARTESIAN_FRAME,
            format!("{:?}", c.frame),
        ));
    }
    if c.sole_frames.iter().map(String::as_str).ne(SOLE_FRAMES) {
        return Err(unsupported(
            "sole_frames",
            &format!("{SOLE_FRAMES:?}"),
            format!("{:?}", c.sole_frames),
        ));
    }
    if c.coordinates
        .iter()
        .map(String::as_str)
        .ne(CARTESIAN_COORDINATES)
    {
        return Err(unsupported(
            "coordinates",
            &format!("{CARTESIAN_COORDINATES:?}"),
            format!("{:?}", c.coordinates),
        ));
    }
    if c.euler != CARTESIAN_EULER {
        return Err(unsupported(
            "euler",
            CARTESIAN_EULER,
            format!("{:?}", c.euler),
        ));
    }
    if c.on_ik_failure != KEEP_PREVIOUS {
        return Err(unsupported(
            "on_ik_failure",
            KEEP_PREVIOUS,
            format!("{:?}", c.on_ik_failure),
        ));
    }
    for (field, v) in [
        ("cartesian.centre", &c.centre),
        ("cartesian.half_range", &c.half_range),
    ] {
        if v.len() != NUM_LEG_JOINTS {
            return Err(ActionError::WrongSize {
                field,
                expected: NUM_LEG_JOINTS,
                got: v.len(),
            });
        }
    }
    if spec.size != NUM_LEG_JOINTS {
        return Err(ActionError::WrongSize {
            field: "size",
            expected: NUM_LEG_JOINTS,
            got: spec.size,
        });
    }
    for (i, coordinate) in CARTESIAN_COORDINATES.iter().copied().enumerate() {
        let (centre, half) = (c.centre[i], c.half_range[i]);
        let bad = |reason: String| ActionError::BadBound { coordinate, reason };
        if !centre.is_finite() || !half.is_finite() {
            return Err(bad(format!(
                "centre {centre} and half_range {half} must be finite"
            )));
        }
        if half == 0.0 {
            return Err(bad("half_range is 0 (the coordinate cannot move)".into()));
        }
        let (limit, unit) = if i % 6 < 3 {
            (MAX_POSITION, "m")
        } else {
            (MAX_ANGLE, "rad")
        };
        // An angle range reaching +-90 deg pitch makes the Euler angles ambiguous.
        if centre.abs() + half.abs() >= limit {
            return Err(bad(format!(
                "|centre| + |half_range| = {} {unit} must stay below {limit} {unit}",
                centre.abs() + half.abs()
            )));
        }
    }
    if !(c.ik_accept.is_finite() && c.ik_accept > 0.0) {
        return Err(ActionError::BadBound {
            coordinate: "ik_accept",
            reason: format!("{} must be finite and > 0", c.ik_accept),
        });
    }
    Ok(c)
}

/// The 12 values of one action, or [`PolicyError::ActionSizeMismatch`].
pub(crate) fn as_action(action: &[f32]) -> Result<&[f32; NUM_LEG_JOINTS], PolicyError> {
    action
        .try_into()
        .map_err(|_| PolicyError::ActionSizeMismatch {
            expected: NUM_LEG_JOINTS,
            got: action.len(),
        })
}

/// The outcome of one decoded action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded {
    /// The joint targets to command [rad], in the policy's `joint_order`.
    pub targets: [f64; NUM_LEG_JOINTS],
    /// False when the IK of a Cartesian action failed and the previous targets were kept.
    pub applied: bool,
}

#[derive(Debug, Clone)]
struct Cartesian {
    centre: [f64; NUM_LEG_JOINTS],
    half_range: [f64; NUM_LEG_JOINTS],
    legs: [LegIk; 2],
    /// Index into the canonical order (kick_engine::joints::LEG_JOINTS) of each action-order joint.
    canonical: [usize; NUM_LEG_JOINTS],
}

impl Cartesian {
    fn goals(&self, action: &[f32; NUM_LEG_JOINTS]) -> [Isometry3<f64>; 2] {
        let v: [f64; NUM_LEG_JOINTS] = std::array::from_fn(|i| {
            self.centre[i] + self.half_range[i] * f64::from(action[i]).clamp(-1.0, 1.0)
        });
        std::array::from_fn(|leg| {
            let o = 6 * leg;
            Isometry3::from_parts(
                Translation3::new(v[o], v[o + 1], v[o + 2]),
                UnitQuaternion::from_euler_angles(v[o + 3], v[o + 4], v[o + 5]),
            )
        })
    }
}

#[derive(Debug, Clone)]
struct Residual {
    low: [f64; NUM_LEG_JOINTS],
    high: [f64; NUM_LEG_JOINTS],
    scale: [f64; NUM_LEG_JOINTS],
    time: Vec<f64>,
    joint_pos: Vec<[f64; NUM_LEG_JOINTS]>,
}

impl Residual {
    /// The reference joint positions at kick time `t` (linear, held at the ends; as the env reads it).
    fn reference(&self, t: f64) -> [f64; NUM_LEG_JOINTS] {
        let last = self.time.len() - 1;
        let t = t.clamp(self.time[0], self.time[last]);
        // The segment [i, i + 1] holding t (the last one at the very end).
        let i = self
            .time
            .partition_point(|&s| s <= t)
            .saturating_sub(1)
            .min(last - 1);
        let w = ((t - self.time[i]) / (self.time[i + 1] - self.time[i])).clamp(0.0, 1.0);
        let (a, b) = (&self.joint_pos[i], &self.joint_pos[i + 1]);
        std::array::from_fn(|j| a[j] * (1.0 - w) + b[j] * w)
    }
}

#[derive(Debug, Clone)]
enum Mode {
    Joint {
        low: [f64; NUM_LEG_JOINTS],
        high: [f64; NUM_LEG_JOINTS],
    },
    Cartesian(Box<Cartesian>),
    Residual(Box<Residual>),
}

/// Turns actions into joint targets, for either action type of a policy file; keeps the previous
/// targets for the Cartesian IK-failure rule. Build one per robot and call [`ActionDecoder::decode`]
/// once per control step (no allocation).
#[derive(Debug, Clone)]
pub struct ActionDecoder {
    mode: Mode,
    previous: [f64; NUM_LEG_JOINTS],
    last_ik_error: Option<IkError>,
}

fn array12(field: &'static str, v: &[f64]) -> Result<[f64; NUM_LEG_JOINTS], ActionError> {
    v.try_into().map_err(|_| ActionError::WrongSize {
        field,
        expected: NUM_LEG_JOINTS,
        got: v.len(),
    })
}

impl ActionDecoder {
    /// A decoder for `spec` (e.g. `policy.metadata().action`) on the project's robot model (the URDF
    /// `kick_engine` embeds). `initial` are the targets kept if the very first Cartesian action fails
    /// (the robot's current targets, e.g. the walkready pose), in the spec's joint order.
    pub fn new(spec: &ActionSpec, initial: [f64; NUM_LEG_JOINTS]) -> Result<Self, ActionError> {
        if spec.kind == "cartesian" {
            let model =
                RobotModel::load_default().map_err(|e| ActionError::Model(e.to_string()))?;
            Self::with_model(spec, &model, initial)
        } else {
            Self::joint_only(spec, initial)
        }
    }

    /// As [`ActionDecoder::new`] with an explicit robot model; its URDF digest must match the
    /// policy's (when the policy records one).
    pub fn with_model(
        spec: &ActionSpec,
        model: &RobotModel,
        initial: [f64; NUM_LEG_JOINTS],
    ) -> Result<Self, ActionError> {
        if spec.kind != "cartesian" {
            return Self::joint_only(spec, initial);
        }
        let c = check_cartesian(spec)?;
        if !c.urdf_digest.is_empty() && c.urdf_digest != model.digest() {
            return Err(ActionError::ModelMismatch {
                policy: c.urdf_digest.clone(),
                model: model.digest().to_string(),
            });
        }
        if spec.joint_order.len() != NUM_LEG_JOINTS {
            return Err(ActionError::WrongSize {
                field: "joint_order",
                expected: NUM_LEG_JOINTS,
                got: spec.joint_order.len(),
            });
        }
        let mut canonical = [0usize; NUM_LEG_JOINTS];
        for (k, name) in spec.joint_order.iter().enumerate() {
            canonical[k] = LEG_JOINTS
                .iter()
                .position(|j| j == name)
                .ok_or_else(|| ActionError::UnknownJoint(name.clone()))?;
            if canonical[..k].contains(&canonical[k]) {
                return Err(ActionError::UnknownJoint(format!("{name} (twice)")));
            }
        }
        let leg = |side| {
            model
                .leg_chain(side)
                .map(LegIk::new)
                .map_err(|e| ActionError::Model(e.to_string()))
        };
        Ok(ActionDecoder {
            mode: Mode::Cartesian(Box::new(Cartesian {
                centre: array12("cartesian.centre", &c.centre)?,
                half_range: array12("cartesian.half_range", &c.half_range)?,
                legs: [leg(Side::Left)?, leg(Side::Right)?],
                canonical,
            })),
            previous: initial,
            last_ik_error: None,
        })
    }

    fn joint_only(spec: &ActionSpec, initial: [f64; NUM_LEG_JOINTS]) -> Result<Self, ActionError> {
        if spec.kind == "residual" {
            let r = check_residual(spec)?;
            return Ok(ActionDecoder {
                mode: Mode::Residual(Box::new(Residual {
                    low: array12("low", &spec.low)?,
                    high: array12("high", &spec.high)?,
                    scale: array12("residual.scale", &r.scale)?,
                    time: r.time.clone(),
                    joint_pos: r.joint_pos.clone(),
                })),
                previous: initial,
                last_ik_error: None,
            });
        }
        if spec.kind != "joint" {
            return Err(ActionError::UnknownType(spec.kind.clone()));
        }
        Ok(ActionDecoder {
            mode: Mode::Joint {
                low: array12("low", &spec.low)?,
                high: array12("high", &spec.high)?,
            },
            previous: initial,
            last_ik_error: None,
        })
    }

    /// Which action type this decoder handles.
    pub fn kind(&self) -> ActionKind {
        match self.mode {
            Mode::Joint { .. } => ActionKind::Joint,
            Mode::Cartesian(_) => ActionKind::Cartesian,
            Mode::Residual(_) => ActionKind::Residual,
        }
    }

    /// The targets of the last decoded action (or the initial ones).
    pub fn previous(&self) -> &[f64; NUM_LEG_JOINTS] {
        &self.previous
    }

    /// Replaces the targets kept on IK failure, e.g. when a new kick starts from another pose.
    pub fn reset(&mut self, targets: [f64; NUM_LEG_JOINTS]) {
        self.previous = targets;
        self.last_ik_error = None;
    }

    /// Why the last Cartesian action was not applied (None after a success).
    pub fn last_ik_error(&self) -> Option<&IkError> {
        self.last_ik_error.as_ref()
    }

    /// The sole poses (left, right; in base_link) a Cartesian action commands; None for a joint
    /// decoder. `action` values outside [-1, 1] are clamped.
    pub fn sole_goals(&self, action: &[f32; NUM_LEG_JOINTS]) -> Option<[Isometry3<f64>; 2]> {
        match &self.mode {
            Mode::Cartesian(c) => Some(c.goals(action)),
            Mode::Joint { .. } | Mode::Residual(_) => None,
        }
    }

    /// The action that commands joint `targets` (spec joint order), clamped to [-1, 1]: the inverse
    /// of the joint mapping, or for a Cartesian action the forward kinematics of `targets` in
    /// action coordinates (e.g. the walkready pose as the policy's output bias); for a residual
    /// action the offset from the reference at its first sample (kick time 0) over the scale.
    pub fn encode(&self, targets: &[f64; NUM_LEG_JOINTS]) -> [f64; NUM_LEG_JOINTS] {
        match &self.mode {
            Mode::Joint { low, high } => std::array::from_fn(|i| {
                (2.0 * (targets[i] - low[i]) / (high[i] - low[i]) - 1.0).clamp(-1.0, 1.0)
            }),
            Mode::Residual(r) => {
                let q = r.reference(r.time[0]);
                std::array::from_fn(|i| ((targets[i] - q[i]) / r.scale[i]).clamp(-1.0, 1.0))
            }
            Mode::Cartesian(c) => {
                let mut canon = [0.0; NUM_LEG_JOINTS];
                for (k, &j) in c.canonical.iter().enumerate() {
                    canon[j] = targets[k];
                }
                let mut out = [0.0; NUM_LEG_JOINTS];
                for (leg, ik) in c.legs.iter().enumerate() {
                    let o = 6 * leg;
                    let q: [f64; 6] = std::array::from_fn(|k| canon[o + k]);
                    let pose = ik.chain().fk(&q);
                    let (r, p, y) = pose.rotation.euler_angles();
                    let t = pose.translation.vector;
                    for (k, v) in [t.x, t.y, t.z, r, p, y].into_iter().enumerate() {
                        out[o + k] = ((v - c.centre[o + k]) / c.half_range[o + k]).clamp(-1.0, 1.0);
                    }
                }
                out
            }
        }
    }

    /// The reference joint positions a residual action adds to at kick time `t` (None for the other
    /// action types).
    pub fn residual_reference(&self, t: f64) -> Option<[f64; NUM_LEG_JOINTS]> {
        match &self.mode {
            Mode::Residual(r) => Some(r.reference(t)),
            _ => None,
        }
    }

    /// Decodes one action for the control step that ends at kick time `t_next` [s] (the instant the
    /// targets are meant for: the residual action's reference is read there; joint and Cartesian
    /// actions ignore it). Otherwise as [`ActionDecoder::decode`].
    pub fn decode_at(&mut self, action: &[f32], t_next: f64) -> Result<Decoded, PolicyError> {
        if let Mode::Residual(r) = &self.mode {
            let a = as_action(action)?;
            let q = r.reference(t_next);
            self.previous = std::array::from_fn(|i| {
                (q[i] + r.scale[i] * f64::from(a[i]).clamp(-1.0, 1.0)).clamp(r.low[i], r.high[i])
            });
            return Ok(Decoded {
                targets: self.previous,
                applied: true,
            });
        }
        self.decode(action)
    }

    /// Decodes one action (12 values; outside [-1, 1] is clamped) into joint targets in the spec's
    /// joint order. For a Cartesian action whose IK fails for either leg, the previous targets are
    /// returned with `applied = false` ([`ActionDecoder::last_ik_error`] says why). A residual action
    /// needs the kick time: [`ActionDecoder::decode_at`] (here an error).
    pub fn decode(&mut self, action: &[f32]) -> Result<Decoded, PolicyError> {
        let action = as_action(action)?;
        let ActionDecoder {
            mode,
            previous,
            last_ik_error,
        } = self;
        match mode {
            Mode::Joint { low, high } => {
                *previous = joint_targets(low, high, action);
                Ok(Decoded {
                    targets: *previous,
                    applied: true,
                })
            }
            Mode::Residual(_) => Err(ActionError::NeedsKickTime.into()),
            Mode::Cartesian(c) => {
                let goals = c.goals(action);
                let mut canon = [0.0; NUM_LEG_JOINTS];
                for (leg, ik) in c.legs.iter().enumerate() {
                    // No previous-solution seed: the training IK starts from the closed form too.
                    match ik.solve(&goals[leg], None) {
                        Ok(sol) => canon[6 * leg..6 * leg + 6].copy_from_slice(&sol.q),
                        Err(e) => {
                            *last_ik_error = Some(e);
                            return Ok(Decoded {
                                targets: *previous,
                                applied: false,
                            });
                        }
                    }
                }
                for (k, &j) in c.canonical.iter().enumerate() {
                    previous[k] = canon[j];
                }
                *last_ik_error = None;
                Ok(Decoded {
                    targets: *previous,
                    applied: true,
                })
            }
        }
    }
}

/// The joint mapping `low + (a + 1) / 2 * (high - low)` with `a` clamped to [-1, 1].
pub(crate) fn joint_targets(
    low: &[f64; NUM_LEG_JOINTS],
    high: &[f64; NUM_LEG_JOINTS],
    action: &[f32; NUM_LEG_JOINTS],
) -> [f64; NUM_LEG_JOINTS] {
    std::array::from_fn(|i| {
        let a = f64::from(action[i]).clamp(-1.0, 1.0);
        low[i] + (a + 1.0) / 2.0 * (high[i] - low[i])
    })
}
