"""Throughput of the scene, for BENCHMARKS.md: physics alone and the full env step, same envs.

Physics alone = `num_envs` copies of the MJX model, each advanced by the env's substeps per policy
step (lax.scan of mjx.step), with the controls held; env step = KickEnv.step (physics + observation +
reward + termination) with a constant action; training env step = the same inside the wrappers the trainer
uses (jax_env.train.wrap_for_training: episode bookkeeping and a fresh RSI reset of every finished env,
gathered from the env's precomputed reset states as in training), i.e. what a PPO rollout costs without
the policy network; train_env_forward_reset_* is the same with resets computed by mjx.forward, and
train_env_no_cond_* the same as train_env without the lax.cond that skips resets when no env finished.
All loop `steps` policy steps inside one jit, so
Python dispatch is not measured. Compile time is reported separately.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
from mujoco import mjx


def _timed(fn, arg):
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(arg).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(arg))  # warm-up run
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(arg))
    return compile_s, time.perf_counter() - t0


def throughput(reference, config: dict, num_envs: int, steps: int, seed: int = 0) -> dict:
    from jax_env.env import KickEnv

    env = KickEnv(reference, config)
    model = env.mjx_model
    substeps = int(config["sim"]["physics_hz"]) // int(config["sim"]["control_hz"])
    keys = jax.random.split(jax.random.PRNGKey(seed), num_envs)
    states = jax.jit(jax.vmap(env.eval_reset))(keys)

    def policy_step(d):
        d, _ = jax.lax.scan(lambda d, _: (mjx.step(model, d), None), d, None, length=substeps)
        return d

    def physics(d):
        d, _ = jax.lax.scan(lambda d, _: (jax.vmap(policy_step)(d), None), d, None, length=steps)
        return d.qpos

    action = jnp.broadcast_to(jnp.asarray(env.walkready_bias(), jnp.float32), (num_envs, env.action_size))

    def env_steps(s):
        s, _ = jax.lax.scan(lambda s, _: (jax.vmap(env.step)(s, action), None), s, None, length=steps)
        return s.reward

    from jax_env.train import wrap_for_training

    def timed_wrapped(**kwargs):
        """(compile s, run s) of `steps` steps of the env inside the trainer's wrappers."""
        wrapped = wrap_for_training(env, episode_length=int(env.episode_length), **kwargs)

        def run(s):
            s, _ = jax.lax.scan(lambda s, _: (wrapped.step(s, action), None), s, None, length=steps)
            return s.reward

        return _timed(run, jax.jit(wrapped.reset)(keys))

    pc, pt = _timed(physics, states.pipeline_state)
    ec, et = _timed(env_steps, states)
    fc, ft = timed_wrapped()  # resets by mjx.forward (the env has no reset table yet)
    # What the trainer runs: the same wrappers over an env whose resets gather precomputed states ...
    env.precompute_resets()
    tc, tt = timed_wrapped()
    # ... and the same without the lax.cond around the resets (XLA on a GPU reads its predicate on the host).
    uc, ut = timed_wrapped(skip_when_none_done=False)
    n = num_envs * steps
    return {
        "device": str(jax.devices()[0]),
        "num_devices": jax.device_count(),
        "num_envs": num_envs,
        "policy_steps": steps,
        "substeps": substeps,
        "physics_compile_s": pc,
        "physics_steps_per_s": n * substeps / pt,
        "physics_policy_steps_per_s": n / pt,
        "env_compile_s": ec,
        "env_steps_per_s": n / et,
        "env_over_physics": (n / et) / (n / pt),
        "train_env_forward_reset_compile_s": fc,
        "train_env_forward_reset_steps_per_s": n / ft,
        "train_env_forward_reset_over_physics": (n / ft) / (n / pt),
        "train_env_no_cond_compile_s": uc,
        "train_env_no_cond_steps_per_s": n / ut,
        "train_env_no_cond_over_physics": (n / ut) / (n / pt),
        "train_env_compile_s": tc,
        "train_env_steps_per_s": n / tt,
        "train_env_over_physics": (n / tt) / (n / pt),
    }
