//! The evaluation's result as `jax_env.evaluation.evaluate` returns it (and `eval --json` writes it),
//! typed for what the orchestrator reads: the table of `eval`, the study tables. Keys the Rust side
//! does not read stay in the JSON that is written; absent ones read as "-".

use serde::Deserialize;

/// Mean, std, min and max over episodes (None where no episode counted).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Stats {
    /// Mean.
    pub mean: Option<f64>,
    /// Standard deviation.
    pub std: Option<f64>,
    /// Smallest.
    pub min: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

/// A training-curve milestone: the first step that reached it, or why there is none.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Milestone {
    /// The env step.
    pub step: Option<u64>,
    /// Why no step is given ("not reached", "no training curve", ...).
    pub note: Option<String>,
    /// Reward threshold (timesteps to reward).
    pub threshold: Option<f64>,
    /// Fraction of the demonstration's distance (steps to a kick).
    pub fraction: Option<f64>,
}

/// Time to stability over the episodes that did not fall.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Stability {
    /// Mean [s].
    pub mean: Option<f64>,
    /// "abs" or "thesis".
    pub rule: Option<String>,
    /// Episodes it is over.
    pub episodes: Option<u64>,
}

/// The ball's launch direction against the goal.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct LaunchDirection {
    /// |error| [deg] over the episodes that stood and moved the ball.
    pub abs_error_deg: Option<Stats>,
    /// Those episodes.
    pub episodes: u64,
    /// Ball travel below which an episode has no direction [m].
    pub min_distance: Option<f64>,
    /// The goal's direction [deg].
    pub goal_deg: Option<f64>,
}

/// The perturbations of perturbed episodes ([perturb]).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Perturbed {
    /// Largest ball offset [m].
    pub ball_offset_m: Option<f64>,
    /// Observation noise std.
    pub obs_noise: Option<f64>,
    /// Share of episodes with one step of latency.
    pub latency: Option<f64>,
    /// Largest thesis push [N].
    pub push_force: Option<f64>,
}

/// The push of a push test.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Push {
    /// Force [N].
    pub force: Option<f64>,
    /// "window" (every substep) or "thesis" (one substep per policy step).
    pub mode: Option<String>,
    /// Push window [s].
    pub window_s: Option<f64>,
    /// Impulse per episode [N s].
    pub impulse: Stats,
}

/// One evaluation (of a policy or of the demonstration).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Evaluation {
    /// Observation state, or "Demonstration".
    pub state: Option<String>,
    /// Action space.
    pub action: Option<String>,
    /// Episodes.
    pub episodes: u64,
    /// Seed of the draws.
    pub seed: Option<i64>,
    /// Ball distance [m].
    pub ball_distance: Stats,
    /// Share of episodes that fell.
    pub fall_rate: Option<f64>,
    /// Kick time of the falls [s].
    pub fall_time: Option<Stats>,
    /// Time to stability.
    pub time_to_stability: Stability,
    /// Launch direction.
    pub launch_direction: Option<LaunchDirection>,
    /// The kick's duration [s].
    pub kick_duration: Option<f64>,
    /// Timesteps to the thesis's reward threshold.
    pub timesteps_to_reward: Option<Milestone>,
    /// Steps to a kick.
    pub steps_to_kick: Option<Milestone>,
    /// Gaussian action noise std.
    pub action_noise: Option<f64>,
    /// The perturbations, for perturbed episodes.
    pub perturbed: Option<Perturbed>,
    /// The push, for a push test.
    pub push: Option<Push>,
    /// Episode reward.
    pub episode_reward: Stats,
    /// Episode length [policy steps].
    pub episode_length: Stats,
}
