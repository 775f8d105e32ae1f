"""Cases for the Rust/JAX parity tests of a finished run, written to one safetensors file.

* `obs` / `action`: random observations (around the normaliser's mean, +-3 std) and JAX's deterministic
  action for them, computed through brax's inference function from the run's newest checkpoint, clipped
  to [-1, 1] as the policy contract says. The Rust policy must reproduce `action` from policy.safetensors.
* `state_*`: raw sensor readings of simulated states (trunk quaternion, gyro in the trunk frame, kick
  time) with the observation the env built from the same state. The Rust observation builder must
  reproduce `state_obs` from the readings.

`write_observation_cases` needs no run: it simulates any observation state (RSI resets, then random
actions) and writes, per step and env, the raw readings a robot would have (IMU, kick time, the 12 leg joint
positions, the raw cleat forces of every physics substep, in the order the env filtered them) with the
env's observation; orchestrator/tests/obs_parity.rs rebuilds the observations in Rust.
"""

from __future__ import annotations

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
from safetensors.numpy import save_file

from jax_env.support.config import Config, load_default
from jax_env.support.errors import InputError


def write_cases(run_dir: str, out_path: str, n_obs: int = 1000, n_envs: int = 16, n_steps: int = 6, seed: int = 0) -> dict:
    from jax_env.policy import checkpoints
    from jax_env.policy import export
    from jax_env.env.kick import KickEnv
    from jax_env.env.reference import load_reference

    with open(os.path.join(run_dir, "config.json")) as f:
        config = Config.from_dict(json.load(f))
    ref = load_reference(os.path.join(run_dir, "reference", "reference.safetensors"))
    env = KickEnv(ref, config)
    template = checkpoints.params_template(int(env.observation_size), int(env.action_size), config.ppo,
                                           np.asarray(env.walkready_bias(), np.float32),
                                           int(env.policy_observation_size))
    found = checkpoints.newest_valid_checkpoint(os.path.join(run_dir, "checkpoints"), template)
    if found is None:
        raise InputError(f"{run_dir} has no checkpoint")
    _, params, _ = found
    policy = export.load_policy(os.path.join(run_dir, "policy.safetensors"))
    rng = np.random.default_rng(seed)
    obs = (policy.obs_mean + 3.0 * policy.obs_std * rng.uniform(-1, 1, (n_obs, policy.obs_mean.shape[0]))).astype(np.float32)
    action = np.clip(np.asarray(export.deterministic_action(params, obs, config)), -1.0, 1.0).astype(np.float32)

    # Simulated states: RSI resets, then a few steps with random actions.
    keys = jax.random.split(jax.random.PRNGKey(seed), n_envs)
    state = jax.jit(jax.vmap(env.reset))(keys)
    step = jax.jit(jax.vmap(env.step))
    quats, gyros, times, obs_env = [], [], [], []
    for k in range(n_steps):
        d = state.pipeline_state
        quats.append(np.asarray(d.qpos[:, 3:7]))
        gyros.append(np.asarray(d.qvel[:, 3:6]))
        # Kick time = env clock + offset (the offset is 0 unless the thesis RSI clock is on).
        times.append(np.asarray(state.info["time"] + state.info["ref_offset"]))
        obs_env.append(np.asarray(state.obs[:, :env.policy_observation_size]))
        a = jax.random.uniform(jax.random.PRNGKey(100 + k), (n_envs, env.action_size), minval=-0.3, maxval=0.3)
        state = step(state, jnp.asarray(env.walkready_bias())[None, :] + a)
    jax.block_until_ready(state)  # the last step's result is unused: let it finish before the caller exits
    cases = {
        "obs": obs,
        "action": action,
        "state_quat": np.concatenate(quats).astype(np.float64),
        "state_gyro": np.concatenate(gyros).astype(np.float64),
        "state_time": np.concatenate(times).astype(np.float64),
        "state_obs": np.concatenate(obs_env).astype(np.float32),
    }
    meta = {"duration": str(float(ref.duration)), "observation": config.env.observation}
    save_file(cases, out_path, metadata=meta)
    return {k: list(v.shape) for k, v in cases.items()}


def write_observation_cases(reference_path: str, observation: str, out_path: str, n_envs: int = 6,
                            n_steps: int = 10, seed: int = 0, config: Config | None = None,
                            thesis_foot_frame: bool = False, derived: dict[str, str] | None = None) -> dict:
    """Simulated states of `observation` with their raw readings, for the Rust observation builder.

    `derived` ({state: path}, only with ComprehensiveState, which carries every component's inputs):
    the same simulated states observed by an env of each named state as well, each file with the same
    readings and that state's observation and spec (one simulation for all nine states).

    `config` is the resolved config (default: configs/default.toml, read here because this is a test
    helper); env.observation and env.thesis_foot_frame are overridden. Tensors, first two axes (step, env),
    step 0 = the RSI reset: `quat` (4), `gyro` (3), `time` (kick time), `joints` (12, canonical order),
    `cleat_forces` (n_substeps, 8: the raw forces filtered during the step; at reset the reset sample
    repeated, which leaves the filter at rest), all F64 from the env's float32; `obs` (n_obs) F32.
    Metadata: observation spec JSON, joint order, rates, duration. Returns the tensor shapes."""
    from jax_env.env.kick import KickEnv
    from jax_env.env.reference import load_reference

    # By default on the MuJoCo C backend: the observations are the env's whatever steps the physics.
    config = (load_default().replace(sim={"backend": "mujoco"}) if config is None else Config.of(config)).replace(
        env={"observation": observation, "thesis_foot_frame": bool(thesis_foot_frame)})
    ref = load_reference(reference_path)
    env = KickEnv(ref, config)
    reset = jax.jit(jax.vmap(env.reset))
    step = jax.jit(jax.vmap(env.step))
    state = reset(jax.random.split(jax.random.PRNGKey(seed), n_envs))
    bias = jnp.asarray(env.walkready_bias())[None, :]
    rows = {k: [] for k in ("quat", "gyro", "time", "joints", "cleat_forces", "obs")}
    zeros = np.zeros((n_envs, env.n_substeps, 8))
    derived = dict(derived or {})
    if derived and observation != "ComprehensiveState":
        raise InputError("derived observation cases need the ComprehensiveState simulation")
    others = {name: KickEnv(ref, config.replace(env={"observation": name})) for name in derived}
    other_rows = {name: [] for name in derived}
    observe_first = {n: jax.jit(jax.vmap(lambda d, p, i, e=e: e._observe(d, p, i, prev=None)[0]))
                     for n, e in others.items()}
    observe_next = {n: jax.jit(jax.vmap(lambda d, p, i, q, e=e: e._observe(d, p, i, prev=q)[0]))
                    for n, e in others.items()}
    progress_at = jax.jit(jax.vmap(lambda t: ref.at(t)["progress"]))
    prev_info = None
    for k in range(n_steps):
        d = state.pipeline_state
        # The env observed this state at the kick time of its step, with the previous step's info.
        progress = progress_at(state.info["time"] + state.info["ref_offset"])
        for name in derived:
            o = (observe_first[name](d, progress, state.info) if prev_info is None
                 else observe_next[name](d, progress, state.info, prev_info))
            other_rows[name].append(np.asarray(o))
        prev_info = state.info
        rows["quat"].append(np.asarray(d.qpos[:, 3:7]))
        rows["gyro"].append(np.asarray(d.qvel[:, 3:6]))
        rows["time"].append(np.asarray(state.info["time"] + state.info["ref_offset"]))
        rows["joints"].append(np.asarray(d.qpos[:, env._leg_qadr]))
        rows["cleat_forces"].append(np.asarray(state.info["cleat_forces"]) if env.observation.uses_pressure
                                    else zeros)
        rows["obs"].append(np.asarray(state.obs))
        a = jax.random.uniform(jax.random.PRNGKey(1000 + k), (n_envs, env.action_size), minval=-0.3, maxval=0.3)
        state = step(state, bias + a)
    cases = {k: np.stack(v).astype(np.float32 if k == "obs" else np.float64) for k, v in rows.items()}
    sim = config.sim
    meta = {
        "observation": json.dumps(env.observation_spec),
        "joint_order": json.dumps(list(env.joint_names)),
        "physics_hz": str(float(sim.physics_hz)),
        "control_hz": str(float(sim.control_hz)),
        "duration": str(float(ref.duration)),
    }
    save_file(cases, out_path, metadata=meta)
    for name, path in derived.items():
        mine = dict(cases, obs=np.stack(other_rows[name]).astype(np.float32))
        save_file(mine, path, metadata=dict(meta, observation=json.dumps(others[name].observation_spec)))
    return {k: list(v.shape) for k, v in cases.items()}


def play_observation_cases(states_path: str, reference_path: str, observation: str, out_path: str,
                           config: Config | None = None, thesis_foot_frame: bool = False) -> dict:
    """The env's observation of every control-step state that `orchestrator play --states` recorded
    (MuJoCo C in Rust), for the per-step parity test of the observations play builds.

    Each recorded state (qpos, qvel) is put into MJX (mjx.forward) and observed by the env itself
    (`observation` with its foot frames and foot velocities over consecutive states); the pressure
    component filters the cleat samples play recorded at the physics rate with the env's filter (the
    env's own contact forces need its stepped, warm-started solver state, which a single forward of a
    recorded state does not have; test_observations checks them against MuJoCo C's sensors).
    Tensors: `obs` (steps, n_obs) F32, the observation at the start of control step k. Metadata: the
    observation spec JSON, rates, duration. Returns the shapes."""
    from mujoco import mjx
    from safetensors.numpy import load_file

    from jax_env.env import observations
    from jax_env.env.kick import KickEnv
    from jax_env.env.reference import load_reference

    config = (load_default() if config is None else Config.of(config)).replace(
        env={"observation": observation, "thesis_foot_frame": bool(thesis_foot_frame)})
    ref = load_reference(reference_path)
    env = KickEnv(ref, config)
    st = load_file(states_path)
    qpos, qvel, times = st["qpos"], st["qvel"], st["time"]
    cleats, cleats_read = st["cleats"], st["cleats_read"]
    steps = cleats.shape[0]
    coeffs = env._pressure_coeffs

    @jax.jit
    def observe(q, v, progress, z, y, prev_pos, prev_rot, first):
        d = mjx.forward(env.mjx_model, mjx.make_data(env.mjx_model).replace(qpos=q, qvel=v))
        pos, rot, _ = env.feet(d)
        # At the first state the env has no previous foot poses (velocity 0): the current ones give 0.
        prev = {"foot_pos_prev": jnp.where(first, pos, prev_pos), "foot_rot_prev": jnp.where(first, rot, prev_rot)}
        o, _ = env._observe(d, progress, {"pressure_state": z, "pressure": y}, prev=prev)
        return o, pos, rot

    z, y = observations.filter_init(coeffs, jnp.asarray(cleats_read[0], jnp.float32))
    pos = jnp.zeros((2, 3), jnp.float32)
    rot = jnp.tile(jnp.eye(3, dtype=jnp.float32), (2, 1, 1))
    rows = []
    for k in range(steps):
        progress = ref.at(jnp.float32(times[k]))["progress"]
        o, pos, rot = observe(jnp.asarray(qpos[k], jnp.float32), jnp.asarray(qvel[k], jnp.float32),
                                       progress, z, y, pos, rot, k == 0)
        rows.append(np.asarray(o))
        for x in cleats[k]:
            z, y = observations.filter_step(coeffs, z, jnp.asarray(x, jnp.float32))
    cases = {"obs": np.stack(rows).astype(np.float32)}
    sim = config.sim
    meta = {
        "observation": json.dumps(env.observation_spec),
        "physics_hz": str(float(sim.physics_hz)),
        "control_hz": str(float(sim.control_hz)),
        "duration": str(float(ref.duration)),
    }
    save_file(cases, out_path, metadata=meta)
    return {k: list(v.shape) for k, v in cases.items()}
