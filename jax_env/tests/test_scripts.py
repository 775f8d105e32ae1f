"""The test runner (scripts/test_units.py) itself: a unit that cannot start, or that never reports,
fails the suite; a missing interpreter is refused before anything runs. Standard library and
subprocesses only: fast."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

from _common import REPO

spec = importlib.util.spec_from_file_location("test_units", REPO / "scripts" / "test_units.py")
runner = importlib.util.module_from_spec(spec)
spec.loader.exec_module(runner)


def test_a_unit_that_cannot_start_fails(tmp_path):
    unit = {"name": "test_x.py", "cmd": ["/nonexistent/python", "-m", "pytest"], "cwd": str(tmp_path)}
    ok, _ = runner.run_unit(unit, 0, str(tmp_path), timeout=60)
    assert not ok
    passing = {"name": "true", "cmd": [sys.executable, "-c", "pass"], "cwd": str(tmp_path)}
    assert runner.run_unit(passing, 0, str(tmp_path), timeout=60)[0]


def test_every_unit_must_report_and_pass():
    units = [{"name": n} for n in ("a", "b", "c")]
    assert runner.failures(units, [("a", True, 1.0), ("b", True, 2.0), ("c", True, 3.0)]) == []
    assert runner.failures(units, [("a", True, 1.0), ("b", False, 2.0)]) == ["b", "c"]
    assert runner.failures(units, []) == ["a", "b", "c"]


def test_a_missing_interpreter_is_refused_before_any_unit_runs(tmp_path):
    r = subprocess.run([sys.executable, str(REPO / "scripts" / "test_units.py"), "--python", "/nonexistent/python",
                        "--cache", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert "--python /nonexistent/python: no such interpreter" in r.stderr


def _gpu_study(args, tmp_path, env=None):
    import os

    return subprocess.run([str(REPO / "scripts" / "gpu-study"), *args], capture_output=True, text=True, timeout=60,
                          cwd=tmp_path, env={**os.environ, **(env or {})})


def test_gpu_study_says_how_to_call_it():
    r = subprocess.run([str(REPO / "scripts" / "gpu-study")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.startswith("usage: scripts/gpu-study SPEC OUT_DIR")


def test_gpu_study_keeps_studies_of_the_same_name_apart_and_stops_when_it_cannot_pack(tmp_path):
    # A stand-in for the orchestrator that records where the study would run (no training here: the
    # script's own logic is under test).
    fake = tmp_path / "fake-orchestrator"
    fake.write_text('#!/bin/sh\nwhile [ $# -gt 0 ]; do [ "$1" = --out ] && echo "$2" >> "$LOG"; shift; done\n')
    fake.chmod(0o755)
    log = tmp_path / "outs.txt"
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "study.toml").write_text("preset = 'quick'\n")
    env = {"ORCHESTRATOR": str(fake), "LOG": str(log)}
    for folder in ("a", "b"):
        r = _gpu_study([f"{folder}/study.toml", str(tmp_path / f"out-{folder}"), "5"], tmp_path, env)
        # The stand-in trained nothing: nothing to pack is an error, not an empty archive.
        assert r.returncode != 0 and "left nothing to pack" in r.stderr, r.stderr
        assert not (tmp_path / f"out-{folder}" / "study.tar.gz").exists()
    outs = log.read_text().split()
    assert len(outs) == 2 and outs[0] != outs[1], outs


def test_warp_parts_says_how_to_call_it_and_refuses_an_install_without_its_parts(tmp_path):
    script = str(REPO / "scripts" / "warp-parts")
    r = subprocess.run([script], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.startswith("usage: scripts/warp-parts prepare | stash | install")
    env = {"PATH": "/usr/bin:/bin", "PARTS": str(tmp_path / "parts")}
    r = subprocess.run([script, "install", str(tmp_path / "site")], capture_output=True, text=True,
                       timeout=60, env=env)
    assert r.returncode == 1 and "rest.tar.gz is missing (stash .warp0 first)" in r.stderr
    assert not (tmp_path / "site").exists()
