"""PPO networks for the kick policy (thesis choices), as a Brax `network_factory`.

* Separate policy and value MLPs (default 512x512, ReLU).
* Gaussian action distribution with a FIXED std (`ppo.action_std`, not a parameter), identity
  postprocessing: the sampled action is mean + std * noise; the deterministic action is the mean, and the
  env clips to [-1, 1]. (The thesis used SB3's FixedVarDiagGaussian the same way.)
* The policy's output-layer bias starts at a given action vector (the walkready pose in action scale), so
  the untrained policy already stands in the pose the kick starts from.
* Network input: `clip((obs - mean) / std, -obs_clip, obs_clip)` (no clip when obs_clip <= 0), the
  layout written by export.py and recomputed by kick_policy (docs/contracts.md).

Parameter tree of the policy: {'params': {'hidden_0': {'kernel', 'bias'}, ..., 'hidden_{L-1}': ...}},
hidden_i is dense layer i (the last one linear, its output the action mean).
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from brax.training import distribution, networks, types
from brax.training.agents.ppo import networks as ppo_networks
from flax import linen

ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "relu": linen.relu,
    "tanh": linen.tanh,
    "swish": linen.swish,
    "elu": linen.elu,
}


def activation_fn(name: str) -> Callable[[jax.Array], jax.Array]:
    try:
        return ACTIVATIONS[name]
    except KeyError:
        raise ValueError(f"unknown activation {name!r}; expected one of {sorted(ACTIVATIONS)}") from None


class _FixedStdNormal:
    """Diagonal normal with a constant std. Carries `loc`/`scale` because brax's PPO loss logs them."""

    def __init__(self, loc: jax.Array, std: float):
        self.loc = loc
        self.scale = jnp.full_like(loc, std)
        self._log_std = float(np.log(std))

    def sample(self, seed):
        return self.loc + self.scale * jax.random.normal(seed, self.loc.shape, self.loc.dtype)

    def mode(self):
        return self.loc

    def log_prob(self, x):
        z = (x - self.loc) / self.scale
        return -0.5 * jnp.square(z) - self._log_std - 0.5 * np.log(2.0 * np.pi)

    def entropy(self):
        return jnp.full_like(self.loc, 0.5 + 0.5 * np.log(2.0 * np.pi) + self._log_std)

    def kl_divergence(self, other: "_FixedStdNormal"):
        # Same std on both sides, so only the means matter.
        return jnp.sum(jnp.square(other.loc - self.loc) / (2.0 * jnp.square(self.scale)), axis=-1)


class FixedStdNormalDistribution(distribution.ParametricDistribution):
    """Brax parametric distribution: the network outputs only the mean; std is fixed."""

    def __init__(self, event_size: int, std: float):
        if not (std > 0.0 and np.isfinite(std)):
            raise ValueError(f"action_std must be a positive finite number, got {std!r}")
        super().__init__(
            param_size=event_size,
            postprocessor=distribution.IdentityPostprocessor(),
            event_ndims=1,
            reparametrizable=True,
        )
        self.std = float(std)

    def create_dist(self, parameters):
        return _FixedStdNormal(parameters, self.std)


class KickMLP(linen.Module):
    """Dense layers named hidden_i; the last is linear, with its own kernel gain and bias initialisation.

    Orthogonal initialisation with the SB3 gains the thesis used (sqrt(2) hidden, 0.01 for the action
    head, 1 for the value head): with the tiny head gain the untrained policy's mean is essentially the
    output bias, i.e. the walkready pose, whatever the observation.
    """

    layer_sizes: Sequence[int]
    activation: Callable[[jax.Array], jax.Array]
    output_gain: float
    output_bias: Sequence[float] | None = None

    @linen.compact
    def __call__(self, x):
        n = len(self.layer_sizes)
        for i, size in enumerate(self.layer_sizes):
            last = i == n - 1
            if last and self.output_bias is not None:
                b = np.asarray(self.output_bias, np.float32)
                bias_init = lambda _key, shape, dtype=jnp.float32, b=b: jnp.asarray(b, dtype).reshape(shape)
            else:
                bias_init = linen.initializers.zeros
            gain = self.output_gain if last else float(np.sqrt(2.0))
            x = linen.Dense(
                size,
                name=f"hidden_{i}",
                kernel_init=jax.nn.initializers.orthogonal(gain),
                bias_init=bias_init,
            )(x)
            if not last:
                x = self.activation(x)
        return x


def _clipped(preprocess: types.PreprocessObservationFn, obs_clip: float) -> types.PreprocessObservationFn:
    if obs_clip <= 0:
        return preprocess

    def fn(obs, params):
        return jnp.clip(preprocess(obs, params), -obs_clip, obs_clip)

    return fn


def make_kick_networks(
    observation_size: types.ObservationSize,
    action_size: int,
    preprocess_observations_fn: types.PreprocessObservationFn = types.identity_observation_preprocessor,
    *,
    action_bias: Sequence[float] | None = None,
    action_std: float = 0.1,
    policy_hidden: Sequence[int] = (512, 512),
    value_hidden: Sequence[int] = (512, 512),
    activation: str = "relu",
    obs_clip: float = 0.0,
) -> ppo_networks.PPONetworks:
    """Brax network factory (signature as brax's `make_ppo_networks`, extra options keyword-only)."""
    if isinstance(observation_size, dict):
        raise ValueError("kick networks take a flat observation vector, not a dict observation")
    obs_size = int(np.prod(observation_size)) if not isinstance(observation_size, int) else observation_size
    if obs_size <= 0 or action_size <= 0:
        raise ValueError(f"observation and action sizes must be positive, got {obs_size}, {action_size}")
    if action_bias is None:
        action_bias = np.zeros(action_size, np.float32)
    action_bias = np.asarray(action_bias, np.float32).reshape(-1)
    if action_bias.shape != (action_size,):
        raise ValueError(f"action_bias has {action_bias.shape[0]} values, the action has {action_size}")
    if not np.all(np.isfinite(action_bias)):
        raise ValueError("action_bias contains non-finite values")
    for name, sizes in (("policy_hidden", policy_hidden), ("value_hidden", value_hidden)):
        if len(sizes) == 0 or any(int(s) <= 0 for s in sizes):
            raise ValueError(f"{name} must be a non-empty list of positive layer sizes, got {list(sizes)}")
    act = activation_fn(activation)
    preprocess = _clipped(preprocess_observations_fn, float(obs_clip))

    dist = FixedStdNormalDistribution(action_size, action_std)
    module = KickMLP(
        layer_sizes=tuple(int(s) for s in policy_hidden) + (action_size,),
        activation=act,
        output_gain=0.01,
        output_bias=tuple(float(b) for b in action_bias),
    )
    value_module = KickMLP(
        layer_sizes=tuple(int(s) for s in value_hidden) + (1,),
        activation=act,
        output_gain=1.0,
    )

    def policy_apply(normalizer_params, policy_params, obs):
        return module.apply(policy_params, preprocess(obs, normalizer_params))

    def policy_init(key):
        return module.init(key, jnp.zeros((1, obs_size)))

    def value_apply(normalizer_params, value_params, obs):
        return jnp.squeeze(value_module.apply(value_params, preprocess(obs, normalizer_params)), axis=-1)

    def value_init(key):
        return value_module.init(key, jnp.zeros((1, obs_size)))

    policy_network = networks.FeedForwardNetwork(init=policy_init, apply=policy_apply)
    value_network = networks.FeedForwardNetwork(init=value_init, apply=value_apply)
    return ppo_networks.PPONetworks(
        policy_network=policy_network,
        value_network=value_network,
        parametric_action_distribution=dist,
    )


def network_factory(config: dict, action_bias: Sequence[float] | None) -> Callable[..., ppo_networks.PPONetworks]:
    """The factory brax.ppo.train receives, bound to config["ppo"] and config["env"]["obs_clip"]."""
    ppo = config["ppo"]
    return functools.partial(
        make_kick_networks,
        action_bias=None if action_bias is None else tuple(float(b) for b in action_bias),
        action_std=float(ppo["action_std"]),
        policy_hidden=tuple(int(s) for s in ppo["policy_hidden"]),
        value_hidden=tuple(int(s) for s in ppo["value_hidden"]),
        activation=str(ppo["activation"]),
        obs_clip=float(config.get("env", {}).get("obs_clip", 0.0)),
    )


def policy_layers(policy_params: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(kernel, bias), ...] of the policy MLP in layer order, as float32 numpy arrays."""
    p = policy_params["params"]
    n = len(p)
    names = [f"hidden_{i}" for i in range(n)]
    if sorted(p) != sorted(names):
        raise ValueError(f"unexpected policy parameter names {sorted(p)}")
    return [(np.asarray(p[k]["kernel"], np.float32), np.asarray(p[k]["bias"], np.float32)) for k in names]
