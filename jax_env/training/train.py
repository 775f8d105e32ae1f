"""Brax PPO training of the kick policy on the MJX KickEnv, with progress, metrics, checkpoints, stop/resume.
The parts it drives live beside it: the training wrappers (jax_env.training.wrappers), the changes to brax while it
runs (jax_env.training.brax_patches), checkpoints (jax_env.policy.checkpoints) and the metrics log (jax_env.training.metrics_log).

    summary = train(reference, config, run_dir, progress=None, stop=None, resume=False)

The config's mapping onto brax's ppo.train and brax's batch semantics: jax_env.training.plan.

Auto-reset: `FreshResetWrapper` (jax_env.training.wrappers) resets a finished env with a new key, so RSI
start times are redrawn for every episode (brax's own wrapper would replay the first reset); the resets
gather from the env's precomputed reset table (KickEnv.precompute_resets, called here when missing).
Compile time: brax's PPO runs inside `BraxPatches` (jax_env.training.brax_patches): the periodic
evaluations run the final evaluation's rollout program (the first one in a background thread while the
training epoch compiles), and the initial training state is replicated onto brax's pmap mesh (one
compile of the training epoch).

Run directory: metrics.csv (one row per evaluation, "eval", and per training-log point, "train"), tb/
(TensorBoard), checkpoints/<step>/ (normaliser, policy and value trees; the newest 3 kept) and, at the
end of a complete run, policy.safetensors (docs/contracts.md, "Run directories" and "Policy file").

Stop and resume
---------------
`stop()` is polled between brax epochs. brax can only be left there, and an evaluation epoch
(num_timesteps / (num_evals - 1) steps) runs as up to STOP_CHUNKS brax epochs of whole training steps
(plan()["chunk_steps"]; the evaluator evaluates only at the last of them), so after a stop request the
current brax epoch finishes, a checkpoint of its parameters is written and train returns
{"interrupted": True, ...}: the reaction time is 1/16 of an evaluation epoch where its training steps
divide so. With log_training_metrics=True it is also polled at training-log points inside an epoch. A
KeyboardInterrupt is handled the same way.
Resume (resume=True) restarts from the newest valid checkpoint under run_dir/checkpoints: normaliser,
policy and value parameters through brax's `restore_params`, continuing to the same total number of steps
with the same epoch size. brax 0.14.2 offers no way to restore the optimiser state (its checkpoints and
restore paths hold only those three trees), so Adam's moments restart from zero on resume, and the rollout
envs are freshly reset; a resumed run therefore is not bit-identical to an uninterrupted one.

Divergence: non-finite parameters or metrics, or the env's `nan` metric (physics blew up), raise
TrainingDiverged naming the step; the checkpoints written before it are kept (none is written for the
step that diverged).
"""

from __future__ import annotations

import functools
import json
import os
import sys
import time
from typing import Any, Callable, Mapping

import numpy as np

from jax_env.support import compat, compile_cache

compat.install()

import jax  # noqa: E402
from brax.training.agents.ppo import train as ppo_train  # noqa: E402

from jax_env.policy import export, networks  # noqa: E402
from jax_env.training.brax_patches import BraxPatches, PendingMetrics, SkippedEvaluation  # noqa: E402
from jax_env.policy.checkpoints import (BEST_CHECKPOINT, SCORE_RULES, kick_score, load_checkpoint, newest_valid_checkpoint,  # noqa: E402
                                 params_template, save_checkpoint)
from jax_env.support.config import Config  # noqa: E402
from jax_env.support.errors import InputError  # noqa: E402
from jax_env.training.metrics_log import MetricsLog, bad_metrics, num, params_finite, scalars  # noqa: E402
from jax_env.env.reference import as_reference, reference_digest  # noqa: E402
from jax_env.training.plan import plan, ppo_settings, resolve_devices  # noqa: E402
from jax_env.training.run_state import RunState, StopRequested, TrainingDiverged  # noqa: E402
from jax_env.training.wrappers import EvalStartWrapper, wrap_for_training  # noqa: E402

# --------------------------------------------------------------------------------------------- helpers


def _call_progress(progress, info: dict):
    if progress is not None:
        progress(info)


# ----------------------------------------------------------------------------------------------- train


def train(
    reference,
    config: Config | Mapping[str, Any],
    run_dir: str,
    progress: Callable[[dict], Any] | None = None,
    stop: Callable[[], bool] | None = None,
    resume: bool = False,
    log_training_metrics: bool = False,
    devices: int | None = None,
    background_first_eval: bool = True,
    env=None,
    config_digest: str = "",
) -> dict:
    """Train a kick policy with Brax PPO; see the module docstring for the mapping and the run folder.

    log_training_metrics=True adds training-episode progress points inside each epoch (and polls stop()
    there) through a host callback; jax then refuses to store the training epoch in the persistent
    compilation cache, so every run pays its full compile. Off by default.
    devices: local accelerators to spread the envs over (default: all; brax's pmap, one process).
    Checkpoints hold one copy of the parameters, so a run can resume on another device count.
    background_first_eval: evaluate the initial parameters in a background thread while brax compiles
    the first training epoch (RolloutEvaluator); its metrics are reported with the first epoch's.
    env: a KickEnv of this reference and config to train in (default: a new one); one whose reset table is
    computed is used as it is, so a caller can evaluate afterwards in the same env (same compiled code).
    config_digest: the orchestrator's digest of `config` (run_dir/config.digest), recorded in the
    checkpoints and the policy file as it is.
    """
    run = _Training(reference, config, run_dir, progress, stop, devices, env, config_digest)
    run.restore(resume)
    interrupted, final_params = run.run_brax(log_training_metrics, background_first_eval)
    return run.finish(interrupted, final_params)


class _Training:
    """One call of train(): the setup, the resume, brax's two callbacks (policy_params_fn after each
    brax epoch, progress_fn with each evaluation), checkpoints, the choice of the exported policy, the
    stop and divergence rules, and the summary. The callbacks run inside ppo.train; what they share is
    `self.state`."""

    def __init__(self, reference, config, run_dir, progress, stop, devices, env, config_digest):
        from jax_env.env.kick import KickEnv

        self.t0 = time.time()
        self.config = config = Config.of(config)
        compile_cache.configure()
        self.settings = ppo_settings(config, devices)
        self.n_devices = resolve_devices(devices)
        self.layout = plan(config)
        if config.train.checkpoint_every < 1:
            raise InputError(f"train.checkpoint_every must be >= 1, got {config.train.checkpoint_every}")
        os.makedirs(run_dir, exist_ok=True)
        self.run_dir = run_dir
        self.ckpt_root = os.path.join(run_dir, "checkpoints")
        self.progress = progress
        self.stop = stop or (lambda: False)
        self.report({"phase": "setup", "step": 0, "elapsed": 0.0})
        self.reference = reference = as_reference(reference)
        if env is None:
            env = KickEnv(reference, config)
        if not env.has_reset_table:
            # Resets become gathers from precomputed states: no mjx.forward inside the training epoch.
            env.precompute_resets()
        self.env = env
        action_bias = np.asarray(env.walkready_bias(), np.float32)
        n_policy = int(env.policy_observation_size)
        self.factory = networks.network_factory(config.ppo, config.env.obs_clip, action_bias, n_policy)
        self.template = params_template(int(env.observation_size), int(env.action_size), config.ppo, action_bias,
                                        n_policy)
        self.action_meta = export.action_meta(env, reference, config)
        self.obs_layout = dict(env.observation_spec)
        self.ref_digest = reference_digest(reference)
        self.cfg_digest = str(config_digest)
        self.score_rule = SCORE_RULES[config.train.export_score]
        self.start_step, self.restore_params, self.resumed_from, self.skipped, self.wall_before = 0, None, None, [], 0.0
        self.state = RunState()

    # ----- setup
    def restore(self, resume: bool) -> None:
        """With `resume`: the newest valid checkpoint's parameters, step and wall time, and the best
        evaluated policy so far (train.export = "best"); then the metrics log, cut at that step."""
        if resume:
            found = newest_valid_checkpoint(self.ckpt_root, self.template, self.skipped)
            if found is not None:
                self.resumed_from, self.restore_params, cstate = found
                self.start_step = int(cstate["step"])
                # Elapsed time continues across resumes (metrics.csv's elapsed_s, the checkpoints' wall_time).
                self.wall_before = float(cstate.get("wall_time") or 0.0)
            for why in self.skipped:
                # A damaged newest checkpoint (e.g. the disk filled up mid-write) must not end the run.
                _warn(f"skipping checkpoint {why}")
            if self.skipped and self.resumed_from is not None:
                _warn(f"resuming from the older checkpoint {self.resumed_from}")
        self.log = MetricsLog(self.run_dir, keep_until_step=self.start_step if resume else None)
        best = self._restored_best() if resume and self.config.train.export == "best" else None
        self.state = RunState(best=best, last_ckpt=self.resumed_from)
        if self.resumed_from is not None:
            self.state.stash, self.state.stash_step = self.restore_params, self.start_step

    def _restored_best(self):
        """(score, step) of checkpoints/best when it was scored by this run's rule, else None."""
        best_dir = os.path.join(self.ckpt_root, BEST_CHECKPOINT)
        if not os.path.isfile(os.path.join(best_dir, "state.json")):
            return None
        try:
            _, bstate = load_checkpoint(best_dir, self.template)
        except Exception as e:  # noqa: BLE001  (a damaged best checkpoint: start the selection over)
            _warn(f"ignoring {best_dir}: {e}")
            return None
        if bstate.get("score_rule") != self.score_rule:  # scored by an older rule: the selection starts over
            _warn(f"{best_dir} was scored by another rule; choosing the best anew")
            return None
        return tuple(bstate["score"]), int(bstate["step"])

    # ----- small services of the callbacks
    def report(self, info: dict) -> None:
        _call_progress(self.progress, {"total": self.layout["total"], **info})

    def elapsed(self) -> float:
        return self.wall_before + time.time() - self.t0

    def ckpt_meta(self) -> dict:
        return {"total": self.layout["total"], "epoch_steps": self.layout["epoch_steps"],
                "config_digest": self.cfg_digest, "reference_digest": self.ref_digest,
                "seed": self.config.train.seed, "wall_time": self.elapsed(), "devices": self.n_devices}

    def write_ckpt(self, step: int) -> str:
        path = save_checkpoint(self.ckpt_root, step, self.state.stash, self.ckpt_meta())
        self.state.last_ckpt = path
        return path

    def stop_if_asked(self, abs_step: int) -> None:
        """After a brax epoch (not step 0): on a stop request, checkpoint `abs_step` unless the newest
        checkpoint is that step's, and leave brax."""
        run = self.state
        if run.stop or self.stop():
            run.stop = True
            if run.last_ckpt is None or not run.last_ckpt.endswith(os.sep + str(abs_step)):
                self.write_ckpt(abs_step)
            raise StopRequested()

    def diverged(self, step: int, what: str) -> "TrainingDiverged":
        msg = f"training diverged at step {step}: {what}; last good checkpoint: {self.state.last_ckpt or 'none'}"
        self.state.diverged = TrainingDiverged(msg, step, self.state.last_ckpt)
        return self.state.diverged

    # ----- brax's callbacks
    def policy_params_fn(self, step, make_policy, params) -> None:
        """After every brax epoch: check, keep a host copy, count epochs, stop when asked."""
        del make_policy
        run, abs_step = self.state, self.start_step + int(step)
        if run.diverged is not None:
            raise run.diverged
        if not params_finite(params):
            raise self.diverged(abs_step, "non-finite network or normaliser parameters")
        params = jax.tree_util.tree_map(np.asarray, params)  # host copy: brax donates its buffers
        run.stash, run.stash_step = params, abs_step
        if step == 0:
            run.initial = (params, abs_step)
        if step > 0:
            if abs_step % self.layout["epoch_steps"] == 0:
                run.epoch_index += 1
            if run.first_epoch_at is None:
                run.first_epoch_at = time.time()
        if step > 0 and (run.stop or self.stop()):
            run.stop = True
            self.write_ckpt(abs_step)
            raise StopRequested()

    def progress_fn(self, step, metrics) -> None:
        """brax's progress callback: a training-log point, a brax epoch inside an evaluation epoch, or
        an evaluation (the first one possibly still running in its thread)."""
        run, abs_step = self.state, self.start_step + int(step)
        m = scalars(metrics)
        if any(k.startswith("episode/") for k in m):
            return self._on_training_log(abs_step, m)
        if isinstance(metrics, PendingMetrics):
            run.pending_first_eval = metrics  # still running (RolloutEvaluator): reported later
            return
        if run.pending_first_eval is not None:
            pending, run.pending_first_eval = run.pending_first_eval, None
            self.progress_fn(0, pending.result())
        if isinstance(metrics, SkippedEvaluation):
            return self._on_brax_epoch(step, abs_step, m)
        if self.resumed_from is not None and step == 0 and any(
                r.get("kind") == "eval" and num(r.get("step")) == self.start_step for r in self.log.rows):
            return  # the initial evaluation of a resumed run repeats the checkpoint's last one
        self._on_evaluation(step, abs_step, m)

    def _on_training_log(self, abs_step: int, m: dict) -> None:
        """A training-log point, called from inside the jitted epoch (jax.debug.callback): never raises."""
        run = self.state
        try:
            bad = bad_metrics(m)
            if bad and run.diverged is None:
                self.diverged(abs_step, "non-finite or NaN-physics training metrics " + ", ".join(bad))
            self.log.add({"step": abs_step, "kind": "train", "elapsed_s": self.elapsed(), **m})
            self.report({
                "phase": "train", "step": abs_step, "steps_per_sec": m.get("episode/sps"),
                "episode_reward": run.last_eval.get("eval/episode_reward"),
                "train_episode_reward": m.get("episode/sum_reward"), "elapsed": self.elapsed(),
                "metrics": {k[len("episode/"):]: v for k, v in m.items()},
            })
            if not run.stop and self.stop():
                run.stop = True
        except Exception as e:  # noqa: BLE001  (surface it between epochs instead)
            if run.diverged is None:
                run.diverged = TrainingDiverged(f"progress callback failed at step {abs_step}: {e!r}",
                                                abs_step, run.last_ckpt)

    def _on_brax_epoch(self, step, abs_step: int, m: dict) -> None:
        """A brax epoch inside an evaluation epoch: progress, and a chance to stop. (At step 0, a resume
        from inside an epoch: nothing trained yet, nothing to report; the bar's ETA anchors on the first
        trained step.)"""
        if step == 0:
            return
        bad = bad_metrics(m)
        if bad:
            raise self.diverged(abs_step, "non-finite or NaN-physics training metrics " + ", ".join(bad))
        self.report({"phase": "train", "step": abs_step, "steps_per_sec": m.get("training/sps"),
                     "episode_reward": self.state.last_eval.get("eval/episode_reward"), "elapsed": self.elapsed()})
        self.stop_if_asked(abs_step)

    def _on_evaluation(self, step, abs_step: int, m: dict) -> None:
        """An evaluation: log it, keep the best policy, checkpoint at the epoch's end, report, stop."""
        run = self.state
        bad = bad_metrics(m)
        if bad:
            raise self.diverged(abs_step, "non-finite or NaN-physics metrics " + ", ".join(bad))
        run.last_eval = m
        if "training/sps" in m:
            run.epoch_sps.append(m["training/sps"])
        if "eval/epoch_eval_time" in m:
            run.eval_times.append(m["eval/epoch_eval_time"])
        self.log.add({"step": abs_step, "kind": "eval", "elapsed_s": self.elapsed(), **m})
        self._keep_if_best(abs_step, m)
        if step > 0 and run.stash_step == abs_step and (
            run.epoch_index % self.config.train.checkpoint_every == 0 or abs_step >= self.layout["total"]
        ):
            self.write_ckpt(abs_step)
        rewards = {k[len("eval/episode_"):]: v for k, v in m.items()
                   if k.startswith("eval/episode_reward_") and not k.endswith("_std")}
        self.report({
            "phase": "eval" if step == 0 else "train", "step": abs_step,
            "steps_per_sec": m.get("training/sps"), "episode_reward": m.get("eval/episode_reward"),
            "eval": {k[len("eval/"):]: v for k, v in m.items() if k.startswith("eval/")},
            "reward_components": rewards, "elapsed": self.elapsed(), "checkpoint": run.last_ckpt,
        })
        if step > 0:
            self.stop_if_asked(abs_step)

    def _keep_if_best(self, abs_step: int, m: dict) -> None:
        """train.export = "best": save the evaluated parameters as checkpoints/best when they score
        highest so far. They are the ones policy_params_fn stashed just before this evaluation, except
        for the first evaluation, whose metrics come from its background thread after the first epoch;
        its parameters (the initial ones: for the residual action, the demonstration) are kept aside,
        so a run whose updates all lose the kick still exports the demonstration."""
        run = self.state
        score = kick_score(m, self.config.train.export_score)
        if run.stash_step == abs_step:
            evaluated = run.stash
        elif run.initial is not None and run.initial[1] == abs_step:
            evaluated = run.initial[0]
        else:
            evaluated = None
        if self.config.train.export == "best" and score is not None and evaluated is not None and (
                run.best is None or score > run.best[0]):
            save_checkpoint(self.ckpt_root, abs_step, evaluated,
                            {**self.ckpt_meta(), "score": list(score), "score_rule": self.score_rule},
                            name=BEST_CHECKPOINT)
            run.best = (score, abs_step)

    # ----- brax
    def evaluate_at(self, i: int) -> bool:
        """brax's i-th evaluation call evaluates where an evaluation epoch ends (step 0 included)."""
        return (self.start_step + i * self.layout["chunk_steps"]) % self.layout["epoch_steps"] == 0

    def run_brax(self, log_training_metrics: bool, background_first_eval: bool) -> tuple[bool, Any]:
        """brax's ppo.train over the remaining steps: (interrupted, the final parameters)."""
        run, env, config = self.state, self.env, self.config
        kwargs = dict(self.settings)
        num_eval_envs = kwargs.pop("num_eval_envs")
        chunk = self.layout["chunk_steps"]
        remaining = self.layout["total"] - self.start_step
        if remaining % chunk:
            raise InputError(f"cannot resume from step {self.start_step}: it does not end one of this run's "
                             f"brax epochs ({chunk} steps each)")
        chunks_left = remaining // chunk
        if chunks_left == 0:
            return False, run.stash
        self.report({"phase": "compile", "step": self.start_step, "elapsed": time.time() - self.t0})
        interrupted, result = False, None
        try:
            with BraxPatches(background_first_eval=background_first_eval, evaluate_at=self.evaluate_at):
                result = ppo_train.train(
                    environment=env,
                    num_timesteps=remaining,
                    episode_length=int(env.episode_length),
                    action_repeat=1,
                    wrap_env_fn=functools.partial(wrap_for_training,
                                                  bootstrap_timeouts=config.ppo.bootstrap_timeouts),
                    eval_env=EvalStartWrapper(env),
                    num_evals=chunks_left + 1,
                    num_eval_envs=num_eval_envs,
                    deterministic_eval=True,
                    network_factory=self.factory,
                    seed=(config.train.seed + self.start_step) % (2**31 - 1),
                    log_training_metrics=bool(log_training_metrics),
                    # A strong-typed 0 (instead of brax's Python float): otherwise the first evaluation sees a
                    # weak-typed leaf, later ones a strong one, and the evaluator is compiled twice.
                    normalize_observations_std_eps=np.float32(0.0),
                    training_metrics_steps=max(self.layout["per_training_step"], self.layout["total"] // 200),
                    progress_fn=self.progress_fn,
                    policy_params_fn=self.policy_params_fn,
                    restore_params=self.restore_params,
                    max_devices_per_host=self.n_devices,
                    **kwargs,
                )
        except StopRequested:
            interrupted = True
            # A stop after the first epoch, before brax's next evaluation: report the first one.
            pending, run.pending_first_eval = run.pending_first_eval, None
            if pending is not None:
                try:
                    self.progress_fn(0, pending.result())
                except Exception as e:  # noqa: BLE001  (the run stops anyway; the checkpoint is written)
                    _warn(f"the initial evaluation failed: {e}")
        except KeyboardInterrupt:
            interrupted = True
            if run.stash is not None and run.stash_step and run.diverged is None:
                self.write_ckpt(run.stash_step)
        except TrainingDiverged:
            self.log.close()
            raise
        if run.diverged is not None:
            self.log.close()
            raise run.diverged
        return interrupted, (run.stash if interrupted else jax.tree_util.tree_map(np.asarray, result[1]))

    # ----- the end
    def finish(self, interrupted: bool, final_params) -> dict:
        """The summary; after a complete run also the final checkpoint and the exported policy."""
        run, layout = self.state, self.layout
        summary = self._summary(interrupted)
        if not interrupted:
            if final_params is None:
                self.log.close()
                raise RuntimeError("training finished without parameters to export")
            if run.last_ckpt is None or not run.last_ckpt.endswith(os.sep + str(layout["total"])):
                run.stash, run.stash_step = final_params, layout["total"]
                summary["checkpoint"] = self.write_ckpt(layout["total"])
            summary["exported_step"] = layout["total"]
            if self.config.train.export == "best" and run.best is not None:
                # The last evaluation scored the final parameters: they are in checkpoints/best if they won.
                final_params, _ = load_checkpoint(os.path.join(self.ckpt_root, BEST_CHECKPOINT), self.template)
                summary["exported_step"] = run.best[1]
                summary["exported_score"] = list(run.best[0])
            summary["policy"] = export.export_policy(
                final_params, self.config, self.obs_layout, self.action_meta,
                os.path.join(self.run_dir, "policy.safetensors"),
                reference_digest=self.ref_digest, config_digest=self.cfg_digest,
            )
        self.log.close()
        self.report({"phase": "interrupted" if interrupted else "done", "step": summary["step"],
                     "elapsed": summary["wall_time_s"], "episode_reward": summary["final_reward"]})
        return summary

    def _summary(self, interrupted: bool) -> dict:
        run, layout = self.state, self.layout
        wall = time.time() - self.t0
        steady = float(np.median(run.epoch_sps[1:])) if len(run.epoch_sps) > 1 else None
        compile_s = None
        if run.first_epoch_at is not None:
            first = run.first_epoch_at - self.t0
            # The first brax epoch's end came after the compile, its training and (where step 0 is an
            # evaluation) the initial evaluation.
            compile_s = first - (layout["chunk_steps"] / steady if steady else 0.0) - (
                float(np.median(run.eval_times[1:])) if len(run.eval_times) > 1 and self.evaluate_at(0) else 0.0)
            compile_s = max(compile_s, 0.0)
        return {
            "interrupted": interrupted,
            "step": int(run.stash_step or 0) if interrupted else layout["total"],
            "total_steps": layout["total"],
            "requested_steps": self.config.ppo.num_timesteps,
            "final_reward": run.last_eval.get("eval/episode_reward"),
            "wall_time_s": wall,
            "compile_s": compile_s,
            "steady_steps_per_sec": steady,
            "resumed_from": self.resumed_from,
            "skipped_checkpoints": self.skipped,
            "devices": self.n_devices,
            "device_kind": jax.local_devices()[0].device_kind,
            "resumed_optimizer_state": False if self.resumed_from else None,
            "checkpoint": run.last_ckpt,
            "metrics_csv": self.log.path,
            "tensorboard_dir": self.log.tb_dir,
            "policy": None,
            "run_dir": self.run_dir,
        }


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr, flush=True)
