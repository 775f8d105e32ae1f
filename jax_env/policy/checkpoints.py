"""Training checkpoints: checkpoints/<step>/ (params.safetensors with the normaliser, policy and value
trees, and state.json), written atomically (temporary folder + rename), the newest KEEP_CHECKPOINTS
numbered ones kept, plus checkpoints/best (train.export = "best"); loading checks every parameter
against the network's template, and resuming passes over damaged newer checkpoints."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from typing import Mapping

import numpy as np

from jax_env.support import compat

compat.install()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from brax.training.acme import running_statistics, specs  # noqa: E402
from safetensors.numpy import load_file, save_file  # noqa: E402

from jax_env.policy import export, networks  # noqa: E402
from jax_env.support import files
from jax_env.support.config import PpoConfig  # noqa: E402
from jax_env.support.errors import InputError

CHECKPOINT_FORMAT = "deepkick.checkpoint"
CHECKPOINT_VERSION = 1
KEEP_CHECKPOINTS = 3


def _flatten(tree) -> dict[str, np.ndarray]:
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {jax.tree_util.keystr(p): np.asarray(v) for p, v in leaves}


def params_template(env_obs_size: int, action_size: int, ppo: PpoConfig, action_bias,
                    policy_obs_size: int | None = None) -> tuple:
    """A params tuple (normaliser, policy, value) of the right structure, shapes and dtypes: to restore
    checkpoints into, or to compile code for a policy before one is trained. `env_obs_size` is the
    length of the env's observation vector, `policy_obs_size` how many of its values the policy reads
    (KickEnv.observation_size / policy_observation_size; None: all)."""
    # The observation clip shapes no parameter.
    factory = networks.network_factory(ppo, 0.0, action_bias, policy_obs_size)
    net = factory(env_obs_size, action_size, preprocess_observations_fn=running_statistics.normalize)
    key = jax.random.PRNGKey(0)
    norm = running_statistics.init_state(specs.Array((env_obs_size,), jnp.dtype("float32")), std_eps=np.float32(0.0))
    return (norm, net.policy_network.init(key), net.value_network.init(key))


BEST_CHECKPOINT = "best"


# The rules kick_score follows, by train.export_score (kept with the best checkpoint: a resumed run
# compares like with like): the env metric whose evaluation mean is the score's first element.
SCORE_RULES = {"distance": "standing_ball_distance", "goal": "standing_goal_distance"}


def kick_score(metrics: Mapping[str, float], rule: str = "distance") -> tuple | None:
    """How good an evaluation's kick is, for keeping the best policy (train.export = "best"): the mean
    over its episodes of the standing kick (a fall counts 0: the kick a robot survives), then fewer
    falls, then a higher reward; None when the metrics lack the kick. rule "distance": the ball's
    distance from its start; "goal": its travel along the kick direction less its travel across it.
    On one deterministic episode this is "a standing kick beats a fall, then the farther ball"; on
    perturbed episodes (perturb.evaluation) each fall costs its share of the distance."""
    try:
        standing = float(metrics[f"eval/episode_{SCORE_RULES[rule]}"])
        fell = float(metrics["eval/episode_fell"])
        reward = float(metrics["eval/episode_reward"])
    except KeyError:
        return None
    if not all(math.isfinite(v) for v in (standing, fell, reward)):
        return None
    return (round(standing, 4), -round(fell, 4), reward)


def save_checkpoint(ckpt_root: str, step: int, params, meta: dict, name: str | None = None) -> str:
    """Write checkpoints/<step>/ (or checkpoints/<name>/) atomically (temp folder + rename) and keep the
    newest KEEP_CHECKPOINTS numbered ones."""
    os.makedirs(ckpt_root, exist_ok=True)
    final = os.path.join(ckpt_root, str(int(step)) if name is None else name)
    tmp = tempfile.mkdtemp(prefix=f".tmp-{step}-", dir=ckpt_root)
    try:
        # np.require, not np.ascontiguousarray: the latter makes 0-d leaves (the normaliser's count) (1,),
        # and a resumed run fed a (1,) count compiled its training epoch and evaluator again.
        save_file({k: np.require(v, requirements="C") for k, v in _flatten(params).items()},
                  os.path.join(tmp, "params.safetensors"))
        files.as_plain_file(os.path.join(tmp, "params.safetensors"))  # safetensors writes 0600
        state = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "step": int(step), **meta}
        with open(os.path.join(tmp, "state.json"), "w") as f:
            json.dump(state, f, indent=1, default=files.json_default)
        files.as_plain_dir(tmp)
        if os.path.exists(final):
            # Same step written twice (stop right after a periodic checkpoint): replace it whole.
            old = tempfile.mkdtemp(prefix=f".old-{step}-", dir=ckpt_root)
            os.rename(final, os.path.join(old, "c"))
            os.rename(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for s in list_checkpoints(ckpt_root)[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(os.path.join(ckpt_root, str(s)), ignore_errors=True)
    return final


def list_checkpoints(ckpt_root: str) -> list[int]:
    """Steps of the complete checkpoint folders, ascending."""
    if not os.path.isdir(ckpt_root):
        return []
    steps = []
    for name in os.listdir(ckpt_root):
        if name.isdigit() and os.path.isfile(os.path.join(ckpt_root, name, "state.json")):
            steps.append(int(name))
    return sorted(steps)


def load_checkpoint(path: str, template) -> tuple[tuple, dict]:
    """Load checkpoints/<step>/ into the structure of `template`; raises ValueError if it does not fit."""
    with open(os.path.join(path, "state.json")) as f:
        state = json.load(f)
    if state.get("format") != CHECKPOINT_FORMAT or state.get("version") != CHECKPOINT_VERSION:
        raise InputError(f"{path}: not a {CHECKPOINT_FORMAT} v{CHECKPOINT_VERSION} checkpoint")
    arrays = load_file(os.path.join(path, "params.safetensors"))
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    out = []
    for p, t in leaves:
        k = jax.tree_util.keystr(p)
        if k not in arrays:
            raise InputError(f"{path}: missing parameter {k}")
        a = arrays[k]
        t_np = np.asarray(t)
        # Checkpoints written before 2026-12-18 hold 0-d leaves as (1,): accept them.
        if a.shape != t_np.shape and not (a.size == t_np.size == 1):
            raise InputError(f"{path}: parameter {k} has shape {a.shape}, the network needs {t_np.shape}")
        if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
            raise InputError(f"{path}: parameter {k} is not finite")
        out.append(type(t)(a.item()) if isinstance(t, (float, int)) else a.astype(t_np.dtype))
        if a.shape != t_np.shape and isinstance(out[-1], np.ndarray):
            out[-1] = out[-1].reshape(t_np.shape)  # the template's shape: the programs stay the same
    return jax.tree_util.tree_unflatten(treedef, out), state


def newest_valid_checkpoint(ckpt_root: str, template, skipped: list | None = None) -> tuple[str, tuple, dict] | None:
    """(path, params, state) of the newest checkpoint that loads; None when there is none at all.

    Newer checkpoints that do not load (damaged, truncated, another network) are passed over; a
    description of each is appended to `skipped` when given.
    Raises ValueError when checkpoints exist but none of them loads (rather than silently starting over).
    """
    errors = []
    for step in reversed(list_checkpoints(ckpt_root)):
        path = os.path.join(ckpt_root, str(step))
        try:
            params, state = load_checkpoint(path, template)
        except Exception as e:  # noqa: BLE001  (safetensors raises its own error types for garbage)
            errors.append(f"{path}: {e}")
            continue
        if skipped is not None:
            skipped.extend(errors)
        return path, params, state
    if errors:
        raise InputError("cannot resume: no checkpoint fits this configuration:\n  " + "\n  ".join(errors))
    return None
