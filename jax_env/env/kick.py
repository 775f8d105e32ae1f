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

from jax_env.env import metrics, observations, perturbations, physics, pushes, resets, rewards, scene, traced
from jax_env.env.actions import make_action
from jax_env.env.metrics import unstable
from jax_env.support.config import Config, ConfigError  # noqa: F401  (ConfigError re-exported)
from jax_env.support.errors import InputError
from jax_env.env.observations import ObsInputs
from jax_env.env.reference import Reference


def _push_on(info: dict):
    """Whether the push scheduled in `info` acts on the policy step that starts there (KickEnv.push_active)."""
    return pushes.acts(info["time"] + info["ref_offset"], info["push_time"])


def _check(config: Config) -> None:
    """What the env refuses in a config that the config's types allow."""
    sim = config.sim
    if sim.physics_hz <= 0 or sim.control_hz <= 0 or sim.physics_hz % sim.control_hz:
        raise ConfigError(f"sim.physics_hz ({sim.physics_hz}) must be a positive multiple of "
                          f"sim.control_hz ({sim.control_hz})")
    f = config.env.push_force
    if not (math.isfinite(f) and f >= 0.0):
        raise ConfigError(f"env.push_force must be a force >= 0 [N], got {f}")
    for key in ("ball_offset_m", "obs_noise", "latency", "push_force"):
        v = getattr(config.perturb, key)
        if not (math.isfinite(v) and v >= 0.0) or (key == "latency" and v > 1.0):
            raise ConfigError(f"perturb.{key} = {v} is out of range")


class KickEnv(Env):
    """See the module docstring for the interface."""

    def __init__(self, reference: Reference, config: Config | Mapping[str, Any]):
        config = Config.of(config)
        sim, envc = config.sim, config.env
        self._reward_cfg = config.reward
        self.reference = reference
        self.config = config

        _check(config)
        physics_hz, control_hz = sim.physics_hz, sim.control_hz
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
        # Perturbed episodes ([perturb], see "Perturbations"): the step carries their latency and noise
        # only where some episodes are perturbed, so the thesis's programs stay as they were.
        self.perturb = config.perturb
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
        self.joint_names = tuple(names)
        self._index_scene(m, names)
        try:
            self.action = make_action(self.action_type, m, names, config, reference)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.action_space_low = self.action.low
        self.action_space_high = self.action.high
        # Samples RSI may start from: all but the last (thesis: U(0, duration - 0.01)).
        self.rsi_times = jnp.asarray(np.asarray(reference.time)[:-1], jnp.float32)
        self._reset_table = None  # see precompute_resets
        self._step_jaxprs: dict = {}  # the traced step (see step)
        self._ball_start = jnp.asarray(reference.ball_start, jnp.float32)
        # The kick direction in the world (the robot starts facing +x): the progress reward's goal.
        d = float(config.kick.direction)
        self._goal = jnp.asarray([math.cos(d), math.sin(d)], jnp.float32)
        # Where RSI after t_k puts the ball (env.rsi_ball, see "Ball under RSI").
        self.rsi_ball = envc.rsi_ball
        ball_qpos, ball_qvel, self.demo_replay = resets.rsi_ball_states(m, reference, self.rsi_ball,
                                                                         self.n_substeps, control_hz)
        self._rsi_ball_qpos = jnp.asarray(ball_qpos, jnp.float32)
        self._rsi_ball_qvel = jnp.asarray(ball_qvel, jnp.float32)

    def _index_scene(self, m: mujoco.MjModel, names) -> None:
        """The scene's addresses the step reads and writes; `names` = the reference's leg joint order."""
        leg_acts = [m.actuator(i).name for i in range(12)]
        if sorted(names) != sorted(leg_acts):
            raise ConfigError(f"reference joint_order {list(names)} does not name the scene's leg joints "
                              f"{leg_acts}")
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
        """The physics backend, "mjx", "mujoco" or "warp" (config sim.backend)."""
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
            idx = jax.random.randint(key, (), 0, self.rsi_times.shape[0])
            if self._reset_table is not None:
                return self._reset_from_table(idx + 1, rng)
            start = self.rsi_times[idx]
        else:
            if self._reset_table is not None:
                return self._reset_from_table(0, rng)
            start = jnp.float32(0.0)
        return self._reset_at(rng, start)

    def _draw_push(self, state: State, rng: jax.Array) -> State:
        """The training push of a new episode (env.push_force > 0), between the episode's start (RSI) and
        the kick's end (an episode that starts after the kick is pushed at once). Every episode is pushed."""
        if self.train_push_force <= 0.0:
            return state
        start = state.info["time"] + state.info["ref_offset"]
        end = jnp.maximum(jnp.float32(self.reference.duration), start)
        t, force = perturbations.training_push(rng, self.train_push_force, start, end)
        return self.with_push(state, t, force, self.train_push_mode == "window")

    def eval_reset(self, rng: jax.Array) -> State:
        if self._reset_table is not None:
            return self._reset_from_table(0, rng)
        return self._reset_at(rng, jnp.float32(0.0))

    def perturbed_reset(self, rng: jax.Array) -> State:
        """A perturbed episode from kick time 0 (see "Perturbations"); needs env.perturbable."""
        return self._perturbed(self.eval_reset(rng), rng, push=True)

    def _perturbed(self, state: State, rng: jax.Array, push: bool) -> State:
        """`state` (a reset) with the [perturb] draws of `rng` (jax_env.env.perturbations): ball offset,
        latency, noise and (push) the thesis push."""
        if not self.perturbable:
            raise InputError("perturbed episodes need an env made with perturb.evaluation or perturb.training")
        p = perturbations.draw(rng, self.perturb, float(self.reference.duration))
        data = state.pipeline_state
        a = self._ball_qadr
        # Both backends' steps start from qpos (mj_step / mjx.step run the forward pass first).
        data = data.replace(qpos=data.qpos.at[a:a + 2].add(p.ball_offset))
        info = dict(state.info)
        info["ball_start_xy"] = state.info["ball_start_xy"] + p.ball_offset
        info["ball_prev_xy"] = state.info["ball_prev_xy"] + p.ball_offset
        info["latency"] = p.latency
        info["obs_noise"] = jnp.float32(self.perturb.obs_noise)
        if self.perturb.randomizes_dynamics:
            info["dynamics"] = p.dynamics
        obs, info["rng"] = self._noisy(state.obs, info)
        state = state.replace(pipeline_state=data, obs=obs, info=info)
        if push and self.perturb.push_force > 0.0:
            state = self.with_push(state, p.push_time, p.push_force, False)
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
        and `eval_reset` become a gather from this table instead of a forward pass (jax_env.env.resets
        says why and how)."""
        self._reset_table = resets.reset_table(self)

    def _reset_from_table(self, index, rng) -> State:
        state = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[index], self._reset_table)
        info = dict(state.info)
        info["rng"] = rng
        return state.replace(info=info)

    def reset_at(self, rng: jax.Array, start_time) -> State:
        """Reset at an explicit kick time (no random draw); for tests and evaluation."""
        return self._reset_at(rng, jnp.asarray(start_time, jnp.float32))

    def _reset_at(self, rng, start):
        qpos, qvel, ctrl = self.start_pose(start)
        return self.state_from_data(rng, start, self.physics.forward(qpos, qvel, ctrl))

    def start_pose(self, start):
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

    def state_from_data(self, rng, start, data) -> State:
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
            if self.perturb.randomizes_dynamics:
                info["dynamics"] = jnp.ones(3, jnp.float32)
        obs, info = self._observe(data, ref["progress"], info, prev=None)
        return State(pipeline_state=data, obs=obs, reward=jnp.float32(0.0), done=jnp.float32(0.0),
                     metrics=metrics.zeros(clock), info=info)

    # ----- pushes -----
    def with_push(self, state: State, time, force, every_substep=True) -> State:
        """`state` with a push scheduled: `force` (3,) [N, world frame] on the trunk's centre of mass during
        the push window (pushes.WINDOW_S) from kick time `time` [s], on every physics substep
        (every_substep true) or on the first substep of each policy step only (the thesis code's push)."""
        info = dict(state.info)
        info["push_time"] = jnp.asarray(time, jnp.float32)
        info["push_force"] = jnp.asarray(force, jnp.float32).reshape(3)
        info["push_every_substep"] = jnp.asarray(every_substep, jnp.float32)
        return state.replace(info=info)

    def push_active(self, state: State):
        """Whether the scheduled push acts on the policy step that starts at `state` (jax_env.env.pushes)."""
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

        fallen = metrics.fallen(data.qpos[3:7], data.site_xpos[self._site_head, 2], state.info["start_trunk_z"])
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
        step_metrics = metrics.step_metrics(terms, r_task, speed, ball_xy - state.info["ball_start_xy"], self._goal,
                                            fallen, nan, t, done, info)
        obs, info = self._observe(data, ref["progress"], info, prev=state.info)
        if self.perturbable:
            info["prev_targets"] = targets
            obs, info["rng"] = self._noisy(obs, info)
        return state.replace(pipeline_state=data, obs=obs, reward=reward.astype(jnp.float32), done=done,
                             metrics=step_metrics, info=info)

    # ----- observation -----
    def _init_observation_inputs(self, m: mujoco.MjModel, physics_hz: int):
        """Static indices and constants the observation components read (foot frames, cleat contacts)."""
        self._sole_sites = np.asarray([m.site(n).id for n in scene.SOLE_SITES])
        # The soles are fused into the foot links: the site's body frame is the ankle-roll link (l_foot,
        # r_foot) origin, the frame the thesis read by mistake (env.thesis_foot_frame).
        self._foot_bodies = np.asarray([m.site_bodyid[i] for i in self._sole_sites])
        self._noise_mask = observations.noise_mask(self.observation, self.observation_size)
        # The pressure readings are the normal forces of the cleat-sphere / floor contacts (the physics
        # service's raw_pressure: the scene's `<cleat>_force` sensors, or the same from MJX's contacts).
        self._pressure_coeffs = observations.butterworth_lowpass_1(observations.PRESSURE_CUTOFF_HZ,
                                                                   float(physics_hz))

    def feet(self, data):
        """observations.feet of a state: soles (positions, orientations) and the positions foot_pose reports."""
        return observations.feet(data.qpos, data.site_xpos, data.site_xmat, data.xpos, self._sole_sites,
                                 self._foot_bodies, self.observation.ankle_frame)

    def _observe(self, data, progress, info: dict, prev: dict | None):
        """(observation, info with the observation's state updated). `prev` is the info of the previous
        policy step, None at reset (foot velocities 0). The pressure state is updated by step's substeps."""
        obs = self.observation
        info = dict(info)
        extra = {}
        if obs.uses_feet:
            pos, rot, shown = self.feet(data)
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
        push = info["push_force"] * _push_on(info).astype(jnp.float32)
        return observations.privileged(data.qpos, data.qvel, self._leg_qadr, self._leg_dadr, self._ball_qadr,
                                       self._ball_dadr, info["ball_start_xy"], info["time"] + info["ref_offset"],
                                       info["fallen"], push, info.get("latency", jnp.float32(0.0)))

    def _substeps(self, data, info: dict, force):
        """The physics substeps of one policy step (the backend's, jax_env.env.physics), with `force` (3,) on
        the trunk (on the first substep only unless info's push_every_substep); with pressure the cleat
        forces of every substep's solve go through the filter, substep by substep."""
        pressure = self.observation.uses_pressure
        data, raw = self.physics.step(data, force, info["push_every_substep"], pressure, info.get("dynamics"))
        if not pressure:
            return data, {}
        z, y = observations.filter_samples(self._pressure_coeffs, info["pressure_state"], info["pressure"], raw)
        return data, {"pressure_state": z, "pressure": y, "cleat_forces": raw}
