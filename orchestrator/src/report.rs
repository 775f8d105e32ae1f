//! Reading a run's outputs back for the user: training curves (PNG) and the closing summary table.

use anyhow::Result;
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

/// Write reward.png (episode reward) and reward_components.png from metrics.csv.
pub fn training_plots(dir: &Path) -> Result<()> {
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
        crate::plot::curves_png(
            "episode reward",
            "reward per episode",
            &reward,
            &dir.join("reward.png"),
        )?;
    }
    let comps = pick(&|n: &str| n.starts_with("eval/episode_reward_") && !n.ends_with("_std"));
    if !comps.is_empty() {
        crate::plot::curves_png(
            "reward components (episode sums)",
            "reward",
            &comps,
            &dir.join("reward_components.png"),
        )?;
    }
    Ok(())
}

fn stat(v: &serde_json::Value, key: &str) -> String {
    match (v[key]["mean"].as_f64(), v[key]["std"].as_f64()) {
        (Some(m), Some(s)) => format!("{m:.3} ± {s:.3}"),
        _ => "-".into(),
    }
}

/// Print what the run produced and the policy vs demonstration table.
pub fn print_training_summary(dir: &Path, s: &serde_json::Value) {
    let interrupted = s["interrupted"].as_bool().unwrap_or(false);
    println!(
        "{} after {} steps in {:.0} s (compile {:.0} s, {:.0} steps/s steady)",
        if interrupted {
            "interrupted; checkpoint saved"
        } else {
            "training done"
        },
        s["step"].as_u64().unwrap_or(0),
        s["wall_time_s"].as_f64().unwrap_or(f64::NAN),
        s["compile_s"].as_f64().unwrap_or(f64::NAN),
        s["steady_steps_per_sec"].as_f64().unwrap_or(f64::NAN),
    );
    if let Some(from) = s["resumed_from"].as_str() {
        println!("resumed from {from}");
    }
    for why in s["skipped_checkpoints"].as_array().into_iter().flatten() {
        println!(
            "  (skipped damaged checkpoint {})",
            why.as_str().unwrap_or("?")
        );
    }
    if let Some(e) = s.get("eval").filter(|e| e.is_object()) {
        println!(
            "{:<15} {:>18} {:>10} {:>18}",
            "", "ball distance [m]", "fall rate", "episode reward"
        );
        for (name, key) in [("policy", "policy"), ("demonstration", "demonstration")] {
            let v = &e[key];
            println!(
                "{:<15} {:>18} {:>10} {:>18}",
                name,
                stat(v, "ball_distance"),
                v["fall_rate"]
                    .as_f64()
                    .map(|f| format!("{:.0} %", f * 100.0))
                    .unwrap_or("-".into()),
                stat(v, "episode_reward")
            );
        }
    }
    println!("run directory: {}", dir.display());
    if dir.join("policy.safetensors").exists() {
        println!("  policy.safetensors  (run it from Rust: orchestrator policy info {}/policy.safetensors)", dir.display());
    }
    println!("  metrics.csv, tb/ (tensorboard --logdir {}/tb), reward.png, eval.json, checkpoints/, reference/", dir.display());
}
