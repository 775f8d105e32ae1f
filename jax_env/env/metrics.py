"""The env's per-step metrics (brax State.metrics, summed by the evaluation wrapper) and the "stable"
rule of the thesis's time to stability (docs/env.md, "Metrics")."""

from __future__ import annotations

import math

import jax.numpy as jnp

from jax_env.env.observations import roll_pitch
from jax_env.support.errors import InputError

METRIC_NAMES = ("reward_joint_pos", "reward_joint_vel", "reward_end_effector", "reward_root",
                "reward_imitation", "reward_task", "ball_velocity", "ball_distance", "fallen", "nan", "time",
                "final_ball_distance", "fell", "stable_time_standing", "standing_ball_distance",
                "standing_goal_distance")
# A trunk angular velocity component above this [rad/s] counts as "not stable" (thesis: time to stability).
STABLE_THRESHOLD = 0.1
# How a step is judged "not stable": "abs" = some |w_i| above the threshold; "thesis" = the thesis code's
# signed comparison w_i > threshold (a fast negative rotation does not count).
STABLE_RULES = ("abs", "thesis")


def unstable(w, rule: str = "abs"):
    """Whether trunk angular velocities w (..., 3) [rad/s] count as "not stable" on a step (STABLE_RULES)."""
    if rule == "abs":
        return jnp.any(jnp.abs(w) > STABLE_THRESHOLD, axis=-1)
    if rule == "thesis":
        return jnp.any(w > STABLE_THRESHOLD, axis=-1)
    raise InputError(f"stable_rule must be one of {', '.join(STABLE_RULES)}, got {rule!r}")


def fallen(trunk_quat, head_z, start_trunk_z):
    """1.0 where the robot has fallen (the thesis's rule): the trunk rolled or pitched past 90 degrees, or
    the head below the trunk's height at the episode's start."""
    roll, pitch = roll_pitch(trunk_quat)
    tilted = (jnp.abs(roll) > 0.5 * math.pi) | (jnp.abs(pitch) > 0.5 * math.pi)
    return (tilted | (head_z < start_trunk_z)).astype(jnp.float32)


def zeros(clock) -> dict:
    """A reset's metrics: all 0 but the clock."""
    metrics = {k: jnp.float32(0.0) for k in METRIC_NAMES}
    metrics["time"] = clock
    return metrics


def step_metrics(terms: dict, r_task, speed, travel, goal, fallen, nan, t, done, info: dict) -> dict:
    """A step's metrics: the imitation `terms`, the task reward, the ball's speed and its `travel` (2,)
    from its start, this step's fall and NaN flags, and, on the step that ends the episode (`done`), the
    episode's outcome read from the new `info` (fallen so far, the last unstable time)."""
    distance = jnp.linalg.norm(travel)
    # Towards the goal, less across it: the progress task's geometry (lateral weight 1).
    along = travel @ goal
    across = goal[0] * travel[1] - goal[1] * travel[0]
    ends = done > 0
    standing = ends & (info["fallen"] == 0)
    metrics = dict(terms)
    metrics.update({
        "reward_task": r_task,
        "ball_velocity": speed,
        "ball_distance": distance,
        "fallen": fallen,
        "nan": nan,
        "time": t,
        "final_ball_distance": jnp.where(ends, distance, 0.0),
        "fell": jnp.where(ends, info["fallen"], 0.0),
        "stable_time_standing": jnp.where(standing, info["unstable_time"], 0.0),
        # The kick the robot survives: the ball distance of an episode that ended standing, else 0.
        "standing_ball_distance": jnp.where(standing, distance, 0.0),
        # The same kick scored by where it goes (train.export_score = "goal").
        "standing_goal_distance": jnp.where(standing, along - jnp.abs(across), 0.0),
    })
    return {k: jnp.asarray(metrics[k], jnp.float32) for k in METRIC_NAMES}
