"""Observation components and the named states built from them (docs/contracts.md).

Each component maps an `ObsInputs` to a fixed-size vector; a state is an ordered tuple of component names.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class ObsInputs:
    """What the components read. trunk_quat (w, x, y, z) in the world; gyro in the trunk (IMU) frame."""

    progress: Any
    trunk_quat: Any
    gyro: Any


def roll_pitch(quat):
    """Roll and pitch of a (w, x, y, z) quaternion relative to gravity, yaw removed (ZYX Euler angles)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    roll = jnp.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = jnp.arcsin(jnp.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return roll, pitch


def _phase(inp: ObsInputs):
    return jnp.reshape(jnp.clip(inp.progress, 0.0, 1.0), (1,))


def _orientation(inp: ObsInputs):
    roll, pitch = roll_pitch(inp.trunk_quat)
    return jnp.stack([roll, pitch]) / math.pi


def _angular_velocity(inp: ObsInputs):
    return jnp.asarray(inp.gyro) / 10.0


COMPONENTS: dict[str, tuple[int, Callable[[ObsInputs], Any]]] = {
    "phase": (1, _phase),
    "orientation": (2, _orientation),
    "angular_velocity": (3, _angular_velocity),
}

STATES: dict[str, tuple[str, ...]] = {
    "PhaseState": ("phase",),
    "OrientationState": ("phase", "orientation"),
    "GyroState": ("phase", "orientation", "angular_velocity"),
}


@dataclasses.dataclass(frozen=True)
class Observation:
    name: str
    components: tuple[str, ...]

    @property
    def size(self) -> int:
        return sum(COMPONENTS[c][0] for c in self.components)

    def __call__(self, inp: ObsInputs):
        return jnp.concatenate([COMPONENTS[c][1](inp) for c in self.components]).astype(jnp.float32)

    def spec(self) -> dict:
        """The `observation` entry of the policy file's metadata."""
        return {"name": self.name,
                "components": [{"name": c, "size": COMPONENTS[c][0]} for c in self.components],
                "size": self.size}


def compose(components, name: str | None = None) -> Observation:
    """An observation from component names, in the given order (e.g. ("phase", "angular_velocity"))."""
    components = tuple(components)
    unknown = [c for c in components if c not in COMPONENTS]
    if unknown or not components:
        raise ValueError(f"unknown observation components {unknown}; known: {sorted(COMPONENTS)}")
    return Observation(name or "+".join(components), components)


def build(name: str) -> Observation:
    """The named state (PhaseState, OrientationState, GyroState), or components joined by '+'."""
    if name in STATES:
        return Observation(name, STATES[name])
    if "+" in name or name in COMPONENTS:
        return compose(name.split("+"))
    raise ValueError(f"unknown observation state '{name}'; known: {sorted(STATES)} or components "
                     f"{sorted(COMPONENTS)} joined by '+'")
