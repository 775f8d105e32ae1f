//! Study files (`orchestrator study --spec`): variants, grid axes and the report's table, read and
//! checked before anything trains.

use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::path::Path;

/// A study file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Preset every variant starts from.
    #[serde(default)]
    pub preset: Option<String>,
    /// `--set` overrides for every variant (before the variant's own).
    #[serde(default)]
    pub set: Vec<String>,
    /// The variants (may be none when axes make them).
    #[serde(default)]
    pub variant: Vec<Variant>,
    /// Grid axes: the variants are every [[variant]] (or one empty one) crossed with every value
    /// of every axis, in file order.
    #[serde(default)]
    pub axis: Vec<Axis>,
    /// The thesis-style report of a grid study (written by the results module).
    #[serde(default)]
    pub results: Option<ResultsSpec>,
}

/// One axis of a grid study.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The config key it varies, e.g. "env.observation".
    pub key: String,
    /// Its values (strings, numbers or booleans, as `--set key=value` takes them).
    pub values: Vec<toml::Value>,
    /// How each value appears in the variant names (default: the value itself).
    #[serde(default)]
    pub names: Vec<String>,
}

/// A value as `--set` and a variant name take it: strings bare, the rest as TOML writes them.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// One training of a study.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Name = run directory under --out.
    pub name: String,
    /// Its `--set` overrides.
    #[serde(default)]
    pub set: Vec<String>,
    /// A short description for the table.
    #[serde(default)]
    pub note: String,
    /// The (key, value) of each grid axis that made it (empty for a listed variant).
    #[serde(skip)]
    pub axes: Vec<(String, String)>,
}

/// The variants of a grid: every listed variant (or one unnamed one) crossed with every axis value.
fn expand(spec: &Spec, path: &Path) -> Result<Vec<Variant>> {
    let mut out = if spec.variant.is_empty() {
        vec![Variant {
            name: String::new(),
            set: vec![],
            note: String::new(),
            axes: vec![],
        }]
    } else {
        spec.variant.clone()
    };
    for a in &spec.axis {
        if a.values.is_empty() {
            bail!("study {}: axis {:?} has no values", path.display(), a.key);
        }
        if !a.names.is_empty() && a.names.len() != a.values.len() {
            bail!(
                "study {}: axis {:?} has {} names for {} values",
                path.display(),
                a.key,
                a.names.len(),
                a.values.len()
            );
        }
        let mut next = Vec::new();
        for v in &out {
            for (i, value) in a.values.iter().enumerate() {
                let text = value_text(value);
                let label = a.names.get(i).cloned().unwrap_or_else(|| text.clone());
                let mut w = v.clone();
                w.name = if w.name.is_empty() {
                    label
                } else {
                    format!("{}-{label}", w.name)
                };
                w.set.push(format!("{}={text}", a.key));
                w.axes.push((a.key.clone(), text));
                next.push(w);
            }
        }
        out = next;
    }
    Ok(out)
}

/// Read and check a study file: names unique and usable as folder names, every variant's config
/// valid (so that no run starts when one would fail at once).
pub fn load_spec(path: &Path) -> Result<Spec> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read study {}", path.display()))?;
    let mut spec: Spec =
        toml::from_str(&text).with_context(|| format!("study {}", path.display()))?;
    if spec.variant.is_empty() && spec.axis.is_empty() {
        bail!("study {}: no [[variant]] and no [[axis]]", path.display());
    }
    spec.variant = expand(&spec, path)?;
    if let Some(r) = &spec.results {
        r.check(&spec.axis)
            .with_context(|| format!("study {}: [results]", path.display()))?;
    }
    let mut seen = std::collections::HashSet::new();
    for v in &spec.variant {
        let ok = !v.name.is_empty()
            && v.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            && !v.name.starts_with('.');
        if !ok {
            bail!(
                "study {}: variant name {:?} must be letters, digits, '-', '_' or '.'",
                path.display(),
                v.name
            );
        }
        if !seen.insert(v.name.clone()) {
            bail!(
                "study {}: variant {:?} appears twice",
                path.display(),
                v.name
            );
        }
        let args = crate::inputs::ConfigArgs {
            config: None,
            preset: spec.preset.clone(),
            set: spec.set.iter().chain(&v.set).cloned().collect(),
            backend: None,
        };
        args.resolve(None)
            .with_context(|| format!("study {}: variant {:?}", path.display(), v.name))?;
    }
    Ok(spec)
}

/// The `[results]` table of a study file.
#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
pub struct ResultsSpec {
    /// The axis keys that make one table row, e.g. ["env.observation", "env.action"]; the runs that
    /// differ only in the other axes (the seed) are its repeats.
    pub rows: Vec<String>,
    /// Evaluation episodes per trained policy (the thesis: ten trials).
    #[serde(default = "default_trials")]
    pub trials: u32,
    /// Whether those episodes are perturbed ([perturb] of the run's config, `eval --perturbed`).
    /// Deterministic episodes of a deterministic policy are all the same, so without perturbation
    /// "falls out of ten" can only be 0 or 10.
    #[serde(default = "default_true")]
    pub perturbed: bool,
    /// Forces of the push curves, START:STOP:STEP [N] (Figure 5.2: 0 to 250 N in steps of 10 N).
    #[serde(default = "default_sweep")]
    pub push_sweep: String,
    /// Pushed episodes per force (Figure 5.2: 50).
    #[serde(default = "default_push_episodes")]
    pub push_episodes: u32,
    /// How many of the best rows are pushed (Figure 5.2: three).
    #[serde(default = "default_best")]
    pub best: usize,
}

fn default_trials() -> u32 {
    10
}
fn default_true() -> bool {
    true
}
fn default_sweep() -> String {
    "0:250:10".into()
}
fn default_push_episodes() -> u32 {
    50
}
fn default_best() -> usize {
    3
}

impl ResultsSpec {
    /// Refuse a table whose rows name no axis, or counts that make no table.
    pub fn check(&self, axes: &[Axis]) -> Result<()> {
        if self.rows.is_empty() {
            bail!("rows is empty: name the axis keys of a row, e.g. [\"env.observation\", \"env.action\"]");
        }
        for r in &self.rows {
            if !axes.iter().any(|a| &a.key == r) {
                let keys: Vec<&str> = axes.iter().map(|a| a.key.as_str()).collect();
                bail!("rows names {r:?}, which is no [[axis]] key (axes: {keys:?})");
            }
        }
        if !(1..=1000).contains(&self.trials) {
            bail!("trials = {} is outside [1, 1000]", self.trials);
        }
        if !(1..=1000).contains(&self.push_episodes) {
            bail!(
                "push_episodes = {} is outside [1, 1000]",
                self.push_episodes
            );
        }
        if self.best > 10 {
            bail!("best = {} is outside [0, 10]", self.best);
        }
        crate::sweep::parse_sweep(&self.push_sweep)
            .map_err(|e| anyhow::anyhow!("push_sweep: {e}"))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_shipped_study_loads_with_every_variant_valid() {
        let dir = crate::paths::project_root().join("configs/studies");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let path = e.unwrap().path();
            if path.extension().and_then(|x| x.to_str()) != Some("toml") {
                continue;
            }
            let spec =
                super::load_spec(&path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            assert!(!spec.variant.is_empty(), "{}", path.display());
            n += 1;
        }
        assert!(n >= 10, "{n} studies");
    }
}
