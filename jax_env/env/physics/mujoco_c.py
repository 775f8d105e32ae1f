"""MuJoCo C worlds on the CPU's threads behind the physics service (jax_env.env.physics), called from the
jitted env step through a `jax.pure_callback`."""

from __future__ import annotations

import atexit
import functools
import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from jax_env.env import scene
from jax_env.env.physics import _Indices, mujoco_threads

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


def mj_state(d: mujoco.MjData, cleat_adr: np.ndarray) -> MjState:
    """The MjState of a MuJoCo C forward pass `d` (float32); cleat_adr: the cleat sensors' addresses."""
    f32 = lambda x: np.asarray(x, np.float32)  # noqa: E731
    return MjState(qpos=f32(d.qpos), qvel=f32(d.qvel), ctrl=f32(d.ctrl),
                   qacc_warmstart=f32(d.qacc_warmstart), xpos=f32(d.xpos), site_xpos=f32(d.site_xpos),
                   site_xmat=f32(d.site_xmat).reshape(-1, 3, 3),
                   cleat_force=f32(np.maximum(d.sensordata[cleat_adr], 0.0)))


_BAD_PHYSICS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQACC)


def _finish_pending_steps():
    """Waits for every dispatched computation whose result is still held. A step left running at exit
    would re-enter Python from XLA's thread (the `pure_callback`) while the interpreter finalises, which
    aborts the process ("PyGILState_Release: thread state must be current")."""
    try:
        jax.block_until_ready(jax.live_arrays())
    except Exception:  # noqa: BLE001 - at exit a failed computation has nothing left to report to
        pass


# Registered after jax's own exit handlers, so it runs before them (atexit runs last-in first-out).
atexit.register(_finish_pending_steps)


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
        self._dynamics: dict[int, np.ndarray] = {}  # per batch: the factors its worlds' models hold
        self._lock = threading.Lock()  # a Batch serves one call at a time (evaluations run in threads)
        self._sizes = (m.nq, m.nv, m.nu, m.nbody, m.nsite)

    # ----- the state -----
    def from_mj_data(self, d: mujoco.MjData, device=None) -> MjState:
        return mj_state(d, self._cleat_adr)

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

    def step(self, state: MjState, force, every_substep, with_pressure: bool, dynamics=None):
        nsub = self.n_substeps
        shapes = self._shapes() + (jax.ShapeDtypeStruct((nsub, len(scene.CLEATS)), jnp.float32),)
        every = jnp.asarray(every_substep, jnp.float32)
        host = functools.partial(self._host_step, with_pressure=bool(with_pressure))
        extra = () if dynamics is None else (jnp.asarray(dynamics, jnp.float32),)
        q, v, w, xpos, sxpos, sxmat, raw = jax.pure_callback(
            host, shapes, state.qpos, state.qvel, state.ctrl, state.qacc_warmstart,
            jnp.asarray(force, jnp.float32), every, *extra, vmap_method="broadcast_all")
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

    def _set_dynamics(self, b, dynamics) -> None:
        """Each world's model with its domain randomisation factors (n, 3) (None: the scene's), written
        only where they changed since the batch's last call (a world keeps them for its episode)."""
        n = b.nsim
        new = np.ones((n, 3)) if dynamics is None else np.asarray(dynamics, np.float64).reshape(n, 3)
        old = self._dynamics.get(n)
        if old is None:
            if dynamics is None:
                return  # never randomised: the batch runs the scene's model itself
            old = np.full((n, 3), np.nan)
        rows = np.nonzero(np.any(new != old, axis=1))[0]
        if rows.size == 0:
            return
        m, ids = self.mj_model, self._ids
        g, t, a = ids.floor_friction_geoms, ids.trunk_body, ids.leg_actuators
        r = rows[:, None]
        b.expand("geom_friction")[r, g[None, :], 0] = m.geom_friction[g, 0][None, :] * new[rows, 0:1]
        b.expand("body_mass")[rows, t] = m.body_mass[t] * new[rows, 1]
        b.expand("body_inertia")[rows, t] = m.body_inertia[t][None, :] * new[rows, 1:2]
        b.expand("actuator_gainprm")[r, a[None, :], 0] = m.actuator_gainprm[a, 0][None, :] * new[rows, 2:3]
        b.expand("actuator_biasprm")[r, a[None, :], 1] = m.actuator_biasprm[a, 1][None, :] * new[rows, 2:3]
        self._dynamics[n] = new

    def _host_step(self, qpos, qvel, ctrl, warm, force, every, dynamics=None, *, with_pressure: bool):
        nsub = self.n_substeps
        with self._lock:
            b, lead = self._load(np.asarray(qpos), np.asarray(qvel), np.asarray(ctrl), np.asarray(warm))
            n = b.nsim
            self._set_dynamics(b, dynamics)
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
