"""Batched deterministic evaluation of a kick policy (or of the demonstration) the way the thesis measured it.

    result = evaluate(env, policy, episodes=100, seed=0, demonstration=False,
                      push=None, push_mode="window", stable_rule="abs")

Every episode starts at kick time 0 (env.eval_reset, no RSI) and runs until the env ends it (fall with early
termination, or the 3 s horizon), at most env.episode_length policy steps, all episodes in parallel
(vmap) inside one jitted scan. Per episode, measured as the thesis did (docs/deviations.md lists the
differences):
  ball_distance      planar distance of the ball from its start, on the episode's last step
  fallen             the robot fell during the episode (sticky fall flag of the env); fall_time: when
  time_to_stability  the env time at the end of the last policy step on which a component of the trunk
                     angular velocity (trunk frame, what the IMU gyro reads) exceeded 0.1 rad/s; 0 if never.
                     stable_rule="abs" (default) compares |w_i| > 0.1; "thesis" reproduces the thesis code:
                     signed w_i > 0.1 (only positive components count) and the time plus one more 1/30 s
  episode reward (sum of step rewards) and length.
demonstration=True replays the reference joint targets (env.demo_action) through the same env instead of a
policy: the baseline the policy is compared with.

Push test (thesis sec. 5.2): push=F [N] draws per episode a push time in [0, kick duration] and a
horizontal direction; during the PUSH_WINDOW_S (1/3 s, 10 policy steps) starting at that time a horizontal
force of F newtons acts on the trunk's centre of mass (data.xfrc_applied, world frame): the env's own push
schedule (KickEnv.with_push), so the pushed episodes run the env's step.
push_mode="window" applies it on every physics substep of the window (impulse F / 3 N s), as the thesis
describes the test; "thesis" applies it on the first substep of each policy step only (impulse F / 24 N s
at 240 Hz / 8 substeps), which is what the thesis code did because PyBullet clears external forces after
each stepSimulation (reference/deepkick.md sec. 7). Without a push all episodes of a batch are the same.

`policy` may be: a callable mapping a batch of observations (B, n_obs) to actions (B, n_act); brax PPO
params (normalizer, policy, value) (then env.config gives the network structure); a
LoadedPolicy from export.load_policy; or a path to a policy.safetensors file. Exported policies are passed
to the compiled rollout as arguments, so every policy of the same shapes reuses one compilation.

The rollout also returns the qpos of every episode after every policy step (`rollout`), which
jax_env.evaluation.render films. `orchestrator eval` calls it through jax_env.bridge. Beside it: the
push sweep (jax_env.evaluation.push_sweep) and what a run's metrics.csv says of its learning
(jax_env.evaluation.run_metrics: the thesis's "timesteps until the episode reward reached 35").
"""

from __future__ import annotations

import math
import os
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jax_env.policy import export
from jax_env.support.config import Config
from jax_env.support.xla_options import jit_env_program
# Thesis: the robot is stable once no trunk angular velocity component exceeds STABLE_THRESHOLD [rad/s];
# one rule for the training curves (the env's metrics) and the evaluation.
from jax_env.env.metrics import STABLE_RULES, STABLE_THRESHOLD, unstable  # noqa: F401  (re-exported)
# Thesis: "a force is exerted to the robot from a random direction for a third of a second" (the env
# applies it: KickEnv.with_push).
from jax_env.env.pushes import MODES as PUSH_MODES, WINDOW_S as PUSH_WINDOW_S  # noqa: F401  (re-exported)
from jax_env.support.errors import InputError

# A ball that moved less than this [m] has no launch direction (it was not kicked).
LAUNCH_MIN_DISTANCE = 0.05


def policy_from_params(params, config: Config) -> Callable[[jax.Array], jax.Array]:
    """obs batch -> deterministic action (the mean, as brax's make_inference_fn computes it)."""
    return lambda obs: export.deterministic_action_fn(params, config)(obs)


def _loaded_arrays(policy: export.LoadedPolicy) -> dict:
    return {
        "mean": jnp.asarray(policy.obs_mean, jnp.float32),
        "std": jnp.asarray(policy.obs_std, jnp.float32),
        "layers": [(jnp.asarray(k, jnp.float32), jnp.asarray(b, jnp.float32)) for k, b in policy.layers],
    }


def _loaded_apply(activation: str, clip: float) -> Callable[[dict, jax.Array], jax.Array]:
    """The exported file's computation (docs/contracts.md) in jnp, weights as an argument."""
    from jax_env.policy.networks import activation_fn

    act = activation_fn(activation)

    def fn(arrays, obs):
        # The file reads the policy's part of the observation, which comes first (a privileged
        # critic's inputs follow it in training's observation).
        obs = obs[..., :arrays["mean"].shape[0]]
        x = (obs - arrays["mean"]) / arrays["std"]
        if clip > 0:
            x = jnp.clip(x, -clip, clip)
        layers = arrays["layers"]
        for i, (k, b) in enumerate(layers):
            x = x @ k + b
            if i < len(layers) - 1:
                x = act(x)
        return jnp.clip(x, -1.0, 1.0)

    return fn


def policy_from_loaded(policy: export.LoadedPolicy) -> Callable[[jax.Array], jax.Array]:
    """The exported file's computation (docs/contracts.md) in jnp, so it runs inside the jitted rollout."""
    arrays = _loaded_arrays(policy)
    apply = _loaded_apply(policy.activation, policy.obs_clip)
    return lambda obs: apply(arrays, obs)


def _check_loaded(env, policy: export.LoadedPolicy) -> None:
    n_obs = policy.obs_mean.shape[0]
    if n_obs != env.policy_observation_size:
        raise InputError(f"policy expects {n_obs} observations, the env gives {env.policy_observation_size}")
    n_act = policy.layers[-1][0].shape[1]
    if n_act != env.action_size:
        raise InputError(f"policy gives {n_act} actions, the env takes {env.action_size}")


def load_policy(path: str | os.PathLike) -> export.LoadedPolicy:
    """export.load_policy, with any failure to read the file reported as a ValueError naming it."""
    try:
        return export.load_policy(path)
    except (FileNotFoundError, ValueError):
        raise
    except Exception as e:  # safetensors' own error types for a truncated or foreign file
        raise InputError(f"{os.fspath(path)}: not a readable policy file ({type(e).__name__}: {e})") from None


def _resolve_policy(env, policy) -> Callable[[jax.Array], jax.Array]:
    if isinstance(policy, (str, os.PathLike)):
        policy = load_policy(policy)
    if isinstance(policy, export.LoadedPolicy):
        _check_loaded(env, policy)
        return policy_from_loaded(policy)
    if isinstance(policy, (tuple, list)):
        return policy_from_params(policy, env.config)
    if callable(policy):
        return policy
    raise TypeError(f"cannot evaluate a policy of type {type(policy).__name__}")


def _actor(env, policy, demonstration):
    """(cache key or None, act(params, states) -> actions, params) for the rollout."""
    if demonstration:
        return ("demo",), (lambda _p, s: jax.vmap(env.demo_action)(s)), ()
    if policy is None:
        raise InputError("evaluate needs a policy unless demonstration=True")
    if isinstance(policy, (str, os.PathLike)):
        policy = load_policy(policy)
    if isinstance(policy, export.LoadedPolicy):
        _check_loaded(env, policy)
        apply = _loaded_apply(policy.activation, policy.obs_clip)
        # The weights are an argument: one compilation per (activation, clip), whatever the values.
        return ("loaded", policy.activation, float(policy.obs_clip)), (lambda p, s: apply(p, s.obs)), \
            _loaded_arrays(policy)
    fn = _resolve_policy(env, policy)
    return None, (lambda _p, s: fn(s.obs)), ()


def _compiled_cache(env) -> dict:
    """The env's jitted rollouts by variant. Kept on the env (the functions close over it), so they go
    when the env goes; an env that takes no attributes just gets no cache."""
    cache = getattr(env, "_evaluate_rollouts", None)
    if cache is None:
        cache = {}
        try:
            env._evaluate_rollouts = cache
        except AttributeError:
            pass
    return cache


def _make_rollout(env, act, episodes: int, pushed: bool, draws: int | None = None, perturbed: bool = False,
                  action_noise: float = 0.0):
    """The jitted rollout run(params, key, force, full): `force` [N] and `full` (1: push on every
    substep, 0: the thesis's first substep only) are scalars or one value per episode. `draws` distinct
    push times and directions are drawn and episode i takes draw i % draws (a push sweep gives every
    force the same draws). `perturbed`: the episodes start from env.perturbed_reset (the [perturb] draws
    of each episode's key; a push given here replaces the perturbation's). `action_noise` > 0: Gaussian
    noise of that std (action units) on every action, as the training's exploration adds it."""
    steps = int(env.episode_length)
    dt = float(env.dt)
    duration = float(env.reference.duration)
    draws = episodes if draws is None else int(draws)
    pick = np.arange(episodes) % draws

    def run(params, key, force, full):
        reset_keys = jax.random.split(key, episodes)
        k_time, k_dir = jax.random.split(jax.random.fold_in(key, 1))
        push_time = jax.random.uniform(k_time, (draws,), minval=0.0, maxval=duration)[pick]
        theta = jax.random.uniform(k_dir, (draws,), minval=-math.pi, maxval=math.pi)[pick]
        force = jnp.reshape(jnp.asarray(force, jnp.float32), (-1, 1))
        full = jnp.reshape(jnp.asarray(full, jnp.float32), (-1, 1))
        direction = jnp.stack([jnp.cos(theta), jnp.sin(theta), jnp.zeros_like(theta)], axis=-1)
        state = jax.vmap(env.perturbed_reset if perturbed else env.eval_reset)(reset_keys)
        if pushed:
            # The env applies the push inside its substeps (its schedule in the state's info).
            f = jnp.broadcast_to(force * direction, (episodes, 3))
            state = jax.vmap(env.with_push)(state, push_time, f, jnp.broadcast_to(full[:, 0], (episodes,)))
        zeros = jnp.zeros((episodes,), jnp.float32)
        carry = dict(state=state, active=jnp.ones((episodes,), jnp.float32), ret=zeros, length=zeros,
                     dist=zeros, fallen=zeros, nan=zeros, fall_time=zeros - 1.0, stable_abs=zeros,
                     stable_thesis=zeros, push_steps=zeros,
                     # Where the ball is (the last active step's), and where it started: the launch
                     # direction against the kick's goal.
                     ball_xy=state.info["ball_start_xy"], ball_start_xy=state.info["ball_start_xy"],
                     # Each env metric summed over the episode's steps, as brax's EvalWrapper sums them
                     # (jax_env.training.brax_patches reports training's periodic evaluations from these).
                     sums=jax.tree_util.tree_map(jnp.zeros_like, state.metrics))

        def body(c, k):
            s = c["state"]
            a = act(params, s)
            if action_noise > 0.0:
                a = a + action_noise * jax.random.normal(k, a.shape, a.dtype)
            on = c["active"] > 0
            ns = jax.vmap(env.step)(s, a)
            push_steps = c["push_steps"]
            if pushed:
                push_steps = push_steps + (jax.vmap(env.push_active)(s) & on).astype(jnp.float32)
            fell = ns.info["fallen"] if "fallen" in ns.info else jnp.maximum(c["fallen"], ns.metrics["fallen"])
            t = ns.info["time"]
            w = ns.pipeline_state.qvel[:, 3:6]  # free-joint angular velocity, trunk frame (= the gyro)
            over_abs, over_signed = unstable(w, "abs"), unstable(w, "thesis")
            first_fall = on & (fell > 0) & (c["fall_time"] < 0)
            out = dict(
                state=ns,
                ret=c["ret"] + jnp.where(on, ns.reward, 0.0),
                length=c["length"] + on.astype(jnp.float32),
                dist=jnp.where(on, ns.metrics["ball_distance"], c["dist"]),
                fallen=jnp.where(on, fell.astype(jnp.float32), c["fallen"]),
                nan=jnp.maximum(c["nan"], jnp.where(on, ns.metrics.get("nan", zeros), 0.0)),
                active=c["active"] * (1.0 - (ns.done > 0).astype(jnp.float32)),
                fall_time=jnp.where(first_fall, t, c["fall_time"]),
                stable_abs=jnp.where(on & over_abs, t, c["stable_abs"]),
                # The thesis code stored demonstration_time + 1/30 after its clock had already advanced.
                stable_thesis=jnp.where(on & over_signed, t + dt, c["stable_thesis"]),
                push_steps=push_steps,
                ball_xy=jnp.where(on[:, None], ns.info["ball_prev_xy"], c["ball_xy"]),
                ball_start_xy=c["ball_start_xy"],
                sums=jax.tree_util.tree_map(lambda acc, m: acc + jnp.where(on, m, 0.0), c["sums"], ns.metrics),
            )
            return out, {"qpos": ns.pipeline_state.qpos, "time": t + ns.info["ref_offset"], "active": on}

        noise_keys = jax.random.split(jax.random.fold_in(key, 2), steps) if action_noise > 0.0 else None
        c, traj = jax.lax.scan(body, carry, noise_keys, length=steps)
        c.pop("state")
        c["push_time"], c["push_direction"] = push_time, theta
        first = {"qpos": state.pipeline_state.qpos, "time": state.info["time"] + state.info["ref_offset"]}
        return c, traj, first

    return jit_env_program(run)


def _cached_rollout(env, cache_key, act, episodes: int, pushed: bool, draws: int | None = None,
                    perturbed: bool = False, action_noise: float = 0.0):
    """The jitted rollout of this variant, compiled once per env and cache_key (None: not cached)."""
    cache = _compiled_cache(env)
    if cache_key is not None:
        cache_key = cache_key + (("perturbed",) if perturbed else ()) + (
            ("noise", float(action_noise)) if action_noise > 0.0 else ())
    fn = cache.get(cache_key) if cache_key is not None else None
    if fn is None:
        fn = _make_rollout(env, act, episodes, pushed, draws, perturbed, float(action_noise))
        if cache_key is not None:
            cache[cache_key] = fn
    return fn


def _check_stable_rule(stable_rule: str) -> None:
    if stable_rule not in STABLE_RULES:
        raise InputError(f"stable_rule must be one of {', '.join(STABLE_RULES)}, got {stable_rule!r}")


def _check_push(push, push_mode):
    if push_mode not in PUSH_MODES:
        raise InputError(f"push_mode must be one of {', '.join(PUSH_MODES)}, got {push_mode!r}")
    if push is not None and (not math.isfinite(float(push)) or float(push) < 0):
        raise InputError(f"push must be a force >= 0 [N], got {push}")


def rollout(env, policy=None, episodes: int = 1, seed: int = 0, demonstration: bool = False,
            push: float | None = None,
            push_mode: str = "window", perturbed: bool = False, action_noise: float = 0.0) -> dict:
    """Run the episodes; numpy arrays: per-episode values (`episode`), qpos per step (`qpos`, shape
    (steps + 1, episodes, nq), the reset state first), kick time per step (`time`, (steps + 1, episodes))
    and whether the episode was still running on that step (`active`)."""
    episodes = int(episodes)
    if episodes <= 0:
        raise InputError(f"episodes must be positive, got {episodes}")
    _check_push(push, push_mode)
    if not (math.isfinite(float(action_noise)) and float(action_noise) >= 0.0):
        raise InputError(f"action_noise must be a std >= 0 (action units), got {action_noise}")
    key, act, params = _actor(env, policy, demonstration)
    pushed = push is not None
    fn = _cached_rollout(env, None if key is None else key + (episodes, pushed), act, episodes, pushed,
                         perturbed=perturbed, action_noise=float(action_noise))
    force = jnp.float32(0.0 if push is None else push)
    full = jnp.float32(1.0 if push_mode == "window" else 0.0)
    c, traj, first = jax.tree_util.tree_map(np.asarray, fn(params, jax.random.PRNGKey(int(seed)), force, full))
    c.pop("sums")  # per-episode values only (training's periodic evaluations read the sums)
    return {"episode": c, **_per_step(first, traj, episodes)}


def _per_step(first: dict, traj: dict, episodes: int) -> dict:
    """A rollout's per-step arrays with the reset state first: qpos, kick time and active."""
    return {
        "qpos": np.concatenate([first["qpos"][None], traj["qpos"]], axis=0),
        "time": np.concatenate([first["time"][None], traj["time"]], axis=0),
        "active": np.concatenate([np.ones((1, episodes), bool), traj["active"]], axis=0),
    }


def _stats(x: np.ndarray) -> dict:
    return {"mean": float(np.mean(x)), "std": float(np.std(x)), "min": float(np.min(x)), "max": float(np.max(x))}


def evaluate(
    env,
    policy=None,
    episodes: int = 100,
    seed: int = 0,
    demonstration: bool = False,
    push: float | None = None,
    push_mode: str = "window",
    stable_rule: str = "abs",
    perturbed: bool = False,
    action_noise: float = 0.0,
) -> dict:
    """Run `episodes` deterministic episodes in parallel; returns summary statistics and per-episode values.
    perturbed: the episodes of env.perturbed_reset (the env must be perturbable). action_noise: Gaussian
    noise of this std on every action (action units; training explores with ppo.action_std)."""
    _check_stable_rule(stable_rule)
    r = rollout(env, policy, episodes=episodes, seed=seed, demonstration=demonstration,
                push=push, push_mode=push_mode, perturbed=perturbed, action_noise=action_noise)
    res = _summarise(env, r["episode"], int(episodes), seed, demonstration, push, push_mode, stable_rule)
    res["perturbed"] = _perturbation(env) if perturbed else None
    res["action_noise"] = float(action_noise)
    res["trajectory"] = _trajectory(r, 0)
    return res


def _trajectory(r: dict, i: int) -> dict:
    """Episode i's trunk path while it runs (kick time, base_link position per control step, the reset
    first) from a rollout's arrays: what `orchestrator play` (MuJoCo C) is compared with."""
    on = r["active"][:, i]
    return {"time": r["time"][on, i].tolist(), "trunk_pos": r["qpos"][on, i, 0:3].tolist()}


def _perturbation(env) -> dict:
    """What the perturbed episodes drew from (the env's [perturb]), for results."""
    p = env.perturb
    return {"ball_offset_m": p.ball_offset_m, "obs_noise": p.obs_noise, "latency": p.latency,
            "push_force": p.push_force, "push_mode": "thesis"}


def _side_by_side(env, policy, episodes: int, perturbed: bool = False):
    """(jitted rollout, policy arguments) of the program evaluate_with_demonstration and the periodic
    evaluations of training (jax_env.training.brax_patches.RolloutEvaluator) run: `episodes` episodes, each
    replaying the demonstration or running the policy as a mask (an argument) says. One program for
    both halves and for every policy of these shapes (exported policies: weights as arguments)."""
    key, act, params = _actor(env, policy, False)

    def either(p, s):
        arrays, is_demo = p
        return jnp.where(is_demo[:, None], jax.vmap(env.demo_action)(s), act(arrays, s))

    fn = _cached_rollout(env, None if key is None else ("side_by_side",) + key + (episodes,), either,
                         episodes, False, perturbed=perturbed)
    return fn, params


def _side_by_side_args(params, episodes: int, seed: int, demonstration: bool) -> tuple:
    mask = jnp.full((episodes,), bool(demonstration))
    return (params, mask), jax.random.PRNGKey(int(seed)), jnp.float32(0.0), jnp.float32(1.0)


def evaluate_with_demonstration(env, policy, episodes: int = 100, seed: int = 0,
                                stable_rule: str = "abs", perturbed: bool = False) -> tuple[dict, dict]:
    """(policy results, demonstration results) as `evaluate` gives them, from one compiled rollout.

    The program runs `episodes` episodes and takes a mask: once with the policy, once with the
    demonstration replay (every env step computes both actions, each episode takes its own). One
    program instead of two halves the compile time (a whole env step per program), and training's
    periodic evaluations run the same program (jax_env.training.brax_patches.RolloutEvaluator), so a final
    evaluation of as many episodes as they have compiles nothing."""
    _check_stable_rule(stable_rule)
    episodes = int(episodes)
    if episodes <= 0:
        raise InputError(f"episodes must be positive, got {episodes}")
    fn, params = _side_by_side(env, policy, episodes, perturbed)
    results = []
    for demonstration in (False, True):
        c, traj, first = jax.tree_util.tree_map(
            np.asarray, fn(*_side_by_side_args(params, episodes, seed, demonstration)))
        res = _summarise(env, c, episodes, seed, demonstration, None, "window", stable_rule)
        res["perturbed"] = _perturbation(env) if perturbed else None
        res["trajectory"] = _trajectory(_per_step(first, traj, episodes), 0)
        results.append(res)
    return results[0], results[1]


def lower_with_demonstration(env, policy: export.LoadedPolicy, episodes: int, perturbed: bool = False):
    """evaluate_with_demonstration's program for policies of `policy`'s shapes (its values are not
    used), traced and lowered (jax's Lowered): `.compile()` compiles it, after which a
    evaluate_with_demonstration in the same env (same activation, clip and episodes) only runs.
    Training compiles its final evaluation so in a background thread, when the periodic evaluations
    do not already run this program (jax_env.bridge.train). Lower in the main thread: a trace
    interleaved with another thread's can lower to another module (and miss the persistent cache)."""
    fn, params = _side_by_side(env, policy, int(episodes), perturbed)
    return fn.lower(*_side_by_side_args(params, int(episodes), 0, False))


def launch_error_deg(displacement: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Signed angle [deg] from the goal direction (unit, planar) to each ball displacement (N, 2),
    positive counter-clockwise (to the robot's left), in (-180, 180]."""
    d = np.asarray(displacement, np.float64)
    g = np.asarray(goal, np.float64)
    e = np.degrees(np.arctan2(g[0] * d[:, 1] - g[1] * d[:, 0], d @ g))
    return np.where(e <= -180.0, e + 360.0, e)  # atan2(-0.0, -1) is -180


def _summarise(env, out: dict, episodes: int, seed: int, demonstration: bool, push, push_mode: str,
               stable_rule: str) -> dict:
    """evaluate's result from the rollout's per-episode values."""
    dist, fallen, ret, length = out["dist"], out["fallen"] > 0, out["ret"], out["length"]
    stable = out["stable_abs"] if stable_rule == "abs" else out["stable_thesis"]
    fall_time = out["fall_time"]
    upright = ~fallen
    n_sub = int(env.n_substeps)
    per_step_s = env.dt if push_mode == "window" else env.dt / n_sub
    # The ball's travel against the kick direction (kick.direction): signed angle, deg, positive
    # to the left; only for episodes that stood and whose ball moved (a ball left lying has no
    # direction, and a falling robot may push it anywhere).
    goal = np.asarray(env._goal)
    err = launch_error_deg(np.asarray(out["ball_xy"]) - np.asarray(out["ball_start_xy"]), goal)
    moved = (dist > LAUNCH_MIN_DISTANCE) & (out["fallen"] <= 0)
    res = {
        "episodes": episodes,
        "seed": int(seed),
        "demonstration": bool(demonstration),
        "ball_distance": _stats(dist),
        "fall_rate": float(np.mean(fallen)),
        "episode_reward": _stats(ret),
        "episode_length": _stats(length),
        "nan_episodes": int(np.sum(out["nan"] > 0)),
        # Over the episodes that did not fall (the thesis printed "-" where every kick fell).
        "time_to_stability": dict(_stats(stable[upright]) if upright.any() else
                                  {"mean": None, "std": None, "min": None, "max": None},
                                  rule=stable_rule, threshold=STABLE_THRESHOLD, episodes=int(upright.sum())),
        "fall_time": _stats(fall_time[fallen]) if fallen.any() else None,
        "launch_direction": {
            "abs_error_deg": _stats(np.abs(err[moved])) if moved.any() else None,
            "episodes": int(moved.sum()),
            "min_distance": LAUNCH_MIN_DISTANCE,
            "goal_deg": float(np.degrees(np.arctan2(goal[1], goal[0]))),
        },
        "kick_duration": float(env.reference.duration),
        "push": None if push is None else {
            "force": float(push),
            "mode": push_mode,
            "window_s": PUSH_WINDOW_S,
            "impulse": _stats(float(push) * out["push_steps"] * per_step_s),
        },
        "per_episode": {
            "ball_distance": dist.tolist(),
            "fallen": fallen.astype(int).tolist(),
            "episode_reward": ret.tolist(),
            "episode_length": length.astype(int).tolist(),
            "time_to_stability": stable.tolist(),
            "fall_time": [float(t) if f else None for t, f in zip(fall_time, fallen)],
            "direction_error_deg": [float(e) if m else None for e, m in zip(err, moved)],
        },
    }
    if push is not None:
        # Kick time at which the push starts and its direction (world yaw, rad): to replay one episode.
        res["per_episode"]["push_time"] = out["push_time"].tolist()
        res["per_episode"]["push_direction"] = out["push_direction"].tolist()
    return res


def write_constant_policy(env, path: str | os.PathLike, action=None,
                          hidden: int = 8) -> str:
    """A policy.safetensors whose action is constant (zero weights, the output bias = `action`, by default
    the walkready pose in action scale): the do-nothing baseline that only holds its stance."""
    from types import SimpleNamespace

    n_obs, n_act = int(env.policy_observation_size), int(env.action_size)
    n_norm = int(env.observation_size)  # a privileged critic's inputs are normalised too
    bias = np.asarray(env.walkready_bias() if action is None else action, np.float32).reshape(n_act)
    params = {"params": {
        "hidden_0": {"kernel": np.zeros((n_obs, hidden), np.float32), "bias": np.zeros(hidden, np.float32)},
        "hidden_1": {"kernel": np.zeros((hidden, n_act), np.float32), "bias": bias},
    }}
    norm = SimpleNamespace(mean=np.zeros(n_norm, np.float32), std=np.ones(n_norm, np.float32))
    return export.export_policy((norm, params, None), env.config, env.observation_spec, env.action.spec(), path)
