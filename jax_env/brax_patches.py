"""What jax_env.train changes in brax's PPO while it runs, to compile each program once: an Evaluator
whose inputs are committed to the device and whose first evaluation runs in a background thread
(CommittedEvaluator, PendingMetrics, Background), and the initial training state replicated onto a mesh
named like brax's pmap axis. BraxPatches applies both and undoes them on exit."""

from __future__ import annotations

from typing import Any, Callable

from jax_env import compat

compat.install()

import jax  # noqa: E402
from brax.training import acting  # noqa: E402
from brax.training.agents.ppo import train as ppo_train  # noqa: E402

from jax_env.xla_options import jit_env_program  # noqa: E402

class PendingMetrics(dict):
    """What CommittedEvaluator returns for an evaluation that still runs in the background: an empty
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


class CommittedEvaluator(acting.Evaluator):
    """brax's Evaluator with its inputs placed on the first local device every time, and (with
    `background_first=True`) its first evaluation run in a background thread.

    Placement: brax hands the first evaluation uncommitted arrays (the initial parameters, the eval state
    from a plain jit) and later ones committed arrays (epoch outputs), and jax compiles the evaluation
    program once for each placement: measured on CPU, a second full compile of 65 s (every evaluation
    runs the whole env step). Committing the inputs makes every call hit the first compile.

    Background first evaluation: brax evaluates the initial parameters before its first training epoch,
    so the evaluation program (a whole env step) and the training epoch would compile one after the other
    (GPU compile times: BENCHMARKS.md, "Figures of the env and the trainer"). The first call traces and
    lowers the evaluation, returns a PendingMetrics, and compiles and runs it in a thread while brax compiles the epoch (XLA compiles
    without holding the GIL); the next call waits for it first (they share the key and the donated
    eval state).
    """

    background_first = False

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # The evaluation only steps the env: compiled with the env programs' options (jax_env.xla_options),
        # as brax jits it otherwise.
        self._generate_eval_unroll = jit_env_program(self._generate_eval_unroll.__wrapped__,
                                                     donate_argnums=(0,), keep_unused=True)
        self._device = jax.local_devices()[0]
        self._eval_state_to_donate = jax.device_put(self._eval_state_to_donate, self._device)
        self._pending: PendingMetrics | None = None
        self._calls = 0

    def run_evaluation(self, policy_params, training_metrics, aggregate_episodes: bool = True):
        self.wait()
        params = jax.device_put(policy_params, self._device)
        self._calls += 1
        if self.background_first and self._calls == 1:
            # Trace and lower here, compile and run in the thread. Traced in the thread, interleaved
            # with the main thread's tracing (it holds the GIL anyway), the program was lowered to a
            # module that differed between a first and a later process: a persistent-cache miss.
            lowered = self._generate_eval_unroll.lower(self._eval_state_to_donate, params, self._key)
            run = super().run_evaluation

            def compile_and_run():
                lowered.compile()  # the jitted function keeps the executable
                return run(params, training_metrics, aggregate_episodes)

            self._pending = PendingMetrics(Background(compile_and_run, "first-evaluation"))
            return self._pending
        return super().run_evaluation(params, training_metrics, aggregate_episodes)

    def wait(self) -> None:
        """Finish a background evaluation (its result stays with its PendingMetrics)."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            pending.result()


class BraxPatches:
    """While active, brax's PPO builds a CommittedEvaluator (ppo.train creates it internally) and
    replicates its training state onto a mesh named like its pmap axis.

    The second: brax places the initial training state with `jax.device_put_replicated`, whose mesh axis
    is not the pmap's; the shard_map-based pmap (jax >= 0.9) then compiles the training epoch a second
    time for the first epoch's outputs (the same program, lowered again and loaded from the persistent
    cache). Both patches are undone on exit.
    """

    def __init__(self, background_first_eval: bool = False):
        self._background = bool(background_first_eval)

    def __enter__(self):
        import functools

        self._saved = (ppo_train.acting.Evaluator, getattr(jax, "device_put_replicated", None),
                       CommittedEvaluator.background_first)
        ppo_train.acting.Evaluator = CommittedEvaluator
        CommittedEvaluator.background_first = self._background
        jax.device_put_replicated = functools.partial(compat.device_put_replicated,
                                                      axis_name=ppo_train._PMAP_AXIS_NAME)
        return self

    def __exit__(self, *exc):
        ppo_train.acting.Evaluator, dpr, CommittedEvaluator.background_first = self._saved
        if dpr is None:
            try:
                del jax.device_put_replicated
            except AttributeError:
                pass
        else:
            jax.device_put_replicated = dpr
        return False
