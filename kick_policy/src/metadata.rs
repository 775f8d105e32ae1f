//! The `deepkick` JSON metadata of a policy file: its typed form and the checks that do not need
//! the tensors (the tensor checks live in [`crate::policy`]).

use serde::{Deserialize, Serialize};

use crate::activation::Activation;
use crate::error::InvalidPolicy;

/// Format name stored in `metadata.format`.
pub const POLICY_FORMAT: &str = "deepkick.policy";
/// The only format version this reader understands.
pub const POLICY_VERSION: i64 = 1;
/// Number of leg joints a `"joint"` action drives.
pub const NUM_LEG_JOINTS: usize = 12;

/// The parsed `__metadata__["deepkick"]` object of a policy file (see docs/contracts.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyMetadata {
    /// Always [`POLICY_FORMAT`].
    pub format: String,
    /// Always [`POLICY_VERSION`].
    pub version: i64,
    /// What the network input is made of.
    pub observation: ObservationSpec,
    /// Normalised observations are clipped to `[-obs_clip, obs_clip]` when `obs_clip > 0`.
    pub obs_clip: f64,
    /// Hidden-layer activation.
    pub activation: Activation,
    /// Layer widths including input and output, e.g. `[1, 512, 512, 12]`.
    pub layers: Vec<usize>,
    /// What the network output means.
    pub action: ActionSpec,
    /// Simulation and control rates the policy was trained at.
    pub rates: Rates,
    /// The physics that trained it (absent in files written before 2026-12-22, all trained on MJX).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<TrainingPhysics>,
    /// sha256 of the resolved config JSON used for training.
    pub config_digest: String,
    /// Digest of the reference trajectory used for training.
    pub reference_digest: String,
    /// Free-form producer string (tool and version).
    pub created_by: String,
}

/// `metadata.observation`: the named state and its ordered components.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObservationSpec {
    /// State name, e.g. `"PhaseState"`.
    pub name: String,
    /// Components in network-input order.
    pub components: Vec<ComponentSpec>,
    /// Total size (sum of the component sizes).
    pub size: usize,
}

/// One entry of `metadata.observation.components`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ComponentSpec {
    /// Component name, e.g. `"orientation"`.
    pub name: String,
    /// Number of values it contributes.
    pub size: usize,
}

/// `metadata.action`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionSpec {
    /// Action type: `"joint"`, `"cartesian"` or `"residual"` (see [`crate::action`]).
    #[serde(rename = "type")]
    pub kind: String,
    /// Number of action values (12 for both types).
    pub size: usize,
    /// Joint names in target order.
    pub joint_order: Vec<String>,
    /// Joint target for action value -1 (rad); for `"cartesian"` the lower joint limits the IK keeps.
    pub low: Vec<f64>,
    /// Joint target for action value +1 (rad); for `"cartesian"` the upper joint limits.
    pub high: Vec<f64>,
    /// The sole-pose mapping of a `"cartesian"` action (absent for `"joint"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cartesian: Option<crate::action::CartesianSpec>,
    /// The reference table and scale of a `"residual"` action (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual: Option<crate::action::ResidualSpec>,
}

/// `metadata.rates`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rates {
    /// Physics rate (Hz).
    pub physics_hz: f64,
    /// Policy rate (Hz): `act` is meant to be called this often.
    pub control_hz: f64,
}

/// `metadata.physics`: the simulator and contact solver a policy was trained in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingPhysics {
    /// `"mjx"` (MuJoCo XLA), `"mujoco"` (MuJoCo C) or `"warp"` (MuJoCo Warp through MJX).
    pub backend: String,
    /// Constraint solver, `"newton"`.
    pub solver: String,
    /// Solver iterations.
    pub iterations: u32,
    /// Line-search iterations.
    pub ls_iterations: u32,
    /// Solver tolerance.
    pub tolerance: f64,
    /// Friction cone, `"pyramidal"` (MuJoCo's default; files written before the key) or `"elliptic"`.
    #[serde(default = "pyramidal")]
    pub cone: String,
}

fn pyramidal() -> String {
    "pyramidal".into()
}

impl TrainingPhysics {
    /// E.g. "MuJoCo C, Newton 100 / 50" or "MJX, Newton 5 / 5".
    pub fn label(&self) -> String {
        let name = match self.backend.as_str() {
            "mujoco" => "MuJoCo C",
            "warp" => "MuJoCo Warp",
            _ => "MJX",
        };
        let cone = if self.cone == "elliptic" {
            ", elliptic cone"
        } else {
            ""
        };
        format!(
            "{name}, Newton {} / {}{cone}",
            self.iterations, self.ls_iterations
        )
    }
}

fn bad(msg: impl Into<String>) -> InvalidPolicy {
    InvalidPolicy::BadMetadata(msg.into())
}

impl PolicyMetadata {
    /// Parses and checks the metadata JSON string.
    ///
    /// The format name and version are checked before the rest is deserialised, so that a file of a
    /// newer version reports "unknown format version N" rather than a confusing missing-key error.
    pub fn parse(json: &str) -> Result<PolicyMetadata, InvalidPolicy> {
        let value: serde_json::Value =
            serde_json::from_str(json).map_err(|e| bad(format!("not valid JSON: {e}")))?;
        let obj = value
            .as_object()
            .ok_or_else(|| bad("the `deepkick` metadata is not a JSON object"))?;
        match obj.get("format") {
            Some(serde_json::Value::String(f)) if f == POLICY_FORMAT => {}
            Some(serde_json::Value::String(f)) => {
                return Err(InvalidPolicy::UnknownFormat(f.clone()))
            }
            Some(other) => return Err(bad(format!("`format` must be a string, got {other}"))),
            None => return Err(bad("missing key `format`")),
        }
        match obj.get("version") {
            Some(v) => match v.as_i64() {
                Some(POLICY_VERSION) => {}
                Some(n) => return Err(InvalidPolicy::UnknownVersion(n)),
                None => return Err(bad(format!("`version` must be an integer, got {v}"))),
            },
            None => return Err(bad("missing key `version`")),
        }
        let meta: PolicyMetadata = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
        meta.validate()?;
        Ok(meta)
    }

    /// Checks the internal consistency of the metadata (sizes, ranges, names).
    pub fn validate(&self) -> Result<(), InvalidPolicy> {
        let obs = &self.observation;
        if obs.name.is_empty() {
            return Err(bad("observation.name is empty"));
        }
        if obs.components.is_empty() {
            return Err(bad("observation.components is empty"));
        }
        let mut sum = 0usize;
        for c in &obs.components {
            if c.size == 0 {
                return Err(bad(format!(
                    "observation component `{}` has size 0",
                    c.name
                )));
            }
            sum = sum.saturating_add(c.size);
        }
        if sum != obs.size {
            return Err(bad(format!(
                "observation components sum to {sum} values but observation.size is {}",
                obs.size
            )));
        }
        if !self.obs_clip.is_finite() || self.obs_clip < 0.0 {
            return Err(bad(format!(
                "obs_clip must be finite and >= 0, got {}",
                self.obs_clip
            )));
        }
        if self.layers.len() < 2 {
            return Err(bad(format!(
                "layers must list at least input and output sizes, got {:?}",
                self.layers
            )));
        }
        if let Some(i) = self.layers.iter().position(|&n| n == 0) {
            return Err(bad(format!("layers[{i}] is 0 in {:?}", self.layers)));
        }
        if self.layers[0] != obs.size {
            return Err(bad(format!(
                "layers[0] = {} but observation.size = {}",
                self.layers[0], obs.size
            )));
        }
        let out = *self.layers.last().expect("len >= 2 checked above");
        if out != self.action.size {
            return Err(bad(format!(
                "last layer size {out} but action.size = {}",
                self.action.size
            )));
        }
        self.action.validate()?;
        let r = &self.rates;
        if !(r.physics_hz.is_finite()
            && r.physics_hz > 0.0
            && r.control_hz.is_finite()
            && r.control_hz > 0.0)
        {
            return Err(bad(format!(
                "rates must be finite and > 0, got physics_hz = {}, control_hz = {}",
                r.physics_hz, r.control_hz
            )));
        }
        Ok(())
    }
}

impl ActionSpec {
    fn validate(&self) -> Result<(), InvalidPolicy> {
        if !["joint", "cartesian", "residual"].contains(&self.kind.as_str()) {
            return Err(bad(format!(
                "unknown action.type {:?} (version 1 knows \"joint\", \"cartesian\" and \"residual\")",
                self.kind
            )));
        }
        if self.size != NUM_LEG_JOINTS {
            return Err(bad(format!(
                "action.size is {} but a {} action has {NUM_LEG_JOINTS} values",
                self.size, self.kind
            )));
        }
        if self.joint_order.len() != NUM_LEG_JOINTS {
            return Err(bad(format!(
                "action.joint_order has {} names, expected {NUM_LEG_JOINTS}",
                self.joint_order.len()
            )));
        }
        for (i, name) in self.joint_order.iter().enumerate() {
            if name.is_empty() {
                return Err(bad(format!("action.joint_order[{i}] is empty")));
            }
            if self.joint_order[..i].contains(name) {
                return Err(bad(format!("action.joint_order lists {name:?} twice")));
            }
        }
        for (key, v) in [("low", &self.low), ("high", &self.high)] {
            if v.len() != NUM_LEG_JOINTS {
                return Err(bad(format!(
                    "action.{key} has {} values, expected {NUM_LEG_JOINTS}",
                    v.len()
                )));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!("action.{key}[{i}] is not finite")));
            }
        }
        for i in 0..NUM_LEG_JOINTS {
            if self.low[i] >= self.high[i] {
                return Err(bad(format!(
                    "joint {} ({}): low {} is not below high {}",
                    i, self.joint_order[i], self.low[i], self.high[i]
                )));
            }
        }
        if self.kind == "cartesian" {
            crate::action::check_cartesian(self).map_err(|e| bad(e.to_string()))?;
        }
        if self.kind == "residual" {
            crate::action::check_residual(self).map_err(|e| bad(e.to_string()))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_physics_record_without_a_cone_is_mujocos_pyramid_and_an_elliptic_one_says_so() {
        let old = r#"{"backend": "mujoco", "solver": "newton", "iterations": 100, "ls_iterations": 50, "tolerance": 1e-8}"#;
        let p: TrainingPhysics = serde_json::from_str(old).unwrap();
        assert_eq!(p.cone, "pyramidal");
        assert_eq!(p.label(), "MuJoCo C, Newton 100 / 50");
        let new = old.replace('}', r#", "cone": "elliptic"}"#);
        let e: TrainingPhysics = serde_json::from_str(&new).unwrap();
        assert_eq!(e.label(), "MuJoCo C, Newton 100 / 50, elliptic cone");
    }

    #[test]
    fn each_backend_names_its_physics() {
        let of = |backend: &str| TrainingPhysics {
            backend: backend.into(),
            solver: "newton".into(),
            iterations: 5,
            ls_iterations: 5,
            tolerance: 1e-8,
            cone: "pyramidal".into(),
        };
        assert_eq!(of("mjx").label(), "MJX, Newton 5 / 5");
        assert_eq!(of("warp").label(), "MuJoCo Warp, Newton 5 / 5");
        assert_eq!(of("mujoco").label(), "MuJoCo C, Newton 5 / 5");
    }
}
