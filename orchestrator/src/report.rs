//! Reading a run's outputs back for the user: training curves (PNG) and the closing summary table.

use crate::curves::{eval_points, EvalPoint};
use crate::evaluation::{Evaluation, RunEvaluation, Stats};
use crate::summary::TrainingSummary;
use anyhow::Result;
use kick_engine::atomic::write_atomic;
use std::path::Path;

/// Columns of metrics.csv as (step, value) series.
fn read_metrics(path: &Path) -> Result<Vec<(String, Vec<(f64, f64)>)>> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let step_col = header.iter().position(|h| *h == "step");
    let Some(step_col) = step_col else {
        return Ok(vec![]);
    };
    let mut series: Vec<(String, Vec<(f64, f64)>)> =
        header.iter().map(|h| (h.to_string(), Vec::new())).collect();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let Some(step) = cells.get(step_col).and_then(|s| s.parse::<f64>().ok()) else {
            continue;
        };
        for (i, c) in cells.iter().enumerate() {
            if let (Ok(v), Some(s)) = (c.parse::<f64>(), series.get_mut(i)) {
                if v.is_finite() {
                    s.1.push((step, v));
                }
            }
        }
    }
    Ok(series
        .into_iter()
        .filter(|(n, p)| n != "step" && !p.is_empty())
        .collect())
}

/// The demonstration's (ball distance, fall rate, reward) from a run's eval.json, if it has one.
fn demo_values(dir: &Path) -> Option<(f64, f64, f64)> {
    let e: RunEvaluation = crate::evaluation::read(&dir.join("eval.json"))?;
    let d = &e.demonstration;
    Some((d.ball_distance.mean?, d.fall_rate?, d.episode_reward.mean?))
}

/// Write reward.png (episode reward), reward_components.png and learning.png (reward, ball
/// distance and fall rate against steps and wall time, the demonstration as dashed lines) from
/// metrics.csv.
pub fn training_plots(dir: &Path) -> Result<()> {
    let path = dir.join("metrics.csv");
    if path.exists() {
        let points = eval_points(&path)?;
        if points.iter().any(|p| p.ball.is_some()) {
            crate::plot::learning_png(&points, demo_values(dir), &dir.join("learning.png"))?;
        }
    }
    training_curve_plots(dir)
}

fn training_curve_plots(dir: &Path) -> Result<()> {
    let path = dir.join("metrics.csv");
    if !path.exists() {
        return Ok(());
    }
    let series = read_metrics(&path)?;
    let pick = |pred: &dyn Fn(&str) -> bool| -> Vec<(String, Vec<(f64, f64)>)> {
        series.iter().filter(|(n, _)| pred(n)).cloned().collect()
    };
    let reward = pick(&|n: &str| n == "eval/episode_reward" || n == "episode_reward");
    if !reward.is_empty() {
        let demo = demo_values(dir).map(|(_, _, r)| ("demonstration replay", r));
        crate::plot::curves_png(
            "episode reward",
            "reward per episode",
            &reward,
            demo,
            &dir.join("reward.png"),
        )?;
    }
    let comps = pick(&|n: &str| n.starts_with("eval/episode_reward_") && !n.ends_with("_std"));
    if !comps.is_empty() {
        crate::plot::curves_png(
            "reward components (episode sums)",
            "reward",
            &comps,
            None,
            &dir.join("reward_components.png"),
        )?;
    }
    Ok(())
}

fn stat(v: &Stats) -> String {
    match (v.mean, v.std) {
        (Some(m), Some(s)) => format!("{m:.3} ± {s:.3}"),
        _ => "-".into(),
    }
}

/// Print what the run produced and the policy vs demonstration table; `summary` as
/// `jax_env.training.train` returned it.
pub fn print_training_summary(dir: &Path, summary: &serde_json::Value) {
    let s: TrainingSummary = match serde_json::from_value(summary.clone()) {
        Ok(s) => s,
        Err(e) => {
            println!("(the training summary is malformed: {e})");
            return;
        }
    };
    let interrupted = s.interrupted;
    // Timings a run did not measure (stopped during the compile, nothing left to train) are left out.
    let mut timing: Vec<String> = Vec::new();
    if let Some(c) = s.compile_s.filter(|v| v.is_finite()) {
        timing.push(format!("compile {c:.0} s"));
    }
    if let Some(r) = s.steady_steps_per_sec.filter(|v| v.is_finite()) {
        timing.push(format!("{r:.0} steps/s steady"));
    }
    println!(
        "{} after {} steps in {:.0} s{}",
        if interrupted {
            "interrupted; checkpoint saved"
        } else {
            "training done"
        },
        s.step,
        s.wall_time_s.unwrap_or(0.0),
        if timing.is_empty() {
            String::new()
        } else {
            format!(" ({})", timing.join(", "))
        },
    );
    if let Some(from) = &s.resumed_from {
        println!("resumed from {from}");
    }
    for why in &s.skipped_checkpoints {
        println!("  (skipped damaged checkpoint {why})");
    }
    if let Some(e) = &s.eval {
        println!(
            "{:<15} {:>18} {:>10} {:>18}",
            "", "ball distance [m]", "fall rate", "episode reward"
        );
        for (name, v) in [("policy", &e.policy), ("demonstration", &e.demonstration)] {
            println!(
                "{:<15} {:>18} {:>10} {:>18}",
                name,
                stat(&v.ball_distance),
                v.fall_rate
                    .map(|f| format!("{:.0} %", f * 100.0))
                    .unwrap_or("-".into()),
                stat(&v.episode_reward)
            );
        }
    }
    println!("run directory: {}", dir.display());
    if dir.join("policy.safetensors").exists() {
        println!("  policy.safetensors  (run it from Rust: orchestrator policy info {}/policy.safetensors)", dir.display());
    }
    let listed: Vec<String> = [
        ("metrics.csv", "metrics.csv".to_string()),
        (
            "tb",
            format!("tb/ (tensorboard --logdir {}/tb)", dir.display()),
        ),
        ("learning.png", "learning.png".to_string()),
        ("reward.png", "reward.png".to_string()),
        ("eval.json", "eval.json".to_string()),
        ("checkpoints", "checkpoints/".to_string()),
        ("reference", "reference/".to_string()),
    ]
    .into_iter()
    .filter(|(f, _)| dir.join(f).exists())
    .map(|(_, text)| text)
    .collect();
    if !listed.is_empty() {
        println!("  {}", listed.join(", "));
    }
}

/// study.csv (every evaluation of every variant), study.md (one row per variant: its last and its
/// best evaluation, the final kick of eval.json) and study.png (ball distance and fall rate against
/// steps, one line per variant) for the runs `OUT/<name>`.
pub fn study_report(out: &Path, names: &[String], notes: &[String]) -> Result<()> {
    let mut csv =
        String::from("variant,step,elapsed_s,reward,ball_distance,fall_rate,time_to_stability\n");
    let mut md = String::from(
        "| variant | what | steps | wall [s] | last eval: ball [m] / falls / reward | best standing kick (mean ball, a fall counting 0) at step | final kick (eval.json): ball [m], falls | exported policy, converged MuJoCo C (converged.json): ball [m], fell |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut curves = Vec::new();
    let f = |v: Option<f64>, d: usize| v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "-".into());
    for (name, note) in names.iter().zip(notes) {
        let dir = out.join(name);
        // Interrupted runs have no plots yet: draw their learning.png from what they logged.
        let _ = training_plots(&dir);
        let points = eval_points(&dir.join("metrics.csv")).unwrap_or_default();
        for p in &points {
            csv += &format!(
                "{name},{},{:.1},{:.4},{},{},{}\n",
                p.step,
                p.elapsed_s,
                p.reward,
                f(p.ball, 4),
                f(p.fall, 4),
                f(p.stable, 3)
            );
        }
        let last = points.last();
        // The export rule's score (jax_env.policy.checkpoints.kick_score); older runs: the farthest fall-free.
        let standing = |p: &EvalPoint| {
            p.standing
                .or_else(|| (p.fall == Some(0.0)).then_some(p.ball).flatten())
        };
        let best = points
            .iter()
            .filter_map(|p| standing(p).map(|s| (p, s)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let fin = crate::evaluation::read::<RunEvaluation>(&dir.join("eval.json"))
            .map(|e| {
                format!(
                    "{} ± {}, {} %",
                    f(e.policy.ball_distance.mean, 3),
                    f(e.policy.ball_distance.std, 3),
                    f(e.policy.fall_rate.map(|x| x * 100.0), 0)
                )
            })
            .unwrap_or_else(|| "(unfinished)".into());
        // One deterministic episode (converged.json), or a results study's trials (trials.json).
        let read = |name: &str| crate::evaluation::read::<Evaluation>(&dir.join(name));
        let converged = match (read("converged.json"), read(crate::results::TRIALS)) {
            (Some(e), _) => format!(
                "{}, {}",
                f(e.ball_distance.mean, 3),
                if e.fall_rate.unwrap_or(1.0) > 0.0 {
                    "fell"
                } else {
                    "stood"
                }
            ),
            (None, Some(e)) => format!(
                "{} (mean of {}), {} % fell",
                f(e.ball_distance.mean, 3),
                e.episodes,
                f(e.fall_rate.map(|x| x * 100.0), 0)
            ),
            _ => "-".into(),
        };
        md += &format!(
            "| {name} | {note} | {} | {} | {} / {} / {} | {} |  {fin} | {converged} |\n",
            last.map(|p| format!("{:.0}", p.step)).unwrap_or("-".into()),
            last.map(|p| format!("{:.0}", p.elapsed_s))
                .unwrap_or("-".into()),
            f(last.and_then(|p| p.ball), 3),
            f(last.and_then(|p| p.fall), 2),
            f(last.map(|p| p.reward), 1),
            best.map(|(p, s)| format!("{s:.3} m at {:.0}", p.step))
                .unwrap_or("none".into()),
        );
        curves.push((name.clone(), points));
    }
    write_atomic(&out.join("study.csv"), csv.as_bytes())?;
    write_atomic(&out.join("study.md"), md.as_bytes())?;
    if curves.iter().any(|(_, p)| !p.is_empty()) {
        crate::plot::study_png(&curves, &out.join("study.png"))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_plot_draws_the_demonstration_when_the_run_has_its_evaluation() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("metrics.csv"),
            "step,kind,elapsed_s,eval/episode_reward\n0,eval,1,40.0\n2048,eval,2,45.0\n4096,eval,3,44.0\n",
        )
        .unwrap();
        training_plots(dir.path()).unwrap();
        let without = std::fs::read(dir.path().join("reward.png")).unwrap();
        std::fs::write(
            dir.path().join("eval.json"),
            r#"{"demonstration": {"ball_distance": {"mean": 1.04}, "fall_rate": 1.0, "episode_reward": {"mean": 53.6}}}"#,
        )
        .unwrap();
        training_plots(dir.path()).unwrap();
        let with = std::fs::read(dir.path().join("reward.png")).unwrap();
        assert!(!without.is_empty() && without != with);
    }
}
