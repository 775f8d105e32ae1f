//! What a kick study writes and prints: the trials tables, the progress line and the closing summary.

use crate::tune::choice::{Check, MjxCheck, Trial};
use serde_json::Value;
use std::path::Path;

/// A CSV field, quoted where it must be.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The measures of a trial the tables list, in their order.
pub const MEASURES: [&str; 12] = [
    "ball_distance",
    "mean_ball_distance",
    "nominal_ball_distance",
    "instability",
    "direction_error",
    "end_direction_error",
    "fell",
    "fall_time",
    "pushed_falls",
    "draws",
    "max_tilt_deg",
    "duration",
];

/// The trials table (`trials.csv`; only the front's trials with `only_front`: `front.csv`).
pub fn trials_csv(
    trials: &[Trial],
    names: &[String],
    front: &[u64],
    chosen: Option<u64>,
    only_front: bool,
) -> String {
    let mut out = String::from("number,state,base,front,chosen");
    for m in MEASURES {
        out += &format!(",{m}");
    }
    for n in names {
        out += &format!(",{n}");
    }
    out += ",error\n";
    for t in trials {
        let on_front = front.contains(&t.number);
        if only_front && !on_front {
            continue;
        }
        out += &format!(
            "{},{},{},{},{}",
            t.number,
            t.state,
            t.base as u8,
            on_front as u8,
            (chosen == Some(t.number)) as u8
        );
        for m in MEASURES {
            let v = t.measures.as_ref().and_then(|x| x.get(m));
            out += &match v {
                Some(Value::Bool(b)) => format!(",{}", *b as u8),
                Some(Value::Number(x)) => format!(",{x}"),
                _ => ",".to_string(),
            };
        }
        for n in names {
            out += &t
                .params
                .get(n)
                .map(|v| format!(",{v}"))
                .unwrap_or_else(|| ",".into());
        }
        out += &format!(",{}\n", csv_field(t.error.as_deref().unwrap_or("")));
    }
    out
}

/// The progress line after a batch.
pub fn batch_message(trials: &[Trial], max_dir: f64) -> String {
    let standing: Vec<&Trial> = trials
        .iter()
        .filter(|t| t.objectives().is_some_and(|o| o[1] < 1.0))
        .collect();
    let best = standing
        .iter()
        .filter(|t| t.m("direction_error").is_some_and(|d| d <= max_dir))
        .filter_map(|t| t.m("ball_distance"))
        .fold(None, |a: Option<f64>, b| Some(a.map_or(b, |a| a.max(b))));
    let failed = trials.iter().filter(|t| t.state == "fail").count();
    match best {
        Some(b) => format!(
            "{} standing, {failed} rejected; farthest standing within {max_dir} deg: {b:.2} m",
            standing.len()
        ),
        None => format!("{} standing, {failed} rejected", standing.len()),
    }
}

/// What `tune-kick` prints at the end.
pub struct Outcome<'a> {
    /// The chosen trial and the rule that chose it.
    pub chosen: &'a Trial,
    /// Why it was chosen.
    pub rule: &'a str,
    /// The base parameters' trial.
    pub base: Option<&'a Trial>,
    /// The chosen kick checked again in MuJoCo C.
    pub check: &'a Check,
    /// Its check in the MJX env, if one ran.
    pub mjx: Option<&'a MjxCheck>,
    /// Trials replayed, rejected and on the front.
    pub counts: (usize, usize, usize),
    /// Whether the study stopped early.
    pub interrupted: bool,
    /// The study's wall time [s].
    pub study_s: f64,
    /// The run directory.
    pub out: &'a Path,
}

/// Prints the study's result and the files written.
pub fn print_summary(o: &Outcome) {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    let fell = |t: &Trial| {
        t.measures
            .as_ref()
            .and_then(|m| m.get("fell"))
            .map_or("-".to_string(), |v| v.to_string())
    };
    let (complete, failed, front) = o.counts;
    println!(
        "{complete} trials replayed, {failed} rejected, {front} on the Pareto front ({:.0} s{})",
        o.study_s,
        if o.interrupted { "; interrupted" } else { "" }
    );
    if let Some(b) = o.base {
        println!(
            "base parameters   ball {} m, direction error {} deg, fell {}",
            f(b.m("ball_distance")),
            f(b.m("direction_error")),
            fell(b)
        );
    }
    let c = o.chosen;
    println!(
        "chosen trial {}    ball {} m, direction error {} deg, instability {} ({})",
        c.number,
        f(c.m("ball_distance")),
        f(c.m("direction_error")),
        f(c.m("instability")),
        o.rule
    );
    let v = o.check;
    println!(
        "check (MuJoCo C)  nominal: fell {}, ball {} m; {} N {}pushes: {} of {} fell",
        v.nominal.fell,
        f(Some(v.nominal.ball_distance)),
        v.push.force,
        if v.push.mode == "thesis" {
            "thesis "
        } else {
            ""
        },
        v.push.falls,
        v.push.episodes
    );
    if let Some(m) = o.mjx {
        println!(
            "check (MJX env)   fell {}, ball {} m, direction error {} deg",
            m.fell,
            f(Some(m.ball_distance)),
            f(m.direction_error)
        );
    }
    println!(
        "wrote {0}/kick_params.toml and {0}/kick.toml (train --config {0}/kick.toml), front.png, front.csv, trials.csv, summary.json",
        o.out.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_with_commas_or_quotes_are_quoted() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("say \"no\""), "\"say \"\"no\"\"\"");
    }
}
