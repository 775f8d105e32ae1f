"""The one entry point the Rust orchestrator calls (through pyo3): train, then evaluate.

Rust hands over the reference trajectory (numpy arrays + metadata, already validated) and the resolved
config as a plain dict; nothing here reads TOML or re-plans the kick.
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Callable

from jax_env import files


def _write_json(path: str, obj: Any) -> None:
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=os.path.dirname(path))
    with os.fdopen(fd, "w") as f:
        json.dump(obj, f, indent=2, default=str)
    files.as_plain_file(tmp)
    os.replace(tmp, path)


def evaluate_policy_file(reference, config: dict, policy_path: str, episodes: int, seed: int = 0,
                         env=None) -> dict:
    """Evaluate an exported policy and the demonstration replay through the same env and code
    (`env`: a KickEnv of this reference and config to reuse, with its compiled rollouts)."""
    from jax_env import evaluate, export
    from jax_env.env import KickEnv

    if env is None:
        env = KickEnv(reference, config)
    if not env.has_reset_table:
        env.precompute_resets()  # as in training: resets gather, no mjx.forward in the rollout
    loaded = export.load_policy(policy_path)
    learned, demo = evaluate.evaluate_with_demonstration(env, loaded, episodes=episodes, seed=seed, config=config)
    for r in (learned, demo):
        r.pop("per_episode", None)
        r.pop("trajectory", None)
    return {"policy": learned, "demonstration": demo}


def train_and_evaluate(reference, config: dict, run_dir: str, progress: Callable | None = None,
                       stop: Callable | None = None, resume: bool = False, eval_episodes: int = 16,
                       devices: int | None = None) -> dict:
    """Train (jax_env.train), then evaluate the exported policy next to the demonstration (eval.json).

    Training and the evaluation share one env (one reset table), and the evaluation's program compiles
    in a background thread while training runs, so that it only runs at the end."""
    import sys

    from jax_env import evaluate, export, train
    from jax_env.compat import install
    from jax_env.env import KickEnv

    install()
    reference = train.as_reference(reference)
    env = KickEnv(reference, config)
    env.precompute_resets()
    blank = export.loaded_from_params(
        train.params_template(int(env.observation_size), int(env.action_size), config,
                              env.walkready_bias()), config)
    compiling = train.Background(evaluate.lower_with_demonstration(env, blank, eval_episodes).compile,
                                 "compile-final-evaluation")
    summary = train.train(reference, config, run_dir, progress=progress, stop=stop, resume=resume,
                          devices=devices, env=env)
    if summary.get("interrupted") or not summary.get("policy"):
        return summary
    if progress is not None:
        progress({"phase": "evaluate", "step": summary.get("step", 0), "total": summary.get("step", 0)})
    try:
        compiling.result()
    except Exception as e:  # noqa: BLE001  (the evaluation below then compiles it itself)
        print(f"warning: compiling the final evaluation ahead failed: {e}", file=sys.stderr, flush=True)
    results = evaluate_policy_file(reference, config, os.path.join(run_dir, "policy.safetensors"), eval_episodes,
                                   seed=int(config["train"]["seed"]), env=env)
    _write_json(os.path.join(run_dir, "eval.json"), results)
    summary["eval"] = results
    return summary
