"""XLA compiler options for the programs that only step the env (evaluation rollouts), on the CPU.

XLA's CPU backend compiles elementwise fusions with its newer MLIR "fusion emitters" by default. For the
MJX env step, a long chain of small gathers, quaternion products and scatters, the older emitters
compile the same program in about 60 % of the time and run it as fast (BENCHMARKS.md, "Compile options
for the evaluation programs"). The training epoch is left at XLA's defaults: with the older emitters its
compile did not shrink and its rollouts and gradient steps ran slower.

Options go per program (`jax.jit(..., compiler_options=...)`), so nothing else a user compiles in the
process changes. An option this jaxlib does not know is an error at compile time, so it is probed once
on a tiny program and dropped if refused; on other backends there are none.
"""

from __future__ import annotations

import functools

_ENV_PROGRAM_CPU_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


@functools.cache
def env_program_options() -> dict:
    """The compiler_options for a jitted program that steps the env: the CPU options above where this
    jaxlib accepts them, else none."""
    import jax
    import jax.numpy as jnp

    if jax.default_backend() != "cpu":
        return {}
    try:
        probe = jax.jit(lambda x: x + 1, compiler_options=_ENV_PROGRAM_CPU_OPTIONS)
        jax.block_until_ready(probe(jnp.zeros((), jnp.float32)))
    except Exception:  # noqa: BLE001  (a jaxlib without the option: XLA's defaults)
        return {}
    return dict(_ENV_PROGRAM_CPU_OPTIONS)


def jit_env_program(fn, **kwargs):
    """jax.jit(fn, **kwargs) with env_program_options()."""
    import jax

    return jax.jit(fn, compiler_options=env_program_options() or None, **kwargs)
