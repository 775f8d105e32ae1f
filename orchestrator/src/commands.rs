//! Kicks on command (`eval --command-grid`): a grid of commanded kick directions and foot speeds, each
//! planned by the kick engine and evaluated in converged physics, with the direction and distance each
//! command achieved, a table and a polar plot.

use crate::inputs::{call_python, SourceArgs};
use anyhow::{bail, Context, Result};
use serde::Serialize;
use serde_json::Value;

/// The commanded kick directions [deg] of `--command-grid`, in increasing order.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionGrid(pub Vec<f64>);

/// Directions `START:STOP:STEP` in degrees (STOP included when the steps reach it), within ±90 deg.
pub fn parse_directions(s: &str) -> std::result::Result<DirectionGrid, String> {
    let v: Vec<f64> = s
        .split(':')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("{p:?} is not a number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    let [start, stop, step] = v[..] else {
        return Err(format!(
            "{s:?}: expected START:STOP:STEP in degrees, e.g. -30:30:15"
        ));
    };
    if start < -90.0 || stop > 90.0 {
        return Err(format!(
            "{s:?}: directions must lie within -90..90 deg (0 = straight ahead, positive to the left)"
        ));
    }
    crate::sweep::grid_values(s, start, stop, step, 32, "directions").map(DirectionGrid)
}

/// The commanded flying-foot speeds [m/s] of `--command-speeds`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedList(pub Vec<f64>);

/// Speeds, comma-separated, each in (0, 3] m/s.
pub fn parse_speeds(s: &str) -> std::result::Result<SpeedList, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("{p:?} is not a number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    if v.is_empty() || v.len() > 8 {
        return Err(format!("{s:?}: give 1-8 speeds, e.g. 0.5,0.6724,0.85"));
    }
    if let Some(bad) = v
        .iter()
        .find(|x| !(x.is_finite() && **x > 0.0 && **x <= 3.0))
    {
        return Err(format!("{s:?}: speed {bad} is not in (0, 3] m/s"));
    }
    Ok(SpeedList(v))
}

/// Every (direction [deg], speed [m/s]) of a grid: speeds outer, directions inner.
fn commands<'a>(
    directions: &'a DirectionGrid,
    speeds: &'a [f64],
) -> impl Iterator<Item = (f64, f64)> + 'a {
    speeds
        .iter()
        .flat_map(move |&v| directions.0.iter().map(move |&d| (d, v)))
}

/// The folder of one command's reference under `reference --command-grid --out`.
pub fn command_folder(direction_deg: f64, speed: f64) -> String {
    format!("dir{direction_deg:+}_speed{speed:.3}")
}

/// `reference --command-grid`: the engine's plan of `base` for every commanded direction and speed,
/// each written into its own folder under `out`, and `out/commands.json` (`deepkick.reference_set`
/// version 1) listing them. Unplannable commands are listed with the engine's reason; none planned
/// is an error that leaves no `out` folder behind.
pub fn plan_grid(
    params: &str,
    base: &kick_engine::engine::KickGoal,
    directions: &DirectionGrid,
    speeds: &[f64],
    rate: f64,
    walkready: &str,
    out: &std::path::Path,
) -> Result<()> {
    let mut planned = Vec::new();
    let mut index = Vec::new();
    for (dir, speed) in commands(directions, speeds) {
        let goal = kick_engine::engine::KickGoal {
            direction: dir.to_radians(),
            speed,
            ..*base
        };
        match crate::demonstration::build(params, &goal, rate, walkready) {
            Ok(t) => {
                let folder = command_folder(dir, speed);
                println!(
                    "{dir:+6.1} deg, {speed:.3} m/s: {} foot, {:.3} s, kick at {:.3} s -> {folder}/",
                    t.meta.kicking_side.name(),
                    t.meta.duration,
                    t.meta.t_kick
                );
                index.push(
                    serde_json::json!({"direction_deg": dir, "speed": speed, "folder": folder}),
                );
                planned.push((folder, t));
            }
            Err(e) if is_unplannable(&e) => {
                println!("{dir:+6.1} deg, {speed:.3} m/s: not plannable: {e:#}");
                index.push(serde_json::json!({"direction_deg": dir, "speed": speed,
                                              "unplannable": format!("{e:#}")}));
            }
            Err(e) => return Err(e),
        }
    }
    if planned.is_empty() {
        bail!(
            "the engine could plan none of the commands: narrow --command-grid or --command-speeds"
        );
    }
    crate::paths::write_into(out, "--out", || {
        for (folder, t) in &planned {
            crate::demonstration::write_all(t, &out.join(folder))?;
        }
        let json = serde_json::to_string_pretty(&serde_json::json!({
            "format": "deepkick.reference_set",
            "version": 1,
            "kick_params": params,
            "ball": base.ball,
            "rate_hz": rate,
            "commands": index,
        }))?;
        kick_engine::atomic::write_atomic(&out.join("commands.json"), json.as_bytes())?;
        Ok(())
    })?;
    println!(
        "wrote {} references and {}",
        planned.len(),
        out.join("commands.json").display()
    );
    Ok(())
}

/// What one command achieved (`commands.json`).
#[derive(Debug, Clone, Serialize)]
pub struct CommandResult {
    /// Commanded direction [deg], positive to the left.
    pub direction_deg: f64,
    /// Commanded flying-foot speed [m/s].
    pub speed: f64,
    /// Why the engine could not plan this command (then no episode ran).
    pub unplannable: Option<String>,
    /// Mean ball distance [m] over the episodes.
    pub ball_distance: Option<f64>,
    /// Share of the episodes that fell.
    pub fall_rate: Option<f64>,
    /// Signed launch-direction error [deg] (achieved minus commanded), mean over the episodes that
    /// stood and moved the ball.
    pub direction_error_deg: Option<f64>,
    /// Mean absolute launch-direction error [deg] over those episodes.
    pub abs_direction_error_deg: Option<f64>,
}

impl CommandResult {
    /// A command the engine could not plan, and why.
    pub fn unplannable(direction_deg: f64, speed: f64, why: String) -> CommandResult {
        CommandResult {
            direction_deg,
            speed,
            unplannable: Some(why),
            ball_distance: None,
            fall_rate: None,
            direction_error_deg: None,
            abs_direction_error_deg: None,
        }
    }

    /// The direction the ball went [deg].
    pub fn achieved_deg(&self) -> Option<f64> {
        self.direction_error_deg.map(|e| self.direction_deg + e)
    }
}

/// The sweep's summary over the commands that were planned and stood.
#[derive(Debug, Clone, Serialize)]
pub struct CommandSummary {
    /// Commands planned and evaluated.
    pub evaluated: usize,
    /// Commands the engine could not plan.
    pub unplannable: usize,
    /// Median of the commands' mean absolute direction errors [deg].
    pub median_abs_direction_error_deg: Option<f64>,
    /// Their 90th percentile [deg].
    pub p90_abs_direction_error_deg: Option<f64>,
    /// Largest fall rate of any evaluated command.
    pub worst_fall_rate: Option<f64>,
}

/// `eval --command-grid`'s result.
pub struct Grid {
    /// Per command, in grid order.
    pub results: Vec<CommandResult>,
    /// Over the commands that ran.
    pub summary: CommandSummary,
    /// The physics that ran the episodes, e.g. "physics: MuJoCo C, Newton 100 / 50".
    pub physics: String,
}

/// `eval --command-grid` over the demonstration: per command, the engine's plan evaluated in
/// `episodes` episodes (perturbed as the config says when `perturbed`).
pub fn evaluate_grid(
    source: &SourceArgs,
    directions: &DirectionGrid,
    speeds: &[f64],
    episodes: u32,
    perturbed: bool,
    seed: u64,
) -> Result<Grid> {
    if source.policy.is_some() || !source.demonstration {
        bail!(
            "--command-grid evaluates the demonstration (--demonstration): the shipped policies take \
             no command input, they kick towards the one goal they were trained for"
        );
    }
    let mut results = Vec::new();
    let mut physics = None;
    for (dir, speed) in commands(directions, speeds) {
        let mut args = source.clone();
        args.config
            .set
            .push(format!("kick.direction={}", dir.to_radians()));
        args.config.set.push(format!("kick.speed={speed}"));
        let src = match args.resolve() {
            Ok(s) => s,
            // Only the engine's own refusal (a goal it cannot plan or reach) is a result of the
            // sweep; a bad config is the user's error.
            Err(e) if is_unplannable(&e) => {
                eprintln!("  {dir:+6.1} deg, {speed:.3} m/s: not plannable: {e:#}");
                results.push(CommandResult::unplannable(dir, speed, format!("{e:#}")));
                continue;
            }
            Err(e) => return Err(e),
        };
        physics.get_or_insert_with(|| src.physics_note());
        let kw = crate::evaluation::EvaluateOptions::plain(seed, perturbed).kwargs();
        let r = call_python(&src, "evaluate", &[episodes.into()], &kw)
            .with_context(|| format!("command {dir} deg, {speed} m/s"))?;
        let res = result_of(dir, speed, &r);
        eprintln!(
            "  {dir:+6.1} deg, {speed:.3} m/s: ball {} m, launch {} deg, falls {}",
            fmt(res.ball_distance, 3),
            fmt(res.achieved_deg(), 1),
            fmt(res.fall_rate.map(|f| 100.0 * f), 0) + " %",
        );
        results.push(res);
    }
    let summary = summarize(&results);
    if summary.evaluated == 0 {
        bail!(
            "the engine could plan none of the commands: narrow --command-grid or --command-speeds"
        );
    }
    Ok(Grid {
        results,
        summary,
        physics: physics.unwrap_or_default(),
    })
}

/// The engine's refusal of a goal: IK out of reach along the motion, or a goal it does not accept.
fn is_unplannable(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<kick_engine::Error>().is_some_and(|k| {
            matches!(
                k,
                kick_engine::Error::Unreachable { .. }
                    | kick_engine::Error::Goal(_)
                    | kick_engine::Error::Ik(_)
            )
        })
    })
}

fn result_of(dir: f64, speed: f64, r: &Value) -> CommandResult {
    let per = &r["per_episode"];
    let errs: Vec<f64> = per["direction_error_deg"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default();
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let abs: Vec<f64> = errs.iter().map(|e| e.abs()).collect();
    CommandResult {
        direction_deg: dir,
        speed,
        unplannable: None,
        ball_distance: r["ball_distance"]["mean"].as_f64(),
        fall_rate: r["fall_rate"].as_f64(),
        direction_error_deg: mean(&errs),
        abs_direction_error_deg: mean(&abs),
    }
}

/// Median and 90th percentile (nearest rank) of the evaluated commands' direction errors.
pub fn summarize(results: &[CommandResult]) -> CommandSummary {
    let mut errs: Vec<f64> = results
        .iter()
        .filter_map(|r| r.abs_direction_error_deg)
        .collect();
    errs.sort_by(f64::total_cmp);
    let rank = |q: f64| {
        (!errs.is_empty())
            .then(|| errs[((q * errs.len() as f64).ceil() as usize).clamp(1, errs.len()) - 1])
    };
    let evaluated: Vec<&CommandResult> =
        results.iter().filter(|r| r.unplannable.is_none()).collect();
    CommandSummary {
        evaluated: evaluated.len(),
        unplannable: results.len() - evaluated.len(),
        median_abs_direction_error_deg: if errs.is_empty() {
            None
        } else if errs.len() % 2 == 1 {
            Some(errs[errs.len() / 2])
        } else {
            Some(0.5 * (errs[errs.len() / 2 - 1] + errs[errs.len() / 2]))
        },
        p90_abs_direction_error_deg: rank(0.9),
        worst_fall_rate: evaluated
            .iter()
            .filter_map(|r| r.fall_rate)
            .max_by(f64::total_cmp),
    }
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// The table `eval --command-grid` prints.
pub fn format_commands(results: &[CommandResult], s: &CommandSummary) -> String {
    let mut out = String::from(
        "commanded [deg]  speed [m/s]  ball [m]  launched [deg]  error [deg]  fallen\n",
    );
    for r in results {
        if let Some(why) = &r.unplannable {
            let short: String = why.chars().take(70).collect();
            out += &format!(
                "{:>15.1}  {:>11.3}  not plannable: {short}\n",
                r.direction_deg, r.speed
            );
            continue;
        }
        out += &format!(
            "{:>15.1}  {:>11.3}  {:>8}  {:>14}  {:>11}  {:>5} %\n",
            r.direction_deg,
            r.speed,
            fmt(r.ball_distance, 3),
            fmt(r.achieved_deg(), 1),
            fmt(r.direction_error_deg, 1),
            fmt(r.fall_rate.map(|f| 100.0 * f), 0),
        );
    }
    out += &format!(
        "direction error over {} commands: median {} deg, p90 {} deg; {} not plannable; worst fall rate {} %",
        s.evaluated,
        fmt(s.median_abs_direction_error_deg, 1),
        fmt(s.p90_abs_direction_error_deg, 1),
        s.unplannable,
        fmt(s.worst_fall_rate.map(|f| 100.0 * f), 0),
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(dir: f64, err: Option<f64>, plannable: bool) -> CommandResult {
        CommandResult {
            direction_deg: dir,
            speed: 0.6,
            unplannable: (!plannable).then(|| "out of reach".into()),
            ball_distance: plannable.then_some(1.0),
            fall_rate: plannable.then_some(0.0),
            direction_error_deg: err,
            abs_direction_error_deg: err.map(f64::abs),
        }
    }

    #[test]
    fn a_direction_grid_includes_its_end_and_refuses_what_is_not_a_grid() {
        assert_eq!(
            parse_directions("-30:30:15").unwrap().0,
            vec![-30.0, -15.0, 0.0, 15.0, 30.0]
        );
        assert_eq!(parse_directions("0:10:4").unwrap().0, vec![0.0, 4.0, 8.0]);
        for bad in [
            "-30:30",
            "30:-30:15",
            "0:10:0",
            "-120:0:30",
            "a:1:1",
            "0:90:1",
        ] {
            assert!(parse_directions(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_speeds("0.5, 0.8").unwrap().0, vec![0.5, 0.8]);
        for bad in ["", "0", "-1", "4", "x", "1,2,3,1,2,3,1,2,3"] {
            assert!(parse_speeds(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_summary_takes_median_and_p90_over_the_commands_that_ran() {
        let rs = vec![
            r(-30.0, Some(-4.0), true),
            r(-15.0, Some(1.0), true),
            r(0.0, Some(2.0), true),
            r(15.0, Some(-3.0), true),
            r(30.0, None, false),
        ];
        let s = summarize(&rs);
        assert_eq!((s.evaluated, s.unplannable), (4, 1));
        assert_eq!(s.median_abs_direction_error_deg, Some(2.5));
        assert_eq!(s.p90_abs_direction_error_deg, Some(4.0));
        assert_eq!(rs[0].achieved_deg(), Some(-34.0));
        let table = format_commands(&rs, &s);
        assert!(table.contains("not plannable: out of reach"), "{table}");
        assert!(
            table.contains("median 2.5 deg, p90 4.0 deg; 1 not plannable"),
            "{table}"
        );
    }

    #[test]
    fn the_top_view_draws_a_dot_where_each_planned_ball_stopped() {
        let blue = |png: &[u8]| {
            let img = image::load_from_memory(png).unwrap().to_rgb8();
            assert_eq!(img.dimensions(), (900, 900));
            img.pixels().filter(|p| p.0 == [31, 119, 180]).count()
        };
        let planned = vec![r(0.0, Some(2.0), true), r(20.0, Some(-1.0), true)];
        let only_rays = vec![r(0.0, None, false), r(20.0, None, false)];
        let dots = blue(&crate::plot::commands_png_bytes(&planned).unwrap());
        assert!(dots > 150, "{dots} dot pixels");
        assert_eq!(
            blue(&crate::plot::commands_png_bytes(&only_rays).unwrap()),
            0
        );
    }
}
