"""The batched MuJoCo C replay (jax_env.env.replay) and the tuning study's storage (jax_env.evaluation.tuning.KickStudy):
the batch reproduces the step-by-step replay the env uses, pushes act as the push test defines them, and a
study's log re-creates its trials after a restart (a torn last line dropped). No XLA compile: fast."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from jax_env.env import replay, scene
from jax_env.support.config import Config
from jax_env.env.replay import replay_demonstration


@pytest.fixture(scope="module")
def model(config):
    return scene.build_model(Config.from_dict(config).sim)


def test_batched_replay_equals_the_step_by_step_replay(model, ref):
    step = replay_demonstration(model, ref, 8, 30, horizon_s=3.0)
    fallen = np.nonzero(step["fallen"] > 0)[0]
    out = replay.rollout(model, [(ref, None), (ref, None)], 30, 8, 3.0, threads=2)
    a, b = out
    assert a == b, "two identical episodes of one batch differ"
    ball0 = np.asarray(ref.ball_start)[:2]
    assert a["ball_distance"] == pytest.approx(float(np.linalg.norm(step["ball_xy"][-1] - ball0)), abs=1e-9)
    assert a["ball_xy"] == pytest.approx(list(step["ball_xy"][-1]), abs=1e-9)
    if fallen.size:
        assert a["fell"] and a["fall_time"] == pytest.approx(float(step["time"][fallen[0]]))
    else:
        assert not a["fell"] and a["fall_time"] is None
    # The kick moves the ball: it has a launch direction, and the tilt is a real angle.
    assert a["ball_distance"] > 0.3 and a["launch_dir"] is not None
    assert 0.0 < a["max_tilt"] < math.pi


def test_a_zero_push_is_no_push_and_a_strong_one_changes_the_episode(model, ref):
    nominal, zero, strong, strong2 = replay.rollout(
        model, [(ref, None), (ref, (0.0, 0.5, 1.0)), (ref, (60.0, 0.5, math.pi)), (ref, (60.0, 0.5, math.pi))],
        30, 8, 3.0, threads=2)
    assert zero == nominal
    assert strong == strong2, "the same push gave two different episodes"
    assert strong != nominal
    # 60 N backward for 1/3 s (20 N s on a 7.4 kg robot in single support) throws it over early.
    assert strong["fell"] and strong["fall_time"] < 1.5


def test_control_targets_follow_the_reference_and_hold_its_end(ref):
    q = replay.control_targets(ref, 30, 90)
    t = np.asarray(ref.time)
    jp = np.asarray(ref.joint_pos)
    k = 10  # control step 10 commands the reference at 11/30 s, a sample time of the 30 Hz reference
    i = int(np.argmin(np.abs(t - (k + 1) / 30)))
    assert q[k] == pytest.approx(jp[i], abs=1e-6)
    assert q[-1] == pytest.approx(jp[-1], abs=1e-12), "the last pose is not held after the kick"


def _space():
    return {"search": {"kick_time": [0.1, 0.2], "trunk_pitch": [0.0, 0.2]},
            "base_values": {"kick_time": 0.16, "trunk_pitch": 0.134}, "startup_trials": 4}


def test_study_log_recreates_the_trials_and_drops_a_torn_line(config, ref, tmp_path):
    from jax_env.evaluation.tuning import KickStudy

    cfg = Config.from_dict(config).replace(sim={"horizon_s": 1.0})  # a short replay: the storage is under test
    log = tmp_path / "trials.jsonl"
    s = KickStudy(cfg, _space(), str(log), seed=3, pushes=1, push_force=5.0, threads=2)
    asked = s.ask(3)
    assert [a["number"] for a in asked] == [0, 1, 2]
    assert asked[0]["params"] == {"kick_time": 0.16, "trunk_pitch": 0.134}, "trial 0 is not the base set"
    for a in asked[1:]:
        assert 0.1 <= a["params"]["kick_time"] <= 0.2 and 0.0 <= a["params"]["trunk_pitch"] <= 0.2
    s.fail(2, "the engine said no")
    measures = s.replay([0, 1], [ref, ref])
    assert all(m["draws"] in (1, 2) for m in measures)
    before = s.trials()
    assert [t["state"] for t in before] == ["complete", "complete", "fail"]
    assert before[2]["error"] == "the engine said no" and before[0]["base"]
    assert before[0]["measures"]["ball_distance"] == measures[0]["ball_distance"]

    with open(log, "a", encoding="utf-8") as f:
        f.write('{"number": 3, "state": "comp')  # a kill in the middle of a write
    again = KickStudy(cfg, _space(), str(log), seed=3, pushes=1, push_force=5.0, threads=2)
    assert again.trials() == before
    assert len(log.read_text().splitlines()) == 3, "the torn line was not removed"
    nxt = again.ask(1)
    assert nxt[0]["number"] == 3, "numbering did not continue after the restored trials"


def test_a_diverging_simulation_counts_as_an_immediate_fall(model, ref):
    import copy

    bad = copy.deepcopy(model)
    bad.opt.timestep = 0.5  # 120x the scene's step: the contact solve blows up and MuJoCo resets
    (out,) = replay.rollout(bad, [(ref, None)], 30, 8, 3.0, threads=1)
    assert out["diverged"] and out["fell"] and out["ball_distance"] == 0.0
    (ok,) = replay.rollout(model, [(ref, None)], 30, 8, 3.0, threads=1)
    assert not ok["diverged"]


def test_the_thesis_push_acts_on_the_first_substep_of_each_control_step_only(model, ref):
    """push_mode "thesis" equals a plain MuJoCo loop that applies the force on the first of the 8
    physics steps of every control step in the window, and moves the robot less than the window push."""
    push = (60.0, 0.4, 2.0)
    n_steps, nsub = 45, 8
    thesis = replay.rollout(model, [(ref, push)], 30, nsub, n_steps / 30.0, threads=1, push_mode="thesis")[0]
    window = replay.rollout(model, [(ref, push)], 30, nsub, n_steps / 30.0, threads=1)[0]
    a = replay._addresses(model, ref)
    d = replay.initial_data(model, ref)
    targets = replay.control_targets(ref, 30, n_steps)
    trunk = model.body(scene.ROOT_BODY).id
    force = [push[0] * math.cos(push[2]), push[0] * math.sin(push[2]), 0.0]
    for n in range(n_steps):
        d.ctrl[a["leg_act"]] = targets[n]
        hit = push[1] - 1e-5 <= n / 30.0 < push[1] + replay.PUSH_WINDOW_S - 1e-5
        for sub in range(nsub):
            d.xfrc_applied[trunk, :3] = force if (hit and sub == 0) else 0.0
            mujoco.mj_step(model, d)
    bq = a["ball_q"]
    assert thesis["ball_xy"] == pytest.approx(list(d.qpos[bq:bq + 2]), abs=1e-9)
    assert thesis["ball_xy"] != window["ball_xy"]
    with pytest.raises(ValueError, match="push_mode"):
        replay.rollout(model, [(ref, push)], 30, nsub, 1.0, push_mode="pybullet")
