"""Tests of the action spaces, mainly the Cartesian action and its leg IK (run: .venv/bin/python -m pytest -q
jax_env/tests/test_actions.py). JAX IK vs Rust IK parity is orchestrator/tests/ik_parity.rs.

The env test compiles one Cartesian env step (about 1-2 min on 2 CPU cores, cached in .jax_cache).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jax_env.env import actions, ik
from jax_env.policy import export
from jax_env.support.config import Config
from jax_env.env.kick import ConfigError, KickEnv


def _quat_mat(q):
    w, x, y, z = np.moveaxis(np.asarray(q, np.float64), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


@pytest.fixture(scope="module")
def robot():
    return ik.RobotIK()


@pytest.fixture(scope="module")
def cart(ref, config, robot):
    return actions.CartesianAction.from_config(ref.joint_order, Config.from_dict(config).cartesian, robot)


@pytest.fixture(scope="module")
def ref_soles(ref):
    """The reference's sole poses relative to the trunk, from its world-frame arrays: p (T, 2, 3), R (T, 2, 3, 3)."""
    Rt = _quat_mat(ref.numpy("trunk_quat"))
    pt = ref.numpy("trunk_pos")
    ps, Rs = [], []
    for side in ("left", "right"):
        ps.append(np.einsum("tji,tj->ti", Rt, ref.numpy(f"{side}_sole_pos") - pt))
        Rs.append(np.einsum("tji,tjk->tik", Rt, _quat_mat(ref.numpy(f"{side}_sole_quat"))))
    return np.stack(ps, 1), np.stack(Rs, 1)


# ---------------------------------------------------------------------------------------------- mapping


def test_round_trip_action_pose_action(cart):
    a = jax.random.uniform(jax.random.PRNGKey(0), (500, 12), minval=-1.0, maxval=1.0)
    p, R = jax.jit(cart.poses)(a)
    assert p.shape == (500, 2, 3) and R.shape == (500, 2, 3, 3) and p.dtype == jnp.float32
    np.testing.assert_allclose(np.einsum("...ji,...jk->...ik", R, R), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-6)
    back = jax.jit(cart.from_poses)(p, R)
    np.testing.assert_allclose(back, a, atol=2e-5)


def test_box_bounds_and_clipping(cart, config):
    c = config["cartesian"]
    lc, lh = np.array(c["left_centre"]), np.array(c["left_half_extent"])
    rc, rh = np.array(c["right_centre"]), np.array(c["right_half_extent"])
    ang = math.radians(c["angle_range_deg"])
    p0, R0 = cart.poses(jnp.zeros(12))
    np.testing.assert_allclose(p0, np.stack([lc, rc]), atol=1e-7)
    np.testing.assert_allclose(R0, np.broadcast_to(np.eye(3), (2, 3, 3)), atol=1e-7)
    # a = +1: x and y at the box's positive faces, z at its LOWEST face (thesis convention), angles +range.
    p1, _ = cart.poses(jnp.ones(12))
    np.testing.assert_allclose(p1[0], lc + lh * [1, 1, -1], atol=1e-6)
    np.testing.assert_allclose(p1[1], rc + rh * [1, 1, -1], atol=1e-6)
    pm, _ = cart.poses(-jnp.ones(12))
    np.testing.assert_allclose(pm[0], lc - lh * [1, 1, -1], atol=1e-6)
    # Out-of-range actions are clipped onto the box.
    p7, R7 = cart.poses(7.0 * jnp.ones(12))
    np.testing.assert_allclose(p7, p1, atol=1e-7)
    # One angle at a time: roll, pitch, yaw = range * a, R = Rz Ry Rx.
    for k, axis in enumerate("xyz"):
        a = jnp.zeros(12).at[3 + k].set(0.5)
        _, R = cart.poses(a)
        want = ik.rpy_matrix(*[0.5 * ang if j == k else 0.0 for j in range(3)], xp=np)
        np.testing.assert_allclose(R[0], want, atol=1e-6, err_msg=axis)
    a = jnp.zeros(12).at[3:6].set(jnp.array([0.3, -0.6, 0.9]))
    _, R = cart.poses(a)
    r, p, y = 0.3 * ang, -0.6 * ang, 0.9 * ang
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    np.testing.assert_allclose(R[0], Rz @ Ry @ Rx, atol=1e-6)


def test_thesis_box_is_the_thesis_code_mapping(ref, robot):
    # deepkick.md sec. 3: x = 0.2 a, y_left = 0.1 (a + 1), y_right = 0.1 (a - 1), z = -0.08 (a + 4),
    # angles = (tau / 12) a.
    th = actions.CartesianAction(ref.joint_order, actions.THESIS_BOX, robot)
    a = np.asarray(jax.random.uniform(jax.random.PRNGKey(3), (50, 12), minval=-1.0, maxval=1.0))
    p, R = th.poses(jnp.asarray(a))
    np.testing.assert_allclose(p[:, 0, 0], 0.2 * a[:, 0], atol=1e-6)
    np.testing.assert_allclose(p[:, 0, 1], 0.1 * (a[:, 1] + 1), atol=1e-6)
    np.testing.assert_allclose(p[:, 1, 1], 0.1 * (a[:, 7] - 1), atol=1e-6)
    np.testing.assert_allclose(p[:, :, 2], -0.08 * (a[:, [2, 8]] + 4), atol=1e-6)
    want = ik.rpy_matrix(*(2 * math.pi / 12 * a[:, 3:6].T), xp=np)
    np.testing.assert_allclose(R[:, 0], want, atol=1e-6)


def test_default_box_contains_the_reference_with_margin(cart, ref, ref_soles, robot):
    p, R = ref_soles
    # The reference's world-frame soles are the FK of its joints from its trunk pose.
    fp, fR = robot.fk_np(ref.numpy("joint_pos")[0])
    np.testing.assert_allclose(fp, p[0], atol=1e-5)
    fpk, fRk = jax.vmap(robot.fk)(jnp.asarray(ref.numpy("joint_pos"), jnp.float32))
    np.testing.assert_allclose(fpk, p, atol=1e-5)
    np.testing.assert_allclose(fRk, R, atol=1e-5)
    rpy = np.stack(ik.matrix_rpy(R, xp=np), -1)
    coords = np.concatenate([p, rpy], -1).reshape(-1, 12)
    lo = np.minimum(cart.centre - cart.half_range, cart.centre + cart.half_range)
    hi = np.maximum(cart.centre - cart.half_range, cart.centre + cart.half_range)
    margin = np.minimum(coords - lo, hi - coords).min(0)
    assert np.all(margin[[0, 1, 2, 6, 7, 8]] >= 0.04 - 1e-6), margin
    assert np.all(margin[[3, 4, 5, 9, 10, 11]] >= math.radians(18)), np.degrees(margin)
    # The thesis code's box does not contain it (why the defaults differ, docs/deviations.md).
    th = actions.CartesianAction(ref.joint_order, actions.THESIS_BOX, robot)
    lo = np.minimum(th.centre - th.half_range, th.centre + th.half_range)
    hi = np.maximum(th.centre - th.half_range, th.centre + th.half_range)
    assert np.any(coords < lo - 1e-3) or np.any(coords > hi + 1e-3)


def test_spec_describes_the_mapping(cart, ref, robot):
    s = cart.spec()
    assert s["type"] == "cartesian" and s["size"] == 12 and s["joint_order"] == list(ref.joint_order)
    c = s["cartesian"]
    assert c["coordinates"] == list(actions.POSE_COORDINATES)
    assert c["euler"] == "sxyz" and c["on_ik_failure"] == "keep_previous" and c["frame"] == "base_link"
    assert c["sole_frames"] == ["l_sole", "r_sole"]
    np.testing.assert_allclose(c["centre"], cart.centre)
    np.testing.assert_allclose(c["half_range"], cart.half_range)
    assert c["half_range"][2] < 0 and c["half_range"][8] < 0 and min(np.abs(c["half_range"])) > 0
    np.testing.assert_allclose(c["half_range"][3:6], [math.radians(30)] * 3)
    # low/high = the joint limits the IK keeps, in target order.
    perm = [robot.joint_names.index(n) for n in ref.joint_order]
    np.testing.assert_allclose(s["low"], robot.lower[perm])
    np.testing.assert_allclose(s["high"], robot.upper[perm])
    # The exporter keeps it whole.
    assert export._check_action_meta(s, 12) == s
    with pytest.raises(ValueError):
        export._check_action_meta({k: v for k, v in s.items() if k != "cartesian"}, 12)


def test_bad_box_is_refused(ref, config, robot):
    for key, value in (("angle_range_deg", 95.0), ("left_half_extent", [0.2, 0.0, 0.1]),
                       ("right_centre", [0.1, -0.1])):
        box = dict(config["cartesian"], **{key: value})
        with pytest.raises(ValueError, match=key):
            actions.CartesianAction(ref.joint_order, box, robot)


# --------------------------------------------------------------------------------------------- IK use


def test_walkready_bias_commands_walkready(cart, ref):
    bias = cart.walkready_bias(ref.walkready)
    assert bias.dtype == np.float64 and np.all(np.abs(bias) < 1)
    q, ok = cart.solve(jnp.asarray(bias, jnp.float32))
    assert bool(ok)
    np.testing.assert_allclose(q, ref.walkready, atol=2e-5)
    # It is not the thesis's zeros (the box centre), which is another stance.
    q0, _ = cart.solve(jnp.zeros(12))
    assert np.max(np.abs(np.asarray(q0) - np.asarray(ref.walkready))) > 0.05


def test_ik_failure_keeps_previous_targets(cart, ref):
    prev = jnp.asarray(ref.walkready, jnp.float32) + 0.01
    bias = jnp.asarray(cart.walkready_bias(ref.walkready), jnp.float32)
    to_targets = jax.jit(cart.to_targets)
    # Reachable: the IK result, not the previous targets.
    q = to_targets(bias, prev)
    assert np.max(np.abs(np.asarray(q - prev))) > 5e-3
    np.testing.assert_allclose(q, ref.walkready, atol=1e-4)
    # Left sole 0.35 m ahead and at the lowest z: out of reach. Both legs keep their previous targets,
    # although the right leg's pose alone is reachable.
    far = bias.at[0].set(1.0).at[2].set(1.0)
    q_far, ok = jax.jit(cart.solve)(far)
    assert not bool(ok)
    np.testing.assert_array_equal(to_targets(far, prev), prev)
    # Same with the right leg out of reach.
    far_r = bias.at[6].set(1.0).at[8].set(1.0)
    np.testing.assert_array_equal(to_targets(far_r, prev), prev)
    # Batched: the rule holds per sample.
    both = to_targets(jnp.stack([bias, far]), jnp.stack([prev, prev]))
    np.testing.assert_allclose(both[0], q, atol=1e-6)
    np.testing.assert_array_equal(both[1], prev)
    # And under vmap, as in the batched env.
    vm = jax.jit(jax.vmap(cart.to_targets))(jnp.stack([bias, far]), jnp.stack([prev, prev]))
    np.testing.assert_array_equal(vm, both)
    with pytest.raises(TypeError):
        cart.to_targets(bias)


def test_demonstration_through_the_cartesian_action_commands_the_reference_joints(cart, ref, ref_soles):
    # Reference sole poses (relative to the trunk, from the file's world arrays) -> action -> IK.
    p, R = ref_soles
    a = jax.jit(cart.from_poses)(jnp.asarray(p, jnp.float32), jnp.asarray(R, jnp.float32))
    assert np.all(np.abs(np.asarray(a)) < 1.0), "the reference leaves the action box"
    garbage = jnp.full((p.shape[0], 12), 9.0)
    q = jax.jit(cart.to_targets)(a, garbage)
    assert np.all(np.asarray(q) != 9.0), "IK failed on a reference pose"
    err = np.abs(np.asarray(q) - ref.numpy("joint_pos")).max()
    # float32 IK: measured 1e-6 rad.
    assert err < 2e-5, f"reference joints through the Cartesian action: max error {err:.2e} rad"
    # The same through from_targets (FK of the joints), as env.reference_action does it.
    a2 = jax.jit(cart.from_targets)(jnp.asarray(ref.numpy("joint_pos"), jnp.float32))
    np.testing.assert_allclose(a2, a, atol=1e-5)


# ------------------------------------------------------------------------------------------------ env


@pytest.fixture(scope="module")
def cart_env(ref, config):
    cfg = dict(config)
    cfg["env"] = dict(config["env"], action="cartesian", rsi_ball="thesis")
    # The action mapping is the env's whatever steps the physics: MuJoCo C compiles in seconds.
    cfg["sim"] = dict(config["sim"], backend="mujoco")
    return KickEnv(ref, cfg)


def test_env_rejects_unknown_action_and_missing_box(ref, config):
    cfg = dict(config)
    cfg["env"] = dict(config["env"], action="polar")
    with pytest.raises(ConfigError, match="polar"):
        KickEnv(ref, cfg)
    cfg = {k: v for k, v in config.items() if k != "cartesian"}
    cfg["env"] = dict(config["env"], action="cartesian", rsi_ball="thesis")
    with pytest.raises(ConfigError, match="cartesian"):
        KickEnv(ref, cfg)


def test_cartesian_env_replays_the_demonstration_and_kicks(cart_env, ref):
    env = cart_env
    assert env.action.name == "cartesian" and env.action_size == 12
    assert env.action.spec()["type"] == "cartesian"
    np.testing.assert_allclose(env.walkready_bias(), env.action.walkready_bias(ref.walkready))
    reset = jax.jit(env.eval_reset)
    step = jax.jit(lambda s: env.step(s, env.demo_action(s)))
    s = reset(jax.random.PRNGKey(0))
    rows = []
    ctrl_err = 0.0
    leg_act = np.asarray(env._leg_act)
    for _ in range(env.episode_length):
        s = step(s)
        t = float(s.info["time"])
        # The commanded targets are the reference joints at this control instant (IK tolerance).
        q_ref = np.asarray(ref.at(t)["joint_pos"])
        ctrl_err = max(ctrl_err, float(np.abs(np.asarray(s.pipeline_state.ctrl)[leg_act] - q_ref).max()))
        rows.append({"time": t, "fallen": float(s.metrics["fallen"]), "dist": float(s.metrics["ball_distance"]),
                     "done": float(s.done)})
        if s.done:
            break
    t = np.array([r["time"] for r in rows])
    fallen = np.array([r["fallen"] for r in rows])
    during = t <= ref.duration + 1e-6
    print(f"\ncartesian demo: {len(rows)} steps, ball {rows[-1]['dist']:.3f} m, max ctrl error {ctrl_err:.2e} rad, "
          f"fell at {t[fallen > 0][0] if fallen.any() else None}")
    assert ctrl_err < 2e-5  # float32 IK tolerance (measured 7e-7 rad)
    assert not np.any(fallen[during]), "the Cartesian replay falls during the kick"
    assert max(r["dist"] for r in rows) > 0.5, f"ball moved only {rows[-1]['dist']:.3f} m"


# -------------------------------------------------------------------------------------------- residual


@pytest.fixture(scope="module")
def residual_env(ref, config):
    cfg = dict(config)
    cfg["env"] = dict(config["env"], action="residual", residual_scale=0.5)
    cfg["sim"] = dict(config["sim"], backend="mujoco")
    return KickEnv(ref, cfg)


def test_residual_mapping_adds_to_the_reference_and_clips(residual_env, ref):
    act = residual_env.action
    assert act.name == "residual" and act.size == 12
    np.testing.assert_array_equal(residual_env.walkready_bias(), np.zeros(12))
    q = np.asarray(ref.at(0.9)["joint_pos"])
    np.testing.assert_allclose(act.to_targets(jnp.zeros(12), None, q), q, atol=1e-7)
    a = np.linspace(-1.0, 1.0, 12)
    np.testing.assert_allclose(act.to_targets(a, None, q), np.clip(q + 0.5 * a, act.low, act.high), atol=1e-6)
    # Beyond [-1, 1] the action is clipped, and the targets never leave the joint limits.
    big = act.to_targets(jnp.full(12, 7.0), None, q)
    np.testing.assert_allclose(big, np.clip(q + 0.5, act.low, act.high), atol=1e-6)
    np.testing.assert_allclose(act.from_targets(act.to_targets(0.3 * a, None, q), q), 0.3 * a, atol=1e-5)
    with pytest.raises(TypeError, match="reference"):
        act.to_targets(jnp.zeros(12))
    # One scale per joint.
    per = actions.ResidualAction(act.joint_names, act.low, act.high, np.linspace(0.1, 1.2, 12),
                                 ref.numpy("time"), ref.numpy("joint_pos"))
    np.testing.assert_allclose(per.to_targets(jnp.ones(12), None, q),
                               np.clip(q + np.linspace(0.1, 1.2, 12), act.low, act.high), atol=1e-6)


def test_residual_env_reads_the_reference_at_the_next_control_instant(residual_env, ref):
    env = residual_env
    reset_at = jax.jit(env.reset_at)  # one compile for the four start times (eager mjx is minutes)
    for t0 in (0.0, 0.5, float(ref.time[17]), float(ref.duration) - 0.01):
        s = reset_at(jax.random.PRNGKey(1), t0)
        q_next = np.asarray(ref.at(t0 + env.dt)["joint_pos"])
        np.testing.assert_allclose(env.targets(s, jnp.zeros(12)), q_next, atol=1e-6)
        # demo_action is the zero residual: the same targets as the joint action's replay.
        np.testing.assert_allclose(env.demo_action(s), np.zeros(12), atol=1e-6)


def test_residual_spec_carries_the_reference_table(residual_env, ref):
    spec = residual_env.action.spec()
    assert spec["type"] == "residual" and spec["residual"]["clock"] == "next_control_instant"
    np.testing.assert_allclose(spec["residual"]["time"], ref.numpy("time"), atol=1e-6)
    np.testing.assert_allclose(spec["residual"]["joint_pos"], ref.numpy("joint_pos"), atol=1e-6)
    assert export._check_action_meta(spec, 12)["residual"]["scale"] == [0.5] * 12
    bad = dict(spec, residual=dict(spec["residual"], time=spec["residual"]["time"][::-1]))
    with pytest.raises(ValueError, match="increase"):
        export._check_action_meta(bad, 12)


def test_residual_scale_is_checked(ref, config):
    for scale in (0.0, -0.2, [0.5] * 11, float("nan")):
        cfg = dict(config)
        cfg["env"] = dict(config["env"], action="residual", residual_scale=scale)
        with pytest.raises(ConfigError, match="residual_scale"):
            KickEnv(ref, cfg)
