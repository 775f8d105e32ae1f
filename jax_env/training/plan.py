"""The trainer's settings from the config: brax ppo.train's keyword arguments (ppo_settings), the epoch
layout brax will run (plan) and the devices it spreads the envs over (resolve_devices).

Config mapping (config.ppo, config.train of jax_env.support.config.Config -> brax.training.agents.ppo.train.train)
----------------------------------------------------------------------------------------------------------
ppo.num_timesteps -> num_timesteps (total env/policy steps over the whole run, resumes included)
ppo.num_envs, unroll_length, batch_size, num_minibatches, num_updates_per_batch -> same names
ppo.learning_rate, discounting, gae_lambda, clipping_epsilon, entropy_cost, vf_loss_coefficient,
    reward_scaling, normalize_observations, desired_kl -> same names
ppo.learning_rate_schedule ("constant" | "adaptive_kl") -> learning_rate_schedule (NONE | ADAPTIVE_KL)
ppo.max_grad_norm -> max_grad_norm (<= 0 means no clipping)
ppo.action_std, policy_hidden, value_hidden, activation, env.obs_clip -> network_factory (networks.py)
train.seed -> seed; train.num_evals -> num_evals; train.num_eval_envs -> num_eval_envs
train.checkpoint_every -> one checkpoint every that many evaluations (the last one is always kept)
episode_length = env.episode_length (horizon_s * control_hz = 90); action_repeat = 1 (the env substeps).
Evaluation is deterministic (the action mean) and starts every episode at kick time 0 (env.eval_reset, no
RSI), as the thesis evaluated; its reward is the `episode_reward` reported.

Brax batch semantics: one training step collects batch_size * num_minibatches segments of unroll_length
consecutive steps (so batch_size * unroll_length * num_minibatches env steps; each of the num_envs envs
runs batch_size * num_minibatches / num_envs segments in a row), then makes num_updates_per_batch passes
over it, each split into num_minibatches minibatches of batch_size whole segments. GAE is computed inside
each segment, bootstrapped with the value at its end.
The thesis (SB3) collected 8 envs x 256 steps = 2048 samples, then 5 epochs of minibatches of 32 samples
(64 gradient steps per epoch, GAE over the whole 256 steps). Brax minibatches are whole segments, so it
cannot have both the 256-step GAE horizon and 32-sample minibatches. configs/presets/thesis.toml keeps the
sample count, minibatch size and number of gradient steps: num_envs 8, unroll_length 32, batch_size 1,
num_minibatches 64, num_updates_per_batch 5 (2048 samples per training step, 64 minibatches of 32 samples,
5 passes). The shorter GAE horizon is immaterial at gamma*lambda = 0.784 (0.784^32 = 4e-4). Remaining
differences: a minibatch is 32 consecutive steps of one env instead of 32 shuffled samples; rewards are
scaled by a constant (reward_scaling) instead of SB3's running return normalisation; Adam eps is optax's
1e-8 instead of SB3's 1e-5.
"""

from __future__ import annotations

import math

import jax

from jax_env.support.config import Config, PpoConfig
from jax_env.support.errors import InputError


def resolve_devices(devices: int | None) -> int:
    """The number of local accelerators to train on: all of them by default, else `devices` (checked)."""
    available = jax.local_device_count()
    if devices is None:
        return available
    devices = int(devices)
    if devices < 1 or devices > available:
        raise InputError(f"--devices {devices}: this host has {available} local "
                         f"{jax.default_backend().upper()} device(s) ({', '.join(str(d) for d in jax.local_devices())})")
    return devices


# ppo.learning_rate_schedule -> brax's LRSchedule name.
LR_SCHEDULES = {"constant": "NONE", "adaptive_kl": "ADAPTIVE_KL"}


def ppo_settings(config: Config, devices: int | None = None) -> dict:
    """The brax ppo.train keyword arguments that come straight from the config (see module docstring).

    `devices`: how many local devices share the envs (default all); brax's pmap gives each device
    num_envs / devices envs and batch_size / devices segments of every minibatch."""
    p = config.ppo
    s = dict(
        num_envs=p.num_envs,
        unroll_length=p.unroll_length,
        batch_size=p.batch_size,
        num_minibatches=p.num_minibatches,
        num_updates_per_batch=p.num_updates_per_batch,
        learning_rate=p.learning_rate,
        learning_rate_schedule=LR_SCHEDULES[p.learning_rate_schedule],
        desired_kl=p.desired_kl,
        discounting=p.discounting,
        gae_lambda=p.gae_lambda,
        clipping_epsilon=p.clipping_epsilon,
        entropy_cost=p.entropy_cost,
        vf_loss_coefficient=p.vf_loss_coefficient,
        max_grad_norm=p.max_grad_norm if p.max_grad_norm > 0 else None,
        normalize_observations=p.normalize_observations,
        reward_scaling=p.reward_scaling,
        num_eval_envs=config.train.num_eval_envs,
    )
    # brax's own preconditions (Rust checks the same; a library caller gets the reason, not brax's assert).
    for k in ("num_envs", "unroll_length", "batch_size", "num_minibatches", "num_updates_per_batch", "num_eval_envs"):
        if s[k] <= 0:
            raise InputError(f"ppo/train setting {k} must be positive, got {s[k]}")
    if (s["batch_size"] * s["num_minibatches"]) % s["num_envs"] != 0:
        raise InputError(
            f"ppo.batch_size * ppo.num_minibatches ({s['batch_size']} * {s['num_minibatches']}) must be a "
            f"multiple of ppo.num_envs ({s['num_envs']}): brax fills each minibatch with whole env segments"
        )
    ndev = resolve_devices(devices)
    for k in ("num_envs", "batch_size"):
        if s[k] % ndev != 0:
            raise InputError(f"ppo.{k} ({s[k]}) must be a multiple of the number of devices ({ndev}): "
                             f"every device takes an equal share")
    return s


# Brax epochs per evaluation epoch, at most (jax_env.training.train.plan): a stop waits for one of them.
STOP_CHUNKS = 16


def steps_per_training_step(ppo: PpoConfig) -> int:
    """Env steps of one brax training step, whatever the device count (the devices split them)."""
    return ppo.batch_size * ppo.unroll_length * ppo.num_minibatches


def plan(config: Config) -> dict:
    """Epoch layout brax will use: epochs, env steps per epoch and the total it actually trains (>= asked)."""
    total = config.ppo.num_timesteps
    num_evals = config.train.num_evals
    if total <= 0:
        raise InputError(f"ppo.num_timesteps must be positive, got {total}")
    if num_evals < 1:
        raise InputError(f"train.num_evals must be >= 1, got {num_evals}")
    per_step = steps_per_training_step(config.ppo)
    epochs = max(num_evals - 1, 1)
    epoch_steps = math.ceil(total / (epochs * per_step)) * per_step
    # brax is left only between its epochs: each evaluation epoch runs as up to STOP_CHUNKS brax epochs
    # (a whole number of training steps each), so that a stop request is answered with a checkpoint
    # within a fraction of an evaluation epoch.
    training_steps = epoch_steps // per_step
    chunks = max(d for d in range(1, min(STOP_CHUNKS, training_steps) + 1) if training_steps % d == 0)
    return {"epochs": epochs, "epoch_steps": epoch_steps, "total": epochs * epoch_steps, "per_training_step": per_step,
            "chunk_steps": epoch_steps // chunks}
