#!/usr/bin/env python3
"""Run the whole test suite as independent units on a few workers (scripts/test calls this).

The suite is mostly XLA compiles, and XLA compiles on one core: two units side by side keep both cores
of the CI machine busy. A unit is one Rust test executable (as `cargo test --workspace` would run it,
from its package folder), the doc tests, or one Python test file (its own interpreter: jaxlib 0.9.2 on
CPU was seen to segfault in its compile-cache (de)serialisation after many compilations in one
process). The longest units start first. All units share one JAX compile cache, so a program compiled
by one unit is loaded by the others; JAX reads and writes its entries under a file lock (the size limit
that jax_env.support.compile_cache and the tests' conftest set turns the lock on; the runner sets it too).

Standard library only (it runs before anything else is known to work).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Seconds each unit took on the 2-core CPU machine (clean clone of 7213b3b, 2026-12-18; eval_render_cli and
# test_render.py from their reruns after 793a839, which fixed them; two units at a
# time, one shared compile cache), for the order only: the longest first, so that no long unit starts
# last (study_cli after train_e2e, whose programs it loads). Units not listed count as short.
EXPECTED_S = {
    "test_train.py": 373, "test_env.py": 320, "train_e2e": 317, "test_evaluate.py": 221, "obs_parity": 182,
    "multi_device": 150, "test_actions.py": 149, "bench_cli": 147, "eval_render_cli": 145, "play_cli": 114,
    "study_cli": 90, "tune_cli": 65, "test_observations.py": 60, "ik_parity": 55, "test_render.py": 48,
    "shipped_policy": 18, "test_bridge.py": 7, "test_replay.py": 4, "test_config.py": 4,
}

print_lock = threading.Lock()


def say(line: str) -> None:
    with print_lock:
        sys.stdout.write(line)
        sys.stdout.flush()


# The orchestrator with `play` (MuJoCo C, linked after `orchestrator setup`), as scripts/test builds it.
FEATURES = ["--features", "orchestrator/play"]


def rust_units() -> list[dict]:
    """Every test executable of the workspace (unit tests of libs and bins, tests/), built already."""
    out = subprocess.run(["cargo", "test", "--workspace", *FEATURES, "--no-run", "--message-format=json"], cwd=ROOT,
                         stdout=subprocess.PIPE, check=True, text=True).stdout
    units = []
    for line in out.splitlines():
        try:
            m = json.loads(line)
        except ValueError:
            continue
        if m.get("reason") == "compiler-artifact" and m.get("profile", {}).get("test") and m.get("executable"):
            units.append({"name": m["target"]["name"], "cmd": [m["executable"]],
                          "cwd": os.path.dirname(m["manifest_path"])})
    if not units:
        raise SystemExit("cargo listed no test executables")
    units.append({"name": "doc tests", "cmd": ["cargo", "test", "--workspace", *FEATURES, "--doc", "-q"], "cwd": str(ROOT)})
    return units


def python_units(python: str) -> list[dict]:
    files = sorted((ROOT / "jax_env" / "tests").glob("test_*.py"))
    return [{"name": f.name, "cmd": [python, "-m", "pytest", "-q", "--durations=5", str(f)], "cwd": str(ROOT)}
            for f in files]


def run_unit(unit: dict, worker: int, cache: str, timeout: float) -> tuple[bool, float]:
    env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=cache)
    # = jax_env.support.compile_cache.MAX_BYTES: the limit turns jax's lock on (importing jax_env here would
    # import jax, and this runner uses the standard library only).
    env.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(16 * 2**30))
    tag = f"[{unit['name']}] "
    t0 = time.monotonic()
    say(f"{tag}start (worker {worker})\n")
    # Its own process group, so that a unit past its time limit goes with everything it started.
    try:
        p = subprocess.Popen(unit["cmd"], cwd=unit["cwd"], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, errors="replace", start_new_session=True)
    except OSError as e:
        # A unit that cannot start failed (a missing interpreter must not pass as "no tests").
        say(f"{tag}FAILED: cannot start {unit['cmd'][0]}: {e.strerror or e}\n")
        return False, time.monotonic() - t0
    timed_out = threading.Event()

    def kill() -> None:
        timed_out.set()
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    timer = threading.Timer(timeout, kill)
    timer.start()
    for line in p.stdout:
        say(tag + line if line.endswith("\n") else tag + line + "\n")
    ok = p.wait() == 0 and not timed_out.is_set()
    timer.cancel()
    dt = time.monotonic() - t0
    why = f" (killed after the {timeout:.0f} s limit)" if timed_out.is_set() else ""
    say(f"{tag}{'ok' if ok else 'FAILED'} in {dt:.0f} s{why}\n")
    return ok, dt


def failures(units: list[dict], results: list[tuple[str, bool, float]]) -> list[str]:
    """The units that failed or never reported: every unit must run and pass."""
    done = {name for name, _, _ in results}
    return [n for n, ok, _ in results if not ok] + [u["name"] for u in units if u["name"] not in done]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2, help="units run at a time (default 2: one per core "
                    "of the CI machine; each XLA-heavy unit needs up to about 4 GB of memory)")
    ap.add_argument("--python", required=True, help="the project venv's python, for the Python tests")
    ap.add_argument("--cache", required=True, help="the JAX compile cache folder all units share")
    ap.add_argument("--timeout", type=float, default=3600, help="seconds after which a unit is killed "
                    "and counts as failed (default 3600: a guard against hangs; the longest unit, "
                    "test_train.py, needs 30-47 min on a 2-core machine)")
    ap.add_argument("--only", nargs="+", metavar="UNIT", help="run only these units (e.g. train_e2e "
                    "test_env.py; `doc tests`); default: all")
    args = ap.parse_args()
    if not (os.path.isfile(args.python) and os.access(args.python, os.X_OK)):
        raise SystemExit(f"--python {args.python}: no such interpreter (scripts/test creates .venv first)")
    units = rust_units() + python_units(args.python)
    if args.only:
        unknown = set(args.only) - {u["name"] for u in units}
        if unknown:
            raise SystemExit(f"--only: no unit named {', '.join(sorted(unknown))}; units: "
                             + ", ".join(u["name"] for u in units))
        units = [u for u in units if u["name"] in args.only]
    units.sort(key=lambda u: -EXPECTED_S.get(u["name"], 10))
    queue, results, lock = list(units), [], threading.Lock()

    def worker(i: int) -> None:
        while True:
            with lock:
                if not queue:
                    return
                unit = queue.pop(0)
            try:
                ok, dt = run_unit(unit, i, args.cache, args.timeout)
            except Exception as e:  # the runner's own failure counts against the unit, never silently
                say(f"[{unit['name']}] FAILED: the runner broke: {e!r}\n")
                ok, dt = False, 0.0
            with lock:
                results.append((unit["name"], ok, dt))

    t0 = time.monotonic()
    threads = [threading.Thread(target=worker, args=(i,)) for i in range(max(1, args.jobs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    failed = failures(units, results)
    say("\nunits, longest first:\n")
    for name, ok, dt in sorted(results, key=lambda r: -r[2]):
        say(f"  {dt:7.0f} s  {'ok    ' if ok else 'FAILED'}  {name}\n")
    say(f"{len(results)} units in {time.monotonic() - t0:.0f} s on {args.jobs} workers: "
        f"{'all passed' if not failed else 'FAILED: ' + ', '.join(failed)}\n")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
