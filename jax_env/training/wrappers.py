"""The wrappers brax's PPO trains and evaluates the kick env through: evaluation from kick time 0
(EvalStartWrapper), a fresh RSI draw for every finished env (FreshResetWrapper, instead of brax's
AutoResetWrapper, which would restart each env from the state of its first reset), and the metric keys
outer wrappers add carried through the env's step (KeepMetricKeysWrapper). `wrap_for_training` is the
`wrap_env_fn` jax_env.training.train hands to brax."""

from __future__ import annotations

from jax_env.support import compat

compat.install()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from brax.envs.base import Env, State, Wrapper  # noqa: E402
from brax.envs.wrappers.training import EpisodeWrapper, VmapWrapper  # noqa: E402

# Info keys owned by EpisodeWrapper / FreshResetWrapper: they must survive an auto-reset so that brax
# sees the finished episode's metrics on the step it ends.
_WRAPPER_INFO_KEYS = ("steps", "truncation", "episode_done", "episode_metrics", "reset_rng")


class EvalStartWrapper(Wrapper):
    """Makes `reset` start at kick time 0 (env.eval_reset): the thesis evaluation, no RSI."""

    def reset(self, rng: jax.Array) -> State:
        return self.env.eval_reset(rng)


class FreshResetWrapper(Wrapper):
    """Auto-reset that draws a new initial state (new RSI time) with a fresh key for every finished env.

    Expects a batched env (VmapWrapper inside EpisodeWrapper). Only the env's own parts of the state
    (pipeline_state, obs, the env's info keys) are replaced; reward, done, metrics and the episode
    bookkeeping of the finished episode stay, as brax reads them from the step that ends the episode.

    skip_when_none_done: wrap the reset in a lax.cond on "any env done" (skips it on steps where none
    finished). With the env's reset table the reset is only a gather, and XLA on a GPU reads a cond's
    predicate on the host; measured on a GPU both ways run at the same speed (BENCHMARKS.md, "Figures of
    the env and the trainer"), so the cond stays (it saves the gather on a CPU).
    """

    def __init__(self, env, skip_when_none_done: bool = True, bootstrap_timeouts: bool = False):
        super().__init__(env)
        self.skip_when_none_done = bool(skip_when_none_done)
        self.bootstrap_timeouts = bool(bootstrap_timeouts)

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        state.info["reset_rng"] = jax.vmap(lambda k: jax.random.split(k)[1])(rng)
        return state

    def step(self, state: State, action: jax.Array) -> State:
        steps = jnp.where(state.done > 0, jnp.zeros_like(state.info["steps"]), state.info["steps"])
        state.info.update(steps=steps)
        state = state.replace(done=jnp.zeros_like(state.done))
        state = self.env.step(state, action)
        if self.bootstrap_timeouts:
            # An episode the env's clock ends (RSI episodes end before EpisodeWrapper's step count) is
            # cut, not finished: brax's GAE then masks that step instead of taking a value of 0 after it,
            # so a fall late in the episode costs the value of standing on, not a few steps of reward.
            state.info["truncation"] = jnp.maximum(state.info["truncation"], state.info["timeout"])
        keys = jax.vmap(jax.random.split)(state.info["reset_rng"])
        reset_keys, carry_keys = keys[:, 0], keys[:, 1]
        done = state.done > 0

        def with_resets(s: State) -> State:
            fresh = self.env.reset(reset_keys)

            def pick(new, old):
                d = jnp.reshape(done, done.shape + (1,) * (old.ndim - done.ndim))
                return jnp.where(d, new, old)

            info = dict(s.info)
            for k, v in fresh.info.items():
                if k not in _WRAPPER_INFO_KEYS and k in info:
                    info[k] = jax.tree_util.tree_map(pick, v, info[k])
            return s.replace(
                pipeline_state=jax.tree_util.tree_map(pick, fresh.pipeline_state, s.pipeline_state),
                obs=jax.tree_util.tree_map(pick, fresh.obs, s.obs),
                info=info,
            )

        if self.skip_when_none_done:
            # Skip the (vmapped) reset entirely on steps where no env finished.
            state = jax.lax.cond(jnp.any(done), with_resets, lambda s: s, state)
        else:
            state = with_resets(state)
        state.info["reset_rng"] = carry_keys
        return state


class KeepMetricKeysWrapper(Wrapper):
    """Carries metric keys that outer wrappers add (brax's EvalWrapper adds 'reward') through env.step,
    which builds a fresh metrics dict; the scan in EpisodeWrapper needs the same keys in and out."""

    def step(self, state: State, action: jax.Array) -> State:
        out = self.env.step(state, action)
        if set(out.metrics) == set(state.metrics):
            return out
        return out.replace(metrics={**state.metrics, **out.metrics})


def wrap_for_training(env: Env, episode_length: int = 90, action_repeat: int = 1, randomization_fn=None,
                      skip_when_none_done: bool = True, bootstrap_timeouts: bool = False) -> Wrapper:
    """brax `wrap_env_fn`: vmap, episode bookkeeping, fresh-key auto-reset (bootstrap_timeouts: the env's
    clock-ended episodes are truncations, see FreshResetWrapper)."""
    if randomization_fn is not None:
        raise ValueError("domain randomisation through brax's randomization_fn is not supported here")
    return FreshResetWrapper(EpisodeWrapper(VmapWrapper(KeepMetricKeysWrapper(env)), episode_length, action_repeat),
                             skip_when_none_done=skip_when_none_done, bootstrap_timeouts=bootstrap_timeouts)
