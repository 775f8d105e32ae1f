"""A training run's metrics: metrics.csv (rewritten whole and atomically as rows and columns come) and
TensorBoard scalars (tensorboardX, else torch's writer, else none), plus the checks that turn
non-finite values into a divergence."""

from __future__ import annotations

import csv
import math
import os
import io
from typing import Any, Mapping

import numpy as np

from jax_env.support import compat

compat.install()

import jax  # noqa: E402

from jax_env.support import files  # noqa: E402


class MetricsLog:
    """metrics.csv (rewritten whole, atomically, as columns appear) and TensorBoard scalars."""

    def __init__(self, run_dir: str, keep_until_step: int | None):
        self.path = os.path.join(run_dir, "metrics.csv")
        self.rows: list[dict] = []
        if keep_until_step is not None and os.path.isfile(self.path):
            with open(self.path, newline="") as f:
                self.rows = [r for r in csv.DictReader(f) if num(r.get("step")) <= keep_until_step]
        self.tb_dir = os.path.join(run_dir, "tb")
        self.tb = None
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            try:
                from torch.utils.tensorboard import SummaryWriter  # type: ignore
            except ImportError:
                SummaryWriter = None
        if SummaryWriter is not None:
            self.tb = SummaryWriter(logdir=self.tb_dir) if "tensorboardX" in SummaryWriter.__module__ else SummaryWriter(self.tb_dir)
        else:
            self.tb_dir = None

    def add(self, row: dict):
        self.rows.append(row)
        cols: list[str] = []
        for r in self.rows:
            for k in r:
                if k not in cols:
                    cols.append(k)
        text = io.StringIO(newline="")
        w = csv.DictWriter(text, fieldnames=cols, restval="")
        w.writeheader()
        w.writerows(self.rows)
        files.write_atomic(self.path, text.getvalue())
        if self.tb is not None:
            step = int(row["step"])
            for k, v in row.items():
                if k not in ("step", "kind") and isinstance(v, float) and math.isfinite(v):
                    self.tb.add_scalar(k, v, step)
            self.tb.flush()

    def close(self):
        if self.tb is not None:
            self.tb.close()


def num(v) -> float:
    """v as a float; NaN for what is not a number (CSV cells)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def scalars(metrics: Mapping[str, Any]) -> dict[str, float]:
    """The numeric scalars of a brax metrics dict, as floats."""
    out = {}
    for k, v in metrics.items():
        try:
            a = np.asarray(v)
        except Exception:
            continue
        if a.shape == () and np.issubdtype(a.dtype, np.number):
            out[k] = float(a)
    return out


def params_finite(params) -> bool:
    """Every floating leaf of a params tree is finite."""
    return all(
        bool(np.all(np.isfinite(np.asarray(x))))
        for x in jax.tree_util.tree_leaves(params)
        if np.issubdtype(np.asarray(x).dtype, np.floating)
    )


def bad_metrics(m: Mapping[str, float]) -> list[str]:
    """The metric names that are not finite, or that count NaN physics."""
    bad = [k for k, v in m.items() if not math.isfinite(v)]
    bad += [k for k, v in m.items() if k.split("/")[-1] in ("episode_nan", "nan") and v > 0]
    return bad
