"""Tests of the thesis evaluation (jax_env.evaluation.evaluate): scripted cases through the real env on the real
demonstration (target/test-data/ref/reference.safetensors, written by scripts/test), in
converged MuJoCo C, the physics `orchestrator eval` gives its figures in (the evaluation code is the
same for either backend; test_physics.py checks that the backends' envs agree).

Each rollout variant compiles once (seconds: the physics is behind a callback): the plain
demonstration (1 episode), the pushed demonstration (4 episodes, one compilation for every force and push
mode) and the exported policy (1 episode).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from jax_env.evaluation import evaluate as E
from jax_env.evaluation import push_sweep, run_metrics
from jax_env.env.kick import KickEnv

PUSH_EPISODES = 4


@pytest.fixture(scope="module")
def config(config):
    """The defaults on the backend `orchestrator eval` runs (MuJoCo C, its converged solver)."""
    return dict(config, sim=dict(config["sim"], backend="mujoco"))


@pytest.fixture(scope="module")
def env(ref, config):
    e = KickEnv(ref, config)
    e.precompute_resets()  # as the commands do: the rollouts gather their first state
    return e


@pytest.fixture(scope="module")
def demo(env):
    return E.evaluate(env, None, episodes=1, seed=0, demonstration=True)


@pytest.fixture(scope="module")
def demo_rollout(env):
    return E.rollout(env, None, episodes=1, seed=0, demonstration=True)


@pytest.fixture(scope="module")
def hold_policy(env, config, tmp_path_factory):
    return E.write_constant_policy(env, tmp_path_factory.mktemp("hold") / "policy.safetensors")


def test_the_default_demonstration_kicks_1_10_m_and_stands_as_the_readme_says(demo, env):
    assert demo["demonstration"] is True and demo["episodes"] == 1 and demo["nan_episodes"] == 0
    # README, "The learned kicks": push_robust.toml in converged MuJoCo C kicks 1.102 m, never falls and
    # is stable after 2.433 s. Unpushed episodes are deterministic and identical, so one stands for the
    # table's 100.
    assert demo["ball_distance"]["mean"] == pytest.approx(1.102, abs=0.002)
    assert demo["fall_rate"] == 0.0 and demo["per_episode"]["fall_time"][0] is None, demo["per_episode"]
    assert demo["kick_duration"] == pytest.approx(env.reference.duration)
    tts = demo["time_to_stability"]
    assert tts["rule"] == "abs" and tts["threshold"] == 0.1 and tts["episodes"] == 1
    # The end of the last policy step with |w_i| > 0.1 rad/s: step 73 of 1/30 s.
    assert tts["mean"] == pytest.approx(2.433, abs=env.dt / 2)
    # Episode bookkeeping is as before (train.py / bridge.py read these).
    for k in ("ball_distance", "fall_rate", "episode_reward", "episode_length", "per_episode"):
        assert k in demo
    assert 1 <= demo["episode_length"]["max"] <= env.episode_length


def test_rollout_records_the_states_evaluate_summarises(demo_rollout, demo, env):
    q, t, active = demo_rollout["qpos"], demo_rollout["time"], demo_rollout["active"]
    assert q.shape[:2] == (env.episode_length + 1, 1) and q.shape[2] == env.mj_model.nq
    assert t[0, 0] == pytest.approx(0.0) and t[1, 0] == pytest.approx(env.dt, abs=1e-6)
    last = int(np.nonzero(active[:, 0])[0][-1])
    assert last == demo["per_episode"]["episode_length"][0]
    ball = env.mj_model.jnt_qposadr[env.mj_model.joint("ball").id]
    start = np.asarray(env.reference.ball_start)[:2]
    assert np.linalg.norm(q[last, 0, ball:ball + 2] - start) == pytest.approx(demo["ball_distance"]["mean"], abs=1e-4)
    # The launch direction is the ball's travel from its start to where it lies, against the goal (+x
    # here: kick.direction = 0), for a kick that stood.
    d = q[last, 0, ball:ball + 2] - start
    err = demo["per_episode"]["direction_error_deg"][0]
    if demo["fall_rate"] == 0.0:
        assert err == pytest.approx(np.degrees(np.arctan2(d[1], d[0])), abs=0.05)
        assert demo["launch_direction"]["abs_error_deg"]["mean"] == pytest.approx(abs(err))
        assert demo["launch_direction"]["episodes"] == 1
    else:
        assert err is None and demo["launch_direction"]["episodes"] == 0


def test_launch_error_is_the_signed_angle_from_the_goal():
    goal = np.array([0.0, 1.0])  # kick to the robot's left
    disp = np.array([[0.0, 2.0], [1.0, 1.0], [-1.0, 1.0], [0.0, -1.0], [-1.0, 0.0]])
    np.testing.assert_allclose(E.launch_error_deg(disp, goal), [0.0, -45.0, 45.0, 180.0, 90.0], atol=1e-9)


def test_walkready_policy_barely_moves_the_ball(hold_policy, env):
    loaded = E.load_policy(hold_policy)
    # The file really commands walkready: its action is the walkready bias whatever the observation.
    a = np.asarray(E.policy_from_loaded(loaded)(jnp.zeros((2, env.observation_size))))
    np.testing.assert_allclose(a, np.tile(np.clip(env.walkready_bias(), -1, 1), (2, 1)), atol=1e-6)
    r = E.evaluate(env, hold_policy, episodes=1, seed=0)
    assert r["demonstration"] is False and r["nan_episodes"] == 0
    assert r["ball_distance"]["max"] < 0.1


def test_policy_and_demonstration_in_one_rollout_equal_separate_ones(hold_policy, demo, env):
    # Training ends with this side-by-side evaluation; it must give what the two separate ones give.
    learned, demonstration = E.evaluate_with_demonstration(env, hold_policy, episodes=1, seed=0)
    alone = E.evaluate(env, hold_policy, episodes=1, seed=0)
    for mine, ref in ((learned, alone), (demonstration, demo)):
        assert mine["demonstration"] is ref["demonstration"]
        for k in ("ball_distance", "episode_reward", "episode_length"):
            for stat in ("mean", "min", "max"):
                # Another batch size gives other float32 rounding, summed over 90 steps.
                assert mine[k][stat] == pytest.approx(ref[k][stat], rel=1e-4, abs=1e-3), (k, stat)
        assert mine["fall_rate"] == ref["fall_rate"]
        for a, b in zip(mine["per_episode"]["fall_time"], ref["per_episode"]["fall_time"], strict=True):
            assert (a is None and b is None) or a == pytest.approx(b, abs=env.dt + 1e-5)  # a fall: +-1 step
    # The two halves really are different controllers: the demonstration kicks, walkready does not.
    assert demonstration["ball_distance"]["mean"] > 0.5 > learned["ball_distance"]["mean"]


def test_time_to_stability_rules():
    w = jnp.asarray([[0.0, 0.0, 0.0], [0.05, -0.09, 0.02], [-0.5, 0.0, 0.0], [0.0, 0.2, -0.3]])
    assert E.unstable(w, "abs").tolist() == [False, False, True, True]
    # The thesis compared signed values: a fast negative rotation alone did not count.
    assert E.unstable(w, "thesis").tolist() == [False, False, False, True]
    with pytest.raises(ValueError, match="stable_rule"):
        E.unstable(w, "max")


def test_push_episodes_differ_and_the_thesis_push_is_weaker(env, demo_rollout):
    force = 30.0
    zero = E.rollout(env, None, episodes=PUSH_EPISODES, seed=3, demonstration=True, push=0.0)
    window = E.rollout(env, None, episodes=PUSH_EPISODES, seed=3, demonstration=True, push=force, push_mode="window")
    thesis = E.rollout(env, None, episodes=PUSH_EPISODES, seed=3, demonstration=True, push=force, push_mode="thesis")

    # With no force the pushed step is the env's step: the same kick as the plain rollout. They are two
    # XLA programs, rounding apart by about 1e-7, and where one of the constraint solver's tolerance
    # tests lies between them such a difference tips it: the kick is then 2e-4 apart at once and up to
    # 1e-2 by its end (a 1e-7 m shift of the start does the same), so it is compared to a centimetre.
    k = int(round(env.reference.duration / env.dt))
    a = env._ball_qadr
    for part in (slice(0, a), slice(a, a + 3)):  # the robot; the ball's position (its spin is chaotic)
        np.testing.assert_allclose(zero["qpos"][:k, 0, part], demo_rollout["qpos"][:k, 0, part], atol=1e-2)
    assert np.all(zero["episode"]["push_steps"] == zero["episode"]["push_steps"][0])

    pt, pd = window["episode"]["push_time"], window["episode"]["push_direction"]
    np.testing.assert_array_equal(pt, thesis["episode"]["push_time"])  # same seed, same pushes
    assert np.all((pt >= 0) & (pt <= env.reference.duration)) and np.all(np.abs(pd) <= math.pi)
    assert len(set(np.round(pt, 6))) == PUSH_EPISODES and len(set(np.round(pd, 6))) == PUSH_EPISODES

    # Episodes now differ (without a push they are identical).
    trunk_end = window["qpos"][-1, :, 0:2]
    assert np.ptp(trunk_end[:, 0]) + np.ptp(trunk_end[:, 1]) > 1e-2

    # How far the push moved the trunk by the end of its window, against the unpushed kick.
    def displacement(r):
        out = []
        for e in range(PUSH_EPISODES):
            times = r["time"][:, e]
            i = int(np.searchsorted(times, pt[e] + E.PUSH_WINDOW_S - 1e-4))
            i = min(i, int(np.nonzero(r["active"][:, e])[0][-1]))
            out.append(np.linalg.norm(r["qpos"][i, e, 0:2] - zero["qpos"][i, e, 0:2]))
        return np.asarray(out)

    d_window, d_thesis = displacement(window), displacement(thesis)
    assert np.all(d_window > 0.01), d_window
    assert np.all(d_thesis < d_window), (d_thesis, d_window)


def test_push_summary_reports_the_impulse(env):
    force = 30.0
    n_sub = env.n_substeps
    for mode, per_step in (("window", env.dt), ("thesis", env.dt / n_sub)):
        r = E.evaluate(env, None, episodes=PUSH_EPISODES, seed=3, demonstration=True, push=force, push_mode=mode)
        assert r["push"]["force"] == force and r["push"]["mode"] == mode
        # At most 10 policy steps (1/3 s) are pushed, fewer when the episode ends first.
        assert r["push"]["impulse"]["max"] <= force * 10 * per_step + 1e-3
        assert r["push"]["impulse"]["max"] >= force * per_step - 1e-3
        assert len(r["per_episode"]["push_time"]) == PUSH_EPISODES


def test_first_step_reaching_35_from_metrics_csv(tmp_path):
    p = tmp_path / "metrics.csv"
    p.write_text(
        "step,kind,elapsed_s,eval/episode_reward,training/sps\n"
        "0,eval,1.0,10.5,\n"
        "1000,train,2.0,,300\n"
        "2000,eval,3.0,34.99,\n"
        "2500,eval,3.5,,\n"  # an eval row without the reward
        "3000,eval,4.0,35.0,\n"
        "4000,eval,5.0,20.0,\n"
        "5000,eval,6.0,41.0,\n"
    )
    r = run_metrics.first_step_reaching(p)
    assert r["step"] == 3000 and r["threshold"] == 35.0 and r["note"] is None
    assert run_metrics.first_step_reaching(p, threshold=40)["step"] == 5000
    # A train row with a high value in the column does not count: only evaluations do.
    q = tmp_path / "train_only.csv"
    q.write_text("step,kind,eval/episode_reward\n100,train,50\n200,eval,3\n")
    r = run_metrics.first_step_reaching(q)
    assert r["step"] is None and r["note"] == "not reached"
    r = run_metrics.first_step_reaching(tmp_path / "none.csv")
    assert r["step"] is None and "no none.csv" in r["note"]
    bad = tmp_path / "bad.csv"
    bad.write_text("step,kind,reward\n1,eval,40\n")
    with pytest.raises(ValueError, match="eval/episode_reward"):
        run_metrics.first_step_reaching(bad)


def test_errors_are_clear(env, tmp_path, config):
    with pytest.raises(ValueError, match="episodes must be positive"):
        E.evaluate(env, None, episodes=0, demonstration=True)
    with pytest.raises(ValueError, match="push must be a force"):
        E.evaluate(env, None, episodes=1, demonstration=True, push=-5)
    with pytest.raises(ValueError, match="push_mode"):
        E.evaluate(env, None, episodes=1, demonstration=True, push=5, push_mode="once")
    with pytest.raises(ValueError, match="stable_rule"):
        E.evaluate(env, None, episodes=1, demonstration=True, stable_rule="max")
    with pytest.raises(ValueError, match="needs a policy"):
        E.evaluate(env, None, episodes=1)
    with pytest.raises(FileNotFoundError, match="policy file not found"):
        E.evaluate(env, str(tmp_path / "missing.safetensors"), episodes=1)
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a policy at all")
    with pytest.raises(ValueError, match="junk.safetensors"):
        E.evaluate(env, str(junk), episodes=1)


def test_policy_of_another_observation_is_refused(env, config, tmp_path):
    import copy

    cfg = copy.deepcopy(config)
    other = "GyroState" if env.observation_size != 6 else "PhaseState"
    cfg["env"]["observation"] = other
    other_env = KickEnv(env.reference, cfg)
    path = E.write_constant_policy(other_env, tmp_path / "p.safetensors")
    with pytest.raises(ValueError, match="observations"):
        E.evaluate(env, path, episodes=1)


def test_a_precompiled_side_by_side_evaluation_only_runs(hold_policy, env, config, caplog):
    # Training compiles its final evaluation ahead, for a policy of the trained shapes but other values
    # (bridge.train_and_evaluate); the evaluation afterwards must run without compiling, with the same
    # result as one compiled for the real policy.
    import jax

    from jax_env.policy import export

    loaded = export.load_policy(hold_policy)
    blank = export.LoadedPolicy(np.zeros_like(loaded.obs_mean), np.ones_like(loaded.obs_std),
                                [(np.zeros_like(k), np.zeros_like(b)) for k, b in loaded.layers],
                                loaded.activation, loaded.obs_clip, {})
    fresh = KickEnv(env.reference, config)  # its own cache of compiled rollouts
    fresh.precompute_resets()
    caplog.set_level("WARNING", logger="jax._src.interpreters.pxla")
    with jax.log_compiles():
        E.lower_with_demonstration(fresh, blank, episodes=1).compile()
    assert "Compiling jit(run)" in caplog.text  # the rollout is called `run`
    caplog.clear()
    with jax.log_compiles():
        learned, demonstration = E.evaluate_with_demonstration(fresh, loaded, episodes=1, seed=0)
    assert "Compiling jit(run)" not in caplog.text
    expected = E.evaluate_with_demonstration(env, loaded, episodes=1, seed=0)
    for mine, ref in zip((learned, demonstration), expected):
        assert mine["per_episode"] == ref["per_episode"]


def test_push_sweep_is_the_single_push_tests_side_by_side(env, hold_policy, demo):
    """One batched sweep (policy and demonstration x both push modes x 3 forces x 4 episodes) gives
    what the separate push evaluations give: the same draws for every force, force 0 = no push."""
    forces = [0.0, 30.0, 150.0]
    sw = push_sweep.push_sweep(env, hold_policy, forces, episodes=PUSH_EPISODES, seed=3)
    assert sw["forces"] == forces and sw["episodes"] == PUSH_EPISODES and sw["nan_episodes"] == 0
    assert set(sw["curves"]) == {"policy", "demonstration"}
    for src in sw["curves"].values():
        assert set(src) == {"window", "thesis"}
        for cur in src.values():
            assert all(len(v) == len(forces) for v in cur.values())
            for p, se in zip(cur["fall_rate"], cur["fall_rate_se"]):
                assert 0.0 <= p <= 1.0 and se == pytest.approx(math.sqrt(p * (1 - p) / PUSH_EPISODES))
    demo_w, demo_t = sw["curves"]["demonstration"]["window"], sw["curves"]["demonstration"]["thesis"]
    # Force 0 is the unpushed demonstration, in both modes.
    for cur in (demo_w, demo_t):
        assert cur["fall_rate"][0] == demo["fall_rate"]
        assert cur["ball_distance_mean"][0] == pytest.approx(demo["ball_distance"]["mean"], abs=0.02)
        assert cur["impulse_mean"][0] == 0.0
    # 30 N: the single push evaluation with the same seed has the same pushes.
    for mode, cur in (("window", demo_w), ("thesis", demo_t)):
        r = E.evaluate(env, None, episodes=PUSH_EPISODES, seed=3, demonstration=True, push=30.0, push_mode=mode)
        assert cur["fall_rate"][1] == r["fall_rate"], mode
        # Loose: these episodes fall, and where a falling robot's foot sends the ball hangs on float32
        # differences between a batch of 4 and one of 48 (measured: a sweep of these 4 episodes alone gives
        # the single evaluation's 1.274 m exactly, the 48-episode sweep 1.095 m for the thesis push).
        assert cur["ball_distance_mean"][1] == pytest.approx(r["ball_distance"]["mean"], abs=0.25), mode
        assert cur["impulse_mean"][1] == pytest.approx(r["push"]["impulse"]["mean"], rel=1e-5), mode
    # 150 N for 1/3 s (50 N s on a 7 kg robot) knocks the demonstration over; the thesis's one substep
    # per policy step is an eighth of that impulse.
    assert demo_w["fall_rate"][2] == 1.0 and demo_w["fall_rate"][2] > demo_w["fall_rate"][0]
    assert demo_t["impulse_mean"][2] < demo_w["impulse_mean"][2] / 4
    # The policy half is the policy: the hold policy barely moves the ball unpushed.
    hold = E.evaluate(env, hold_policy, episodes=1, seed=0)
    pol = sw["curves"]["policy"]["window"]
    assert pol["ball_distance_mean"][0] == pytest.approx(hold["ball_distance"]["mean"], abs=0.02)
    assert pol["ball_distance_mean"][0] < 0.5 * demo_w["ball_distance_mean"][0]
    # The demonstration alone (no policy) gives the same demonstration curves.
    alone = push_sweep.push_sweep(env, None, forces[:1], episodes=1, seed=3, modes=("window",))
    assert set(alone["curves"]) == {"demonstration"}
    assert alone["curves"]["demonstration"]["window"]["fall_rate"][0] == demo["fall_rate"]
    with pytest.raises(ValueError, match="at least one force"):
        push_sweep.push_sweep(env, None, [], episodes=1)
    with pytest.raises(ValueError, match="push must be a force"):
        push_sweep.push_sweep(env, None, [10.0, -1.0], episodes=1)


def test_action_noise_gives_each_episode_its_own_noise_and_the_seed_repeats_it(env):
    # eval --action-noise: Gaussian noise on every action, as training explores; the noiseless
    # episodes of the same call shape are identical, the noisy ones differ and repeat by seed.
    a = E.evaluate(env, None, episodes=4, seed=1, demonstration=True, action_noise=0.3)
    b = E.evaluate(env, None, episodes=4, seed=1, demonstration=True, action_noise=0.3)
    c = E.evaluate(env, None, episodes=4, seed=2, demonstration=True, action_noise=0.3)
    d = a["per_episode"]["episode_reward"]
    assert len(set(d)) == 4, d
    assert d == b["per_episode"]["episode_reward"] and d != c["per_episode"]["episode_reward"]
    assert a["action_noise"] == 0.3
    with pytest.raises(ValueError, match="action_noise"):
        E.evaluate(env, None, episodes=2, demonstration=True, action_noise=-1.0)
