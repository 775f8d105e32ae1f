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


@pytest.fixture(scope="session")
def config() -> dict:
    """configs/default.toml (tests copy before changing it)."""
    return default_config()


@pytest.fixture(scope="session")
def ref():
    """The real demonstration (target/test-data/ref/reference.safetensors; scripts/test writes it first)."""
    from jax_env.env import reference

    return reference.load_reference(real_reference_path())
