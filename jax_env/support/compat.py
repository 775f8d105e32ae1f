"""Compatibility shim: brax 0.14.2 PPO on jax >= 0.10.

brax's PPO (and `brax.training.pmap`) still calls `jax.device_put_replicated`, which jax 0.10 removed
(accessing it raises AttributeError there). `install()` puts a replacement under that name when it is
missing, so the same code trains on the CPU pin (jax 0.9.2, where the original still exists and nothing
is changed) and on the GPU machine's newer jax.
"""

from __future__ import annotations

from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

_AXIS = "_device_put_replicated"


def device_put_replicated(x: Any, devices: Sequence[Any], axis_name: str = _AXIS) -> Any:
    """Replicate every leaf of `x` along a new leading axis, one slice per device.

    Same contract as the removed jax function: leaf shape `s` becomes `(len(devices),) + s`, slice `i`
    lives in the memory of `devices[i]`. Placement goes through `jax.device_put` with a sharding over
    exactly the given devices (the layout the new shard_map-based `jax.pmap` expects). `axis_name` names
    the mesh axis: the shard_map-based pmap compiles a function once per input sharding, and its outputs
    live on a mesh named after its `axis_name`, so inputs placed on a mesh of that name hit the same
    compilation as the outputs of earlier calls (jax's own function names the axis as _AXIS does).
    """
    if isinstance(devices, (str, bytes)) or not isinstance(devices, Sequence) or len(devices) == 0:
        raise ValueError("device_put_replicated: `devices` must be a non-empty sequence of devices")
    devices = list(devices)
    mesh = jax.sharding.Mesh(np.array(devices), (axis_name,))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(axis_name))
    n = len(devices)

    def put(leaf):
        leaf = jnp.asarray(leaf)
        # Stacking copies, but this runs once per training run on small state; it also keeps typed
        # (PRNG key) arrays working, which a numpy broadcast would not.
        stacked = jnp.stack([leaf] * n)
        return jax.device_put(stacked, sharding)

    return jax.tree_util.tree_map(put, x)


def _has_native() -> bool:
    # On jax >= 0.10 the attribute is a stub whose access raises AttributeError; hasattr covers both.
    try:
        return callable(getattr(jax, "device_put_replicated"))
    except AttributeError:
        return False


def install() -> bool:
    """Define `jax.device_put_replicated` if this jax lacks it. Idempotent.

    Returns True when the shim is (now or already) the active implementation, False when jax still
    has its own (jax < 0.10: nothing is touched).
    """
    if getattr(jax, "device_put_replicated", None) is device_put_replicated:
        return True
    if _has_native():
        return False
    jax.device_put_replicated = device_put_replicated
    return True
