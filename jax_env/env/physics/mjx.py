"""MuJoCo XLA behind the physics service (jax_env.env.physics): the substeps inside the jitted program."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from mujoco.mjx._src import support as mjx_support  # contact forces (MJX 3.17 has no public API for them)

from jax_env.env import scene
from jax_env.env.physics import _Indices


def scaled(m, ids: _Indices, dynamics):
    """An mjx.Model (either implementation) with domain randomisation's factors (3,) on the robot's
    floor friction, the trunk's mass and inertia, and the leg servos' kp."""
    f, mass, kp = dynamics[0], dynamics[1], dynamics[2]
    g, t, a = ids.floor_friction_geoms, ids.trunk_body, ids.leg_actuators
    return m.replace(geom_friction=m.geom_friction.at[g, 0].multiply(f),
                     body_mass=m.body_mass.at[t].multiply(mass),
                     body_inertia=m.body_inertia.at[t].multiply(mass),
                     actuator_gainprm=m.actuator_gainprm.at[a, 0].multiply(kp),
                     actuator_biasprm=m.actuator_biasprm.at[a, 1].multiply(kp))


class MjxPhysics:
    """MuJoCo XLA: the substeps are part of the jitted program (GPU or CPU)."""

    name = "mjx"

    def __init__(self, mj_model: mujoco.MjModel, n_substeps: int):
        import copy

        self.n_substeps = int(n_substeps)
        # The env reads trunk pose and gyro from qpos/qvel (identical to the IMU sensors) and computes the
        # cleat forces from the contacts (raw_pressure): MJX's sensor stage would be wasted work per substep.
        self.mj_model = copy.deepcopy(mj_model)
        self.mj_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self.model = mjx.put_model(self.mj_model)
        self._ids = _Indices(mj_model)
        g = self._ids.cleat_geoms
        f = self._ids.floor_geom
        dims = {max(int(mj_model.geom_condim[c]), int(mj_model.geom_condim[f])) for c in g}
        if len(dims) != 1 or mj_model.geom_priority[g].any() or mj_model.geom_priority[f]:
            raise ValueError("the cleat-floor contacts must share one condim and have no priority")
        self._cleat_condim = dims.pop()

    def from_mj_data(self, d: mujoco.MjData, device=None):
        """put_data lists only the contacts MuJoCo C keeps (distance below margin) in its own order, with
        their constraint rows: an episode's first substep solves on those (the same constraints); from
        the first substep on the step computes its own. Raises ValueError when MuJoCo C has more contacts
        of one kind than MJX has slots for (a scene other than the default one)."""
        return mjx.put_data(self.mj_model, d, device=device)

    def forward(self, qpos, qvel, ctrl):
        data = mjx.make_data(self.model).replace(qpos=qpos, qvel=qvel, ctrl=ctrl)
        return mjx.forward(self.model, data)

    def raw_pressure(self, data):
        """The 8 cleat normal forces [N] of the last constraint solve (clipped >= 0), thesis order. The
        readings are what the scene's `<cleat>_force` contact sensors read in MuJoCo C (checked in the
        tests); MJX 3.17's contact sensor is not used: with reduce = none it reports contact 0 instead of
        the matched contact (all zeros here)."""
        force, ids = mjx_support.contact_force_dim(self.model, data, self._cleat_condim)
        c = data._impl.contact
        g0, g1 = c.geom[ids, 0], c.geom[ids, 1]
        cleat = self._ids.cleat_geoms[:, None]
        floor = self._ids.floor_geom
        match = ((g0 == cleat) & (g1 == floor)) | ((g1 == cleat) & (g0 == floor))
        active = (c.dist[ids] - c.includemargin[ids]) < 0  # as MuJoCo C lists contacts
        return jnp.maximum((match & active).astype(force.dtype) @ force[:, 0], 0.0)

    def scaled_model(self, dynamics):
        """The MJX model with domain randomisation's factors (3,) applied (see the service's step)."""
        return scaled(self.model, self._ids, dynamics)

    def step(self, data, force, every_substep, with_pressure: bool, dynamics=None):
        """Each substep is mjx.step with its position and velocity stages moved to its end (_dynamics,
        then _advance): `data` holds those of its own qpos and qvel already (a reset's forward pass, or
        the previous substep's end), and they depend on neither the controls nor the push. The returned
        state's positions-derived fields (site poses, contacts) are those of its qpos, which the reward
        and the observation read; mjx.step would leave them at the last substep's start and need one
        more kinematics pass per policy step (about 4 s of XLA compile on a 2-core CPU in every program
        that holds the step, BENCHMARKS.md)."""
        zero = jnp.zeros_like(data.xfrc_applied)
        trunk = self._ids.trunk_body
        m = self.model if dynamics is None else self.scaled_model(dynamics)

        def substep(d, i):
            on = jnp.where(i == 0, 1.0, every_substep).astype(jnp.float32)
            d = self._dynamics(m, d.replace(xfrc_applied=zero.at[trunk, :3].set(force * on)))
            raw = self.raw_pressure(d) if with_pressure else None  # this substep's solve, its own contacts
            return self._advance(m, d), raw

        data, raw = jax.lax.scan(substep, data, jnp.arange(self.n_substeps))
        return data.replace(xfrc_applied=zero), raw

    def _dynamics(self, m, d):
        """What mjx.forward computes after its position and velocity stages: actuator forces, smooth
        accelerations and the constraint solve (the sensor stages are disabled in the MJX model)."""
        d = mjx.fwd_acceleration(m, mjx.fwd_actuation(m, d))
        if d._impl.efc_J.size == 0:
            return d.replace(qacc=d.qacc_smooth)
        return mjx.solve(m, d)

    def _advance(self, m, d):
        """Integrate (semi-implicit Euler, the scene's integrator), then the position and velocity stages
        of the new state."""
        d = mjx.euler(m, d)
        return mjx.fwd_velocity(m, mjx.fwd_position(m, d))
