"""Batched deterministic evaluation of a kick policy (or of the demonstration) the way the thesis measured it.

    result = evaluate(env, policy, episodes=100, seed=0, demonstration=False)

Every episode starts at kick time 0 (env.eval_reset, no RSI) and runs until the env ends it (fall with early
termination, or the 3 s horizon), at most env.episode_length policy steps, all episodes in parallel
(vmap) inside one jitted scan. Per episode, measured on its last step as the thesis did:
ball_distance (planar distance of the ball from its start), fallen (the robot fell during the episode),
episode reward (sum of step rewards) and length. demonstration=True replays the reference joint targets
(env.demo_action) through the same env instead of a policy: the baseline the policy is compared with.

`policy` may be: a callable mapping a batch of observations (B, n_obs) to actions (B, n_act); brax PPO
params (normalizer, policy, value) (then `config` or env.config gives the network structure); a
LoadedPolicy from export.load_policy; or a path to a policy.safetensors file.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from jax_env import export


def policy_from_params(params, config: Mapping[str, Any]) -> Callable[[jax.Array], jax.Array]:
    """obs batch -> deterministic action (the mean, as brax's make_inference_fn computes it)."""
    return lambda obs: export.deterministic_action_fn(params, config)(obs)


def policy_from_loaded(policy: export.LoadedPolicy) -> Callable[[jax.Array], jax.Array]:
    """The exported file's computation (docs/contracts.md) in jnp, so it runs inside the jitted rollout."""
    mean = jnp.asarray(policy.obs_mean, jnp.float32)
    std = jnp.asarray(policy.obs_std, jnp.float32)
    layers = [(jnp.asarray(k, jnp.float32), jnp.asarray(b, jnp.float32)) for k, b in policy.layers]
    from jax_env.networks import activation_fn

    act = activation_fn(policy.activation)
    clip = policy.obs_clip

    def fn(obs):
        x = (obs - mean) / std
        if clip > 0:
            x = jnp.clip(x, -clip, clip)
        for i, (k, b) in enumerate(layers):
            x = x @ k + b
            if i < len(layers) - 1:
                x = act(x)
        return jnp.clip(x, -1.0, 1.0)

    return fn


def _resolve_policy(env, policy, config) -> Callable[[jax.Array], jax.Array]:
    if isinstance(policy, (str, os.PathLike)):
        policy = export.load_policy(policy)
    if isinstance(policy, export.LoadedPolicy):
        n_obs = policy.obs_mean.shape[0]
        if n_obs != env.observation_size:
            raise ValueError(f"policy expects {n_obs} observations, the env gives {env.observation_size}")
        return policy_from_loaded(policy)
    if isinstance(policy, (tuple, list)):
        cfg = config if config is not None else getattr(env, "config", None)
        if cfg is None:
            raise ValueError("evaluating brax params needs the config (network structure); pass config=")
        return policy_from_params(policy, cfg)
    if callable(policy):
        return policy
    raise TypeError(f"cannot evaluate a policy of type {type(policy).__name__}")


def _stats(x: np.ndarray) -> dict:
    return {"mean": float(np.mean(x)), "std": float(np.std(x)), "min": float(np.min(x)), "max": float(np.max(x))}


def evaluate(
    env,
    policy=None,
    episodes: int = 100,
    seed: int = 0,
    demonstration: bool = False,
    config: Mapping[str, Any] | None = None,
) -> dict:
    """Run `episodes` deterministic episodes in parallel; returns summary statistics and per-episode values."""
    episodes = int(episodes)
    if episodes <= 0:
        raise ValueError(f"episodes must be positive, got {episodes}")
    if demonstration:
        act_fn = None
    else:
        if policy is None:
            raise ValueError("evaluate needs a policy unless demonstration=True")
        act_fn = _resolve_policy(env, policy, config)
    steps = int(env.episode_length)

    def rollout(key):
        keys = jax.random.split(key, episodes)
        state = jax.vmap(env.eval_reset)(keys)
        zeros = jnp.zeros((episodes,), jnp.float32)
        carry = dict(state=state, active=jnp.ones((episodes,), jnp.float32), ret=zeros, length=zeros,
                     dist=zeros, fallen=zeros, nan=zeros)

        def body(c, _):
            s = c["state"]
            a = jax.vmap(env.demo_action)(s) if act_fn is None else act_fn(s.obs)
            ns = jax.vmap(env.step)(s, a)
            on = c["active"] > 0
            fell = ns.info["fallen"] if "fallen" in ns.info else jnp.maximum(c["fallen"], ns.metrics["fallen"])
            out = dict(
                state=ns,
                ret=c["ret"] + jnp.where(on, ns.reward, 0.0),
                length=c["length"] + on.astype(jnp.float32),
                dist=jnp.where(on, ns.metrics["ball_distance"], c["dist"]),
                fallen=jnp.where(on, fell.astype(jnp.float32), c["fallen"]),
                nan=jnp.maximum(c["nan"], jnp.where(on, ns.metrics.get("nan", zeros), 0.0)),
                active=c["active"] * (1.0 - (ns.done > 0).astype(jnp.float32)),
            )
            return out, None

        c, _ = jax.lax.scan(body, carry, None, length=steps)
        c.pop("state")
        return c

    out = jax.tree_util.tree_map(np.asarray, jax.jit(rollout)(jax.random.PRNGKey(int(seed))))
    dist, fallen, ret, length = out["dist"], out["fallen"], out["ret"], out["length"]
    return {
        "episodes": episodes,
        "seed": int(seed),
        "demonstration": bool(demonstration),
        "ball_distance": _stats(dist),
        "fall_rate": float(np.mean(fallen > 0)),
        "episode_reward": _stats(ret),
        "episode_length": _stats(length),
        "nan_episodes": int(np.sum(out["nan"] > 0)),
        "per_episode": {
            "ball_distance": dist.tolist(),
            "fallen": (fallen > 0).astype(int).tolist(),
            "episode_reward": ret.tolist(),
            "episode_length": length.astype(int).tolist(),
        },
    }
