"""The DeepKick kick environment (a brax Env): reset and step of the thesis's kick task over the physics
service (jax_env.env.physics: MJX or MuJoCo C), with its actions, observations, rewards, pushes,
perturbations and termination. The interface (state layout, metrics, info keys, RSI, pushes, perturbed
episodes) is docs/env.md; the episode as a contract is docs/contracts.md, "Episode"."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from jax_env.env import observations, physics, pushes, replay, rewards, scene, traced
from jax_env.env.actions import make_action
from jax_env.support.config import Config, ConfigError  # noqa: F401  (ConfigError re-exported)
from jax_env.support.errors import InputError
from jax_env.env.observations import ObsInputs, roll_pitch
from jax_env.env.reference import Reference

METRIC_NAMES = ("reward_joint_pos", "reward_joint_vel", "reward_end_effector", "reward_root",
                "reward_imitation", "reward_task", "ball_velocity", "ball_distance", "fallen", "nan", "time",
                "final_ball_distance", "fell", "stable_time_standing", "standing_ball_distance",
                "standing_goal_distance")
# A trunk angular velocity component above this [rad/s] counts as "not stable" (thesis: time to stability).
STABLE_THRESHOLD = 0.1
# How a step is judged "not stable": "abs" = some |w_i| above the threshold; "thesis" = the thesis code's
# signed comparison w_i > threshold (a fast negative rotation does not count).
STABLE_RULES = ("abs", "thesis")


def unstable(w, rule: str = "abs"):
    """Whether trunk angular velocities w (..., 3) [rad/s] count as "not stable" on a step (STABLE_RULES)."""
    if rule == "abs":
        return jnp.any(jnp.abs(w) > STABLE_THRESHOLD, axis=-1)
    if rule == "thesis":
        return jnp.any(w > STABLE_THRESHOLD, axis=-1)
    raise InputError(f"stable_rule must be one of {', '.join(STABLE_RULES)}, got {rule!r}")

# The push test's window and modes (jax_env.env.pushes), under the names the env's users know.
PUSH_WINDOW_S = pushes.WINDOW_S
PUSH_MODES = pushes.MODES

# Thesis: with RSI after t_k the ball starts this far ahead in x ("the ball distance of the reference kick").
RSI_BALL_OFFSET = 0.25



def _push_on(info: dict):
    """Whether the push scheduled in `info` acts on the policy step that starts there (KickEnv.push_active)."""
    return pushes.acts(info["time"] + info["ref_offset"], info["push_time"])


class KickEnv(Env):
    """See the module docstring for the interface."""

    def __init__(self, reference: Reference, config: Config | Mapping[str, Any]):
        config = Config.of(config)
        sim, envc = config.sim, config.env
        self._reward_cfg = config.reward
        self.reference = reference
        self.config = config

        physics_hz, control_hz = sim.physics_hz, sim.control_hz
        if physics_hz <= 0 or control_hz <= 0 or physics_hz % control_hz:
            raise ConfigError(f"sim.physics_hz ({physics_hz}) must be a positive multiple of "
                              f"sim.control_hz ({control_hz})")
        self.n_substeps = sim.n_substeps
        self._dt = 1.0 / control_hz
        self.horizon_s = sim.horizon_s
        self._episode_length = int(round(self.horizon_s * control_hz))
        self.rsi = envc.rsi
        self.early_termination = envc.early_termination
        self.thesis_rsi_clock = envc.thesis_rsi_clock
        # Training pushes (reset draws one per episode; eval_reset none).
        self.train_push_force = envc.push_force
        self.train_push_mode = envc.push_mode
        if not (math.isfinite(self.train_push_force) and self.train_push_force >= 0.0):
            raise ConfigError(f"env.push_force must be a force >= 0 [N], got {self.train_push_force}")
        # Perturbed episodes ([perturb], see "Perturbations"): the step carries their latency and noise
        # only where some episodes are perturbed, so the thesis's programs stay as they were.
        self.perturb = config.perturb
        for key in ("ball_offset_m", "obs_noise", "latency", "push_force"):
            v = getattr(self.perturb, key)
            if not (math.isfinite(v) and v >= 0.0) or (key == "latency" and v > 1.0):
                raise ConfigError(f"perturb.{key} = {v} is out of range")
        self.perturbable = bool(self.perturb.evaluation or self.perturb.training)
        self.action_type = envc.action
        self.thesis_foot_frame = envc.thesis_foot_frame
        self.observation = observations.build(envc.observation, thesis_foot_frame=self.thesis_foot_frame)
        # An asymmetric actor-critic: the value network also sees the simulator's state (observations.PRIVILEGED),
        # appended after the policy's observation; the policy network reads only the first
        # policy_observation_size values (jax_env.policy.networks).
        self.privileged_critic = config.ppo.critic_obs == "privileged"

        self.mj_model = scene.build_model(sim)
        m = self.mj_model
        if m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:  # MJX's substep integrates as Euler does
            raise ConfigError(f"the env steps with the Euler integrator; the scene has {m.opt.integrator}")
        # The physics is the one thing the backends differ in (jax_env.env.physics); the scene's opt holds
        # the backend's solver (sim.solver).
        try:
            self.physics = physics.make_physics(m, sim.backend, self.n_substeps)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self._mjx_model = None
        self._init_observation_inputs(m, physics_hz)

        names = reference.joint_order
        leg_acts = [m.actuator(i).name for i in range(12)]
        if sorted(names) != sorted(leg_acts):
            raise ConfigError(f"reference joint_order {list(names)} does not name the scene's leg joints "
                              f"{leg_acts}")
        self.joint_names = tuple(names)
        jids = [m.joint(n).id for n in names]
        self._leg_qadr = jnp.asarray([m.jnt_qposadr[j] for j in jids])
        self._leg_dadr = jnp.asarray([m.jnt_dofadr[j] for j in jids])
        self._leg_act = jnp.asarray([m.actuator(n).id for n in names])
        fixed = list(scene.FIXED_TARGETS)
        self._fixed_qadr = jnp.asarray([m.jnt_qposadr[m.joint(n).id] for n in fixed])
        self._fixed_act = jnp.asarray([m.actuator(n).id for n in fixed])
        self._fixed_q = jnp.asarray([scene.FIXED_TARGETS[n] for n in fixed], jnp.float32)
        ball_j = m.joint(scene.BALL_BODY)
        self._ball_qadr = int(m.jnt_qposadr[ball_j.id])
        self._ball_dadr = int(m.jnt_dofadr[ball_j.id])
        self._site_l = m.site("l_sole").id
        self._site_r = m.site("r_sole").id
        self._site_head = m.site(scene.HEAD_SITE).id
        try:
            self.action = make_action(self.action_type, m, names, config, reference)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.action_space_low = self.action.low
        self.action_space_high = self.action.high
        # Samples RSI may start from: all but the last (thesis: U(0, duration - 0.01)).
        self._rsi_times = jnp.asarray(np.asarray(reference.time)[:-1], jnp.float32)
        self._reset_table = None  # see precompute_resets
        self._step_jaxprs: dict = {}  # the traced step (see step)
        self._ball_start = jnp.asarray(reference.ball_start, jnp.float32)
        # The kick direction in the world (the robot starts facing +x): the progress reward's goal.
        d = float(config.kick.direction)
        self._goal = jnp.asarray([math.cos(d), math.sin(d)], jnp.float32)
        # Where RSI after t_k puts the ball: "replay" (default) = the ball state of the demonstration
        # replayed through this scene (MuJoCo C, once here), "thesis" = at rest RSI_BALL_OFFSET ahead.
        self.rsi_ball = envc.rsi_ball
        T = reference.num_samples
        ball_qpos = np.tile(np.r_[np.asarray(reference.ball_start), 1.0, 0, 0, 0], (T, 1))
        ball_qvel = np.zeros((T, 6))
        after = np.asarray(reference.time) > reference.t_kick
        if self.rsi_ball == "replay":
            self.demo_replay = replay.replay_demonstration(m, reference, self.n_substeps, control_hz)
            ball_qpos[after] = self.demo_replay["ball_qpos"][after]
            ball_qvel[after] = self.demo_replay["ball_qvel"][after]
        else:
            self.demo_replay = None
            ball_qpos[after, 0] += RSI_BALL_OFFSET
        self._rsi_ball_qpos = jnp.asarray(ball_qpos, jnp.float32)
        self._rsi_ball_qvel = jnp.asarray(ball_qvel, jnp.float32)

    # ----- brax Env properties -----
    @property
    def observation_size(self) -> int:
        """The length of State.obs: the policy's observation, then the privileged critic's inputs."""
        return self.observation.size + (observations.PRIVILEGED_SIZE if self.privileged_critic else 0)

    @property
    def policy_observation_size(self) -> int:
        """How many of State.obs's values the policy reads (the first ones): the state's size."""
        return self.observation.size

    @property
    def action_size(self) -> int:
        return self.action.size

    @property
    def backend(self) -> str:
        """The physics backend, "mjx" or "mujoco" (config sim.backend)."""
        return self.physics.name

    @property
    def mjx_model(self):
        """The scene's mjx.Model (built on first use; the MJX backend steps it)."""
        if isinstance(self.physics, physics.MjxPhysics):
            return self.physics.model
        if self._mjx_model is None:
            self._mjx_model = mjx.put_model(self.mj_model)
        return self._mjx_model

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def episode_length(self) -> int:
        return self._episode_length

    @property
    def joint_order(self) -> tuple[str, ...]:
        return self.joint_names

    @property
    def observation_spec(self) -> dict:
        return self.observation.spec()

    def walkready_bias(self) -> np.ndarray:
        return self.action.walkready_bias(self.reference.walkready)

    def reference_action(self, t):
        """Action commanding the reference joint targets at kick time t (zero for the residual action)."""
        q = self.reference.at(t)["joint_pos"]
        return self.action.from_targets(q, reference=q)

    def targets(self, state: State, action: jax.Array):
        """The 12 leg-joint targets `action` commands from `state` (the env's action mapping; the previous
        targets, kept by the Cartesian action when its IK fails, are the current ctrl; the residual action
        adds to the reference of the next control instant, the kick time at the end of this step)."""
        previous = state.pipeline_state.ctrl[self._leg_act]
        ref_next = None
        if self.action.needs_reference:
            ref_next = self.reference.at(state.info["time"] + state.info["ref_offset"] + self._dt)["joint_pos"]
        return self.action.to_targets(action, previous, ref_next)

    def demo_action(self, state: State):
        """Action replaying the demonstration from `state` (reference targets at the next control instant)."""
        return self.reference_action(state.info["time"] + state.info["ref_offset"] + self._dt)

    # ----- reset -----
    def reset(self, rng: jax.Array) -> State:
        state = self._draw_push(self._reset(rng), rng)
        if self.perturb.training:
            state = self._perturbed(state, rng, push=False)
        return state

    def _reset(self, rng: jax.Array) -> State:
        rng, key = jax.random.split(rng)
        if self.rsi:
            idx = jax.random.randint(key, (), 0, self._rsi_times.shape[0])
            if self._reset_table is not None:
                return self._reset_from_table(idx + 1, rng)
            start = self._rsi_times[idx]
        else:
            if self._reset_table is not None:
                return self._reset_from_table(0, rng)
            start = jnp.float32(0.0)
        return self._reset_at(rng, start)

    def _draw_push(self, state: State, rng: jax.Array) -> State:
        """The training push of a new episode (env.push_force > 0): force U(0, push_force) in a direction
        U(-pi, pi), starting at a kick time drawn uniformly between the episode's start (RSI) and the
        kick's end (an episode that starts after the kick is pushed at once), from its own stream of
        `rng` (so the reset itself draws what it drew without pushes). Every episode is pushed."""
        if self.train_push_force <= 0.0:
            return state
        k_f, k_t, k_d = jax.random.split(jax.random.fold_in(rng, 0x9E57), 3)
        f = jax.random.uniform(k_f, (), minval=0.0, maxval=self.train_push_force)
        start = state.info["time"] + state.info["ref_offset"]
        end = jnp.maximum(jnp.float32(self.reference.duration), start)
        t = start + jax.random.uniform(k_t, (), minval=0.0, maxval=1.0) * (end - start)
        th = jax.random.uniform(k_d, (), minval=-math.pi, maxval=math.pi)
        force = f * jnp.stack([jnp.cos(th), jnp.sin(th), jnp.zeros_like(th)])
        return self.with_push(state, t, force, self.train_push_mode == "window")

    def eval_reset(self, rng: jax.Array) -> State:
        if self._reset_table is not None:
            return self._reset_from_table(0, rng)
        return self._reset_at(rng, jnp.float32(0.0))

    def perturbed_reset(self, rng: jax.Array) -> State:
        """A perturbed episode from kick time 0 (see "Perturbations"); needs env.perturbable."""
        return self._perturbed(self.eval_reset(rng), rng, push=True)

    def _perturbed(self, state: State, rng: jax.Array, push: bool) -> State:
        """`state` (a reset) with the [perturb] draws of `rng`'s own stream: ball offset, latency, noise
        and (push) the thesis push."""
        if not self.perturbable:
            raise InputError("perturbed episodes need an env made with perturb.evaluation or perturb.training")
        p = self.perturb
        k_dir, k_rad, k_lat, k_f, k_t, k_pd = jax.random.split(jax.random.fold_in(rng, 0x7E27), 6)
        th = jax.random.uniform(k_dir, (), minval=-math.pi, maxval=math.pi)
        # Uniform over the disc: radius ~ r sqrt(U).
        rad = p.ball_offset_m * jnp.sqrt(jax.random.uniform(k_rad, ()))
        offset = (rad * jnp.stack([jnp.cos(th), jnp.sin(th)])).astype(jnp.float32)
        data = state.pipeline_state
        a = self._ball_qadr
        # Both backends' steps start from qpos (mj_step / mjx.step run the forward pass first).
        data = data.replace(qpos=data.qpos.at[a:a + 2].add(offset))
        info = dict(state.info)
        info["ball_start_xy"] = state.info["ball_start_xy"] + offset
        info["ball_prev_xy"] = state.info["ball_prev_xy"] + offset
        info["latency"] = jax.random.bernoulli(k_lat, p.latency).astype(jnp.float32)
        info["obs_noise"] = jnp.float32(p.obs_noise)
        obs, info["rng"] = self._noisy(state.obs, info)
        state = state.replace(pipeline_state=data, obs=obs, info=info)
        if push and p.push_force > 0.0:
            f = jax.random.uniform(k_f, (), minval=0.0, maxval=p.push_force)
            t = jax.random.uniform(k_t, (), minval=0.0, maxval=float(self.reference.duration))
            d = jax.random.uniform(k_pd, (), minval=-math.pi, maxval=math.pi)
            force = f * jnp.stack([jnp.cos(d), jnp.sin(d), jnp.zeros_like(d)])
            state = self.with_push(state, t, force, False)
        return state

    def _noisy(self, obs, info: dict):
        """(obs with the episode's sensor noise on every component but the phase, the advanced key)."""
        rng, key = jax.random.split(info["rng"])
        noise = info["obs_noise"] * jax.random.normal(key, obs.shape, jnp.float32) * self._noise_mask
        return obs + noise, rng

    @property
    def has_reset_table(self) -> bool:
        """Whether precompute_resets has run (resets gather from its table)."""
        return self._reset_table is not None

    def precompute_resets(self) -> None:
        """Compute the initial state of kick time 0 and of every RSI start sample once, so that `reset`
        and `eval_reset` become a gather from this table instead of an `mjx.forward`.

        Every reset state is a function of its start sample alone (the key only goes into info["rng"]),
        so a table holds them all. Training resets finished envs inside the jitted epoch: without the
        table every such step runs a batched forward pass, and the training epoch's and the evaluation's
        XLA programs hold a second copy of the collision and constraint code; with it their compile time
        halves (BENCHMARKS.md). The table is small (one state per reference sample, 67 KB each) and is
        embedded in the compiled programs as a constant.

        The forward passes run in MuJoCo C (`mj_forward`, float64; with put_data 11 ms a sample) and enter
        MJX through `mjx.put_data`: an `mjx.forward` of the table was an XLA program of its own, about
        21 s of compile on a 2-core CPU in every process that trained (the whole table now takes 2.5 s).
        The fields agree with MJX's forward pass to float32 precision, except that put_data lists only
        the contacts MuJoCo C keeps (distance below margin) in its own order, with their constraint rows:
        an episode's first substep solves on those (the same constraints; the step computes its own from
        the first substep on, see _substeps). The values are deterministic, so the programs that embed
        the table keep their persistent-cache keys from run to run.
        """
        times = np.concatenate([np.zeros((1,), np.float32), np.asarray(self._rsi_times)])
        keys = np.asarray(jax.random.split(jax.random.PRNGKey(0), times.shape[0]))
        try:
            # On the CPU also where an accelerator is the default: the table's bits are the constants of
            # the programs that embed it, so they must not depend on a GPU's rounding from run to run.
            device = jax.devices("cpu")[0]
        except RuntimeError:  # an accelerator-only jax build
            device = jax.devices()[0]
        with jax.default_device(device):
            qpos, qvel, ctrl = (np.asarray(x, np.float64) for x in jax.jit(jax.vmap(self._start_pose))(times))
            m = self.physics.mj_model
            d = mujoco.MjData(m)
            datas = []
            try:
                for i in range(times.shape[0]):
                    mujoco.mj_resetData(m, d)
                    d.qpos[:], d.qvel[:], d.ctrl[:] = qpos[i], qvel[i], ctrl[i]
                    mujoco.mj_forward(m, d)
                    datas.append(jax.tree_util.tree_map(np.asarray, self.physics.from_mj_data(d, device=device)))
            except ValueError:
                # put_data refuses more MuJoCo C contacts of one kind than MJX has slots for (a scene
                # other than the default one): the forward passes in MJX then, compiled as before.
                table = jax.jit(jax.vmap(self._reset_at))(keys, times)
            else:
                data = jax.tree_util.tree_map(lambda *x: np.stack(x), *datas)
                table = jax.jit(jax.vmap(self._state_from_data))(keys, times, data)
            self._reset_table = jax.tree_util.tree_map(np.asarray, table)

    def _reset_from_table(self, index, rng) -> State:
        state = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[index], self._reset_table)
        info = dict(state.info)
        info["rng"] = rng
        return state.replace(info=info)

    def reset_at(self, rng: jax.Array, start_time) -> State:
        """Reset at an explicit kick time (no random draw); for tests and evaluation."""
        return self._reset_at(rng, jnp.asarray(start_time, jnp.float32))

    def _reset_at(self, rng, start):
        qpos, qvel, ctrl = self._start_pose(start)
        return self._state_from_data(rng, start, self.physics.forward(qpos, qvel, ctrl))

    def _start_pose(self, start):
        """(qpos, qvel, ctrl) of a reset at kick time `start`: trunk and leg joints on the reference, the
        fixed joints on their targets, the ball as RSI places it (see "Ball under RSI")."""
        ref = self.reference.at(start)
        m = self.mj_model
        qpos = jnp.asarray(m.qpos0, jnp.float32)
        qpos = qpos.at[0:3].set(ref["trunk_pos"]).at[3:7].set(ref["trunk_quat"])
        qpos = qpos.at[self._leg_qadr].set(ref["joint_pos"]).at[self._fixed_qadr].set(self._fixed_q)
        k = jnp.clip(jnp.searchsorted(self.reference.time, start + 1e-4, side="right") - 1,
                     0, self.reference.num_samples - 1)
        a, v = self._ball_qadr, self._ball_dadr
        qpos = qpos.at[a:a + 7].set(self._rsi_ball_qpos[k])
        qvel = jnp.zeros(m.nv, jnp.float32).at[v:v + 6].set(self._rsi_ball_qvel[k])
        ctrl = jnp.zeros(m.nu, jnp.float32)
        ctrl = ctrl.at[self._leg_act].set(ref["joint_pos"]).at[self._fixed_act].set(self._fixed_q)
        return qpos, qvel, ctrl

    def _state_from_data(self, rng, start, data) -> State:
        """The reset State at kick time `start` from `data`, the forward pass of its _start_pose."""
        qpos = data.qpos
        ball = qpos[self._ball_qadr:self._ball_qadr + 3]
        ref = self.reference.at(start)
        clock = jnp.where(self.thesis_rsi_clock, 0.0, start).astype(jnp.float32)
        info = {
            "rng": rng,
            "time": clock,
            "ref_offset": (start - clock).astype(jnp.float32),
            "start_time": start,
            "start_trunk_z": qpos[2],
            "ball_start_xy": self._ball_start[:2],
            "ball_prev_xy": ball[:2],
            "fallen": jnp.float32(0.0),
            "unstable_time": clock,
            "timeout": jnp.float32(0.0),
            "push_time": jnp.float32(0.0),
            "push_force": jnp.zeros(3, jnp.float32),
            "push_every_substep": jnp.float32(1.0),
        }
        if self.perturbable:  # a nominal episode of a perturbable env (see _perturbed)
            info.update(latency=jnp.float32(0.0), obs_noise=jnp.float32(0.0),
                        prev_targets=data.ctrl[self._leg_act].astype(jnp.float32))
        obs, info = self._observe(data, ref["progress"], info, prev=None)
        metrics = {k: jnp.float32(0.0) for k in METRIC_NAMES}
        metrics["time"] = clock
        return State(pipeline_state=data, obs=obs, reward=jnp.float32(0.0), done=jnp.float32(0.0),
                     metrics=metrics, info=info)

    # ----- pushes -----
    def with_push(self, state: State, time, force, every_substep=True) -> State:
        """`state` with a push scheduled: `force` (3,) [N, world frame] on the trunk's centre of mass during
        the PUSH_WINDOW_S from kick time `time` [s], on every physics substep (every_substep true) or on the
        first substep of each policy step only (the thesis code's push)."""
        info = dict(state.info)
        info["push_time"] = jnp.asarray(time, jnp.float32)
        info["push_force"] = jnp.asarray(force, jnp.float32).reshape(3)
        info["push_every_substep"] = jnp.asarray(every_substep, jnp.float32)
        return state.replace(info=info)

    def push_active(self, state: State):
        """Whether the scheduled push acts on the policy step that starts at `state` (its start kick time
        inside [push_time, push_time + PUSH_WINDOW_S))."""
        return _push_on(state.info)

    # ----- step -----
    def step(self, state: State, action: jax.Array) -> State:
        """One policy step: the action's servo targets, n_substeps physics steps, reward, termination,
        metrics and the next observation.

        With the reset table (training and the evaluations), the step is traced once per env and input
        shape and replayed from its jaxpr in every program that holds it (jax_env.env.traced): tracing it is
        about 7 s of Python on a 2-core CPU, once for the evaluation rollout and once more for the
        training epoch. Only the env's own info keys go in; the wrappers' bookkeeping keys pass by."""
        if self._reset_table is None:
            return self._step(state, action)
        own = self._reset_table.info.keys()
        inner = state.replace(info={k: state.info[k] for k in own}, metrics={})
        out = traced.replay(self._step_jaxprs, self._step, inner, action)
        info = dict(state.info)
        info.update(out.info)
        return out.replace(info=info)

    def _step(self, state: State, action: jax.Array) -> State:
        data0 = state.pipeline_state
        targets = self.targets(state, action)
        applied = targets
        if self.perturbable:
            # One-step latency: the servos get the previous step's targets.
            applied = jnp.where(state.info["latency"] > 0, state.info["prev_targets"], targets)
        data = data0.replace(ctrl=data0.ctrl.at[self._leg_act].set(applied))

        force = state.info["push_force"] * self.push_active(state).astype(jnp.float32)
        data, obs_state = self._substeps(data, state.info, force)

        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        data = jax.tree.map(lambda new, old: jnp.where(finite, new, old), data, data0)
        obs_state = {k: jnp.where(finite, v, state.info[k]) for k, v in obs_state.items()}

        info = dict(state.info)
        info.update(obs_state)
        t = state.info["time"] + self._dt
        ref = self.reference.at(t + state.info["ref_offset"])

        q = data.qpos[self._leg_qadr]
        qd = data.qvel[self._leg_dadr]
        feet = jnp.stack([data.site_xpos[self._site_l], data.site_xpos[self._site_r]])
        feet_ref = jnp.stack([ref["left_sole_pos"], ref["right_sole_pos"]])
        terms = rewards.imitation(self._reward_cfg, q, ref["joint_pos"], qd, ref["joint_vel"],
                                  feet, feet_ref, data.qpos[0:3], ref["trunk_pos"])
        a = self._ball_qadr
        ball_xy = data.qpos[a:a + 2]
        velocity = (ball_xy - state.info["ball_prev_xy"]) / self._dt
        speed = jnp.linalg.norm(velocity)
        r_task = rewards.task(self._reward_cfg, velocity, self._goal, t, self.reference.t_kick)

        roll, pitch = roll_pitch(data.qpos[3:7])
        tilted = (jnp.abs(roll) > 0.5 * math.pi) | (jnp.abs(pitch) > 0.5 * math.pi)
        head_low = data.site_xpos[self._site_head, 2] < state.info["start_trunk_z"]
        fallen = (tilted | head_low).astype(jnp.float32)
        terminate = (fallen > 0) & self.early_termination
        nan = (~finite).astype(jnp.float32)
        timeout = t >= self.horizon_s - 1e-4
        done = (terminate | (nan > 0) | timeout).astype(jnp.float32)
        reward = jnp.where(terminate | (nan > 0), 0.0,
                           rewards.total(self._reward_cfg, terms["reward_imitation"], r_task, t,
                                         self.reference.t_kick))

        info["time"] = t
        info["ball_prev_xy"] = ball_xy
        info["fallen"] = jnp.maximum(state.info["fallen"], fallen)
        # The episode ends by the clock, not by a fall or NaN physics (a truncation for PPO's targets).
        info["timeout"] = (timeout & ~terminate & (nan == 0)).astype(jnp.float32)
        info["unstable_time"] = jnp.where(unstable(data.qvel[3:6]), t, state.info["unstable_time"]).astype(jnp.float32)
        travel = ball_xy - state.info["ball_start_xy"]
        distance = jnp.linalg.norm(travel)
        # Towards the goal, less across it: the progress task's geometry (lateral weight 1).
        along = travel @ self._goal
        across = self._goal[0] * travel[1] - self._goal[1] * travel[0]
        ends = done > 0
        metrics = dict(terms)
        metrics.update({
            "reward_task": r_task,
            "ball_velocity": speed,
            "ball_distance": distance,
            "fallen": fallen,
            "nan": nan,
            "time": t,
            "final_ball_distance": jnp.where(ends, distance, 0.0),
            "fell": jnp.where(ends, info["fallen"], 0.0),
            "stable_time_standing": jnp.where(ends & (info["fallen"] == 0), info["unstable_time"], 0.0),
            # The kick the robot survives: the ball distance of an episode that ended standing, else 0.
            "standing_ball_distance": jnp.where(ends & (info["fallen"] == 0), distance, 0.0),
            # The same kick scored by where it goes (train.export_score = "goal").
            "standing_goal_distance": jnp.where(ends & (info["fallen"] == 0), along - jnp.abs(across), 0.0),
        })
        metrics = {k: jnp.asarray(metrics[k], jnp.float32) for k in METRIC_NAMES}
        obs, info = self._observe(data, ref["progress"], info, prev=state.info)
        if self.perturbable:
            info["prev_targets"] = targets
            obs, info["rng"] = self._noisy(obs, info)
        return state.replace(pipeline_state=data, obs=obs, reward=reward.astype(jnp.float32), done=done,
                             metrics=metrics, info=info)

    # ----- observation -----
    def _init_observation_inputs(self, m: mujoco.MjModel, physics_hz: int):
        """Static indices and constants the observation components read (foot frames, cleat contacts)."""
        self._sole_sites = np.asarray([m.site(n).id for n in scene.SOLE_SITES])
        # The soles are fused into the foot links: the site's body frame is the ankle-roll link (l_foot,
        # r_foot) origin, the frame the thesis read by mistake (env.thesis_foot_frame).
        self._foot_bodies = np.asarray([m.site_bodyid[i] for i in self._sole_sites])
        # Sensor noise of perturbed episodes acts on every component but the phase (a clock, not a sensor).
        # The privileged critic's inputs are the simulator's truth: no noise either.
        mask = np.zeros(self.observation_size, np.float32)
        mask[:self.observation.size] = 1.0
        mask[self.observation.layout().get("phase", slice(0, 0))] = 0.0
        self._noise_mask = jnp.asarray(mask)
        # The pressure readings are the normal forces of the cleat-sphere / floor contacts (the physics
        # service's raw_pressure: the scene's `<cleat>_force` sensors, or the same from MJX's contacts).
        self._pressure_coeffs = observations.butterworth_lowpass_1(observations.PRESSURE_CUTOFF_HZ,
                                                                   float(physics_hz))

    def _feet(self, data):
        """Sole positions (2, 3) and orientations (2, 3, 3) in the trunk frame (left, right), and the
        positions foot_pose reports (the soles, or the ankles with env.thesis_foot_frame)."""
        p0, q0 = data.qpos[0:3], data.qpos[3:7]
        pos, rot = observations.relative_pose(p0, q0, data.site_xpos[self._sole_sites],
                                              data.site_xmat[self._sole_sites])
        shown = pos
        if self.observation.ankle_frame:
            shown = (data.xpos[self._foot_bodies] - p0) @ observations.quat_to_mat(q0)
        return pos, rot, shown

    def _observe(self, data, progress, info: dict, prev: dict | None):
        """(observation, info with the observation's state updated). `prev` is the info of the previous
        policy step, None at reset (foot velocities 0). The pressure state is updated by step's substeps."""
        obs = self.observation
        info = dict(info)
        extra = {}
        if obs.uses_feet:
            pos, rot, shown = self._feet(data)
            extra.update(foot_pos=shown, foot_rot=rot)
            if obs.uses_foot_velocity:
                if prev is None:
                    lin = ang = jnp.zeros((2, 3), jnp.float32)
                else:
                    lin, ang = observations.foot_velocities(prev["foot_pos_prev"], prev["foot_rot_prev"],
                                                            pos, rot, self._dt)
                extra.update(foot_lin_vel=lin, foot_ang_vel=ang)
                info["foot_pos_prev"], info["foot_rot_prev"] = pos, rot
        if obs.uses_pressure:
            if prev is None:  # reset: the filter rests on the first raw sample (scipy's lfilter_zi * x0)
                x = self.physics.raw_pressure(data)
                info["pressure_state"], info["pressure"] = observations.filter_init(self._pressure_coeffs, x)
                info["cleat_forces"] = jnp.tile(x, (self.n_substeps, 1))
            extra["pressure"] = info["pressure"]
        # Free-joint angular velocity is expressed in the trunk frame, as the IMU gyro reads it.
        inp = ObsInputs(progress=progress, trunk_quat=data.qpos[3:7], gyro=data.qvel[3:6], **extra)
        if not self.privileged_critic:
            return obs(inp), info
        return jnp.concatenate([obs(inp), self._privileged(data, info)]), info

    def _privileged(self, data, info: dict):
        """The privileged critic's inputs (observations.PRIVILEGED) of a state; `info` is the new state's."""
        a, d = self._ball_qadr, self._ball_dadr
        ball = data.qpos[a:a + 3]
        push = info["push_force"] * _push_on(info).astype(jnp.float32)
        latency = info.get("latency", jnp.float32(0.0))
        parts = [data.qpos[2:3], data.qpos[3:7], data.qvel[0:3], data.qvel[3:6],
                 data.qpos[self._leg_qadr], data.qvel[self._leg_dadr],
                 ball - data.qpos[0:3], data.qvel[d:d + 3], ball[:2] - info["ball_start_xy"],
                 jnp.reshape(info["time"] + info["ref_offset"], (1,)), jnp.reshape(info["fallen"], (1,)),
                 push, jnp.reshape(latency, (1,))]
        return jnp.concatenate([jnp.asarray(x, jnp.float32).reshape(-1) for x in parts])

    def _substeps(self, data, info: dict, force):
        """The physics substeps of one policy step (the backend's, jax_env.env.physics), with `force` (3,) on
        the trunk (on the first substep only unless info's push_every_substep); with pressure the cleat
        forces of every substep's solve go through the filter, substep by substep."""
        pressure = self.observation.uses_pressure
        data, raw = self.physics.step(data, force, info["push_every_substep"], pressure)
        if not pressure:
            return data, {}
        coeffs = self._pressure_coeffs

        def filtered(carry, x):
            z, _y = carry
            z, y = observations.filter_step(coeffs, z, x)
            return (z, y), None

        (z, y), _ = jax.lax.scan(filtered, (info["pressure_state"], info["pressure"]), raw)
        return data, {"pressure_state": z, "pressure": y, "cleat_forces": raw}
