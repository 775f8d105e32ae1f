"""Action spaces. JointAction: 12 values in [-1, 1] mapped linearly onto the URDF joint limits.

target = low + (a + 1) / 2 * (high - low), with a clipped to [-1, 1] (docs/contracts.md, policy file).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np


class JointAction:
    """Maps policy outputs onto leg-joint position targets (order = the reference's joint_order)."""

    name = "joint"

    def __init__(self, joint_names, low, high):
        self.joint_names = tuple(joint_names)
        self.low = np.asarray(low, np.float64)
        self.high = np.asarray(high, np.float64)
        if self.low.shape != (len(self.joint_names),) or self.high.shape != self.low.shape:
            raise ValueError("JointAction: low/high must have one entry per joint")
        if np.any(self.high <= self.low):
            bad = [n for n, lo, hi in zip(self.joint_names, self.low, self.high) if hi <= lo]
            raise ValueError(f"JointAction: joints without a positive range: {bad}")

    @classmethod
    def from_model(cls, mj_model, joint_names) -> "JointAction":
        low, high = [], []
        for name in joint_names:
            jid = mj_model.joint(name).id
            if not mj_model.jnt_limited[jid]:
                raise ValueError(f"JointAction: joint {name} has no limits in the model")
            low.append(mj_model.jnt_range[jid, 0])
            high.append(mj_model.jnt_range[jid, 1])
        return cls(joint_names, low, high)

    @property
    def size(self) -> int:
        return len(self.joint_names)

    def to_targets(self, action):
        """Joint targets [rad] for actions (..., 12); traceable."""
        a = jnp.clip(action, -1.0, 1.0)
        low = jnp.asarray(self.low, jnp.float32)
        high = jnp.asarray(self.high, jnp.float32)
        return jnp.clip(low + (a + 1.0) * 0.5 * (high - low), low, high)

    def from_targets(self, targets):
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


def walkready_bias(reference, mj_model=None) -> np.ndarray:
    """The reference's walkready pose in JointAction scale (uses the project scene when no model is given)."""
    if mj_model is None:
        from jax_env import scene

        mj_model = scene.build_model()
    return JointAction.from_model(mj_model, reference.joint_order).walkready_bias(reference.walkready)
