//! The push sweep (`eval --push-sweep`, a study's push curves): its forces and its curves.

use crate::inputs::parse_force;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The forces [N] of `--push-sweep`, in increasing order.
#[derive(Debug, Clone)]
pub struct ForceSweep(pub Vec<f64>);

/// Forces of a sweep `START:STOP:STEP` (STOP included when the steps reach it).
pub fn parse_sweep(s: &str) -> std::result::Result<ForceSweep, String> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != 3 {
        return Err(format!(
            "{s:?}: expected START:STOP:STEP in newtons, e.g. 0:250:25"
        ));
    }
    let v: Vec<f64> = parts
        .iter()
        .map(|p| parse_force(p))
        .collect::<std::result::Result<_, _>>()?;
    grid_values(s, v[0], v[1], v[2], 64, "forces").map(ForceSweep)
}

/// The values START, START + STEP, ... up to STOP (included when the steps reach it) of the grid
/// written `s`, at most `max` of them (`what` names them in the error).
pub fn grid_values(
    s: &str,
    start: f64,
    stop: f64,
    step: f64,
    max: usize,
    what: &str,
) -> std::result::Result<Vec<f64>, String> {
    if !(start.is_finite() && stop.is_finite() && step.is_finite()) || step <= 0.0 || stop < start {
        return Err(format!(
            "{s:?}: needs STEP > 0 and STOP >= START (got start {start}, stop {stop}, step {step})"
        ));
    }
    let steps = ((stop - start) / step + 1e-9).floor();
    if !(steps < max as f64) {
        return Err(format!("{s:?} gives {} {what}; at most {max}", steps + 1.0));
    }
    Ok((0..=steps as usize)
        .map(|i| start + step * i as f64)
        .collect())
}

/// One push curve of a sweep: per force, the fall rate (with its standard error) and the ball
/// distance (mean, std); None where a value was not a number.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct SweepCurve {
    /// Share of the episodes that fell.
    pub fall_rate: Vec<Option<f64>>,
    /// Its binomial standard error.
    pub fall_rate_se: Vec<Option<f64>>,
    /// Mean ball distance [m].
    pub ball_distance_mean: Vec<Option<f64>>,
    /// Its std [m].
    pub ball_distance_std: Vec<Option<f64>>,
}

/// A push sweep (`eval --push-sweep`, push.json, `jax_env.evaluation.push_sweep`): the forces and,
/// per source ("policy", "demonstration") and push mode ("window", "thesis"), a curve.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Sweep {
    /// Push forces [N].
    pub forces: Vec<f64>,
    /// Episodes per force and curve.
    pub episodes: Option<u64>,
    /// Seed of the push draws.
    pub seed: Option<i64>,
    /// Push window [s].
    pub window_s: Option<f64>,
    /// Curves by source, then by push mode.
    pub curves: BTreeMap<String, BTreeMap<String, SweepCurve>>,
}

impl Sweep {
    /// The curve of `source` in push `mode`.
    pub fn curve(&self, source: &str, mode: &str) -> Option<&SweepCurve> {
        self.curves.get(source)?.get(mode)
    }
}

/// The curves of a sweep result for push.png and the printed table: (source, mode, curve).
pub fn sweep_curves(r: &Sweep) -> Vec<crate::plot::PushCurve> {
    let forces = &r.forces;
    let col = |v: &[Option<f64>]| -> Vec<f64> { v.iter().map(|x| x.unwrap_or(f64::NAN)).collect() };
    let mut out = Vec::new();
    for (src, dashed) in [("policy", false), ("demonstration", true)] {
        for (mode, how) in [("window", "sustained push"), ("thesis", "thesis push")] {
            let Some(c) = r.curve(src, mode) else {
                continue;
            };
            let (p, se) = (col(&c.fall_rate), col(&c.fall_rate_se));
            let (b, bs) = (col(&c.ball_distance_mean), col(&c.ball_distance_std));
            let zip3 = |a: &[f64], e: &[f64]| -> Vec<(f64, f64, f64)> {
                forces
                    .iter()
                    .zip(a.iter().zip(e))
                    .map(|(&f, (&v, &e))| (f, v, e))
                    .collect()
            };
            out.push(crate::plot::PushCurve {
                name: format!("{src}, {how}"),
                dashed,
                fall: zip3(&p, &se),
                ball: zip3(&b, &bs),
            });
        }
    }
    out
}
