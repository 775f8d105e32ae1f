"""The thesis reward (DeepMimic-style imitation plus ball velocity), weights and factors from the config's
[reward] (jax_env.support.config.RewardConfig).

r = task_weight r_T + imitation_weight r_I,
r_I = root_weight r_root + end_effector_weight r_ee + joint_pos_weight r_q + joint_vel_weight r_qd,
each term exp(-factor * squared error); r_T = 1 - exp(-ball_velocity_factor |v_ball|) inside the window
[t_k, t_k + ball_window_s], else 0 (reward.task = "velocity", the thesis's), or with reward.task =
"progress" ball_velocity_factor (v_goal - lateral_weight |v_lateral|) in the same window, or with "aimed"
ball_velocity_factor max(v_goal, 0) exp(-theta^2 / (2 sigma^2)), theta the angle between the ball's
velocity and the goal, sigma = direction_sigma_deg (never negative: a crooked kick earns little, not
less than no kick). The imitation
weight is scaled by swing_imitation_scale in the swing window [t_k + swing_start_s, t_k + swing_end_s].
"""

from __future__ import annotations

import jax.numpy as jnp

from jax_env.support.config import RewardConfig


def imitation(cfg: RewardConfig, q, q_ref, qd, qd_ref, feet, feet_ref, root, root_ref) -> dict:
    """The four imitation terms and their weighted sum r_I. feet: (2, 3) sole positions in the world."""
    r_q = jnp.exp(-cfg.joint_pos_factor * jnp.sum(jnp.square(q - q_ref)))
    r_qd = jnp.exp(-cfg.joint_vel_factor * jnp.sum(jnp.square(qd - qd_ref)))
    r_ee = jnp.exp(-cfg.end_effector_factor * jnp.sum(jnp.square(feet - feet_ref)))
    r_root = jnp.exp(-cfg.root_factor * jnp.sum(jnp.square(root - root_ref)))
    r_i = (cfg.root_weight * r_root + cfg.end_effector_weight * r_ee
           + cfg.joint_pos_weight * r_q + cfg.joint_vel_weight * r_qd)
    return {"reward_joint_pos": r_q, "reward_joint_vel": r_qd, "reward_end_effector": r_ee,
            "reward_root": r_root, "reward_imitation": r_i}


def _in_window(cfg: RewardConfig, t, t_kick: float):
    """Whether env time t [s] lies in the task term's window [t_k, t_k + ball_window_s]."""
    return (t >= t_kick - 1e-6) & (t <= t_kick + cfg.ball_window_s + 1e-6)


def _along_across(velocity, goal):
    """The planar velocity's component along the unit goal direction, and its magnitude across it."""
    return velocity @ goal, jnp.abs(velocity[0] * goal[1] - velocity[1] * goal[0])


def ball_velocity(cfg: RewardConfig, speed, t, t_kick: float):
    """r_T for planar ball speed `speed` [m/s] at env time t [s]."""
    return jnp.where(_in_window(cfg, t, t_kick), 1.0 - jnp.exp(-cfg.ball_velocity_factor * speed), 0.0)


def ball_progress(cfg: RewardConfig, velocity, goal, t, t_kick: float):
    """r_T of reward.task = "progress": ball_velocity_factor * (v . goal - lateral_weight * |v x goal|)
    inside the window, for the ball's planar velocity `velocity` (2,) [m/s] and the unit goal direction."""
    along, across = _along_across(velocity, goal)
    return jnp.where(_in_window(cfg, t, t_kick), cfg.ball_velocity_factor * (along - cfg.lateral_weight * across),
                     0.0)


def ball_aimed(cfg: RewardConfig, velocity, goal, t, t_kick: float):
    """r_T of reward.task = "aimed": ball_velocity_factor * max(v . goal, 0) * exp(-theta^2 / (2 sigma^2))
    inside the window, theta [deg] the angle from the goal direction to the planar velocity."""
    along, across = _along_across(velocity, goal)
    theta = jnp.degrees(jnp.arctan2(across, along))
    aim = jnp.exp(-0.5 * jnp.square(theta / cfg.direction_sigma_deg))
    return jnp.where(_in_window(cfg, t, t_kick), cfg.ball_velocity_factor * jnp.maximum(along, 0.0) * aim, 0.0)


def task(cfg: RewardConfig, velocity, goal, t, t_kick: float):
    """r_T as reward.task selects, from the ball's planar velocity (2,) [m/s]."""
    if cfg.task == "progress":
        return ball_progress(cfg, velocity, goal, t, t_kick)
    if cfg.task == "aimed":
        return ball_aimed(cfg, velocity, goal, t, t_kick)
    return ball_velocity(cfg, jnp.linalg.norm(velocity), t, t_kick)


def imitation_weight(cfg: RewardConfig, t, t_kick: float):
    """imitation_weight at env time t [s]: times swing_imitation_scale inside the swing window."""
    if cfg.swing_imitation_scale == 1.0:
        return cfg.imitation_weight
    swing = (t >= t_kick + cfg.swing_start_s - 1e-6) & (t <= t_kick + cfg.swing_end_s + 1e-6)
    return cfg.imitation_weight * jnp.where(swing, cfg.swing_imitation_scale, 1.0)


def total(cfg: RewardConfig, r_imitation, r_task, t=None, t_kick: float = 0.0):
    """r = w_I(t) r_I + task_weight r_T (w_I constant unless swing_imitation_scale != 1; t then required)."""
    w = cfg.imitation_weight if t is None else imitation_weight(cfg, t, t_kick)
    return w * r_imitation + cfg.task_weight * r_task
