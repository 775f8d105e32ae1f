//! The canonical order of the 12 leg joints, defined once for the whole project.
//!
//! Every file the project writes carries a copy of [`LEG_JOINTS`] in its metadata and every reader
//! checks it; nothing else hard-codes joint positions.

/// Number of leg joints.
pub const N_LEG: usize = 12;

/// Leg joints in chain order, left leg first: hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll.
pub const LEG_JOINTS: [&str; N_LEG] = [
    "LHipYaw",
    "LHipRoll",
    "LHipPitch",
    "LKnee",
    "LAnklePitch",
    "LAnkleRoll",
    "RHipYaw",
    "RHipRoll",
    "RHipPitch",
    "RKnee",
    "RAnklePitch",
    "RAnkleRoll",
];

/// The six joints of one leg, hip to ankle.
pub fn leg_joints(side: Side) -> &'static [&'static str] {
    match side {
        Side::Left => &LEG_JOINTS[0..6],
        Side::Right => &LEG_JOINTS[6..12],
    }
}

/// Left or right.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The robot's left.
    Left,
    /// The robot's right.
    Right,
}

impl Side {
    /// The other side.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
    /// +1 for left, -1 for right (the engine's `s`).
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
    /// "left" or "right".
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
    /// The sole frame of this side's foot.
    pub fn sole_frame(self) -> &'static str {
        match self {
            Side::Left => "l_sole",
            Side::Right => "r_sole",
        }
    }
    /// Offset of this leg's first joint in [`LEG_JOINTS`].
    pub fn offset(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 6,
        }
    }
}

/// The DeepKick walkready pose (the demonstration's start state), in [`LEG_JOINTS`] order [rad].
///
/// It is an IK solution for feet 0.20 m apart, 0.40 m below base_link and 5 cm in front of it.
pub const WALKREADY: [f64; N_LEG] = [
    -3.349828585645047e-06,
    0.10200620312963775,
    0.4801425653470249,
    1.159038255771891,
    -0.4171025496819984,
    0.10199380318793154,
    4.346170893296005e-06,
    -0.09709665347552558,
    -0.4787056376651516,
    -1.1594305199861608,
    0.4553927723524701,
    -0.11957603480745559,
];

/// Fixed targets of the arm and head joints during a kick (the thesis env's init pose) [rad].
pub const UPPER_BODY_TARGETS: [(&str, f64); 8] = [
    ("LShoulderPitch", 0.0),
    ("LShoulderRoll", 0.0),
    ("LElbow", std::f64::consts::FRAC_PI_4),
    ("RShoulderPitch", 0.0),
    ("RShoulderRoll", 0.0),
    ("RElbow", -std::f64::consts::FRAC_PI_4),
    ("HeadPan", 0.0),
    ("HeadTilt", 0.0),
];
