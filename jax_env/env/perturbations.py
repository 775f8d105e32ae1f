"""The random draws that make an episode differ from the demonstration's: the training push of every
episode (env.push_force) and the [perturb] draws of a perturbed episode (docs/env.md, "Perturbations").
Pure functions of a key; the env applies what they draw."""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jax_env.support.config import PerturbConfig


def _horizontal(force, theta):
    return force * jnp.stack([jnp.cos(theta), jnp.sin(theta), jnp.zeros_like(theta)])


def training_push(rng, max_force: float, start, end):
    """(kick time, force (3,) [N]) of a new episode's training push: force U(0, max_force) in a direction
    U(-pi, pi), at a kick time drawn uniformly in [start, end], from `rng`'s own stream (so the reset
    itself draws what it drew without pushes)."""
    k_f, k_t, k_d = jax.random.split(jax.random.fold_in(rng, 0x9E57), 3)
    f = jax.random.uniform(k_f, (), minval=0.0, maxval=max_force)
    t = start + jax.random.uniform(k_t, (), minval=0.0, maxval=1.0) * (end - start)
    th = jax.random.uniform(k_d, (), minval=-math.pi, maxval=math.pi)
    return t, _horizontal(f, th)


class Perturbation(NamedTuple):
    """One perturbed episode's draws."""
    ball_offset: jax.Array  # (2,) [m], uniform over the disc of radius perturb.ball_offset_m
    latency: jax.Array  # 1.0 with probability perturb.latency: the servos get the previous step's targets
    push_time: jax.Array  # kick time [s], U(0, kick duration)
    push_force: jax.Array  # (3,) [N], U(0, perturb.push_force) in a direction U(-pi, pi)
    dynamics: jax.Array  # (3,) factors on the floor friction, trunk mass and leg kp, U(1 - x, 1 + x)


def draw(rng, p: PerturbConfig, duration: float) -> Perturbation:
    """The [perturb] draws of `rng`'s own stream."""
    k_dir, k_rad, k_lat, k_f, k_t, k_pd = jax.random.split(jax.random.fold_in(rng, 0x7E27), 6)
    th = jax.random.uniform(k_dir, (), minval=-math.pi, maxval=math.pi)
    # Uniform over the disc: radius ~ r sqrt(U).
    rad = p.ball_offset_m * jnp.sqrt(jax.random.uniform(k_rad, ()))
    offset = (rad * jnp.stack([jnp.cos(th), jnp.sin(th)])).astype(jnp.float32)
    latency = jax.random.bernoulli(k_lat, p.latency).astype(jnp.float32)
    f = jax.random.uniform(k_f, (), minval=0.0, maxval=p.push_force)
    t = jax.random.uniform(k_t, (), minval=0.0, maxval=float(duration))
    d = jax.random.uniform(k_pd, (), minval=-math.pi, maxval=math.pi)
    # From a stream of its own, so that the other draws stay what they were before it existed.
    x = jnp.asarray([p.friction_scale, p.mass_scale, p.kp_scale], jnp.float32)
    u = jax.random.uniform(jax.random.fold_in(rng, 0xD7A), (3,), minval=-1.0, maxval=1.0)
    return Perturbation(offset, latency, t, _horizontal(f, d), 1.0 + x * u)
