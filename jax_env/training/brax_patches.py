"""What jax_env.training.train changes in brax's PPO while it runs, to compile each program once: an Evaluator
that runs the final evaluation's program, its first evaluation in a background thread
(RolloutEvaluator, PendingMetrics, Background), and the initial training state replicated onto a mesh
named like brax's pmap axis. BraxPatches applies both and undoes them on exit."""

from __future__ import annotations

import time
from typing import Any, Callable

from jax_env.support import compat

compat.install()

import jax  # noqa: E402
import numpy as np  # noqa: E402
from brax.training import acting  # noqa: E402
from brax.training.agents.ppo import train as ppo_train  # noqa: E402


class PendingMetrics(dict):
    """What RolloutEvaluator returns for an evaluation that still runs in the background: an empty
    dict to brax (which only logs it and hands it to progress_fn), `result()` to the trainer."""

    def __init__(self, thread: "Background"):
        super().__init__()
        self._thread = thread

    def result(self) -> dict:
        return self._thread.result()


class Background:
    """fn() in a daemon thread (one that does not keep the process alive, e.g. after Ctrl-C); result()
    joins it and returns its value or raises its exception."""

    def __init__(self, fn: Callable[[], Any], name: str):
        import threading

        self._value, self._error = None, None

        def run():
            try:
                self._value = fn()
            except BaseException as e:  # noqa: BLE001  (re-raised in the caller's thread)
                self._error = e

        self._thread = threading.Thread(target=run, name=name, daemon=True)
        self._thread.start()

    def result(self):
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value


class SkippedEvaluation(dict):
    """What brax gets from an evaluation call at a brax epoch that does not end an evaluation epoch
    (jax_env.training.train runs each evaluation epoch as several brax epochs, so that a stop is answered
    quickly): the training metrics alone, nothing evaluated."""


class RolloutEvaluator(acting.Evaluator):
    """Stands in for brax's Evaluator: the periodic evaluations run the final evaluation's program
    (jax_env.evaluation.evaluate._side_by_side, evaluate_with_demonstration's rollout, with the policy in every
    episode) and report what brax's Evaluator reports, under its names.

    One program: brax's Evaluator compiles an evaluation of its own (a whole env step, ~25 s of XLA on
    a 2-core CPU, and its tracing in the main thread before the training epoch's), and the final
    evaluation another. Here the evaluations run the exported policy's computation (export.LoadedPolicy,
    weights as arguments) from kick time 0 for `num_eval_envs` episodes, and the final evaluation of the
    same episode count then only runs (BENCHMARKS.md, "One evaluation program, and the env step
    traced once").

    The metrics: every env metric and the reward summed over an episode's steps, then the mean and std
    over the episodes (eval/episode_<name>, eval/episode_<name>_std; a name ending in "per_step"
    divided by the episode's length first), eval/avg_episode_length and std_episode_length,
    eval/epoch_eval_time, eval/sps and the cumulative eval/walltime, as brax's EvalWrapper and
    Evaluator compute them. Only the deterministic policy is evaluated (jax_env.training.train asks brax for
    deterministic_eval), and the evaluation starts carry no randomness (or, with perturb.evaluation,
    the perturbed episodes of seed 0: the same draws at every evaluation), so brax's key is not used.

    Placement: the parameters are copied to the host first, so the first evaluation (brax hands it
    uncommitted arrays) and later ones (committed epoch outputs) call the program with the same
    arguments' placement: one compile.

    Background first evaluation (`background_first=True`): brax evaluates the initial parameters before
    its first training epoch. The first call traces and lowers the program, returns a PendingMetrics, and
    compiles and runs it in a thread while brax compiles the epoch (XLA compiles without holding the
    GIL); the next call waits for it first.
    """

    background_first = False
    # Whether brax's i-th evaluation call (0 = before training) evaluates; the others return a
    # SkippedEvaluation at once. Set by BraxPatches.
    evaluate_at: Callable[[int], bool] = staticmethod(lambda i: True)

    def __init__(self, eval_env, eval_policy_fn, num_eval_envs: int, episode_length: int,
                 action_repeat: int, key):
        del key
        if not getattr(eval_policy_fn, "keywords", {}).get("deterministic", True):
            raise ValueError("RolloutEvaluator evaluates the deterministic policy only (deterministic_eval=True)")
        self._env = eval_env.unwrapped
        steps = int(episode_length) // int(action_repeat)
        if steps != int(self._env.episode_length):
            raise ValueError(f"brax evaluates {steps} steps, the env's episodes last {self._env.episode_length}")
        self._episodes = int(num_eval_envs)
        self._steps_per_unroll = int(episode_length) * self._episodes
        self._eval_walltime = 0.0
        self._pending: PendingMetrics | None = None
        self._calls = 0

    def _program(self, policy_params):
        """(jitted rollout, its arguments) for these brax parameters."""
        from jax_env.evaluation import evaluate
        from jax_env.policy import export

        host = jax.tree_util.tree_map(np.asarray, policy_params)
        loaded = export.loaded_from_params(host, self._env.config)
        fn, params = evaluate._side_by_side(self._env, loaded, self._episodes,
                                            self._env.config.perturb.evaluation)
        return fn, evaluate._side_by_side_args(params, self._episodes, 0, False)

    def _metrics(self, fn, args, training_metrics, aggregate_episodes: bool) -> dict:
        t = time.time()
        c, _, _ = fn(*args)
        c = jax.tree_util.tree_map(np.asarray, c)
        epoch_eval_time = time.time() - t
        sums = dict(c["sums"], reward=c["ret"])
        metrics = {}
        for agg, suffix in ((np.mean, ""), (np.std, "_std")):
            for name in sorted(sums):  # brax's order: its episode metrics are a pytree (sorted keys)
                value = sums[name]
                if aggregate_episodes and name.endswith("per_step"):
                    value = value / np.maximum(c["length"], 1.0)
                metrics[f"eval/episode_{name}{suffix}"] = agg(value) if aggregate_episodes else value
        metrics["eval/avg_episode_length"] = np.mean(c["length"])
        metrics["eval/std_episode_length"] = np.std(c["length"])
        metrics["eval/epoch_eval_time"] = epoch_eval_time
        metrics["eval/sps"] = self._steps_per_unroll / epoch_eval_time
        self._eval_walltime += epoch_eval_time
        return {"eval/walltime": self._eval_walltime, **training_metrics, **metrics}

    def run_evaluation(self, policy_params, training_metrics, aggregate_episodes: bool = True):
        index, self._calls = self._calls, self._calls + 1
        if not type(self).evaluate_at(index):
            return SkippedEvaluation(training_metrics)
        self.wait()
        fn, args = self._program(policy_params)
        if self.background_first and index == 0:
            # Trace and lower here, compile and run in the thread. Traced in the thread, interleaved
            # with the main thread's tracing (it holds the GIL anyway), the program was lowered to a
            # module that differed between a first and a later process: a persistent-cache miss.
            lowered = fn.lower(*args)

            def compile_and_run():
                lowered.compile()  # the jitted function keeps the executable
                return self._metrics(fn, args, training_metrics, aggregate_episodes)

            self._pending = PendingMetrics(Background(compile_and_run, "first-evaluation"))
            return self._pending
        return self._metrics(fn, args, training_metrics, aggregate_episodes)

    def wait(self) -> None:
        """Finish a background evaluation (its result stays with its PendingMetrics)."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            pending.result()


class BraxPatches:
    """While active, brax's PPO builds a RolloutEvaluator (ppo.train creates it internally) that
    evaluates at the calls `evaluate_at` names, and replicates its training state onto a mesh named
    like its pmap axis.

    The second: brax places the initial training state with `jax.device_put_replicated`, whose mesh axis
    is not the pmap's; the shard_map-based pmap (jax >= 0.9) then compiles the training epoch a second
    time for the first epoch's outputs (the same program, lowered again and loaded from the persistent
    cache). Both patches are undone on exit.
    """

    def __init__(self, background_first_eval: bool = False, evaluate_at: Callable[[int], bool] | None = None):
        self._background = bool(background_first_eval)
        self._evaluate_at = evaluate_at or (lambda i: True)

    def __enter__(self):
        import functools

        self._saved = (ppo_train.acting.Evaluator, getattr(jax, "device_put_replicated", None),
                       RolloutEvaluator.background_first, RolloutEvaluator.__dict__["evaluate_at"])
        ppo_train.acting.Evaluator = RolloutEvaluator
        RolloutEvaluator.background_first = self._background
        RolloutEvaluator.evaluate_at = staticmethod(self._evaluate_at)
        jax.device_put_replicated = functools.partial(compat.device_put_replicated,
                                                      axis_name=ppo_train._PMAP_AXIS_NAME)
        return self

    def __exit__(self, *exc):
        ppo_train.acting.Evaluator, dpr, RolloutEvaluator.background_first, RolloutEvaluator.evaluate_at = self._saved
        if dpr is None:
            try:
                del jax.device_put_replicated
            except AttributeError:
                pass
        else:
            jax.device_put_replicated = dpr
        return False
