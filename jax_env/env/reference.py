"""The reference (demonstration) trajectory: format `deepkick.reference` version 1 (docs/contracts.md).

`reference_from_arrays(arrays, metadata)` takes what Rust hands over through pyo3 (a dict of numpy arrays and
a metadata dict); `load_reference(path)` reads `reference.safetensors`. Both validate the data and return a
frozen `Reference` of jnp arrays; `Reference.at(t)` interpolates it at a kick time (traceable).
`synthetic_reference(mj_model)` builds a stand-in (walkready held still) for development and tests that
must not depend on the Rust kick engine.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import jax.numpy as jnp
import numpy as np

from jax_env.support import files
from jax_env.support.errors import UserError

FORMAT = "deepkick.reference"
VERSION = 1
NUM_JOINTS = 12
NUM_PHASES = 7

# tensor name -> trailing shape (after the leading T axis; None = no T axis)
_TENSORS: dict[str, tuple[bool, tuple[int, ...]]] = {
    "time": (True, ()),
    "progress": (True, ()),
    "phase": (True, ()),
    "joint_pos": (True, (NUM_JOINTS,)),
    "joint_vel": (True, (NUM_JOINTS,)),
    "trunk_pos": (True, (3,)),
    "trunk_quat": (True, (4,)),
    "left_sole_pos": (True, (3,)),
    "right_sole_pos": (True, (3,)),
    "left_sole_quat": (True, (4,)),
    "right_sole_quat": (True, (4,)),
    "ball_start": (False, (3,)),
}
_META_KEYS = ("format", "version", "rate_hz", "duration", "t_kick", "phase_ends", "kicking_side",
              "joint_order", "walkready")


class ReferenceError(UserError, ValueError):
    """The reference trajectory is malformed."""


@dataclasses.dataclass(frozen=True)
class Reference:
    """A validated reference trajectory. Arrays are jnp float32 (phase int32); T samples at rate_hz."""

    time: Any
    progress: Any
    phase: Any
    joint_pos: Any
    joint_vel: Any
    trunk_pos: Any
    trunk_quat: Any
    left_sole_pos: Any
    right_sole_pos: Any
    left_sole_quat: Any
    right_sole_quat: Any
    ball_start: Any
    rate_hz: float
    duration: float
    t_kick: float
    phase_ends: tuple[float, ...]
    kicking_side: str
    joint_order: tuple[str, ...]
    walkready: tuple[float, ...]
    metadata: dict = dataclasses.field(compare=False, hash=False, repr=False)

    @property
    def num_samples(self) -> int:
        return int(self.time.shape[0])

    def at(self, t) -> dict:
        """The reference at kick time `t` [s] (scalar, traceable): linear interpolation between samples,
        quaternions normalised; clamped to [0, duration]; after the end the last sample is held and the
        joint velocities are zero. Keys: progress, phase, joint_pos, joint_vel, trunk_pos, trunk_quat,
        left_sole_pos, right_sole_pos."""
        t = jnp.asarray(t, jnp.float32)
        last = self.num_samples - 1
        tc = jnp.clip(t, 0.0, self.time[last])
        i0 = jnp.clip(jnp.searchsorted(self.time, tc, side="right") - 1, 0, last - 1)
        i1 = i0 + 1
        w = jnp.clip((tc - self.time[i0]) / (self.time[i1] - self.time[i0]), 0.0, 1.0)

        def lerp(a):
            return a[i0] * (1.0 - w) + a[i1] * w

        def qlerp(q):
            q1 = q[i1] * jnp.sign(jnp.sum(q[i0] * q[i1]) + 1e-12)  # shortest arc
            v = q[i0] * (1.0 - w) + q1 * w
            return v / jnp.linalg.norm(v)

        after_end = t > self.time[last] + 1e-6
        return {
            "progress": jnp.clip(lerp(self.progress), 0.0, 1.0),
            "phase": jnp.where(w > 0.5, self.phase[i1], self.phase[i0]),
            "joint_pos": lerp(self.joint_pos),
            "joint_vel": jnp.where(after_end, 0.0, lerp(self.joint_vel)),
            "trunk_pos": lerp(self.trunk_pos),
            "trunk_quat": qlerp(self.trunk_quat),
            "left_sole_pos": lerp(self.left_sole_pos),
            "right_sole_pos": lerp(self.right_sole_pos),
        }

    def numpy(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name))


def _fail(msg: str):
    raise ReferenceError(f"reference trajectory: {msg}")


def reference_from_arrays(arrays: dict, metadata: dict | str) -> Reference:
    """Validate and wrap a reference given as numpy arrays plus its metadata (dict or JSON string)."""
    metadata = _checked_metadata(metadata)
    out = _checked_tensors(arrays)
    rate, duration = _check_clock(out, metadata)
    order, walkready, phase_ends, t_kick, side = _checked_kick(metadata, duration)
    f32 = {k: jnp.asarray(v, jnp.float32) for k, v in out.items() if k != "phase"}
    return Reference(
        **f32,
        phase=jnp.asarray(out["phase"], jnp.int32),
        rate_hz=rate,
        duration=duration,
        t_kick=t_kick,
        phase_ends=phase_ends,
        kicking_side=side,
        joint_order=tuple(order),
        walkready=tuple(float(v) for v in walkready),
        metadata=dict(metadata),
    )


def _checked_metadata(metadata: dict | str) -> dict:
    """The metadata as a dict with every key, of this format and version."""
    if isinstance(metadata, str):
        try:
            metadata = json.loads(metadata)
        except json.JSONDecodeError as e:
            _fail(f"metadata is not valid JSON: {e}")
    if not isinstance(metadata, dict):
        _fail(f"metadata must be a dict, got {type(metadata).__name__}")
    for key in _META_KEYS:
        if key not in metadata:
            _fail(f"metadata lacks '{key}'")
    if metadata["format"] != FORMAT:
        _fail(f"format is '{metadata['format']}', expected '{FORMAT}'")
    if metadata["version"] != VERSION:
        _fail(f"format version {metadata['version']} is not supported (this reader knows {VERSION})")
    return metadata


def _checked_tensors(arrays: dict) -> dict:
    """The tensors as numpy arrays of the contract's shapes, finite, with valid phase indices."""
    missing = [k for k in _TENSORS if k not in arrays]
    if missing:
        _fail(f"missing tensors {missing}")
    time = np.asarray(arrays["time"])
    if time.ndim != 1:
        _fail(f"tensor 'time' must be 1-D, got shape {time.shape}")
    T = time.shape[0]
    out = {}
    for name, (has_t, tail) in _TENSORS.items():
        a = np.asarray(arrays[name])
        shape = ((T,) + tail) if has_t else tail
        if a.shape != shape:
            _fail(f"tensor '{name}' has shape {a.shape}, expected {shape}")
        if name == "phase":
            if not np.issubdtype(a.dtype, np.integer):
                _fail(f"tensor 'phase' must be integer, got {a.dtype}")
            if T and (a.min() < 0 or a.max() >= NUM_PHASES):
                _fail(f"phase indices must be in [0, {NUM_PHASES - 1}], got [{a.min()}, {a.max()}]")
        elif not np.all(np.isfinite(a)):
            _fail(f"tensor '{name}' has non-finite values")
        out[name] = a
    if T < 2:
        _fail(f"needs at least 2 samples, got {T}")
    return out


def _check_clock(out: dict, metadata: dict) -> tuple[float, float]:
    """(rate_hz, duration), after checking the samples' times, progress and quaternions against them."""
    rate = float(metadata["rate_hz"])
    duration = float(metadata["duration"])
    if not rate > 0:
        _fail(f"rate_hz must be positive, got {rate}")
    t = out["time"]
    steps = np.diff(t)
    # Samples sit at k / rate_hz; only the last interval may be shorter (last sample at the duration).
    if abs(t[0]) > 1e-9 or np.any(steps <= 0) or np.max(np.abs(steps[:-1] - 1.0 / rate), initial=0) > 1e-6:
        _fail("time must start at 0 and advance by 1 / rate_hz")
    if steps[-1] > 1.0 / rate + 1e-6:
        _fail("time must advance by 1 / rate_hz")
    if abs(t[-1] - duration) > 1.0 / rate:
        _fail(f"last sample at {t[-1]} s does not match duration {duration} s")
    if out["progress"].min() < -1e-9 or out["progress"].max() > 1 + 1e-9:
        _fail("progress outside [0, 1]")
    for name in ("trunk_quat", "left_sole_quat", "right_sole_quat"):
        norms = np.linalg.norm(out[name], axis=1)
        if np.max(np.abs(norms - 1.0)) > 1e-5:
            _fail(f"'{name}' holds non-unit quaternions (|q| in [{norms.min()}, {norms.max()}])")
    return rate, duration


def _checked_kick(metadata: dict, duration: float):
    """(joint order, walkready, phase ends, t_kick, kicking side) of the metadata, checked."""
    order = metadata["joint_order"]
    if (not isinstance(order, (list, tuple)) or len(order) != NUM_JOINTS
            or not all(isinstance(n, str) for n in order) or len(set(order)) != NUM_JOINTS):
        _fail(f"joint_order must be {NUM_JOINTS} distinct names, got {order}")
    walkready = metadata["walkready"]
    if len(walkready) != NUM_JOINTS or not all(math.isfinite(float(v)) for v in walkready):
        _fail(f"walkready must be {NUM_JOINTS} finite angles, got {walkready}")
    phase_ends = tuple(float(v) for v in metadata["phase_ends"])
    if len(phase_ends) != NUM_PHASES or any(b < a for a, b in zip(phase_ends, phase_ends[1:])):
        _fail(f"phase_ends must be {NUM_PHASES} non-decreasing times, got {phase_ends}")
    if abs(phase_ends[-1] - duration) > 1e-6:
        _fail(f"phase_ends end at {phase_ends[-1]}, duration is {duration}")
    t_kick = float(metadata["t_kick"])
    if not 0.0 <= t_kick <= duration:
        _fail(f"t_kick {t_kick} outside [0, duration {duration}]")
    side = metadata["kicking_side"]
    if side not in ("left", "right"):
        _fail(f"kicking_side must be 'left' or 'right', got {side!r}")
    return order, walkready, phase_ends, t_kick, side


def load_reference(path: str | Path) -> Reference:
    """Read and validate a `reference.safetensors` written by `orchestrator reference`."""
    from safetensors import safe_open
    from safetensors.numpy import load_file

    path = Path(path)
    if not path.is_file():
        raise ReferenceError(f"reference file not found: {path}")
    try:
        with safe_open(str(path), framework="numpy") as f:
            header = f.metadata() or {}
        arrays = load_file(str(path))
    except Exception as e:  # safetensors raises its own error types
        raise ReferenceError(f"{path}: not a readable safetensors file ({e})") from e
    if "deepkick" not in header:
        raise ReferenceError(f"{path}: safetensors __metadata__ has no 'deepkick' entry")
    try:
        return reference_from_arrays(arrays, header["deepkick"])
    except ReferenceError as e:
        raise ReferenceError(f"{path}: {e}") from e


def as_reference(reference):
    """Accept a Reference, a path to reference.safetensors, or (arrays, metadata) as Rust hands them over."""
    if isinstance(reference, Reference):
        return reference
    if isinstance(reference, (str, os.PathLike)):
        return load_reference(reference)
    if isinstance(reference, (tuple, list)) and len(reference) == 2:
        return reference_from_arrays(reference[0], reference[1])
    if isinstance(reference, Mapping) and "arrays" in reference and "metadata" in reference:
        return reference_from_arrays(reference["arrays"], reference["metadata"])
    raise TypeError(f"reference must be a Reference, a path or (arrays, metadata), not {type(reference).__name__}")


def synthetic_reference(mj_model, duration: float = 1.64, rate_hz: float = 30.0,
                        walkready: dict | None = None, kicking_side: str = "left") -> Reference:
    """A stand-in reference: the robot holds a walkready pose for `duration`, support sole at the origin.

    Trunk and sole poses come from MuJoCo FK of the pose, so the file is self-consistent."""
    import mujoco

    from jax_env.env import scene

    if walkready is None:
        # DeepKick's walkready (wolfgang_model.md sec. 5), leg joints only.
        walkready = {
            "LHipYaw": 0.0, "LHipRoll": 0.102, "LHipPitch": 0.480, "LKnee": 1.159,
            "LAnklePitch": -0.417, "LAnkleRoll": 0.102,
            "RHipYaw": 0.0, "RHipRoll": -0.097, "RHipPitch": -0.479, "RKnee": -1.159,
            "RAnklePitch": 0.455, "RAnkleRoll": -0.120,
        }
    order = [mj_model.actuator(i).name for i in range(12)]  # scene puts the legs first, chain order
    d = mujoco.MjData(mj_model)
    d.qpos[:] = mj_model.qpos0
    d.qpos[0:3] = 0.0
    d.qpos[3:7] = [1, 0, 0, 0]
    for name in order:
        d.qpos[mj_model.jnt_qposadr[mj_model.joint(name).id]] = walkready[name]
    mujoco.mj_kinematics(mj_model, d)
    support = "r_sole" if kicking_side == "left" else "l_sole"
    s_pos = d.site(support).xpos.copy()
    s_mat = d.site(support).xmat.reshape(3, 3).copy()
    # base_link in the support-sole frame: inverse of the sole pose in base_link.
    r_world_base = s_mat.T
    p_world_base = -s_mat.T @ s_pos

    def to_world(p):
        return r_world_base @ p + p_world_base

    def quat_of(mat):
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, mat.reshape(-1))
        return q

    T = int(math.ceil(duration * rate_hz - 1e-9)) + 1
    time = np.minimum(np.arange(T) / rate_hz, duration)
    lpos = to_world(d.site("l_sole").xpos)
    rpos = to_world(d.site("r_sole").xpos)
    lq = quat_of(r_world_base @ d.site("l_sole").xmat.reshape(3, 3))
    rq = quat_of(r_world_base @ d.site("r_sole").xmat.reshape(3, 3))
    ends = [duration * f for f in (0.39, 0.537, 0.616, 0.713, 0.805, 0.927, 1.0)]
    phase = np.searchsorted(np.array(ends), time, side="right").clip(0, 6).astype(np.int32)
    q = np.array([walkready[n] for n in order])
    arrays = {
        "time": time,
        "progress": time / duration,
        "phase": phase,
        "joint_pos": np.tile(q, (T, 1)),
        "joint_vel": np.zeros((T, 12)),
        "trunk_pos": np.tile(p_world_base, (T, 1)),
        "trunk_quat": np.tile(quat_of(r_world_base), (T, 1)),
        "left_sole_pos": np.tile(lpos, (T, 1)),
        "right_sole_pos": np.tile(rpos, (T, 1)),
        "left_sole_quat": np.tile(lq, (T, 1)),
        "right_sole_quat": np.tile(rq, (T, 1)),
        "ball_start": np.array([lpos[0] + 0.2, lpos[1] - 0.02, scene.BALL_RADIUS]),
    }
    metadata = {
        "format": FORMAT, "version": VERSION, "rate_hz": rate_hz, "duration": duration,
        "t_kick": 0.5 * (ends[2] + ends[3]), "phase_ends": ends,
        "kicking_side": kicking_side, "joint_order": order, "walkready": q.tolist(),
        "kick_params": {}, "goal": {}, "max_ik_residual": [0.0, 0.0], "urdf_digest": "synthetic",
        "synthetic": True,
    }
    return reference_from_arrays(arrays, metadata)


def reference_digest(reference) -> str:
    """sha256 over the reference's arrays (name, dtype, shape, bytes) and its metadata JSON: the policy
    file's `reference_digest` (docs/contracts.md, "Policy file")."""
    h = hashlib.sha256()
    if dataclasses.is_dataclass(reference):
        for f in dataclasses.fields(reference):
            v = getattr(reference, f.name)
            if hasattr(v, "shape"):
                a = np.ascontiguousarray(np.asarray(v))
                h.update(f"{f.name}:{a.dtype}:{a.shape}".encode())
                h.update(a.tobytes())
    meta = getattr(reference, "metadata", None)
    if isinstance(meta, Mapping):
        h.update(json.dumps(meta, sort_keys=True, default=files.json_default).encode())
    return h.hexdigest()
