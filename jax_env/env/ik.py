"""Analytic six-DOF leg IK in JAX for the project's robot, the twin of `kick_engine::ik` (Rust).

goal = sole pose (position p (3,), rotation matrix R (3, 3)) in the base_link frame -> the leg's 6 joint angles
(hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll: chain order), both legs. The joint names come from
the URDF chains (left leg first: the canonical order of docs/contracts.md, which the parity test checks against
kick_engine::joints::LEG_JOINTS).

What it does, step for step as the Rust solver (so both land on the same solution):
* The chain base_link -> 6 hinges -> l_sole / r_sole is read from assets/wolfgang/wolfgang.urdf (the file the
  Rust model embeds and the MuJoCo scene is generated from), with the URDF's rpy convention R = Rz Ry Rx.
* Closed-form seed: the leg idealised as hip yaw -> hip roll -> planar hip pitch / knee / ankle pitch -> ankle
  roll, with segment lengths and zero-pose angles measured from the model at q = 0 (`Seed::measure` in Rust).
  The real leg has millimetre offsets (hip-ankle offset, thigh tilt), so this is only a start.
* Refinement: a fixed number of Newton steps on the exact chain (geometric Jacobian, LU solve, damped least
  squares when singular, steps scaled to at most MAX_STEP rad, angles wrapped to [-pi, pi)), frozen once the
  residual is below TOLERANCE. Rust runs up to 30 iterations and stops on convergence; from the closed-form
  seed reachable poses converge in far fewer, and a frozen step is a no-op, so the results agree.
* Success flag: residual below the accept threshold (1e-7 in float64 as Rust; float32 cannot get there, see
  `accept_tolerance`) and every joint inside its URDF limits.

Everything is traceable and dtype-generic (float32 in the env, float64 for the parity test with
jax_enable_x64): `LegIK.solve` takes one pose; `solve_batch` / jax.vmap handle batches.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jax_env.support.errors import UserError

URDF_PATH = Path(__file__).resolve().parents[2] / "assets" / "wolfgang" / "wolfgang.urdf"

SIDES = ("left", "right")
SOLE_FRAMES = {"left": "l_sole", "right": "r_sole"}

# As kick_engine::ik: convergence tolerance, Rust's accept threshold, step limit.
TOLERANCE = 1e-10
ACCEPT_F64 = 1e-7
MAX_STEP = 0.4
# Newton steps here (fixed: traceable, no data-dependent loop; Rust stops on convergence, at most 30). From the
# closed-form seed, joint configurations up to +-0.5 rad around walkready converge to 1e-10 within 8 steps
# (measured on 2000); 15 leaves margin, and converged steps are frozen, so more steps change nothing.
ITERATIONS = 15
# float32 FK is exact to a few 1e-7 m / rad, so Newton stalls there (measured: residuals <= 2e-7); this
# threshold still rejects every pose that is out of reach by more than 10 micrometres / microradians.
ACCEPT_F32 = 1e-5
# Joint-limit slack (Rust: 1e-9 rad; float32 rounding of a solution at a limit needs more).
LIMIT_SLACK_F64 = 1e-9
LIMIT_SLACK_F32 = 1e-6


class IkModelError(UserError, ValueError):
    """The URDF does not have the leg chains the IK needs."""


# ------------------------------------------------------------------------------------------ rotations (np/jnp)

def rpy_matrix(roll, pitch, yaw, xp=jnp):
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF rpy, tf2 setRPY, nalgebra from_euler_angles, transforms3d
    euler2mat 'sxyz'). Scalars or arrays of equal shape; returns (..., 3, 3)."""
    cr, sr = xp.cos(roll), xp.sin(roll)
    cp, sp = xp.cos(pitch), xp.sin(pitch)
    cy, sy = xp.cos(yaw), xp.sin(yaw)
    rows = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    return xp.stack([xp.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_rpy(R, xp=jnp):
    """(roll, pitch, yaw) with R = Rz Ry Rx (nalgebra `euler_angles` away from pitch = +-90 deg)."""
    pitch = -xp.arcsin(xp.clip(R[..., 2, 0], -1.0, 1.0))
    roll = xp.arctan2(R[..., 2, 1], R[..., 2, 2])
    yaw = xp.arctan2(R[..., 1, 0], R[..., 0, 0])
    return roll, pitch, yaw


def axis_angle(axis, q, xp=jnp):
    """Rotation by angle q about the unit `axis` (Rodrigues)."""
    x, y, z = axis[0], axis[1], axis[2]
    zero = xp.zeros_like(q * x)
    K = xp.stack([xp.stack([zero, -z + zero, y + zero]), xp.stack([z + zero, zero, -x + zero]),
                  xp.stack([-y + zero, x + zero, zero])])
    eye = xp.eye(3, dtype=K.dtype)
    return eye + xp.sin(q) * K + (1.0 - xp.cos(q)) * (K @ K)


def rotation_error(R_from, R_to):
    """Axis * angle (angle in [0, pi]) of the rotation taking R_from to R_to, in the parent frame
    (kick_engine::geometry::rotation_error)."""
    E = R_to @ R_from.T
    v = 0.5 * jnp.stack([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])  # sin(angle) * axis
    s = jnp.linalg.norm(v)
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    angle = jnp.arctan2(s, c)
    small = s < 1e-12
    factor = jnp.where(small, 1.0, angle / jnp.where(small, 1.0, s))
    return v * factor


# ------------------------------------------------------------------------------------------------ the model

@dataclasses.dataclass(frozen=True)
class LegChain:
    """One leg as a serial chain base_link -> 6 hinges -> sole (kick_engine::model::LegChain), float64 numpy.

    base_R/base_p: fixed transform from base_link to the parent frame of the first hinge; joint_R/joint_p
    (6, 3, 3)/(6, 3): each hinge's origin relative to the previous hinge frame; axes (6, 3): hinge axes in
    their own frames; tip_R/tip_p: last hinge frame -> sole; lower/upper (6,): URDF limits."""

    side: str
    joint_names: tuple[str, ...]
    base_R: np.ndarray
    base_p: np.ndarray
    joint_R: np.ndarray
    joint_p: np.ndarray
    axes: np.ndarray
    tip_R: np.ndarray
    tip_p: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def _floats(text: str | None, default: tuple[float, float, float]) -> np.ndarray:
    if text is None:
        return np.asarray(default, np.float64)
    vals = [float(v) for v in text.split()]
    if len(vals) != 3:
        raise IkModelError(f"expected 3 numbers, got {text!r}")
    return np.asarray(vals, np.float64)


def load_chains(urdf_path: str | Path = URDF_PATH) -> dict[str, LegChain]:
    """Both leg chains of a URDF, built exactly as `RobotModel::leg_chain` builds them."""
    root = ET.parse(str(urdf_path)).getroot()
    by_child = {}
    for j in root.findall("joint"):
        origin = j.find("origin")
        xyz = _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0))
        rpy = _floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0))
        axis_el = j.find("axis")
        axis = _floats(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0))
        limit = j.find("limit")
        by_child[j.find("child").get("link")] = {
            "name": j.get("name"), "type": j.get("type"), "parent": j.find("parent").get("link"),
            "R": rpy_matrix(*rpy, xp=np), "p": xyz, "axis": axis / np.linalg.norm(axis),
            "lower": float(limit.get("lower", 0.0)) if limit is not None else 0.0,
            "upper": float(limit.get("upper", 0.0)) if limit is not None else 0.0,
        }
    chains = {}
    for side in SIDES:
        path, link = [], SOLE_FRAMES[side]
        while link in by_child:
            path.append(by_child[link])
            link = by_child[link]["parent"]
        if link != "base_link":
            raise IkModelError(f"{SOLE_FRAMES[side]} is not below base_link")
        path.reverse()
        pend_R, pend_p = np.eye(3), np.zeros(3)
        base = None
        seg_R, seg_p, axes, names, lower, upper = [], [], [], [], [], []
        for j in path:
            if j["type"] == "fixed":
                pend_p, pend_R = pend_p + pend_R @ j["p"], pend_R @ j["R"]
            elif j["type"] == "revolute":
                if base is None:
                    base = (pend_R, pend_p)
                    seg_R.append(j["R"])
                    seg_p.append(j["p"])
                else:
                    seg_R.append(pend_R @ j["R"])
                    seg_p.append(pend_p + pend_R @ j["p"])
                pend_R, pend_p = np.eye(3), np.zeros(3)
                axes.append(j["axis"])
                names.append(j["name"])
                lower.append(j["lower"])
                upper.append(j["upper"])
            else:
                raise IkModelError(f"joint {j['name']}: unsupported type {j['type']}")
        if len(names) != 6:
            raise IkModelError(f"{side} leg chain has {len(names)} hinges {names}, the IK needs 6")
        chains[side] = LegChain(side, tuple(names), base[0], base[1], np.stack(seg_R), np.stack(seg_p),
                                np.stack(axes), pend_R, pend_p, np.asarray(lower), np.asarray(upper))
    return chains


# The chain and seed constants as one dict of arrays ("leg parameters"), so that the same traced code runs for
# either leg and both legs run as one vmapped batch (half the sequential steps on an accelerator).
_PARAM_KEYS = ("base_R", "base_p", "joint_R", "joint_p", "axes", "tip_R", "tip_p", "lower", "upper",
               "hip", "ankle_in_sole", "lengths", "theta0", "sign", "pitch_offset")


def _chain_params(chain: LegChain, xp=np, dtype=np.float64) -> dict:
    return {k: xp.asarray(getattr(chain, k), dtype) for k in _PARAM_KEYS[:9]}


def fk(chain_or_params, q, xp=jnp):
    """Sole pose (p (3,), R (3, 3)) in base_link for the 6 angles `q` of one leg (numpy or jnp)."""
    c = chain_or_params
    if isinstance(c, LegChain):
        c = _chain_params(c, xp, q.dtype)
    R, p = c["base_R"], c["base_p"]
    for k in range(6):
        p = p + R @ c["joint_p"][k]
        R = R @ c["joint_R"][k] @ axis_angle(c["axes"][k], q[k], xp)
    return p + R @ c["tip_p"], R @ c["tip_R"]


def fk_jacobian(c: dict, q):
    """Sole pose and the geometric Jacobian (6, 6) (rows: linear xyz, angular xyz; in base_link)."""
    R, p = c["base_R"], c["base_p"]
    axes, points = [], []
    for k in range(6):
        p = p + R @ c["joint_p"][k]
        R = R @ c["joint_R"][k]
        axes.append(R @ c["axes"][k])
        points.append(p)
        R = R @ axis_angle(c["axes"][k], q[k])
    tip_p = p + R @ c["tip_p"]
    tip_R = R @ c["tip_R"]
    axes, points = jnp.stack(axes), jnp.stack(points)
    lin = jnp.cross(axes, tip_p[None, :] - points)
    return tip_p, tip_R, jnp.concatenate([lin.T, axes.T], axis=0)


# ------------------------------------------------------------------------------------------ closed-form seed

def _axes_meet(p1, d1, p2, d2):
    """Midpoint of the common normal of two lines (point + direction)."""
    w = p1 - p2
    a, b, c, d, e = d1 @ d1, d1 @ d2, d2 @ d2, d1 @ w, d2 @ w
    den = a * c - b * b
    if abs(den) < 1e-12:
        raise IkModelError("axes_meet needs non-parallel axes")
    s, t = (b * e - c * d) / den, (a * e - b * d) / den
    return 0.5 * ((p1 + d1 * s) + (p2 + d2 * t))


def _sagittal(v, xp=jnp):
    """Rotation about +y that takes 'down' onto v."""
    return xp.arctan2(-v[0], -v[2])


@dataclasses.dataclass(frozen=True)
class Seed:
    """Idealised-leg geometry measured from the chain at q = 0 (kick_engine::ik::Seed), float64 numpy:
    hip point (hip yaw / roll axes meet) in base_link, ankle point in the sole frame, thigh and shank lengths,
    sagittal zero-pose angles of thigh, shank and foot, the sign of each hinge axis along its canonical axis,
    and the offset hip point -> hip-pitch axis."""

    hip: np.ndarray
    ankle_in_sole: np.ndarray
    lengths: np.ndarray
    theta0: np.ndarray
    sign: np.ndarray
    pitch_offset: np.ndarray

    @classmethod
    def measure(cls, chain: LegChain) -> "Seed":
        R, p = chain.base_R, chain.base_p
        pts, axes = [], []
        for k in range(6):
            p = p + R @ chain.joint_p[k]
            R = R @ chain.joint_R[k]
            pts.append(p)
            axes.append(R @ chain.axes[k])
        sole_p, sole_R = p + R @ chain.tip_p, R @ chain.tip_R
        hip = _axes_meet(pts[0], axes[0], pts[1], axes[1])
        ankle = _axes_meet(pts[4], axes[4], pts[5], axes[5])
        pitch_point = _axes_meet(hip, axes[1], pts[2], axes[2])
        # Hip-pitch and knee axes are parallel: the knee is the knee axis's point in the hip-pitch plane.
        knee = np.array([pts[3][0], pitch_point[1], pts[3][2]])
        ankle_s = np.array([ankle[0], pitch_point[1], ankle[2]])
        canonical = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [1, 0, 0]], np.float64)
        return cls(
            hip=hip,
            ankle_in_sole=sole_R.T @ (ankle - sole_p),
            lengths=np.array([np.linalg.norm(knee - pitch_point), np.linalg.norm(ankle_s - knee)]),
            theta0=np.array([_sagittal(knee - pitch_point, np), _sagittal(ankle_s - knee, np),
                             matrix_rpy(sole_R, xp=np)[1]]),
            sign=np.sign(np.einsum("ki,ki->k", np.stack(axes), canonical)),
            pitch_offset=pitch_point - hip,
        )


def seed_solve(c: dict, p, R):
    """Closed-form angles of the idealised leg for the sole pose (p, R) (kick_engine `Seed::solve`)."""
    zero = jnp.zeros((), p.dtype)
    hip = c["hip"]
    _, _, yaw = matrix_rpy(R)
    ankle = R @ c["ankle_in_sole"] + p
    yaw_rot = rpy_matrix(zero, zero, yaw)
    d = yaw_rot.T @ (ankle - hip)
    roll = jnp.arctan2(d[1], -d[2])
    hip_frame = yaw_rot @ rpy_matrix(roll, zero, zero)
    # Leg vector from the hip-pitch axis to the ankle, in the rolled hip frame.
    v = hip_frame.T @ (ankle - hip) - c["pitch_offset"]
    l1, l2 = c["lengths"][0], c["lengths"][1]
    length = jnp.clip(jnp.linalg.norm(v), 1e-6, l1 + l2 - 1e-9)
    knee_inner = jnp.arccos(jnp.clip((l1 * l1 + l2 * l2 - length * length) / (2.0 * l1 * l2), -1.0, 1.0))
    at_hip = jnp.arccos(jnp.clip((l1 * l1 + length * length - l2 * l2) / (2.0 * l1 * length), -1.0, 1.0))
    theta_thigh = _sagittal(v) - at_hip
    theta_shank = theta_thigh + (math.pi - knee_inner)
    foot_roll, theta_foot, _ = matrix_rpy(hip_frame.T @ R)
    t0, s0, f0 = c["theta0"][0], c["theta0"][1], c["theta0"][2]
    return jnp.stack([
        yaw,
        roll,
        theta_thigh - t0,
        (theta_shank - theta_thigh) - (s0 - t0),
        (theta_foot - theta_shank) - (f0 - s0),
        foot_roll,
    ]) / c["sign"]


# ----------------------------------------------------------------------------------------------- the solver

def accept_tolerance(dtype) -> float:
    """Residual [m and rad] below which a solution counts as exact, for the dtype the solve runs in."""
    return ACCEPT_F64 if jnp.dtype(dtype) == jnp.float64 else ACCEPT_F32


def _wrap(a):
    return a - 2.0 * math.pi * jnp.floor((a + math.pi) / (2.0 * math.pi))


def refine(c: dict, p, R, q0, iterations: int = ITERATIONS):
    """Newton on the exact chain from q0 (kick_engine `LegIk::refine` with a fixed iteration count)."""
    eye = jnp.eye(6, dtype=p.dtype)

    def body(_, q):
        pose_p, pose_R, jac = fk_jacobian(c, q)
        ep = p - pose_p
        er = rotation_error(pose_R, R)
        done = (jnp.linalg.norm(ep) < TOLERANCE) & (jnp.linalg.norm(er) < TOLERANCE)
        e = jnp.concatenate([ep, er])
        dq = jnp.linalg.solve(jac, e)
        # Singular Jacobian: damped least squares, as Rust.
        dq_dls = jnp.linalg.solve(jac.T @ jac + 1e-4 * eye, jac.T @ e)
        dq = jnp.where(jnp.all(jnp.isfinite(dq)), dq, dq_dls)
        scale = jnp.minimum(MAX_STEP / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-30), 1.0)
        return jnp.where(done, q, _wrap(q + scale * dq))

    return jax.lax.fori_loop(0, iterations, body, q0)


def solve_leg(c: dict, p, R, iterations: int = ITERATIONS):
    """(q (6,), ok, position_error, rotation_error) for one leg's sole pose (p, R) in base_link.

    ok: finite goal, residual below `accept_tolerance`, every joint inside its limits (Rust: Ok(..))."""
    dt = p.dtype
    finite = jnp.all(jnp.isfinite(p)) & jnp.all(jnp.isfinite(R))
    p = jnp.where(finite, p, jnp.zeros_like(p))
    R = jnp.where(finite, R, jnp.eye(3, dtype=dt))
    q = refine(c, p, R, seed_solve(c, p, R), iterations)
    pose_p, pose_R = fk(c, q)
    pos_err = jnp.linalg.norm(p - pose_p)
    rot_err = jnp.linalg.norm(rotation_error(pose_R, R))
    tol = accept_tolerance(dt)
    slack = LIMIT_SLACK_F64 if jnp.dtype(dt) == jnp.float64 else LIMIT_SLACK_F32
    in_limits = jnp.all((q >= c["lower"] - slack) & (q <= c["upper"] + slack))
    ok = finite & (pos_err < tol) & (rot_err < tol) & in_limits
    return q, ok, pos_err, rot_err


class LegIK:
    """IK of one leg: `solve(p, R) -> (q (6,), ok, position_error, rotation_error)`, traceable; the dtype of
    `p` (float32 or float64) is the dtype of the computation."""

    def __init__(self, chain: LegChain, iterations: int = ITERATIONS):
        self.chain = chain
        self.seed = Seed.measure(chain)
        self.iterations = int(iterations)

    @property
    def side(self) -> str:
        return self.chain.side

    def params(self, dtype=jnp.float32) -> dict:
        """Chain and seed constants as jnp arrays of `dtype`."""
        src = dict(_chain_params(self.chain), **{k: getattr(self.seed, k) for k in _PARAM_KEYS[9:]})
        return {k: jnp.asarray(v, dtype) for k, v in src.items()}

    def fk(self, q):
        q = jnp.asarray(q)
        return fk(self.params(q.dtype), q)

    def solve(self, p, R):
        p = jnp.asarray(p)
        return solve_leg(self.params(p.dtype), p, jnp.asarray(R, p.dtype), self.iterations)

    def solve_batch(self, p, R):
        """`solve` over leading batch dimensions: p (..., 3), R (..., 3, 3)."""
        return jnp.vectorize(self.solve, signature="(3),(3,3)->(6),(),(),()")(p, R)


class RobotIK:
    """Both legs of the model. Joint vectors are 12 angles in the canonical order (left leg first)."""

    def __init__(self, urdf_path: str | Path = URDF_PATH, iterations: int = ITERATIONS):
        self.urdf_path = Path(urdf_path)
        self.chains = load_chains(urdf_path)
        self.legs = {side: LegIK(self.chains[side], iterations) for side in SIDES}
        self.iterations = int(iterations)
        # Chain order, left leg first: the canonical leg-joint order.
        self.joint_names = self.chains["left"].joint_names + self.chains["right"].joint_names
        self.lower = np.concatenate([self.chains[s].lower for s in SIDES])
        self.upper = np.concatenate([self.chains[s].upper for s in SIDES])

    def _stacked(self, dtype) -> dict:
        pl, pr = self.legs["left"].params(dtype), self.legs["right"].params(dtype)
        return {k: jnp.stack([pl[k], pr[k]]) for k in pl}

    def fk(self, q):
        """Sole poses of both legs for q (..., 12): (p (..., 2, 3), R (..., 2, 3, 3)), left first."""
        q = jnp.asarray(q)
        c = self._stacked(q.dtype)

        def one(qq):
            return jax.vmap(fk)(c, qq.reshape(2, 6))

        return jnp.vectorize(one, signature="(12)->(2,3),(2,3,3)")(q)

    def fk_np(self, q):
        """Float64 numpy FK of both legs (biases and checks outside jit): (p (2, 3), R (2, 3, 3))."""
        q = np.asarray(q, np.float64)
        poses = [fk(self.chains[s], q[6 * i:6 * i + 6], xp=np) for i, s in enumerate(SIDES)]
        return np.stack([p for p, _ in poses]), np.stack([R for _, R in poses])

    def solve(self, p, R):
        """IK of both legs for p (..., 2, 3), R (..., 2, 3, 3) (left first): q (..., 12), ok (..., 2),
        position_error (..., 2), rotation_error (..., 2). Traceable; both legs run as one vmapped batch."""
        p = jnp.asarray(p)
        R = jnp.asarray(R, p.dtype)
        c = self._stacked(p.dtype)
        it = self.iterations

        def one(pp, RR):
            q, ok, pe, re = jax.vmap(lambda cc, a, b: solve_leg(cc, a, b, it))(c, pp, RR)
            return q.reshape(12), ok, pe, re

        return jnp.vectorize(one, signature="(2,3),(2,3,3)->(12),(2),(2),(2)")(p, R)
