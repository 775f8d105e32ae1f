"""What a run's own files say of its learning, for the evaluation's report: the first evaluation whose
reward reached the thesis's threshold, the first that kicked ("steps to a kick"), and the
demonstration's distance the run recorded."""

from __future__ import annotations

import csv
import json
import math
import os

from jax_env.support.errors import InputError

# Thesis: the first training step at which the episode reward reached this "corresponds to a solid kick".
REWARD_THRESHOLD = 35.0


def first_step_reaching(metrics_csv: str | os.PathLike, threshold: float = REWARD_THRESHOLD,
                        column: str = "eval/episode_reward") -> dict:
    """The first training step whose evaluation reward reached `threshold`, from a run's metrics.csv
    (rows of kind "eval"). {"threshold", "step" (None if never), "source", "note"}."""
    path = os.fspath(metrics_csv)
    res = {"threshold": float(threshold), "step": None, "source": path, "note": None}
    if not os.path.isfile(path):
        res["note"] = f"no {os.path.basename(path)}"
        return res
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and column not in rows[0]:
        raise InputError(f"{path}: no column {column!r}")
    found = []
    for r in rows:
        if r.get("kind", "eval") != "eval":
            continue
        try:
            step, value = int(float(r["step"])), float(r[column])
        except (TypeError, ValueError):
            continue  # an eval row without a reward (empty cell)
        if math.isfinite(value) and value >= threshold:
            found.append(step)
    if found:
        res["step"] = min(found)
    else:
        res["note"] = "not reached"
    return res


KICK_FRACTION = 0.8


def first_kick(metrics_csv: str | os.PathLike, demo_ball: float | None, fraction: float = KICK_FRACTION) -> dict:
    """"Steps to a kick": the first evaluation in a run's metrics.csv whose final ball distance is at
    least `fraction` x the demonstration's (`demo_ball`) with no fall. {"fraction", "demo_ball", "step"
    (None if never), "ball", "note"}."""
    path = os.fspath(metrics_csv)
    res = {"fraction": float(fraction), "demo_ball": demo_ball, "step": None, "ball": None, "note": None}
    if demo_ball is None:
        res["note"] = "no demonstration distance (the run's eval.json)"
        return res
    if not os.path.isfile(path):
        res["note"] = f"no {os.path.basename(path)}"
        return res
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("kind", "eval") == "eval"]
    if rows and "eval/episode_final_ball_distance" not in rows[0]:
        res["note"] = "metrics.csv has no ball distance (a run of an older version)"
        return res
    for r in sorted(rows, key=lambda r: float(r["step"])):
        try:
            ball, fell = float(r["eval/episode_final_ball_distance"]), float(r["eval/episode_fell"])
        except (KeyError, TypeError, ValueError):
            continue
        if fell == 0.0 and ball >= fraction * demo_ball:
            res["step"], res["ball"] = int(float(r["step"])), ball
            return res
    res["note"] = "not reached"
    return res


def run_demo_ball(run_dir: str) -> float | None:
    """The demonstration's ball distance in a run's eval.json (None when there is none)."""
    try:
        with open(os.path.join(run_dir, "eval.json")) as f:
            return float(json.load(f)["demonstration"]["ball_distance"]["mean"])
    except (OSError, KeyError, TypeError, ValueError):
        return None
