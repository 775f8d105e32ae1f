"""The physics backends (jax_env.env.physics): MuJoCo C worlds behind the same kick env as MJX.

Parity: on recorded actions (the demonstration, the shipped residual-kick-gpu policy, a random policy,
and the demonstration under both kinds of push), the MJX env and the MuJoCo C env give the same
observations (ComprehensiveState: every component), rewards, terminations and ball path for 35
control steps, at one solver setting (MuJoCo's converged default: unconverged Newton solvers of the
two implementations part from the second step on, BENCHMARKS.md "The MuJoCo C backend").
The MuJoCo C side also has its own checks: its results do not depend on the thread count, and a
world whose physics MuJoCo C rejects ends its episode as MJX's NaN does.
"""

from __future__ import annotations

import copy
import math
import tomllib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from _common import REPO, default_config
from jax_env.policy import export
from jax_env.env import perturbations, physics, scene
from jax_env.support.config import Config
from jax_env.env.kick import KickEnv
from jax_env.env.reference import load_reference

SHIPPED = REPO / "policies" / "residual-kick-gpu"
STEPS = 35  # past the 30 control steps the contract asks for; the foot reaches the ball at about 35


def shipped_config(**sim) -> dict:
    """The shipped policy's run config layered over the defaults (as the orchestrator resolves it),
    with the ComprehensiveState observation (the policy itself reads its first component, the phase)."""
    cfg = default_config()
    with open(SHIPPED / "config.toml", "rb") as f:
        for section, values in tomllib.load(f).items():
            cfg[section].update(values)
    cfg["sim"].update(sim)
    cfg["env"]["observation"] = "ComprehensiveState"
    return cfg


def converged(backend: str) -> dict:
    return shipped_config(backend=backend, solver_iterations=100, ls_iterations=50, mujoco_iterations=100,
                          mujoco_ls_iterations=50)


@pytest.fixture(scope="module")
def reference():
    return load_reference(SHIPPED / "reference" / "reference.safetensors")


@pytest.fixture(scope="module")
def mujoco_env(reference):
    env = KickEnv(reference, converged("mujoco"))
    env.precompute_resets()
    return env


def _rollout(env: KickEnv, actions: np.ndarray, pushes: np.ndarray):
    """Open-loop rollouts from kick time 0 of actions (B, T, 12) with pushes (B, 5) = (time, force xyz,
    every_substep): per-step obs, reward, done, ball position and the metrics."""

    def one(acts, push):
        s = env.with_push(env.eval_reset(jax.random.PRNGKey(0)), push[0], push[1:4], push[4])

        def body(s, a):
            s = env.step(s, a)
            ball = s.pipeline_state.qpos[env._ball_qadr:env._ball_qadr + 3]
            return s, (s.obs, s.reward, s.done, ball, s.metrics["ball_distance"], s.metrics["fallen"])

        return jax.lax.scan(body, s, acts)[1]

    out = jax.jit(jax.vmap(one))(jnp.asarray(actions, jnp.float32), jnp.asarray(pushes, jnp.float32))
    return [np.asarray(x) for x in out]


@pytest.fixture(scope="module")
def recorded(mujoco_env):
    """(actions, pushes): the demonstration (residual 0), the shipped policy's closed-loop actions in
    the MuJoCo C env, a random policy, and the demonstration pushed (30 N sustained from 0.3 s; 80 N on
    the first substep of each step from 0.5 s, the thesis's push)."""
    env = mujoco_env
    policy = export.load_policy(SHIPPED / "policy.safetensors")
    step = jax.jit(env.step)
    s = jax.jit(env.eval_reset)(jax.random.PRNGKey(0))
    acts = []
    for _ in range(STEPS):
        a = export.act(policy, np.asarray(s.obs)[:1])  # the policy's PhaseState: the first component
        acts.append(a)
        s = step(s, jnp.asarray(a, jnp.float32))
    demo = np.zeros((STEPS, 12))
    rand = np.random.default_rng(0).uniform(-0.4, 0.4, (STEPS, 12))
    actions = np.stack([demo, np.asarray(acts), rand, demo, demo])
    none = [0.0, 0.0, 0.0, 0.0, 1.0]
    pushes = np.asarray([none, none, none, [0.3, 0.0, 30.0, 0.0, 1.0], [0.5, -80.0, 0.0, 0.0, 0.0]])
    return actions, pushes


@pytest.fixture(scope="module")
def both(reference, mujoco_env, recorded):
    mjx_env = KickEnv(reference, converged("mjx"))
    mjx_env.precompute_resets()
    return _rollout(mjx_env, *recorded), _rollout(mujoco_env, *recorded)


def test_backends_agree_on_recorded_actions(both):
    (o1, r1, d1, b1, dist1, f1), (o2, r2, d2, b2, dist2, f2) = both
    # The cases differ: the check below is not comparing five copies of one rollout.
    assert np.abs(o2[1] - o2[0]).max() > 1e-2 and np.abs(o2[2] - o2[0]).max() > 1e-2
    assert np.abs(o2[3] - o2[0]).max() > 1e-3 and np.abs(o2[4] - o2[0]).max() > 1e-3
    # Observations (trunk orientation, gyro, foot poses and velocities, filtered cleat forces [N]).
    # Measured 2026-12-22: obs 1.7e-5, reward 1.0e-5, ball 6.6e-6 m at most (float32 MJX vs float64 C).
    np.testing.assert_allclose(o2, o1, atol=2e-4, rtol=1e-4)
    np.testing.assert_allclose(r2, r1, atol=1e-4)
    np.testing.assert_array_equal(d2, d1)
    np.testing.assert_array_equal(f2, f1)
    np.testing.assert_allclose(b2, b1, atol=5e-5)
    np.testing.assert_allclose(dist2, dist1, atol=5e-5)
    # The deviations measured (BENCHMARKS.md), for the record of this run.
    print(f"max |MuJoCo C - MJX|: obs {np.abs(o2 - o1).max():.2e}, reward {np.abs(r2 - r1).max():.2e}, "
          f"ball {np.abs(b2 - b1).max():.2e} m; falls {f2.any(axis=1).tolist()}")


def test_warp_backend_agrees_with_mujoco_c_on_recorded_actions(reference, recorded, both):
    # MuJoCo Warp (sim.backend = "warp", MJX's warp implementation; its kernels run on the CPU here)
    # against converged MuJoCo C on the same five cases: demonstration, shipped policy, random actions,
    # a sustained push and the thesis's first-substep push.
    env = KickEnv(reference, converged("warp"))
    assert env.physics.name == "warp" and env.mj_model.opt.iterations == 100
    env.precompute_resets()
    o1, r1, d1, b1, dist1, f1 = _rollout(env, *recorded)
    o2, r2, d2, b2, dist2, f2 = both[1]
    # Measured 2026-12-22: obs 2e-5, ball 3e-6 m at most over the demonstration (float32 vs float64).
    np.testing.assert_allclose(o1, o2, atol=2e-4, rtol=1e-4)
    np.testing.assert_allclose(r1, r2, atol=1e-4)
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_allclose(b1, b2, atol=5e-5)
    np.testing.assert_allclose(dist1, dist2, atol=5e-5)
    print(f"max |MuJoCo C - MuJoCo Warp|: obs {np.abs(o2 - o1).max():.2e}, ball {np.abs(b2 - b1).max():.2e} m")


def test_mujoco_backend_is_the_same_for_any_thread_count(reference, recorded, monkeypatch):
    actions, pushes = recorded
    runs = []
    for threads in ("1", "3"):
        monkeypatch.setenv(physics.THREADS_ENV, threads)
        env = KickEnv(reference, converged("mujoco"))
        assert env.physics.threads == int(threads)
        env.precompute_resets()
        runs.append(_rollout(env, actions[:, :8], pushes))
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_mujoco_backend_uses_its_converged_solver_and_checks_the_thread_setting(monkeypatch):
    cfg = Config.from_dict(converged("mujoco")).replace(sim={"mujoco_iterations": 77, "mujoco_ls_iterations": 33,
                                                              "solver_iterations": 3, "ls_iterations": 5})
    m = scene.build_model(cfg.sim)
    assert (m.opt.iterations, m.opt.ls_iterations, m.opt.tolerance) == (77, 33, 1e-8)
    assert cfg.sim.physics()["backend"] == "mujoco" and cfg.sim.physics_label() == "MuJoCo C, Newton 77 / 33"
    monkeypatch.setenv(physics.THREADS_ENV, "zero")
    with pytest.raises(ValueError, match="DEEPKICK_MUJOCO_THREADS"):
        physics.mujoco_threads()


def test_the_elliptic_cone_keeps_a_rolling_balls_direction_and_the_pyramid_does_not():
    # sim.friction_cone: MuJoCo's pyramid is anisotropic, so a ball that leaves at an angle to the
    # contact frame's axes curves (and rolls farther the more diagonal it goes); the elliptic cone is not.
    def travel(cone: str, launch_deg: float):
        sim = Config.from_dict(converged("mujoco")).replace(sim={"friction_cone": cone}).sim
        m = scene.build_model(sim)
        assert m.opt.cone == (mujoco.mjtCone.mjCONE_ELLIPTIC if cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL)
        d = mujoco.MjData(m)
        j = m.joint(scene.BALL_BODY)
        a, v = m.jnt_qposadr[j.id], m.jnt_dofadr[j.id]
        d.qpos[a:a + 3] = [1.0, 1.0, scene.BALL_RADIUS]  # clear of the robot
        th = math.radians(launch_deg)
        d.qvel[v:v + 3] = [2.0 * math.cos(th), 2.0 * math.sin(th), 0.0]  # sliding, not yet rolling
        for _ in range(int(1.5 * sim.physics_hz)):
            mujoco.mj_step(m, d)
        x, y = d.qpos[a] - 1.0, d.qpos[a + 1] - 1.0
        return math.hypot(x, y), math.degrees(math.atan2(y, x))

    (d0, a0), (d10, a10) = travel("elliptic", 0.0), travel("elliptic", 10.0)
    assert abs(a10 - 10.0) < 0.1 and abs(a0) < 0.1 and d10 == pytest.approx(d0, rel=1e-3)
    (p0, _), (p10, b10) = travel("pyramidal", 0.0), travel("pyramidal", 10.0)
    assert b10 > 15.0 and p10 > 1.05 * p0
    labels = [Config.from_dict(converged("mujoco")).replace(sim={"friction_cone": c}).sim for c in ("pyramidal", "elliptic")]
    assert [s.physics()["cone"] for s in labels] == ["pyramidal", "elliptic"]
    assert labels[1].physics_label() == "MuJoCo C, Newton 100 / 50, elliptic cone"


def test_domain_randomisation_scales_friction_mass_and_kp_alike_in_every_backend(reference):
    # perturb.*_scale: a perturbed episode draws its factors from a stream of its own; the env steps
    # with them; each backend's step with them equals the step of a model scaled by hand.
    x = np.array([0.3, 0.2, 0.4])
    cfg = Config.from_dict(converged("mujoco")).replace(
        perturb={"evaluation": True, "friction_scale": 0.3, "mass_scale": 0.2, "kp_scale": 0.4})
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    draws = jax.jit(jax.vmap(lambda k: perturbations.draw(k, cfg.perturb, 1.5)))(keys)
    dyn = np.asarray(draws.dynamics)
    assert np.all(np.abs(dyn - 1.0) <= x) and np.all(dyn.min(axis=0) < 1.0 - 0.5 * x)
    assert np.all(dyn.max(axis=0) > 1.0 + 0.5 * x)
    plain = jax.jit(jax.vmap(lambda k: perturbations.draw(k, Config.from_dict(converged("mujoco")).perturb, 1.5)))(keys)
    np.testing.assert_array_equal(np.asarray(plain.push_force), np.asarray(draws.push_force))  # other draws kept
    np.testing.assert_array_equal(np.asarray(plain.dynamics), np.ones((64, 3)))

    env = KickEnv(reference, cfg)
    s = jax.jit(env.perturbed_reset)(jax.random.PRNGKey(1))
    dyn = np.asarray(s.info["dynamics"])
    assert np.all(dyn != 1.0), dyn
    step = jax.jit(env.step)
    nominal_info = dict(s.info, dynamics=jnp.ones(3, jnp.float32))
    moved = np.asarray(step(s, jnp.zeros(12)).pipeline_state.qpos)
    as_nominal = np.asarray(step(s.replace(info=nominal_info), jnp.zeros(12)).pipeline_state.qpos)
    assert np.max(np.abs(moved - as_nominal)) > 1e-5

    m0 = env.mj_model
    ids = physics._Indices(m0)
    g, t, a = ids.floor_friction_geoms, ids.trunk_body, ids.leg_actuators
    assert {m0.geom(i).name for i in g} == {"floor", "l_foot_plate", "r_foot_plate",
                                            *(f"{c}_cleat" for c in scene.CLEATS)}
    m = copy.deepcopy(m0)
    m.geom_friction[g, 0] *= dyn[0]
    m.body_mass[t] *= dyn[1]
    m.body_inertia[t] *= dyn[1]
    m.actuator_gainprm[a, 0] *= dyn[2]
    m.actuator_biasprm[a, 1] *= dyn[2]
    d = mujoco.MjData(m0)
    d.qpos[:] = m0.qpos0
    d.qpos[2] = 0.43  # dropped onto the floor, the legs' servos pulling towards bent knees
    d.ctrl[a] = 0.3
    mujoco.mj_forward(m0, d)
    f, factors = jnp.zeros(3), jnp.asarray(dyn, jnp.float32)
    for backend, tol, nsub in (("mujoco", 1e-6, env.n_substeps), ("mjx", 2e-4, 2), ("warp", 2e-4, 2)):
        phys = physics.make_physics(m0, backend, nsub)
        by_hand = physics.make_physics(m, backend, nsub)
        s0 = phys.from_mj_data(d)
        scaled = np.asarray(jax.jit(lambda s: phys.step(s, f, 1.0, False, factors)[0].qpos)(s0))
        hand = np.asarray(jax.jit(lambda s: by_hand.step(s, f, 1.0, False)[0].qpos)(by_hand.from_mj_data(d)))
        np.testing.assert_allclose(scaled, hand, atol=tol, err_msg=backend)
        if backend == "mujoco":  # each world's model holds its factors, and a nominal call restores it
            b = next(iter(phys._batches.values()))
            np.testing.assert_allclose(b.expand("geom_friction")[0, g, 0], m.geom_friction[g, 0])
            np.testing.assert_allclose(b.expand("actuator_gainprm")[0, a, 0], m.actuator_gainprm[a, 0])
            nominal = np.asarray(jax.jit(lambda s: phys.step(s, f, 1.0, False)[0].qpos)(s0))
            assert np.max(np.abs(scaled - nominal)) > 1e-4
            np.testing.assert_allclose(b.expand("body_mass")[0, t], m0.body_mass[t])


def test_rejected_physics_ends_the_episode_as_nan(mujoco_env):
    env = mujoco_env
    s = jax.jit(env.eval_reset)(jax.random.PRNGKey(0))
    # MuJoCo C refuses a velocity above its limit (and would reset the world silently).
    wild = s.replace(pipeline_state=s.pipeline_state.replace(qvel=s.pipeline_state.qvel.at[6].set(1e12)))
    for _ in range(2):  # the same world rejected on consecutive calls is caught every time
        out = jax.jit(env.step)(wild, jnp.zeros(12))
        assert float(out.metrics["nan"]) == 1.0 and float(out.done) == 1.0 and float(out.reward) == 0.0
        np.testing.assert_array_equal(np.asarray(out.pipeline_state.qpos), np.asarray(wild.pipeline_state.qpos))
    ok = jax.jit(env.step)(s, jnp.zeros(12))
    assert float(ok.metrics["nan"]) == 0.0 and float(ok.done) == 0.0
