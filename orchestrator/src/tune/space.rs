//! The search space of a kick study and the planning of a trial's kick: the space file (the base
//! parameters and the ranges searched) and the engine call that turns a trial's values into a
//! reference, or into the reason it cannot be planned.

use crate::config::project_path;
use anyhow::{bail, Context, Result};
use kick_engine::engine::KickGoal;
use kick_engine::model::RobotModel;
use kick_engine::params::KickParams;
use kick_engine::reference::{generate, ReferenceTrajectory, SamplingOptions};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The search-space file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Space {
    /// The base kick-parameter file (its values are the first trial's).
    pub base: String,
    /// The longest kick a trial may plan [s].
    pub max_duration: f64,
    /// Trials TPE samples at random before it models (default 32).
    #[serde(default)]
    pub startup_trials: Option<usize>,
    /// The searched parameters and their [low, high] ranges.
    pub search: BTreeMap<String, [f64; 2]>,
}

/// The goal parameter a space may search besides the engine's.
pub const GOAL_SPEED: &str = "speed";

/// The space file at `path`, checked, with its base parameters and its text (for the digest).
pub fn load_space(path: &Path) -> Result<(Space, KickParams, String)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read search space {}", path.display()))?;
    let space: Space = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("search space {}: {}", path.display(), e.message()))?;
    let base = KickParams::load(project_path(&space.base))
        .with_context(|| format!("search space {}: base parameters", path.display()))?;
    let known = KickParams::numeric_names();
    if space.search.is_empty() {
        bail!(
            "search space {}: [search] lists no parameter",
            path.display()
        );
    }
    for (name, [lo, hi]) in &space.search {
        if name != GOAL_SPEED && !known.contains(name) {
            bail!(
                "search space {}: '{name}' is not a numeric kick parameter (known: {}, and {GOAL_SPEED})",
                path.display(),
                known.join(", ")
            );
        }
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            bail!(
                "search space {}: {name} = [{lo}, {hi}] must be two finite numbers, low < high",
                path.display()
            );
        }
    }
    if !(space.max_duration.is_finite() && space.max_duration > 0.0) {
        bail!(
            "search space {}: max_duration = {} must be a positive number of seconds",
            path.display(),
            space.max_duration
        );
    }
    Ok((space, base, text))
}

/// A trial's kick: parameters and goal from the sampled values.
pub fn trial_kick(
    base: &KickParams,
    goal: &KickGoal,
    values: &BTreeMap<String, f64>,
) -> Result<(KickParams, KickGoal)> {
    let mut goal = *goal;
    let mut engine = Vec::new();
    for (k, v) in values {
        if k == GOAL_SPEED {
            goal.speed = *v;
        } else {
            engine.push((k.clone(), *v));
        }
    }
    Ok((base.with_values(&engine)?, goal))
}

/// Everything needed to plan a trial's reference.
pub struct Planner {
    /// The robot the engine plans for.
    pub model: RobotModel,
    /// The reference's sampling.
    pub opts: SamplingOptions,
    /// The parameters a trial's values replace.
    pub base: KickParams,
    /// The goal a trial's speed replaces.
    pub goal: KickGoal,
    /// The space's max_duration [s].
    pub max_duration: f64,
}

impl Planner {
    /// The reference of a trial's values, or why the engine (or the duration limit) rejects them.
    pub fn plan(&self, values: &BTreeMap<String, f64>) -> Result<ReferenceTrajectory> {
        let (params, goal) = trial_kick(&self.base, &self.goal, values)?;
        let duration: f64 = params.phase_durations().iter().sum();
        if duration > self.max_duration + 1e-9 {
            bail!(
                "the kick lasts {duration:.3} s, longer than max_duration {} s",
                self.max_duration
            );
        }
        Ok(generate(&self.model, &params, &goal, &self.opts)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trial_values_reach_the_engine_parameters_and_the_goal() {
        let base = KickParams::thesis();
        let goal = KickGoal::thesis();
        let values: BTreeMap<String, f64> =
            [("kick_time".to_string(), 0.2), ("speed".to_string(), 1.5)].into();
        let (p, g) = trial_kick(&base, &goal, &values).unwrap();
        assert_eq!((p.kick_time, g.speed), (0.2, 1.5));
        assert_eq!(p.foot_rise, base.foot_rise);
        assert_eq!(g.ball, goal.ball);
    }
}
