//! Observations built from raw sensor readings exactly as the training environment builds them.
//!
//! An observation state is an ordered list of named components (docs/contracts.md, "Observation
//! components"). Each [`Component`] knows its name and size; [`ObservationBuilder::build`] computes
//! the values. States are listed by name in [`STATES`].
//!
//! The builder is stateful, like the env's `State.info`:
//!
//! * foot velocities are finite differences over one control step of the trunk-relative sole poses,
//!   so the builder keeps the previous foot poses (velocity 0 at the first build after a reset);
//! * foot pressures pass a first-order Butterworth low-pass (1 Hz) that runs at the physics rate.
//!   Feed it every physics-rate sample with [`ObservationBuilder::push_pressure`]; if no sample was
//!   pushed since the previous build, [`ObservationBuilder::build`] holds
//!   [`SensorReadings::cleat_forces`] for the control step's physics samples instead. The first sample
//!   after [`ObservationBuilder::reset`] sets the filter to rest on it.
//!
//! Call [`ObservationBuilder::reset`] at the start of every kick and `build` exactly once per control
//! step.

use std::f64::consts::PI;

use kick_engine::joints::{Side, N_LEG, WALKREADY};
use kick_engine::model::{LegChain, RobotModel};
use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::error::PolicyError;
use crate::metadata::{ComponentSpec, ObservationSpec, Rates};
use crate::orientation::roll_pitch;
use crate::policy::Policy;

/// `angular_velocity` = gyro [rad/s] / this.
pub const ANGULAR_VELOCITY_SCALE: f64 = 10.0;
/// Foot linear velocity [m/s] / this.
pub const FOOT_LINEAR_VELOCITY_SCALE: f64 = 5.0;
/// Foot angular velocity [rad/s] / this (4 tau, as the thesis).
pub const FOOT_ANGULAR_VELOCITY_SCALE: f64 = 8.0 * PI;
/// `pressure` = filtered cleat force (N) / this.
pub const PRESSURE_SCALE: f64 = 100.0;
/// Cutoff of the pressure low-pass (Hz).
pub const PRESSURE_CUTOFF_HZ: f64 = 1.0;
/// Number of foot-pressure sensors (cleats).
pub const NUM_CLEATS: usize = 8;
/// The cleats in the thesis order of the pressure values: left foot left-back, left-front,
/// right-front, right-back, then the right foot likewise.
pub const CLEATS: [&str; NUM_CLEATS] = ["LLB", "LLF", "LRF", "LRB", "RLB", "RLF", "RRF", "RRB"];
/// The rates [`ObservationBuilder::new`] assumes until [`ObservationBuilder::with_rates`]: the
/// thesis's 240 Hz physics and 30 Hz control.
pub const THESIS_RATES: Rates = Rates {
    physics_hz: 240.0,
    control_hz: 30.0,
};

/// Raw sensor readings at one control step. Fields a state does not use are ignored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReadings {
    /// IMU orientation of the trunk in the world, quaternion (w, x, y, z); need not be normalised.
    pub orientation: [f64; 4],
    /// IMU angular velocity of the trunk in the trunk frame (rad/s).
    pub gyro: [f64; 3],
    /// Elapsed kick time (s) (0 at the kick start).
    pub time: f64,
    /// Duration of the reference kick (s).
    pub duration: f64,
    /// The 12 leg joint positions (rad), canonical order `kick_engine::joints::LEG_JOINTS`; the
    /// foot poses and velocities are their forward kinematics.
    pub joint_positions: [f64; N_LEG],
    /// Raw cleat normal forces (N), [`CLEATS`] order. Used by the pressure component only when no
    /// physics-rate sample was pushed since the previous build (held for the whole control step).
    pub cleat_forces: [f64; NUM_CLEATS],
}

impl Default for SensorReadings {
    /// Upright, at rest in the walkready pose, at the kick start, with a 1 s reference and no
    /// force on the cleats.
    fn default() -> Self {
        SensorReadings {
            orientation: [1.0, 0.0, 0.0, 0.0],
            gyro: [0.0; 3],
            time: 0.0,
            duration: 1.0,
            joint_positions: WALKREADY,
            cleat_forces: [0.0; NUM_CLEATS],
        }
    }
}

/// One observation component.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// `phase` (1): `clamp(time / duration, 0, 1)`.
    Phase,
    /// `orientation` (2): trunk roll and pitch relative to gravity / π (see
    /// [`crate::orientation::roll_pitch`]).
    Orientation,
    /// `angular_velocity` (3): gyro / 10.
    AngularVelocity,
    /// `foot_pose` (12): left sole position in base_link (m), left sole rpy (static xyz, / π), then
    /// the right sole.
    FootPose,
    /// `foot_pose_ankle` (12): as [`Component::FootPose`] but the positions are those of the
    /// ankle-roll link (foot link) origins, the thesis's foot-frame quirk
    /// (`env.thesis_foot_frame`); the orientations stay the soles'.
    FootPoseAnkle,
    /// `foot_velocity` (12): left sole linear velocity / 5, angular velocity / (8π), then the right
    /// sole: finite differences over one control step of the poses in base_link, in base_link.
    FootVelocity,
    /// `pressure` (8): the low-passed cleat normal forces, clipped at >= 0, / 100, [`CLEATS`] order.
    Pressure,
}

impl Component {
    /// Every known component, for lookup by name.
    pub const ALL: &'static [Component] = &[
        Component::Phase,
        Component::Orientation,
        Component::AngularVelocity,
        Component::FootPose,
        Component::FootPoseAnkle,
        Component::FootVelocity,
        Component::Pressure,
    ];

    /// The name used in the policy metadata.
    pub fn name(self) -> &'static str {
        match self {
            Component::Phase => "phase",
            Component::Orientation => "orientation",
            Component::AngularVelocity => "angular_velocity",
            Component::FootPose => "foot_pose",
            Component::FootPoseAnkle => "foot_pose_ankle",
            Component::FootVelocity => "foot_velocity",
            Component::Pressure => "pressure",
        }
    }

    /// Number of values.
    pub fn size(self) -> usize {
        match self {
            Component::Phase => 1,
            Component::Orientation => 2,
            Component::AngularVelocity => 3,
            Component::FootPose | Component::FootPoseAnkle | Component::FootVelocity => 12,
            Component::Pressure => NUM_CLEATS,
        }
    }

    /// Looks a component up by its metadata name.
    pub fn from_name(name: &str) -> Option<Component> {
        Component::ALL.iter().copied().find(|c| c.name() == name)
    }

    /// Whether the component reads the leg joint positions (forward kinematics).
    pub fn uses_joints(self) -> bool {
        matches!(
            self,
            Component::FootPose | Component::FootPoseAnkle | Component::FootVelocity
        )
    }
}

/// The named observation states and their component lists, in network-input order (the thesis's
/// key order). With `env.thesis_foot_frame` a policy lists `foot_pose_ankle` where these say
/// `foot_pose`; [`ObservationBuilder::new`] accepts that.
pub const STATES: &[(&str, &[Component])] = &[
    ("PhaseState", &[Component::Phase]),
    (
        "OrientationState",
        &[Component::Phase, Component::Orientation],
    ),
    (
        "GyroState",
        &[
            Component::Phase,
            Component::Orientation,
            Component::AngularVelocity,
        ],
    ),
    ("FootState", &[Component::Phase, Component::FootPose]),
    (
        "FootVelocityState",
        &[
            Component::Phase,
            Component::FootPose,
            Component::FootVelocity,
        ],
    ),
    (
        "OrientationFootState",
        &[
            Component::Phase,
            Component::FootPose,
            Component::Orientation,
        ],
    ),
    ("PressureState", &[Component::Phase, Component::Pressure]),
    (
        "PressureFootState",
        &[Component::Phase, Component::FootPose, Component::Pressure],
    ),
    (
        "ComprehensiveState",
        &[
            Component::Phase,
            Component::FootPose,
            Component::Pressure,
            Component::FootVelocity,
            Component::Orientation,
            Component::AngularVelocity,
        ],
    ),
];

/// The component list of a named state, if known.
pub fn state_components(name: &str) -> Option<&'static [Component]> {
    STATES.iter().find(|(n, _)| *n == name).map(|(_, c)| *c)
}

/// Static-xyz Euler angles `[roll, pitch, yaw]` of a rotation matrix, `R = Rz(yaw) Ry(pitch)
/// Rx(roll)` (transforms3d's `mat2euler(R, "sxyz")`, away from pitch = ±π/2).
pub fn rpy_sxyz(r: &Matrix3<f64>) -> [f64; 3] {
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let pitch = (-r[(2, 0)]).atan2((r[(0, 0)] * r[(0, 0)] + r[(1, 0)] * r[(1, 0)]).sqrt());
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    [roll, pitch, yaw]
}

/// First-order Butterworth low-pass over the 8 cleat forces, in transposed direct form II:
/// `y = b0 x + s`, `s' = b1 x - a1 y`.
///
/// Coefficients from the bilinear transform with pre-warped cutoff (as `scipy.signal.butter(1,
/// fc / (fs / 2))`): `K = tan(π fc / fs)`, `b0 = b1 = K / (1 + K)`, `a1 = (K - 1) / (K + 1)`.
/// Inputs are clipped at >= 0. The first sample after construction or [`PressureFilter::reset`]
/// puts the filter at rest on it (scipy's `lfilter_zi * x0`): its output is that sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureFilter {
    b0: f64,
    b1: f64,
    a1: f64,
    state: [f64; NUM_CLEATS],
    output: [f64; NUM_CLEATS],
    started: bool,
}

impl PressureFilter {
    /// A filter with cutoff `cutoff_hz` run at `sample_hz`; the cutoff must lie in (0, fs / 2).
    pub fn new(cutoff_hz: f64, sample_hz: f64) -> Result<PressureFilter, PolicyError> {
        if !(cutoff_hz > 0.0 && sample_hz.is_finite() && cutoff_hz < 0.5 * sample_hz) {
            return Err(PolicyError::StateMismatch(format!(
                "pressure filter cutoff {cutoff_hz} Hz must lie in (0, {}) Hz for samples at \
                 {sample_hz} Hz",
                0.5 * sample_hz
            )));
        }
        let k = (PI * cutoff_hz / sample_hz).tan();
        let b0 = k / (1.0 + k);
        Ok(PressureFilter {
            b0,
            b1: b0,
            a1: (k - 1.0) / (k + 1.0),
            state: [0.0; NUM_CLEATS],
            output: [0.0; NUM_CLEATS],
            started: false,
        })
    }

    /// `(b0, b1, a1)`, the difference equation `y_k = b0 x_k + b1 x_(k-1) - a1 y_(k-1)`.
    pub fn coefficients(&self) -> (f64, f64, f64) {
        (self.b0, self.b1, self.a1)
    }

    /// Filters one sample per cleat (N); negative forces count as 0.
    pub fn push(&mut self, raw: &[f64; NUM_CLEATS]) {
        let cleats = raw.iter().zip(&mut self.state).zip(&mut self.output);
        for ((&raw, state), output) in cleats {
            let x = raw.max(0.0);
            if self.started {
                let y = self.b0 * x + *state;
                *state = self.b1 * x - self.a1 * y;
                *output = y;
            } else {
                *state = (1.0 - self.b0) * x;
                *output = x;
            }
        }
        self.started = true;
    }

    /// The filtered forces (N) after the last sample (zeros before the first).
    pub fn output(&self) -> [f64; NUM_CLEATS] {
        self.output
    }

    /// Whether a sample has been pushed since construction or the last reset.
    pub fn is_started(&self) -> bool {
        self.started
    }

    /// Forgets every sample: the next one sets the filter at rest again.
    pub fn reset(&mut self) {
        self.state = [0.0; NUM_CLEATS];
        self.output = [0.0; NUM_CLEATS];
        self.started = false;
    }
}

/// The two legs' kinematics: base_link to sole, and the sole-to-ankle offset.
#[derive(Debug, Clone)]
struct Legs {
    chains: [LegChain; 2],
    /// Inverse of each chain's fixed last-hinge-to-sole transform: sole pose * this = foot link.
    sole_to_foot: [Isometry3<f64>; 2],
}

impl Legs {
    fn new(model: &RobotModel) -> Result<Legs, PolicyError> {
        let chain = |side| {
            model.leg_chain(side).map_err(|e| {
                PolicyError::StateMismatch(format!(
                    "the robot model has no usable {} leg: {e}",
                    side.name()
                ))
            })
        };
        let chains = [chain(Side::Left)?, chain(Side::Right)?];
        let sole_to_foot = [chains[0].tip.inverse(), chains[1].tip.inverse()];
        Ok(Legs {
            chains,
            sole_to_foot,
        })
    }

    /// Sole poses in base_link, left then right.
    fn soles(&self, q: &[f64; N_LEG]) -> [Isometry3<f64>; 2] {
        let half = |k: usize| -> [f64; 6] { std::array::from_fn(|j| q[6 * k + j]) };
        [self.chains[0].fk(&half(0)), self.chains[1].fk(&half(1))]
    }
}

/// What one build computes before writing (so that a failing build changes no state).
struct Frame {
    soles: [Isometry3<f64>; 2],
    ankles: [Vector3<f64>; 2],
    lin_vel: [Vector3<f64>; 2],
    ang_vel: [Vector3<f64>; 2],
    pressure: [f64; NUM_CLEATS],
}

/// Builds the observation vector of one state from [`SensorReadings`], checked against a policy's
/// observation description. Stateful (see the module docs): one builder per robot, [`reset`] per
/// kick, [`build`] once per control step.
///
/// [`reset`]: ObservationBuilder::reset
/// [`build`]: ObservationBuilder::build
#[derive(Debug, Clone)]
pub struct ObservationBuilder {
    name: String,
    components: Vec<Component>,
    size: usize,
    rates: Rates,
    /// Physics samples per control step (physics_hz / control_hz).
    substeps: usize,
    /// Present when a component reads the joints.
    legs: Option<Box<Legs>>,
    uses_velocity: bool,
    uses_pressure: bool,
    /// Sole poses of the previous build (None after a reset).
    prev_soles: Option<[Isometry3<f64>; 2]>,
    filter: PressureFilter,
    /// Pressure samples pushed since the previous build.
    pushed: usize,
}

fn mismatch(msg: String) -> PolicyError {
    PolicyError::StateMismatch(msg)
}

fn invalid(msg: String) -> PolicyError {
    PolicyError::InvalidReadings(msg)
}

fn check_finite(what: &str, values: &[f64]) -> Result<(), PolicyError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(invalid(format!(
            "{what}[{i}] = {} is not finite",
            values[i]
        ))),
        None => Ok(()),
    }
}

impl ObservationBuilder {
    /// A builder for `state` (e.g. the configured `env.observation`), checked against the policy's
    /// observation description: the names must agree, the state must be known, and the metadata's
    /// component list (names, sizes, order) and total size must be the state's definition (with
    /// `foot_pose_ankle` allowed in place of `foot_pose`). Uses the project's robot model
    /// (`RobotModel::load_default`) and [`THESIS_RATES`]; see [`ObservationBuilder::with_rates`]
    /// and [`ObservationBuilder::for_policy`].
    pub fn new(state: &str, spec: &ObservationSpec) -> Result<ObservationBuilder, PolicyError> {
        if state != spec.name {
            return Err(mismatch(format!(
                "requested state {state:?} but the policy was trained on {:?}",
                spec.name
            )));
        }
        let expected = state_components(state).ok_or_else(|| {
            let known: Vec<&str> = STATES.iter().map(|(n, _)| *n).collect();
            mismatch(format!(
                "unknown observation state {state:?} (known: {known:?})"
            ))
        })?;
        let components = spec
            .components
            .iter()
            .map(|c: &ComponentSpec| {
                let comp = Component::from_name(&c.name).ok_or_else(|| {
                    mismatch(format!("unknown observation component {:?}", c.name))
                })?;
                if comp.size() != c.size {
                    return Err(mismatch(format!(
                        "component {:?} has size {} in the policy, but {} here",
                        c.name,
                        c.size,
                        comp.size()
                    )));
                }
                Ok(comp)
            })
            .collect::<Result<Vec<_>, _>>()?;
        // The thesis foot-frame option only swaps the foot-pose frame; the state is the same.
        let canonical: Vec<Component> = components
            .iter()
            .map(|&c| match c {
                Component::FootPoseAnkle => Component::FootPose,
                other => other,
            })
            .collect();
        if canonical != expected {
            let names = |cs: &[Component]| cs.iter().map(|c| c.name()).collect::<Vec<_>>();
            return Err(mismatch(format!(
                "state {state:?} is {:?}, but the policy lists components {:?}",
                names(expected),
                names(&components)
            )));
        }
        let size: usize = components.iter().map(|c| c.size()).sum();
        if size != spec.size {
            return Err(mismatch(format!(
                "state {state:?} has {size} values but the policy's observation.size is {}",
                spec.size
            )));
        }
        let legs = if components.iter().any(|c| c.uses_joints()) {
            let model = RobotModel::load_default()
                .map_err(|e| mismatch(format!("cannot load the robot model: {e}")))?;
            Some(Box::new(Legs::new(&model)?))
        } else {
            None
        };
        let uses_velocity = components.contains(&Component::FootVelocity);
        let uses_pressure = components.contains(&Component::Pressure);
        let builder = ObservationBuilder {
            name: state.to_string(),
            components,
            size,
            rates: THESIS_RATES,
            substeps: 8,
            legs,
            uses_velocity,
            uses_pressure,
            prev_soles: None,
            filter: PressureFilter::new(PRESSURE_CUTOFF_HZ, THESIS_RATES.physics_hz)?,
            pushed: 0,
        };
        builder.with_rates(THESIS_RATES)
    }

    /// A builder for the state named in the policy's own metadata, checked against it, at the
    /// policy's rates.
    pub fn for_policy(policy: &Policy) -> Result<ObservationBuilder, PolicyError> {
        let meta = policy.metadata();
        ObservationBuilder::new(&meta.observation.name, &meta.observation)?.with_rates(meta.rates)
    }

    /// The same builder at other rates (control step = 1 / control_hz for the foot velocities;
    /// physics_hz for the pressure filter, which must be a whole multiple of control_hz). Resets
    /// the builder.
    pub fn with_rates(mut self, rates: Rates) -> Result<ObservationBuilder, PolicyError> {
        let ratio = rates.physics_hz / rates.control_hz;
        if !(rates.control_hz > 0.0
            && rates.physics_hz.is_finite()
            && ratio >= 1.0
            && (ratio - ratio.round()).abs() < 1e-9)
        {
            return Err(mismatch(format!(
                "rates physics_hz = {}, control_hz = {}: physics_hz must be a whole multiple of \
                 control_hz > 0",
                rates.physics_hz, rates.control_hz
            )));
        }
        self.filter = PressureFilter::new(PRESSURE_CUTOFF_HZ, rates.physics_hz)?;
        self.rates = rates;
        self.substeps = ratio.round() as usize;
        self.reset();
        Ok(self)
    }

    /// The same builder with the foot kinematics of another robot model (e.g. a URDF next to the
    /// binary); the default is the project's model. Resets the builder.
    pub fn with_robot_model(
        mut self,
        model: &RobotModel,
    ) -> Result<ObservationBuilder, PolicyError> {
        if self.legs.is_some() {
            self.legs = Some(Box::new(Legs::new(model)?));
        }
        self.reset();
        Ok(self)
    }

    /// The state name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The components in order.
    pub fn components(&self) -> &[Component] {
        &self.components
    }

    /// Observation length.
    pub fn size(&self) -> usize {
        self.size
    }

    /// The rates the builder runs at.
    pub fn rates(&self) -> Rates {
        self.rates
    }

    /// Physics samples per control step (what [`ObservationBuilder::build`] holds a reading for
    /// when no pressure sample was pushed).
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// The pressure filter (its coefficients and current output).
    pub fn pressure_filter(&self) -> &PressureFilter {
        &self.filter
    }

    /// Starts a new kick: forgets the previous foot poses (the next foot velocity is 0) and the
    /// pressure history (the next sample sets the filter at rest).
    pub fn reset(&mut self) {
        self.prev_soles = None;
        self.filter.reset();
        self.pushed = 0;
    }

    /// Feeds one physics-rate sample of the 8 raw cleat forces (N, [`CLEATS`] order) to the
    /// pressure filter. Call it after every physics step (e.g. at 240 Hz) and `build` once per
    /// control step. Does not allocate unless it fails.
    pub fn push_pressure(&mut self, raw: &[f64; NUM_CLEATS]) -> Result<(), PolicyError> {
        check_finite("cleat force", raw)?;
        self.filter.push(raw);
        self.pushed += 1;
        Ok(())
    }

    /// Writes the observation into `out` (length [`ObservationBuilder::size`]) and advances the
    /// builder's state by one control step (previous foot poses; pressure: if nothing was pushed
    /// since the previous build, `readings.cleat_forces` is fed [`ObservationBuilder::substeps`]
    /// times). A failing build changes no state. Does not allocate unless it fails.
    pub fn build(&mut self, readings: &SensorReadings, out: &mut [f32]) -> Result<(), PolicyError> {
        if out.len() != self.size {
            return Err(PolicyError::ObservationSizeMismatch {
                expected: self.size,
                got: out.len(),
            });
        }
        let mut filter = self.filter;
        let frame = self.frame(readings, &mut filter)?;
        let mut offset = 0;
        for &c in &self.components {
            let n = c.size();
            write(c, readings, &frame, &mut out[offset..offset + n])?;
            offset += n;
        }
        if self.uses_velocity {
            self.prev_soles = Some(frame.soles);
        }
        self.filter = filter;
        self.pushed = 0;
        Ok(())
    }

    fn frame(&self, r: &SensorReadings, filter: &mut PressureFilter) -> Result<Frame, PolicyError> {
        let mut frame = Frame {
            soles: [Isometry3::identity(); 2],
            ankles: [Vector3::zeros(); 2],
            lin_vel: [Vector3::zeros(); 2],
            ang_vel: [Vector3::zeros(); 2],
            pressure: [0.0; NUM_CLEATS],
        };
        if let Some(legs) = &self.legs {
            check_finite("joint position", &r.joint_positions)?;
            frame.soles = legs.soles(&r.joint_positions);
            for k in 0..2 {
                frame.ankles[k] = (frame.soles[k] * legs.sole_to_foot[k]).translation.vector;
            }
            if let (true, Some(prev)) = (self.uses_velocity, &self.prev_soles) {
                let dt = 1.0 / self.rates.control_hz;
                for (k, before) in prev.iter().enumerate() {
                    let now = &frame.soles[k];
                    frame.lin_vel[k] = (now.translation.vector - before.translation.vector) / dt;
                    // The rotation from the previous to the current orientation, in base_link.
                    let turn = now.rotation * before.rotation.inverse();
                    frame.ang_vel[k] = turn.scaled_axis() / dt;
                }
            }
        }
        if self.uses_pressure {
            if self.pushed == 0 {
                check_finite("cleat force", &r.cleat_forces)?;
                for _ in 0..self.substeps {
                    filter.push(&r.cleat_forces);
                }
            }
            frame.pressure = filter.output();
        }
        Ok(frame)
    }
}

fn write(c: Component, r: &SensorReadings, f: &Frame, out: &mut [f32]) -> Result<(), PolicyError> {
    debug_assert_eq!(out.len(), c.size());
    match c {
        Component::Phase => {
            if !(r.time.is_finite() && r.duration.is_finite() && r.duration > 0.0) {
                return Err(invalid(format!(
                    "phase needs a finite time and a duration > 0, got time {} and duration {}",
                    r.time, r.duration
                )));
            }
            out[0] = (r.time / r.duration).clamp(0.0, 1.0) as f32;
        }
        Component::Orientation => {
            let (roll, pitch) = roll_pitch(r.orientation).ok_or_else(|| {
                invalid(format!(
                    "orientation quaternion {:?} is not finite or has zero norm",
                    r.orientation
                ))
            })?;
            out[0] = (roll / PI) as f32;
            out[1] = (pitch / PI) as f32;
        }
        Component::AngularVelocity => {
            check_finite("gyro", &r.gyro)?;
            for (o, g) in out.iter_mut().zip(r.gyro) {
                *o = (g / ANGULAR_VELOCITY_SCALE) as f32;
            }
        }
        Component::FootPose | Component::FootPoseAnkle => {
            for k in 0..2 {
                let pos = if c == Component::FootPose {
                    f.soles[k].translation.vector
                } else {
                    f.ankles[k]
                };
                let rpy = rpy_sxyz(f.soles[k].rotation.to_rotation_matrix().matrix());
                for j in 0..3 {
                    out[6 * k + j] = pos[j] as f32;
                    out[6 * k + 3 + j] = (rpy[j] / PI) as f32;
                }
            }
        }
        Component::FootVelocity => {
            for k in 0..2 {
                for j in 0..3 {
                    out[6 * k + j] = (f.lin_vel[k][j] / FOOT_LINEAR_VELOCITY_SCALE) as f32;
                    out[6 * k + 3 + j] = (f.ang_vel[k][j] / FOOT_ANGULAR_VELOCITY_SCALE) as f32;
                }
            }
        }
        Component::Pressure => {
            for (o, p) in out.iter_mut().zip(f.pressure) {
                *o = (p.max(0.0) / PRESSURE_SCALE) as f32;
            }
        }
    }
    Ok(())
}
