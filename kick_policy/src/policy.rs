//! Loading a `deepkick.policy` safetensors file and running it.

use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::action::{ActionDecoder, ActionError};
use crate::activation::Activation;
use crate::error::{InvalidPolicy, PolicyError};
use crate::metadata::{PolicyMetadata, NUM_LEG_JOINTS};
use crate::network::{Dense, Mlp, Scratch};

/// Origin label used in errors for policies parsed from memory.
const BYTES_ORIGIN: &str = "<bytes>";

/// A loaded, validated policy: normaliser, MLP and action decoding. Immutable and `Send + Sync`;
/// per-call buffers live in a [`Scratch`] (or use an [`Actor`], which owns one).
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    metadata: PolicyMetadata,
    obs_mean: Vec<f32>,
    obs_std: Vec<f32>,
    obs_clip: f32,
    mlp: Mlp,
}

impl Policy {
    /// Reads and validates a policy file. Errors name the file and the problem.
    pub fn load(path: impl AsRef<Path>) -> Result<Policy, PolicyError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| PolicyError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        parse(&bytes).map_err(|problem| PolicyError::Invalid {
            origin: path.display().to_string(),
            problem,
        })
    }

    /// Parses and validates a policy from the bytes of a safetensors file. Never panics on bad input.
    pub fn from_bytes(bytes: &[u8]) -> Result<Policy, PolicyError> {
        parse(bytes).map_err(|problem| PolicyError::Invalid {
            origin: BYTES_ORIGIN.to_string(),
            problem,
        })
    }

    /// The full metadata.
    pub fn metadata(&self) -> &PolicyMetadata {
        &self.metadata
    }

    /// Observation size (network input width).
    pub fn obs_size(&self) -> usize {
        self.obs_mean.len()
    }

    /// Action size (network output width; 12 for a joint action).
    pub fn action_size(&self) -> usize {
        self.mlp.n_out()
    }

    /// Number of dense layers (hidden + output), i.e. `layer_sizes().len() - 1`.
    pub fn num_layers(&self) -> usize {
        self.mlp.layers().len()
    }

    /// Layer widths including input and output, e.g. `[1, 512, 512, 12]`.
    pub fn layer_sizes(&self) -> &[usize] {
        &self.metadata.layers
    }

    /// The dense layers, input first.
    pub fn layers(&self) -> &[Dense] {
        self.mlp.layers()
    }

    /// Hidden-layer activation.
    pub fn activation(&self) -> Activation {
        self.mlp.activation()
    }

    /// Observation normaliser mean.
    pub fn obs_mean(&self) -> &[f32] {
        &self.obs_mean
    }

    /// Observation normaliser standard deviation (all > 0).
    pub fn obs_std(&self) -> &[f32] {
        &self.obs_std
    }

    /// Clip bound of the normalised observation; 0 means no clipping.
    pub fn obs_clip(&self) -> f32 {
        self.obs_clip
    }

    /// Joint names in action order, as stored in the file.
    pub fn joint_order(&self) -> &[String] {
        &self.metadata.action.joint_order
    }

    /// Checks the file's joint order against the caller's canonical order (e.g.
    /// `kick_engine::joints::LEG_JOINTS`), which this crate deliberately does not hard-code.
    pub fn check_joint_order<S: AsRef<str>>(&self, expected: &[S]) -> Result<(), PolicyError> {
        let ours = self.joint_order();
        if ours.len() == expected.len() && ours.iter().zip(expected).all(|(a, b)| a == b.as_ref()) {
            Ok(())
        } else {
            Err(PolicyError::JointOrderMismatch {
                policy: ours.to_vec(),
                expected: expected.iter().map(|s| s.as_ref().to_string()).collect(),
            })
        }
    }

    /// Buffers for [`Policy::act_with`]; make one per thread and reuse it.
    pub fn scratch(&self) -> Scratch {
        self.mlp.scratch()
    }

    /// The deterministic action: the network's mean output clipped to [-1, 1].
    ///
    /// `obs` must have [`Policy::obs_size`] finite values and `out` [`Policy::action_size`] slots.
    /// Does not allocate when `scratch` came from [`Policy::scratch`].
    pub fn act_with(
        &self,
        obs: &[f32],
        out: &mut [f32],
        scratch: &mut Scratch,
    ) -> Result<(), PolicyError> {
        self.action_mean_with(obs, out, scratch)?;
        for a in out.iter_mut() {
            *a = a.clamp(-1.0, 1.0);
        }
        Ok(())
    }

    /// The raw network output (the Gaussian mean, before clipping), for parity checks against the
    /// training code.
    pub fn action_mean_with(
        &self,
        obs: &[f32],
        out: &mut [f32],
        scratch: &mut Scratch,
    ) -> Result<(), PolicyError> {
        let n = self.obs_size();
        if obs.len() != n {
            return Err(PolicyError::ObservationSizeMismatch {
                expected: n,
                got: obs.len(),
            });
        }
        if out.len() != self.action_size() {
            return Err(PolicyError::ActionSizeMismatch {
                expected: self.action_size(),
                got: out.len(),
            });
        }
        if let Some(index) = obs.iter().position(|v| !v.is_finite()) {
            return Err(PolicyError::NonFiniteObservation {
                index,
                value: obs[index],
            });
        }
        self.mlp.fit_scratch(scratch);
        let input = &mut scratch.h0[..n];
        for (((x, &o), &m), &s) in input
            .iter_mut()
            .zip(obs)
            .zip(&self.obs_mean)
            .zip(&self.obs_std)
        {
            *x = (o - m) / s;
        }
        if self.obs_clip > 0.0 {
            let c = self.obs_clip;
            for x in input.iter_mut() {
                *x = x.clamp(-c, c);
            }
        }
        self.mlp.forward_in_place(scratch, out);
        Ok(())
    }

    /// Decodes a joint action into 12 joint targets (rad) in [`Policy::joint_order`]:
    /// `low + (a + 1) / 2 * (high - low)`.
    ///
    /// Values outside [-1, 1] are clamped first, so the targets never leave `[low, high]` even for a
    /// raw mean from [`Policy::action_mean_with`]. A Cartesian policy needs the previous targets
    /// (IK-failure rule) and is an error here ([`ActionError::NeedsDecoder`]): use
    /// [`Policy::action_decoder`].
    pub fn joint_targets(&self, action: &[f32]) -> Result<[f64; NUM_LEG_JOINTS], PolicyError> {
        let action = crate::action::as_action(action)?;
        let spec = &self.metadata.action;
        if spec.kind != "joint" {
            return Err(ActionError::NeedsDecoder.into());
        }
        // Validated at load: 12 limits each.
        let low: [f64; NUM_LEG_JOINTS] = spec.low.as_slice().try_into().expect("12 low limits");
        let high: [f64; NUM_LEG_JOINTS] = spec.high.as_slice().try_into().expect("12 high limits");
        Ok(crate::action::joint_targets(&low, &high, action))
    }

    /// An [`ActionDecoder`] for this policy's action (joint or Cartesian) on the project's robot
    /// model; `initial` (joint order of the policy) are the targets kept if the first Cartesian
    /// action cannot be solved, e.g. the robot's current targets.
    pub fn action_decoder(
        &self,
        initial: [f64; NUM_LEG_JOINTS],
    ) -> Result<ActionDecoder, PolicyError> {
        Ok(ActionDecoder::new(&self.metadata.action, initial)?)
    }
}

/// A policy together with its scratch buffers: `act(&obs, &mut out)` with no allocation per call.
#[derive(Debug, Clone)]
pub struct Actor {
    policy: Policy,
    scratch: Scratch,
}

impl Actor {
    /// Wraps a policy.
    pub fn new(policy: Policy) -> Actor {
        let scratch = policy.scratch();
        Actor { policy, scratch }
    }

    /// The wrapped policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Gives the policy back.
    pub fn into_policy(self) -> Policy {
        self.policy
    }

    /// See [`Policy::act_with`].
    pub fn act(&mut self, obs: &[f32], out: &mut [f32]) -> Result<(), PolicyError> {
        self.policy.act_with(obs, out, &mut self.scratch)
    }

    /// See [`Policy::action_mean_with`].
    pub fn action_mean(&mut self, obs: &[f32], out: &mut [f32]) -> Result<(), PolicyError> {
        self.policy.action_mean_with(obs, out, &mut self.scratch)
    }

    /// See [`Policy::joint_targets`].
    pub fn joint_targets(&self, action: &[f32]) -> Result<[f64; NUM_LEG_JOINTS], PolicyError> {
        self.policy.joint_targets(action)
    }
}

/// Name of the kernel tensor of dense layer `i`.
pub fn kernel_name(i: usize) -> String {
    format!("policy.layer{i}.kernel")
}

/// Name of the bias tensor of dense layer `i`.
pub fn bias_name(i: usize) -> String {
    format!("policy.layer{i}.bias")
}

fn parse(bytes: &[u8]) -> Result<Policy, InvalidPolicy> {
    let not_st = |e: safetensors::SafeTensorError| InvalidPolicy::NotSafetensors(e.to_string());
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(not_st)?;
    let json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("deepkick"))
        .ok_or(InvalidPolicy::MissingMetadata)?;
    let metadata = PolicyMetadata::parse(json)?;
    let st = SafeTensors::deserialize(bytes).map_err(not_st)?;

    let n_obs = metadata.observation.size;
    let obs_mean = read_f32(&st, "obs_mean", &[n_obs])?;
    let obs_std = read_f32(&st, "obs_std", &[n_obs])?;
    if let Some((index, &value)) = obs_std.iter().enumerate().find(|(_, &s)| s <= 0.0) {
        return Err(InvalidPolicy::BadValue {
            tensor: "obs_std".into(),
            index,
            value,
            reason: "expected > 0",
        });
    }

    let sizes = &metadata.layers;
    let mut layers = Vec::with_capacity(sizes.len() - 1);
    for (i, w) in sizes.windows(2).enumerate() {
        let kernel = read_f32(&st, &kernel_name(i), &[w[0], w[1]])?;
        let bias = read_f32(&st, &bias_name(i), &[w[1]])?;
        layers.push(Dense::new(w[0], w[1], kernel, bias));
    }

    let expected: Vec<String> = ["obs_mean".to_string(), "obs_std".to_string()]
        .into_iter()
        .chain((0..layers.len()).flat_map(|i| [kernel_name(i), bias_name(i)]))
        .collect();
    let mut extra: Vec<&str> = st
        .names()
        .into_iter()
        .filter(|n| !expected.iter().any(|e| e == n))
        .collect();
    extra.sort_unstable();
    if let Some(name) = extra.first() {
        return Err(InvalidPolicy::UnexpectedTensor(name.to_string()));
    }

    let obs_clip = metadata.obs_clip as f32;
    let mlp = Mlp::new(layers, metadata.activation);
    Ok(Policy {
        metadata,
        obs_mean,
        obs_std,
        obs_clip,
        mlp,
    })
}

/// Reads an F32 tensor of the given shape and checks every value is finite.
fn read_f32(st: &SafeTensors<'_>, name: &str, shape: &[usize]) -> Result<Vec<f32>, InvalidPolicy> {
    let view = st
        .tensor(name)
        .map_err(|_| InvalidPolicy::MissingTensor(name.to_string()))?;
    if view.dtype() != Dtype::F32 {
        return Err(InvalidPolicy::WrongDtype {
            tensor: name.to_string(),
            got: view.dtype().to_string(),
        });
    }
    if view.shape() != shape {
        return Err(InvalidPolicy::WrongShape {
            tensor: name.to_string(),
            expected: shape.to_vec(),
            got: view.shape().to_vec(),
        });
    }
    // The data need not be 4-byte aligned inside the file, so decode bytewise.
    let values: Vec<f32> = view
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(InvalidPolicy::BadValue {
            tensor: name.to_string(),
            index,
            value,
            reason: "expected a finite value",
        });
    }
    Ok(values)
}
