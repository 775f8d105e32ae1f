"""Open-loop replay of a demonstration in MuJoCo C, with the env's control semantics: batched rollouts.

    from jax_env.env import replay
    d = replay.initial_data(mj_model, reference)            # robot on the reference at kick time 0, ball at rest
    q = replay.control_targets(reference, control_hz, n)   # (n, 12) targets of control steps 1..n
    out = replay.rollout(mj_model, [(reference, push), ...], control_hz, n_substeps, horizon_s, threads=2)

The env (jax_env.env.kick) steps the same scene in MJX: the robot starts on the reference; each control step
commands the reference joint targets of the *next* control instant for n_substeps physics steps; after the
kick the last sample is held. `replay_demonstration` (one episode, step by step; the env runs it once) and
`rollout` here (many episodes through `mujoco.rollout` on the CPU threads, one physics step = 59 us on this
scene) share these definitions, so the kick-parameter tuning (jax_env.evaluation.tuning) measures exactly what the env
replays. The fall rule is the env's: roll or pitch beyond 90 degrees, or the head below the trunk's starting
height.

A push (the evaluation's push test, jax_env.evaluation.evaluate) is a horizontal force of `force` newtons on the trunk's
centre of mass during the PUSH_WINDOW_S that starts at `time`, applied on every physics substep of the control
steps that start inside the window (push_mode "window"), or on the first substep of each of them only
(push_mode "thesis": what the thesis code did, 1/8 of the impulse at 240/30 Hz).
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from jax_env.env import pushes, scene
from jax_env.support.errors import InputError

if TYPE_CHECKING:
    from jax_env.env.reference import Reference

PUSH_WINDOW_S = pushes.WINDOW_S
PUSH_MODES = pushes.MODES
# The ball has left when it is this far from its start [m]; its launch direction is measured there.
LAUNCH_DISTANCE = 0.10


def _addresses(m: mujoco.MjModel, reference) -> dict:
    names = list(reference.joint_order)
    return {
        "leg_q": [int(m.jnt_qposadr[m.joint(n).id]) for n in names],
        "leg_act": [int(m.actuator(n).id) for n in names],
        "fixed_q": [int(m.jnt_qposadr[m.joint(n).id]) for n in scene.FIXED_TARGETS],
        "fixed_act": [int(m.actuator(n).id) for n in scene.FIXED_TARGETS],
        "ball_q": int(m.jnt_qposadr[m.joint(scene.BALL_BODY).id]),
    }


def initial_data(m: mujoco.MjModel, reference, ball_offset=(0.0, 0.0)) -> mujoco.MjData:
    """MjData of kick time 0: trunk and leg joints on the reference's first sample, the fixed joints (arms,
    head) on scene.FIXED_TARGETS, the ball at rest at the reference's ball start (+ `ball_offset` in x, y
    [m]); ctrl = that pose."""
    a = _addresses(m, reference)
    d = mujoco.MjData(m)
    ref_q = np.asarray(reference.joint_pos, np.float64)
    d.qpos[:] = m.qpos0
    d.qpos[0:3] = np.asarray(reference.trunk_pos)[0]
    d.qpos[3:7] = np.asarray(reference.trunk_quat)[0]
    d.qpos[a["leg_q"]] = ref_q[0]
    d.qpos[a["fixed_q"]] = list(scene.FIXED_TARGETS.values())
    bq = a["ball_q"]
    d.qpos[bq:bq + 3] = np.asarray(reference.ball_start)
    d.qpos[bq:bq + 2] += np.asarray(ball_offset, np.float64)
    d.qpos[bq + 3:bq + 7] = [1.0, 0.0, 0.0, 0.0]
    d.ctrl[a["fixed_act"]] = list(scene.FIXED_TARGETS.values())
    d.ctrl[a["leg_act"]] = ref_q[0]
    mujoco.mj_forward(m, d)
    return d


def control_targets(reference, control_hz: float, n_steps: int) -> np.ndarray:
    """(n_steps, 12) leg-joint targets: control step n (from 0) commands the reference at (n + 1) / control_hz,
    linearly interpolated between samples and held after the end (the env's `demo_action`)."""
    ref_q = np.asarray(reference.joint_pos, np.float64)
    ref_t = np.asarray(reference.time, np.float64)
    t = (np.arange(n_steps) + 1.0) / float(control_hz)
    return np.stack([np.interp(t, ref_t, ref_q[:, j]) for j in range(ref_q.shape[1])], axis=1)


def tilt_and_fallen(m: mujoco.MjModel, d: mujoco.MjData, start_z: float, head: int | None = None
                    ) -> tuple[float, bool]:
    """(trunk tilt from upright [rad], the env's fall test) of the positions in `d` (kinematics done);
    `head` is the head site's id (looked up when not given)."""
    w, x, y, z = d.qpos[3:7]
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    tilt = math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y))))
    if head is None:
        head = m.site(scene.HEAD_SITE).id
    fell = abs(roll) > 0.5 * math.pi or abs(pitch) > 0.5 * math.pi or d.site_xpos[head, 2] < start_z
    return tilt, bool(fell)


def _push_rows(m: mujoco.MjModel, n_steps: int, control_hz: float, push) -> np.ndarray:
    """(n_steps, 3) world force on the trunk per control step for push = (force, time, direction) or None."""
    f = np.zeros((n_steps, 3))
    if push is None:
        return f
    force, time, theta = (float(v) for v in push)
    t0 = np.arange(n_steps) / float(control_hz)
    hit = pushes.acts(t0, time)
    f[hit] = [force * math.cos(theta), force * math.sin(theta), 0.0]
    return f


def rollout(m: mujoco.MjModel, episodes: list[tuple], control_hz: float, n_substeps: int, horizon_s: float,
            threads: int | None = None, push_mode: str = "window") -> list[dict]:
    """Replays many episodes at once; `episodes` is a list of (reference, push) or (reference, push,
    ball_offset) with push = None or (force [N], start time [s], direction [rad]) and ball_offset the ball's
    (x, y) displacement from the reference's ball start [m]; push_mode is one of PUSH_MODES. One dict per
    episode:

        fell          bool: the env's fall test held at some control step
        fall_time     first control-step time with a fall [s], or None
        max_tilt      largest trunk tilt from upright over the control steps before the fall [rad]
        ball_distance planar distance of the ball from where it started at the horizon [m]
        launch_dir    direction of the ball's displacement when it is LAUNCH_DISTANCE from its start [rad]
                      (None if it never gets that far)
        end_dir       direction of its displacement at the horizon [rad] (None if below 1 cm)
        ball_xy       (2,) ball position at the horizon [m]
        diverged      bool: the physics became non-finite or MuJoCo reset it (bad acceleration); the
                      episode then counts as a fall at its first control step
    """
    if push_mode not in PUSH_MODES:
        raise InputError(f"push_mode must be one of {', '.join(PUSH_MODES)}, got {push_mode!r}")
    if not episodes:
        return []
    n_steps = int(round(float(horizon_s) * float(control_hz)))
    nsub = int(n_substeps)
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    ctrl_spec = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED)
    trunk = m.body(scene.ROOT_BODY).id
    states, controls, meta = [], [], []
    for episode in episodes:
        reference, push = episode[0], episode[1]
        a = _addresses(m, reference)
        d = initial_data(m, reference, episode[2] if len(episode) > 2 else (0.0, 0.0))
        s = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, s, spec)
        states.append(s)
        c = np.zeros((n_steps, m.nu + 6 * m.nbody))
        c[:, a["fixed_act"]] = list(scene.FIXED_TARGETS.values())
        c[:, a["leg_act"]] = control_targets(reference, control_hz, n_steps)
        c[:, m.nu + 6 * trunk:m.nu + 6 * trunk + 3] = _push_rows(m, n_steps, control_hz, push)
        c = np.repeat(c, nsub, axis=0)
        if push_mode == "thesis":
            # Only the first physics step of each control step keeps the force.
            first = (np.arange(c.shape[0]) % nsub) == 0
            c[~first, m.nu + 6 * trunk:m.nu + 6 * trunk + 3] = 0.0
        controls.append(c)
        meta.append((a, float(d.qpos[2]), d.qpos[a["ball_q"]:a["ball_q"] + 2].copy()))
    threads = max(1, int(threads or os.cpu_count() or 1))
    datas = [mujoco.MjData(m) for _ in range(min(threads, len(episodes)))]
    state, _ = mj_rollout.rollout(m, datas, np.stack(states), np.stack(controls), control_spec=ctrl_spec)
    return [_outcome(m, state[b], nsub, control_hz, *meta[b]) for b in range(len(meta))]


def _outcome(m: mujoco.MjModel, state: np.ndarray, nsub: int, control_hz: float, a: dict, start_z: float,
             ball0) -> dict:
    """One episode's dict of `rollout` from its full-physics states (physics steps, state size)."""
    q = state[nsub - 1::nsub, 1:1 + m.nq]  # the state after each control step
    # MuJoCo C resets a diverging simulation to qpos0 (with a warning) instead of carrying NaNs on:
    # both show as a jump of the time stamp back to 0 or a non-finite state.
    if not np.all(np.isfinite(state)) or np.any(np.diff(state[:, 0]) <= 0):
        return {"fell": True, "fall_time": 1.0 / float(control_hz), "max_tilt": 0.5 * math.pi,
                "ball_distance": 0.0, "launch_dir": None, "end_dir": None, "ball_xy": [0.0, 0.0],
                "diverged": True}
    d = mujoco.MjData(m)
    head = m.site(scene.HEAD_SITE).id
    fall_time, max_tilt = None, 0.0
    for k in range(q.shape[0]):
        d.qpos[:] = q[k]
        mujoco.mj_kinematics(m, d)
        tilt, fell = tilt_and_fallen(m, d, start_z, head)
        if fell:
            fall_time = (k + 1) / float(control_hz)
            break
        max_tilt = max(max_tilt, tilt)
    bq = a["ball_q"]
    disp = q[:, bq:bq + 2] - ball0
    dist = np.linalg.norm(disp, axis=1)
    far = np.nonzero(dist >= LAUNCH_DISTANCE)[0]
    launch = None if far.size == 0 else math.atan2(disp[far[0], 1], disp[far[0], 0])
    end = None if dist[-1] < 0.01 else math.atan2(disp[-1, 1], disp[-1, 0])
    return {"fell": fall_time is not None, "fall_time": fall_time, "max_tilt": float(max_tilt),
            "ball_distance": float(dist[-1]), "launch_dir": launch, "end_dir": end,
            "ball_xy": [float(v) for v in q[-1, bq:bq + 2]], "diverged": False}


def replay_demonstration(mj_model: mujoco.MjModel, reference: Reference, n_substeps: int,
                         control_hz: float, horizon_s: float | None = None) -> dict:
    """Replays the demonstration (reference joint targets as servo commands) from kick time 0 with MuJoCo C,
    with the env's control semantics: the robot starts on the reference, then each control step commands
    the reference joint targets of the next control instant for `n_substeps` physics steps.

    Returns numpy arrays at the reference's sample times: ball_qpos (T, 7), ball_qvel (T, 6), trunk_pos
    (T, 3); and over the control steps up to `horizon_s` (default: the reference's end): time, ball_xy,
    fallen (the env's fall test); plus first_ball_contact_time (None if the robot never touches the ball)."""
    m = mj_model
    d = initial_data(m, reference)
    acts = [m.actuator(n).id for n in reference.joint_order]
    bq = m.jnt_qposadr[m.joint(scene.BALL_BODY).id]
    bd = m.jnt_dofadr[m.joint(scene.BALL_BODY).id]
    ref_t = np.asarray(reference.time, np.float64)
    start_z = d.qpos[2]
    ball_geom = m.geom(scene.BALL_BODY).id
    floor_geom = m.geom(scene.FLOOR_GEOM).id
    horizon = float(ref_t[-1] if horizon_s is None else horizon_s)
    n_steps = int(round(horizon * control_hz))
    targets = control_targets(reference, control_hz, n_steps)
    times, balls, trunks, fallen, ball_vel = [0.0], [d.qpos[bq:bq + 7].copy()], [d.qpos[0:3].copy()], [0.0], \
        [d.qvel[bd:bd + 6].copy()]
    first_contact = None
    for n in range(n_steps):
        t = (n + 1) / control_hz
        d.ctrl[acts] = targets[n]
        for _ in range(n_substeps):
            mujoco.mj_step(m, d)
            if first_contact is None:
                for c in d.contact[:d.ncon]:
                    pair = {c.geom1, c.geom2}
                    if ball_geom in pair and floor_geom not in pair:
                        first_contact = t
                        break
        mujoco.mj_kinematics(m, d)
        _tilt, fell = tilt_and_fallen(m, d, start_z)
        times.append(t)
        balls.append(d.qpos[bq:bq + 7].copy())
        ball_vel.append(d.qvel[bd:bd + 6].copy())
        trunks.append(d.qpos[0:3].copy())
        fallen.append(float(fell))
    times = np.asarray(times)
    idx = np.clip(np.searchsorted(times, ref_t - 1e-6), 0, len(times) - 1)
    balls, ball_vel, trunks = np.asarray(balls), np.asarray(ball_vel), np.asarray(trunks)
    return {"ball_qpos": balls[idx], "ball_qvel": ball_vel[idx], "trunk_pos": trunks[idx],
            "time": times, "ball_xy": balls[:, :2], "fallen": np.asarray(fallen),
            "first_ball_contact_time": first_contact}
