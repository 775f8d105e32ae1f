"""XLA compiler settings for the CPU: process-wide flags (configure_cpu_flags), and compiler options for
the programs that only step the env (evaluation rollouts).

XLA's CPU backend compiles elementwise fusions with its newer MLIR "fusion emitters" by default. For the
MJX env step, a long chain of small gathers, quaternion products and scatters, the older emitters
compile the same program in about 70 % of the time and run it as fast (BENCHMARKS.md, "Compile options
for the evaluation programs"). For brax's training epoch they did not help until the learning part was
looked at: XLA's tree-reduction rewriter splits the observation normaliser's batch reductions into
reduce-windows, which the older emitters unroll into kernels that LLVM compiles for about 19 s. Without
that rewrite both the epoch's compile and its run are faster (BENCHMARKS.md, "XLA's older emitters for
the whole training"). brax's pmapped epoch takes no compiler options, so on the CPU these two settings
go into XLA_FLAGS for the whole process (configure_cpu_flags, called when jax_env is imported, before
anything compiles):

- only in a process that can only run on the CPU (JAX_PLATFORMS=cpu, or no GPU plugin installed), so a
  GPU run keeps XLA's defaults;
- only with the jaxlib these flags were measured on (XLA aborts the process on a flag it does not know);
- never over a value of the same flag the user set, and not at all with DEEPKICK_XLA_DEFAULTS=1;
- not once jax has created a backend in the process (XLA has read its flags by then).

Per-program options (`jax.jit(..., compiler_options=...)`) stay for the env programs, for a process the
flags could not be set in. An option this jaxlib does not know is an error at compile time, so it is
probed once on a tiny program and dropped if refused; on other backends there are none.
"""

from __future__ import annotations

import functools
import os
import sys

_ENV_PROGRAM_CPU_OPTIONS = {"xla_cpu_use_fusion_emitters": False}

# The process-wide CPU flags (name, value), and the jaxlib releases (major.minor) they were measured on.
CPU_FLAGS = (("xla_cpu_use_fusion_emitters", "false"), ("xla_disable_hlo_passes", "tree_reduction_rewriter"))
MEASURED_JAXLIB = ("0.9",)
OPT_OUT = "DEEPKICK_XLA_DEFAULTS"


def cpu_flags(environ, jaxlib_version: str | None, gpu_plugins: bool, backends_initialized: bool) -> str | None:
    """The XLA_FLAGS value configure_cpu_flags sets for a process with this environment, jaxlib version,
    GPU plugins (any installed) and backend state, or None to leave XLA_FLAGS as it is."""
    if environ.get(OPT_OUT, "") not in ("", "0") or backends_initialized or jaxlib_version is None:
        return None
    if ".".join(jaxlib_version.split(".")[:2]) not in MEASURED_JAXLIB:
        return None
    platforms = environ.get("JAX_PLATFORMS", "").strip().lower()
    if platforms != "cpu" and (gpu_plugins or platforms):
        return None
    current = environ.get("XLA_FLAGS", "").split()
    given = {tok.lstrip("-").split("=", 1)[0] for tok in current}
    extra = [f"--{name}={value}" for name, value in CPU_FLAGS if name not in given]
    return " ".join(current + extra) if extra else None


def _gpu_plugins() -> bool:
    """Whether a jax GPU plugin is installed (jax finds them as jax_plugins modules or entry points)."""
    import importlib.metadata
    import importlib.util

    try:
        if list(importlib.metadata.entry_points(group="jax_plugins")):
            return True
    except Exception:  # noqa: BLE001  (unreadable metadata: look for the namespace package instead)
        pass
    try:
        return importlib.util.find_spec("jax_plugins") is not None
    except (ImportError, ValueError):
        return False


def _jaxlib_version() -> str | None:
    import importlib.metadata

    try:
        return importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        return None


def _backends_initialized() -> bool:
    bridge = sys.modules.get("jax._src.xla_bridge")
    check = getattr(bridge, "backends_are_initialized", None)
    return bool(check()) if callable(check) else False


def configure_cpu_flags() -> bool:
    """Add CPU_FLAGS to XLA_FLAGS where cpu_flags says so (see the module docstring); True if it did.
    XLA reads XLA_FLAGS when jax first creates its backend: call this before anything is compiled."""
    value = cpu_flags(os.environ, _jaxlib_version(), _gpu_plugins(), _backends_initialized())
    if value is None:
        return False
    os.environ["XLA_FLAGS"] = value
    return True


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
