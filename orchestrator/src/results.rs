//! The thesis's experiments as tables: a finished grid study (`orchestrator study` with a
//! `[results]` table, e.g. configs/studies/ablation.toml) becomes Table 5.1 (time to stability, ball
//! distance, falls, timesteps to reward 35, a measured stand-in for the visual examination; mean ±
//! std over the seeds of each state x action row, in converged MuJoCo C, beside the thesis's values),
//! the learning curves of every row in one figure, and Figure 5.2 (push curves of the three best rows
//! and the demonstration).
//!
//! Everything here reads the study's own files (each run's trials.json and metrics.csv, the
//! demonstration's trials, the push sweeps' push.json), so the report regenerates from them alone
//! (`study --report-only`). The evaluations themselves are `orchestrator eval` processes, which
//! `cmd::study` starts; this module only says which ones are missing.

use crate::curves::{eval_points, EvalPoint};
use crate::evaluation::Evaluation;
use crate::study_spec::{ResultsSpec, Variant};
use crate::summary::TrainingSummary;
use anyhow::{bail, Context, Result};
use kick_engine::atomic::write_atomic;
use std::path::{Path, PathBuf};

/// A run's evaluation over the trials (`eval --json`), in the run's folder.
pub const TRIALS: &str = "trials.json";
/// The demonstration's evaluation over the same trials, in the study's folder.
pub const DEMO_TRIALS: &str = "demonstration.json";
/// The push sweeps, one folder per pushed row, in the study's folder.
pub const PUSH_DIR: &str = "push";

/// A row of the table: the values of its row keys and its runs (one per seed).
pub struct Row {
    /// The row keys' values, e.g. ["PhaseState", "joint"].
    pub values: Vec<String>,
    /// The run names of the row.
    pub runs: Vec<String>,
}

impl Row {
    /// "PhaseState / joint".
    pub fn label(&self) -> String {
        self.values.join(" / ")
    }
    /// A folder name for its push sweep.
    pub fn slug(&self) -> String {
        self.values.join("-")
    }
}

/// The rows of a grid study, in the order of the grid.
pub fn rows(spec: &ResultsSpec, variants: &[Variant]) -> Vec<Row> {
    let mut out: Vec<Row> = Vec::new();
    for v in variants {
        let values: Vec<String> = spec
            .rows
            .iter()
            .map(|k| {
                v.axes
                    .iter()
                    .find(|(key, _)| key == k)
                    .map(|(_, val)| val.clone())
                    .unwrap_or_default()
            })
            .collect();
        match out.iter_mut().find(|r| r.values == values) {
            Some(r) => r.runs.push(v.name.clone()),
            None => out.push(Row {
                values,
                runs: vec![v.name.clone()],
            }),
        }
    }
    out
}

/// One seed's figures: from its trials.json and its training curve.
#[derive(Debug, Clone)]
pub struct Seed {
    /// Mean time to stability of the standing trials [s] (None: every trial fell).
    pub stability: Option<f64>,
    /// Mean ball distance [m].
    pub ball: f64,
    /// Share of the trials that fell.
    pub fall: f64,
    /// Mean ball distance with a fall counting 0 (the ranking of the best rows).
    pub standing: f64,
    /// First training step whose evaluation reached the reward threshold (None: never).
    pub steps_to_reward: Option<f64>,
    /// First training step whose evaluation kicked at least 80 % of the demonstration's distance
    /// without a fall (`eval`'s steps_to_kick; None: never).
    pub steps_to_kick: Option<f64>,
    /// Its training evaluations.
    pub curve: Vec<EvalPoint>,
}

impl Seed {
    /// The measured stand-in for the thesis's visual examination (it judged the motion by eye):
    /// ✓ a kick: the ball goes at least half the demonstration's distance and at most one trial in
    /// ten falls; o something that reaches the ball (it moves at least 5 cm); X nothing like a kick.
    pub fn kick_mark(&self, demo_ball: f64) -> char {
        if self.ball >= 0.5 * demo_ball && self.fall <= 0.1 {
            '✓'
        } else if self.ball >= 0.05 {
            'o'
        } else {
            'X'
        }
    }
}

/// The figures of the finished run `out/name` (None until its trials are evaluated).
pub fn seed(out: &Path, name: &str) -> Option<Seed> {
    let dir = out.join(name);
    let e: Evaluation = crate::evaluation::read(&dir.join(TRIALS))?;
    let step = |m: &Option<crate::evaluation::Milestone>| {
        m.as_ref().and_then(|m| m.step).map(|s| s as f64)
    };
    Some(Seed {
        stability: e.time_to_stability.mean,
        ball: e.ball_distance.mean?,
        fall: e.fall_rate?,
        standing: e.standing_ball()?,
        steps_to_reward: step(&e.timesteps_to_reward),
        steps_to_kick: step(&e.steps_to_kick),
        curve: eval_points(&dir.join("metrics.csv")).unwrap_or_default(),
    })
}

/// The thesis's Table 5.1 (state, action, time to stability [s], distance [m], fallen [%], timesteps
/// to reward 35, visual examination). "-" cells are None.
type ThesisRow = (
    &'static str,
    &'static str,
    Option<f64>,
    f64,
    f64,
    Option<f64>,
    char,
);
const THESIS: [ThesisRow; 18] = [
    (
        "PhaseState",
        "cartesian",
        Some(2.6),
        0.246,
        40.0,
        Some(2_210_000.0),
        '✓',
    ),
    (
        "PhaseState",
        "joint",
        Some(1.4),
        0.358,
        0.0,
        Some(1_050_000.0),
        '✓',
    ),
    (
        "OrientationState",
        "cartesian",
        Some(2.127),
        0.331,
        0.0,
        Some(790_000.0),
        '✓',
    ),
    (
        "OrientationState",
        "joint",
        Some(3.0),
        0.199,
        0.0,
        Some(930_000.0),
        'o',
    ),
    (
        "GyroState",
        "cartesian",
        Some(3.0),
        0.303,
        0.0,
        Some(2_000_000.0),
        '✓',
    ),
    ("GyroState", "joint", Some(3.0), 0.199, 0.0, None, 'o'),
    ("FootState", "cartesian", Some(3.0), 0.245, 70.0, None, 'o'),
    ("FootState", "joint", None, 0.213, 100.0, None, 'X'),
    (
        "FootVelocityState",
        "cartesian",
        None,
        0.006,
        100.0,
        Some(2_810_000.0),
        'X',
    ),
    (
        "FootVelocityState",
        "joint",
        Some(3.0),
        0.03,
        10.0,
        None,
        'X',
    ),
    (
        "OrientationFootState",
        "cartesian",
        Some(2.997),
        0.161,
        0.0,
        Some(870_000.0),
        'o',
    ),
    (
        "OrientationFootState",
        "joint",
        Some(3.0),
        0.225,
        0.0,
        None,
        'X',
    ),
    ("PressureState", "cartesian", None, 0.289, 100.0, None, 'X'),
    ("PressureState", "joint", None, 0.002, 100.0, None, 'X'),
    (
        "PressureFootState",
        "cartesian",
        Some(3.0),
        0.181,
        40.0,
        None,
        'X',
    ),
    (
        "PressureFootState",
        "joint",
        Some(3.0),
        0.067,
        80.0,
        None,
        'X',
    ),
    (
        "ComprehensiveState",
        "cartesian",
        Some(2.99),
        0.231,
        0.0,
        Some(1_830_000.0),
        '✓',
    ),
    (
        "ComprehensiveState",
        "joint",
        Some(3.0),
        0.062,
        0.0,
        None,
        'X',
    ),
];
/// The thesis's demonstration row: time to stability, distance.
const THESIS_DEMO: (f64, f64) = (1.433, 0.327);

fn thesis_row(values: &[String]) -> Option<&'static ThesisRow> {
    let state = values.first()?;
    let action = values.get(1)?;
    THESIS
        .iter()
        .find(|r| r.0 == state.as_str() && r.1 == action.to_ascii_lowercase())
}

fn mean_std(v: &[f64]) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64;
    Some((m, var.sqrt()))
}

fn cell(v: &[f64], digits: usize, scale: f64) -> String {
    match mean_std(v) {
        Some((m, s)) if v.len() > 1 => format!("{:.d$} ± {:.d$}", m * scale, s * scale, d = digits),
        Some((m, _)) => format!("{:.d$}", m * scale, d = digits),
        None => "-".into(),
    }
}

/// The mean over the seeds that reached it, and how many never did.
fn first_steps(s: &[&Seed], get: fn(&Seed) -> Option<f64>) -> String {
    let reached: Vec<f64> = s.iter().filter_map(|s| get(s)).collect();
    if s.is_empty() {
        return "-".into();
    }
    match mean_std(&reached) {
        None => "never".into(),
        Some((m, _)) if reached.len() < s.len() => format!(
            "{} ({} of {} never)",
            steps_text(m),
            s.len() - reached.len(),
            s.len()
        ),
        Some((m, _)) => steps_text(m),
    }
}

fn steps_text(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v >= 1e6 {
        format!("{:.2}M", v / 1e6)
    } else {
        format!("{:.0}k", v / 1e3)
    }
}

/// A row's figures over its evaluated seeds.
pub struct RowFigures<'a> {
    /// The row.
    pub row: &'a Row,
    /// Its evaluated seeds (run name, figures).
    pub seeds: Vec<(String, Seed)>,
}

impl RowFigures<'_> {
    /// Mean standing ball over the seeds (the ranking of the best rows).
    pub fn score(&self) -> f64 {
        mean_std(
            &self
                .seeds
                .iter()
                .map(|(_, s)| s.standing)
                .collect::<Vec<_>>(),
        )
        .map_or(f64::NEG_INFINITY, |(m, _)| m)
    }
    /// The seed whose policy is pushed: the farthest standing kick of the row.
    pub fn best_seed(&self) -> Option<&str> {
        self.seeds
            .iter()
            .max_by(|a, b| a.1.standing.total_cmp(&b.1.standing))
            .map(|(n, _)| n.as_str())
    }
}

/// The figures of every row (seeds without trials.json yet are left out).
pub fn figures<'a>(out: &Path, rows: &'a [Row]) -> Vec<RowFigures<'a>> {
    rows.iter()
        .map(|row| RowFigures {
            row,
            seeds: row
                .runs
                .iter()
                .filter_map(|n| seed(out, n).map(|s| (n.clone(), s)))
                .collect(),
        })
        .collect()
}

/// The rows whose push sweep Figure 5.2 shows: the `best` highest-scoring rows, best first.
pub fn best_rows<'a, 'b>(figs: &'b [RowFigures<'a>], best: usize) -> Vec<&'b RowFigures<'a>> {
    let mut ranked: Vec<&RowFigures> = figs.iter().filter(|f| !f.seeds.is_empty()).collect();
    ranked.sort_by(|a, b| b.score().total_cmp(&a.score()));
    ranked.truncate(best);
    ranked
}

/// The push sweep folder of a row.
pub fn push_dir(out: &Path, row: &Row) -> PathBuf {
    out.join(PUSH_DIR).join(row.slug())
}

/// Markers of the generated block in the results file: what lies outside them is kept.
const BEGIN: &str = "<!-- results: generated by `orchestrator study`, do not edit by hand -->";
const END: &str = "<!-- results: end of the generated block -->";

/// Mean over the seeds of each evaluation step's figure (only steps every seed evaluated).
fn mean_curve(seeds: &[(String, Seed)]) -> Vec<EvalPoint> {
    let Some((_, first)) = seeds.first() else {
        return vec![];
    };
    let mut out = Vec::new();
    for p in &first.curve {
        let at: Vec<&EvalPoint> = seeds
            .iter()
            .filter_map(|(_, s)| s.curve.iter().find(|q| q.step == p.step))
            .collect();
        if at.len() != seeds.len() {
            continue;
        }
        let avg = |get: fn(&EvalPoint) -> Option<f64>| -> Option<f64> {
            let v: Vec<f64> = at.iter().filter_map(|q| get(q)).collect();
            (v.len() == at.len()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        out.push(EvalPoint {
            step: p.step,
            elapsed_s: p.elapsed_s,
            reward: at.iter().map(|q| q.reward).sum::<f64>() / at.len() as f64,
            ball: avg(|q| q.ball),
            fall: avg(|q| q.fall),
            stable: avg(|q| q.stable),
            standing: avg(|q| q.standing),
        });
    }
    out
}

/// Write the report into `path` (and its figures into img/ beside it): Table 5.1, the curves, and
/// Figure 5.2 from whatever push sweeps exist.
pub fn write(
    spec: &ResultsSpec,
    spec_path: &Path,
    variants: &[Variant],
    out: &Path,
    path: &Path,
) -> Result<()> {
    let rows = rows(spec, variants);
    let figs = figures(out, &rows);
    let demo: Option<Evaluation> = crate::evaluation::read(&out.join(DEMO_TRIALS));
    let demo_figs = demo.as_ref().and_then(|d| {
        Some((
            d.time_to_stability.mean,
            d.ball_distance.mean?,
            d.fall_rate?,
        ))
    });
    let demo_ball = demo_figs.map_or(f64::NAN, |d| d.1);
    let dir = path.parent().unwrap_or(Path::new("."));
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "results".into());
    let img = dir.join("img");
    std::fs::create_dir_all(&img).with_context(|| format!("cannot create {}", img.display()))?;
    let curves_png = img.join(format!("{stem}_curves.png"));
    let push_png = img.join(format!("{stem}_push.png"));

    let seeds_per_row = rows.iter().map(|r| r.runs.len()).max().unwrap_or(0);
    let evaluated: usize = figs.iter().map(|f| f.seeds.len()).sum();
    let total: usize = rows.iter().map(|r| r.runs.len()).sum();
    let physics = figs
        .iter()
        .flat_map(|f| &f.seeds)
        .find_map(|(n, _)| crate::evaluation::read::<Evaluation>(&out.join(n).join(TRIALS)))
        .and_then(|e| e.physics)
        .unwrap_or_else(|| "MuJoCo C".into());
    // Wall time: each run's own (summary.json), summed; runs side by side overlap in time.
    let walls: Vec<f64> = rows
        .iter()
        .flat_map(|r| &r.runs)
        .filter_map(|n| {
            crate::evaluation::read::<TrainingSummary>(&out.join(n).join("summary.json"))
        })
        .filter_map(|s| s.wall_time_s)
        .collect();
    let mut md = String::new();
    md += &format!(
        "Generated from `{}` (study folder `{}`): {evaluated} of {total} runs evaluated, {seeds_per_row} seeds per row; \
         the {} finished trainings took {:.1} h of wall time together (each run's summary.json, summed).\n\n",
        spec_path.display(),
        out.display(),
        walls.len(),
        walls.iter().sum::<f64>() / 3600.0
    );
    md += &format!(
        "Every figure of ours is measured in **{physics}** (converged physics), over {} {} trials per policy \
         (the same draws for every policy), as mean ± std over the seeds of the row. The thesis's values \
         (PyBullet, one run per row, Table 5.1) stand beside them in *italics*.\n\n",
        spec.trials,
        if spec.perturbed { "perturbed" } else { "deterministic" },
    );
    md += "Columns: time to stability (the last step with a trunk angular velocity above 0.1 rad/s, over \
           the trials that stood), ball distance (from its start, at the episode's end), falls (share of \
           the trials), timesteps until a training evaluation's episode reward first reached 35 (the \
           thesis's criterion; 0 = the untrained policy already did), steps to a kick (the first training \
           evaluation that kicked at least 80 % of the demonstration's distance without a fall), and the kick mark, a measured \
           stand-in for the thesis's visual examination, one per seed: ✓ the ball goes at least half the \
           demonstration's distance and at most one trial in ten falls, o the ball moves at least 5 cm, X \
           neither.\n\n";
    md += "| state | action | seeds | time to stability [s] | *thesis* | distance [m] | *thesis* | fallen [%] | *thesis* | timesteps (r = 35) | *thesis* | steps to a kick | kick | *thesis visual* |\n";
    md += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for f in &figs {
        let s: Vec<&Seed> = f.seeds.iter().map(|(_, s)| s).collect();
        let stab: Vec<f64> = s.iter().filter_map(|s| s.stability).collect();
        let ball: Vec<f64> = s.iter().map(|s| s.ball).collect();
        let fall: Vec<f64> = s.iter().map(|s| s.fall).collect();
        let steps = first_steps(&s, |s| s.steps_to_reward);
        let kick_steps = first_steps(&s, |s| s.steps_to_kick);
        let marks: String = s.iter().map(|s| s.kick_mark(demo_ball)).collect();
        let stab_cell = if !s.is_empty() && stab.is_empty() {
            "- (all fell)".to_string()
        } else {
            cell(&stab, 2, 1.0)
        };
        let t = thesis_row(&f.row.values);
        let opt = |v: Option<f64>, fmt: &dyn Fn(f64) -> String| v.map(fmt).unwrap_or("-".into());
        // The thesis's cell in italics; empty for a row the thesis did not run.
        let it = |v: Option<String>| v.map(|v| format!("*{v}*")).unwrap_or_default();
        let values = &f.row.values;
        md += &format!(
            "| {} | {} | {} of {} | {stab_cell} | {} | {} | {} | {} | {} | {steps} | {} | {kick_steps} | {} | {} |\n",
            values.first().map(String::as_str).unwrap_or(""),
            values.get(1).map(String::as_str).unwrap_or(""),
            s.len(),
            f.row.runs.len(),
            it(t.map(|t| opt(t.2, &|v| format!("{v:?}")))),
            cell(&ball, 3, 1.0),
            it(t.map(|t| format!("{:?}", t.3))),
            cell(&fall, 0, 100.0),
            it(t.map(|t| format!("{:.0}", t.4))),
            it(t.map(|t| opt(t.5, &steps_text))),
            if marks.is_empty() { "-".into() } else { marks },
            it(t.map(|t| t.6.to_string())),
        );
    }
    match demo_figs {
        Some((stab, ball, fall)) => {
            md += &format!(
                "| demonstration | | | {} | *{}* | {ball:.3} | *{}* | {:.0} | *0* | | | | | |\n",
                stab.map(|v| format!("{v:.2}")).unwrap_or("-".into()),
                THESIS_DEMO.0,
                THESIS_DEMO.1,
                fall * 100.0
            )
        }
        None => md += "| demonstration | | | (not evaluated yet) | | | | | | | | | | |\n",
    }

    // The learning curves: the seeds' mean per row, one panel row per action (the row's last value).
    let mut groups: Vec<(String, Vec<(String, Vec<EvalPoint>)>)> = Vec::new();
    for f in &figs {
        let curve = mean_curve(&f.seeds);
        if curve.is_empty() {
            continue;
        }
        let (group, label) = match f.row.values.split_last() {
            Some((g, rest)) if !rest.is_empty() => (g.clone(), rest.join(" / ")),
            _ => (String::new(), f.row.label()),
        };
        match groups.iter_mut().find(|(g, _)| *g == group) {
            Some((_, c)) => c.push((label, curve)),
            None => groups.push((group, vec![(label, curve)])),
        }
    }
    if !groups.is_empty() {
        crate::plot::rows_png(&groups, &curves_png)?;
        md += &format!(
            "\n### Learning curves\n\nEpisode reward and standing ball distance (a fall counting 0) of the training evaluations, \
             mean over each row's seeds, one row of panels per action space (the thesis's Appendix B shows the reward).\n\n![learning curves of every row](img/{stem}_curves.png)\n"
        );
    }

    // Figure 5.2.
    md += "\n### Push curves (Figure 5.2)\n\n";
    let best = best_rows(&figs, spec.best);
    let mut push_curves = Vec::new();
    let mut table_rows: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    let mut forces: Vec<f64> = Vec::new();
    for (i, f) in best.iter().enumerate() {
        let path = push_dir(out, f.row).join("push.json");
        let Some(sweep) = crate::evaluation::read::<crate::sweep::Sweep>(&path) else {
            continue;
        };
        forces = sweep.forces.clone();
        let col = |src: &str, mode: &str| -> Vec<f64> {
            sweep
                .curve(src, mode)
                .map(|c| c.fall_rate.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
                .unwrap_or_default()
        };
        for c in crate::sweep::sweep_curves(&sweep) {
            let is_demo = c.dashed;
            if is_demo && i > 0 {
                continue; // the demonstration once (every sweep pushes it with the same draws)
            }
            let name = if is_demo {
                c.name.clone()
            } else {
                c.name.replacen("policy", &f.row.label(), 1)
            };
            push_curves.push(crate::plot::PushCurve { name, ..c });
        }
        let seed = f.best_seed().unwrap_or("");
        table_rows.push((
            format!("{} ({seed})", f.row.label()),
            col("policy", "thesis"),
            col("policy", "window"),
        ));
        if i == 0 {
            table_rows.push((
                "demonstration".into(),
                col("demonstration", "thesis"),
                col("demonstration", "window"),
            ));
        }
    }
    if table_rows.is_empty() {
        md += "No push sweep yet (they run once every run of the study is evaluated).\n";
    } else {
        crate::plot::push_png(&push_curves, spec.push_episodes as u64, &push_png)?;
        md += &format!(
            "The {} best row(s) (the highest mean standing kick over their seeds; each row's farthest-kicking \
             seed is pushed) and the demonstration, {} episodes per force, a push at a random time of the kick \
             from a random direction for 1/3 s: the thesis's push (on one physics substep per policy step, as \
             its code applied it) and the full push (every substep). Stable = did not fall. Every sweep uses \
             the same push draws.\n\n![push curves](img/{stem}_push.png)\n\n",
            table_rows.len() - 1,
            spec.push_episodes
        );
        let pick: Vec<usize> = forces
            .iter()
            .enumerate()
            .filter(|(_, f)| ((**f / 50.0).round() * 50.0 - **f).abs() < 1e-9)
            .map(|(i, _)| i)
            .collect();
        md += "Stable [%], thesis push / full push:\n\n| kick |";
        for &i in &pick {
            md += &format!(" {:.0} N |", forces[i]);
        }
        md += "\n|---|";
        md += &"---|".repeat(pick.len());
        md += "\n";
        for (name, thesis, full) in &table_rows {
            md += &format!("| {name} |");
            for &i in &pick {
                let pct = |v: &Vec<f64>| {
                    v.get(i)
                        .map(|x| format!("{:.0}", (1.0 - x) * 100.0))
                        .unwrap_or("-".into())
                };
                md += &format!(" {} / {} |", pct(thesis), pct(full));
            }
            md += "\n";
        }
    }

    let block = format!("{BEGIN}\n{md}{END}\n");
    let text = match std::fs::read_to_string(path) {
        Ok(old) => match (old.find(BEGIN), old.find(END)) {
            (Some(a), Some(b)) if b > a => {
                format!("{}{block}{}", &old[..a], &old[b + END.len()..].trim_start_matches('\n'))
            }
            _ => bail!(
                "{} exists but has no generated block ({BEGIN} ... {END}); move it away or add the markers",
                path.display()
            ),
        },
        Err(_) => format!("# Results\n\n{block}"),
    };
    write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variant(name: &str, axes: &[(&str, &str)]) -> Variant {
        Variant {
            name: name.into(),
            set: vec![],
            note: String::new(),
            axes: axes
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        }
    }

    #[test]
    fn seeds_group_into_rows_in_grid_order() {
        let spec: ResultsSpec =
            toml::from_str("rows = [\"env.observation\", \"env.action\"]").unwrap();
        let vs = [
            variant(
                "a0",
                &[
                    ("env.observation", "PhaseState"),
                    ("env.action", "joint"),
                    ("train.seed", "0"),
                ],
            ),
            variant(
                "a1",
                &[
                    ("env.observation", "PhaseState"),
                    ("env.action", "joint"),
                    ("train.seed", "1"),
                ],
            ),
            variant(
                "b0",
                &[
                    ("env.observation", "GyroState"),
                    ("env.action", "joint"),
                    ("train.seed", "0"),
                ],
            ),
        ];
        let r = rows(&spec, &vs);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].runs, ["a0", "a1"]);
        assert_eq!(r[0].label(), "PhaseState / joint");
        assert_eq!(r[1].runs, ["b0"]);
        assert_eq!(thesis_row(&r[1].values).unwrap().3, 0.199);
        assert!(thesis_row(&["PhaseState".into(), "residual".into()]).is_none());
    }

    #[test]
    fn kick_marks_follow_the_distance_and_the_falls() {
        let s = |ball, fall| Seed {
            stability: None,
            ball,
            fall,
            standing: 0.0,
            steps_to_reward: None,
            steps_to_kick: None,
            curve: vec![],
        };
        assert_eq!(s(0.6, 0.1).kick_mark(1.1), '✓');
        assert_eq!(s(0.6, 0.2).kick_mark(1.1), 'o');
        assert_eq!(s(0.5, 0.0).kick_mark(1.1), 'o');
        assert_eq!(s(0.04, 0.0).kick_mark(1.1), 'X');
    }
}

#[cfg(test)]
mod report_tests {
    use super::*;
    use serde_json::Value;

    fn trials(ball: &[f64], fallen: &[u8], stab: Option<f64>, reward_step: Option<u64>) -> Value {
        let n = ball.len() as f64;
        let mean = ball.iter().sum::<f64>() / n;
        serde_json::json!({
            "episodes": ball.len(),
            "physics": "MuJoCo C, Newton 100 / 50",
            "ball_distance": {"mean": mean},
            "fall_rate": fallen.iter().map(|&f| f as f64).sum::<f64>() / n,
            "time_to_stability": {"mean": stab},
            "timesteps_to_reward": {"step": reward_step},
            "steps_to_kick": {"step": null},
            "per_episode": {"ball_distance": ball, "fallen": fallen},
        })
    }

    fn put(dir: &Path, name: &str, v: &Value) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join(name), v.to_string()).unwrap();
    }

    #[test]
    fn the_report_is_the_seeds_mean_and_std_beside_the_thesis_and_keeps_the_text_around_it() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("study");
        let axes = |s: &str, a: &str, seed: &str| {
            vec![
                ("train.seed".to_string(), seed.to_string()),
                ("env.observation".to_string(), s.to_string()),
                ("env.action".to_string(), a.to_string()),
            ]
        };
        let v = |name: &str, s: &str, a: &str, seed: &str| Variant {
            name: name.into(),
            set: vec![],
            note: String::new(),
            axes: axes(s, a, seed),
        };
        let variants = [
            v("s0-P-j", "PhaseState", "joint", "0"),
            v("s1-P-j", "PhaseState", "joint", "1"),
            v("s0-G-r", "GyroState", "residual", "0"),
            v("s1-G-r", "GyroState", "residual", "1"),
        ];
        // PhaseState / joint: balls 1.0 and 0.8 (mean 0.9 ± 0.1), one seed falls in half its trials.
        put(
            &out.join("s0-P-j"),
            TRIALS,
            &trials(&[1.0, 1.0], &[0, 0], Some(2.0), Some(65536)),
        );
        put(
            &out.join("s1-P-j"),
            TRIALS,
            &trials(&[0.8, 0.8], &[1, 0], Some(3.0), None),
        );
        // GyroState / residual: one seed evaluated so far.
        put(
            &out.join("s0-G-r"),
            TRIALS,
            &trials(&[1.2, 1.2], &[0, 0], Some(2.5), Some(0)),
        );
        put(
            &out,
            DEMO_TRIALS,
            &trials(&[1.1, 1.1], &[0, 0], Some(2.4), None),
        );
        std::fs::write(
            out.join("s0-P-j/metrics.csv"),
            "step,kind,elapsed_s,eval/episode_reward,eval/episode_standing_ball_distance\n0,eval,1,20,0\n65536,eval,2,40,0.9\n",
        )
        .unwrap();
        std::fs::write(
            out.join("s1-P-j/metrics.csv"),
            "step,kind,elapsed_s,eval/episode_reward,eval/episode_standing_ball_distance\n0,eval,1,22,0\n65536,eval,2,30,0.4\n",
        )
        .unwrap();
        let spec: ResultsSpec = toml::from_str(
            "rows = [\"env.observation\", \"env.action\"]\nbest = 1\npush_sweep = \"0:100:50\"",
        )
        .unwrap();
        // The best row by mean standing kick: GyroState / residual (1.2) over PhaseState / joint (0.7).
        let rows = rows(&spec, &variants);
        let figs = figures(&out, &rows);
        assert_eq!(best_rows(&figs, 1)[0].row.label(), "GyroState / residual");
        assert_eq!(figs[0].best_seed(), Some("s0-P-j"));
        let dir = push_dir(&out, &rows[1]);
        put(
            &dir,
            "push.json",
            &serde_json::json!({
                "forces": [0.0, 50.0, 100.0], "episodes": 4,
                "curves": {
                    "policy": {"thesis": {"fall_rate": [0.0, 0.25, 0.5]}, "window": {"fall_rate": [0.0, 0.5, 1.0]}},
                    "demonstration": {"thesis": {"fall_rate": [0.0, 0.5, 0.75]}, "window": {"fall_rate": [0.0, 1.0, 1.0]}}
                }
            }),
        );
        let path = tmp.path().join("docs/results.md");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(
            &path,
            format!("# Mine\n\nintro\n\n{BEGIN}\nold\n{END}\n\n## Discussion\n\nkept\n"),
        )
        .unwrap();
        write(&spec, Path::new("s.toml"), &variants, &out, &path).unwrap();
        let md = std::fs::read_to_string(&path).unwrap();
        assert!(
            md.starts_with("# Mine\n\nintro\n\n") && md.ends_with("## Discussion\n\nkept\n"),
            "{md}"
        );
        assert!(!md.contains("\nold\n"), "{md}");
        assert!(md.contains("3 of 4 runs evaluated"), "{md}");
        let row = |start: &str| {
            md.lines()
                .find(|l| l.starts_with(start))
                .unwrap()
                .to_string()
        };
        // Mean ± population std over the seeds, the thesis's values in italics beside them.
        assert_eq!(
            row("| PhaseState | joint |"),
            "| PhaseState | joint | 2 of 2 | 2.50 ± 0.50 | *1.4* | 0.900 ± 0.100 | *0.358* | 25 ± 25 | *0* | 66k (1 of 2 never) | *1.05M* | never | ✓o | *✓* |"
        );
        assert_eq!(
            row("| GyroState | residual |"),
            "| GyroState | residual | 1 of 2 | 2.50 |  | 1.200 |  | 0 |  | 0 |  | never | ✓ |  |"
        );
        assert!(row("| demonstration |").contains("| 2.40 | *1.433* | 1.100 | *0.327* | 0 |"));
        // Figure 5.2's table: stable = 1 - fall rate, thesis push / full push.
        assert_eq!(
            row("| GyroState / residual (s0-G-r) |"),
            "| GyroState / residual (s0-G-r) | 100 / 100 | 75 / 50 | 50 / 0 |"
        );
        assert_eq!(
            row("| demonstration | 100"),
            "| demonstration | 100 / 100 | 50 / 0 | 25 / 0 |"
        );
        let img = tmp.path().join("docs/img");
        assert!(img.join("results_curves.png").exists() && img.join("results_push.png").exists());
        // The same files give the same report.
        write(&spec, Path::new("s.toml"), &variants, &out, &path).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), md);
        // A file of the user's without the markers is not overwritten.
        let other = tmp.path().join("notes.md");
        std::fs::write(&other, "my notes\n").unwrap();
        let e = write(&spec, Path::new("s.toml"), &variants, &out, &other).unwrap_err();
        assert!(e.to_string().contains("has no generated block"), "{e}");
        assert_eq!(std::fs::read_to_string(&other).unwrap(), "my notes\n");
    }
}
