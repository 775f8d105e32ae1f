"""The physics the kick env steps, behind one narrow service with two implementations (config sim.backend).

The env (jax_env.env.KickEnv) owns every semantic of the kick task: actions, rewards, observations,
resets, pushes, termination. What it asks of the physics is small, and this module is all of it:

    physics = make_physics(mj_model, backend, n_substeps)  # MjxPhysics or MujocoPhysics
    physics.name                      "mjx" | "mujoco"
    physics.from_mj_data(d) -> state  the state of a MuJoCo C forward pass `d` (the env's reset table)
    physics.forward(qpos, qvel, ctrl) -> state     the same, computed inside a jitted program
    physics.step(state, force, every_substep, with_pressure) -> (state, raw)
                                      n_substeps physics steps with `force` (3,) [N, world] on the trunk's
                                      centre of mass (on the first substep only unless every_substep > 0);
                                      raw: the (n_substeps, 8) cleat normal forces of each substep's
                                      solve (clipped >= 0, scene.CLEATS order) when with_pressure, else None
    physics.raw_pressure(state) -> (8,)   the cleat normal forces of the state's last solve

A state is a pytree whose fields the env reads by MuJoCo's names: qpos, qvel, ctrl (all actuators),
xpos (nbody, 3), site_xpos (nsite, 3), site_xmat (nsite, 3, 3), the positions-derived ones those of
its own qpos. MJX's is an mjx.Data. MuJoCo C's is an `MjState`, these fields plus qacc_warmstart (the
solver's warm start, which MuJoCo C carries from step to step as MJX does) and cleat_force.

MujocoPhysics steps MuJoCo C worlds (`mujoco.batch.Batch`, one world per env, on all the CPU's threads,
float64) from a `jax.pure_callback` inside the jitted env step, so brax's PPO, the evaluations and the
wrappers run unchanged: under vmap the callback gets the whole batch of envs at once. The env's state
crosses the boundary in float32 once per policy step (the substeps run in float64 between). What the
boundary costs is measured in BENCHMARKS.md ("The MuJoCo C backend"). A world whose physics MuJoCo C
rejects (its bad-qpos/qvel/qacc warning: MuJoCo C would reset it silently) comes back with NaN qpos,
so the env's NaN handling applies to both backends alike.

Threads: DEEPKICK_MUJOCO_THREADS (default: the CPUs this process may use).
"""

from __future__ import annotations

import functools
import os
import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx
from mujoco.mjx._src import support as mjx_support  # contact forces (MJX 3.17 has no public API for them)

from jax_env import scene
from jax_env.errors import InputError

BACKENDS = ("mjx", "mujoco")
THREADS_ENV = "DEEPKICK_MUJOCO_THREADS"


def make_physics(mj_model: mujoco.MjModel, backend: str, n_substeps: int):
    """The physics service of `backend` for the scene `mj_model` (whose opt holds the solver to use)."""
    if backend == "mjx":
        return MjxPhysics(mj_model, n_substeps)
    if backend == "mujoco":
        return MujocoPhysics(mj_model, n_substeps)
    raise InputError(f"sim.backend must be one of {', '.join(BACKENDS)}, got {backend!r}")


def mujoco_threads() -> int:
    """Threads MuJoCo C worlds are stepped on: DEEPKICK_MUJOCO_THREADS, else every usable CPU."""
    value = os.environ.get(THREADS_ENV, "").strip()
    if value:
        try:
            n = int(value)
        except ValueError:
            raise InputError(f"{THREADS_ENV}={value!r} is not a whole number of threads") from None
        if n < 1:
            raise InputError(f"{THREADS_ENV}={value!r} must be >= 1")
        return n
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class _Indices:
    """Static ids the physics needs (cleats, floor, trunk)."""

    def __init__(self, m: mujoco.MjModel):
        self.cleat_geoms = np.asarray([m.geom(f"{c}_cleat").id for c in scene.CLEATS])
        self.floor_geom = m.geom(scene.FLOOR_GEOM).id
        self.trunk_body = m.body(scene.ROOT_BODY).id


# --------------------------------------------------------------------------------------------- MJX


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

    def step(self, data, force, every_substep, with_pressure: bool):
        """Each substep is mjx.step with its position and velocity stages moved to its end (_dynamics,
        then _advance): `data` holds those of its own qpos and qvel already (a reset's forward pass, or
        the previous substep's end), and they depend on neither the controls nor the push. The returned
        state's positions-derived fields (site poses, contacts) are those of its qpos, which the reward
        and the observation read; mjx.step would leave them at the last substep's start and need one
        more kinematics pass per policy step (about 4 s of XLA compile on a 2-core CPU in every program
        that holds the step, BENCHMARKS.md)."""
        zero = jnp.zeros_like(data.xfrc_applied)
        trunk = self._ids.trunk_body

        def substep(d, i):
            on = jnp.where(i == 0, 1.0, every_substep).astype(jnp.float32)
            d = self._dynamics(d.replace(xfrc_applied=zero.at[trunk, :3].set(force * on)))
            raw = self.raw_pressure(d) if with_pressure else None  # this substep's solve, its own contacts
            return self._advance(d), raw

        data, raw = jax.lax.scan(substep, data, jnp.arange(self.n_substeps))
        return data.replace(xfrc_applied=zero), raw

    def _dynamics(self, d):
        """What mjx.forward computes after its position and velocity stages: actuator forces, smooth
        accelerations and the constraint solve (the sensor stages are disabled in the MJX model)."""
        m = self.model
        d = mjx.fwd_acceleration(m, mjx.fwd_actuation(m, d))
        if d._impl.efc_J.size == 0:
            return d.replace(qacc=d.qacc_smooth)
        return mjx.solve(m, d)

    def _advance(self, d):
        """Integrate (semi-implicit Euler, the scene's integrator), then the position and velocity stages
        of the new state."""
        m = self.model
        d = mjx.euler(m, d)
        return mjx.fwd_velocity(m, mjx.fwd_position(m, d))


# ---------------------------------------------------------------------------------------- MuJoCo C


@struct.dataclass
class MjState:
    """A MuJoCo C world's state as the env carries it (float32), with the fields it reads."""
    qpos: jax.Array  # (nq,)
    qvel: jax.Array  # (nv,)
    ctrl: jax.Array  # (nu,)
    qacc_warmstart: jax.Array  # (nv,) the solver's warm start for the next substep
    xpos: jax.Array  # (nbody, 3)
    site_xpos: jax.Array  # (nsite, 3)
    site_xmat: jax.Array  # (nsite, 3, 3)
    cleat_force: jax.Array  # (8,) cleat normal forces of the last solve [N], clipped >= 0


_BAD_PHYSICS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQACC)


class MujocoPhysics:
    """MuJoCo C worlds on the CPU's threads, called from the jitted env step (see the module docstring)."""

    name = "mujoco"

    def __init__(self, mj_model: mujoco.MjModel, n_substeps: int):
        from mujoco import batch as mj_batch

        self._batch_mod = mj_batch
        self.mj_model = mj_model  # the sensors stay on: the cleat forces are the contact sensors
        self.n_substeps = int(n_substeps)
        self.threads = mujoco_threads()
        m = mj_model
        self._ids = _Indices(m)
        adr = []
        for c in scene.CLEATS:
            s = m.sensor(f"{c}_force")
            adr.append(int(m.sensor_adr[s.id]))  # component 0: the normal force
        self._cleat_adr = np.asarray(adr)
        self._batches: dict[int, object] = {}
        self._lock = threading.Lock()  # a Batch serves one call at a time (evaluations run in threads)
        self._sizes = (m.nq, m.nv, m.nu, m.nbody, m.nsite)

    # ----- the state -----
    def from_mj_data(self, d: mujoco.MjData, device=None) -> MjState:
        f32 = lambda x: np.asarray(x, np.float32)  # noqa: E731
        return MjState(qpos=f32(d.qpos), qvel=f32(d.qvel), ctrl=f32(d.ctrl),
                       qacc_warmstart=f32(d.qacc_warmstart), xpos=f32(d.xpos), site_xpos=f32(d.site_xpos),
                       site_xmat=f32(d.site_xmat).reshape(-1, 3, 3),
                       cleat_force=f32(np.maximum(d.sensordata[self._cleat_adr], 0.0)))

    def raw_pressure(self, state: MjState):
        return state.cleat_force

    def _shapes(self, lead=()):
        nq, nv, nu, nbody, nsite = self._sizes
        f = lambda *s: jax.ShapeDtypeStruct(lead + s, jnp.float32)  # noqa: E731
        return f(nq), f(nv), f(nv), f(nbody, 3), f(nsite, 3), f(nsite, 3, 3)

    def forward(self, qpos, qvel, ctrl) -> MjState:
        shapes = self._shapes() + (jax.ShapeDtypeStruct((len(scene.CLEATS),), jnp.float32),)
        q, v, w, xpos, sxpos, sxmat, cleat = jax.pure_callback(
            self._host_forward, shapes, qpos, qvel, ctrl, vmap_method="broadcast_all")
        return MjState(qpos=q, qvel=v, ctrl=ctrl, qacc_warmstart=w, xpos=xpos, site_xpos=sxpos,
                       site_xmat=sxmat, cleat_force=cleat)

    def step(self, state: MjState, force, every_substep, with_pressure: bool):
        nsub = self.n_substeps
        shapes = self._shapes() + (jax.ShapeDtypeStruct((nsub, len(scene.CLEATS)), jnp.float32),)
        every = jnp.asarray(every_substep, jnp.float32)
        host = functools.partial(self._host_step, with_pressure=bool(with_pressure))
        q, v, w, xpos, sxpos, sxmat, raw = jax.pure_callback(
            host, shapes, state.qpos, state.qvel, state.ctrl, state.qacc_warmstart,
            jnp.asarray(force, jnp.float32), every, vmap_method="broadcast_all")
        # Without pressure no forces are recorded: the last solve's stay those of the state before.
        cleat = raw[-1] if with_pressure else state.cleat_force
        new = MjState(qpos=q, qvel=v, ctrl=state.ctrl, qacc_warmstart=w, xpos=xpos, site_xpos=sxpos,
                      site_xmat=sxmat, cleat_force=cleat)
        return new, (raw if with_pressure else None)

    # ----- the host side -----
    def _batch(self, n: int):
        b = self._batches.get(n)
        if b is None:
            b = self._batch_mod.Batch(self.mj_model, n, nthread=min(self.threads, n))
            # Derived fields are copied out only once bound: bind them before the first call.
            for name in ("xpos", "site_xpos", "site_xmat", "sensordata"):
                b.bind(name)
            self._batches[n] = b
        return b

    def _outputs(self, b, lead, bad):
        nq, nv, nu, nbody, nsite = self._sizes
        q = np.asarray(b.qpos, np.float32).copy()
        q[bad] = np.nan
        out = (q, np.asarray(b.qvel, np.float32), np.asarray(b.qacc_warmstart, np.float32),
               np.asarray(b.xpos, np.float32), np.asarray(b.site_xpos, np.float32),
               np.asarray(b.site_xmat, np.float32).reshape(-1, nsite, 3, 3))
        return tuple(x.reshape(lead + x.shape[1:]) for x in out)

    def _load(self, qpos, qvel, ctrl, warm=None):
        nq, nv, nu, _, _ = self._sizes
        lead = qpos.shape[:-1]
        qpos, qvel, ctrl = qpos.reshape(-1, nq), qvel.reshape(-1, nv), ctrl.reshape(-1, nu)
        b = self._batch(qpos.shape[0])
        b.qpos[:] = qpos
        b.qvel[:] = qvel
        b.ctrl[:] = ctrl
        b.qacc_warmstart[:] = 0.0 if warm is None else warm.reshape(-1, nv)
        b.xfrc_applied[:] = 0.0
        b.time[:] = 0.0
        return b, lead

    def _rejected(self, b):
        """Worlds whose state MuJoCo C rejected in this call (it resets such a world and sets the
        warning's count to 1, the same count as on an earlier call: the counters are cleared per call)."""
        return np.asarray(b.warning)[:, list(int(w) for w in _BAD_PHYSICS), 1].sum(axis=1) > 0

    def _run(self, b, call):
        """`call()` with the warning counters cleared; the worlds MuJoCo C rejected or raised in."""
        b.warning[...] = 0
        try:
            call()
        except self._batch_mod.SimulationError as e:  # those worlds kept their state: flag them
            bad = self._rejected(b)
            bad[np.asarray(e.ids)] = True
            return bad
        return self._rejected(b)

    def _host_forward(self, qpos, qvel, ctrl):
        with self._lock:
            b, lead = self._load(np.asarray(qpos), np.asarray(qvel), np.asarray(ctrl))
            bad = self._run(b, b.forward)
            cleat = np.maximum(np.asarray(b.sensordata)[:, self._cleat_adr], 0.0).astype(np.float32)
            return self._outputs(b, lead, bad) + (cleat.reshape(lead + cleat.shape[1:]),)

    def _host_step(self, qpos, qvel, ctrl, warm, force, every, with_pressure: bool):
        nsub = self.n_substeps
        with self._lock:
            b, lead = self._load(np.asarray(qpos), np.asarray(qvel), np.asarray(ctrl), np.asarray(warm))
            n = b.nsim
            force = np.asarray(force, np.float64).reshape(n, 3)
            first_only = (np.asarray(every, np.float64).reshape(n) == 0.0) & np.any(force != 0.0, axis=1)
            # The controls and the push are state the worlds keep from substep to substep: set once.
            trunk = self._ids.trunk_body
            b.xfrc_applied[:, trunk, :3] = force
            pos = int(mujoco.mjtStage.mjSTAGE_POS)
            raw = np.zeros((n, nsub, len(scene.CLEATS)), np.float32)

            def advance():
                if first_only.any():
                    # The thesis push acts on the first substep of the policy step only.
                    first = self._advance(b, 1, with_pressure, 0)
                    if first is not None:
                        raw[:, :1] = first
                    b.xfrc_applied[first_only, trunk, :3] = 0.0
                    rest = self._advance(b, nsub - 1, with_pressure, pos)
                    if rest is not None:
                        raw[:, 1:] = rest
                else:
                    rest = self._advance(b, nsub, with_pressure, pos)
                    if rest is not None:
                        raw[:] = rest

            bad = self._run(b, advance)  # the push is cleared with the next call's _load
            return self._outputs(b, lead, bad) + (raw.reshape(lead + raw.shape[1:]),)

    def _advance(self, b, nstep: int, with_pressure: bool, stage: int):
        """nstep substeps of every world, then the forward stages up to `stage` at the new state (the
        positions stage: site poses and contacts of the end state). With pressure, returns the cleat
        forces of each substep's solve (mj_step's sensors are those of its forward pass), (n, nstep, 8)."""
        if nstep <= 0:
            if stage:
                b.forward(stage=stage)
            return None
        if not with_pressure:
            b.step(nstep=nstep, stage=stage)
            return None
        rec = b.rollout(nstep, None, record=("sensordata",))
        if stage:
            b.forward(stage=stage)
        return np.maximum(rec["sensordata"][:, :, self._cleat_adr], 0.0).astype(np.float32)
