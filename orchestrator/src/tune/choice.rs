//! How a kick study chooses: the trials as the study reports them, the Pareto front of (ball distance,
//! instability, direction error), the ranking rule with its reasons, the push screening's reorder and
//! the pick among the MJX checks of the leading candidates; and the typed results of those checks.

use crate::plot::TrialPoint;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

/// One finished or failed trial as the study reports it (`TuneStudy.trials` of
/// jax_env.evaluation.tuning).
#[derive(Debug, Clone, Deserialize)]
pub struct Trial {
    /// Optuna's trial number.
    pub number: u64,
    /// "complete", "fail" (rejected before the physics, see `error`) or "running".
    pub state: String,
    /// Whether this trial holds the space's base parameters.
    #[serde(default)]
    pub base: bool,
    /// Why the engine or the IK rejected the trial.
    #[serde(default)]
    pub error: Option<String>,
    /// The sampled values, by parameter name.
    #[serde(default)]
    pub params: BTreeMap<String, f64>,
    /// The replay's measures of a complete trial (the study's `MEASURES`; written to the tables as
    /// they come).
    #[serde(default)]
    pub measures: Option<serde_json::Map<String, Value>>,
}

/// A trial the study asks for: its number and values.
#[derive(Debug, Clone, Deserialize)]
pub struct Asked {
    /// Optuna's trial number.
    pub number: u64,
    /// The values to plan.
    pub params: BTreeMap<String, f64>,
}

/// A candidate's demonstration in the MJX env of training (`mjx_check` of jax_env.evaluation.tuning).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MjxCheck {
    /// Whether the robot fell.
    pub fell: bool,
    /// Ball distance from its start [m].
    pub ball_distance: f64,
    /// Launch direction error [deg]; None when the ball never got far enough to have one.
    pub direction_error: Option<f64>,
    /// Kick time of the fall [s].
    #[serde(default)]
    pub fall_time: Option<f64>,
    /// The trial it checks (set here).
    #[serde(default)]
    pub number: Option<u64>,
}

/// The nominal replay of a kick check in MuJoCo C.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NominalCheck {
    /// Whether the robot fell.
    pub fell: bool,
    /// Kick time of the fall [s].
    pub fall_time: Option<f64>,
    /// Ball distance from its start [m].
    pub ball_distance: f64,
    /// Launch direction error [deg].
    pub direction_error: Option<f64>,
    /// Direction error of the ball's final displacement [deg].
    pub end_direction_error: Option<f64>,
    /// Largest trunk tilt before any fall [deg].
    pub max_tilt_deg: f64,
}

/// The pushed replays of a kick check in MuJoCo C.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PushCheck {
    /// Push force [N].
    pub force: f64,
    /// "window" or "thesis".
    pub mode: String,
    /// Pushed replays.
    pub episodes: u64,
    /// Of which fell.
    pub falls: u64,
}

/// A kick checked again in MuJoCo C (`TuneStudy.verify`): the nominal replay and pushed ones.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Check {
    /// The replay without a push.
    pub nominal: NominalCheck,
    /// The pushed replays.
    pub push: PushCheck,
}

impl Check {
    /// Falls over the nominal and the pushed replays.
    pub fn falls(&self) -> usize {
        self.push.falls as usize + usize::from(self.nominal.fell)
    }
}

impl Trial {
    /// A numeric measure of a complete trial.
    pub fn m(&self, key: &str) -> Option<f64> {
        self.measures.as_ref().and_then(|m| m.get(key)?.as_f64())
    }

    /// (ball distance, instability, direction error) of a complete trial.
    pub fn objectives(&self) -> Option<[f64; 3]> {
        Some([
            self.m("ball_distance")?,
            self.m("instability")?,
            self.m("direction_error")?,
        ])
    }

    /// The trial as a point of the front plot.
    pub fn point(&self, front: bool) -> Option<TrialPoint> {
        let [ball, instability, direction_error] = self.objectives()?;
        Some(TrialPoint {
            ball,
            instability,
            direction_error,
            front,
        })
    }
}

/// Whether objectives `a` dominate `b` (ball maximised, the other two minimised).
pub fn dominates(a: &[f64; 3], b: &[f64; 3]) -> bool {
    let no_worse = a[0] >= b[0] && a[1] <= b[1] && a[2] <= b[2];
    let better = a[0] > b[0] || a[1] < b[1] || a[2] < b[2];
    no_worse && better
}

/// Numbers of the trials on the Pareto front.
pub fn pareto_front(trials: &[Trial]) -> Vec<u64> {
    let objs: Vec<(u64, [f64; 3])> = trials
        .iter()
        .filter_map(|t| t.objectives().map(|o| (t.number, o)))
        .collect();
    objs.iter()
        .filter(|(_, o)| !objs.iter().any(|(_, p)| dominates(p, o)))
        .map(|(n, _)| *n)
        .collect()
}

/// Every complete trial in the order the choice prefers them, each with the rule that placed it:
/// first the trials that stood in every draw, launched the ball within `max_dir` degrees and reached
/// `min_ball`, steadiest first; then the other standing ones within `max_dir`, farthest first; then
/// the rest, steadiest first.
pub fn ranked(trials: &[Trial], max_dir: f64, min_ball: f64) -> Vec<(u64, String)> {
    let cmp = |a: f64, b: f64| a.partial_cmp(&b).unwrap_or(std::cmp::Ordering::Equal);
    let mut groups: [Vec<(u64, [f64; 3])>; 3] = Default::default();
    for t in trials {
        if let Some(o) = t.objectives() {
            let ok = o[1] < 1.0 && o[2] <= max_dir;
            let g = match (ok, o[0] >= min_ball) {
                (true, true) => 0,
                (true, false) => 1,
                _ => 2,
            };
            groups[g].push((t.number, o));
        }
    }
    groups[0].sort_by(|a, b| cmp(a.1[1], b.1[1]));
    groups[1].sort_by(|a, b| cmp(b.1[0], a.1[0]));
    groups[2].sort_by(|a, b| cmp(a.1[1], b.1[1]));
    let rules = [
        format!("the steadiest kick that stood in every draw, launched within {max_dir} deg and kicked >= {min_ball} m"),
        format!("no standing kick within {max_dir} deg reached {min_ball} m: the farthest standing one within {max_dir} deg"),
        format!("no trial stood in every draw within {max_dir} deg: the steadiest trial"),
    ];
    groups
        .iter()
        .zip(rules)
        .flat_map(|(g, r)| g.iter().map(move |(n, _)| (*n, r.clone())))
        .collect()
}

/// `order` with its first `screened.len()` entries sorted by their falls in the push screening
/// (fewest first) within each of [`ranked`]'s groups (a kick that stood in the study's draws stays
/// ahead of one that did not; ties keep the ranked order); the rest follow unchanged. `screened`
/// holds (trial number, falls) for a prefix of `order`.
pub fn rerank_by_screening(
    order: &[(u64, String)],
    screened: &[(u64, usize)],
    pushes: usize,
) -> Vec<(u64, String)> {
    let k = screened.len().min(order.len());
    let falls = |n: u64| {
        screened
            .iter()
            .find(|s| s.0 == n)
            .map_or(usize::MAX, |s| s.1)
    };
    // A group is the run of entries with the same rule; its key is where it starts.
    let group = |r: &String| order.iter().position(|o| &o.1 == r).unwrap_or(0);
    let mut head: Vec<(u64, String)> = order[..k].to_vec();
    head.sort_by_key(|(n, r)| (group(r), falls(*n))); // stable: ties stay in ranked order
    for (n, r) in head.iter_mut() {
        *r = format!(
            "{r}; the {k} best so ranked screened with {pushes} pushes each, fewest falls first (this one: {} fell)",
            falls(*n)
        );
    }
    head.extend(order[k..].iter().cloned());
    head
}

/// The trial the choice prefers (the first of [`ranked`]).
#[cfg(test)]
pub fn choose(trials: &[Trial], max_dir: f64, min_ball: f64) -> Option<(u64, String)> {
    ranked(trials, max_dir, min_ball).into_iter().next()
}

/// Among the MJX checks of the leading candidates (in ranked order), the index to keep: the first
/// that stood in the MJX env, launched within `max_dir` and reached `min_ball` there; else the
/// farthest that stood within `max_dir`; else the first candidate.
pub fn pick_by_mjx(checks: &[MjxCheck], max_dir: f64, min_ball: f64) -> (usize, &'static str) {
    let good = |c: &MjxCheck| !c.fell && c.direction_error.is_some_and(|d| d <= max_dir);
    let ball = |c: &MjxCheck| c.ball_distance;
    if let Some(i) = checks.iter().position(|c| good(c) && ball(c) >= min_ball) {
        return (i, "the first candidate that also did so in the MJX env");
    }
    let best = checks
        .iter()
        .enumerate()
        .filter(|(_, c)| good(c))
        .max_by(|a, b| {
            ball(a.1)
                .partial_cmp(&ball(b.1))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
    match best {
        Some((i, _)) => (
            i,
            "the candidate that kicked farthest standing in the MJX env",
        ),
        None => (
            0,
            "no candidate stood within the direction error in the MJX env: the first",
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn trial(number: u64, ball: f64, instability: f64, dir: f64) -> Trial {
        let measures =
            json!({"ball_distance": ball, "instability": instability, "direction_error": dir});
        Trial {
            number,
            state: "complete".into(),
            base: false,
            error: None,
            params: BTreeMap::new(),
            measures: measures.as_object().cloned(),
        }
    }

    #[test]
    fn the_front_keeps_exactly_the_non_dominated_trials() {
        let ts = vec![
            trial(0, 1.0, 0.5, 3.0),
            trial(1, 0.8, 0.6, 4.0), // dominated by 0
            trial(2, 1.2, 2.1, 1.0), // farther and straighter, falls: on the front
            trial(3, 0.5, 0.1, 10.0),
            trial(4, 1.0, 0.5, 3.0), // equal to 0: neither dominates
            Trial {
                state: "fail".into(),
                measures: None,
                ..trial(5, 9.0, 0.0, 0.0)
            },
        ];
        let mut f = pareto_front(&ts);
        f.sort();
        assert_eq!(f, vec![0, 2, 3, 4]);
    }

    #[test]
    fn the_choice_prefers_standing_straight_far_kicks_then_relaxes() {
        let ts = vec![
            trial(0, 1.3, 1.2, 1.0), // falls
            trial(1, 1.1, 0.4, 2.0),
            trial(2, 1.05, 0.2, 4.0), // steadiest of the standing >= 1 m within 5 deg
            trial(3, 1.5, 0.1, 9.0),  // too crooked
            trial(4, 0.7, 0.05, 1.0),
        ];
        assert_eq!(choose(&ts, 5.0, 1.0).unwrap().0, 2);
        // Nobody reaches 2 m: the farthest standing kick within 5 deg.
        assert_eq!(choose(&ts, 5.0, 2.0).unwrap().0, 1);
        // Nothing stands within 0.5 deg: the steadiest trial overall.
        assert_eq!(choose(&ts, 0.5, 1.0).unwrap().0, 4);
        assert!(choose(&[], 5.0, 1.0).is_none());
    }

    #[test]
    fn the_mjx_replays_decide_among_the_candidates() {
        let c = |fell: bool, ball: f64, dir: f64| MjxCheck {
            fell,
            ball_distance: ball,
            direction_error: Some(dir),
            fall_time: None,
            number: None,
        };
        // The first candidate falls in MJX, the second kicks 1.1 m straight: the second.
        let checks = [c(true, 1.5, 1.0), c(false, 1.1, 2.0), c(false, 1.3, 3.0)];
        assert_eq!(pick_by_mjx(&checks, 5.0, 1.0).0, 1);
        // Nobody reaches 2 m: the farthest standing straight one.
        assert_eq!(pick_by_mjx(&checks, 5.0, 2.0).0, 2);
        // A crooked kick does not count; none left: the first.
        assert_eq!(
            pick_by_mjx(&[c(false, 1.2, 9.0), c(true, 1.0, 1.0)], 5.0, 1.0).0,
            0
        );
        // No launch at all (direction null) does not count either.
        let none = MjxCheck {
            direction_error: None,
            ..c(false, 0.0, 0.0)
        };
        assert_eq!(pick_by_mjx(&[c(true, 0.5, 1.0), none], 5.0, 1.0).0, 0);
    }

    #[test]
    fn the_push_screening_reorders_only_the_screened_candidates() {
        let order: Vec<(u64, String)> = [7, 3, 9, 1, 5].iter().map(|n| (*n, "r".into())).collect();
        // 7 fell 4 times, 3 once, 9 once (ties keep the ranked order: 3 before 9); 1 and 5 unscreened.
        let out = rerank_by_screening(&order, &[(7, 4), (3, 1), (9, 1)], 20);
        let numbers: Vec<u64> = out.iter().map(|o| o.0).collect();
        assert_eq!(numbers, vec![3, 9, 7, 1, 5]);
        assert!(
            out[0].1.contains("the 3 best") && out[0].1.contains("this one: 1 fell"),
            "{}",
            out[0].1
        );
        assert!(out[2].1.contains("this one: 4 fell"), "{}", out[2].1);
        assert_eq!(out[3].1, "r");
        // No screening: the order as it was.
        assert_eq!(rerank_by_screening(&order, &[], 20), order);
        // A kick of a later group (it fell in the study's draws) stays behind, however few screening
        // falls it has.
        let mixed: Vec<(u64, String)> = vec![(1, "a".into()), (2, "a".into()), (3, "b".into())];
        let out = rerank_by_screening(&mixed, &[(1, 5), (2, 3), (3, 0)], 20);
        assert_eq!(out.iter().map(|o| o.0).collect::<Vec<_>>(), vec![2, 1, 3]);
    }
}
