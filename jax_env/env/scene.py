"""The MuJoCo/MJX kick scene: Wolfgang-OP from the project's URDF, a floor and the ball.

`build_model(sim)` returns a compiled `mujoco.MjModel` for the config's [sim] (a jax_env.support.config.SimConfig);
`build_spec(sim)` the `mujoco.MjSpec` behind it.
`python -m jax_env.env.scene --write assets/wolfgang/scene.xml [--config resolved.json]` writes the scene as
MJCF for inspection (a test checks that the committed file matches the generator).

What the generator does, and why
--------------------------------
* Robot: `assets/wolfgang/wolfgang.urdf` loaded with MjSpec. Joint zeros and signs are the URDF's (no `ref`
  offsets). A free joint `root` on `base_link` (the torso is fused into it). Pure URDF frames (soles, toes,
  imu_frame, cleat frames, camera, wrists) become sites of the same name before the static bodies are fused
  (MuJoCo would otherwise fuse them away); `head` is a site at the head link origin.
* Collisions, kept to what matters (MJX cost grows with candidate pairs): cleat spheres and foot plates
  with the floor; cleats, foot plates and shins with the ball; the ball with the floor. Every other robot
  geom has contype = conaffinity = 0 (group 3); visual geoms are group 2 and never collide.
  Bits: the floor has contype 1, the ball contype 2 / conaffinity 1, cleats and plates conaffinity 3,
  shins conaffinity 2, all robot contypes 0 (so robot parts never touch each other).
* Actuators: 20 position actuators, the 12 leg joints first in chain order (left leg first, hip to ankle,
  i.e. the canonical order of docs/contracts.md), then arms and head. Gains per servo type:

      servo (joints)                    kp [Nm/rad]  force limit [Nm]     damping  armature  frictionloss
      MX-106 (hips, ankles)             100          URDF effort (10)     1.7      0.025     0.1
      XH540-W270 (knees)                100          URDF effort (12.9)   1.7      0.025     0.1
      MX-64 (shoulders, elbows, head)   25.5         URDF effort (7.3)    0.66     0.012     0.09

  Justification: damping, armature and frictionloss are the values of the Bit-Bots MuJoCo simulation of
  Wolfgang (full MJCF, wolfgang_model.md sec. 8), tuned there for MuJoCo; the URDF's <dynamics> values are
  Webots-proto parameters with different semantics and are not used. The force limit is the servo stall
  torque from the URDF <limit effort> (2023+ servo data: 10 / 12.9 / 7.3 Nm) rather than the full MJCF's
  uniform 12 Nm, which exceeds the MX-106. The leg stiffness is a deliberate deviation from both upstream
  MJCFs (kp 45 full model, 21 MJX playground; 45 is about the MX-106's default firmware P gain): the thesis
  replayed the demonstration with PyBullet's POSITION_CONTROL, a stiff constraint-based servo, and with
  kp 45 the replayed reference sags 0.10-0.15 rad under the single-support load and falls over the support
  foot's edge before the foot reaches the ball (t = 1.23 s). With kp 100 the replay reaches the ball
  (contact at about 1.17 s). Higher gains (150-500) were tried: they track a little better but still fall
  after the kick (the reference's 0.12 s MOVE_TRUNK_BACK and its small lateral COM margin make the
  demonstration dynamically marginal in any of these settings), so the softest gain that kicks was kept.
  The arms and head only hold fixed targets and keep the full model's MX-64 gain.
  Servo velocity limits are not modelled (MuJoCo has no actuator velocity limit).
* Ball: sphere r 0.07 m, 0.25 kg, hollow-shell inertia 2/3 m r^2 (the thesis used 1 kg m^2 by mistake),
  free joint `ball`, condim 6 so that rolling friction acts. Contact friction is decided explicitly: the ball
  geom has priority 1, so every ball contact (floor, cleats, foot plates, shins) uses the ball's own
  coefficients (sliding 0.5, torsional 0.005, rolling 0.015 m). Without it MuJoCo combines by the maximum and
  the ball-floor contact slid at 1.0, twice the 0.5 that PyBullet's product rule gave the thesis ball
  (0.5 x plane 1.0). BALL_ROLLING_FRICTION 0.015 m is a rolling-resistance torque of 0.015 m x the normal
  force: a rolling deceleration of g x 0.015 / (r (1 + 2/3)) = 1.26 m/s^2 for this hollow ball, in the
  range a kid-size ball shows on artificial turf (about 0.5-1.5 m/s^2); no longer tuned to a distance
  (docs/deviations.md "Ball contact" has the measured distances).
* Sensors: gyro `imu_gyro` and framequat `imu_quat` at imu_frame, and 8 contact sensors `<cleat>_force`
  (cleat sphere vs floor, data=force, first contact: component 0 is the normal force). All are supported by
  MJX 3.17 (its contact sensor refuses only netforce reduction and site/body matching).
* Options: timestep 1 / sim.physics_hz, Newton solver with the backend's iterations, line-search iterations
  and tolerance (`SimConfig.solver`: sim.solver_iterations / ls_iterations for MJX, sim.mujoco_* for MuJoCo C).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import mujoco
import numpy as np

from jax_env.support import files
from jax_env.support.config import Config, SimConfig, load_default
from jax_env.support.errors import UserError

REPO_ROOT = Path(__file__).resolve().parents[2]
URDF_PATH = REPO_ROOT / "assets" / "wolfgang" / "wolfgang.urdf"
SCENE_PATH = REPO_ROOT / "assets" / "wolfgang" / "scene.xml"


BALL_RADIUS = 0.07
BALL_MASS = 0.25
BALL_SLIDE_FRICTION = 0.5  # PyBullet default lateral friction the thesis ball used
BALL_TORSIONAL_FRICTION = 0.005
BALL_ROLLING_FRICTION = 0.015  # [m]; rolling deceleration 1.26 m/s^2 (module docstring)
FLOOR_FRICTION = 1.0  # thesis plane: lateral friction 1

CLEATS = ("llb", "llf", "lrf", "lrb", "rlb", "rlf", "rrf", "rrb")  # thesis pressure-sensor order
CLEAT_FRAMES = (
    "l_cleat_l_back", "l_cleat_l_front", "l_cleat_r_front", "l_cleat_r_back",
    "r_cleat_l_back", "r_cleat_l_front", "r_cleat_r_front", "r_cleat_r_back",
)
SOLE_SITES = ("l_sole", "r_sole")
IMU_SITE = "imu_frame"
HEAD_SITE = "head"
ROOT_BODY = "base_link"
ROOT_JOINT = "root"
BALL_BODY = "ball"
FLOOR_GEOM = "floor"

# Fixed targets of the joints the policy does not command (thesis: shoulders 0, elbows +-45 deg, head 0).
FIXED_TARGETS = {
    "LShoulderPitch": 0.0, "LShoulderRoll": 0.0, "LElbow": math.radians(45.0),
    "RShoulderPitch": 0.0, "RShoulderRoll": 0.0, "RElbow": -math.radians(45.0),
    "HeadPan": 0.0, "HeadTilt": 0.0,
}

# name: (kp, damping, armature, frictionloss); the force limit comes from the URDF effort.
SERVOS = {
    "mx106": (100.0, 1.7, 0.025, 0.1),
    "xh540": (100.0, 1.7, 0.025, 0.1),
    "mx64": (25.5, 0.66, 0.012, 0.09),
}

GROUP_COLLISION = 3
GROUP_VISUAL = 2

_FLOOR_BIT, _BALL_BIT = 1, 2


class SceneError(UserError, ValueError):
    """The URDF does not have what the scene needs."""


def _servo_of(joint_name: str) -> str:
    if joint_name in FIXED_TARGETS:
        return "mx64"
    return "xh540" if joint_name.endswith("Knee") else "mx106"


def _sim_section(sim: SimConfig | None) -> SimConfig:
    # No [sim] given: configs/default.toml's (the committed scene.xml is the thesis setup).
    sim = load_default().sim if sim is None else sim
    if not isinstance(sim, SimConfig):
        raise TypeError(f"the scene takes a jax_env.support.config.SimConfig, got {type(sim).__name__}")
    if sim.physics_hz <= 0:
        raise SceneError(f"sim.physics_hz must be positive, got {sim.physics_hz}")
    return sim


def _chain_joints(spec: mujoco.MjSpec, tip_body: str) -> list[str]:
    """Joints on the path from the root to `tip_body`, root side first (the leg's chain order)."""
    body = spec.body(tip_body)
    if body is None:
        raise SceneError(f"URDF has no link '{tip_body}'")
    names = []
    while body is not None and body.name != "world":
        names.extend(j.name for j in body.joints)
        body = body.parent
    return names[::-1]


def leg_joint_names(spec: mujoco.MjSpec) -> list[str]:
    """The 12 leg joints in chain order, left leg first (the canonical order of docs/contracts.md)."""
    names = _chain_joints(spec, "l_sole") + _chain_joints(spec, "r_sole")
    if len(names) != 12:
        raise SceneError(f"expected 6 joints per leg between base_link and the soles, got {names}")
    return names


def _is_pure_frame(body) -> bool:
    return len(body.joints) == 0 and len(body.geoms) == 0 and body.mass == 0.0 and len(body.bodies) == 0


def build_spec(sim: SimConfig | None = None, urdf_path: str | os.PathLike = URDF_PATH) -> mujoco.MjSpec:
    """The scene as an MjSpec (compile it with `.compile()`) with the config's [sim] (rates, solver)."""
    sim = _sim_section(sim)
    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise SceneError(f"robot URDF not found: {urdf_path}")
    spec = mujoco.MjSpec.from_file(str(urdf_path))
    spec.modelname = "wolfgang_kick"
    legs = _check_joints(spec)
    _add_sites(spec)
    _set_collisions(spec, sim)
    _add_servos(spec, legs)
    _add_world(spec)
    _add_sensors(spec)
    _set_options(spec, sim)
    return spec


def _check_joints(spec: mujoco.MjSpec) -> list[str]:
    """The leg joints; the URDF must have exactly the legs and the fixed arm/head joints."""
    legs = leg_joint_names(spec)
    revolute = [j.name for j in spec.joints]
    missing = [n for n in FIXED_TARGETS if n not in revolute]
    if missing:
        raise SceneError(f"URDF lacks the arm/head joints {missing}")
    extra = set(revolute) - set(legs) - set(FIXED_TARGETS)
    if extra:
        raise SceneError(f"URDF has joints the scene does not know how to drive: {sorted(extra)}")
    return legs


def _add_sites(spec: mujoco.MjSpec) -> None:
    """The URDF's pure frames as sites (before the static bodies are fused away), and the head's."""
    for body in list(spec.bodies):
        if body.name != "world" and _is_pure_frame(body):
            body.add_site(name=body.name, size=[0.005, 0, 0], group=GROUP_VISUAL, rgba=[1, 0.2, 0.2, 1])
    if spec.body("head") is None:
        raise SceneError("URDF has no link 'head'")
    spec.body("head").add_site(name=HEAD_SITE, size=[0.005, 0, 0], group=GROUP_VISUAL)
    for name in SOLE_SITES + (IMU_SITE,) + CLEAT_FRAMES:
        if spec.site(name) is None:
            raise SceneError(f"URDF has no fixed frame '{name}'")


def _set_collisions(spec: mujoco.MjSpec, sim: SimConfig) -> None:
    """Collision filtering (cleats, foot plates and shins collide; nothing else) and visual groups."""
    colliders = {}
    # sim.cleats_touch_ball false: the ball meets only the foot plates and shins (the cleats are studs
    # under the sole, which a kick with the foot's front does not reach; BENCHMARKS.md "The ball contact").
    cleat_bits = _FLOOR_BIT | (_BALL_BIT if sim.cleats_touch_ball else 0)
    for cleat in CLEATS:
        colliders[f"{cleat}_cleat"] = cleat_bits
    for side in ("l", "r"):
        colliders[f"{side}_foot_plate"] = _FLOOR_BIT | _BALL_BIT
        colliders[f"{side}_shin"] = _BALL_BIT
    found = set()
    for geom in spec.geoms:
        geom.contype = 0
        if geom.name in colliders:
            geom.conaffinity = colliders[geom.name]
            geom.condim = 3
            geom.friction = [FLOOR_FRICTION, 0.0, 0.0]
            geom.group = GROUP_COLLISION
            found.add(geom.name)
        elif geom.name.endswith("_vis"):
            geom.conaffinity = 0
            geom.group = GROUP_VISUAL
        else:
            geom.conaffinity = 0
            geom.group = GROUP_COLLISION
    if found != set(colliders):
        raise SceneError(f"URDF lacks the collision elements {sorted(set(colliders) - found)}")
    cleat_spheres = [spec.geom(f"{c}_cleat") for c in CLEATS]
    if any(g.type != mujoco.mjtGeom.mjGEOM_SPHERE for g in cleat_spheres):
        raise SceneError("the <cleat>_cleat collision elements must be spheres")


def _add_servos(spec: mujoco.MjSpec, legs: list[str]) -> None:
    """Joint dynamics per servo (the URDF's Webots-style <dynamics> are replaced), the free root joint,
    the static bodies fused, and a position servo per joint."""
    for joint in spec.joints:
        _kp, damping, armature, frictionloss = SERVOS[_servo_of(joint.name)]
        joint.damping[0] = damping
        joint.armature = armature
        joint.frictionloss = frictionloss

    root = spec.body(ROOT_BODY)
    if root is None:
        raise SceneError(f"URDF has no root link '{ROOT_BODY}'")
    root.add_freejoint(name=ROOT_JOINT)  # before fusing, or the jointless root would merge into the world
    root.pos = [0.0, 0.0, 0.45]
    spec.fuse_static()

    for name in legs + list(FIXED_TARGETS):
        joint = spec.joint(name)
        kp = SERVOS[_servo_of(name)][0]
        effort = float(joint.actfrcrange[1])
        if not effort > 0:
            raise SceneError(f"joint {name} has no positive <limit effort>")
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp)
        act.ctrlrange = list(joint.range)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-effort, effort]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        # The actuator's force cap models the servo; a joint-level cap would only duplicate it.
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _add_world(spec: mujoco.MjSpec) -> None:
    """Floor, light and ball."""
    world = spec.worldbody
    world.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                   contype=_FLOOR_BIT, conaffinity=0, condim=3,
                   friction=[FLOOR_FRICTION, 0.0, 0.0], rgba=[0.3, 0.5, 0.3, 1])
    world.add_light(name="sun", pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    ball = world.add_body(name=BALL_BODY, pos=[0.25, 0.1, BALL_RADIUS])
    ball.add_freejoint(name=BALL_BODY)
    ball.explicitinertial = True
    ball.mass = BALL_MASS
    ball.ipos = [0.0, 0.0, 0.0]  # must be explicit: left unset it is not the body origin
    ball.iquat = [1.0, 0.0, 0.0, 0.0]
    shell = 2.0 / 3.0 * BALL_MASS * BALL_RADIUS**2
    ball.inertia = [shell, shell, shell]
    ball.add_geom(name=BALL_BODY, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[BALL_RADIUS, 0, 0],
                  contype=_BALL_BIT, conaffinity=_FLOOR_BIT, condim=6, priority=1,
                  friction=[BALL_SLIDE_FRICTION, BALL_TORSIONAL_FRICTION, BALL_ROLLING_FRICTION],
                  group=0, rgba=[0.95, 0.95, 0.95, 1])


def _add_sensors(spec: mujoco.MjSpec) -> None:
    """The IMU (gyro, orientation) and the cleats' contact forces with the floor."""
    spec.add_sensor(name="imu_gyro", type=mujoco.mjtSensor.mjSENS_GYRO,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=IMU_SITE)
    spec.add_sensor(name="imu_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=IMU_SITE)
    for cleat in CLEATS:
        # intprm = (dataspec: bit 1 = force, reduce: 0 = none, num: 1 contact)
        spec.add_sensor(name=f"{cleat}_force", type=mujoco.mjtSensor.mjSENS_CONTACT,
                        objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=f"{cleat}_cleat",
                        reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=FLOOR_GEOM,
                        intprm=[1 << 1, 0, 1])


def _set_options(spec: mujoco.MjSpec, sim: SimConfig) -> None:
    """Timestep, integrator and the solver of the backend in use."""
    opt = spec.option
    opt.timestep = 1.0 / float(sim.physics_hz)
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    # The solver of the backend in use (sim.backend): MJX's fast settings or MuJoCo C's converged ones.
    opt.iterations, opt.ls_iterations, opt.tolerance = sim.solver
    opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    # sim.friction_cone: MuJoCo's default pyramid, or the exact cone (under the pyramid a ball that
    # slides while it spins curves off its launch direction; BENCHMARKS.md, "The friction cone").
    opt.cone = (mujoco.mjtCone.mjCONE_ELLIPTIC if sim.friction_cone == "elliptic"
                else mujoco.mjtCone.mjCONE_PYRAMIDAL)
    spec.compiler.fusestatic = True


def build_model(sim: SimConfig | None = None, urdf_path: str | os.PathLike = URDF_PATH) -> mujoco.MjModel:
    """The compiled scene with the config's [sim] (None: configs/default.toml's)."""
    return build_spec(sim, urdf_path).compile()


def scene_xml(sim: SimConfig | None = None, urdf_path: str | os.PathLike = URDF_PATH) -> str:
    spec = build_spec(sim, urdf_path)
    spec.compile()
    return spec.to_xml()


def write_scene(path: str | os.PathLike, sim: SimConfig | None = None) -> None:
    files.write_atomic(path, scene_xml(sim))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write the MJX kick scene as MJCF.")
    parser.add_argument("--write", required=True, help="output path, e.g. assets/wolfgang/scene.xml")
    parser.add_argument("--config", help="resolved config JSON (default: the [sim] of configs/default.toml)")
    args = parser.parse_args(argv)
    sim = None
    if args.config:
        with open(args.config) as f:
            sim = Config.from_dict(json.load(f)).sim
    write_scene(args.write, sim)
    m = mujoco.MjModel.from_xml_path(args.write)
    print(f"wrote {args.write}: nq {m.nq} nv {m.nv} nu {m.nu} nbody {m.nbody} ngeom {m.ngeom} "
          f"nsensor {m.nsensor} mass {float(np.sum(m.body_mass)):.4f} kg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
