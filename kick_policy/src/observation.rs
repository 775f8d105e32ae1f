//! Observations built from raw sensor readings exactly as the training environment builds them.
//!
//! An observation state is an ordered list of named components (docs/contracts.md, "Observation
//! components"). Each [`Component`] knows its name, size and how to compute its values; adding one
//! (foot poses, pressures) means adding a variant, its [`Component::ALL`] entry and its `write` arm,
//! plus the readings it needs in [`SensorReadings`]. States are listed by name in [`STATES`].

use std::f64::consts::PI;

use crate::error::PolicyError;
use crate::metadata::{ComponentSpec, ObservationSpec};
use crate::orientation::roll_pitch;
use crate::policy::Policy;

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
}

impl Default for SensorReadings {
    /// Upright, at rest, at the kick start, with a 1 s reference.
    fn default() -> Self {
        SensorReadings {
            orientation: [1.0, 0.0, 0.0, 0.0],
            gyro: [0.0; 3],
            time: 0.0,
            duration: 1.0,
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
}

impl Component {
    /// Every known component, for lookup by name.
    pub const ALL: &'static [Component] = &[
        Component::Phase,
        Component::Orientation,
        Component::AngularVelocity,
    ];

    /// The name used in the policy metadata.
    pub fn name(self) -> &'static str {
        match self {
            Component::Phase => "phase",
            Component::Orientation => "orientation",
            Component::AngularVelocity => "angular_velocity",
        }
    }

    /// Number of values.
    pub fn size(self) -> usize {
        match self {
            Component::Phase => 1,
            Component::Orientation => 2,
            Component::AngularVelocity => 3,
        }
    }

    /// Looks a component up by its metadata name.
    pub fn from_name(name: &str) -> Option<Component> {
        Component::ALL.iter().copied().find(|c| c.name() == name)
    }

    /// Writes this component's values into `out` (length [`Component::size`]).
    pub fn write(self, r: &SensorReadings, out: &mut [f32]) -> Result<(), PolicyError> {
        debug_assert_eq!(out.len(), self.size());
        match self {
            Component::Phase => {
                if !(r.time.is_finite() && r.duration.is_finite() && r.duration > 0.0) {
                    return Err(PolicyError::InvalidReadings(format!(
                        "phase needs a finite time and a duration > 0, got time {} and duration {}",
                        r.time, r.duration
                    )));
                }
                out[0] = (r.time / r.duration).clamp(0.0, 1.0) as f32;
            }
            Component::Orientation => {
                let (roll, pitch) = roll_pitch(r.orientation).ok_or_else(|| {
                    PolicyError::InvalidReadings(format!(
                        "orientation quaternion {:?} is not finite or has zero norm",
                        r.orientation
                    ))
                })?;
                out[0] = (roll / PI) as f32;
                out[1] = (pitch / PI) as f32;
            }
            Component::AngularVelocity => {
                if let Some(v) = r.gyro.iter().find(|v| !v.is_finite()) {
                    return Err(PolicyError::InvalidReadings(format!(
                        "gyro value {v} is not finite"
                    )));
                }
                for (o, g) in out.iter_mut().zip(r.gyro) {
                    *o = (g / 10.0) as f32;
                }
            }
        }
        Ok(())
    }
}

/// The named observation states and their component lists, in network-input order.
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
];

/// The component list of a named state, if known.
pub fn state_components(name: &str) -> Option<&'static [Component]> {
    STATES.iter().find(|(n, _)| *n == name).map(|(_, c)| *c)
}

/// Builds the observation vector of one state from [`SensorReadings`], checked against a policy's
/// observation description.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationBuilder {
    name: String,
    components: Vec<Component>,
    size: usize,
}

fn mismatch(msg: String) -> PolicyError {
    PolicyError::StateMismatch(msg)
}

impl ObservationBuilder {
    /// A builder for `state` (e.g. the configured `env.observation`), checked against the policy's
    /// observation description: the names must agree, the state must be known, and the metadata's
    /// component list (names, sizes, order) and total size must be the state's definition.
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
        if components != expected {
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
        Ok(ObservationBuilder {
            name: state.to_string(),
            components,
            size,
        })
    }

    /// A builder for the state named in the policy's own metadata, checked against it.
    pub fn for_policy(policy: &Policy) -> Result<ObservationBuilder, PolicyError> {
        let spec = &policy.metadata().observation;
        ObservationBuilder::new(&spec.name, spec)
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

    /// Writes the observation into `out` (length [`ObservationBuilder::size`]). Does not allocate
    /// unless it fails.
    pub fn build(&self, readings: &SensorReadings, out: &mut [f32]) -> Result<(), PolicyError> {
        if out.len() != self.size {
            return Err(PolicyError::ObservationSizeMismatch {
                expected: self.size,
                got: out.len(),
            });
        }
        let mut offset = 0;
        for c in &self.components {
            let n = c.size();
            c.write(readings, &mut out[offset..offset + n])?;
            offset += n;
        }
        Ok(())
    }
}
