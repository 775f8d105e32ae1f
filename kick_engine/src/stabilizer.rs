//! The optional centre-of-pressure stabiliser: two PIDs move the trunk x/y so that the trunk stays
//! over the measured CoP of the support foot. Off by default, as in the thesis, where the
//! demonstration is pure open-loop spline + IK.

use crate::engine::KickPlan;
use crate::params::{PidGains, StabilizerParams};
use nalgebra::Vector2;

/// A PID controller with the textbook discrete form (rectangular integral, backward difference).
#[derive(Debug, Clone, Copy)]
pub struct Pid {
    gains: PidGains,
    integral: f64,
    last_error: Option<f64>,
}

impl Pid {
    /// A controller at rest.
    pub fn new(gains: PidGains) -> Pid {
        Pid {
            gains,
            integral: 0.0,
            last_error: None,
        }
    }

    /// One control step of length `dt`.
    pub fn update(&mut self, error: f64, dt: f64) -> f64 {
        self.integral += error * dt;
        let derivative = match self.last_error {
            Some(e) if dt > 0.0 => (error - e) / dt,
            _ => 0.0,
        };
        self.last_error = Some(error);
        self.gains.p * error + self.gains.i * self.integral + self.gains.d * derivative
    }
}

/// CoP stabiliser state.
#[derive(Debug, Clone)]
pub struct Stabilizer {
    enabled: bool,
    x: Pid,
    y: Pid,
}

impl Stabilizer {
    /// From the parameter set.
    pub fn new(params: &StabilizerParams) -> Stabilizer {
        Stabilizer {
            enabled: params.use_center_of_pressure,
            x: Pid::new(params.pid_x),
            y: Pid::new(params.pid_y),
        }
    }

    /// The single-support window in which the engine lets the stabiliser act:
    /// T1 + raise_foot/2 < t < T5 + lower_foot/2 (the engine uses the absolute T5; kept).
    pub fn window(plan: &KickPlan) -> (f64, f64) {
        let e = plan.phase_ends;
        let raise = e[1] - e[0];
        let lower = e[5] - e[4];
        (e[0] + raise / 2.0, e[4] + lower / 2.0)
    }

    /// Trunk x/y correction at time `t` for a measured support-foot CoP (support-sole frame).
    /// Zero when disabled, outside the window, or without a CoP reading.
    pub fn correction(
        &mut self,
        plan: &KickPlan,
        t: f64,
        cop: Option<Vector2<f64>>,
        dt: f64,
    ) -> Vector2<f64> {
        let (start, end) = Self::window(plan);
        let Some(cop) = cop else {
            return Vector2::zeros();
        };
        if !self.enabled || t <= start || t >= end {
            return Vector2::zeros();
        }
        let trunk = plan.trunk(t).translation.vector;
        Vector2::new(
            self.x.update(cop.x - trunk.x, dt),
            self.y.update(cop.y - trunk.y, dt),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{plan, KickGoal};
    use crate::model::RobotModel;
    use crate::params::KickParams;

    fn kick() -> (KickParams, KickPlan) {
        let m = RobotModel::load_default().unwrap();
        let p = KickParams::thesis();
        let plan = plan(&m, &p, &KickGoal::thesis(), &crate::joints::WALKREADY).unwrap();
        (p, plan)
    }

    #[test]
    fn window_is_the_single_support_part() {
        let (_, plan) = kick();
        let (a, b) = Stabilizer::window(&plan);
        assert!(
            (a - 0.76).abs() < 1e-12 && (b - 1.42).abs() < 1e-12,
            "{a} {b}"
        );
    }

    #[test]
    fn off_by_default_and_outside_the_window() {
        let (p, plan) = kick();
        let cop = Some(Vector2::new(0.05, 0.02));
        let mut off = Stabilizer::new(&p.stabilizer);
        assert_eq!(off.correction(&plan, 1.0, cop, 0.002), Vector2::zeros());
        let mut on_params = p.stabilizer;
        on_params.use_center_of_pressure = true;
        let mut on = Stabilizer::new(&on_params);
        assert_eq!(on.correction(&plan, 0.5, cop, 0.002), Vector2::zeros());
        assert_eq!(on.correction(&plan, 1.0, None, 0.002), Vector2::zeros());
    }

    #[test]
    fn pid_acts_on_the_cop_error_inside_the_window() {
        let (p, plan) = kick();
        let mut params = p.stabilizer;
        params.use_center_of_pressure = true;
        params.pid_y = PidGains {
            p: 0.5,
            i: 0.0,
            d: 0.0,
        };
        let mut s = Stabilizer::new(&params);
        let trunk = plan.trunk(1.0).translation.vector;
        let cop = Vector2::new(trunk.x + 0.01, trunk.y - 0.02);
        let c = s.correction(&plan, 1.0, Some(cop), 0.002);
        assert!(
            (c.x - 0.2 * 0.01).abs() < 1e-12 && (c.y - 0.5 * -0.02).abs() < 1e-12,
            "{c:?}"
        );
        // Integral and derivative terms.
        let mut pid = Pid::new(PidGains {
            p: 0.0,
            i: 2.0,
            d: 1.0,
        });
        assert_eq!(pid.update(1.0, 0.5), 2.0 * 0.5);
        assert!((pid.update(2.0, 0.5) - (2.0 * 1.5 + (2.0 - 1.0) / 0.5)).abs() < 1e-12);
    }
}
