"""JAX's persistent compilation cache, set up once per process before its first compile.

One folder serves every process that compiles: a user's runs side by side, the variants of a study, the
workers of the test suite. JAX writes an entry in place, so a process reading an entry another one is
still writing can get half of it (jaxlib was seen to crash deserialising). With a size limit set, JAX
reads and writes every entry under a file lock (the `filelock` package, pinned in requirements.txt) and
drops the least recently used entries beyond the limit; without the package the cache stays unlocked.
"""

from __future__ import annotations

import importlib.util
import os

# Beyond this the least recently used programs go (a training's programs take a few hundred MB on CPU).
MAX_BYTES = 16 * 2**30


def default_dir() -> str:
    return os.path.join(os.path.expanduser("~"), ".cache", "deepkick", "jax")


def configure() -> str | None:
    """Turn the cache on (in $JAX_COMPILATION_CACHE_DIR or else default_dir()), keep every program in it,
    and make it safe to share (the lock, with a size limit, unless the user set a limit). Returns the
    folder, or None when none can be made. Settings made by the user (JAX's own environment variables
    or jax.config) win. Idempotent. JAX sets its cache up at the first compile of a process; one set up
    before this (a command that compiled something first) is set up again, so that the programs it
    writes from here on carry their access times.

    Besides saving compile time across runs the cache matters inside one run: brax's pmapped training
    epoch is compiled again on its second call (different input placement), and only the cache turns
    that second compile into a load."""
    import jax

    path = jax.config.jax_compilation_cache_dir
    if not path:
        path = default_dir()
        try:
            os.makedirs(path, exist_ok=True)
        except OSError:
            return None
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    if jax.config.jax_compilation_cache_max_size == -1 and locking_available():
        jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)
    if is_locked():
        _reset_if_set_up_without_limit()
        repair(path)
    return path


def _reset_if_set_up_without_limit() -> None:
    """If JAX already set its cache up without the size limit (so without access times and the lock),
    have it set up again at the next compile. Through JAX's private compilation_cache module; a jax
    without these names is left as it is."""
    try:
        from jax._src import compilation_cache as cc
    except ImportError:  # pragma: no cover
        return
    if not getattr(cc, "_cache_initialized", False) or not callable(getattr(cc, "reset_cache", None)):
        return
    cache = getattr(cc, "_cache", None)
    if cache is None or not getattr(cache, "eviction_enabled", True):
        cc.reset_cache()


def repair(path: str) -> list[str]:
    """Give the entries of `path` that have a program but no access time one (the program file's
    modification time, in JAX's format); returns their names.

    With a size limit JAX writes an entry as two files, the program (`<key>-cache`) and then its access
    time (`<key>-atime`); without one (a process whose cache JAX set up before configure()) only the
    program. JAX's eviction scan fails on a program without its time: every later write to the cache
    raises (a warning per compile) and nothing new is kept. The program is kept: a half-written one (a
    process killed while writing it) fails to load with a warning and is compiled and written again.
    Done under JAX's own lock, so no entry being written by another process is touched."""
    import filelock

    fixed = []
    try:
        with filelock.FileLock(os.path.join(path, ".lockfile"), timeout=10):
            for name in os.listdir(path):
                if not name.endswith("-cache"):
                    continue
                atime = os.path.join(path, name[:-6] + "-atime")
                if not os.path.exists(atime):
                    stamp = os.stat(os.path.join(path, name)).st_mtime_ns
                    with open(atime, "wb") as f:
                        f.write(int(stamp).to_bytes(8, "little"))  # as jax._src.lru_cache writes it
                    fixed.append(name)
    except (OSError, filelock.Timeout):
        pass  # the cache then behaves as JAX makes it; nothing here is needed to compile
    return fixed


def locking_available() -> bool:
    return importlib.util.find_spec("filelock") is not None


def is_locked() -> bool:
    """Whether this process's cache reads and writes under the file lock (a size limit and filelock)."""
    import jax

    return jax.config.jax_compilation_cache_max_size > 0 and locking_available()
