"""Action spaces: policy outputs a in [-1, 1]^12 -> 12 leg-joint position targets (docs/contracts.md).

JointAction: a mapped linearly onto the URDF joint limits, target = low + (a + 1) / 2 * (high - low), a clipped
to [-1, 1].

CartesianAction (the thesis's default action): a = [left xyz, left rpy, right xyz, right rpy] is each sole's
pose in the trunk (base_link) frame. Coordinate i = centre_i + half_range_i * clip(a_i, -1, 1): a box around
each foot ([cartesian] centre / half_extent per foot; z is inverted as in the thesis code, a_z = +1 is the
lowest sole) and roll/pitch/yaw in +-angle_range, R = Rz(yaw) Ry(pitch) Rx(roll) (static xyz, transforms3d
euler2quat as the thesis). The leg IK (jax_env.env.ik, the twin of kick_engine::ik) turns the poses into joint
targets; when either leg's IK fails (out of reach, joint limit) both legs keep their previous targets, as the
thesis applied BioIK's result only when both legs succeeded.

ResidualAction: target = clip(q_ref(t_next) + scale * clip(a, -1, 1), low, high), q_ref(t_next) the reference's
joint positions at the next control instant (kick time of the step's end, where the servos are meant to be);
scale [rad] per joint (env.residual_scale). The zero action replays the demonstration, so the untrained policy
(output bias 0) starts from it instead of discovering the whole kick. The policy file carries the reference's
joint table and the scale, so the robot decodes it without the reference file (docs/contracts.md).

All have the same interface: size, low / high (joint target range), to_targets(action, previous, reference=None)
(`reference`: the reference joint targets of the next control instant, used by the residual action only),
from_targets(targets, reference=None), walkready_bias(walkready), spec() (the policy file's "action" entry).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import jax.numpy as jnp
import numpy as np

from jax_env.env import ik as ik_mod
from jax_env.support.config import CartesianConfig
from jax_env.support.errors import InputError


class JointAction:
    """Maps policy outputs onto leg-joint position targets (order = the reference's joint_order)."""

    name = "joint"
    # Whether to_targets adds to the reference targets of the next control instant (the env looks them up).
    needs_reference = False

    def __init__(self, joint_names, low, high):
        self.joint_names = tuple(joint_names)
        self.low = np.asarray(low, np.float64)
        self.high = np.asarray(high, np.float64)
        if self.low.shape != (len(self.joint_names),) or self.high.shape != self.low.shape:
            raise InputError("JointAction: low/high must have one entry per joint")
        if np.any(self.high <= self.low):
            bad = [n for n, lo, hi in zip(self.joint_names, self.low, self.high) if hi <= lo]
            raise InputError(f"JointAction: joints without a positive range: {bad}")

    @classmethod
    def build(cls, mj_model, joint_names, config, reference) -> "JointAction":
        """The action of `config` (a jax_env Config) for the env's scene and reference (ACTIONS)."""
        return cls.from_model(mj_model, joint_names)

    @classmethod
    def from_model(cls, mj_model, joint_names) -> "JointAction":
        low, high = [], []
        for name in joint_names:
            jid = mj_model.joint(name).id
            if not mj_model.jnt_limited[jid]:
                raise InputError(f"JointAction: joint {name} has no limits in the model")
            low.append(mj_model.jnt_range[jid, 0])
            high.append(mj_model.jnt_range[jid, 1])
        return cls(joint_names, low, high)

    @property
    def size(self) -> int:
        return len(self.joint_names)

    def to_targets(self, action, previous=None, reference=None):
        """Joint targets [rad] for actions (..., 12); traceable. `previous`, `reference` unused (stateless)."""
        a = jnp.clip(action, -1.0, 1.0)
        low = jnp.asarray(self.low, jnp.float32)
        high = jnp.asarray(self.high, jnp.float32)
        return jnp.clip(low + (a + 1.0) * 0.5 * (high - low), low, high)

    def from_targets(self, targets, reference=None):
        """The action that commands `targets` (clipped to [-1, 1]); traceable."""
        low = jnp.asarray(self.low, jnp.float32)
        high = jnp.asarray(self.high, jnp.float32)
        return jnp.clip(2.0 * (jnp.asarray(targets) - low) / (high - low) - 1.0, -1.0, 1.0)

    def walkready_bias(self, walkready) -> np.ndarray:
        """The walkready pose (12 angles, this action's joint order) in action scale, for the policy bias."""
        q = np.asarray(walkready, np.float64)
        return np.clip(2.0 * (q - self.low) / (self.high - self.low) - 1.0, -1.0, 1.0)

    def spec(self) -> dict:
        """The `action` entry of the policy file's metadata."""
        return {"type": self.name, "size": self.size, "joint_order": list(self.joint_names),
                "low": self.low.tolist(), "high": self.high.tolist()}


# Pose coordinates of a Cartesian action, in action order.
POSE_COORDINATES = tuple(f"{side}_{c}" for side in ("left", "right")
                         for c in ("x", "y", "z", "roll", "pitch", "yaw"))
# Keys of the config's [cartesian] section.
CARTESIAN_KEYS = ("left_centre", "left_half_extent", "right_centre", "right_half_extent", "angle_range_deg")
# The thesis code's box (deepkick.md sec. 3): x +-0.2 m, y_left [0, 0.2], y_right [-0.2, 0], z [-0.40, -0.24],
# angles +-30 deg (the thesis text says +-60). configs/presets/thesis_cartesian.toml selects it.
THESIS_BOX = {
    "left_centre": (0.0, 0.1, -0.32), "left_half_extent": (0.2, 0.1, 0.08),
    "right_centre": (0.0, -0.1, -0.32), "right_half_extent": (0.2, 0.1, 0.08),
    "angle_range_deg": 30.0,
}
# The policy file names the Euler convention this way (transforms3d's axes code: static x, y, z).
EULER = "sxyz"
ON_IK_FAILURE = "keep_previous"


def _urdf_digest(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class CartesianAction:
    """Sole poses in the trunk frame -> joint targets through the leg IK (module docstring for the mapping).

    joint_names: the order of the targets (the reference's joint order; any permutation of the 12 leg
    joints). box: the [cartesian] config section (CARTESIAN_KEYS)."""

    name = "cartesian"
    needs_reference = False

    def __init__(self, joint_names, box: dict, robot_ik: ik_mod.RobotIK | None = None):
        self.ik = robot_ik if robot_ik is not None else ik_mod.RobotIK()
        self.joint_names = tuple(joint_names)
        canon = list(self.ik.joint_names)
        if sorted(self.joint_names) != sorted(canon):
            raise InputError(f"CartesianAction: joint names {list(self.joint_names)} are not the leg joints {canon}")
        # targets[i] = q_canonical[perm[i]]
        self._perm = np.asarray([canon.index(n) for n in self.joint_names])
        self._inv = np.argsort(self._perm)
        missing = [k for k in CARTESIAN_KEYS if k not in box]
        if missing:
            raise InputError(f"CartesianAction: the [cartesian] config lacks {missing}")
        vec = {k: np.asarray(box[k], np.float64) for k in CARTESIAN_KEYS[:4]}
        for k, v in vec.items():
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise InputError(f"CartesianAction: cartesian.{k} must be 3 finite numbers, got {box[k]!r}")
        for k in ("left_half_extent", "right_half_extent"):
            if np.any(vec[k] <= 0):
                raise InputError(f"CartesianAction: cartesian.{k} must be > 0, got {box[k]!r}")
        angle = math.radians(float(box["angle_range_deg"]))
        if not 0.0 < angle < 0.5 * math.pi:
            # Beyond 90 deg the pitch of R = Rz Ry Rx is not unique and a pose has no single action.
            raise InputError(f"CartesianAction: cartesian.angle_range_deg must be in (0, 90), "
                             f"got {box['angle_range_deg']!r}")
        self.box = {k: (tuple(float(x) for x in vec[k]) if k in vec else float(box[k])) for k in CARTESIAN_KEYS}
        self.angle_range = angle
        # z inverted as in the thesis code (z = -0.08 (a + 4): a = +1 is the lowest sole).
        flip = np.array([1.0, 1.0, -1.0])
        rot_c, rot_h = np.zeros(3), np.full(3, angle)
        self.centre = np.concatenate([vec["left_centre"], rot_c, vec["right_centre"], rot_c])
        self.half_range = np.concatenate([vec["left_half_extent"] * flip, rot_h,
                                          vec["right_half_extent"] * flip, rot_h])
        # Joint target range: the IK's joint limits (URDF), in target order.
        self.low = self.ik.lower[self._perm]
        self.high = self.ik.upper[self._perm]

    @classmethod
    def build(cls, mj_model, joint_names, config, reference) -> "CartesianAction":
        """The action of `config` for the env (ACTIONS): the box of config.cartesian."""
        return cls.from_config(joint_names, config.cartesian)

    @classmethod
    def from_config(cls, joint_names, cartesian: CartesianConfig, robot_ik=None) -> "CartesianAction":
        """The action of the config's [cartesian] section."""
        return cls(joint_names, dataclasses.asdict(cartesian), robot_ik)

    @property
    def size(self) -> int:
        return 12

    # ----- action <-> poses
    def poses(self, action):
        """Sole poses commanded by actions (..., 12): positions (..., 2, 3), rotations (..., 2, 3, 3), left
        first, in base_link; traceable (dtype of the action, float32 by default)."""
        a = jnp.asarray(action)
        a = jnp.clip(jnp.asarray(a, jnp.result_type(a, jnp.float32)), -1.0, 1.0)
        c = jnp.asarray(self.centre, a.dtype) + jnp.asarray(self.half_range, a.dtype) * a
        c = c.reshape(c.shape[:-1] + (2, 6))
        R = ik_mod.rpy_matrix(c[..., 3], c[..., 4], c[..., 5])
        return c[..., :3], R

    def from_poses(self, p, R):
        """The action commanding sole poses p (..., 2, 3), R (..., 2, 3, 3) (clipped to [-1, 1]); traceable."""
        p = jnp.asarray(p)
        roll, pitch, yaw = ik_mod.matrix_rpy(jnp.asarray(R, p.dtype))
        c = jnp.concatenate([p, jnp.stack([roll, pitch, yaw], axis=-1)], axis=-1)
        c = c.reshape(c.shape[:-2] + (12,))
        return jnp.clip((c - jnp.asarray(self.centre, p.dtype)) / jnp.asarray(self.half_range, p.dtype), -1.0, 1.0)

    # ----- action <-> joint targets
    def solve(self, action):
        """(targets (..., 12) in joint_names order, ok (...,): both legs' IK succeeded); traceable."""
        p, R = self.poses(action)
        q, ok, _, _ = self.ik.solve(p, R)
        return q[..., self._perm], ok[..., 0] & ok[..., 1]

    def to_targets(self, action, previous=None, reference=None):
        """Joint targets for actions (..., 12). `previous` (the targets currently commanded, same order) is
        kept, for both legs, when either leg's IK fails; it is required (the thesis's rule needs it)."""
        if previous is None:
            raise TypeError("CartesianAction.to_targets needs the previous targets (kept when the IK fails)")
        q, ok = self.solve(action)
        previous = jnp.asarray(previous, q.dtype)
        return jnp.where(ok[..., None], q, previous)

    def from_targets(self, targets, reference=None):
        """The action whose poses are the FK of joint `targets` (..., 12) (joint_names order); traceable."""
        t = jnp.asarray(targets)
        t = jnp.asarray(t, jnp.result_type(t, jnp.float32))
        p, R = self.ik.fk(t[..., self._inv])
        return self.from_poses(p, R)

    def walkready_bias(self, walkready) -> np.ndarray:
        """The walkready sole poses in action scale (float64 numpy), for the policy's output bias. (The
        thesis used zeros, the box centre; the walkready pose makes the untrained policy stand, as for
        JointAction.)"""
        q = np.asarray(walkready, np.float64)[self._inv]
        p, R = self.ik.fk_np(q)
        rpy = np.stack(ik_mod.matrix_rpy(R, xp=np), axis=-1)
        c = np.concatenate([p, rpy], axis=-1).reshape(12)
        return np.clip((c - self.centre) / self.half_range, -1.0, 1.0)

    def spec(self) -> dict:
        """The `action` entry of the policy file's metadata (docs/contracts.md)."""
        return {
            "type": self.name, "size": self.size, "joint_order": list(self.joint_names),
            # The joint targets the IK can produce: the URDF limits it enforces.
            "low": self.low.tolist(), "high": self.high.tolist(),
            "cartesian": {
                "frame": "base_link",
                "sole_frames": [ik_mod.SOLE_FRAMES[s] for s in ik_mod.SIDES],
                "coordinates": list(POSE_COORDINATES),
                "centre": self.centre.tolist(),
                "half_range": self.half_range.tolist(),
                "euler": EULER,
                "on_ik_failure": ON_IK_FAILURE,
                "ik_accept": ik_mod.ACCEPT_F32,
                "urdf_digest": _urdf_digest(self.ik.urdf_path),
            },
        }


# The clock the residual's reference lookup uses (docs/contracts.md): the kick time at the end of the control step.
RESIDUAL_CLOCK = "next_control_instant"
RESIDUAL_INTERPOLATION = "linear_clamped"


class ResidualAction:
    """Joint targets = the reference's joint positions at the next control instant + scale * a (module
    docstring). joint_names, low, high as JointAction; scale: one value or one per joint [rad, > 0];
    ref_time (T,), ref_joint_pos (T, 12): the reference table (kick time [s], joint_names order) that
    spec() ships in the policy file; the env passes the looked-up targets to to_targets itself."""

    name = "residual"
    needs_reference = True

    def __init__(self, joint_names, low, high, scale, ref_time, ref_joint_pos):
        self._joint = JointAction(joint_names, low, high)
        self.joint_names, self.low, self.high = self._joint.joint_names, self._joint.low, self._joint.high
        n = len(self.joint_names)
        s = np.broadcast_to(np.asarray(scale, np.float64), (n,)) if np.ndim(scale) == 0 else np.asarray(scale, np.float64)
        if s.shape != (n,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise InputError(f"ResidualAction: residual_scale must be one positive number or {n} of them, got {scale!r}")
        self.scale = np.array(s)
        self.ref_time = np.asarray(ref_time, np.float64)
        self.ref_joint_pos = np.asarray(ref_joint_pos, np.float64)
        if self.ref_joint_pos.shape != (self.ref_time.shape[0], n) or self.ref_time.shape[0] < 2:
            raise InputError(f"ResidualAction: reference table of shape {self.ref_joint_pos.shape} for "
                             f"{self.ref_time.shape[0]} times and {n} joints")

    @classmethod
    def build(cls, mj_model, joint_names, config, reference) -> "ResidualAction":
        """The action of `config` for the env (ACTIONS): env.residual_scale around the reference."""
        return cls.from_model(mj_model, joint_names, config.env.residual_scale, reference)

    @classmethod
    def from_model(cls, mj_model, joint_names, scale, reference) -> "ResidualAction":
        j = JointAction.from_model(mj_model, joint_names)
        return cls(joint_names, j.low, j.high, scale, reference.numpy("time"), reference.numpy("joint_pos"))

    @property
    def size(self) -> int:
        return len(self.joint_names)

    def to_targets(self, action, previous=None, reference=None):
        """Targets for actions (..., 12) around `reference` (the reference targets of the next control
        instant, required); traceable."""
        if reference is None:
            raise TypeError("ResidualAction.to_targets needs the reference targets of the next control instant")
        a = jnp.clip(action, -1.0, 1.0)
        low = jnp.asarray(self.low, jnp.float32)
        high = jnp.asarray(self.high, jnp.float32)
        return jnp.clip(jnp.asarray(reference, jnp.float32) + jnp.asarray(self.scale, jnp.float32) * a, low, high)

    def from_targets(self, targets, reference=None):
        """The action that commands `targets` given the reference targets (clipped to [-1, 1])."""
        if reference is None:
            raise TypeError("ResidualAction.from_targets needs the reference targets of the next control instant")
        d = jnp.asarray(targets, jnp.float32) - jnp.asarray(reference, jnp.float32)
        return jnp.clip(d / jnp.asarray(self.scale, jnp.float32), -1.0, 1.0)

    def walkready_bias(self, walkready) -> np.ndarray:
        """Zero: the untrained policy replays the demonstration (which starts in the walkready pose)."""
        return np.zeros(self.size)

    def spec(self) -> dict:
        """The `action` entry of the policy file's metadata, with the reference joint table (a few
        hundred numbers) as the env uses it: float32 values, linear interpolation, clamped to its ends."""
        f32 = lambda a: np.asarray(a, np.float32).astype(np.float64).tolist()  # noqa: E731
        return {"type": self.name, "size": self.size, "joint_order": list(self.joint_names),
                "low": self.low.tolist(), "high": self.high.tolist(),
                "residual": {"scale": f32(self.scale), "clock": RESIDUAL_CLOCK,
                             "interpolation": RESIDUAL_INTERPOLATION,
                             "time": f32(self.ref_time), "joint_pos": f32(self.ref_joint_pos)}}


# The action spaces by their config name (env.action): each builds itself from the env's scene, joint
# order, config and reference.
ACTIONS = {a.name: a for a in (JointAction, CartesianAction, ResidualAction)}


def make_action(name: str, mj_model, joint_names, config, reference):
    """The env.action `name` for the env's scene, joint order, config and reference."""
    try:
        kind = ACTIONS[name]
    except KeyError:
        raise InputError(f"env.action must be one of {', '.join(ACTIONS)}, got {name!r}") from None
    return kind.build(mj_model, joint_names, config, reference)


def walkready_bias(reference, mj_model=None) -> np.ndarray:
    """The reference's walkready pose in JointAction scale (uses the project scene when no model is given)."""
    if mj_model is None:
        from jax_env.env import scene

        mj_model = scene.build_model()
    return JointAction.from_model(mj_model, reference.joint_order).walkready_bias(reference.walkready)
