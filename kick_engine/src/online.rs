//! The kick engine run online, as on the robot: the kick is planned once, then every control step
//! solves both legs' IK for the planned poses at that instant, with the trunk moved by the
//! centre-of-pressure stabiliser ([`crate::stabilizer`]) from the measured CoP of the support foot.
//! With no CoP (or the stabiliser off) the targets are the reference trajectory's samples.

use nalgebra::{Isometry3, Vector2};

use crate::engine::{plan, KickGoal, KickPlan};
use crate::error::{Error, Result};
use crate::ik::LegIk;
use crate::joints::{Side, N_LEG};
use crate::model::RobotModel;
use crate::params::{KickParams, StabilizerParams};
use crate::stabilizer::Stabilizer;

/// The engine's state during one kick.
pub struct OnlineKick {
    plan: KickPlan,
    legs: [LegIk; 2],
    stabilizer: Stabilizer,
    lag: f64,
    seed: Option<[f64; N_LEG]>,
    correction: Vector2<f64>,
}

impl OnlineKick {
    /// Plans the kick of `params` towards `goal` from the `start` leg pose; `rate_hz` is the control
    /// rate (the thesis quirk `thesis_sample_lag` samples the trunk one step ahead, as the reference
    /// does); `stabilizer` replaces the parameters' own stabiliser settings.
    pub fn new(
        model: &RobotModel,
        params: &KickParams,
        goal: &KickGoal,
        start: &[f64; N_LEG],
        rate_hz: f64,
        stabilizer: &StabilizerParams,
    ) -> Result<OnlineKick> {
        let plan = plan(model, params, goal, start)?;
        let lag = if params.quirks.thesis_sample_lag {
            1.0 / rate_hz
        } else {
            0.0
        };
        Ok(OnlineKick {
            plan,
            legs: [
                LegIk::new(model.leg_chain(Side::Left)?),
                LegIk::new(model.leg_chain(Side::Right)?),
            ],
            stabilizer: Stabilizer::new(stabilizer),
            lag,
            seed: None,
            correction: Vector2::zeros(),
        })
    }

    /// The plan.
    pub fn plan(&self) -> &KickPlan {
        &self.plan
    }

    /// The foot that stays on the ground.
    pub fn support_side(&self) -> Side {
        self.plan.side.other()
    }

    /// The stabiliser's last trunk correction (x, y in the support-sole frame) [m].
    pub fn correction(&self) -> Vector2<f64> {
        self.correction
    }

    /// The 12 leg targets ([`crate::joints::LEG_JOINTS`] order) at kick time `t`, given the support
    /// foot's measured centre of pressure in its sole frame (None: not measured, e.g. no load);
    /// `dt` is the control period. Times past the end hold the final pose.
    pub fn targets(&mut self, t: f64, cop: Option<Vector2<f64>>, dt: f64) -> Result<[f64; N_LEG]> {
        let d = self.plan.duration();
        let t = t.clamp(0.0, d);
        self.correction = self.stabilizer.correction(&self.plan, t, cop, dt);
        let mut trunk: Isometry3<f64> = self.plan.trunk((t + self.lag).min(d));
        trunk.translation.vector.x += self.correction.x;
        trunk.translation.vector.y += self.correction.y;
        let support = trunk.inverse();
        let flying = trunk.inverse() * self.plan.flying_foot(t);
        let goals = match self.plan.side {
            Side::Left => [flying, support],
            Side::Right => [support, flying],
        };
        let mut q = [0.0; N_LEG];
        for (leg, ik) in self.legs.iter().enumerate() {
            let off = ik.side().offset();
            let seed: Option<[f64; 6]> = self.seed.map(|s| std::array::from_fn(|k| s[off + k]));
            let sol =
                ik.solve(&goals[leg], seed.as_ref())
                    .map_err(|source| Error::Unreachable {
                        time: t,
                        phase: self.plan.phase_at(t).name(),
                        leg: ik.side().name(),
                        source,
                    })?;
            q[off..off + 6].copy_from_slice(&sol.q);
        }
        self.seed = Some(q);
        Ok(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{generate, SamplingOptions};

    #[test]
    fn without_a_cop_the_online_engine_reproduces_the_reference() {
        let model = RobotModel::load_default().unwrap();
        let params = KickParams::thesis();
        let goal = KickGoal::thesis();
        let start = crate::joints::WALKREADY;
        let r = generate(
            &model,
            &params,
            &goal,
            &SamplingOptions {
                rate_hz: 30.0,
                start,
            },
        )
        .unwrap();
        let mut on = params.stabilizer;
        on.use_center_of_pressure = true;
        let mut kick = OnlineKick::new(&model, &params, &goal, &start, 30.0, &on).unwrap();
        for (k, t) in r.time.iter().enumerate() {
            let q = kick.targets(*t, None, 1.0 / 30.0).unwrap();
            for j in 0..N_LEG {
                assert!((q[j] - r.joint_pos[k][j]).abs() < 1e-7, "t {t} joint {j}");
            }
        }
    }

    #[test]
    fn a_cop_off_the_trunk_moves_the_trunk_inside_the_single_support_window() {
        let model = RobotModel::load_default().unwrap();
        let params = KickParams::thesis();
        let goal = KickGoal::thesis();
        let start = crate::joints::WALKREADY;
        let mut on = params.stabilizer;
        on.use_center_of_pressure = true;
        let mut kick = OnlineKick::new(&model, &params, &goal, &start, 30.0, &on).unwrap();
        let mut open =
            OnlineKick::new(&model, &params, &goal, &start, 30.0, &params.stabilizer).unwrap();
        let (a, b) = Stabilizer::window(kick.plan());
        let t = 0.5 * (a + b);
        let trunk = kick.plan().trunk(t).translation.vector;
        let cop = Some(Vector2::new(trunk.x + 0.01, trunk.y - 0.01));
        let q = kick.targets(t, cop, 1.0 / 30.0).unwrap();
        let q0 = open.targets(t, cop, 1.0 / 30.0).unwrap();
        assert!(kick.correction().norm() > 1e-4 && open.correction().norm() == 0.0);
        assert!(q.iter().zip(&q0).any(|(x, y)| (x - y).abs() > 1e-4));
    }
}
