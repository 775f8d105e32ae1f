//! A run's learning curve: the evaluation rows of its metrics.csv.

use anyhow::Result;
use std::path::Path;

/// metrics.csv columns of the kick's learning curves (episode sums of the env's end-of-episode
/// metrics over the deterministic evaluation episodes from kick time 0; jax_env/env/kick.py).
pub const BALL_COLUMN: &str = "eval/episode_final_ball_distance";
/// The fall rate column (mean of a 0/1 per episode).
pub const FALL_COLUMN: &str = "eval/episode_fell";
/// Time to stability of the standing episodes times their share (divide by 1 - fall rate).
pub const STABLE_COLUMN: &str = "eval/episode_stable_time_standing";
/// The standing kick: mean over the episodes of the ball distance, a fall counting 0 (what
/// train.export = "best" chooses on).
pub const STANDING_COLUMN: &str = "eval/episode_standing_ball_distance";
/// The episode reward column.
pub const REWARD_COLUMN: &str = "eval/episode_reward";

/// One evaluation row of metrics.csv: step, elapsed s, reward, ball distance, fall rate, time to
/// stability (None where the run's metrics lack the column or every episode fell).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalPoint {
    /// Environment steps.
    pub step: f64,
    /// Seconds since the run started.
    pub elapsed_s: f64,
    /// Mean episode reward.
    pub reward: f64,
    /// Mean final ball distance [m].
    pub ball: Option<f64>,
    /// Fall rate in [0, 1].
    pub fall: Option<f64>,
    /// Mean time to stability of the standing episodes [s].
    pub stable: Option<f64>,
    /// Mean standing ball distance [m] (a fall counts 0); absent in older runs.
    pub standing: Option<f64>,
}

/// The evaluation rows of a run's metrics.csv, in step order.
pub fn eval_points(path: &Path) -> Result<Vec<EvalPoint>> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (step, kind, elapsed, reward) = (
        col("step"),
        col("kind"),
        col("elapsed_s"),
        col(REWARD_COLUMN),
    );
    let (ball, fall, stable) = (col(BALL_COLUMN), col(FALL_COLUMN), col(STABLE_COLUMN));
    let standing = col(STANDING_COLUMN);
    let mut out = Vec::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let get = |c: Option<usize>| {
            c.and_then(|i| cells.get(i))
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|v| v.is_finite())
        };
        if kind.and_then(|i| cells.get(i)).copied() != Some("eval") {
            continue;
        }
        let (Some(s), Some(r)) = (get(step), get(reward)) else {
            continue;
        };
        let f = get(fall);
        let st = match (get(stable), f) {
            (Some(v), Some(f)) if f < 1.0 - 1e-9 => Some(v / (1.0 - f)),
            _ => None,
        };
        out.push(EvalPoint {
            step: s,
            elapsed_s: get(elapsed).unwrap_or(f64::NAN),
            reward: r,
            ball: get(ball),
            fall: f,
            stable: st,
            standing: get(standing),
        });
    }
    out.sort_by(|a, b| a.step.total_cmp(&b.step));
    Ok(out)
}
