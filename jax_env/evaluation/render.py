"""Film a kick with MuJoCo's renderer, the reference motion drawn as a transparent ghost robot (as the
thesis's Fig. 4.3 showed it).

    info = render_episode(env, policy, out="kick.mp4")               # or demonstration=True; .gif works too

The episode is simulated first with the env (the same jitted rollout as jax_env.evaluation.evaluate, one episode from
kick time 0, deterministic unless pushed); then every video frame is drawn with MuJoCo's OpenGL renderer:
the simulated robot and ball, plus the robot's visual geoms posed at the reference (a second MjData, added
to the scene with mjv_addGeoms and recoloured semi-transparent). The camera follows the trunk from the
front-left side. Frames between two policy steps interpolate the recorded states (MuJoCo's own position
interpolation, so quaternions stay on the sphere). The video goes to a temporary file next to `out` and is
renamed at the end: there is never a half-written video under the final name.

Headless OpenGL: MUJOCO_GL=egl|osmesa if set; otherwise EGL is probed (a GPU driver's, or Mesa's software
renderer), then OSMesa. Debian packages: libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 (EGL) or libosmesa6
(OSMesa). Encoding: imageio with imageio-ffmpeg (bundles ffmpeg) for .mp4, imageio's pillow plugin for .gif.

`python -m jax_env.evaluation.render --check-gl` says which backend would be used and exits 1 if none works (scripts/test
uses it to install the system libraries when they are missing). Only the standard library is imported at
module level, so this check runs before any heavy dependency is installed.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import sys
import tempfile
import warnings
from typing import Any, Iterable, Iterator, Mapping

from jax_env.support import files
from jax_env.support.errors import UserError

GHOST_RGBA = (0.35, 0.65, 1.0, 0.35)
FORMATS = (".mp4", ".gif")
DEFAULT_WIDTH, DEFAULT_HEIGHT, DEFAULT_FPS = 640, 480, 30
# Camera: in front of the robot and to its left (the side that kicks, as in the thesis), looking back at it.
CAMERA_AZIMUTH = -125.0
CAMERA_ELEVATION = -15.0
CAMERA_DISTANCE = 1.9
CAMERA_HEIGHT = 0.3
# Cameras: "kick" looks at the middle of the trunk and the ball and backs off as they separate, so the
# rolling ball stays in the frame; "robot" follows the trunk at CAMERA_DISTANCE (the ball leaves the frame
# after the kick).
CAMERAS = ("kick", "robot")
# Frames narrower than this get the smaller font and a caption of one item per line.
NARROW_WIDTH = 480
# Visual geoms of the robot are group 2 (jax_env.env.scene.GROUP_VISUAL); the ball and floor are group 0.
_VISUAL_GROUP = 2

APT_EGL = "libegl1 libegl-mesa0 libgl1-mesa-dri libgl1"
APT_OSMESA = "libosmesa6"


class RenderError(UserError, RuntimeError):
    """Rendering cannot be done here (no OpenGL backend, no video encoder, bad arguments)."""


# ------------------------------------------------------------------------------------------ OpenGL


@functools.lru_cache(maxsize=None)
def _probe_egl() -> str | None:
    """None if an EGL device can be initialised (what mujoco.egl does), else why not. Once per process, and
    the display is left initialised: EGL displays are per-device singletons, so eglTerminate here would
    pull the display from under a context mujoco.egl already made."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return "libEGL.so.1 is not installed"
    if ctypes.util.find_library("OpenGL") is None and ctypes.util.find_library("GL") is None:
        return "libOpenGL.so.0 / libGL.so.1 is not installed (PyOpenGL needs one of them)"
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_ptr = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
    display_ptr = egl.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
    if not query_ptr or not display_ptr:
        return "EGL lacks the device extensions (no EGL vendor library such as libegl-mesa0 or the NVIDIA driver)"
    query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                             ctypes.POINTER(ctypes.c_int))(query_ptr)
    get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(display_ptr)
    egl.eglInitialize.restype = ctypes.c_uint
    egl.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
    devices = (ctypes.c_void_p * 16)()
    n = ctypes.c_int(0)
    if not query(16, devices, ctypes.byref(n)) or n.value == 0:
        return "no EGL device found (Mesa's software device needs libgl1-mesa-dri)"
    major, minor = ctypes.c_int(), ctypes.c_int()
    for i in range(n.value):
        display = get_display(0x313F, devices[i], None)  # EGL_PLATFORM_DEVICE_EXT
        if display and egl.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)):
            return None
    return f"none of the {n.value} EGL devices could be initialised (libgl1-mesa-dri missing?)"


def _probe_osmesa() -> str | None:
    if ctypes.util.find_library("OSMesa") is None:
        return "libOSMesa is not installed"
    return None


def gl_backend() -> str:
    """The headless OpenGL backend to use ("egl" or "osmesa", or MUJOCO_GL as set); raises RenderError
    naming what is missing and the fix."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen:
        return chosen
    why_egl = _probe_egl()
    if why_egl is None:
        return "egl"
    why_osmesa = _probe_osmesa()
    if why_osmesa is None:
        return "osmesa"
    raise RenderError(
        "no headless OpenGL for MuJoCo's renderer: EGL: " + why_egl + "; OSMesa: " + why_osmesa + ". Fix "
        f"(Debian/Ubuntu, as root): apt-get install -y {APT_EGL}  (or {APT_OSMESA}, then MUJOCO_GL=osmesa)")


def _gl_context(backend: str, width: int, height: int):
    # The context class is picked here, whatever MUJOCO_GL said when mujoco was imported; PyOpenGL picks its
    # platform once, from PYOPENGL_PLATFORM, on its first import: set it to match.
    try:
        if backend == "egl":
            os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            from mujoco.osmesa import GLContext
        elif backend == "glfw":
            from mujoco.glfw import GLContext
        else:
            raise RenderError(f"MUJOCO_GL={backend!r} is not supported here: use egl, osmesa or glfw")
        ctx = GLContext(width, height)
        ctx.make_current()
        return ctx
    except RenderError:
        raise
    except Exception as e:  # ImportError, OSError, GLError: the library is there but does not work
        fix = APT_EGL if backend == "egl" else APT_OSMESA if backend == "osmesa" else "a display (X11)"
        raise RenderError(f"cannot create an OpenGL context with MUJOCO_GL={backend} ({type(e).__name__}: {e}); "
                          f"fix: apt-get install -y {fix}, or set MUJOCO_GL to another backend") from e


# ------------------------------------------------------------------------------------------ video


def check_camera(camera: str) -> None:
    if camera not in CAMERAS:
        raise RenderError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")


def check_output(out: str | os.PathLike, width: int, height: int, fps: float) -> str:
    """Validate the output path and size before any work; returns the extension."""
    ext = os.path.splitext(os.fspath(out))[1].lower()
    if ext not in FORMATS:
        raise RenderError(f"{out}: unknown video format {ext or '(none)'!r}; use {' or '.join(FORMATS)}")
    if width < 16 or height < 16 or width > 4096 or height > 4096:
        raise RenderError(f"frame size {width}x{height} must be between 16 and 4096 pixels each way")
    if not (0 < fps <= 240):
        raise RenderError(f"fps must be in (0, 240], got {fps}")
    folder = os.path.dirname(os.path.abspath(os.fspath(out)))
    if not os.path.isdir(folder):
        raise RenderError(f"{out}: the folder {folder} does not exist")
    try:
        import imageio  # noqa: F401
    except ImportError:
        raise RenderError("imageio is not installed: pip install -r jax_env/requirements.txt") from None
    if ext == ".mp4":
        if width % 2 or height % 2:
            raise RenderError(f"mp4 (H.264) needs an even width and height, got {width}x{height}")
        try:
            import imageio_ffmpeg

            imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError) as e:
            raise RenderError(f"cannot write mp4: imageio-ffmpeg (the ffmpeg encoder) is missing ({e}); "
                              f"write a GIF instead (--out {os.path.splitext(os.fspath(out))[0]}.gif) or "
                              "pip install imageio-ffmpeg") from None
    return ext


def write_video(frames: Iterable, out: str | os.PathLike, fps: float) -> int:
    """Encode `frames` (HxWx3 uint8) to `out` (.mp4 or .gif) via a temporary file; returns the frame count."""
    import imageio.v2 as iio2
    import imageio.v3 as iio3
    import numpy as np

    out = os.fspath(out)
    ext = os.path.splitext(out)[1].lower()
    folder = os.path.dirname(os.path.abspath(out))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(out) + ".", suffix=ext, dir=folder)
    os.close(fd)
    n = 0
    try:
        if ext == ".mp4":
            # Streamed: an mp4 of a long episode need not fit in memory. macro_block_size 2: sizes are even.
            with warnings.catch_warnings():
                # imageio-ffmpeg starts ffmpeg by fork + exec: harmless in a process running JAX threads.
                warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)
                w = iio2.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", quality=8,
                                    pixelformat="yuv420p", macro_block_size=2, ffmpeg_log_level="error")
                try:
                    for f in frames:
                        w.append_data(np.asarray(f, np.uint8))
                        n += 1
                finally:
                    w.close()
        else:
            stack = [np.asarray(f, np.uint8) for f in frames]
            n = len(stack)
            if n:
                iio3.imwrite(tmp, np.stack(stack), plugin="pillow", extension=".gif",
                             duration=1000.0 / fps, loop=0)
        if n == 0:
            raise RenderError("no frames to write")
        files.as_plain_file(tmp)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return n


# ------------------------------------------------------------------------------------------ episode


def simulate(env, policy=None, demonstration: bool = False,
             push: float | None = None, push_mode: str = "window", seed: int = 0) -> dict:
    """One evaluation episode (jax_env.evaluation.evaluate.rollout); qpos (S, nq) and kick time (S,) of its states
    (the reset state, then one per policy step until the episode ended), plus its evaluation values."""
    import numpy as np

    from jax_env.evaluation import evaluate

    r = evaluate.rollout(env, policy, episodes=1, seed=seed, demonstration=demonstration,
                         push=push, push_mode=push_mode)
    valid = np.nonzero(r["active"][:, 0])[0]
    last = int(valid[-1]) if valid.size else 0
    ep = {k: float(np.asarray(r["episode"][k])[0]) for k in ("dist", "fallen", "fall_time", "push_time")}
    return {"qpos": r["qpos"][:last + 1, 0].astype(np.float64), "time": r["time"][:last + 1, 0].astype(np.float64),
            "ball_distance": ep["dist"], "fallen": bool(ep["fallen"] > 0),
            "fall_time": ep["fall_time"] if ep["fall_time"] >= 0 else None,
            "push_time": ep["push_time"] if push is not None else None}


class Filmer:
    """Draws frames of one model headless; `ghost_qpos` adds the transparent reference robot."""

    def __init__(self, mj_model, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, camera: str = "kick"):
        import copy

        import mujoco

        check_camera(camera)
        self.camera = camera
        self.width, self.height = int(width), int(height)
        self.backend = gl_backend()
        m = copy.deepcopy(mj_model)  # the offscreen buffer size is part of the model; keep the env's as is
        m.vis.global_.offwidth = max(self.width, m.vis.global_.offwidth)
        m.vis.global_.offheight = max(self.height, m.vis.global_.offheight)
        # The scene's single top light leaves the robot's sides dark on film: a brighter headlight.
        m.vis.headlight.ambient[:] = 0.35
        m.vis.headlight.diffuse[:] = 0.55
        self.model = m
        self._ctx = _gl_context(self.backend, self.width, self.height)
        self.narrow = self.width < NARROW_WIDTH
        scale = mujoco.mjtFontScale.mjFONTSCALE_100 if self.narrow else mujoco.mjtFontScale.mjFONTSCALE_150
        self._con = mujoco.MjrContext(m, scale)
        from jax_env.env import scene

        self._ball = m.body(scene.BALL_BODY).id
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._scene = mujoco.MjvScene(m, maxgeom=3 * m.ngeom + 50)
        self._data = mujoco.MjData(m)
        self._ghost = mujoco.MjData(m)
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 0  # frame sites (soles, cleats) are for code, not for the film
        self._ghost_opt = mujoco.MjvOption()
        self._ghost_opt.geomgroup[:] = 0
        self._ghost_opt.geomgroup[_VISUAL_GROUP] = 1  # the robot's visual geoms only: no ghost ball or floor
        self._ghost_opt.sitegroup[:] = 0
        self._pert = mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._cam.azimuth, self._cam.elevation, self._cam.distance = \
            CAMERA_AZIMUTH, CAMERA_ELEVATION, CAMERA_DISTANCE
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)

    def frame(self, qpos, ghost_qpos=None, text: str = ""):
        import mujoco
        import numpy as np

        m, d = self.model, self._data
        self._ctx.make_current()  # another Filmer may have taken the thread's OpenGL context
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        trunk = np.array(d.qpos[0:2])  # the robot's free joint comes first
        if self.camera == "kick":
            ball = np.array(d.xpos[self._ball][0:2])
            centre, apart = (trunk + ball) / 2.0, float(np.linalg.norm(ball - trunk))
            self._cam.lookat[:] = [centre[0], centre[1], CAMERA_HEIGHT]
            self._cam.distance = max(CAMERA_DISTANCE, 1.0 + 1.3 * apart)
        else:
            self._cam.lookat[:] = [trunk[0], trunk[1], CAMERA_HEIGHT]
            self._cam.distance = CAMERA_DISTANCE
        mujoco.mjv_updateScene(m, d, self._opt, self._pert, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        if ghost_qpos is not None:
            g = self._ghost
            g.qpos[:] = ghost_qpos
            mujoco.mj_kinematics(m, g)
            first = self._scene.ngeom
            mujoco.mjv_addGeoms(m, g, self._ghost_opt, self._pert, mujoco.mjtCatBit.mjCAT_DYNAMIC, self._scene)
            for i in range(first, self._scene.ngeom):
                geom = self._scene.geoms[i]
                geom.rgba[:] = GHOST_RGBA
                geom.matid = -1  # a material's own colour would override the ghost tint
                geom.segid = -1
        mujoco.mjr_render(self._rect, self._scene, self._con)
        if text:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, self._rect,
                               text, "", self._con)
        rgb = np.empty((self.height, self.width, 3), np.uint8)
        mujoco.mjr_readPixels(rgb, None, self._rect, self._con)
        return np.flipud(rgb).copy()  # OpenGL rows run bottom-up

    def close(self):
        if self._con is not None:
            self._con.free()
            self._con = None
        if self._ctx is not None:
            self._ctx.free()
            self._ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def ghost_qpos(env, t: float, template):
    """qpos of the robot posed at the reference at kick time t (trunk pose, leg joints; arms and head at
    their fixed targets as in the env; the ball where `template` has it, it is not drawn)."""
    import numpy as np

    from jax_env.env import scene

    m = env.mj_model
    ref = {k: np.asarray(v, np.float64) for k, v in env.reference.at(float(t)).items()}
    q = np.array(template, np.float64)
    q[0:3], q[3:7] = ref["trunk_pos"], ref["trunk_quat"]
    for name, v in zip(env.reference.joint_order, ref["joint_pos"]):
        q[m.jnt_qposadr[m.joint(name).id]] = v
    for name, v in scene.FIXED_TARGETS.items():
        q[m.jnt_qposadr[m.joint(name).id]] = v
    return q


def _interpolate(m, q0, q1, w):
    import mujoco
    import numpy as np

    if w <= 0.0:
        return q0.copy()
    v = np.zeros(m.nv)
    mujoco.mj_differentiatePos(m, v, 1.0, q0, q1)
    q = q0.copy()
    mujoco.mj_integratePos(m, q, v, w)
    return q


def frames(env, episode: Mapping[str, Any], filmer: Filmer, fps: float = DEFAULT_FPS,
           duration: float | None = None, ghost: bool = True, label: str = "") -> Iterator:
    # Caption items side by side, or one per line on narrow frames (they would be cut off).
    """The frames of a simulated episode (from simulate) at `fps`, up to `duration` seconds of it."""
    import numpy as np

    qpos, times = episode["qpos"], episode["time"]
    t0 = float(times[0])
    end = float(times[-1]) if duration is None else min(float(times[-1]), t0 + float(duration))
    n = int(np.floor((end - t0) * fps + 1e-3)) + 1  # times are float32: 2.9999998 s is 3 s
    m = env.mj_model
    for k in range(n):
        t = t0 + k / fps
        i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
        j = min(i + 1, len(times) - 1)
        w = 0.0 if j == i else float(np.clip((t - times[i]) / (times[j] - times[i]), 0.0, 1.0))
        q = _interpolate(m, qpos[i], qpos[j], w)
        gq = ghost_qpos(env, t, q) if ghost else None
        items = [x for x in (label, f"t = {t:.2f} s", "(ghost: reference)" if ghost else "") if x]
        yield filmer.frame(q, gq, ("\n" if filmer.narrow else "   ").join(items))


def render_episode(env, policy=None, out: str | os.PathLike = "kick.mp4", demonstration: bool = False,
                   width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, fps: float = DEFAULT_FPS,
                   duration: float | None = None, ghost: bool = True,
                   push: float | None = None, push_mode: str = "window", seed: int = 0, label: str = "",
                   camera: str = "kick") -> dict:
    """Simulate one episode and write its video to `out`; returns what was written and the episode's values."""
    check_camera(camera)  # before the (slow) simulation
    check_output(out, width, height, fps)
    if duration is not None and not duration > 0:
        raise RenderError(f"duration must be positive, got {duration}")
    backend = gl_backend()  # fail before the (slow) simulation when there is no OpenGL
    ep = simulate(env, policy, demonstration=demonstration, push=push, push_mode=push_mode,
                  seed=seed)
    with Filmer(env.mj_model, width, height, camera=camera) as f:
        n = write_video(frames(env, ep, f, fps=fps, duration=duration, ghost=ghost, label=label), out, fps)
    return {"out": os.fspath(out), "frames": n, "width": int(width), "height": int(height), "fps": float(fps),
            "seconds": n / float(fps), "gl": backend, "ghost": bool(ghost), "camera": camera,
            "episode_seconds": float(ep["time"][-1] - ep["time"][0]), "ball_distance": ep["ball_distance"],
            "fallen": ep["fallen"], "fall_time": ep["fall_time"], "push_time": ep["push_time"]}


def render_states(env, qpos, time, out: str, label: str = "MuJoCo C", width: int = DEFAULT_WIDTH,
                  height: int = DEFAULT_HEIGHT, fps: float = DEFAULT_FPS, camera: str = "kick") -> dict:
    """Film given states (qpos (S, nq) at kick times `time` (S,), e.g. a kick played in MuJoCo C by the
    Rust loop) with the reference ghost of `env`; nothing is simulated."""
    import numpy as np

    check_camera(camera)
    check_output(out, width, height, fps)
    backend = gl_backend()
    ep = {"qpos": np.asarray(qpos, np.float64), "time": np.asarray(time, np.float64)}
    if ep["qpos"].ndim != 2 or ep["qpos"].shape[1] != env.mj_model.nq or len(ep["time"]) != len(ep["qpos"]):
        raise RenderError(f"states of shape {ep['qpos'].shape} / {len(ep['time'])} times do not fit the scene "
                          f"(nq {env.mj_model.nq})")
    with Filmer(env.mj_model, width, height, camera=camera) as f:
        n = write_video(frames(env, ep, f, fps=fps, ghost=True, label=label), out, fps)
    return {"out": os.fspath(out), "frames": n, "fps": float(fps), "gl": backend}


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--check-gl", action="store_true", help="print the OpenGL backend that would be used; exit 1 if none")
    args = p.parse_args(argv)
    if args.check_gl:
        try:
            print(gl_backend())
        except RenderError as e:
            print(e, file=sys.stderr)
            return 1
        return 0
    p.print_help()
    return 2


if __name__ == "__main__":
    sys.exit(main())
