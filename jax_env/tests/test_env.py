"""Tests of the MJX kick scene and environment (run: .venv/bin/python -m pytest jax_env/tests -x -q).

The env's jitted reset/step are compiled once per session (about 1-2 min on 2 CPU cores; the persistent
compilation cache in .jax_cache makes reruns fast). The reference is the Rust kick engine's
target/test-data/ref/reference.safetensors (written by `orchestrator reference --out target/test-data/ref`,
which scripts/test runs).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from _common import REPO
from jax_env.env import actions, observations, reference, rewards, scene
from jax_env.support import xla_options
from jax_env.support.config import Config
from jax_env.env.kick import KickEnv
from jax_env.env.metrics import METRIC_NAMES


@pytest.fixture(scope="session")
def model(config):
    return scene.build_model(Config.from_dict(config).sim)


@pytest.fixture(scope="session")
def env(ref, config):
    cfg = dict(config)
    cfg["env"] = dict(config["env"], observation="GyroState")
    return KickEnv(ref, cfg)


@pytest.fixture(scope="module")
def comprehensive(ref, config):
    """An env of the observation state with every component (feet, foot velocities, pressure), its
    jitted reset_at and its jitted step."""
    cfg = dict(config)
    cfg["env"] = dict(config["env"], observation="ComprehensiveState")
    e = KickEnv(ref, cfg)
    return e, jax.jit(e.reset_at), jax.jit(e.step)


@pytest.fixture(scope="session")
def fns(env):
    return {"reset_at": jax.jit(env.reset_at), "reset": jax.jit(env.reset), "step": jax.jit(env.step)}


# ---------------------------------------------------------------- scene


def test_scene_file_is_up_to_date():
    written = scene.SCENE_PATH.read_text()
    assert written == scene.scene_xml(), (
        "assets/wolfgang/scene.xml is stale: run python -m jax_env.env.scene --write assets/wolfgang/scene.xml")
    m = mujoco.MjModel.from_xml_path(str(scene.SCENE_PATH))
    ref_m = scene.build_model()
    assert (m.nq, m.nv, m.nu, m.ngeom, m.nsite, m.nsensor) == (
        ref_m.nq, ref_m.nv, ref_m.nu, ref_m.ngeom, ref_m.nsite, ref_m.nsensor)


def test_ball_mass_and_inertia(model):
    b = model.body(scene.BALL_BODY)
    assert b.mass[0] == pytest.approx(0.25)
    shell = 2.0 / 3.0 * 0.25 * 0.07**2
    np.testing.assert_allclose(b.inertia, [shell] * 3, rtol=1e-6)
    np.testing.assert_allclose(b.ipos, 0.0, atol=1e-12)
    g = model.geom(scene.BALL_BODY)
    assert g.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE and g.size[0] == pytest.approx(0.07)
    assert g.condim[0] == 6  # rolling friction needs condim 6


def test_scene_frames_actuators_and_timestep(model, config):
    for name in ("l_sole", "r_sole", "imu_frame", "head") + scene.CLEAT_FRAMES:
        assert model.site(name).id >= 0
    assert model.opt.timestep == pytest.approx(1.0 / config["sim"]["physics_hz"])
    assert model.opt.iterations == config["sim"]["solver_iterations"]
    assert model.opt.ls_iterations == config["sim"]["ls_iterations"]
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names[:12] == ["LHipYaw", "LHipRoll", "LHipPitch", "LKnee", "LAnklePitch", "LAnkleRoll",
                          "RHipYaw", "RHipRoll", "RHipPitch", "RKnee", "RAnklePitch", "RAnkleRoll"]
    assert model.nu == 20
    # Position servos: force capped at the URDF effort, ctrl range = joint range.
    knee = model.actuator("LKnee")
    assert knee.gainprm[0] == pytest.approx(100.0) and knee.forcerange[1] == pytest.approx(12.9)
    np.testing.assert_allclose(knee.ctrlrange, model.joint("LKnee").range)
    # No knee ref offsets: joint zero is the URDF zero.
    assert np.all(model.qpos_spring[7:27] == 0.0)


def test_only_intended_geom_pairs_can_collide(model):
    colliding = set()
    for i in range(model.ngeom):
        for j in range(i + 1, model.ngeom):
            if model.geom_bodyid[i] == model.geom_bodyid[j]:
                continue
            if (model.geom_contype[i] & model.geom_conaffinity[j]) or (
                    model.geom_contype[j] & model.geom_conaffinity[i]):
                colliding.add(frozenset((model.geom(i).name, model.geom(j).name)))
    feet = {f"{c}_cleat" for c in scene.CLEATS} | {"l_foot_plate", "r_foot_plate"}
    expected = {frozenset(("floor", g)) for g in feet}
    expected |= {frozenset(("ball", g)) for g in feet | {"l_shin", "r_shin"}}
    expected.add(frozenset(("floor", "ball")))
    assert colliding == expected


def test_gyro_from_qvel_matches_imu_sensor(model):
    d = mujoco.MjData(model)
    d.qpos[3:7] = [math.cos(0.2), math.sin(0.2), 0.0, 0.0]
    d.qvel[3:6] = [0.3, -0.5, 1.1]
    d.qvel[10] = 0.7
    mujoco.mj_forward(model, d)
    np.testing.assert_allclose(d.sensor("imu_gyro").data, d.qvel[3:6], atol=1e-9)
    np.testing.assert_allclose(d.sensor("imu_quat").data, d.qpos[3:7], atol=1e-9)


# ---------------------------------------------------------------- reference


def _arrays_and_meta(ref):
    names = ("time", "progress", "phase", "joint_pos", "joint_vel", "trunk_pos", "trunk_quat",
             "left_sole_pos", "right_sole_pos", "left_sole_quat", "right_sole_quat", "ball_start")
    arrays = {n: np.asarray(getattr(ref, n), np.float64) for n in names}
    arrays["phase"] = np.asarray(ref.phase, np.int32)
    return arrays, dict(ref.metadata)


def test_reference_round_trip_through_safetensors(ref, tmp_path):
    import json

    from safetensors.numpy import save_file

    arrays, meta = _arrays_and_meta(ref)
    path = tmp_path / "reference.safetensors"
    save_file(arrays, str(path), metadata={"deepkick": json.dumps(meta)})
    back = reference.load_reference(path)
    np.testing.assert_allclose(back.joint_pos, ref.joint_pos)
    assert back.joint_order == ref.joint_order and back.t_kick == ref.t_kick


def test_reference_rejects_bad_input(ref):
    arrays, meta = _arrays_and_meta(ref)
    bad = dict(arrays, joint_pos=arrays["joint_pos"][:, :11])
    with pytest.raises(reference.ReferenceError, match="joint_pos"):
        reference.reference_from_arrays(bad, meta)
    with pytest.raises(reference.ReferenceError, match="version"):
        reference.reference_from_arrays(arrays, dict(meta, version=99))
    with pytest.raises(reference.ReferenceError, match="joint_order"):
        reference.reference_from_arrays(arrays, dict(meta, joint_order=list(meta["joint_order"])[:11]))
    with pytest.raises(reference.ReferenceError, match="non-unit"):
        reference.reference_from_arrays(dict(arrays, trunk_quat=arrays["trunk_quat"] * 2), meta)
    with pytest.raises(reference.ReferenceError, match="not found"):
        reference.load_reference("/nonexistent/reference.safetensors")


def test_reference_interpolation_hits_samples(ref):
    k = ref.num_samples // 2
    s = ref.at(ref.time[k])
    np.testing.assert_allclose(s["joint_pos"], ref.joint_pos[k], atol=1e-5)
    mid = ref.at(0.5 * (ref.time[k] + ref.time[k + 1]))
    np.testing.assert_allclose(mid["joint_pos"], 0.5 * (ref.joint_pos[k] + ref.joint_pos[k + 1]), atol=1e-5)
    late = ref.at(ref.duration + 1.0)
    np.testing.assert_allclose(late["joint_pos"], ref.joint_pos[-1], atol=1e-6)
    assert float(jnp.max(jnp.abs(late["joint_vel"]))) == 0.0


# ---------------------------------------------------------------- actions, observations, rewards


def test_joint_action_maps_onto_limits(env, model):
    act = env.action
    lo, hi = act.low, act.high
    np.testing.assert_allclose(act.to_targets(-jnp.ones(12)), lo, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(act.to_targets(jnp.ones(12)), hi, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(act.to_targets(jnp.full(12, 5.0)), hi, rtol=1e-6, atol=1e-6)  # clipped
    knee = list(env.joint_names).index("LKnee")
    assert (lo[knee], hi[knee]) == tuple(model.joint("LKnee").range)
    bias = env.walkready_bias()
    np.testing.assert_allclose(act.to_targets(jnp.asarray(bias)), env.reference.walkready, atol=1e-5)
    np.testing.assert_allclose(actions.walkready_bias(env.reference, model), bias)


def test_observation_components_and_sizes():
    assert [observations.build(n).size for n in ("PhaseState", "OrientationState", "GyroState")] == [1, 3, 6]
    roll, pitch, yaw = 0.3, -0.2, 1.0
    # q = Rz(yaw) Ry(pitch) Rx(roll); yaw must not show in the observation.
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = jnp.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                   cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])
    inp = observations.ObsInputs(progress=jnp.float32(0.25), trunk_quat=q, gyro=jnp.array([1.0, -2.0, 3.0]))
    np.testing.assert_allclose(observations.build("GyroState")(inp),
                               [0.25, roll / math.pi, pitch / math.pi, 0.1, -0.2, 0.3], atol=1e-6)
    np.testing.assert_allclose(observations.build("PhaseState")(inp), [0.25])
    for name in ("NoSuchState", "phase+angular_velocity", "phase"):
        # Only the nine states: the Rust runtime builds no composed observation.
        with pytest.raises(ValueError, match="unknown observation"):
            observations.build(name)


def test_reward_components_hand_computed(config):
    cfg = Config.from_dict(config).reward
    q_ref = jnp.zeros(12)
    q = q_ref.at[0].set(0.1).at[5].set(-0.2)  # sum sq 0.05
    qd = jnp.zeros(12).at[3].set(2.0)  # sum sq 4
    feet = jnp.array([[0.01, 0.0, 0.0], [0.0, 0.02, 0.0]])  # sum sq 5e-4
    root = jnp.array([0.0, 0.0, 0.03])  # sq 9e-4
    r = rewards.imitation(cfg, q, q_ref, qd, jnp.zeros(12), feet, jnp.zeros((2, 3)), root, jnp.zeros(3))
    assert float(r["reward_joint_pos"]) == pytest.approx(math.exp(-2.0 * 0.05), rel=1e-5)
    assert float(r["reward_joint_vel"]) == pytest.approx(math.exp(-0.1 * 4.0), rel=1e-5)
    assert float(r["reward_end_effector"]) == pytest.approx(math.exp(-40.0 * 5e-4), rel=1e-5)
    assert float(r["reward_root"]) == pytest.approx(math.exp(-10.0 * 9e-4), rel=1e-5)
    expect_i = (0.1 * math.exp(-0.009) + 0.15 * math.exp(-0.02) + 0.65 * math.exp(-0.1)
                + 0.1 * math.exp(-0.4))
    assert float(r["reward_imitation"]) == pytest.approx(expect_i, rel=1e-5)
    tk = 1.09
    assert float(rewards.ball_velocity(cfg, 1.5, tk + 0.2, tk)) == pytest.approx(1 - math.exp(-3.0), rel=1e-5)
    assert float(rewards.ball_velocity(cfg, 1.5, tk - 0.1, tk)) == 0.0
    assert float(rewards.ball_velocity(cfg, 1.5, tk + 0.6, tk)) == 0.0
    assert float(rewards.total(cfg, 1.0, 0.5)) == pytest.approx(0.7 + 0.15)
    # The progress task term: along the goal, less the weighted lateral speed, inside the same window.
    prog = Config.from_dict(config).replace(reward={"task": "progress", "ball_velocity_factor": 0.5,
                                                    "lateral_weight": 2.0}).reward
    goal = jnp.asarray([math.cos(0.3), math.sin(0.3)])
    v = 1.2 * goal + 0.1 * jnp.asarray([-math.sin(0.3), math.cos(0.3)])  # 1.2 m/s along, 0.1 across
    assert float(rewards.task(prog, v, goal, tk + 0.2, tk)) == pytest.approx(0.5 * (1.2 - 2.0 * 0.1), rel=1e-5)
    assert float(rewards.task(prog, -v, goal, tk + 0.2, tk)) == pytest.approx(0.5 * (-1.2 - 2.0 * 0.1), rel=1e-5)
    assert float(rewards.task(prog, v, goal, tk - 0.1, tk)) == 0.0
    # The aimed task term: the speed along the goal times a Gaussian of the angle off it, never negative.
    aimed = Config.from_dict(config).replace(reward={"task": "aimed", "ball_velocity_factor": 0.5,
                                                     "direction_sigma_deg": 5.0}).reward
    off = math.degrees(math.atan2(0.1, 1.2))  # 4.76 deg
    assert float(rewards.task(aimed, v, goal, tk + 0.2, tk)) == pytest.approx(
        0.5 * 1.2 * math.exp(-0.5 * (off / 5.0) ** 2), rel=1e-5)
    assert float(rewards.task(aimed, 1.2 * goal, goal, tk + 0.2, tk)) == pytest.approx(0.6, rel=1e-5)
    assert float(rewards.task(aimed, -v, goal, tk + 0.2, tk)) == 0.0
    assert float(rewards.task(aimed, jnp.zeros(2), goal, tk + 0.2, tk)) == 0.0
    assert float(rewards.task(aimed, v, goal, tk + 0.6, tk)) == 0.0
    # The thesis term through the same entry point: the speed alone.
    assert float(rewards.task(cfg, v, goal, tk + 0.2, tk)) == pytest.approx(1 - math.exp(-2.0 * math.hypot(1.2, 0.1)),
                                                                           rel=1e-5)
    # The imitation weight over the phases: scaled inside [t_k + swing_start_s, t_k + swing_end_s] only.
    swing = Config.from_dict(config).replace(reward={"swing_imitation_scale": 0.25, "swing_start_s": -0.3,
                                                     "swing_end_s": 0.2}).reward
    for t, w in ((tk - 0.35, 0.7), (tk - 0.25, 0.175), (tk + 0.15, 0.175), (tk + 0.25, 0.7)):
        assert float(rewards.total(swing, 1.0, 0.5, t, tk)) == pytest.approx(w + 0.15, rel=1e-5), t
    assert float(rewards.total(cfg, 1.0, 0.5, tk, tk)) == pytest.approx(0.7 + 0.15)


# ---------------------------------------------------------------- env


def test_rsi_puts_robot_on_reference(env, fns, ref):
    rng = jax.random.PRNGKey(3)
    for k in (0, ref.num_samples // 2, ref.num_samples - 2):
        t = float(ref.time[k])
        s = fns["reset_at"](rng, t)
        qpos = np.asarray(s.pipeline_state.qpos)
        np.testing.assert_allclose(qpos[np.asarray(env._leg_qadr)], ref.joint_pos[k], atol=1e-5)
        np.testing.assert_allclose(qpos[0:3], ref.trunk_pos[k], atol=1e-5)
        np.testing.assert_allclose(qpos[3:7], ref.trunk_quat[k], atol=1e-5)
        qvel = np.asarray(s.pipeline_state.qvel)
        assert np.all(qvel[:env._ball_dadr] == 0.0)  # the robot starts at rest
        # The soles of the simulated robot are where the reference says (same URDF, same FK).
        np.testing.assert_allclose(s.pipeline_state.site_xpos[env._site_l], ref.left_sole_pos[k], atol=2e-3)
        np.testing.assert_allclose(s.pipeline_state.site_xpos[env._site_r], ref.right_sole_pos[k], atol=2e-3)
        assert float(s.info["time"]) == pytest.approx(t, abs=1e-6)  # env clock = reference clock
        ball = qpos[env._ball_qadr:env._ball_qadr + 3]
        # After t_k the ball is where the replayed demonstration had it at that time, else at its start.
        expect = env.demo_replay["ball_qpos"][k, :3] if t > ref.t_kick else np.asarray(ref.ball_start)
        np.testing.assert_allclose(ball, expect, atol=1e-5)
        expect_v = env.demo_replay["ball_qvel"][k] if t > ref.t_kick else np.zeros(6)
        np.testing.assert_allclose(qvel[env._ball_dadr:env._ball_dadr + 6], expect_v, atol=1e-4)
    # Random RSI draws land on reference samples.
    for seed in range(3):
        s = fns["reset"](jax.random.PRNGKey(seed))
        k = int(round(float(s.info["start_time"]) * ref.rate_hz))
        np.testing.assert_allclose(np.asarray(s.pipeline_state.qpos)[np.asarray(env._leg_qadr)],
                                   ref.joint_pos[k], atol=1e-5)


def test_thesis_rsi_ball_placement_and_clock(ref, config):
    cfg = dict(config)
    cfg["env"] = dict(config["env"], rsi_ball="thesis", thesis_rsi_clock=True)
    e = KickEnv(ref, cfg)
    table = np.asarray(e._rsi_ball_qpos)
    after = np.asarray(ref.time) > ref.t_kick
    start = np.asarray(ref.ball_start)
    np.testing.assert_allclose(table[after, :3], np.broadcast_to(start + [0.25, 0, 0], (after.sum(), 3)),
                               atol=1e-6)
    np.testing.assert_allclose(table[~after, :3], np.broadcast_to(start, ((~after).sum(), 3)), atol=1e-6)
    k = ref.num_samples // 2
    s = jax.jit(e.reset_at)(jax.random.PRNGKey(0), float(ref.time[k]))
    # Thesis clock: the env clock restarts at 0, the reference is looked up at clock + start time.
    assert float(s.info["time"]) == 0.0
    assert float(s.info["ref_offset"]) == pytest.approx(float(ref.time[k]), abs=1e-6)
    assert float(s.obs[0]) == pytest.approx(float(ref.progress[k]), abs=1e-5)


def test_replaying_the_demonstration_earns_imitation_reward(env, fns, ref):
    s = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    rows = []
    for _ in range(env.episode_length):
        s = fns["step"](s, env.demo_action(s))
        rows.append({k: float(v) for k, v in s.metrics.items()} | {"done": float(s.done)})
        if s.done:
            break
    t = np.array([r["time"] for r in rows])
    first = t <= min(ref.t_kick, 0.6) + 1e-6
    imit = np.array([r["reward_imitation"] for r in rows])
    fallen = np.array([r["fallen"] for r in rows])
    assert not np.any(fallen[first]), "the replayed demonstration falls in the first part of the kick"
    assert imit[first].mean() > 0.85, f"imitation reward {imit[first].mean():.3f} while replaying"
    assert np.all(np.array([r["nan"] for r in rows]) == 0)
    print(f"\nreplay: {len(rows)} steps, mean r_I {imit.mean():.3f} (first part {imit[first].mean():.3f}), "
          f"fell at {t[fallen > 0][0] if fallen.any() else None}, ball distance {rows[-1]['ball_distance']:.3f} m")


def test_env_programs_compiled_with_the_cpu_options_step_the_same(env, fns):
    # Evaluation rollouts are compiled with jax_env.support.xla_options (other fusion emitters on the CPU): the
    # same physics as XLA's defaults, to float32 noise, over a second of the demonstration.
    opts = xla_options.env_program_options()
    assert opts == ({"xla_cpu_use_fusion_emitters": False} if jax.default_backend() == "cpu" else {})
    step = xla_options.jit_env_program(env.step)
    a = b = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    for _ in range(30):
        a, b = fns["step"](a, env.demo_action(a)), step(b, env.demo_action(b))
    qa, qb = np.asarray(a.pipeline_state.qpos), np.asarray(b.pipeline_state.qpos)
    print("\nmax |dq| robot %.2e, ball %.2e" % (np.abs(qa - qb)[:27].max(), np.abs(qa - qb)[27:30].max()))
    np.testing.assert_allclose(qb[:27], qa[:27], atol=1e-3)  # the robot
    np.testing.assert_allclose(qb[27:30], qa[27:30], atol=1e-3)  # the ball's position (its spin drifts more)
    np.testing.assert_allclose(np.asarray(b.obs), np.asarray(a.obs), atol=1e-2)
    assert abs(float(b.reward) - float(a.reward)) < 1e-3


def test_a_compile_option_this_jaxlib_refuses_is_dropped(monkeypatch):
    monkeypatch.setattr(xla_options, "_ENV_PROGRAM_CPU_OPTIONS", {"xla_cpu_no_such_option": True})
    xla_options.env_program_options.cache_clear()
    try:
        assert xla_options.env_program_options() == {}
        assert float(xla_options.jit_env_program(lambda x: x * 2)(jnp.float32(2.0))) == 4.0
    finally:
        xla_options.env_program_options.cache_clear()


def _posed(env, s, qpos):
    """`s` with the robot at `qpos`: its forward pass (MuJoCo C, put into MJX as the reset table is),
    since a step reads the position and velocity stages of its state's qpos from the state."""
    from mujoco import mjx

    m, d = env.physics.mj_model, mujoco.MjData(env.physics.mj_model)
    d.qpos[:], d.qvel[:], d.ctrl[:] = (np.asarray(x, np.float64) for x in
                                       (qpos, s.pipeline_state.qvel, s.pipeline_state.ctrl))
    mujoco.mj_forward(m, d)
    return s.replace(pipeline_state=mjx.put_data(m, d))


def test_early_termination_for_a_robot_on_its_side(env, fns, ref):
    s = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    side = jnp.array([math.cos(math.pi / 4 * 1.1), math.sin(math.pi / 4 * 1.1), 0.0, 0.0])  # roll 99 deg
    s = _posed(env, s, s.pipeline_state.qpos.at[3:7].set(side).at[2].set(0.12))
    s2 = fns["step"](s, env.demo_action(s))
    assert float(s2.done) == 1.0 and float(s2.metrics["fallen"]) == 1.0
    assert float(s2.reward) == 0.0
    # Upright, but the head below the episode's starting trunk height (here: a start height of 1 m).
    s0 = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    s3 = fns["step"](s0.replace(info=dict(s0.info, start_trunk_z=jnp.float32(1.0))), env.demo_action(s0))
    assert float(s3.metrics["fallen"]) == 1.0 and float(s3.done) == 1.0
    # And a standing robot is not.
    s4 = fns["step"](fns["reset_at"](jax.random.PRNGKey(0), 0.0), env.demo_action(s))
    assert float(s4.metrics["fallen"]) == 0.0 and float(s4.done) == 0.0 and float(s4.reward) > 0.5


def test_a_step_returns_the_position_and_velocity_stages_of_its_own_state(env, fns):
    # The step ends every substep with the next substep's position and velocity stages (see
    # KickEnv._substeps): the returned state's site poses, contacts and bias forces are those of its own
    # qpos and qvel, which the reward, the observation and the next step read. Mid-kick the legs move by
    # millimetres a substep, so a stage left one substep behind would show.
    s = fns["step"](fns["reset_at"](jax.random.PRNGKey(0), 1.1), env.reference_action(1.1 + env.dt))
    m, d = env.physics.mj_model, mujoco.MjData(env.physics.mj_model)
    p = s.pipeline_state
    d.qpos[:], d.qvel[:], d.ctrl[:] = (np.asarray(x, np.float64) for x in (p.qpos, p.qvel, p.ctrl))
    mujoco.mj_forward(m, d)
    for name, atol in (("xpos", 1e-5), ("xquat", 1e-5), ("site_xpos", 1e-5), ("geom_xpos", 1e-5),
                       ("subtree_com", 1e-5), ("cvel", 1e-3), ("qfrc_bias", 1e-3), ("qfrc_passive", 1e-3)):
        np.testing.assert_allclose(np.asarray(getattr(p, name)), getattr(d, name), atol=atol, err_msg=name)
    assert np.linalg.norm(np.asarray(p.qvel)[np.asarray(env._leg_dadr)]) > 1.0  # the legs are moving
    # MJX lists every candidate contact, MuJoCo C those within the margin: the same touching pairs.
    c = p._impl.contact
    touching = np.asarray(c.dist - c.includemargin) < 0
    assert sorted(map(tuple, np.sort(np.asarray(c.geom)[touching], axis=1))) == sorted(
        tuple(sorted(g)) for g in d.contact.geom[d.contact.dist - d.contact.includemargin < 0])


def test_nan_physics_is_caught(env, fns):
    s = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    d = s.pipeline_state
    s = s.replace(pipeline_state=d.replace(qvel=d.qvel.at[0].set(jnp.nan)))
    s2 = fns["step"](s, jnp.zeros(12))
    assert float(s2.metrics["nan"]) == 1.0 and float(s2.done) == 1.0 and float(s2.reward) == 0.0


def test_state_layout(env, fns):
    s = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    assert s.obs.shape == (env.observation_size,) == (6,)
    assert env.action_size == 12 and env.episode_length == 90 and env.dt == pytest.approx(1 / 30)
    assert set(s.metrics) == set(METRIC_NAMES)
    assert env.observation_spec["components"][2] == {"name": "angular_velocity", "size": 3}
    # Standing still at reset: phase 0, upright trunk (orientation from the reference pose), gyro 0.
    assert float(s.obs[0]) == 0.0
    np.testing.assert_allclose(s.obs[3:], 0.0, atol=1e-7)


def test_reset_table_gives_the_same_states(ref, comprehensive):
    # Training gathers resets from precomputed states (KickEnv.precompute_resets, forward passes in
    # MuJoCo C): they must be the states the env's own reset computes with mjx.forward, for every key
    # (RSI draw) and for the evaluation start, and step on from them as those do.
    plain, reset_at, step = comprehensive  # every info key the env has
    tabled = KickEnv(ref, plain.config)
    tabled.precompute_resets()
    reset_tabled = jax.jit(tabled.reset)
    # put_data lists only the contacts MuJoCo C keeps, in its own order, and the solver's internals
    # follow them; every other field is the same forward pass.
    layout = ("contact", "efc_", "qLD", "solver_niter", ".qacc", ".qfrc_constraint")
    starts = set()
    for seed in range(6):
        key = jax.random.PRNGKey(seed)
        b = reset_tabled(key)
        # The env's own reset of this key: the RSI sample it draws, reset_at there (mjx.forward).
        rng, draw = jax.random.split(key)
        start = float(plain.rsi_times[int(jax.random.randint(draw, (), 0, plain.rsi_times.shape[0]))])
        assert float(b.info["start_time"]) == start
        a = reset_at(rng, start)
        assert jax.tree_util.tree_structure(a) == jax.tree_util.tree_structure(b)
        checked = 0
        for (path, x), y in zip(jax.tree_util.tree_flatten_with_path(a)[0], jax.tree_util.tree_leaves(b)):
            name = jax.tree_util.keystr(path)
            if any(s in name and not name.endswith("_warmstart") for s in layout):
                continue
            checked += 1
            np.testing.assert_allclose(np.asarray(y), np.asarray(x), atol=1e-4, rtol=1e-4, err_msg=name)
        assert checked > 40
        # Accelerations without constraints: float32 MJX against float64 MuJoCo C (about 2e-4 m/s^2).
        np.testing.assert_allclose(np.asarray(b.pipeline_state.qacc_smooth),
                                   np.asarray(a.pipeline_state.qacc_smooth), atol=1e-3, rtol=1e-4)
        # One step on from either: the same physics. The episode's first substep solves on the table's
        # constraint rows (MuJoCo C's, to float32: its accelerations agree to about 2e-6 of their scale);
        # the contact-rich substeps after it carry that to about 7e-5 of each field's scale.
        action = plain.demo_action(a)
        sa, sb = step(a, action), step(b, action)
        for (path, x), y in zip(jax.tree_util.tree_flatten_with_path(sa)[0], jax.tree_util.tree_leaves(sb)):
            name = jax.tree_util.keystr(path)
            if "solver_niter" in name:
                continue  # a diagnostic MJX's step does not update: the reset's value stays
            x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
            scale = max(1.0, float(np.abs(x).max(initial=0.0)))
            assert np.abs(y - x).max(initial=0.0) <= 2e-4 * scale, f"after a step: {name}"
        starts.add(float(b.info["start_time"]))
    assert len(starts) > 1  # the draws reached different table rows
    # Without a table eval_reset is reset_at kick time 0 (compiled once for this env, shared with the push
    # test below).
    a, b = reset_at(jax.random.PRNGKey(9), 0.0), jax.jit(tabled.eval_reset)(jax.random.PRNGKey(9))
    assert float(b.info["start_time"]) == 0.0
    np.testing.assert_allclose(np.asarray(b.pipeline_state.qpos), np.asarray(a.pipeline_state.qpos), atol=1e-6)
    np.testing.assert_array_equal(np.asarray(b.info["rng"]), np.asarray(a.info["rng"]))
    np.testing.assert_allclose(np.asarray(b.obs), np.asarray(a.obs), atol=1e-6)


def _operations(jaxpr) -> list:
    """A jaxpr's operations, recursively: primitive, operand types (literals by value), result types,
    parameters and sub-jaxprs. Equal for the same program, whatever its variables are named or where
    its shared sub-programs are printed."""
    from jax.extend import core as jcore

    ops = []
    for eqn in jaxpr.eqns:
        params, subs = {}, []
        for k, v in eqn.params.items():
            items = v if isinstance(v, (tuple, list)) else (v,)
            inner = [x.jaxpr if isinstance(x, jcore.ClosedJaxpr) else x for x in items]
            if any(isinstance(x, jcore.Jaxpr) for x in inner):
                subs.extend(_operations(x) for x in inner if isinstance(x, jcore.Jaxpr))
            elif k != "debug_info":
                params[k] = str(v)
        ins = tuple(repr(v.val) if isinstance(v, jcore.Literal) else str(v.aval) for v in eqn.invars)
        ops.append((eqn.primitive.name, ins, tuple(str(v.aval) for v in eqn.outvars),
                    tuple(sorted(params.items())), tuple(map(tuple, subs))))
    return ops


def test_the_step_is_traced_once_and_replayed_as_the_same_operations(ref, config):
    # With the reset table the env step is traced once and its jaxpr replayed in every program
    # (jax_env.env.traced): the replay must be the step itself, operation for operation, and one trace must
    # serve a jitted program and a pmap'd one (whose avals name the mesh axis), with the wrappers' info
    # and metric keys passed by. (On the MuJoCo C backend: the tracing is the env's, whatever steps the
    # physics, and MJX's step would take half a minute to trace.)
    e = KickEnv(ref, dict(config, sim=dict(config["sim"], backend="mujoco")))
    e.precompute_resets()
    n = 2
    s = jax.vmap(e.eval_reset)(jax.random.split(jax.random.PRNGKey(0), n))
    a = jnp.zeros((n, e.action_size))
    direct = jax.make_jaxpr(jax.vmap(e._step))(s, a).jaxpr
    replayed = jax.make_jaxpr(jax.vmap(e.step))(s, a).jaxpr
    assert len(e._step_jaxprs) == 1
    ops = _operations(replayed)
    assert len(ops) > 100 and ops == _operations(direct)
    wrapped = s.replace(info=dict(s.info, steps=jnp.zeros(n)), metrics=dict(s.metrics, reward=jnp.zeros(n)))
    out = jax.eval_shape(jax.pmap(jax.vmap(e.step)), jax.tree_util.tree_map(lambda x: x[None], wrapped), a[None])
    assert len(e._step_jaxprs) == 1
    assert out.info["steps"].shape == (1, n) and set(out.info) == set(wrapped.info)
    assert set(out.metrics) == set(METRIC_NAMES)  # the env's own; KeepMetricKeysWrapper adds the others


# ---------------------------------------------------------------- pushes (the env's own schedule)

def test_a_scheduled_push_acts_in_its_window_only_and_the_thesis_push_is_weaker(env, fns):
    step = fns["step"]
    with_push = jax.jit(env.with_push)
    s0 = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    assert float(jnp.abs(s0.info["push_force"]).sum()) == 0.0  # reset schedules none
    start = 4 * env.dt  # the push starts at the 5th policy step and lasts 10 of them
    runs = {}
    for name, force, every in (("none", 0.0, 1.0), ("window", 40.0, 1.0), ("thesis", 40.0, 0.0)):
        s = with_push(s0, start, jnp.asarray([0.0, force, 0.0]), every)
        qs, active = [], []
        for n in range(16):
            active.append(bool(env.push_active(s)))
            a = env.demo_action(s)
            s = step(s, a)
            qs.append(np.asarray(s.pipeline_state.qpos))
            # The force is not left in the state for whoever steps it next.
            assert float(jnp.abs(s.pipeline_state.xfrc_applied).sum()) == 0.0
        runs[name] = np.stack(qs)
        assert active == [False] * 4 + [True] * 10 + [False] * 2, active
    plain = s0
    for n in range(16):
        plain = step(plain, env.demo_action(plain))
    # A zero force is no push; before the window the pushed kick is the unpushed one.
    np.testing.assert_array_equal(runs["none"][-1], np.asarray(plain.pipeline_state.qpos))
    np.testing.assert_array_equal(runs["window"][:4], runs["none"][:4])
    # The push moves the trunk sideways (+y), the thesis push (one substep in eight) by less.
    dy = {k: float(runs[k][13, 1] - runs["none"][13, 1]) for k in ("window", "thesis")}
    assert dy["window"] > 5e-3 and 0.0 < dy["thesis"] < 0.5 * dy["window"], dy


def test_a_pushed_step_is_mjx_steps_with_the_force_on_the_expected_substeps(env, fns):
    """One pushed env step equals 8 plain mjx.step calls with the trunk force set by hand: on every
    substep (window push) or on the first only (thesis push)."""
    from mujoco import mjx

    s0 = fns["reset_at"](jax.random.PRNGKey(0), 0.2)
    a = env.demo_action(s0)
    force = jnp.asarray([0.0, 40.0, 0.0])
    mjx_step = jax.jit(lambda d: mjx.step(env.mjx_model, d))
    zero = jnp.zeros_like(s0.pipeline_state.xfrc_applied)
    trunk = env.mj_model.body(scene.ROOT_BODY).id
    by_hand = {}
    for every in (1.0, 0.0):
        got = fns["step"](jax.jit(env.with_push)(s0, 0.2, force, every), a).pipeline_state.qpos
        d = s0.pipeline_state
        d = d.replace(ctrl=d.ctrl.at[env._leg_act].set(env.targets(s0, a)))
        for i in range(env.n_substeps):
            on = 1.0 if (i == 0 or every) else 0.0
            d = mjx_step(d.replace(xfrc_applied=zero.at[trunk, :3].set(force * on)))
        by_hand[every] = np.asarray(d.qpos)
        np.testing.assert_allclose(np.asarray(got), by_hand[every], atol=1e-5, err_msg=f"every={every}")
    assert np.abs(by_hand[1.0] - by_hand[0.0]).max() > 1e-4  # the two pushes are told apart


def test_a_pushed_step_keeps_every_observation_state_and_shape(comprehensive):
    """ComprehensiveState holds every component (feet, foot velocities, pressure): the pushed step returns
    the unpushed step's state layout (the cleat forces of all 8 substeps), finite, and moved."""
    e, reset_at, step = comprehensive
    s0 = reset_at(jax.random.PRNGKey(0), 0.5)
    a = e.demo_action(s0)
    plain = step(s0, a)
    pushed = step(e.with_push(s0, 0.5, jnp.asarray([60.0, 0.0, 0.0])), a)
    assert jax.tree_util.tree_structure(plain) == jax.tree_util.tree_structure(pushed)
    for x, y in zip(jax.tree_util.tree_leaves(plain), jax.tree_util.tree_leaves(pushed)):
        assert np.shape(x) == np.shape(y)
    assert pushed.info["cleat_forces"].shape == (e.n_substeps, 8)
    assert np.all(np.isfinite(np.asarray(pushed.obs))) and pushed.obs.shape == (38,)
    assert float(pushed.pipeline_state.qvel[0]) > float(plain.pipeline_state.qvel[0]) + 1e-3


def test_training_pushes_are_drawn_per_episode_and_evaluation_is_never_pushed(ref, config):
    # The schedule is the env's reset, whatever steps the physics: on MuJoCo C its reset table is
    # built without an XLA program of MJX's state.
    config = dict(config, sim=dict(config["sim"], backend="mujoco"))
    cfg = dict(config)
    cfg["env"] = dict(config["env"], observation="GyroState", push_force=30.0, push_mode="thesis")
    e = KickEnv(ref, cfg)
    plain = KickEnv(ref, dict(config, env=dict(config["env"], observation="GyroState")))
    # As in training, resets gather from the reset table (the same program for both envs: one compile;
    # the table's states are the env's own, test_reset_table_gives_the_same_states).
    e.precompute_resets()
    plain.precompute_resets()
    keys = jax.random.split(jax.random.PRNGKey(1), 64)
    s = jax.vmap(e.reset)(keys)
    f = np.linalg.norm(np.asarray(s.info["push_force"]), axis=1)
    t = np.asarray(s.info["push_time"])
    assert np.all((f >= 0) & (f <= 30.0)) and np.ptp(f) > 10.0, f
    assert np.ptp(t) > 0.5, t
    assert np.all(np.asarray(s.info["push_force"])[:, 2] == 0.0)  # horizontal
    assert np.all(np.asarray(s.info["push_every_substep"]) == 0.0)  # the thesis push
    # RSI starts episodes anywhere in the reference: the push starts within the episode (not before
    # its start), by the kick's end or at once when the episode starts after it.
    start = np.asarray(s.info["start_time"])
    assert np.ptp(start) > 0.5, start
    assert np.all(t >= start - 1e-5) and np.all(t <= np.maximum(ref.duration, start) + 1e-5), (t, start)
    # The reset itself is the unpushed env's (same RSI draw, same state); only the schedule differs.
    p = jax.vmap(plain.reset)(keys)
    np.testing.assert_array_equal(np.asarray(s.pipeline_state.qpos), np.asarray(p.pipeline_state.qpos))
    assert float(np.abs(np.asarray(p.info["push_force"])).sum()) == 0.0
    ev = jax.vmap(e.eval_reset)(keys)
    assert float(np.abs(np.asarray(ev.info["push_force"])).sum()) == 0.0
    with pytest.raises(Exception, match="push_mode"):
        KickEnv(ref, dict(config, env=dict(config["env"], push_mode="sideways")))


def test_perturbed_episodes_draw_their_perturbations_and_nominal_ones_are_unchanged(ref, config):
    # [perturb]: ball offset inside its disc (the distance counts from the moved ball), latency in about
    # the configured share of episodes, noise on every observation value but the phase, one thesis
    # push; a perturbable env's nominal episode steps exactly as an env without perturbations.
    base = dict(config, sim=dict(config["sim"], backend="mujoco"),
                env=dict(config["env"], observation="GyroState"))
    cfg = dict(base, perturb=dict(config["perturb"], evaluation=True, ball_offset_m=0.01, obs_noise=0.05,
                                  latency=0.5, push_force=20.0))
    e, plain = KickEnv(ref, cfg), KickEnv(ref, base)
    assert e.perturbable and not plain.perturbable
    e.precompute_resets()
    plain.precompute_resets()
    keys = jax.random.split(jax.random.PRNGKey(3), 64)
    s, p = jax.vmap(e.perturbed_reset)(keys), jax.vmap(plain.eval_reset)(keys)
    a = e._ball_qadr
    shift = np.asarray(s.pipeline_state.qpos)[:, a:a + 2] - np.asarray(p.pipeline_state.qpos)[:, a:a + 2]
    r = np.linalg.norm(shift, axis=1)
    assert np.all(r <= 0.01 + 1e-6) and r.max() > 0.007 and np.ptp(shift[:, 0]) > 0.01, r
    np.testing.assert_allclose(np.asarray(s.info["ball_start_xy"]) - np.asarray(p.info["ball_start_xy"]), shift,
                               atol=1e-6)
    lat = np.asarray(s.info["latency"])
    assert set(np.unique(lat)) == {0.0, 1.0} and 0.25 < lat.mean() < 0.75, lat
    layout = e.observation.layout()
    noise = np.asarray(s.obs) - np.asarray(p.obs)
    assert np.all(noise[:, layout["phase"]] == 0.0)
    rest = np.delete(noise, np.arange(noise.shape[1])[layout["phase"]], axis=1)
    assert 0.035 < rest.std() < 0.065, rest.std()
    f = np.asarray(s.info["push_force"])
    assert np.all(np.linalg.norm(f, axis=1) <= 20.0 + 1e-4) and np.ptp(np.linalg.norm(f, axis=1)) > 5.0
    assert np.all(f[:, 2] == 0.0) and np.all(np.asarray(s.info["push_every_substep"]) == 0.0)
    t = np.asarray(s.info["push_time"])
    assert np.all((t >= 0.0) & (t <= ref.duration)) and np.ptp(t) > 0.5

    # Two steps of a nominal episode: the same as without perturbations, to the bit.
    step_e, step_p = jax.jit(jax.vmap(e.step)), jax.jit(jax.vmap(plain.step))
    n = jax.vmap(e.eval_reset)(keys[:2])
    act = jnp.full((2, e.action_size), 0.3, jnp.float32)
    x, y = n, p.replace(obs=p.obs[:2], pipeline_state=jax.tree.map(lambda v: v[:2], p.pipeline_state),
                        info=jax.tree.map(lambda v: v[:2], p.info), metrics=jax.tree.map(lambda v: v[:2], p.metrics),
                        reward=p.reward[:2], done=p.done[:2])
    for _ in range(2):
        x, y = step_e(x, act), step_p(y, act)
        np.testing.assert_array_equal(np.asarray(x.pipeline_state.qpos), np.asarray(y.pipeline_state.qpos))
        np.testing.assert_array_equal(np.asarray(x.obs), np.asarray(y.obs))
    # With latency the servos get the previous step's targets: the reset's first, then the first action's.
    late = n.replace(info=dict(n.info, latency=jnp.ones(2, jnp.float32)))
    first = step_e(late, act)
    leg = np.asarray(e._leg_act)
    np.testing.assert_array_equal(np.asarray(first.pipeline_state.ctrl)[:, leg],
                                  np.asarray(n.pipeline_state.ctrl)[:, leg])
    on_time = step_e(n, act)
    np.testing.assert_array_equal(np.asarray(first.info["prev_targets"]),
                                  np.asarray(on_time.pipeline_state.ctrl)[:, leg])
    second = step_e(first, act)
    np.testing.assert_array_equal(np.asarray(second.pipeline_state.ctrl)[:, leg],
                                  np.asarray(on_time.pipeline_state.ctrl)[:, leg])
    with pytest.raises(ValueError, match="perturbed episodes need"):
        plain.perturbed_reset(keys[0])
    with pytest.raises(Exception, match="perturb.latency"):
        KickEnv(ref, dict(base, perturb=dict(config["perturb"], latency=1.5)))


def test_a_privileged_critic_sees_the_simulator_state_after_the_policys_observation(ref, config):
    # ppo.critic_obs = "privileged": State.obs is the policy's observation, bit for bit as without it,
    # then the simulator's state in observations.PRIVILEGED's order; perturbed episodes' sensor noise
    # leaves the privileged part alone.
    base = dict(config, sim=dict(config["sim"], backend="mujoco"),
                env=dict(config["env"], observation="GyroState", rsi=False),
                perturb=dict(config["perturb"], evaluation=True, obs_noise=0.05))
    priv = dict(base, ppo=dict(config["ppo"], critic_obs="privileged"))
    e, plain = KickEnv(ref, priv), KickEnv(ref, base)
    n = plain.observation_size
    assert e.policy_observation_size == n and e.observation_size == n + observations.PRIVILEGED_SIZE
    keys = jax.random.split(jax.random.PRNGKey(5), 2)
    x, y = jax.vmap(e.reset)(keys), jax.vmap(plain.reset)(keys)
    # A push acting from the first step on: the critic sees its force while it acts.
    force = jnp.asarray([[12.0, -5.0, 0.0], [0.0, 0.0, 0.0]], jnp.float32)
    x = jax.vmap(e.with_push)(x, jnp.zeros(2), force)
    y = jax.vmap(plain.with_push)(y, jnp.zeros(2), force)
    step_e, step_p = jax.jit(jax.vmap(e.step)), jax.jit(jax.vmap(plain.step))
    act = jnp.full((2, 12), 0.2, jnp.float32)
    for _ in range(3):
        x, y = step_e(x, act), step_p(y, act)
    np.testing.assert_array_equal(np.asarray(x.obs)[:, :n], np.asarray(y.obs))
    d, info = x.pipeline_state, x.info
    qpos, qvel = np.asarray(d.qpos), np.asarray(d.qvel)
    a, v = e._ball_qadr, e._ball_dadr
    expect = {
        "trunk_z": qpos[:, 2:3], "trunk_quat": qpos[:, 3:7], "trunk_lin_vel": qvel[:, 0:3],
        "trunk_ang_vel": qvel[:, 3:6], "joint_pos": qpos[:, np.asarray(e._leg_qadr)],
        "joint_vel": qvel[:, np.asarray(e._leg_dadr)], "ball_rel_pos": qpos[:, a:a + 3] - qpos[:, 0:3],
        "ball_lin_vel": qvel[:, v:v + 3], "ball_travel": qpos[:, a:a + 2] - np.asarray(info["ball_start_xy"]),
        "kick_time": np.asarray(info["time"])[:, None] + np.asarray(info["ref_offset"])[:, None],
        "fallen": np.asarray(info["fallen"])[:, None], "push_force": np.asarray(force),
        "latency": np.zeros((2, 1)),
    }
    got, i = np.asarray(x.obs), n
    for name, size in observations.PRIVILEGED:
        np.testing.assert_allclose(got[:, i:i + size], expect[name], rtol=1e-6, atol=1e-6, err_msg=name)
        i += size
    assert i == e.observation_size
    # Noise of a perturbed episode: on the gyro and orientation, never on the privileged part.
    pk = jax.random.split(jax.random.PRNGKey(6), 8)
    noisy, clean = jax.vmap(e.perturbed_reset)(pk), jax.vmap(e.eval_reset)(pk)
    diff = np.asarray(noisy.obs) - np.asarray(clean.obs)
    assert np.abs(diff[:, 1:n]).min() > 0.0
    assert np.all(diff[:, n:] == 0.0)


def test_the_warp_backend_says_how_to_load_it_where_it_was_kept_out():
    # Without DEEPKICK_WARP=1 jax_env keeps MuJoCo Warp out of mujoco.mjx (it costs seconds of import):
    # a warp config then fails at once with the fix, not deep inside MJX. In a process of its own, as
    # a command starts (this test process may have loaded warp for test_physics.py).
    import os
    import subprocess
    import sys

    code = ("import sys, jax_env\n"
            "from jax_env.env.physics import make_physics\n"
            "from jax_env.env import scene\n"
            "assert sys.modules.get('warp') is None\n"
            "try:\n"
            "    make_physics(scene.build_model(), 'warp', 8)\n"
            "except Exception as e:\n"
            "    print(type(e).__name__, e)\n")
    env = {k: v for k, v in os.environ.items() if k != "DEEPKICK_WARP"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env,
                       cwd=str(REPO))
    assert r.returncode == 0, r.stderr
    assert "InputError" in r.stdout and "DEEPKICK_WARP=1" in r.stdout, r.stdout
