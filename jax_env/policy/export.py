"""Policy export to `policy.safetensors` (format `deepkick.policy` version 1, docs/contracts.md), a numpy
reader/evaluator used by parity tests, and the JAX deterministic action it must agree with.

Network input: x = (obs - obs_mean) / obs_std, clipped to [-obs_clip, obs_clip] when obs_clip > 0;
hidden layers y = act(x @ kernel + bias); the last layer is linear and gives the action mean; the
deterministic action is that mean clipped to [-1, 1].
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
from typing import Any, Mapping, Sequence

import numpy as np
from safetensors import safe_open
from safetensors.numpy import save

from jax_env.support import files
from jax_env.policy import networks
from jax_env.env import observations
from jax_env.support.config import Config
from jax_env.support.errors import InputError

FORMAT = "deepkick.policy"
VERSION = 1
CREATED_BY = "jax_env.policy.export"


def normalizer_arrays(normalizer_params: Any, n_obs: int, normalize: bool,
                      critic_inputs: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) the policy network divides by; identity (0, 1) when normalisation is off. With a
    privileged critic the normaliser also covers the `critic_inputs` values after the policy's `n_obs`,
    which the policy does not read (jax_env.policy.networks)."""
    if not normalize:
        return np.zeros(n_obs, np.float32), np.ones(n_obs, np.float32)
    mean = np.asarray(normalizer_params.mean, np.float32).reshape(-1)
    std = np.asarray(normalizer_params.std, np.float32).reshape(-1)
    total = n_obs + int(critic_inputs)
    if mean.shape != (total,) or std.shape != (total,):
        raise InputError(f"normaliser has shapes {mean.shape}/{std.shape}, the policy input has {n_obs} "
                         f"values and the critic {int(critic_inputs)} more")
    return mean[:n_obs], std[:n_obs]


def critic_inputs(config: Config) -> int:
    """How many values the privileged critic reads after the policy's observation (0 without one)."""
    return observations.PRIVILEGED_SIZE if config.ppo.critic_obs == "privileged" else 0


def _check_obs_layout(obs_layout: Mapping[str, Any], n_obs: int) -> dict:
    for key in ("name", "components", "size"):
        if key not in obs_layout:
            raise InputError(f"obs_layout lacks {key!r}")
    comps = [{"name": str(c["name"]), "size": int(c["size"])} for c in obs_layout["components"]]
    if sum(c["size"] for c in comps) != int(obs_layout["size"]) or int(obs_layout["size"]) != n_obs:
        raise InputError(
            f"obs_layout sizes disagree: components sum to {sum(c['size'] for c in comps)}, "
            f"size {obs_layout['size']}, policy input {n_obs}"
        )
    return {"name": str(obs_layout["name"]), "components": comps, "size": n_obs}


def _check_action_meta(action_meta: Mapping[str, Any], n_act: int) -> dict:
    for key in ("type", "size", "joint_order", "low", "high"):
        if key not in action_meta:
            raise InputError(f"action_meta lacks {key!r}")
    low = [float(v) for v in np.asarray(action_meta["low"]).reshape(-1)]
    high = [float(v) for v in np.asarray(action_meta["high"]).reshape(-1)]
    order = [str(j) for j in action_meta["joint_order"]]
    if int(action_meta["size"]) != n_act or len(low) != n_act or len(high) != n_act:
        raise InputError(f"action_meta sizes ({action_meta['size']}, low {len(low)}, high {len(high)}) "
                         f"disagree with the policy output {n_act}")
    if action_meta["type"] == "joint" and len(order) != n_act:
        raise InputError(f"joint_order has {len(order)} names for {n_act} actions")
    if any(not h > l for l, h in zip(low, high)):
        raise InputError("action_meta: every high must exceed its low")
    out = {"type": str(action_meta["type"]), "size": n_act, "joint_order": order, "low": low, "high": high}
    if out["type"] == "cartesian":
        out["cartesian"] = _check_cartesian_meta(action_meta.get("cartesian"), n_act, len(order))
    elif out["type"] == "residual":
        out["residual"] = _check_residual_meta(action_meta.get("residual"), n_act)
    elif out["type"] != "joint":
        raise InputError(f"action_meta type {out['type']!r} is not 'joint', 'cartesian' or 'residual'")
    return out


def _check_residual_meta(res: Any, n_act: int) -> dict:
    """The `residual` entry of a residual action (jax_env.env.actions.ResidualAction.spec())."""
    keys = ("scale", "clock", "interpolation", "time", "joint_pos")
    if not isinstance(res, Mapping) or any(k not in res for k in keys):
        raise InputError(f"a residual action_meta needs a 'residual' entry with {list(keys)}")
    scale = np.asarray(res["scale"], np.float64).reshape(-1)
    t = np.asarray(res["time"], np.float64).reshape(-1)
    q = np.asarray(res["joint_pos"], np.float64)
    if scale.shape != (n_act,) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        raise InputError(f"residual scale must be {n_act} positive finite numbers")
    if t.shape[0] < 2 or q.shape != (t.shape[0], n_act) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise InputError(f"residual reference table: {t.shape[0]} times and joint_pos of shape {q.shape}")
    if np.any(np.diff(t) <= 0):
        raise InputError("residual reference times must increase")
    return {"scale": scale.tolist(), "clock": str(res["clock"]), "interpolation": str(res["interpolation"]),
            "time": t.tolist(), "joint_pos": q.tolist()}


def _check_cartesian_meta(cart: Any, n_act: int, n_joints: int) -> dict:
    """The `cartesian` entry of a Cartesian action (written by jax_env.env.actions.CartesianAction.spec())."""
    keys = ("frame", "sole_frames", "coordinates", "centre", "half_range", "euler", "on_ik_failure",
            "ik_accept", "urdf_digest")
    if not isinstance(cart, Mapping) or any(k not in cart for k in keys):
        raise InputError(f"a cartesian action_meta needs a 'cartesian' entry with {list(keys)}")
    centre = [float(v) for v in np.asarray(cart["centre"]).reshape(-1)]
    half = [float(v) for v in np.asarray(cart["half_range"]).reshape(-1)]
    coords = [str(c) for c in cart["coordinates"]]
    if n_act != 12 or n_joints != 12 or len(centre) != 12 or len(half) != 12 or len(coords) != 12:
        raise InputError("a cartesian action has 12 values, 12 joints, 12 centre/half_range/coordinates")
    if not all(np.isfinite(centre)) or not all(np.isfinite(half)) or any(h == 0 for h in half):
        raise InputError("cartesian centre/half_range must be finite, half_range non-zero")
    return {"frame": str(cart["frame"]), "sole_frames": [str(f) for f in cart["sole_frames"]],
            "coordinates": coords, "centre": centre, "half_range": half, "euler": str(cart["euler"]),
            "on_ik_failure": str(cart["on_ik_failure"]), "ik_accept": float(cart["ik_accept"]),
            "urdf_digest": str(cart["urdf_digest"])}


def export_policy(
    params: Sequence[Any],
    config: Config,
    obs_layout: Mapping[str, Any],
    action_meta: Mapping[str, Any],
    path: str | os.PathLike,
    reference_digest: str = "",
    config_digest: str = "",
) -> str:
    """Write `params` = (normalizer_params, policy_params, value_params) from brax PPO to `path`.

    config_digest: the run's config digest, which the orchestrator computes (Rust's `Resolved::digest`,
    also in the run's config.digest and the eval JSON) and hands over; Python computes none ("" where a
    Python caller has none to give).

    Written to a temporary file in the same folder and renamed, so the file is either complete or absent.
    Returns the path.
    """
    normalizer_params, policy_params = params[0], params[1]
    layers = networks.policy_layers(policy_params)
    n_obs = layers[0][0].shape[0]
    n_act = layers[-1][0].shape[1]
    for i, (k, b) in enumerate(layers):
        if k.ndim != 2 or b.shape != (k.shape[1],):
            raise InputError(f"policy layer {i} has kernel {k.shape} and bias {b.shape}")
        if i > 0 and k.shape[0] != layers[i - 1][0].shape[1]:
            raise InputError(f"policy layer {i} input {k.shape[0]} != previous output {layers[i - 1][0].shape[1]}")
        if not (np.all(np.isfinite(k)) and np.all(np.isfinite(b))):
            raise InputError(f"policy layer {i} contains non-finite values; refusing to export")
    ppo = config.ppo
    mean, std = normalizer_arrays(normalizer_params, n_obs, ppo.normalize_observations, critic_inputs(config))
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std > 0)):
        raise InputError("observation normaliser has non-finite or non-positive std; refusing to export")

    tensors = {"obs_mean": mean, "obs_std": std}
    for i, (k, b) in enumerate(layers):
        tensors[f"policy.layer{i}.kernel"] = np.ascontiguousarray(k, np.float32)
        tensors[f"policy.layer{i}.bias"] = np.ascontiguousarray(b, np.float32)

    activation = ppo.activation
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "observation": _check_obs_layout(obs_layout, n_obs),
        "obs_clip": config.env.obs_clip,
        "activation": activation,
        "layers": [n_obs] + [int(k.shape[1]) for k, _ in layers],
        "action": _check_action_meta(action_meta, n_act),
        "rates": {"physics_hz": config.sim.physics_hz, "control_hz": config.sim.control_hz},
        # The simulator and solver that trained it (a kick figure names its physics).
        "physics": config.sim.physics(),
        "config_digest": str(config_digest),
        "reference_digest": str(reference_digest),
        "created_by": CREATED_BY,
    }
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    files.write_atomic(path, save(tensors, metadata={"deepkick": json.dumps(meta)}))
    return path


def action_meta(env, reference, config) -> dict:
    """The policy file's `action` entry for an env (its action space's spec, docs/contracts.md)."""
    action = getattr(env, "action", None)
    if hasattr(action, "spec"):
        # The env's action space describes itself (joint or cartesian, docs/contracts.md).
        return action.spec()
    order = getattr(env, "joint_order", None) or getattr(reference, "joint_order", None)
    if order is None:
        meta = getattr(reference, "metadata", None) or getattr(reference, "meta", None) or {}
        order = meta.get("joint_order")
    if order is None:
        raise InputError("cannot find the joint order (env.joint_order or reference metadata 'joint_order')")
    low = np.asarray(env.action_space_low, np.float64)
    high = np.asarray(env.action_space_high, np.float64)
    return {"type": config.env.action, "size": int(env.action_size),
            "joint_order": list(order), "low": low.tolist(), "high": high.tolist()}


@dataclasses.dataclass
class LoadedPolicy:
    obs_mean: np.ndarray
    obs_std: np.ndarray
    layers: list  # [(kernel, bias)]
    activation: str
    obs_clip: float
    metadata: dict


def loaded_from_params(params: Sequence[Any], config: Config) -> LoadedPolicy:
    """The arrays export_policy would write for `params`, as a LoadedPolicy (no file, no metadata, no
    checks): for code that needs a policy of the exported shapes before one is trained."""
    layers = networks.policy_layers(params[1])
    mean, std = normalizer_arrays(params[0], layers[0][0].shape[0], config.ppo.normalize_observations,
                                  critic_inputs(config))
    return LoadedPolicy(mean, std, layers, config.ppo.activation, config.env.obs_clip, {})


def load_policy(path: str | os.PathLike) -> LoadedPolicy:
    """Read and check a policy.safetensors file."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(errno.ENOENT, "policy file not found", path)
    with safe_open(path, framework="numpy") as f:
        raw_meta = (f.metadata() or {}).get("deepkick")
        if raw_meta is None:
            raise InputError(f"{path}: no 'deepkick' metadata; not a DeepKick policy file")
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    meta = json.loads(raw_meta)
    if meta.get("format") != FORMAT:
        raise InputError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise InputError(f"{path}: unsupported {FORMAT} version {meta.get('version')!r} (this reader knows {VERSION})")
    sizes = meta["layers"]
    layers = []
    for i in range(len(sizes) - 1):
        try:
            k, b = tensors[f"policy.layer{i}.kernel"], tensors[f"policy.layer{i}.bias"]
        except KeyError as e:
            raise InputError(f"{path}: missing tensor {e.args[0]}") from None
        if k.shape != (sizes[i], sizes[i + 1]) or b.shape != (sizes[i + 1],):
            raise InputError(f"{path}: layer {i} shapes {k.shape}/{b.shape} disagree with layers {sizes}")
        layers.append((k, b))
    mean, std = tensors.get("obs_mean"), tensors.get("obs_std")
    if mean is None or std is None or mean.shape != (sizes[0],) or std.shape != (sizes[0],):
        raise InputError(f"{path}: obs_mean/obs_std missing or not of size {sizes[0]}")
    networks.activation_fn(meta["activation"])
    return LoadedPolicy(mean, std, layers, meta["activation"], float(meta["obs_clip"]), meta)


def _np_activation(name: str, x: np.ndarray) -> np.ndarray:
    if name == "relu":
        return np.maximum(x, 0.0)
    if name == "tanh":
        return np.tanh(x)
    if name == "swish":
        return x / (1.0 + np.exp(-x))
    if name == "elu":
        return np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))
    raise InputError(f"unknown activation {name!r}")


def act(policy: LoadedPolicy, obs: np.ndarray, clip: bool = True) -> np.ndarray:
    """Deterministic action for obs of shape (n_obs,) or (batch, n_obs), in float64 numpy."""
    obs = np.asarray(obs, np.float64)
    if obs.shape[-1] != policy.obs_mean.shape[0]:
        raise InputError(f"observation has {obs.shape[-1]} values, the policy expects {policy.obs_mean.shape[0]}")
    x = (obs - policy.obs_mean.astype(np.float64)) / policy.obs_std.astype(np.float64)
    if policy.obs_clip > 0:
        x = np.clip(x, -policy.obs_clip, policy.obs_clip)
    n = len(policy.layers)
    for i, (k, b) in enumerate(policy.layers):
        x = x @ k.astype(np.float64) + b.astype(np.float64)
        if i < n - 1:
            x = _np_activation(policy.activation, x)
    return np.clip(x, -1.0, 1.0) if clip else x


def deterministic_action_fn(params: Sequence[Any], config: Config):
    """obs -> unclipped action mean, through brax's make_inference_fn (jit-able, traceable)."""
    import jax
    from brax.training import types
    from brax.training.acme import running_statistics
    from brax.training.agents.ppo import networks as ppo_networks

    layers = networks.policy_layers(params[1])
    n_obs, n_act = layers[0][0].shape[0], layers[-1][0].shape[1]
    normalize = config.ppo.normalize_observations
    extra = critic_inputs(config)
    factory = networks.network_factory(config.ppo, config.env.obs_clip, action_bias=None, policy_obs_size=n_obs)
    ppo_net = factory(
        n_obs + extra,
        n_act,
        preprocess_observations_fn=running_statistics.normalize if normalize else types.identity_observation_preprocessor,
    )
    policy = ppo_networks.make_inference_fn(ppo_net)((params[0], params[1], None), deterministic=True)
    key = jax.random.PRNGKey(0)  # unused by the deterministic policy
    return lambda obs: policy(obs, key)[0]


def deterministic_action(params: Sequence[Any], obs, config: Config):
    """The JAX deterministic action (unclipped mean) for `obs`, for parity tests.

    The network structure comes from config.ppo / config.env.obs_clip and the parameter shapes.
    """
    import jax
    import jax.numpy as jnp

    return jax.jit(deterministic_action_fn(params, config))(jnp.asarray(obs, jnp.float32))
