"""Paths and loaders shared by the jax_env tests (no JAX import here: conftest.py imports this module
before it sets the JAX environment variables)."""

from __future__ import annotations

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = REPO / "configs" / "default.toml"
# The Rust kick engine's demonstration, written by `orchestrator reference --out target/test-data/ref`
# (scripts/test).
REAL_REFERENCE = REPO / "target" / "test-data" / "ref" / "reference.safetensors"


def default_config() -> dict:
    """A fresh copy of configs/default.toml (in the pipeline Rust hands the resolved config over)."""
    with open(DEFAULT_CONFIG, "rb") as f:
        return tomllib.load(f)


def real_reference_path() -> Path:
    """REAL_REFERENCE, failing (not skipping) when it has not been generated."""
    assert REAL_REFERENCE.exists(), f"{REAL_REFERENCE} is missing: run scripts/test (it generates target/test-data/ref)"
    return REAL_REFERENCE
