"""What one training run's parts share while brax runs (jax_env.training.train), and how a run that does
not finish ends: a stop request or a divergence."""

from __future__ import annotations

import dataclasses
from typing import Any

from jax_env.support.errors import UserError
from jax_env.training.brax_patches import PendingMetrics


class TrainingDiverged(UserError, RuntimeError):
    """Training produced non-finite values. `step` is where it was seen, `checkpoint` the last good one."""

    def __init__(self, message: str, step: int, checkpoint: str | None):
        super().__init__(message)
        self.step = step
        self.checkpoint = checkpoint


class StopRequested(Exception):
    """Raised from a brax callback to leave ppo.train after a stop request (checkpoint already written)."""


@dataclasses.dataclass
class RunState:
    """What train()'s brax callbacks share while brax runs (they are called from inside ppo.train)."""

    best: tuple | None = None  # (score, step) of the best evaluated policy, saved in checkpoints/best
    stash: Any = None  # host copy of the parameters of the newest epoch (brax donates its buffers)
    stash_step: int | None = None  # the step of `stash`
    last_ckpt: str | None = None  # the newest checkpoint written (or resumed from)
    epoch_index: int = 0  # epochs finished in this process
    stop: bool = False  # a stop was requested: leave brax at the next epoch boundary
    diverged: "TrainingDiverged | None" = None  # raised between epochs (callbacks inside jit cannot)
    last_eval: dict = dataclasses.field(default_factory=dict)  # the newest evaluation's metrics
    first_epoch_at: float | None = None  # wall time when the first epoch ended (compile-time estimate)
    epoch_sps: list = dataclasses.field(default_factory=list)  # steps/s of each epoch
    eval_times: list = dataclasses.field(default_factory=list)  # seconds of each evaluation
    pending_first_eval: PendingMetrics | None = None  # the first evaluation, still in its thread
    initial: tuple | None = None  # (params, step) of the first evaluation (export = "best" may pick it)
