"""The push-robustness curve (`orchestrator eval --push-sweep`): fall rate and ball distance against push
force, the policy and the demonstration side by side in one batched rollout of the evaluation's
(jax_env.evaluation.evaluate) program."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jax_env.env.pushes import MODES as PUSH_MODES, WINDOW_S as PUSH_WINDOW_S
from jax_env.evaluation.evaluate import _actor, _cached_rollout, _check_push, _check_stable_rule
from jax_env.support.errors import InputError

SWEEP_SOURCES = ("policy", "demonstration")


def push_sweep(env, policy, forces, episodes: int = 100, seed: int = 0,
               modes=PUSH_MODES, stable_rule: str = "abs") -> dict:
    """The push-robustness curve: fall rate and ball distance against push force, for the policy (None:
    only the demonstration) and the demonstration, in every push mode, from one batched rollout.

    All (source, mode, force, episode) combinations run side by side; every force and mode sees the
    same `episodes` push times and directions (draws from `seed`), so the curves differ by the force
    alone. A force of 0 is the unpushed kick. Returns {"forces", "episodes", "seed", "modes",
    "window_s", "curves": {source: {mode: {"fall_rate", "fall_rate_se", "ball_distance_mean",
    "ball_distance_std", "time_to_stability_mean", "impulse_mean"}}}} with one value per force;
    fall_rate_se is the binomial standard error sqrt(p (1 - p) / episodes)."""
    _check_stable_rule(stable_rule)
    forces = [float(f) for f in forces]
    if not forces:
        raise InputError("the push sweep needs at least one force")
    for f in forces:
        _check_push(f, "window")
    modes = tuple(modes)
    for m in modes:
        _check_push(0.0, m)
    episodes = int(episodes)
    if episodes <= 0:
        raise InputError(f"episodes must be positive, got {episodes}")
    sources = SWEEP_SOURCES if policy is not None else ("demonstration",)
    grid = [(src, m, f) for src in sources for m in modes for f in forces]
    n = len(grid) * episodes
    force = np.repeat(np.asarray([g[2] for g in grid], np.float32), episodes)
    full = np.repeat(np.asarray([1.0 if g[1] == "window" else 0.0 for g in grid], np.float32), episodes)
    is_demo = jnp.asarray(np.repeat([g[0] == "demonstration" for g in grid], episodes))
    if policy is None:
        key, act, params = _actor(env, None, True)
        name = "sweep_demonstration"
    else:
        key, inner, arrays = _actor(env, policy, False)

        def act(p, s):
            a, demo = p
            return jnp.where(demo[:, None], jax.vmap(env.demo_action)(s), inner(a, s))

        params, name = (arrays, is_demo), "sweep"
    fn = _cached_rollout(env, None if key is None else (name,) + key + (n, episodes), act, n, True, episodes)
    c, _, _ = jax.tree_util.tree_map(np.asarray, fn(params, jax.random.PRNGKey(int(seed)), force, full))
    n_sub = int(env.n_substeps)
    curves: dict = {src: {m: {k: [] for k in ("fall_rate", "fall_rate_se", "ball_distance_mean",
                                               "ball_distance_std", "time_to_stability_mean", "impulse_mean")}
                          for m in modes} for src in sources}
    stable_key = "stable_abs" if stable_rule == "abs" else "stable_thesis"
    for i, (src, m, f) in enumerate(grid):
        sl = slice(i * episodes, (i + 1) * episodes)
        fallen = c["fallen"][sl] > 0
        p = float(np.mean(fallen))
        dist = c["dist"][sl]
        stable = c[stable_key][sl][~fallen]
        per_step_s = env.dt if m == "window" else env.dt / n_sub
        cur = curves[src][m]
        cur["fall_rate"].append(p)
        cur["fall_rate_se"].append(float(np.sqrt(p * (1.0 - p) / episodes)))
        cur["ball_distance_mean"].append(float(np.mean(dist)))
        cur["ball_distance_std"].append(float(np.std(dist)))
        cur["time_to_stability_mean"].append(float(np.mean(stable)) if stable.size else None)
        cur["impulse_mean"].append(float(np.mean(f * c["push_steps"][sl] * per_step_s)))
    return {"forces": forces, "episodes": episodes, "seed": int(seed), "modes": list(modes),
            "window_s": PUSH_WINDOW_S, "stable_rule": stable_rule, "kick_duration": float(env.reference.duration),
            "nan_episodes": int(np.sum(c["nan"] > 0)), "curves": curves}
