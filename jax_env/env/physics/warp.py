"""MuJoCo Warp behind the physics service (jax_env.env.physics): MJX's `impl="warp"` step, CUDA kernels
called from the jitted env step.

MuJoCo Warp keeps the contacts of all worlds in one pool (`naconmax` across the batch) and its
constraint rows per world (`njmax`); an mjx.Data of the warp implementation carries that pool as
unbatched leaves, which the env's batched state, its reset table and the trainer's auto-reset
(`jnp.where(done, fresh, old)` over every leaf) cannot hold. So the state the env carries is the
MuJoCo C backend's `MjState` (qpos, qvel, ctrl, warm start, the positions-derived fields the env
reads, the cleat forces), and each policy step builds a warp Data from it, runs the substeps
(`mjx.step`) and one kinematics pass at the end (the end state's site poses, as the other backends
return them), and hands the small state back. The pool is sized to the batch: the step is a
`custom_vmap` whose batched rule knows how many worlds it runs.

The cleat forces are the scene's contact sensors (as in MuJoCo C): mjx.step's sensors are those of
its forward pass, i.e. of that substep's solve.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from jax_env.env import scene
from jax_env.env.physics import _Indices
from jax_env.env.physics.mjx import scaled
from jax_env.env.physics.mujoco_c import MjState, mj_state
from jax_env.support.errors import InputError

# Per world: the most contacts and constraint rows MuJoCo Warp has room for. The demonstration in
# MuJoCo C has at most 9 contacts and 64 rows (pyramidal cone) at once; a fall adds a few.
CONTACTS_PER_WORLD = 32
CONSTRAINTS_PER_WORLD = 192
# Leaves of the warp Data template larger than this that hold one value are built in the program
# (jnp.full) instead of embedded as constants (the contact pool of 8192 worlds is tens of MB).
_CONSTANT_LIMIT = 256


def warp_installed() -> bool:
    """Whether MJX can run its warp implementation here (the warp-lang package imports)."""
    try:
        from mujoco.mjx import warp as mjx_warp
    except ImportError:
        return False
    return bool(getattr(mjx_warp, "WARP_INSTALLED", False))


class WarpPhysics:
    """MuJoCo Warp through MJX (see the module docstring); needs a CUDA GPU and warp-lang."""

    name = "warp"

    def __init__(self, mj_model: mujoco.MjModel, n_substeps: int):
        from mujoco import mjx

        if not warp_installed():
            import jax_env

            if not jax_env._WARP_WANTED:
                raise InputError("sim.backend = \"warp\": MuJoCo Warp was not loaded in this process (set "
                                 "DEEPKICK_WARP=1 before importing jax_env; the orchestrator does so for a "
                                 "warp config)")
            raise InputError("sim.backend = \"warp\" needs the warp-lang package that mujoco-mjx "
                             f"{mujoco.__version__} pins (pip install 'mujoco-mjx[warp]'; on the GPU machine "
                             "scripts/warp-parts brings it)")
        self._mjx = mjx
        self.mj_model = mj_model  # the sensors stay on: the cleat forces are the contact sensors
        self.n_substeps = int(n_substeps)
        self.model = mjx.put_model(mj_model, impl="warp")
        self._ids = _Indices(mj_model)
        self._cleat_adr = np.asarray([int(mj_model.sensor_adr[mj_model.sensor(f"{c}_force").id])
                                      for c in scene.CLEATS])
        self._templates: dict[int, object] = {}

    # ----- the state -----
    def from_mj_data(self, d: mujoco.MjData, device=None) -> MjState:
        return mj_state(d, self._cleat_adr)

    def raw_pressure(self, state: MjState):
        return state.cleat_force

    def _template(self, n_worlds: int):
        """A warp Data of one world whose contact pool holds `n_worlds` worlds' contacts (numpy leaves)."""
        t = self._templates.get(n_worlds)
        if t is None:
            with jax.ensure_compile_time_eval():  # called while the step is traced: concrete arrays
                d = self._mjx.make_data(self.mj_model, impl="warp", naconmax=n_worlds * CONTACTS_PER_WORLD,
                                        njmax=CONSTRAINTS_PER_WORLD, device=jax.devices("cpu")[0])
                t = jax.tree_util.tree_map(np.asarray, d)
            self._templates[n_worlds] = t
        return t

    def _data(self, n_worlds: int, qpos, qvel, ctrl, warm):
        def leaf(x):
            if x.size > _CONSTANT_LIMIT and np.all(x == x.flat[0]):
                return jnp.full(x.shape, x.flat[0], x.dtype)
            return jnp.asarray(x)

        d = jax.tree_util.tree_map(leaf, self._template(n_worlds))
        return d.replace(qpos=qpos, qvel=qvel, ctrl=ctrl, qacc_warmstart=warm)

    def _state(self, d, ctrl, cleat) -> MjState:
        return MjState(qpos=d.qpos, qvel=d.qvel, ctrl=ctrl, qacc_warmstart=d.qacc_warmstart, xpos=d.xpos,
                       site_xpos=d.site_xpos, site_xmat=d.site_xmat, cleat_force=cleat)

    def _cleats(self, d):
        return jnp.maximum(d.sensordata[self._cleat_adr], 0.0)

    # ----- the service -----
    def forward(self, qpos, qvel, ctrl) -> MjState:
        mjx = self._mjx

        def one(n_worlds, qpos, qvel, ctrl):
            d = self._data(n_worlds, qpos, qvel, ctrl, jnp.zeros_like(qvel))
            d = mjx.forward(self.model, d)
            return self._state(d, ctrl, self._cleats(d))

        return _per_batch(one)(qpos, qvel, ctrl)

    def scaled_model(self, dynamics):
        """The warp model with domain randomisation's factors (3,) applied (see the service's step)."""
        return scaled(self.model, self._ids, dynamics)

    def step(self, state: MjState, force, every_substep, with_pressure: bool, dynamics=None):
        mjx = self._mjx
        trunk = self._ids.trunk_body
        nbody = self.mj_model.nbody

        def one(n_worlds, qpos, qvel, ctrl, warm, force, every, *dyn):
            m = self.model if not dyn else self.scaled_model(dyn[0])
            zero = jnp.zeros((nbody, 6), jnp.float32)

            def substep(d, i):
                on = jnp.where(i == 0, 1.0, every).astype(jnp.float32)
                d = mjx.step(m, d.replace(xfrc_applied=zero.at[trunk, :3].set(force * on)))
                return d, self._cleats(d)

            d = self._data(n_worlds, qpos, qvel, ctrl, warm)
            d, raw = jax.lax.scan(substep, d, jnp.arange(self.n_substeps))
            d = mjx.kinematics(m, d.replace(xfrc_applied=zero))
            return self._state(d, ctrl, raw[-1]), raw

        extra = () if dynamics is None else (jnp.asarray(dynamics, jnp.float32),)
        new, raw = _per_batch(one)(state.qpos, state.qvel, state.ctrl, state.qacc_warmstart,
                                   jnp.asarray(force, jnp.float32), jnp.asarray(every_substep, jnp.float32),
                                   *extra)
        if not with_pressure:
            # As the other backends: without pressure the last solve's forces stay the state's.
            return new.replace(cleat_force=state.cleat_force), None
        return new, raw


def _per_batch(one):
    """`one(n_worlds, *args)` of one world as a function whose vmap runs the whole batch in one warp call
    with a contact pool for `axis_size` worlds (unbatched: a pool for one)."""

    @jax.custom_batching.custom_vmap
    def f(*args):
        return one(1, *args)

    @f.def_vmap
    def rule(axis_size, in_batched, *args):
        in_axes = tuple(0 if b else None for b in in_batched)
        out = jax.vmap(functools.partial(one, axis_size), in_axes=in_axes)(*args)
        return out, jax.tree_util.tree_map(lambda _: True, out)

    return f
