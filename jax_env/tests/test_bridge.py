"""The bridge (jax_env.bridge), the one module Rust calls: every command function is there, errors the
user caused reach Rust as UserError (the project's own error classes derive from it, a ValueError or a
missing file is turned into one), and library output goes to stderr, never to the command's stdout.
Nothing here compiles more than a tiny XLA program: fast."""

from __future__ import annotations

import errno
import inspect
import json
import os

import numpy as np
import pytest

from jax_env import bridge
from jax_env.support import compile_cache, errors
from jax_env.env.kick import ConfigError
from jax_env.env.ik import IkModelError
from jax_env.env.reference import ReferenceError
from jax_env.evaluation.render import RenderError
from jax_env.env.scene import SceneError
from jax_env.training.train import TrainingDiverged

# The functions orchestrator/src calls by name (python::call / call_json / inputs::call_python).
RUST_CALLS = {"reference", "train", "evaluate", "push_sweep", "render", "render_states", "bench", "tune_study",
              "tune_mjx_check", "versions", "doctor"}


def test_every_function_rust_calls_is_a_bridge_command():
    here = os.path.dirname(__file__)
    src = os.path.join(here, "..", "..", "orchestrator", "src")
    text = "".join(open(os.path.join(d, f)).read() for d, _, fs in os.walk(src) for f in fs if f.endswith(".rs"))
    for name in RUST_CALLS:
        assert f'"{name}"' in text, f"Rust no longer calls bridge.{name}: update RUST_CALLS"
        fn = getattr(bridge, name)
        assert callable(fn) and hasattr(fn, "__wrapped__"), f"bridge.{name} is not wrapped by @command"
    assert RUST_CALLS | {"UserError"} == set(bridge.__all__)


@pytest.mark.parametrize("cls", [ConfigError, IkModelError, ReferenceError, RenderError, SceneError, TrainingDiverged])
def test_the_project_errors_are_user_errors(cls):
    assert issubclass(cls, errors.UserError)
    assert bridge.UserError is errors.UserError


def test_errors_are_classified_by_cause_what_the_user_can_fix_is_one_line_and_a_bug_stays_a_bug(tmp_path):
    @bridge.command
    def bad_value():
        raise errors.InputError("episodes must be >= 1, got 0")

    @bridge.command
    def missing(path):
        open(path)

    @bridge.command
    def raises(e):
        raise e

    @bridge.command
    def library_value_error():
        np.zeros(3).reshape(2)  # a ValueError from numpy: a bug in the caller, not the user's input

    with pytest.raises(errors.UserError, match=r"^episodes must be >= 1, got 0$"):
        bad_value()
    with pytest.raises(errors.UserError, match=r"^/nonexistent/nowhere.safetensors: No such file or directory$"):
        missing("/nonexistent/nowhere.safetensors")
    # A folder the user may not write, a full disk: one line with the path (tests run as root, who may
    # write anywhere, so the errors are raised as the system raises them).
    full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "eval.json"))
    with pytest.raises(errors.UserError, match=r"eval.json: No space left on device$"):
        raises(full)
    denied = PermissionError(errno.EACCES, os.strerror(errno.EACCES), "/policies/x.safetensors")
    with pytest.raises(errors.UserError, match=r"^/policies/x.safetensors: Permission denied$"):
        raises(denied)
    # Bugs stay what they are (Rust shows their traceback and says it is a bug).
    with pytest.raises(KeyError):
        raises(KeyError("a bug"))
    with pytest.raises(ValueError) as info:
        library_value_error()
    assert not isinstance(info.value, errors.UserError)
    with pytest.raises(OSError) as info:
        raises(OSError(errno.EBADF, os.strerror(errno.EBADF)))
    assert not isinstance(info.value, errors.UserError)


def test_a_failed_json_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "eval.json"
    bridge._write_json(str(target), {"ball": 1.0})
    # The target is now a folder: the final rename fails.
    blocked = tmp_path / "blocked.json"
    blocked.mkdir()
    with pytest.raises(OSError):
        bridge._write_json(str(blocked), {"ball": 2.0})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocked.json", "eval.json"]
    assert json.loads(target.read_text()) == {"ball": 1.0}


def test_library_output_goes_to_stderr(capfd):
    @bridge.command
    def noisy():
        print("Failed to import warp: No module named 'warp'")
        return 7

    assert noisy() == 7
    out, err = capfd.readouterr()
    assert out == "" and "Failed to import warp" in err


def test_a_policy_file_that_is_not_there_is_a_user_error_before_any_work(ref, config, tmp_path):
    with pytest.raises(errors.UserError, match="policy file not found"):
        bridge.evaluate(ref, config, str(tmp_path / "none.safetensors"), 4)
    with pytest.raises(errors.UserError):
        bridge.push_sweep(ref, config, str(tmp_path), [0.0, 10.0], 4)


def test_the_reference_rust_hands_over_is_validated():
    from safetensors import safe_open
    from safetensors.numpy import load_file

    from _common import real_reference_path

    path = str(real_reference_path())
    with safe_open(path, framework="numpy") as f:
        meta = f.metadata()["deepkick"]
    arrays = load_file(path)
    ref = bridge.reference(arrays, meta)
    assert ref.num_samples == len(arrays["time"])
    del arrays["joint_pos"]
    with pytest.raises(errors.UserError, match="joint_pos"):
        bridge.reference(arrays, meta)


def test_doctor_lists_versions_and_missing_packages():
    out = bridge.doctor(["numpy", "no-such-package-deepkick"])
    assert out["packages"]["numpy"] == np.__version__
    assert out["packages"]["no-such-package-deepkick"] is None
    assert out["devices"] and out["python"].count(".") == 2


def test_command_signatures_take_reference_and_config_first():
    for name in ("evaluate", "push_sweep", "render", "render_states"):
        params = list(inspect.signature(getattr(bridge, name)).parameters)
        assert params[:3] == ["reference", "config", "policy_path"], name


def test_a_command_that_compiles_shares_a_locked_cache_and_the_others_do_not_touch_jax(tmp_path):
    """In a fresh process without JAX settings (HOME in tmp_path): a compiling command turns the cache on in
    ~/.cache/deepkick/jax with the size limit under which jax's own cache locks every read and write;
    the commands that compile nothing (`doctor` here) leave jax's settings alone."""
    import subprocess
    import sys

    script = """
import json, sys
from jax_env import bridge
from jax_env.support import compile_cache
import jax
seen = {"before": jax.config.jax_compilation_cache_dir}
bridge.doctor([])
seen["after_doctor"] = jax.config.jax_compilation_cache_dir

@bridge.command
def compiles():
    return {"dir": jax.config.jax_compilation_cache_dir, "max": jax.config.jax_compilation_cache_max_size,
            "locked": compile_cache.is_locked()}

seen.update(compiles())
from jax._src.lru_cache import LRUCache
c = LRUCache(seen["dir"], max_size=seen["max"])
seen["jax_locks"] = bool(c.eviction_enabled) and hasattr(c, "lock")
print(json.dumps(seen))
"""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "XLA_"))}
    env["HOME"] = str(tmp_path)
    root = os.path.join(os.path.dirname(__file__), "..", "..")
    p = subprocess.run([sys.executable, "-c", script], cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    import json

    seen = json.loads(p.stdout.strip().splitlines()[-1])
    assert seen["before"] is None and seen["after_doctor"] is None
    assert seen["dir"] == str(tmp_path / ".cache" / "deepkick" / "jax") and os.path.isdir(seen["dir"])
    assert seen["max"] > 0 and seen["locked"] and seen["jax_locks"]


def test_an_entry_without_its_access_time_gets_one_so_the_cache_keeps_working(tmp_path):
    """A program without an access time (a process killed while JAX wrote the entry, or one whose cache
    JAX set up without the size limit) makes JAX's own cache fail on every later write (nothing new would
    be kept). compile_cache.repair, run when a command turns the cache on, gives it one (the program's
    modification time) and keeps the program."""
    from jax._src.lru_cache import LRUCache

    cache = LRUCache(str(tmp_path), max_size=2**20)
    cache.put("kept", b"a whole program")
    (tmp_path / "orphan-cache").write_bytes(b"a program")  # no -atime written
    with pytest.raises(FileNotFoundError):
        cache.put("new", b"another program")
    assert compile_cache.repair(str(tmp_path)) == ["orphan-cache"]
    stamp = int.from_bytes((tmp_path / "orphan-atime").read_bytes(), "little")
    assert stamp == os.stat(tmp_path / "orphan-cache").st_mtime_ns
    cache.put("new", b"another program")
    assert cache.get("kept") == b"a whole program" and cache.get("new") == b"another program"
    assert cache.get("orphan") == b"a program"
    assert compile_cache.repair(str(tmp_path)) == []


def test_a_process_that_compiled_before_the_cache_was_configured_keeps_every_entry(tmp_path):
    """The orchestrator's commands may compile something before compile_cache.configure() (e.g. the
    reference's arrays): JAX then sets its cache up without the size limit and writes programs without
    access times. configure() has JAX set the cache up again, and the next process keeps those programs:
    a warm cache compiles nothing again (with the repair of 4f9a0d8 alone, every such entry was
    deleted at the next command)."""
    import subprocess
    import sys

    script = """
import jax, jax.numpy as jnp
jax.block_until_ready(jax.jit(lambda x: x + 1.0)(jnp.ones(3)))  # compiled before configure()
from jax_env.support import compile_cache
compile_cache.configure()
jax.block_until_ready(jax.jit(lambda x: x * 3.0)(jnp.ones(5)))
"""
    root = os.path.join(os.path.dirname(__file__), "..", "..")
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    env.update(JAX_COMPILATION_CACHE_DIR=str(tmp_path), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
               JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="-1", JAX_PLATFORMS="cpu")

    def run():
        p = subprocess.run([sys.executable, "-c", script], cwd=root, env=env, capture_output=True, text=True,
                           timeout=300)
        assert p.returncode == 0, p.stderr[-3000:]
        return sorted(n for n in os.listdir(tmp_path) if n.endswith("-cache"))

    first = run()
    assert len(first) >= 2, first
    atimes = [n for n in os.listdir(tmp_path) if n.endswith("-atime")]
    # The program compiled after configure() has its access time (JAX's cache with the limit).
    assert atimes, os.listdir(tmp_path)
    second = run()
    assert second == first  # nothing removed, nothing compiled again
    assert all(os.path.exists(tmp_path / (n[:-6] + "-atime")) for n in second)


def test_cpu_flags_are_added_only_where_they_were_measured_and_never_over_the_users():
    """jax_env.support.xla_options.cpu_flags: the process-wide XLA flags of a CPU-only process (BENCHMARKS.md,
    "XLA's older emitters for the whole training"), and every case that must leave XLA_FLAGS alone."""
    from jax_env.support.xla_options import cpu_flags

    ours = "--xla_cpu_use_fusion_emitters=false --xla_disable_hlo_passes=tree_reduction_rewriter"
    assert cpu_flags({}, "0.9.2", False, False) == ours
    assert cpu_flags({"JAX_PLATFORMS": "cpu"}, "0.9.2", True, False) == ours  # a GPU plugin, but CPU asked for
    # The user's other flags stay, in front; a flag the user set keeps the user's value.
    assert cpu_flags({"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}, "0.9.2", False, False) == (
        "--xla_force_host_platform_device_count=2 " + ours)
    assert cpu_flags({"XLA_FLAGS": "--xla_cpu_use_fusion_emitters=true"}, "0.9.2", False, False) == (
        "--xla_cpu_use_fusion_emitters=true --xla_disable_hlo_passes=tree_reduction_rewriter")
    assert cpu_flags({"XLA_FLAGS": ours}, "0.9.2", False, False) is None
    # Left alone: a process that may run on a GPU, another jaxlib (XLA aborts on a flag it does not
    # know), an opt-out, a backend already created (XLA has read its flags), no jaxlib.
    assert cpu_flags({}, "0.9.2", True, False) is None
    assert cpu_flags({"JAX_PLATFORMS": "cuda"}, "0.9.2", False, False) is None
    assert cpu_flags({}, "0.10.0", False, False) is None
    assert cpu_flags({"DEEPKICK_XLA_DEFAULTS": "1"}, "0.9.2", False, False) is None
    assert cpu_flags({"DEEPKICK_XLA_DEFAULTS": "0"}, "0.9.2", False, False) == ours
    assert cpu_flags({}, "0.9.2", False, True) is None
    assert cpu_flags({}, None, False, False) is None


def test_importing_jax_env_sets_the_cpu_flags_before_anything_compiles(tmp_path):
    """In fresh processes: importing jax_env puts the CPU flags into XLA_FLAGS, and XLA compiles under
    them (a long sum: XLA's tree-reduction rewrite splits it into a reduce-window, which the flags turn
    off); with DEEPKICK_XLA_DEFAULTS=1 XLA keeps its defaults."""
    import json
    import subprocess
    import sys

    script = """
import json, os
import jax_env
import jax, jax.numpy as jnp
hlo = jax.jit(lambda x: jnp.sum(x * 2.0)).lower(jnp.zeros((100000,), jnp.float32)).compile().as_text()
print(json.dumps({"flags": os.environ.get("XLA_FLAGS"), "reduce_window": "reduce-window" in hlo}))
"""
    root = os.path.join(os.path.dirname(__file__), "..", "..")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("XLA_", "DEEPKICK_XLA"))}
    env["JAX_PLATFORMS"] = "cpu"
    seen = {}
    for name, extra in (("ours", {}), ("defaults", {"DEEPKICK_XLA_DEFAULTS": "1"})):
        p = subprocess.run([sys.executable, "-c", script], cwd=root, env={**env, **extra}, capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 0, p.stderr[-3000:]
        seen[name] = json.loads(p.stdout.strip().splitlines()[-1])
    assert "--xla_disable_hlo_passes=tree_reduction_rewriter" in seen["ours"]["flags"]
    assert "--xla_cpu_use_fusion_emitters=false" in seen["ours"]["flags"]
    assert seen["ours"]["reduce_window"] is False
    assert seen["defaults"]["flags"] is None and seen["defaults"]["reduce_window"] is True
