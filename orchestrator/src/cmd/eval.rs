//! `orchestrator eval`: evaluate a trained policy (or the demonstration replay) the way the thesis did
//! (Table 5.1: time to stability, ball distance, falls, timesteps until the reward reached 35), with the
//! optional push test of its section 5.2. The episodes run in `jax_env.evaluation.evaluate` (batched MJX).

use crate::evaluation::{Evaluation, Milestone};
use crate::inputs::{call_python, PushArgs, Source, SourceArgs};
use crate::sweep::{parse_sweep, sweep_curves, ForceSweep};
use anyhow::{Context, Result};
use serde_json::Value;
use std::path::PathBuf;

/// How "time to stability" decides that the robot still moves.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StableRule {
    /// Some trunk angular velocity component exceeds 0.1 rad/s in magnitude.
    Abs,
    /// The thesis code: a component exceeds +0.1 rad/s (signed; negative rotations never count), and
    /// the time is one control step later.
    Thesis,
}

impl StableRule {
    /// The name `jax_env.evaluation.evaluate` uses.
    pub fn as_str(self) -> &'static str {
        match self {
            StableRule::Abs => "abs",
            StableRule::Thesis => "thesis",
        }
    }
}

/// Arguments of `orchestrator eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub source: SourceArgs,
    /// Number of episodes, run in parallel. Without --push they are all identical (deterministic
    /// policy, every episode starts at kick time 0).
    #[arg(long, default_value_t = 100, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..))]
    pub episodes: u32,
    #[command(flatten)]
    pub push: PushArgs,
    /// Rule for the time to stability: abs (|w_i| > 0.1 rad/s) or thesis (signed w_i > 0.1, as the
    /// thesis code compared).
    #[arg(long, value_enum, default_value_t = StableRule::Abs)]
    pub stable_rule: StableRule,
    /// Perturbed episodes, as the config's [perturb] draws them (seeded by --seed): the ball start
    /// moved by up to perturb.ball_offset_m, sensor noise of std perturb.obs_noise, one-step latency of
    /// the servo targets with probability perturb.latency, and one thesis push of up to
    /// perturb.push_force N (--push replaces it). Training's evaluations run these episodes with
    /// perturb.evaluation = true.
    #[arg(long)]
    pub perturbed: bool,
    /// Gaussian noise of this std on every action, in action units (for the residual action:
    /// times env.residual_scale rad), as training explores with ppo.action_std: how much of the
    /// kick survives the trainer's own exploration. Seeded by --seed.
    #[arg(long, value_name = "STD", value_parser = parse_std, conflicts_with = "push_sweep")]
    pub action_noise: Option<f64>,
    /// Episode reward whose first training step is reported (read from the run's metrics.csv).
    #[arg(long, default_value_t = 35.0, value_name = "REWARD")]
    pub reward_threshold: f64,
    /// Also write the full result (per-episode values included) as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Push-robustness curve instead of one evaluation: forces START:STOP:STEP [N] (e.g. 0:250:25),
    /// each with --episodes pushed episodes, in both push modes (sustained and the thesis's one
    /// substep), the policy and the demonstration side by side in one batched run (every force sees
    /// the same push times and directions). Writes push.json and push.png into --out.
    #[arg(long, value_name = "START:STOP:STEP", value_parser = parse_sweep,
          conflicts_with_all = ["push", "thesis_push", "json", "perturbed"])]
    pub push_sweep: Option<ForceSweep>,
    /// Folder for push.json and push.png of --push-sweep (default: the policy's run directory when
    /// `train` made it, else runs/push-<the policy's folder>, e.g. for a shipped policy under
    /// policies/; runs/push-demonstration for the demonstration alone).
    #[arg(long, value_name = "DIR", requires = "push_sweep")]
    pub out: Option<PathBuf>,
}

fn parse_std(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=10.0).contains(&v) => Ok(v),
        _ => Err(format!("{s:?}: expected a std in [0, 10] (action units)")),
    }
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

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    let src = args.source.resolve()?;
    if let Some(ForceSweep(forces)) = &args.push_sweep {
        return run_sweep(args, &src, forces);
    }
    if let Some(p) = &args.json {
        // Before minutes of compile and simulation, not after them.
        kick_engine::atomic::check_writable(p).context("--json: cannot write the result")?;
    }
    let what = match &src.policy {
        Some(p) => p.display().to_string(),
        None => "the demonstration replay".to_string(),
    };
    eprintln!(
        "evaluating {what}: {} episodes from kick time 0 (compiling first; about a minute on CPU) ...",
        args.episodes
    );
    eprintln!("{}", src.physics_note());
    let mut kw = serde_json::Map::new();
    kw.insert("seed".into(), args.push.seed.into());
    kw.insert(
        "push".into(),
        args.push.push.map(Value::from).unwrap_or(Value::Null),
    );
    kw.insert("push_mode".into(), args.push.mode().into());
    kw.insert("stable_rule".into(), args.stable_rule.as_str().into());
    kw.insert("reward_threshold".into(), args.reward_threshold.into());
    kw.insert("perturbed".into(), args.perturbed.into());
    kw.insert(
        "action_noise".into(),
        args.action_noise.unwrap_or(0.0).into(),
    );
    let mut result = call_python(&src, "evaluate", &[args.episodes.into()], &kw)?;
    if let Some(obj) = result.as_object_mut() {
        obj.insert(
            "run_dir".into(),
            src.run_dir
                .as_ref()
                .map(|d| Value::from(d.display().to_string()))
                .unwrap_or(Value::Null),
        );
        obj.insert("config_digest".into(), src.cfg.digest().into());
        let (runs, trained) = src.physics_json();
        obj.insert("physics".into(), runs);
        obj.insert("trained_physics".into(), trained);
    }
    println!("{}", format_table(&result));
    println!("{}", src.physics_note());
    if let Some(p) = &args.json {
        kick_engine::atomic::write_atomic(p, serde_json::to_string_pretty(&result)?.as_bytes())
            .context("--json: cannot write the result")?;
        println!("result: {}", p.display());
    }
    Ok(())
}

/// The sweep as a table: one row per force, fall rate and ball distance per curve.
pub fn format_sweep(r: &Value) -> String {
    let curves = sweep_curves(r);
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
        r["episodes"], r["seed"], r["window_s"].as_f64().unwrap_or(f64::NAN)
    );
    out
}

/// Where a sweep goes without --out: into the policy's own run directory when `orchestrator train`
/// made it (marked as a train run), else runs/push-<folder of the policy> (a shipped policy's folder
/// under policies/ stays as it shipped), or runs/push-demonstration for the demonstration alone.
fn default_sweep_dir(
    policy: Option<&std::path::Path>,
    run_dir: Option<&std::path::Path>,
) -> PathBuf {
    match (policy, run_dir) {
        (Some(_), Some(run)) if run.join(crate::run_dir::MARKER).is_file() => run.to_path_buf(),
        (Some(p), run) => {
            let name = run
                .and_then(|r| std::fs::canonicalize(r).ok())
                .and_then(|r| r.file_name().map(|n| n.to_string_lossy().into_owned()))
                .or_else(|| p.file_stem().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| "policy".into());
            PathBuf::from("runs").join(format!("push-{name}"))
        }
        (None, _) => PathBuf::from("runs").join("push-demonstration"),
    }
}

fn run_sweep(args: &Args, src: &Source, forces: &[f64]) -> Result<()> {
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_sweep_dir(src.policy.as_deref(), src.run_dir.as_deref()));
    // A new --out folder is made now and removed again if the sweep fails before writing into it.
    let made = !out_dir.exists();
    if made {
        std::fs::create_dir_all(&out_dir)
            .with_context(|| format!("--out: cannot create {}", out_dir.display()))?;
    }
    let result = sweep_into(args, src, forces, &out_dir);
    if result.is_err() && made {
        let _ = std::fs::remove_dir(&out_dir);
    }
    result
}

fn sweep_into(args: &Args, src: &Source, forces: &[f64], out_dir: &std::path::Path) -> Result<()> {
    let (json_path, png_path) = (out_dir.join("push.json"), out_dir.join("push.png"));
    for p in [&json_path, &png_path] {
        kick_engine::atomic::check_writable(p).context("--out: cannot write the sweep")?;
    }
    let who = if src.policy.is_some() {
        "the policy and the demonstration"
    } else {
        "the demonstration"
    };
    eprintln!(
        "push sweep of {who}: {} forces x 2 push modes x {} episodes in one batched run (compiling first; \
         minutes on a CPU) ...",
        forces.len(),
        args.episodes
    );
    let mut kw = serde_json::Map::new();
    kw.insert("seed".into(), args.push.seed.into());
    kw.insert("stable_rule".into(), args.stable_rule.as_str().into());
    let forces_json: Vec<Value> = forces.iter().map(|&f| Value::from(f)).collect();
    let mut result = call_python(
        src,
        "push_sweep",
        &[Value::Array(forces_json), args.episodes.into()],
        &kw,
    )?;
    if let Some(obj) = result.as_object_mut() {
        obj.insert("config_digest".into(), src.cfg.digest().into());
        let (runs, trained) = src.physics_json();
        obj.insert("physics".into(), runs);
        obj.insert("trained_physics".into(), trained);
    }
    println!("{}", format_sweep(&result));
    println!("{}", src.physics_note());
    // Both or neither: push.json never lands without the push.png drawn from it.
    let json = serde_json::to_string_pretty(&result)?;
    let png = crate::plot::push_png_bytes(
        &sweep_curves(&result),
        result["episodes"].as_u64().unwrap_or(0),
    )?;
    kick_engine::atomic::write_atomic_all(&[(&json_path, json.as_bytes()), (&png_path, &png)])
        .context("--out: cannot write the sweep")?;
    println!("wrote {} and {}", json_path.display(), png_path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sweep_writes_into_a_train_run_but_never_into_a_shipped_policys_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("my-run");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join(crate::run_dir::MARKER), "train\n").unwrap();
        let policy = run.join("policy.safetensors");
        assert_eq!(default_sweep_dir(Some(&policy), Some(&run)), run);
        // A shipped policy's folder (no marker: made by hand from a run) stays as it shipped.
        let shipped = crate::paths::project_root().join("policies/residual-kick-converged-cpu");
        let p = shipped.join("policy.safetensors");
        assert_eq!(
            default_sweep_dir(Some(&p), Some(&shipped)),
            std::path::Path::new("runs/push-residual-kick-converged-cpu")
        );
        assert_eq!(
            default_sweep_dir(None, None),
            std::path::Path::new("runs/push-demonstration")
        );
    }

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
