//! What closes the loop: the robot-side policy runtime, or the demonstration's joint targets.

use kick_engine::joints::{Side, LEG_JOINTS, N_LEG};
use kick_engine::model::RobotModel;
use kick_engine::online::OnlineKick;
use kick_engine::params::StabilizerParams;
use kick_engine::reference::ReferenceTrajectory;
use kick_policy::{ActionDecoder, Actor, ObservationBuilder, Policy, SensorReadings, NUM_CLEATS};
use nalgebra::Vector2;

use crate::error::SimError;
use crate::scene::Sensors;

/// A controller of the kick loop. The loop calls `reset` once with the first readings, then per
/// control step `control` and, after each physics step of that control step, `push_pressure`.
pub trait Controller {
    /// Starts a kick; `sensors` are the readings at kick time 0 (the pressure filter rests on them).
    fn reset(&mut self, sensors: &Sensors) -> Result<(), SimError>;
    /// One physics-rate sample of the 8 cleat forces [N].
    fn push_pressure(&mut self, cleats: &[f64; NUM_CLEATS]) -> Result<(), SimError>;
    /// The control step at kick time `t`: the 12 leg targets ([`LEG_JOINTS`] order) [rad] meant for
    /// `t_next` = t + 1 / control_hz.
    fn control(&mut self, sensors: &Sensors, t: f64, t_next: f64)
        -> Result<[f64; N_LEG], SimError>;
    /// The observation the last `control` built (empty when there is none).
    fn observation(&self) -> &[f32];
    /// The action the last `control` produced, in [-1, 1] (empty when there is none).
    fn action(&self) -> &[f32];
}

/// The reference joint targets at kick time `t` [s], linearly interpolated between samples and held
/// at both ends (the env's `reference.at(t)["joint_pos"]`).
pub fn reference_targets(reference: &ReferenceTrajectory, t: f64) -> [f64; N_LEG] {
    let time = &reference.time;
    let q = &reference.joint_pos;
    let n = time.len();
    if t <= time[0] {
        return q[0];
    }
    if t >= time[n - 1] {
        return q[n - 1];
    }
    let i = time.partition_point(|&s| s <= t).clamp(1, n - 1);
    let (t0, t1) = (time[i - 1], time[i]);
    let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    std::array::from_fn(|k| q[i - 1][k] + w * (q[i][k] - q[i - 1][k]))
}

/// Open-loop replay of the demonstration: control step n commands the reference at (n + 1) / control_hz.
pub struct Demonstration<'a> {
    reference: &'a ReferenceTrajectory,
    stand: bool,
}

impl<'a> Demonstration<'a> {
    /// The demonstration of `reference`.
    pub fn new(reference: &'a ReferenceTrajectory) -> Self {
        Demonstration {
            reference,
            stand: false,
        }
    }

    /// No kick: the reference's first sample (the start pose, both feet down) held throughout. The
    /// push test of a robot that just stands: how much of a push any kick could be asked to survive.
    pub fn standing(reference: &'a ReferenceTrajectory) -> Self {
        Demonstration {
            reference,
            stand: true,
        }
    }
}

impl Controller for Demonstration<'_> {
    fn reset(&mut self, _sensors: &Sensors) -> Result<(), SimError> {
        Ok(())
    }

    fn push_pressure(&mut self, _cleats: &[f64; NUM_CLEATS]) -> Result<(), SimError> {
        Ok(())
    }

    fn control(
        &mut self,
        _sensors: &Sensors,
        _t: f64,
        t_next: f64,
    ) -> Result<[f64; N_LEG], SimError> {
        if self.stand {
            return Ok(self.reference.joint_pos[0]);
        }
        Ok(reference_targets(self.reference, t_next))
    }

    fn observation(&self) -> &[f32] {
        &[]
    }

    fn action(&self) -> &[f32] {
        &[]
    }
}

/// The demonstration with the engine's centre-of-pressure stabiliser closing the loop, as the
/// engine runs on the robot: every control step the kick engine ([`OnlineKick`]) solves the leg IK
/// for the planned poses, the trunk moved by the PIDs from the support foot's CoP, measured by its
/// four cleat force sensors.
pub struct StabilizedDemonstration {
    kick: OnlineKick,
    /// Cleat positions (x, y) in their sole frame [m], `CLEATS` order.
    cleats: [[f64; 2]; NUM_CLEATS],
    dt: f64,
    correction: Vec<f32>,
}

/// Below this load [N] the support foot's CoP is not measured (the stabiliser holds).
const COP_MIN_LOAD: f64 = 5.0;

impl StabilizedDemonstration {
    /// The kick of `reference` (its metadata: parameters, goal, start pose, rate), planned again and
    /// run online with `stabilizer` (gains; it is switched on here); `cleats` from
    /// [`crate::Scene::cleat_positions`].
    pub fn new(
        reference: &ReferenceTrajectory,
        stabilizer: &StabilizerParams,
        cleats: [[f64; 2]; NUM_CLEATS],
        control_hz: f64,
    ) -> Result<Self, SimError> {
        let m = &reference.meta;
        let model = RobotModel::load_default().map_err(|e| SimError::Mismatch(e.to_string()))?;
        let mut on = *stabilizer;
        on.use_center_of_pressure = true;
        let kick = OnlineKick::new(
            &model,
            &m.kick_params,
            &m.goal,
            &m.walkready,
            m.rate_hz,
            &on,
        )
        .map_err(|e| SimError::Mismatch(format!("cannot plan the reference's kick again: {e}")))?;
        Ok(StabilizedDemonstration {
            kick,
            cleats,
            dt: 1.0 / control_hz,
            correction: vec![0.0; 2],
        })
    }

    /// The support foot's centre of pressure in its sole frame, from the cleat forces.
    pub fn cop(&self, forces: &[f64; NUM_CLEATS]) -> Option<Vector2<f64>> {
        let first = match self.kick.support_side() {
            Side::Left => 0,
            Side::Right => 4,
        };
        let (mut f, mut x, mut y) = (0.0, 0.0, 0.0);
        for k in first..first + 4 {
            f += forces[k];
            x += forces[k] * self.cleats[k][0];
            y += forces[k] * self.cleats[k][1];
        }
        (f > COP_MIN_LOAD).then(|| Vector2::new(x / f, y / f))
    }
}

impl Controller for StabilizedDemonstration {
    fn reset(&mut self, _sensors: &Sensors) -> Result<(), SimError> {
        Ok(())
    }

    fn push_pressure(&mut self, _cleats: &[f64; NUM_CLEATS]) -> Result<(), SimError> {
        Ok(())
    }

    fn control(
        &mut self,
        sensors: &Sensors,
        t: f64,
        t_next: f64,
    ) -> Result<[f64; N_LEG], SimError> {
        let cop = self.cop(&sensors.cleats);
        let q = self
            .kick
            .targets(t_next, cop, self.dt)
            .map_err(|e| SimError::Mismatch(format!("the engine failed at t = {t:.3} s: {e}")))?;
        let c = self.kick.correction();
        self.correction = vec![c.x as f32, c.y as f32];
        Ok(q)
    }

    fn observation(&self) -> &[f32] {
        &[]
    }

    /// The stabiliser's trunk correction (x, y) [m] of the last step.
    fn action(&self) -> &[f32] {
        &self.correction
    }
}

/// The `kick_policy` runtime as it would run on the robot: [`ObservationBuilder`] from the raw
/// readings, [`Actor`] (the MLP), [`ActionDecoder`] (joint, Cartesian or residual action).
pub struct PolicyController {
    builder: ObservationBuilder,
    actor: Actor,
    decoder: ActionDecoder,
    /// policy joint k is LEG_JOINTS[to_canonical[k]].
    to_canonical: [usize; N_LEG],
    initial: [f64; N_LEG],
    duration: f64,
    obs: Vec<f32>,
    action: Vec<f32>,
}

impl PolicyController {
    /// The runtime of `policy` for a kick along `reference` (the demonstration the policy was
    /// trained on: its duration is the phase clock, its first sample the initial targets).
    pub fn new(policy: Policy, reference: &ReferenceTrajectory) -> Result<Self, SimError> {
        let policy_err = |source| SimError::Policy { time: 0.0, source };
        let order = policy.joint_order().to_vec();
        if order.len() != N_LEG {
            return Err(SimError::Mismatch(format!(
                "the policy names {} joints, the robot has {N_LEG} leg joints",
                order.len()
            )));
        }
        let mut to_canonical = [0; N_LEG];
        for (k, name) in order.iter().enumerate() {
            to_canonical[k] = LEG_JOINTS.iter().position(|j| j == name).ok_or_else(|| {
                SimError::Mismatch(format!(
                    "the policy's joint {name:?} is not a leg joint of the scene"
                ))
            })?;
        }
        let q0 = reference.joint_pos[0];
        let initial: [f64; N_LEG] = std::array::from_fn(|k| q0[to_canonical[k]]);
        let builder = ObservationBuilder::for_policy(&policy).map_err(policy_err)?;
        let decoder = policy.action_decoder(initial).map_err(policy_err)?;
        let obs = vec![0.0; builder.size()];
        let action = vec![0.0; policy.action_size()];
        Ok(PolicyController {
            builder,
            actor: Actor::new(policy),
            decoder,
            to_canonical,
            initial,
            duration: reference.meta.duration,
            obs,
            action,
        })
    }

    /// The policy being run.
    pub fn policy(&self) -> &Policy {
        self.actor.policy()
    }
}

impl Controller for PolicyController {
    fn reset(&mut self, sensors: &Sensors) -> Result<(), SimError> {
        self.builder.reset();
        self.decoder.reset(self.initial);
        // The env sets the pressure filter at rest on the reset state's raw sample.
        self.push_pressure(&sensors.cleats)
    }

    fn push_pressure(&mut self, cleats: &[f64; NUM_CLEATS]) -> Result<(), SimError> {
        self.builder
            .push_pressure(cleats)
            .map_err(|source| SimError::Policy {
                time: f64::NAN,
                source,
            })
    }

    fn control(
        &mut self,
        sensors: &Sensors,
        t: f64,
        t_next: f64,
    ) -> Result<[f64; N_LEG], SimError> {
        let err = |source| SimError::Policy { time: t, source };
        let readings = SensorReadings {
            orientation: sensors.orientation,
            gyro: sensors.gyro,
            time: t,
            duration: self.duration,
            joint_positions: sensors.joints,
            cleat_forces: sensors.cleats,
        };
        self.builder.build(&readings, &mut self.obs).map_err(err)?;
        self.actor.act(&self.obs, &mut self.action).map_err(err)?;
        let decoded = self.decoder.decode_at(&self.action, t_next).map_err(err)?;
        let mut out = [0.0; N_LEG];
        for (k, &c) in self.to_canonical.iter().enumerate() {
            out[c] = decoded.targets[k];
        }
        Ok(out)
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }

    fn action(&self) -> &[f32] {
        &self.action
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kick_engine::reference::ReferenceTrajectory;

    fn reference() -> ReferenceTrajectory {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../policies/residual-kick-quick/reference/reference.safetensors");
        ReferenceTrajectory::read_safetensors(&path).unwrap()
    }

    #[test]
    fn reference_targets_interpolate_between_samples_and_hold_at_the_ends() {
        let r = reference();
        let n = r.time.len();
        assert_eq!(reference_targets(&r, -1.0), r.joint_pos[0]);
        assert_eq!(
            reference_targets(&r, r.time[n - 1] + 1.0),
            r.joint_pos[n - 1]
        );
        assert_eq!(reference_targets(&r, r.time[7]), r.joint_pos[7]);
        let mid = 0.5 * (r.time[7] + r.time[8]);
        let q = reference_targets(&r, mid);
        for k in 0..N_LEG {
            let want = 0.5 * (r.joint_pos[7][k] + r.joint_pos[8][k]);
            assert!((q[k] - want).abs() < 1e-12, "joint {k}: {} vs {want}", q[k]);
        }
    }
}
