"""Tests of the observation components and the nine thesis states (run: .venv/bin/python -m pytest -q
jax_env/tests/test_observations.py).

One ComprehensiveState env (it holds every component) is compiled once for the module (reset_at and step,
about 1-2 min on 2 CPU cores; .jax_cache makes reruns faster). Expected values come from independent
sources: MuJoCo C's site/body poses and cleat contact sensors, scipy's Euler angles, rotation vectors and
filters. The reference is target/test-data/ref/reference.safetensors (written by scripts/test).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from _common import default_config
from jax_env.env import observations, scene
from jax_env.env.kick import KickEnv

scipy_signal = pytest.importorskip("scipy.signal")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation

PHYSICS_HZ = 240.0

SIZES = {"PhaseState": 1, "OrientationState": 3, "GyroState": 6, "FootState": 13, "FootVelocityState": 25,
         "OrientationFootState": 15, "PressureState": 9, "PressureFootState": 21, "ComprehensiveState": 38}


def _config(observation: str, **env) -> dict:
    config = default_config()
    config["env"] = dict(config["env"], observation=observation, **env)
    return config


@pytest.fixture(scope="module")
def env(ref):
    return KickEnv(ref, _config("ComprehensiveState"))


@pytest.fixture(scope="module")
def fns(env):
    return {"reset_at": jax.jit(env.reset_at), "step": jax.jit(env.step)}


@pytest.fixture(scope="module")
def standing(env, fns):
    """Reset at kick time 0 (walkready), then 45 steps (1.5 s) holding the walkready pose."""
    hold = jnp.asarray(env.walkready_bias())
    s0 = fns["reset_at"](jax.random.PRNGKey(0), 0.0)
    s1 = fns["step"](s0, hold)
    s = s1
    for _ in range(44):
        s = fns["step"](s, hold)
    return {"reset": s0, "one": s1, "stand": s}


def _mujoco_feet(env, qpos, bodies=False):
    """Trunk-relative (pos (2, 3), rot (2, 3, 3)) of the sole sites (or the foot bodies), by MuJoCo C."""
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(qpos, np.float64)
    mujoco.mj_kinematics(m, d)
    root = m.body(scene.ROOT_BODY).id
    r0, p0 = d.xmat[root].reshape(3, 3), d.xpos[root]
    out_p, out_r = [], []
    for name in scene.SOLE_SITES:
        s = m.site(name).id
        if bodies:
            b = m.site_bodyid[s]
            out_p.append(r0.T @ (d.xpos[b] - p0))
        else:
            out_p.append(r0.T @ (d.site_xpos[s] - p0))
        out_r.append(r0.T @ d.site_xmat[s].reshape(3, 3))
    return np.array(out_p), np.array(out_r)


def _pose_values(pos, rot):
    rpy = Rotation.from_matrix(rot).as_euler("xyz")  # extrinsic x, y, z: R = Rz Ry Rx
    return np.concatenate([pos, rpy / math.pi], axis=1).reshape(12)


# ---------------------------------------------------------------- layout (no simulation)


def test_every_state_has_its_size_and_component_layout():
    assert set(observations.STATES) == set(SIZES)
    for name, size in SIZES.items():
        obs = observations.build(name)
        assert obs.size == size == obs.spec()["size"], name
        assert [c["name"] for c in obs.spec()["components"]] == list(observations.STATES[name])
    lay = observations.build("ComprehensiveState").layout()
    assert [(c, s.start, s.stop) for c, s in lay.items()] == [
        ("phase", 0, 1), ("foot_pose", 1, 13), ("pressure", 13, 21), ("foot_velocity", 21, 33),
        ("orientation", 33, 35), ("angular_velocity", 35, 38)]
    assert observations.STATES["FootVelocityState"] == ("phase", "foot_pose", "foot_velocity")
    assert observations.STATES["OrientationFootState"] == ("phase", "foot_pose", "orientation")
    assert observations.STATES["PressureFootState"] == ("phase", "foot_pose", "pressure")
    thesis = observations.build("PressureFootState", thesis_foot_frame=True)
    assert thesis.name == "PressureFootState" and thesis.components == ("phase", "foot_pose_ankle", "pressure")
    assert thesis.ankle_frame and not observations.build("FootState").ankle_frame
    assert observations.build("GyroState", thesis_foot_frame=True).components == observations.STATES["GyroState"]
    with pytest.raises(ValueError, match="not both"):
        observations.compose(["foot_pose", "foot_pose_ankle"])


def test_the_python_observations_are_the_contract_table():
    """docs/observations.toml: the one table the Python env, the Rust runtime and the config check
    test against (kick_policy/tests/contract_table.rs, orchestrator config tests)."""
    import tomllib

    from _common import REPO

    with open(REPO / "docs" / "observations.toml", "rb") as f:
        table = tomllib.load(f)
    assert table["version"] == 1
    assert [(c["name"], c["size"]) for c in table["component"]] == [
        (name, size) for name, (size, _fn) in observations.COMPONENTS.items()]
    assert {k: tuple(v) for k, v in table["states"].items()} == observations.STATES
    assert list(table["states"]) == list(observations.STATES)  # the same order everywhere
    sc = table["scales"]
    assert (sc["angular_velocity"], sc["foot_linear_velocity"], sc["pressure"], sc["pressure_cutoff_hz"]) == (
        observations.ANGULAR_VELOCITY_SCALE, observations.FOOT_LINEAR_VELOCITY_SCALE, observations.PRESSURE_SCALE,
        observations.PRESSURE_CUTOFF_HZ)
    assert sc["foot_angular_velocity"] == pytest.approx(observations.FOOT_ANGULAR_VELOCITY_SCALE, rel=1e-15)
    assert [c.lower() for c in table["cleats"]["order"]] == list(scene.CLEATS)
    assert dict(table["component"][-1])["size"] == len(scene.CLEATS)


def test_components_scale_their_inputs():
    rot = np.stack([Rotation.from_euler("xyz", [0.1, -0.2, 0.3]).as_matrix(),
                    Rotation.from_euler("xyz", [-0.4, 0.05, -1.0]).as_matrix()])
    inp = observations.ObsInputs(
        progress=jnp.float32(0.5), trunk_quat=jnp.array([1.0, 0, 0, 0]), gyro=jnp.zeros(3),
        foot_pos=jnp.array([[0.01, 0.1, -0.4], [0.02, -0.1, -0.38]]), foot_rot=jnp.asarray(rot),
        foot_lin_vel=jnp.array([[1.0, -2.0, 0.5], [0.0, 0.0, 5.0]]),
        foot_ang_vel=jnp.array([[8 * math.pi, 0.0, -4 * math.pi], [0.0, 1.0, 0.0]]),
        pressure=jnp.array([100.0, 50.0, 0.0, -3.0, 25.0, 10.0, 1.0, 200.0]))
    obs = np.asarray(observations.build("ComprehensiveState")(inp))
    np.testing.assert_allclose(obs[1:13], [0.01, 0.1, -0.4, 0.1 / math.pi, -0.2 / math.pi, 0.3 / math.pi,
                                           0.02, -0.1, -0.38, -0.4 / math.pi, 0.05 / math.pi, -1 / math.pi],
                               atol=1e-6)
    np.testing.assert_allclose(obs[13:21], [1.0, 0.5, 0.0, 0.0, 0.25, 0.1, 0.01, 2.0], atol=1e-7)
    np.testing.assert_allclose(obs[21:33], [0.2, -0.4, 0.1, 1.0, 0.0, -0.5, 0, 0, 1.0, 0, 1 / (8 * math.pi), 0],
                               atol=1e-6)
    with pytest.raises(ValueError, match="needs ObsInputs.pressure"):
        observations.build("PressureState")(observations.ObsInputs(jnp.float32(0), jnp.array([1.0, 0, 0, 0]),
                                                                   jnp.zeros(3)))


def test_rotation_helpers_against_scipy_and_mujoco():
    rng = np.random.default_rng(0)
    for _ in range(20):
        rpy = rng.uniform([-3, -1.4, -3], [3, 1.4, 3])
        r = Rotation.from_euler("xyz", rpy)
        np.testing.assert_allclose(observations.rpy_from_matrix(jnp.asarray(r.as_matrix())), rpy, atol=1e-5)
        q = r.as_quat(scalar_first=True)
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        np.testing.assert_allclose(observations.quat_to_mat(jnp.asarray(-2.0 * q)), mat.reshape(3, 3), atol=1e-6)
    for angle in (1e-9, 1e-4, 0.05, 1.0, 3.0):
        axis = rng.normal(size=3)
        vec = axis / np.linalg.norm(axis) * angle
        got = observations.rotation_vector(jnp.asarray(Rotation.from_rotvec(vec).as_matrix()))
        np.testing.assert_allclose(got, vec, atol=1e-6 * max(1.0, angle))


# ---------------------------------------------------------------- the pressure filter


def test_filter_coefficients_and_response_match_scipy():
    coeffs = observations.butterworth_lowpass_1(1.0, PHYSICS_HZ)
    b, a = scipy_signal.butter(1, 1.0 / (PHYSICS_HZ / 2))
    np.testing.assert_allclose(coeffs, [b[0], b[1], a[1]], rtol=1e-12)
    x = np.abs(np.random.default_rng(1).normal(20.0, 8.0, size=300))
    want, _ = scipy_signal.lfilter(b, a, x, zi=scipy_signal.lfilter_zi(b, a) * x[0])
    z, y = observations.filter_init(coeffs, x[0])
    got = [y]
    for v in x[1:]:
        z, y = observations.filter_step(coeffs, z, v)
        got.append(y)
    np.testing.assert_allclose(got, want, rtol=1e-10)
    with pytest.raises(ValueError):
        observations.butterworth_lowpass_1(130.0, PHYSICS_HZ)


def test_filter_step_response_is_first_order():
    coeffs = observations.butterworth_lowpass_1(1.0, PHYSICS_HZ)
    z, y = observations.filter_init(coeffs, 0.0)
    assert y == 0.0
    tau = round(PHYSICS_HZ / (2 * math.pi * 1.0))  # one time constant 1 / (2 pi fc), in samples
    out = []
    for _ in range(2000):
        z, y = observations.filter_step(coeffs, z, 1.0)
        out.append(y)
    assert out[tau - 1] == pytest.approx(1 - math.exp(-1), abs=0.01)
    assert out[-1] == pytest.approx(1.0, abs=1e-9)
    assert all(a < b for a, b in zip(out, out[1:300]))  # monotone, no overshoot


# ---------------------------------------------------------------- the env


def test_sensor_stage_stays_off_and_state_is_carried_only_when_needed(env, ref, standing):
    off = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    gyro_env = KickEnv(ref, _config("GyroState"))
    for e in (env, gyro_env):
        assert e.mjx_model.opt.disableflags & off
    info = standing["reset"].info
    assert info["foot_pos_prev"].shape == (2, 3) and info["foot_rot_prev"].shape == (2, 3, 3)
    assert info["pressure"].shape == (8,) and info["cleat_forces"].shape == (env.n_substeps, 8)
    data = standing["stand"].pipeline_state
    _, extra = gyro_env._observe(data, 0.5, {}, None)
    assert extra == {}
    _, extra = KickEnv(ref, _config("FootState"))._observe(data, 0.5, {}, None)
    assert extra == {}  # poses need no memory; velocities and pressures do
    _, extra = KickEnv(ref, _config("PressureState"))._observe(data, 0.5, {}, None)
    assert set(extra) == {"pressure_state", "pressure", "cleat_forces"}


def test_foot_pose_at_walkready_is_mujocos_sole_pose(env, standing):
    s = standing["reset"]
    lay = env.observation.layout()
    pose = np.asarray(s.obs[lay["foot_pose"]])
    pos, rot = _mujoco_feet(env, s.pipeline_state.qpos)
    np.testing.assert_allclose(pose, _pose_values(pos, rot), atol=2e-6)
    # The walkready stance: soles flat, 0.2 m apart, 0.4 m below and 5 cm in front of the trunk.
    np.testing.assert_allclose(pose, [0.05, 0.1, -0.4, 0, 0, 0, 0.05, -0.1, -0.4, 0, 0, 0], atol=1e-4)
    np.testing.assert_allclose(pose[6:], pose[:6] * np.array([1, -1, 1, -1, 1, -1]), atol=1e-4)
    # At reset the foot velocities are 0 and the filter rests on the reset's raw sample.
    np.testing.assert_array_equal(np.asarray(s.obs[lay["foot_velocity"]]), 0.0)
    np.testing.assert_allclose(s.obs[lay["pressure"]], np.asarray(s.info["cleat_forces"][0]) / 100.0, atol=1e-7)


def test_thesis_foot_frame_reports_the_ankle(env, ref, standing):
    thesis = KickEnv(ref, _config("FootState", thesis_foot_frame=True))
    assert thesis.observation_spec["components"][1] == {"name": "foot_pose_ankle", "size": 12}
    data = standing["one"].pipeline_state
    obs, _ = thesis._observe(data, 0.5, {}, None)
    ankle, _ = _mujoco_feet(env, data.qpos, bodies=True)
    sole, rot = _mujoco_feet(env, data.qpos)
    np.testing.assert_allclose(obs[1:], _pose_values(ankle, rot), atol=2e-6)
    # In the sole frame the ankle is (-0.0908, -+0.0152, +0.0529) away (deepkick.md sec. 4).
    np.testing.assert_allclose(np.einsum("kji,kj->ki", rot, ankle - sole),
                               [[-0.0908, -0.0152, 0.0529], [-0.0908, 0.0152, 0.0529]], atol=2e-3)


def test_foot_velocity_is_the_finite_difference_of_one_step(env, standing):
    s0, s1 = standing["reset"], standing["one"]
    p0, r0 = _mujoco_feet(env, s0.pipeline_state.qpos)
    p1, r1 = _mujoco_feet(env, s1.pipeline_state.qpos)
    lin = (p1 - p0) / env.dt
    ang = Rotation.from_matrix(r1 @ np.transpose(r0, (0, 2, 1))).as_rotvec() / env.dt
    want = np.concatenate([lin / 5.0, ang / (8 * math.pi)], axis=1).reshape(12)
    got = np.asarray(s1.obs[env.observation.layout()["foot_velocity"]])
    assert np.abs(want).max() > 1e-3, "the feet must move in this step for the test to mean something"
    np.testing.assert_allclose(got, want, atol=2e-5)
    np.testing.assert_allclose(s1.info["foot_pos_prev"], p1, atol=1e-6)


def test_pressure_filter_runs_every_substep(env, standing):
    s0, s1 = standing["reset"], standing["one"]
    b, a = scipy_signal.butter(1, 1.0 / (PHYSICS_HZ / 2))
    raw = np.concatenate([np.asarray(s0.info["cleat_forces"][:1]), np.asarray(s1.info["cleat_forces"])])
    assert raw.shape == (1 + env.n_substeps, 8) and raw.max() > 1.0  # the feet touched down
    want, _ = scipy_signal.lfilter(b, a, raw, axis=0, zi=scipy_signal.lfilter_zi(b, a)[:, None] * raw[:1])
    np.testing.assert_allclose(s1.info["pressure"], want[-1], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(s1.obs[env.observation.layout()["pressure"]], np.maximum(want[-1], 0) / 100,
                               atol=1e-6)


def test_standing_pressure_carries_the_robot_weight(env, standing):
    s = standing["stand"]
    m = env.mj_model
    weight = float(m.body_subtreemass[m.body(scene.ROOT_BODY).id]) * 9.81  # the robot, not the ball
    raw = np.asarray(s.info["cleat_forces"])
    assert raw.sum(axis=1) == pytest.approx(np.full(env.n_substeps, weight), rel=0.02)
    pressure = np.asarray(s.obs[env.observation.layout()["pressure"]])
    assert pressure.sum() * 100 == pytest.approx(weight, rel=0.02)  # settled after 1.5 s (9 time constants)
    assert pressure[:4].sum() == pytest.approx(pressure[4:].sum(), rel=0.2)  # both feet carry it


def test_cleat_forces_equal_mujocos_contact_sensors(env, standing):
    d = standing["stand"].pipeline_state
    raw = jax.jit(lambda dx: env.physics.raw_pressure(mjx.forward(env.mjx_model, dx)))(d)
    m = env.mj_model
    c = mujoco.MjData(m)
    for field in ("qpos", "qvel", "ctrl"):
        getattr(c, field)[:] = np.asarray(getattr(d, field), np.float64)
    mujoco.mj_forward(m, c)
    sensors = np.array([c.sensor(f"{name}_force").data[0] for name in scene.CLEATS])
    assert sensors.sum() > 30.0
    np.testing.assert_allclose(raw, sensors, atol=0.05, rtol=0.01)


def test_reset_clears_the_filter_and_the_previous_pose(env, fns, standing):
    stood = standing["stand"]
    assert float(stood.info["pressure"].sum()) > 30.0
    again = fns["reset_at"](jax.random.PRNGKey(1), 0.0)
    lay = env.observation.layout()
    np.testing.assert_allclose(again.info["pressure"], again.info["cleat_forces"][0], atol=1e-6)
    np.testing.assert_allclose(again.obs[lay["pressure"]], np.asarray(again.info["cleat_forces"][0]) / 100,
                               atol=1e-7)
    np.testing.assert_array_equal(np.asarray(again.obs[lay["foot_velocity"]]), 0.0)
