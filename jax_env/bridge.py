"""The one module the Rust orchestrator calls (through pyo3): one function per command.

Rust hands over the reference trajectory (numpy arrays + metadata, already validated; `reference` wraps
them) and the resolved config as a plain dict, which the `command` wrapper parses once into the typed,
frozen jax_env.support.config.Config that the modules read; nothing here reads TOML or re-plans the kick. Each
command function runs with Python's stdout sent to stderr (libraries print notes on import and
compile, and a command's stdout is for its result), and raises `UserError` for what the user caused:
the project's own errors derive from it (bad input its checks found is an errors.InputError), and an
OSError the user can fix (a missing file, a folder they may not write, a full disk) is turned into
one here, the single place that decides it (orchestrator/src/python.rs then shows the message alone
and exits non-zero). Any other exception, a ValueError or KeyError from a library included, is a bug:
Rust shows its traceback and says so.

Heavy modules (jax, mujoco) are imported inside the functions: `doctor` must run where they are
broken.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import inspect
import json
import os
import sys
from typing import Any, Callable

from jax_env.support import files
from jax_env.support.config import Config
from jax_env.support.errors import InputError, UserError

__all__ = ["UserError", "reference", "train", "evaluate", "push_sweep", "render", "render_states", "bench",
           "tune_study", "tune_mjx_check", "versions", "doctor"]


def command(fn: Callable | None = None, *, compiles: bool = True) -> Callable:
    """A command's entry point: stdout to stderr during the call; bad input as UserError; the `config`
    argument (the mapping Rust sends) parsed once into a Config; for a command that `compiles`, the
    shared compile cache set up first (jax_env.support.compile_cache)."""
    if fn is None:
        return functools.partial(command, compiles=compiles)
    signature = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with contextlib.redirect_stdout(sys.stderr):
            if compiles:
                from jax_env.support import compile_cache

                compile_cache.configure()
            try:
                bound = signature.bind(*args, **kwargs)
                if "config" in bound.arguments:
                    bound.arguments["config"] = Config.of(bound.arguments["config"])
                return fn(*bound.args, **bound.kwargs)
            except UserError:
                raise
            except OSError as e:
                message = user_os_error(e)
                if message is None:
                    raise
                raise UserError(message) from e

    return wrapper


# What the user can fix about a file or folder: it is not there, not theirs, or the disk is full or
# read-only. Any other OSError (a bad file descriptor, a broken pipe, an EEXIST or ENOTEMPTY from a
# rename the project itself raced) is a bug.
_USER_ERRNOS = frozenset({errno.ENOENT, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT, errno.EROFS,
                          errno.EISDIR, errno.ENOTDIR, errno.ENAMETOOLONG})


def user_os_error(e: OSError) -> str | None:
    """One line for an OSError the user can fix (the path and what is wrong), None for a bug."""
    if e.errno not in _USER_ERRNOS:
        return None
    what = e.strerror or str(e)
    if e.filename is None:
        return what
    name = os.fsdecode(e.filename)
    if os.path.basename(name).startswith(".tmp-"):
        # A temporary sibling of an atomic write: the folder is what the user can act on.
        name = os.path.dirname(name) or "."
    return f"{name}: {what}"


def _write_json(path: str, obj: Any) -> None:
    # Serialised before anything is written: an object json cannot take leaves no temporary behind.
    files.write_atomic(path, json.dumps(obj, indent=2, default=str))


def _reference(ref):
    from jax_env.env.reference import as_reference

    return as_reference(ref)


def _describe(loaded) -> dict:
    meta = loaded.metadata
    return {"state": meta.get("observation", {}).get("name", "?"),
            "action": str(meta.get("action", {}).get("type", "?")).capitalize()}


# ------------------------------------------------------------------------------------------ reference


@command(compiles=False)
def reference(arrays: dict, metadata: dict | str):
    """The Rust kick engine's reference (numpy arrays + metadata) as a validated jax_env Reference."""
    from jax_env.env.reference import reference_from_arrays

    return reference_from_arrays(arrays, metadata)


# ------------------------------------------------------------------------------------------ train


def _evaluation_env(reference, config: Config):
    """A KickEnv with its reset table: as in training, the rollouts gather their first state instead of
    holding an mjx.forward (a second copy of the collision and solver code to compile)."""
    from jax_env.env.kick import KickEnv

    env = KickEnv(_reference(reference), config)
    env.precompute_resets()
    return env


def evaluate_policy_file(reference, config: Config, policy_path: str, episodes: int, seed: int = 0,
                         env=None) -> dict:
    """Evaluate an exported policy and the demonstration replay through the same env and code
    (`env`: a KickEnv of this reference and config to reuse, with its compiled rollouts), in the
    episodes training's evaluations ran (perturbed with perturb.evaluation)."""
    from jax_env.evaluation import evaluate as ev
    from jax_env.policy import export

    if env is None:
        env = _evaluation_env(reference, config)
    elif not env.has_reset_table:
        env.precompute_resets()
    loaded = export.load_policy(policy_path)
    learned, demo = ev.evaluate_with_demonstration(env, loaded, episodes=episodes, seed=seed,
                                                   perturbed=config.perturb.evaluation)
    for r in (learned, demo):
        r.pop("per_episode", None)
        r.pop("trajectory", None)
    return {"policy": learned, "demonstration": demo}


@command
def train(reference, config: Config, run_dir: str, progress: Callable | None = None,
          stop: Callable | None = None, resume: bool = False, eval_episodes: int | None = None,
          devices: int | None = None, config_digest: str = "") -> dict:
    """`orchestrator train`: train (jax_env.training.train), then evaluate the exported policy next to the
    demonstration (eval.json) in `eval_episodes` episodes each (default: train.num_eval_envs).
    config_digest: Rust's digest of the config (run_dir/config.digest), which the checkpoints and the
    policy file record.

    Training and the evaluation share one env (one reset table) and, with the default episode count,
    one compiled program: the periodic evaluations run the final evaluation's rollout
    (jax_env.training.brax_patches.RolloutEvaluator). Another count compiles its own program, in a background
    thread while training runs, so that it only runs at the end."""
    from jax_env.evaluation import evaluate as ev
    from jax_env.policy import export
    from jax_env.training import train as tr
    from jax_env.training.brax_patches import Background
    from jax_env.policy.checkpoints import params_template
    from jax_env.support.compat import install
    from jax_env.env.kick import KickEnv

    install()
    reference = _reference(reference)
    env = KickEnv(reference, config)
    env.precompute_resets()
    episodes = int(config.train.num_eval_envs if eval_episodes is None else eval_episodes)
    if episodes < 1:
        raise InputError(f"the final evaluation needs at least one episode, got {episodes}")
    compiling = None
    if episodes != config.train.num_eval_envs:
        blank = export.loaded_from_params(
            params_template(int(env.observation_size), int(env.action_size), config.ppo, env.walkready_bias(),
                            int(env.policy_observation_size)),
            config)
        compiling = Background(ev.lower_with_demonstration(env, blank, episodes,
                                                           config.perturb.evaluation).compile,
                               "compile-final-evaluation")
    summary = tr.train(reference, config, run_dir, progress=progress, stop=stop, resume=resume, devices=devices,
                       env=env, config_digest=config_digest)
    if summary.get("interrupted") or not summary.get("policy"):
        return summary
    if progress is not None:
        progress({"phase": "evaluate", "step": summary.get("step", 0), "total": summary.get("step", 0)})
    try:
        if compiling is not None:
            compiling.result()
    except Exception as e:  # noqa: BLE001  (the evaluation below then compiles it itself)
        print(f"warning: compiling the final evaluation ahead failed: {e}", file=sys.stderr, flush=True)
    results = evaluate_policy_file(reference, config, os.path.join(run_dir, "policy.safetensors"), episodes,
                                   seed=config.train.seed, env=env)
    _write_json(os.path.join(run_dir, "eval.json"), results)
    summary["eval"] = results
    return summary


# ------------------------------------------------------------------------------------------ eval


@command
def evaluate(reference, config: Config, policy_path: str | None, episodes: int, seed: int = 0,
             push: float | None = None, push_mode: str = "window", stable_rule: str = "abs",
             metrics_csv: str | None = None, reward_threshold: float | None = None,
             perturbed: bool = False, action_noise: float = 0.0) -> dict:
    """`orchestrator eval`: the policy file (or, with policy_path None, the demonstration replay)
    through evaluate.evaluate(), plus the row of the thesis Table 5.1 (state, action, timesteps to the
    reward). perturbed: the config's [perturb] episodes (`eval --perturbed`); action_noise: Gaussian noise
    of this std on every action (`eval --action-noise`)."""
    from jax_env.evaluation import evaluate as ev

    demonstration = policy_path is None
    loaded = None if demonstration else ev.load_policy(policy_path)  # a broken file fails before the env is built
    if perturbed and not config.perturb.evaluation:  # the env then carries the perturbations
        config = config.replace(perturb={"evaluation": True})
    env = _evaluation_env(reference, config)
    res = ev.evaluate(env, loaded, episodes=episodes, seed=seed, demonstration=demonstration,
                      push=push, push_mode=push_mode, stable_rule=stable_rule, perturbed=bool(perturbed),
                      action_noise=float(action_noise))
    if demonstration:
        res["state"], res["action"] = "Demonstration", ""
        res["timesteps_to_reward"] = None
        return res
    res.update(_describe(loaded))
    res["policy"] = os.fspath(policy_path)
    run_dir = os.path.dirname(os.path.abspath(policy_path))
    csv_path = metrics_csv or os.path.join(run_dir, "metrics.csv")
    from jax_env.evaluation import run_metrics

    threshold = run_metrics.REWARD_THRESHOLD if reward_threshold is None else reward_threshold
    res["timesteps_to_reward"] = run_metrics.first_step_reaching(csv_path, threshold)
    res["steps_to_kick"] = run_metrics.first_kick(csv_path, run_metrics.run_demo_ball(run_dir))
    return res


@command
def push_sweep(reference, config: Config, policy_path: str | None, forces, episodes: int, seed: int = 0,
               stable_rule: str = "abs") -> dict:
    """`orchestrator eval --push-sweep`: the push sweep (jax_env.evaluation.push_sweep) of the policy file
    (None: the demonstration only) with the demonstration beside it."""
    from jax_env.evaluation import evaluate as ev
    from jax_env.evaluation.push_sweep import push_sweep as push_sweep_curves

    loaded = None if policy_path is None else ev.load_policy(policy_path)
    env = _evaluation_env(reference, config)
    res = push_sweep_curves(env, loaded, forces, episodes=episodes, seed=seed, stable_rule=stable_rule)
    if loaded is not None:
        res["policy"] = os.fspath(policy_path)
        res.update(_describe(loaded))
    return res


# ------------------------------------------------------------------------------------------ render


@command
def render(reference, config: Config, policy_path: str | None, out: str, **kwargs) -> dict:
    """`orchestrator render`: film the policy file (or, with policy_path None, the demonstration);
    kwargs as render.render_episode takes them (width, height, fps, duration, ghost, push, push_mode,
    seed, camera)."""
    from jax_env.evaluation import evaluate as ev
    from jax_env.evaluation import render as rd

    rd.check_output(out, kwargs.get("width", rd.DEFAULT_WIDTH), kwargs.get("height", rd.DEFAULT_HEIGHT),
                    kwargs.get("fps", rd.DEFAULT_FPS))
    rd.gl_backend()
    loaded = None if policy_path is None else ev.load_policy(policy_path)
    env = _evaluation_env(reference, config)
    label = "demonstration" if loaded is None else "policy " + _describe(loaded)["state"]
    return rd.render_episode(env, loaded, out=out, demonstration=loaded is None, label=label,
                             **kwargs)


@command
def render_states(reference, config: Config, policy_path: str | None, qpos, time, out: str,
                  **kwargs) -> dict:
    """`orchestrator play --video`: film given states (qpos (S, nq) at kick times `time` (S,), e.g. a kick
    played in MuJoCo C by the Rust loop) with the reference ghost; nothing is simulated."""
    from jax_env.evaluation import render as rd
    from jax_env.env.kick import KickEnv

    return rd.render_states(KickEnv(_reference(reference), config), qpos, time, out, **kwargs)


# ------------------------------------------------------------------------------------------ bench


@command
def bench(reference, config: Config, num_envs: int, steps: int, seed: int = 0,
          repeats: int = 5) -> dict:
    """`orchestrator bench`: physics, env and training-env throughput (jax_env.training.bench)."""
    from jax_env.training import bench as bn

    return bn.throughput(_reference(reference), config, num_envs, steps, seed=seed, repeats=repeats)


# ------------------------------------------------------------------------------------------ tune-kick


@command
def tune_study(config: Config, space: dict, log_path: str, **kwargs):
    """`orchestrator tune-kick`: the study object Rust drives (ask, fail, measure, verify, trials; see
    jax_env.evaluation.tuning.KickStudy). Its methods are called on the object, outside this wrapper."""
    from jax_env.evaluation import tuning

    return tuning.KickStudy(config, space, log_path, **kwargs)


@command
def tune_mjx_check(reference, config: Config) -> dict:
    """`orchestrator tune-kick`'s check of a chosen kick in the MJX env that training uses."""
    from jax_env.evaluation import tuning

    return tuning.mjx_check(_reference(reference), config)


# ------------------------------------------------------------------------------------------ setup, doctor


@command(compiles=False)
def versions() -> dict:
    """`orchestrator setup`: the versions of what the pipeline runs on, and the path of the MuJoCo
    library the Rust simulator (`play`) links."""
    import brax
    import flax  # noqa: F401
    import jax
    import mujoco
    import optax  # noqa: F401

    lib = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    return {"versions": f"jax {jax.__version__}, mujoco {mujoco.__version__}, brax {brax.__version__}, "
                        f"devices {jax.devices()}", "mujoco_lib": lib}


@command(compiles=False)
def doctor(names: list[str]) -> dict:
    """`orchestrator doctor`: the Python version, the installed version of each named package (None when
    missing) and the JAX devices (or why they cannot be listed)."""
    import importlib.metadata as md

    packages = {}
    for name in names:
        try:
            packages[name] = md.version(name)
        except md.PackageNotFoundError:
            packages[name] = None
    try:
        import jax

        devices = [str(d) for d in jax.devices()]
    except Exception as e:  # noqa: BLE001  (what is broken is the diagnosis)
        devices = [f"error: {e}"]
    return {"python": sys.version.split()[0], "packages": packages, "devices": devices}
