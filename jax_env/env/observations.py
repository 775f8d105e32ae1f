"""Observation components and the named states built from them (docs/contracts.md, "Observation components";
the table of components, sizes, scales, cleat order and states is docs/observations.toml).

Each component maps an `ObsInputs` to a fixed-size vector; a state is an ordered tuple of component names
(the thesis's key order). The env (jax_env/env/kick.py) fills `ObsInputs` from the simulation; the helpers below
(foot poses, finite-difference foot velocities, the pressure filter) are pure jnp functions so that the env
can carry their state in `State.info`, and so that the Rust builder (kick_policy/src/observation.rs) can be
checked against them number for number.

Components (sizes): phase 1, orientation 2, angular_velocity 3, foot_pose 12, foot_pose_ankle 12 (the thesis
quirk, env.thesis_foot_frame), foot_velocity 12, pressure 8.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax_env.support.errors import InputError

# Scaling of the thesis (deepkick.md sec. 4).
ANGULAR_VELOCITY_SCALE = 10.0  # gyro [rad/s] / 10
FOOT_LINEAR_VELOCITY_SCALE = 5.0  # [m/s] / 5
FOOT_ANGULAR_VELOCITY_SCALE = 8.0 * math.pi  # [rad/s] / (4 tau)
PRESSURE_SCALE = 100.0  # [N] / 100
PRESSURE_CUTOFF_HZ = 1.0  # first-order Butterworth low-pass, run at the physics rate

# What a privileged critic (ppo.critic_obs = "privileged") sees after the policy's observation, in this
# order: trunk height, orientation (w, x, y, z), linear velocity (world), angular velocity (trunk); the
# leg joints' positions and velocities (reference order); the ball's position relative to the trunk
# and its velocity (world); its travel from its start (x, y); the kick time, whether the robot has
# fallen, the push force acting on this step (world) and the latency flag of a perturbed episode.
# KickEnv._privileged fills them; the policy file holds the policy's part alone.
PRIVILEGED = (("trunk_z", 1), ("trunk_quat", 4), ("trunk_lin_vel", 3), ("trunk_ang_vel", 3),
              ("joint_pos", 12), ("joint_vel", 12), ("ball_rel_pos", 3), ("ball_lin_vel", 3),
              ("ball_travel", 2), ("kick_time", 1), ("fallen", 1), ("push_force", 3), ("latency", 1))
PRIVILEGED_SIZE = sum(n for _, n in PRIVILEGED)


def privileged(qpos, qvel, leg_qadr, leg_dadr, ball_qadr: int, ball_dadr: int, ball_start_xy, kick_time,
               fallen, push_force, latency):
    """The privileged critic's inputs (PRIVILEGED, PRIVILEGED_SIZE values) of a simulator state: `push_force`
    is the push acting on the step that starts there (0 when none)."""
    ball = qpos[ball_qadr:ball_qadr + 3]
    parts = [qpos[2:3], qpos[3:7], qvel[0:3], qvel[3:6], qpos[leg_qadr], qvel[leg_dadr],
             ball - qpos[0:3], qvel[ball_dadr:ball_dadr + 3], ball[:2] - ball_start_xy,
             jnp.reshape(kick_time, (1,)), jnp.reshape(fallen, (1,)), push_force, jnp.reshape(latency, (1,))]
    return jnp.concatenate([jnp.asarray(x, jnp.float32).reshape(-1) for x in parts])


@dataclasses.dataclass(frozen=True)
class ObsInputs:
    """What the components read; fields a state does not use may be None.

    trunk_quat (w, x, y, z) in the world; gyro in the trunk (IMU) frame [rad/s].
    foot_pos (2, 3) [m] and foot_rot (2, 3, 3) left, right: the foot frames in the trunk (base_link) frame
    (the soles; for foot_pose_ankle the ankle positions with the sole orientations).
    foot_lin_vel, foot_ang_vel (2, 3): finite-difference sole velocities in the trunk frame [m/s], [rad/s].
    pressure (8,): filtered cleat normal forces [N], thesis order (scene.CLEATS).
    """

    progress: Any
    trunk_quat: Any
    gyro: Any
    foot_pos: Any = None
    foot_rot: Any = None
    foot_lin_vel: Any = None
    foot_ang_vel: Any = None
    pressure: Any = None


def roll_pitch(quat):
    """Roll and pitch of a (w, x, y, z) quaternion relative to gravity, yaw removed (ZYX Euler angles)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    roll = jnp.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = jnp.arcsin(jnp.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return roll, pitch


def quat_to_mat(quat):
    """Rotation matrix of a (w, x, y, z) quaternion (normalised here)."""
    q = quat / jnp.linalg.norm(quat)
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rpy_from_matrix(rot):
    """Static-xyz Euler angles (roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll), as transforms3d's
    mat2euler(R, 'sxyz') that the thesis used (away from pitch = +-pi/2, which feet do not reach)."""
    roll = jnp.arctan2(rot[..., 2, 1], rot[..., 2, 2])
    pitch = jnp.arctan2(-rot[..., 2, 0], jnp.sqrt(rot[..., 0, 0] ** 2 + rot[..., 1, 0] ** 2))
    yaw = jnp.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    return jnp.stack([roll, pitch, yaw], axis=-1)


def rotation_vector(rot):
    """Axis * angle of a rotation matrix (..., 3, 3). Uses the skew part, so it stays accurate in float32
    for the small rotations of one policy step (angles below pi)."""
    w = 0.5 * jnp.stack([rot[..., 2, 1] - rot[..., 1, 2], rot[..., 0, 2] - rot[..., 2, 0],
                         rot[..., 1, 0] - rot[..., 0, 1]], axis=-1)
    s = jnp.linalg.norm(w, axis=-1, keepdims=True)  # sin(angle)
    c = 0.5 * (jnp.trace(rot, axis1=-2, axis2=-1)[..., None] - 1.0)  # cos(angle)
    small = s < 1e-7
    factor = jnp.where(small, 1.0, jnp.arctan2(s, c) / jnp.where(small, 1.0, s))
    return w * factor


def relative_pose(trunk_pos, trunk_quat, pos, rot):
    """World poses pos (..., 3), rot (..., 3, 3) expressed in the trunk frame."""
    r0 = quat_to_mat(trunk_quat)
    return (pos - trunk_pos) @ r0, jnp.einsum("ji,...jk->...ik", r0, rot)


def foot_velocities(prev_pos, prev_rot, pos, rot, dt):
    """Finite differences over one policy step of trunk-relative foot poses (2, 3) / (2, 3, 3).

    linear = (pos - prev_pos) / dt; angular = rotation vector of rot @ prev_rot^T / dt, i.e. the rotation
    that takes the previous orientation to the current one, expressed in the trunk frame."""
    lin = (pos - prev_pos) / dt
    ang = rotation_vector(jnp.einsum("...ij,...kj->...ik", rot, prev_rot)) / dt
    return lin, ang


# ------------------------------------------------------------------------------------ pressure filter


def butterworth_lowpass_1(cutoff_hz: float, sample_hz: float) -> tuple[float, float, float]:
    """(b0, b1, a1) of the first-order Butterworth low-pass y_k = b0 x_k + b1 x_{k-1} - a1 y_{k-1}.

    Bilinear transform of H(s) = wc / (s + wc) with the cutoff pre-warped, wc = 2 fs tan(pi fc / fs):
    with K = tan(pi fc / fs), b0 = b1 = K / (1 + K), a1 = (K - 1) / (K + 1). This is what
    scipy.signal.butter(1, fc / (fs / 2)) returns (checked in the tests); unit gain at DC."""
    if not 0.0 < cutoff_hz < 0.5 * sample_hz:
        raise InputError(f"cutoff {cutoff_hz} Hz must lie in (0, {0.5 * sample_hz}) for {sample_hz} Hz")
    k = math.tan(math.pi * cutoff_hz / sample_hz)
    b0 = k / (1.0 + k)
    return b0, b0, (k - 1.0) / (k + 1.0)


def feet(qpos, site_xpos, site_xmat, xpos, sole_sites, foot_bodies, ankle_frame: bool):
    """Sole positions (2, 3) and orientations (2, 3, 3) in the trunk frame (left, right), and the positions
    foot_pose reports: the soles, or with `ankle_frame` the ankle-roll links' origins (`foot_bodies`,
    the frame the thesis read by mistake, env.thesis_foot_frame)."""
    p0, q0 = qpos[0:3], qpos[3:7]
    pos, rot = relative_pose(p0, q0, site_xpos[sole_sites], site_xmat[sole_sites])
    shown = (xpos[foot_bodies] - p0) @ quat_to_mat(q0) if ankle_frame else pos
    return pos, rot, shown


def noise_mask(observation, total_size: int):
    """Where perturbed episodes' sensor noise acts in State.obs (1.0): every component of `observation`
    but the phase (a clock, not a sensor); not on the privileged critic's inputs after it (the
    simulator's truth)."""
    mask = np.zeros(total_size, np.float32)
    mask[:observation.size] = 1.0
    mask[observation.layout().get("phase", slice(0, 0))] = 0.0
    return jnp.asarray(mask)


def filter_init(coeffs, x):
    """(state, output) of the filter at rest on input x (scipy's lfilter_zi(b, a) * x): output x."""
    b0, _, _ = coeffs
    return (1.0 - b0) * x, x


def filter_step(coeffs, state, x):
    """One sample through the filter (transposed direct form II); returns (state, output)."""
    b0, b1, a1 = coeffs
    y = b0 * x + state
    return b1 * x - a1 * y, y


def filter_samples(coeffs, state, output, xs):
    """The samples xs (n, ...) through the filter in turn from (state, output); returns the last
    (state, output)."""
    def one(carry, x):
        z, y = filter_step(coeffs, carry[0], x)
        return (z, y), None

    (z, y), _ = jax.lax.scan(one, (state, output), xs)
    return z, y


# ------------------------------------------------------------------------------------ components


def _need(value, what: str, component: str):
    if value is None:
        raise ValueError(f"observation component '{component}' needs ObsInputs.{what}")
    return value


def _phase(inp: ObsInputs):
    return jnp.reshape(jnp.clip(inp.progress, 0.0, 1.0), (1,))


def _orientation(inp: ObsInputs):
    roll, pitch = roll_pitch(inp.trunk_quat)
    return jnp.stack([roll, pitch]) / math.pi


def _angular_velocity(inp: ObsInputs):
    return jnp.asarray(inp.gyro) / ANGULAR_VELOCITY_SCALE


def _foot_pose_of(inp: ObsInputs, name: str):
    pos = _need(inp.foot_pos, "foot_pos", name)
    rpy = rpy_from_matrix(_need(inp.foot_rot, "foot_rot", name)) / math.pi
    # left pos, left rpy, right pos, right rpy
    return jnp.concatenate([pos, rpy], axis=-1).reshape(12)


def _foot_pose(inp: ObsInputs):
    return _foot_pose_of(inp, "foot_pose")


def _foot_pose_ankle(inp: ObsInputs):
    return _foot_pose_of(inp, "foot_pose_ankle")


def _foot_velocity(inp: ObsInputs):
    lin = _need(inp.foot_lin_vel, "foot_lin_vel", "foot_velocity") / FOOT_LINEAR_VELOCITY_SCALE
    ang = _need(inp.foot_ang_vel, "foot_ang_vel", "foot_velocity") / FOOT_ANGULAR_VELOCITY_SCALE
    return jnp.concatenate([lin, ang], axis=-1).reshape(12)


def _pressure(inp: ObsInputs):
    return jnp.maximum(_need(inp.pressure, "pressure", "pressure"), 0.0) / PRESSURE_SCALE


COMPONENTS: dict[str, tuple[int, Callable[[ObsInputs], Any]]] = {
    "phase": (1, _phase),
    "orientation": (2, _orientation),
    "angular_velocity": (3, _angular_velocity),
    "foot_pose": (12, _foot_pose),
    "foot_pose_ankle": (12, _foot_pose_ankle),
    "foot_velocity": (12, _foot_velocity),
    "pressure": (8, _pressure),
}

# Components that need the trunk-relative foot poses, their finite difference, the cleat forces.
FOOT_COMPONENTS = frozenset({"foot_pose", "foot_pose_ankle", "foot_velocity"})
VELOCITY_COMPONENTS = frozenset({"foot_velocity"})
PRESSURE_COMPONENTS = frozenset({"pressure"})

# The nine thesis states, components in the thesis's key order (deepkick.md sec. 4). FootVelocityState is
# the 25-value state the thesis defined but never selected (its env mapped "foot_velocity" to FootState).
STATES: dict[str, tuple[str, ...]] = {
    "PhaseState": ("phase",),
    "OrientationState": ("phase", "orientation"),
    "GyroState": ("phase", "orientation", "angular_velocity"),
    "FootState": ("phase", "foot_pose"),
    "FootVelocityState": ("phase", "foot_pose", "foot_velocity"),
    "OrientationFootState": ("phase", "foot_pose", "orientation"),
    "PressureState": ("phase", "pressure"),
    "PressureFootState": ("phase", "foot_pose", "pressure"),
    "ComprehensiveState": ("phase", "foot_pose", "pressure", "foot_velocity", "orientation",
                           "angular_velocity"),
}


@dataclasses.dataclass(frozen=True)
class Observation:
    name: str
    components: tuple[str, ...]

    @property
    def size(self) -> int:
        return sum(COMPONENTS[c][0] for c in self.components)

    def uses(self, names) -> bool:
        """Whether any of the component names `names` is part of this observation."""
        return any(c in names for c in self.components)

    @property
    def uses_feet(self) -> bool:
        return self.uses(FOOT_COMPONENTS)

    @property
    def uses_foot_velocity(self) -> bool:
        return self.uses(VELOCITY_COMPONENTS)

    @property
    def uses_pressure(self) -> bool:
        return self.uses(PRESSURE_COMPONENTS)

    @property
    def ankle_frame(self) -> bool:
        """The thesis foot-frame quirk: foot positions of the ankle (foot link origin), not the sole."""
        return "foot_pose_ankle" in self.components

    def __call__(self, inp: ObsInputs):
        return jnp.concatenate([COMPONENTS[c][1](inp) for c in self.components]).astype(jnp.float32)

    def spec(self) -> dict:
        """The `observation` entry of the policy file's metadata."""
        return {"name": self.name,
                "components": [{"name": c, "size": COMPONENTS[c][0]} for c in self.components],
                "size": self.size}

    def layout(self) -> dict[str, slice]:
        """Where each component sits in the vector."""
        out, k = {}, 0
        for c in self.components:
            out[c] = slice(k, k + COMPONENTS[c][0])
            k += COMPONENTS[c][0]
        return out


def compose(components, name: str | None = None) -> Observation:
    """An observation from component names, in the given order (e.g. ("phase", "angular_velocity"))."""
    components = tuple(components)
    unknown = [c for c in components if c not in COMPONENTS]
    if unknown or not components:
        raise InputError(f"unknown observation components {unknown}; known: {sorted(COMPONENTS)}")
    if "foot_pose" in components and "foot_pose_ankle" in components:
        raise InputError("an observation holds foot_pose or foot_pose_ankle, not both")
    return Observation(name or "+".join(components), components)


def build(name: str, thesis_foot_frame: bool = False) -> Observation:
    """The named state (STATES; docs/observations.toml is the contract both languages test against).

    thesis_foot_frame (config env.thesis_foot_frame) reproduces the thesis quirk: foot_pose is replaced by
    foot_pose_ankle (ankle position, sole orientation); the state keeps its name. Only the nine states:
    the Rust runtime builds no other observation, so a policy trained on another could not run there."""
    if name not in STATES:
        raise InputError(f"unknown observation state '{name}'; known: {sorted(STATES)}")
    comps = STATES[name]
    if thesis_foot_frame:
        comps = tuple("foot_pose_ankle" if c == "foot_pose" else c for c in comps)
    return compose(comps, name)
