"""Tests of the kick video (jax_env.evaluation.render): headless MuJoCo rendering of the real demonstration with the
reference ghost, and the mp4 / gif files it writes. Needs headless OpenGL (EGL or OSMesa; scripts/test
installs Mesa's when missing). The episode is simulated once per module, in converged MuJoCo C as the
command does; frames are small.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from jax_env.evaluation import render
from jax_env.env.kick import KickEnv

W, H = 96, 72


@pytest.fixture(scope="module")
def env(ref, config):
    # On the backend `orchestrator render` runs by default (MuJoCo C, converged), as test_evaluate.py.
    e = KickEnv(ref, dict(config, sim=dict(config["sim"], backend="mujoco")))
    e.precompute_resets()  # as the commands do: the rollouts gather their first state
    return e


@pytest.fixture(scope="module")
def episode(env):
    return render.simulate(env, demonstration=True)


@pytest.fixture(scope="module")
def filmer(env):
    with render.Filmer(env.mj_model, W, H) as f:
        yield f


def test_simulated_episode_is_the_evaluated_one(episode, env):
    q, t = episode["qpos"], episode["time"]
    assert q.shape[1] == env.mj_model.nq and len(t) == len(q) >= 2
    assert t[0] == pytest.approx(0.0) and np.all(np.diff(t) > 0)
    assert episode["ball_distance"] > 0.5  # the demonstration kicks the ball about 1 m


def test_frames_are_drawn_and_change_over_time(env, episode, filmer):
    frames = list(render.frames(env, episode, filmer, fps=10, duration=1.5, ghost=True))
    assert len(frames) == 16  # t = 0, 0.1, ..., 1.5
    for f in frames:
        assert f.shape == (H, W, 3) and f.dtype == np.uint8
        assert f.std() > 5  # not a blank image
    # The kick moves the leg and the ball: the picture at 1.2 s differs from the first.
    moved = np.abs(frames[12].astype(int) - frames[0].astype(int)).max(axis=-1) > 30
    assert moved.mean() > 0.01


def test_ghost_is_drawn_transparent_blue(env, episode, filmer, monkeypatch):
    t = 1.2
    i = int(np.searchsorted(episode["time"], t))
    q = episode["qpos"][i]
    plain = filmer.frame(q, None).astype(int)
    ghost = filmer.frame(q, render.ghost_qpos(env, t, q)).astype(int)
    changed = np.abs(ghost - plain).max(axis=-1) > 10
    assert changed.mean() > 0.005
    # Where the ghost is drawn the picture turns bluish (GHOST_RGBA), and the robot still shows through.
    blue_shift = (ghost[..., 2] - ghost[..., 0]) - (plain[..., 2] - plain[..., 0])
    assert blue_shift[changed].mean() > 10
    # Translucent: the same ghost drawn opaque changes the picture clearly more.
    monkeypatch.setattr(render, "GHOST_RGBA", render.GHOST_RGBA[:3] + (1.0,))
    opaque = filmer.frame(q, render.ghost_qpos(env, t, q)).astype(int)
    covered = np.abs(opaque - plain).max(axis=-1) > 10
    ratio = np.abs(ghost - plain)[covered].mean() / np.abs(opaque - plain)[covered].mean()
    assert 0.2 < ratio < 0.85, ratio  # 0.62 at alpha 0.35 (lighting and blending), 1 if opaque


def test_ghost_is_posed_at_the_reference(env, episode):
    m = env.mj_model
    t = 1.0
    g = render.ghost_qpos(env, t, episode["qpos"][0])
    ref = env.reference.at(t)
    np.testing.assert_allclose(g[0:3], np.asarray(ref["trunk_pos"]), atol=1e-6)
    for name, v in zip(env.reference.joint_order, np.asarray(ref["joint_pos"])):
        assert g[m.jnt_qposadr[m.joint(name).id]] == pytest.approx(float(v), abs=1e-6)


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # imageio-ffmpeg reading the mp4 back
@pytest.mark.parametrize("ext", [".gif", ".mp4"])
def test_video_file_is_valid_with_the_expected_frames(env, tmp_path, ext):
    import imageio.v3 as iio

    out = tmp_path / f"kick{ext}"
    info = render.render_episode(env, None, out=out, demonstration=True, width=64, height=48, fps=10,
                                 duration=0.5)
    assert info["frames"] == 6 and info["gl"] in ("egl", "osmesa", "glfw") and info["ghost"] is True
    frames = iio.imread(out, index=None)
    assert frames.shape == (6, 48, 64, 3)
    assert frames.std() > 5
    assert sorted(os.listdir(tmp_path)) == [out.name]  # no temporary file left behind
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # an ordinary file, not mkstemp's private one


def test_failed_write_leaves_no_file(tmp_path):
    def broken():
        yield np.zeros((16, 16, 3), np.uint8)
        raise RuntimeError("renderer died")

    out = tmp_path / "kick.gif"
    with pytest.raises(RuntimeError, match="renderer died"):
        render.write_video(broken(), out, fps=10)
    assert os.listdir(tmp_path) == []


def test_bad_outputs_are_refused_before_any_work(tmp_path):
    with pytest.raises(render.RenderError, match="unknown video format"):
        render.check_output(tmp_path / "kick.avi", 64, 48, 30)
    with pytest.raises(render.RenderError, match="even width and height"):
        render.check_output(tmp_path / "kick.mp4", 65, 48, 30)
    with pytest.raises(render.RenderError, match="does not exist"):
        render.check_output(tmp_path / "no" / "kick.gif", 64, 48, 30)
    with pytest.raises(render.RenderError, match="fps"):
        render.check_output(tmp_path / "kick.gif", 64, 48, 0)


def test_missing_mp4_encoder_is_explained(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as on an image without imageio-ffmpeg
    with pytest.raises(render.RenderError, match=r"imageio-ffmpeg.*kick\.gif"):
        render.check_output(tmp_path / "kick.mp4", 64, 48, 30)
    assert render.check_output(tmp_path / "kick.gif", 64, 48, 30) == ".gif"


def test_gl_backend_choice_and_missing_library_message(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert render.gl_backend() == "osmesa"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(render, "_probe_egl", lambda: None)
    assert render.gl_backend() == "egl"
    monkeypatch.setattr(render, "_probe_egl", lambda: "libEGL.so.1 is not installed")
    monkeypatch.setattr(render, "_probe_osmesa", lambda: None)
    assert render.gl_backend() == "osmesa"
    monkeypatch.setattr(render, "_probe_osmesa", lambda: "libOSMesa is not installed")
    with pytest.raises(render.RenderError) as e:
        render.gl_backend()
    msg = str(e.value)
    assert "libEGL.so.1 is not installed" in msg and "libOSMesa" in msg
    assert "apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri libgl1" in msg and "libosmesa6" in msg


def test_this_machine_has_a_headless_backend():
    # The real probe (not mocked): scripts/test installs Mesa's EGL when this fails.
    if os.environ.get("MUJOCO_GL"):
        pytest.skip("MUJOCO_GL is set; the probe is not used")
    assert render._probe_egl() is None or render._probe_osmesa() is None


def test_kick_camera_keeps_the_rolled_ball_in_view(env, episode):
    """The ball 2.5 m ahead of the robot: the "kick" camera shows it, the trunk-following "robot" camera
    does not. The ball's pixels are those that change when only the ball is hidden (same camera pose:
    the camera depends on the state, not on what is drawn)."""
    from jax_env.env import scene

    m = env.mj_model
    q = np.array(episode["qpos"][-1], np.float64)
    adr = m.jnt_qposadr[m.joint(scene.BALL_BODY).id]
    q[adr:adr + 2] = q[0:2] + np.array([2.5, 0.3])
    ball_pixels = {}
    for camera in render.CAMERAS:
        with render.Filmer(m, 160, 120, camera=camera) as f:
            shown = f.frame(q).astype(int)
            f.model.geom_group[f.model.geom(scene.BALL_BODY).id] = 5  # a group the film does not draw
            hidden = f.frame(q).astype(int)
        ball_pixels[camera] = int((np.abs(shown - hidden).max(axis=-1) > 30).sum())
    assert ball_pixels["kick"] > 0 and ball_pixels["robot"] == 0, ball_pixels
    with pytest.raises(render.RenderError, match="camera"):
        render.Filmer(m, W, H, camera="drone")


def test_narrow_frames_caption_one_item_per_line(env, episode):
    with render.Filmer(env.mj_model, 320, 240) as narrow:
        assert narrow.narrow
        captions = []
        narrow.frame = lambda q, gq=None, text="": captions.append(text)  # record what would be drawn
        list(render.frames(env, episode, narrow, fps=10, duration=0.1, ghost=True, label="demonstration"))
    assert captions[0] == "demonstration\nt = 0.00 s\n(ghost: reference)"
    with render.Filmer(env.mj_model, 640, 480) as wide:
        assert not wide.narrow
