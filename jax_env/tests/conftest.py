"""Shared setup of the jax_env tests. pytest imports this before the test modules, so the environment
set here is in place before any of them imports jax: quiet TensorFlow/XLA logging and the persistent
compilation cache in .jax_cache (every compilation is cached, under a file lock; scripts/test sets the same).

Fixtures here are cheap and compile nothing; the compiled ones (jitted reset/step, rollouts) stay in
their modules, module-scoped (scripts/test runs each test file in its own interpreter)."""

from __future__ import annotations

import importlib.util
import os

import pytest

from _common import REPO, default_config, real_reference_path

os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(REPO / ".jax_cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "-1")
# The test workers share one cache folder (scripts/test_units.py): locked, with jax_env.support.compile_cache.MAX_BYTES
# (written out: importing jax_env would import jax before the settings above).
if importlib.util.find_spec("filelock") is not None:
    os.environ.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(16 * 2**30))


def pytest_configure(config):
    """MuJoCo Warp (its tests are in test_physics.py) costs seconds of import in every process that
    loads it, so jax_env keeps it out unless DEEPKICK_WARP=1: set here when this run includes
    test_physics.py (scripts/test runs each file in its own interpreter; a run of the whole folder in
    one loads it for all). Before any test module imports jax_env."""
    named = [str(a) for a in config.args]
    files = [a for a in named if a.split("::")[0].endswith(".py")]
    if not files or any(f.split("::")[0].endswith("test_physics.py") for f in files):
        os.environ.setdefault("DEEPKICK_WARP", "1")


@pytest.fixture(scope="session")
def config() -> dict:
    """configs/default.toml (tests copy before changing it)."""
    return default_config()


@pytest.fixture(scope="session")
def ref():
    """The real demonstration (target/test-data/ref/reference.safetensors; scripts/test writes it first)."""
    from jax_env.env import reference

    return reference.load_reference(real_reference_path())
