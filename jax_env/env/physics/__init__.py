"""The physics the kick env steps, behind one narrow service with three implementations (config sim.backend).

The env (jax_env.env.kick.KickEnv) owns every semantic of the kick task: actions, rewards, observations,
resets, pushes, termination. What it asks of the physics is small, and this module is all of it:

    physics = make_physics(mj_model, backend, n_substeps)  # MjxPhysics, MujocoPhysics or WarpPhysics
    physics.name                      "mjx" | "mujoco" | "warp"
    physics.from_mj_data(d) -> state  the state of a MuJoCo C forward pass `d` (the env's reset table)
    physics.forward(qpos, qvel, ctrl) -> state     the same, computed inside a jitted program
    physics.step(state, force, every_substep, with_pressure, dynamics=None) -> (state, raw)
                                      n_substeps physics steps with `force` (3,) [N, world] on the trunk's
                                      centre of mass (on the first substep only unless every_substep > 0);
                                      raw: the (n_substeps, 8) cleat normal forces of each substep's
                                      solve (clipped >= 0, scene.CLEATS order) when with_pressure, else None;
                                      dynamics: None (the scene's model) or (3,) factors on the robot's
                                      floor friction, the trunk's mass and inertia, and the leg servos' kp
                                      (domain randomisation; the model's derived constants, e.g. the
                                      solver's per-body weights, stay the nominal model's in both backends)
    physics.raw_pressure(state) -> (8,)   the cleat normal forces of the state's last solve

A state is a pytree whose fields the env reads by MuJoCo's names: qpos, qvel, ctrl (all actuators),
xpos (nbody, 3), site_xpos (nsite, 3), site_xmat (nsite, 3, 3), the positions-derived ones those of
its own qpos. MJX's is an mjx.Data. MuJoCo C's is an `MjState`, these fields plus qacc_warmstart (the
solver's warm start, which MuJoCo C carries from step to step as MJX does) and cleat_force. MuJoCo
Warp's (WarpPhysics, MJX's warp implementation on a CUDA GPU) is an `MjState` too: a warp Data keeps
all worlds' contacts in one pool, which a batched state cannot carry (jax_env.env.physics.warp).

MujocoPhysics steps MuJoCo C worlds (`mujoco.batch.Batch`, one world per env, on all the CPU's threads,
float64) from a `jax.pure_callback` inside the jitted env step, so brax's PPO, the evaluations and the
wrappers run unchanged: under vmap the callback gets the whole batch of envs at once. The env's state
crosses the boundary in float32 once per policy step (the substeps run in float64 between). What the
boundary costs is measured in BENCHMARKS.md ("The MuJoCo C backend"). A world whose physics MuJoCo C
rejects (its bad-qpos/qvel/qacc warning: MuJoCo C would reset it silently) comes back with NaN qpos,
so the env's NaN handling applies to both backends alike.

Threads: DEEPKICK_MUJOCO_THREADS (default: the CPUs this process may use).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from jax_env.env import scene
from jax_env.support.errors import InputError

BACKENDS = ("mjx", "mujoco", "warp")
THREADS_ENV = "DEEPKICK_MUJOCO_THREADS"


def make_physics(mj_model: mujoco.MjModel, backend: str, n_substeps: int):
    """The physics service of `backend` for the scene `mj_model` (whose opt holds the solver to use)."""
    if backend == "mjx":
        return MjxPhysics(mj_model, n_substeps)
    if backend == "mujoco":
        return MujocoPhysics(mj_model, n_substeps)
    if backend == "warp":
        from jax_env.env.physics.warp import WarpPhysics  # imports warp (CUDA) only when asked for

        return WarpPhysics(mj_model, n_substeps)
    raise InputError(f"sim.backend must be one of {', '.join(BACKENDS)}, got {backend!r}")


def mujoco_threads() -> int:
    """Threads MuJoCo C worlds are stepped on: DEEPKICK_MUJOCO_THREADS, else every usable CPU."""
    value = os.environ.get(THREADS_ENV, "").strip()
    if value:
        try:
            n = int(value)
        except ValueError:
            raise InputError(f"{THREADS_ENV}={value!r} is not a whole number of threads") from None
        if n < 1:
            raise InputError(f"{THREADS_ENV}={value!r} must be >= 1")
        return n
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class _Indices:
    """Static ids the physics needs (cleats, floor, trunk)."""

    def __init__(self, m: mujoco.MjModel):
        self.cleat_geoms = np.asarray([m.geom(f"{c}_cleat").id for c in scene.CLEATS])
        self.floor_geom = m.geom(scene.FLOOR_GEOM).id
        self.trunk_body = m.body(scene.ROOT_BODY).id
        # Domain randomisation's fields: the robot's floor contacts (the floor, the cleats and the foot
        # plates: a contact's friction is the larger of its two geoms'; the ball's contacts take the
        # ball's, which has priority) and the leg servos (the scene's first 12 actuators, KickEnv checks).
        self.floor_friction_geoms = np.asarray(sorted({self.floor_geom, *self.cleat_geoms.tolist(),
                                                       *(m.geom(f"{s}_foot_plate").id for s in "lr")}))
        self.leg_actuators = np.arange(12)


# The two implementations (imported last: they use _Indices and mujoco_threads above).
from jax_env.env.physics.mjx import MjxPhysics  # noqa: E402
from jax_env.env.physics.mujoco_c import MjState, MujocoPhysics  # noqa: E402
