//! The evaluation's result as `jax_env.evaluation.evaluate` returns it (and `eval --json` writes it),
//! typed for what the orchestrator reads, and the tables `eval` prints of it and of a push sweep. Keys
//! the Rust side does not read stay in the JSON that is written; absent ones read as "-".

use crate::sweep::{sweep_curves, Sweep};
use serde::Deserialize;
use serde_json::Value;

/// How `jax_env.bridge.evaluate` runs the episodes (its keyword arguments).
#[derive(Debug, Clone, serde::Serialize)]
pub struct EvaluateOptions {
    /// Seed of the push and perturbation draws.
    pub seed: u64,
    /// Push force [N], or none.
    pub push: Option<f64>,
    /// "window" (every substep of 1/3 s) or "thesis" (one substep per policy step).
    pub push_mode: &'static str,
    /// "abs" or "thesis".
    pub stable_rule: &'static str,
    /// Episode reward whose first training step is reported.
    pub reward_threshold: f64,
    /// Perturbed episodes ([perturb]).
    pub perturbed: bool,
    /// Gaussian noise on every action, in action units.
    pub action_noise: f64,
}

impl EvaluateOptions {
    /// Unpushed, unnoised episodes with the default rules.
    pub fn plain(seed: u64, perturbed: bool) -> EvaluateOptions {
        EvaluateOptions {
            seed,
            push: None,
            push_mode: "window",
            stable_rule: "abs",
            reward_threshold: 35.0,
            perturbed,
            action_noise: 0.0,
        }
    }

    /// The keyword arguments of the Python call.
    pub fn kwargs(&self) -> serde_json::Map<String, Value> {
        match serde_json::to_value(self) {
            Ok(Value::Object(m)) => m,
            _ => unreachable!("a struct serialises to an object"),
        }
    }
}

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
    /// Each episode's figures.
    pub per_episode: PerEpisode,
    /// The physics the episodes ran in (set by `eval`), e.g. "MuJoCo C, Newton 100 / 50".
    pub physics: Option<String>,
}

/// Each episode's figures of an evaluation.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct PerEpisode {
    /// Ball distance [m].
    pub ball_distance: Vec<f64>,
    /// 1 where the robot fell.
    pub fallen: Vec<f64>,
}

impl Evaluation {
    /// The mean ball distance of the kicks the robot survived (a fall counts 0): the export rule's
    /// score; from the mean distance and the fall rate where the episodes are not listed.
    pub fn standing_ball(&self) -> Option<f64> {
        let p = &self.per_episode;
        if !p.ball_distance.is_empty() && p.ball_distance.len() == p.fallen.len() {
            let sum: f64 = p
                .ball_distance
                .iter()
                .zip(&p.fallen)
                .map(|(b, f)| if *f > 0.0 { 0.0 } else { *b })
                .sum();
            return Some(sum / p.ball_distance.len() as f64);
        }
        Some(self.ball_distance.mean? * (1.0 - self.fall_rate?))
    }
}

/// A training run's final evaluation (`eval.json`, and `eval` in its summary.json): the policy and the
/// demonstration over the same episodes.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct RunEvaluation {
    /// The trained policy.
    pub policy: Evaluation,
    /// The demonstration replay.
    pub demonstration: Evaluation,
}

/// A JSON file read as `T` (None when it is missing or not a `T`).
pub fn read<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Option<T> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

fn episodes(n: u64) -> &'static str {
    if n == 1 {
        "episode"
    } else {
        "episodes"
    }
}

/// The result as a table shaped like the thesis's Table 5.1, with notes on falls, push and rules.
pub fn format_table(r: &Value) -> String {
    match serde_json::from_value::<Evaluation>(r.clone()) {
        Ok(e) => table(&e),
        Err(e) => format!("(the evaluation result is malformed: {e})"),
    }
}

fn milestone(m: &Milestone) -> String {
    match (m.step, &m.note) {
        (Some(s), _) => s.to_string(),
        (None, Some(n)) => n.clone(),
        (None, None) => "-".into(),
    }
}

fn table(r: &Evaluation) -> String {
    let state = r.state.as_deref().unwrap_or("?");
    let action = r.action.as_deref().unwrap_or("");
    let tts = num(r.time_to_stability.mean, 3);
    let d = &r.ball_distance;
    let dist = format!(
        "{} ± {} [{}, {}]",
        num(d.mean, 3),
        num(d.std, 3),
        num(d.min, 3),
        num(d.max, 3)
    );
    let fallen = format!("{:.0} %", r.fall_rate.unwrap_or(f64::NAN) * 100.0);
    let steps = r
        .timesteps_to_reward
        .as_ref()
        .map(milestone)
        .unwrap_or_default();
    let threshold = r
        .timesteps_to_reward
        .as_ref()
        .and_then(|t| t.threshold)
        .unwrap_or(35.0);
    let kick = r.steps_to_kick.as_ref().map(milestone);
    let head = [
        "State".to_string(),
        "Action".into(),
        "Time to stability [s]".into(),
        "Distance [m] (mean ± std [min, max])".into(),
        "Fallen".into(),
        format!("Timesteps (r = {threshold}, thesis criterion)"),
    ];
    let row = [
        state.to_string(),
        action.to_string(),
        tts,
        dist,
        fallen,
        steps,
    ];
    let (mut head, mut row) = (head.to_vec(), row.to_vec());
    if let Some(k) = kick {
        head.push(format!(
            "Steps to a kick (>= {:.0} % of the demonstration's distance, no fall)",
            r.steps_to_kick
                .as_ref()
                .and_then(|k| k.fraction)
                .unwrap_or(0.8)
                * 100.0
        ));
        row.push(k);
    }
    let mut out = String::new();
    for line in [&head, &row] {
        let cells: Vec<String> = line
            .iter()
            .zip(&head)
            .zip(&row)
            .map(|((c, h), v)| {
                let w = h.chars().count().max(v.chars().count());
                format!("{c}{}", " ".repeat(w - c.chars().count()))
            })
            .collect();
        out += cells.join("   ").trim_end();
        out.push('\n');
    }
    let n = r.episodes;
    let kick = r.kick_duration.unwrap_or(f64::NAN);
    if let Some(ft) = &r.fall_time {
        let falls = (r.fall_rate.unwrap_or(0.0) * n as f64).round() as u64;
        let (lo, hi) = (num(ft.min, 2), num(ft.max, 2));
        let when = if lo == hi {
            format!("at {lo} s")
        } else {
            format!("between {lo} s and {hi} s")
        };
        out += &format!(
            "falls: {falls} of {n} {}, {when} of kick time (the kick itself ends at {kick:.2} s)\n",
            episodes(n)
        );
    }
    if let Some((l, e)) = r
        .launch_direction
        .as_ref()
        .and_then(|l| Some((l, l.abs_error_deg.as_ref()?)))
    {
        out += &format!(
            "launch direction: {} ± {} deg off the goal ({} deg) on average, at most {} deg, over the {} of {n} {} that stood and whose ball moved more than {} m\n",
            num(e.mean, 2),
            num(e.std, 2),
            num(l.goal_deg, 1),
            num(e.max, 2),
            l.episodes,
            episodes(n),
            num(l.min_distance, 2)
        );
    }
    let t = &r.time_to_stability;
    let rule = match t.rule.as_deref() {
        Some("thesis") => "signed w_i > 0.1 rad/s, plus 1/30 s, as the thesis code",
        _ => "|w_i| > 0.1 rad/s",
    };
    out += &format!(
        "time to stability: last step with a trunk angular velocity {rule}; over the {} of {n} {} that did not fall\n",
        t.episodes.unwrap_or(0),
        episodes(n)
    );
    let seed = r.seed.map_or("-".to_string(), |s| s.to_string());
    if let Some(sd) = r.action_noise.filter(|v| *v > 0.0) {
        out += &format!(
            "action noise: Gaussian, std {} (action units) on every action (seed {})\n",
            num(Some(sd), 3),
            seed
        );
    }
    if let Some(p) = &r.perturbed {
        out += &format!(
            "perturbed episodes (seed {}): ball start moved by up to {} m, observation noise std {}, latency in {} % of the episodes, a thesis push of up to {} N\n",
            seed,
            num(p.ball_offset_m, 3),
            num(p.obs_noise, 3),
            num(p.latency.map(|l| l * 100.0), 0),
            num(p.push_force, 1),
        );
    }
    match &r.push {
        Some(p) => {
            let how = if p.mode.as_deref() == Some("thesis") {
                "on one physics substep per policy step (the thesis code)"
            } else {
                "on every physics substep"
            };
            out += &format!(
                "push: {} N at a random time and direction, for {} s {how}: impulse {} N s per episode (seed {})\n",
                num(p.force, 1),
                num(p.window_s, 3),
                num(p.impulse.mean, 2),
                seed
            );
        }
        None if r.perturbed.is_some() || r.action_noise.unwrap_or(0.0) > 0.0 => {}
        None if n > 1 => {
            out += &format!(
                "no push: the {n} episodes are deterministic and identical (use --push F for the thesis push test)\n"
            )
        }
        None => out += "no push: a deterministic episode (use --push F for the thesis push test)\n",
    }
    out += &format!(
        "episode reward {} ± {}, episode length {} steps",
        num(r.episode_reward.mean, 2),
        num(r.episode_reward.std, 2),
        num(r.episode_length.mean, 1)
    );
    out
}

/// The sweep as a table: one row per force, fall rate and ball distance per curve.
pub fn format_sweep(s: &Sweep) -> String {
    let curves = sweep_curves(s);
    let mut out = format!("{:>9}", "force [N]");
    for c in &curves {
        out += &format!(" | {:>30}", c.name);
    }
    out += "\n";
    out += &format!("{:>9}", "");
    for _ in &curves {
        out += &format!(" | {:>30}", "fell [%]   ball [m] (std)");
    }
    out += "\n";
    let n = curves.first().map(|c| c.fall.len()).unwrap_or(0);
    for i in 0..n {
        out += &format!("{:>9.1}", curves[0].fall[i].0);
        for c in &curves {
            let (_, p, _) = c.fall[i];
            let (_, b, s) = c.ball[i];
            out += &format!(" | {:>9.0} {:>12.3} ({:.3})", p * 100.0, b, s);
        }
        out += "\n";
    }
    out += &format!(
        "{} episodes per force and curve, the same push times and directions for every force (seed {}); \
         sustained: the force on every physics substep for {:.3} s; thesis: on one substep per policy step",
        s.episodes.map_or("-".into(), |v| v.to_string()),
        s.seed.map_or("-".into(), |v| v.to_string()),
        s.window_s.unwrap_or(f64::NAN)
    );
    out
}

/// Where a sweep goes without --out: into the policy's own run directory when `orchestrator train`
/// made it (marked as a train run), else runs/push-<folder of the policy> (a shipped policy's folder
/// under policies/ stays as it shipped), or runs/push-demonstration for the demonstration alone.

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::parse_sweep;

    #[test]
    fn the_python_evaluation_result_reads_typed_and_a_malformed_one_says_so() {
        // A result as jax_env.evaluation.evaluate writes it: the shipped headline's evaluation.
        let path =
            crate::paths::project_root().join("policies/residual-kick-comprehensive-cpu/eval.json");
        let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let e: Evaluation = serde_json::from_value(v["policy"].clone()).unwrap();
        assert_eq!(e.episodes, 64);
        assert!(e.ball_distance.mean.unwrap() > 1.5 && e.perturbed.is_some());
        let l = e.launch_direction.as_ref().unwrap();
        assert!(l.abs_error_deg.as_ref().unwrap().mean.unwrap() > 0.0 && l.episodes > 0);
        let t = format_table(&v["policy"]);
        assert!(
            t.contains("perturbed episodes") && t.contains("launch direction:"),
            "{t}"
        );
        let bad = serde_json::json!({"episodes": "four", "ball_distance": {"mean": 1.0}});
        assert!(
            format_table(&bad).contains("malformed"),
            "{}",
            format_table(&bad)
        );
    }

    #[test]
    fn table_has_the_thesis_columns_and_notes() {
        let r = serde_json::json!({
            "state": "GyroState", "action": "Joint", "episodes": 4, "seed": 1,
            "time_to_stability": {"mean": 2.5, "rule": "abs", "episodes": 3},
            "ball_distance": {"mean": 0.3123, "std": 0.01, "min": 0.3, "max": 0.33},
            "fall_rate": 0.25, "fall_time": {"min": 2.0, "max": 2.0}, "kick_duration": 1.64,
            "timesteps_to_reward": {"threshold": 35.0, "step": 1050000, "note": null},
            "push": {"force": 50.0, "mode": "thesis", "window_s": 0.3333, "impulse": {"mean": 2.08}},
            "episode_reward": {"mean": 40.0, "std": 1.0}, "episode_length": {"mean": 80.0},
        });
        let t = format_table(&r);
        let mut lines = t.lines();
        let head = lines.next().unwrap();
        for col in [
            "State",
            "Action",
            "Time to stability",
            "Distance",
            "Fallen",
            "Timesteps (r = 35, thesis criterion)",
        ] {
            assert!(head.contains(col), "{head}");
        }
        let row = lines.next().unwrap();
        for cell in [
            "GyroState",
            "Joint",
            "2.500",
            "0.312 ± 0.010 [0.300, 0.330]",
            "25 %",
            "1050000",
        ] {
            assert!(row.contains(cell), "{row}");
        }
        assert!(
            !head.contains("Steps to a kick"),
            "no steps_to_kick entry: no column\n{head}"
        );
        let mut with_kick = r.clone();
        with_kick["steps_to_kick"] =
            serde_json::json!({"fraction": 0.8, "step": 2457600, "note": null});
        let t2 = format_table(&with_kick);
        assert!(
            t2.lines()
                .next()
                .unwrap()
                .contains("Steps to a kick (>= 80 %"),
            "{t2}"
        );
        assert!(
            t2.lines().nth(1).unwrap().trim_end().ends_with("2457600"),
            "{t2}"
        );
        with_kick["steps_to_kick"] =
            serde_json::json!({"fraction": 0.8, "step": null, "note": "not reached"});
        assert!(format_table(&with_kick)
            .lines()
            .nth(1)
            .unwrap()
            .ends_with("not reached"));
        assert!(t.contains("falls: 1 of 4 episodes, at 2.00 s"), "{t}");
        assert!(t.contains("over the 3 of 4 episodes"), "{t}");
        assert!(t.contains("one physics substep per policy step"), "{t}");
        let mut demo = r.clone();
        demo["state"] = "Demonstration".into();
        demo["timesteps_to_reward"] = Value::Null;
        demo["time_to_stability"]["mean"] = Value::Null;
        demo["push"] = Value::Null;
        let t = format_table(&demo);
        assert!(t.lines().nth(1).unwrap().contains(" - "), "{t}");
        assert!(t.contains("identical"), "{t}");
        let mut never = r.clone();
        never["timesteps_to_reward"] =
            serde_json::json!({"threshold": 35.0, "step": null, "note": "not reached"});
        assert!(format_table(&never).contains("not reached"));
    }

    #[test]
    fn sweeps_parse_and_print_one_row_per_force() {
        let f = parse_sweep("0:250:25").unwrap().0;
        assert_eq!(f.len(), 11);
        assert_eq!((f[0], f[10]), (0.0, 250.0));
        assert_eq!(parse_sweep("0:10:3").unwrap().0, vec![0.0, 3.0, 6.0, 9.0]);
        assert_eq!(parse_sweep("5:5:1").unwrap().0, vec![5.0]);
        assert_eq!(parse_sweep("0:63:1").unwrap().0.len(), 64);
        for huge in ["0:64:1", "0:1e30:1", "0:1:1e-300"] {
            assert!(
                parse_sweep(huge).unwrap_err().contains("at most 64"),
                "{huge}"
            );
        }
        let r = serde_json::json!({
            "forces": [0.0, 50.0], "episodes": 3, "seed": 2, "window_s": 0.3333,
            "curves": {
                "policy": {"window": {"fall_rate": [0.0, 1.0 / 3.0], "fall_rate_se": [0.0, 0.27],
                                      "ball_distance_mean": [1.1, 0.8], "ball_distance_std": [0.0, 0.1]}},
                "demonstration": {"window": {"fall_rate": [0.0, 1.0], "fall_rate_se": [0.0, 0.0],
                                             "ball_distance_mean": [0.9, 0.2], "ball_distance_std": [0.0, 0.05]}},
            }
        });
        let r: Sweep = serde_json::from_value(r).unwrap();
        let curves = sweep_curves(&r);
        assert_eq!(curves.len(), 2, "no thesis-mode entries: two curves");
        assert_eq!(curves[0].name, "policy, sustained push");
        assert!(!curves[0].dashed && curves[1].dashed);
        assert_eq!(curves[1].fall[1], (50.0, 1.0, 0.0));
        assert_eq!(curves[0].ball[1], (50.0, 0.8, 0.1));
        let t = format_sweep(&r);
        let rows: Vec<&str> = t.lines().collect();
        assert!(
            rows[2].trim_start().starts_with("0.0") && rows[3].trim_start().starts_with("50.0"),
            "{t}"
        );
        assert!(
            rows[3].contains("33") && rows[3].contains("0.800 (0.100)") && rows[3].contains("100"),
            "{t}"
        );
        assert!(t.contains("3 episodes per force"), "{t}");
    }
}
