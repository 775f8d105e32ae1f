"""Where the env's episodes start: the ball under RSI, and the table of every reset state that training
and the evaluations gather from (KickEnv.precompute_resets)."""

from __future__ import annotations

import jax
import mujoco
import numpy as np

from jax_env.env import replay
from jax_env.env.reference import Reference

# Thesis: with RSI after t_k the ball starts this far ahead in x ("the ball distance of the reference kick").
RSI_BALL_OFFSET = 0.25


def rsi_ball_states(m: mujoco.MjModel, reference: Reference, rsi_ball: str, n_substeps: int,
                    control_hz: int):
    """(ball qpos (T, 7), ball qvel (T, 6), the demonstration's replay or None): where RSI at each
    reference sample puts the ball. Up to the kick at its start; after it "replay" (default) puts it
    where the demonstration replayed through this scene (MuJoCo C, once here) has it, "thesis" at rest
    RSI_BALL_OFFSET ahead."""
    T = reference.num_samples
    ball_qpos = np.tile(np.r_[np.asarray(reference.ball_start), 1.0, 0, 0, 0], (T, 1))
    ball_qvel = np.zeros((T, 6))
    after = np.asarray(reference.time) > reference.t_kick
    demo = None
    if rsi_ball == "replay":
        demo = replay.replay_demonstration(m, reference, n_substeps, control_hz)
        ball_qpos[after] = demo["ball_qpos"][after]
        ball_qvel[after] = demo["ball_qvel"][after]
    else:
        ball_qpos[after, 0] += RSI_BALL_OFFSET
    return ball_qpos, ball_qvel, demo


def reset_table(env):
    """The reset State of kick time 0 and of every RSI start sample of `env` (a KickEnv), as numpy.

    Every reset state is a function of its start sample alone (the key only goes into info["rng"]),
    so a table holds them all. Training resets finished envs inside the jitted epoch: without the
    table every such step runs a batched forward pass, and the training epoch's and the evaluation's
    XLA programs hold a second copy of the collision and constraint code; with it their compile time
    halves (BENCHMARKS.md). The table is small (one state per reference sample, 67 KB each) and is
    embedded in the compiled programs as a constant.

    The forward passes run in MuJoCo C (`mj_forward`, float64; with put_data 11 ms a sample) and enter
    MJX through `mjx.put_data`: an `mjx.forward` of the table was an XLA program of its own, about
    21 s of compile on a 2-core CPU in every process that trained (the whole table now takes 2.5 s).
    The fields agree with MJX's forward pass to float32 precision, except that put_data lists only
    the contacts MuJoCo C keeps (distance below margin) in its own order, with their constraint rows:
    an episode's first substep solves on those (the same constraints; the step computes its own from
    the first substep on, see KickEnv._substeps). The values are deterministic, so the programs that
    embed the table keep their persistent-cache keys from run to run.
    """
    times = np.concatenate([np.zeros((1,), np.float32), np.asarray(env.rsi_times)])
    keys = np.asarray(jax.random.split(jax.random.PRNGKey(0), times.shape[0]))
    try:
        # On the CPU also where an accelerator is the default: the table's bits are the constants of
        # the programs that embed it, so they must not depend on a GPU's rounding from run to run.
        device = jax.devices("cpu")[0]
    except RuntimeError:  # an accelerator-only jax build
        device = jax.devices()[0]
    with jax.default_device(device):
        qpos, qvel, ctrl = (np.asarray(x, np.float64) for x in jax.jit(jax.vmap(env.start_pose))(times))
        m = env.physics.mj_model
        d = mujoco.MjData(m)
        datas = []
        try:
            for i in range(times.shape[0]):
                mujoco.mj_resetData(m, d)
                d.qpos[:], d.qvel[:], d.ctrl[:] = qpos[i], qvel[i], ctrl[i]
                mujoco.mj_forward(m, d)
                datas.append(jax.tree_util.tree_map(np.asarray, env.physics.from_mj_data(d, device=device)))
        except ValueError:
            # put_data refuses more MuJoCo C contacts of one kind than MJX has slots for (a scene
            # other than the default one): the forward passes in MJX then, compiled as before.
            table = jax.jit(jax.vmap(env.reset_at))(keys, times)
        else:
            data = jax.tree_util.tree_map(lambda *x: np.stack(x), *datas)
            table = jax.jit(jax.vmap(env.state_from_data))(keys, times, data)
        return jax.tree_util.tree_map(np.asarray, table)
