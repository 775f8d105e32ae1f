"""Shared plumbing: the typed config, the error classes, atomic file writes, the brax/jax compatibility
shim, the compile cache and XLA's CPU options."""
