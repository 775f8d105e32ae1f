"""Throughput of the scene, for BENCHMARKS.md: physics alone and the full env step, same envs.

Physics alone = `num_envs` worlds of the config's backend (sim.backend), each advanced by the env's
substeps per policy step through the env's physics service (jax_env.env.physics: MJX's substeps inside the
program, or MuJoCo C worlds on the CPU's threads behind a callback), with the controls held, measured twice: from the kick-start state (every env
the same standing robot: `physics_*`) and from RSI draws, the states training starts its episodes from
(`physics_rsi_*`). The two differ because MJX's constraint solver stops iterating when every env of the
batch has converged, which identical standing robots do sooner than a batch of different kick phases.
With the MuJoCo C backend, env_over_physics is what the callback boundary and the env's own JAX work
(observation, reward, termination) leave of the physics' throughput.
Env step = KickEnv.step (physics + observation + reward + termination) with a constant action, from the
same RSI draws; training env step = the same inside the wrappers the trainer uses
(jax_env.training.wrappers.wrap_for_training: episode bookkeeping and a fresh RSI reset of every finished env,
gathered from the env's precomputed reset states as in training), i.e. what a PPO rollout costs without
the policy network. All loop `steps` policy steps inside one jit, so Python dispatch is not measured.
Compile time is reported separately. Each figure is timed `repeats` times after a warm-up run: the
throughputs are the median run's, with the fastest and slowest run as their range (`*_range`), and
the ratios are of medians, so the noise of a shared machine is visible instead of hidden in one run.
"""

from __future__ import annotations

import statistics
import time

import jax
import jax.numpy as jnp

from jax_env.support.config import Config
from jax_env.support.errors import InputError


def _timed(fn, *args, repeats: int = 1):
    """(compile s, [[run s] * repeats for each argument]) of one compiled fn: every input has the same
    types."""
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(args[0]).compile()
    compile_s = time.perf_counter() - t0
    runs = []
    for arg in args:
        jax.block_until_ready(compiled(arg))  # warm-up run
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(arg))
            times.append(time.perf_counter() - t0)
        runs.append(times)
    return compile_s, runs


def _rate(n: float, times: list[float]) -> tuple[float, list[float]]:
    """n / the median time, and [n / slowest, n / fastest]."""
    return n / statistics.median(times), [n / max(times), n / min(times)]


def throughput(reference, config: Config, num_envs: int, steps: int, seed: int = 0, repeats: int = 5) -> dict:
    from jax_env.env.kick import KickEnv

    if num_envs < 1 or steps < 1 or repeats < 1:
        raise InputError(f"num_envs, steps and repeats must be >= 1, got {num_envs}, {steps}, {repeats}")
    env = KickEnv(reference, config)
    env.precompute_resets()
    substeps = config.sim.n_substeps
    phys = env.physics
    keys = jax.random.split(jax.random.PRNGKey(seed), num_envs)
    kick_start = jax.jit(jax.vmap(env.eval_reset))(keys)
    rsi = jax.jit(jax.vmap(env.reset))(keys)

    def policy_step(d):
        return phys.step(d, jnp.zeros(3, jnp.float32), jnp.float32(1.0), False)[0]

    def physics(d):
        d, _ = jax.lax.scan(lambda d, _: (jax.vmap(policy_step)(d), None), d, None, length=steps)
        return d.qpos

    action = jnp.broadcast_to(jnp.asarray(env.walkready_bias(), jnp.float32), (num_envs, env.action_size))

    def env_steps(s):
        s, _ = jax.lax.scan(lambda s, _: (jax.vmap(env.step)(s, action), None), s, None, length=steps)
        return s.reward

    from jax_env.training.wrappers import wrap_for_training

    wrapped = wrap_for_training(env, episode_length=int(env.episode_length))

    def train_env_steps(s):
        s, _ = jax.lax.scan(lambda s, _: (wrapped.step(s, action), None), s, None, length=steps)
        return s.reward

    pc, (pt, rt) = _timed(physics, kick_start.pipeline_state, rsi.pipeline_state, repeats=repeats)
    ec, (et,) = _timed(env_steps, rsi, repeats=repeats)
    tc, (tt,) = _timed(train_env_steps, jax.jit(wrapped.reset)(keys), repeats=repeats)
    n = num_envs * steps
    phys_sps, phys_range = _rate(n, pt)
    rsi_sps, rsi_range = _rate(n, rt)
    env_sps, env_range = _rate(n, et)
    train_sps, train_range = _rate(n, tt)
    return {
        "backend": env.backend,
        "physics": config.sim.physics_label(),
        "threads": getattr(phys, "threads", None),
        "device": str(jax.devices()[0]),
        "num_devices": jax.device_count(),
        "num_envs": num_envs,
        "policy_steps": steps,
        "substeps": substeps,
        "repeats": repeats,
        "physics_compile_s": pc,
        "physics_steps_per_s": phys_sps * substeps,
        "physics_policy_steps_per_s": phys_sps,
        "physics_policy_steps_per_s_range": phys_range,
        "physics_rsi_steps_per_s": rsi_sps * substeps,
        "physics_rsi_policy_steps_per_s": rsi_sps,
        "physics_rsi_policy_steps_per_s_range": rsi_range,
        "env_compile_s": ec,
        "env_steps_per_s": env_sps,
        "env_steps_per_s_range": env_range,
        "env_over_physics": env_sps / phys_sps,
        "env_over_physics_rsi": env_sps / rsi_sps,
        "train_env_compile_s": tc,
        "train_env_steps_per_s": train_sps,
        "train_env_steps_per_s_range": train_range,
        "train_env_over_physics": train_sps / phys_sps,
        "train_env_over_physics_rsi": train_sps / rsi_sps,
    }
