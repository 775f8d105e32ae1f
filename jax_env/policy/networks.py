"""PPO networks for the kick policy (thesis choices), as a Brax `network_factory`.

* Separate policy and value MLPs (default 512x512, ReLU).
* Gaussian action distribution, identity postprocessing: the sampled action is mean + std * noise; the
  deterministic action is the mean, and the env clips to [-1, 1]. `ppo.std = "fixed"`: the std is the
  constant `ppo.action_std` (the thesis used SB3's FixedVarDiagGaussian the same way); `"learned"`: a
  state-independent log-std per action, a policy parameter (`log_std`, started at log(action_std), the
  std kept in [STD_MIN, STD_MAX]), trained by the PPO loss and `ppo.entropy_cost`; the exported policy
  is the mean in both cases.
* The policy's output-layer bias starts at a given action vector (the walkready pose in action scale), so
  the untrained policy already stands in the pose the kick starts from.
* Network input: `clip((obs - mean) / std, -obs_clip, obs_clip)` (no clip when obs_clip <= 0), the
  layout written by export.py and recomputed by kick_policy (docs/contracts.md).
* An asymmetric actor-critic (`ppo.critic_obs = "privileged"`): the observation vector is the policy's
  observation followed by the privileged critic's inputs (observations.PRIVILEGED); the value network
  reads all of it, the policy network its first `policy_obs_size` values, so the exported policy and
  its normaliser are the policy's part alone.

Parameter tree of the policy: {'params': {'hidden_0': {'kernel', 'bias'}, ..., 'hidden_{L-1}': ...}},
hidden_i is dense layer i (the last one linear, its output the action mean); with a learned std also
'log_std' (action_size,).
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

from jax_env.support.config import PpoConfig
from jax_env.support.errors import InputError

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
        raise InputError(f"unknown activation {name!r}; expected one of {sorted(ACTIVATIONS)}") from None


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
            raise InputError(f"action_std must be a positive finite number, got {std!r}")
        super().__init__(
            param_size=event_size,
            postprocessor=distribution.IdentityPostprocessor(),
            event_ndims=1,
            reparametrizable=True,
        )
        self.std = float(std)

    def create_dist(self, parameters):
        return _FixedStdNormal(parameters, self.std)


STD_MODES = ("fixed", "learned")
# Bounds of a learned std (in action units): below 1e-3 the log-probabilities explode, above 1 the
# noise covers the whole action range.
STD_MIN, STD_MAX = 1e-3, 1.0


class _LearnedStdNormal(_FixedStdNormal):
    """Diagonal normal whose std comes from the parameters (traced), not a constant."""

    def __init__(self, loc: jax.Array, log_std: jax.Array):
        self.loc = loc
        self._log_std = jnp.clip(log_std, np.log(STD_MIN), np.log(STD_MAX))
        self.scale = jnp.exp(self._log_std)

    def entropy(self):
        return 0.5 + 0.5 * np.log(2.0 * np.pi) + self._log_std

    def kl_divergence(self, other: "_LearnedStdNormal"):
        var, var_o = jnp.square(self.scale), jnp.square(other.scale)
        return jnp.sum(other._log_std - self._log_std + (var + jnp.square(self.loc - other.loc)) / (2.0 * var_o)
                       - 0.5, axis=-1)


class LearnedStdNormalDistribution(distribution.ParametricDistribution):
    """Brax parametric distribution over [mean, log_std] (the policy network appends its log_std
    parameter to the mean, see MeanAndLogStd)."""

    def __init__(self, event_size: int):
        super().__init__(
            param_size=2 * event_size,
            postprocessor=distribution.IdentityPostprocessor(),
            event_ndims=1,
            reparametrizable=True,
        )

    def create_dist(self, parameters):
        loc, log_std = jnp.split(parameters, 2, axis=-1)
        return _LearnedStdNormal(loc, log_std)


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
        return self._layers(x)

    def _layers(self, x):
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


class MeanAndLogStd(KickMLP):
    """KickMLP for the mean plus a state-independent `log_std` parameter beside its layers; outputs
    [mean, log_std]."""

    action_size: int = 0
    initial_std: float = 0.1

    @linen.compact
    def __call__(self, x):
        mean = self._layers(x)
        log_std = self.param("log_std", lambda _k, shape: jnp.full(shape, np.log(self.initial_std), jnp.float32),
                             (self.action_size,))
        return jnp.concatenate([mean, jnp.broadcast_to(log_std, mean.shape)], axis=-1)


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
    std: str = "fixed",
    policy_hidden: Sequence[int] = (512, 512),
    value_hidden: Sequence[int] = (512, 512),
    activation: str = "relu",
    obs_clip: float = 0.0,
    policy_obs_size: int | None = None,
) -> ppo_networks.PPONetworks:
    """Brax network factory (signature as brax's `make_ppo_networks`, extra options keyword-only)."""
    if isinstance(observation_size, dict):
        raise ValueError("kick networks take a flat observation vector, not a dict observation")
    obs_size = int(np.prod(observation_size)) if not isinstance(observation_size, int) else observation_size
    if obs_size <= 0 or action_size <= 0:
        raise InputError(f"observation and action sizes must be positive, got {obs_size}, {action_size}")
    if action_bias is None:
        action_bias = np.zeros(action_size, np.float32)
    action_bias = np.asarray(action_bias, np.float32).reshape(-1)
    if action_bias.shape != (action_size,):
        raise InputError(f"action_bias has {action_bias.shape[0]} values, the action has {action_size}")
    if not np.all(np.isfinite(action_bias)):
        raise InputError("action_bias contains non-finite values")
    for name, sizes in (("policy_hidden", policy_hidden), ("value_hidden", value_hidden)):
        if len(sizes) == 0 or any(int(s) <= 0 for s in sizes):
            raise InputError(f"{name} must be a non-empty list of positive layer sizes, got {list(sizes)}")
    n_policy = obs_size if policy_obs_size is None else int(policy_obs_size)
    if not 0 < n_policy <= obs_size:
        raise InputError(f"the policy reads {n_policy} of the {obs_size} observation values")
    act = activation_fn(activation)
    preprocess = _clipped(preprocess_observations_fn, float(obs_clip))

    mlp = dict(layer_sizes=tuple(int(s) for s in policy_hidden) + (action_size,), activation=act,
               output_gain=0.01, output_bias=tuple(float(b) for b in action_bias))
    if std == "fixed":
        dist = FixedStdNormalDistribution(action_size, action_std)
        module = KickMLP(**mlp)
    elif std == "learned":
        if not (STD_MIN <= action_std <= STD_MAX):
            raise InputError(f"a learned std starts at ppo.action_std, which must be in [{STD_MIN}, {STD_MAX}], "
                             f"got {action_std!r}")
        dist = LearnedStdNormalDistribution(action_size)
        # Parameters: the MLP's layers under their own names (hidden_i), log_std beside them.
        module = MeanAndLogStd(**mlp, action_size=action_size, initial_std=float(action_std))
    else:
        raise InputError(f"ppo.std must be one of {', '.join(STD_MODES)}, got {std!r}")
    value_module = KickMLP(
        layer_sizes=tuple(int(s) for s in value_hidden) + (1,),
        activation=act,
        output_gain=1.0,
    )

    def policy_apply(normalizer_params, policy_params, obs):
        # Normalising all values then keeping the policy's equals normalising its part by its statistics.
        return module.apply(policy_params, preprocess(obs, normalizer_params)[..., :n_policy])

    def policy_init(key):
        return module.init(key, jnp.zeros((1, n_policy)))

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


def network_factory(ppo: PpoConfig, obs_clip: float, action_bias: Sequence[float] | None,
                    policy_obs_size: int | None = None) -> Callable[..., ppo_networks.PPONetworks]:
    """The factory brax.ppo.train receives, bound to the config's [ppo] and env.obs_clip; the policy
    reads the first `policy_obs_size` observation values (None: all; KickEnv.policy_observation_size)."""
    return functools.partial(
        make_kick_networks,
        action_bias=None if action_bias is None else tuple(float(b) for b in action_bias),
        action_std=ppo.action_std,
        std=ppo.std,
        policy_hidden=ppo.policy_hidden,
        value_hidden=ppo.value_hidden,
        activation=ppo.activation,
        obs_clip=float(obs_clip),
        policy_obs_size=policy_obs_size,
    )


def policy_layers(policy_params: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(kernel, bias), ...] of the policy MLP in layer order, as float32 numpy arrays."""
    p = {k: v for k, v in policy_params["params"].items() if k != "log_std"}
    n = len(p)
    names = [f"hidden_{i}" for i in range(n)]
    if sorted(p) != sorted(names):
        raise ValueError(f"unexpected policy parameter names {sorted(p)}")
    return [(np.asarray(p[k]["kernel"], np.float32), np.asarray(p[k]["bias"], np.float32)) for k in names]


def learned_std(policy_params: Any) -> np.ndarray | None:
    """The std of a learned-std policy (clipped as the distribution uses it), None for a fixed std."""
    p = policy_params["params"]
    if "log_std" not in p:
        return None
    return np.exp(np.clip(np.asarray(p["log_std"], np.float64), np.log(STD_MIN), np.log(STD_MAX)))
