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

try:
    with _contextlib.redirect_stdout(_io.StringIO()):
        import mujoco.mjx  # noqa: F401
except ImportError:  # the standard-library-only probes (e.g. render --check-gl) run without it
    pass
else:
    import sys as _sys

    _warp = _sys.modules.get("warp")
    if _warp is not None:
        if hasattr(_warp, "LOG_WARNING"):  # warp-lang >= 1.18
            _warp.config.log_level = _warp.LOG_WARNING
        else:
            _warp.config.quiet = True
