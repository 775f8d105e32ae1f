"""DeepKick-RS Python side: the MJX kick environment (scene, reference, env, rewards, observations,
actions) and its Brax PPO training, evaluation and export. Submodules are imported explicitly
(`from jax_env.env.kick import KickEnv`); importing the package pulls in only mujoco.mjx (and jax), silenced."""

# mujoco.mjx prints "Failed to import warp: ..." on stdout when its optional Warp backend (sim.backend =
# "warp") is missing, and stdout carries the commands' results: import it once here, silenced. Where warp
# is there, its start banner and one line per kernel module loaded are kept quiet too.
import contextlib as _contextlib
import io as _io

from jax_env.support import xla_options as _xla_options

# XLA's CPU flags for training (jax_env.support.xla_options), before anything in the process compiles.
_xla_options.configure_cpu_flags()

import os as _os
import sys as _sys

# MuJoCo Warp (sim.backend = "warp") costs seconds of import in every process that loads mujoco.mjx
# with warp-lang installed: MJX loads it only where asked for (DEEPKICK_WARP=1, or sys.deepkick_warp,
# which the orchestrator sets for a warp config before its first call into jax_env).
_WARP_WANTED = _os.environ.get("DEEPKICK_WARP") == "1" or bool(getattr(_sys, "deepkick_warp", False))
if not _WARP_WANTED and "warp" not in _sys.modules:
    _sys.modules["warp"] = None  # `import warp` raises ImportError: MJX runs without its warp implementation

try:
    with _contextlib.redirect_stdout(_io.StringIO()):
        import mujoco.mjx  # noqa: F401
except ImportError:  # the standard-library-only probes (e.g. render --check-gl) run without it
    pass
else:
    _warp = _sys.modules.get("warp")
    if _warp is not None:
        _warp.config.log_level = _warp.LOG_WARNING
