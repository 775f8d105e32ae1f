"""Trace a function once, replay its jaxpr in every program that calls it.

    out = traced.replay(cache, fn, *args)

jax traces a function again inside every jitted program that calls it, and a `jax.jit`-wrapped function
is traced again under pmap's shard_map (its inputs' avals carry the manual mesh axes). For the env step
that is seconds of Python (MJX's collision, constraint and solver code) in each of the training epoch and
the evaluation rollout. `replay` traces `fn` on abstract inputs once per argument structure, shape, dtype
and weak type (the cache's key), and afterwards binds the recorded primitives to the actual arguments:
the same operations, so the same program and the same numbers, in about a tenth of the time.

`fn` must be a pure function of its arguments and of state that does not change after the first
call (KickEnv's attributes are fixed once it is built; jax settings that shape a trace, such as x64 or
matmul precision, must not change in between either). Without `jax.extend.core.jaxpr_as_fun` (a jax
that lacks it) `fn` is called directly.
"""

from __future__ import annotations

from typing import Any, Callable

import jax

try:
    from jax.extend.core import jaxpr_as_fun
except ImportError:  # pragma: no cover  (a jax without the extension API: trace every time)
    jaxpr_as_fun = None


def _aval(x) -> tuple:
    a = jax.typeof(x) if hasattr(jax, "typeof") else jax.core.get_aval(x)
    # Only what the trace depends on: under shard_map the avals also name the mesh axes a value varies
    # over, which the traced operations do not.
    return a.shape, a.dtype, bool(getattr(a, "weak_type", False))


def replay(cache: dict, fn: Callable, *args: Any) -> Any:
    """fn(*args), traced once per argument structure and avals (kept in `cache`) and replayed from its
    jaxpr."""
    if jaxpr_as_fun is None:
        return fn(*args)
    flat, tree = jax.tree_util.tree_flatten(args)
    avals = tuple(_aval(x) for x in flat)
    key = (tree, avals)
    entry = cache.get(key)
    if entry is None:
        shapes = [jax.ShapeDtypeStruct(shape, dtype, weak_type=weak) for shape, dtype, weak in avals]
        closed, out_shape = jax.make_jaxpr(fn, return_shape=True)(*jax.tree_util.tree_unflatten(tree, shapes))
        entry = cache[key] = (jaxpr_as_fun(closed), jax.tree_util.tree_structure(out_shape))
    run, out_tree = entry
    return jax.tree_util.tree_unflatten(out_tree, run(*flat))
