"""The run's config as one typed, frozen object, built once from the mapping Rust hands over.

Rust (orchestrator/src/config.rs) owns the config: it layers configs/default.toml, the preset, the
user's file and `--set`, checks every rule and sends the complete result. `Config.from_dict` turns that
mapping into the dataclasses below, once (bridge.py), and each module reads the section it needs.
Nothing in Python supplies a default for a key: a key that is missing, unknown or of the wrong type is a
`ConfigError` that names it, because it means the two languages disagree about the config's shape
(jax_env/tests/test_config.py checks configs/default.toml against these fields). What the types say
(the choices of a `Literal`, fixed tuple lengths) is checked here; the numeric rules stay in Rust.

Library use from Python (tests, notebooks) may hand a mapping to the entry points (KickEnv, train,
the evaluations); they call `Config.of`, which parses a mapping and passes a Config through.
"""

from __future__ import annotations

import dataclasses
import functools
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union

from jax_env.support.errors import UserError


class ConfigError(UserError, ValueError):
    """The config is missing something, has a key it should not, or a value of the wrong type."""


Vec3 = tuple[float, float, float]

# MuJoCo's default solver tolerance (mjOption.tolerance); MJX stops its iterations on the same test.
MUJOCO_TOLERANCE = 1e-8


@dataclass(frozen=True)
class KickConfig:
    """[kick]: what the Rust engine planned (Python reads only the direction, for the tuning's error)."""
    params: str
    ball: tuple[float, float]
    walkready: Literal["stance", "thesis"]
    direction: float
    speed: float


@dataclass(frozen=True)
class SimConfig:
    """[sim]: rates, horizon, the physics backend and each backend's solver."""
    physics_hz: int
    control_hz: int
    horizon_s: float
    backend: Literal["mjx", "mujoco", "warp"]
    solver_iterations: int
    ls_iterations: int
    mujoco_iterations: int
    mujoco_ls_iterations: int
    mujoco_tolerance: float
    cleats_touch_ball: bool
    friction_cone: Literal["pyramidal", "elliptic"]

    @property
    def solver(self) -> tuple[int, int, float]:
        """(iterations, line-search iterations, tolerance) of the backend in use: MJX's fast settings
        (solver_iterations / ls_iterations, MuJoCo's default tolerance) or MuJoCo C's (mujoco_*)."""
        if self.backend == "mujoco":
            return self.mujoco_iterations, self.mujoco_ls_iterations, self.mujoco_tolerance
        return self.solver_iterations, self.ls_iterations, MUJOCO_TOLERANCE

    def physics_label(self) -> str:
        """How a kick figure names its physics, e.g. "MuJoCo C, Newton 100 / 50" or "MJX, Newton 3 / 5"."""
        it, ls, _tol = self.solver
        cone = ", elliptic cone" if self.friction_cone == "elliptic" else ""
        name = {"mujoco": "MuJoCo C", "warp": "MuJoCo Warp"}.get(self.backend, "MJX")
        return f"{name}, Newton {it} / {ls}{cone}"

    def physics(self) -> dict:
        """The physics record that run configs and policy files carry (docs/contracts.md)."""
        it, ls, tol = self.solver
        return {"backend": self.backend, "solver": "newton", "iterations": it, "ls_iterations": ls,
                "tolerance": tol, "cone": self.friction_cone}

    @property
    def n_substeps(self) -> int:
        """Physics steps per control step (Rust checks that physics_hz is a multiple of control_hz)."""
        return self.physics_hz // self.control_hz


@dataclass(frozen=True)
class EnvConfig:
    """[env]: observation, action space, resets, termination, training pushes."""
    observation: str
    action: Literal["joint", "cartesian", "residual"]
    residual_scale: Union[float, tuple[float, ...]]
    rsi: bool
    early_termination: bool
    thesis_rsi_clock: bool
    thesis_foot_frame: bool
    rsi_ball: Literal["replay", "thesis"]
    obs_clip: float
    push_force: float
    push_mode: Literal["window", "thesis"]


@dataclass(frozen=True)
class CartesianConfig:
    """[cartesian]: the Cartesian action's box around each foot and its angle range."""
    left_centre: Vec3
    left_half_extent: Vec3
    right_centre: Vec3
    right_half_extent: Vec3
    angle_range_deg: float


@dataclass(frozen=True)
class RewardConfig:
    """[reward]: the thesis reward's weights and factors (jax_env.env.rewards)."""
    imitation_weight: float
    task_weight: float
    root_weight: float
    end_effector_weight: float
    joint_pos_weight: float
    joint_vel_weight: float
    root_factor: float
    end_effector_factor: float
    joint_pos_factor: float
    joint_vel_factor: float
    ball_velocity_factor: float
    ball_window_s: float
    task: Literal["velocity", "progress", "aimed"]
    lateral_weight: float
    direction_sigma_deg: float
    swing_imitation_scale: float
    swing_start_s: float
    swing_end_s: float


@dataclass(frozen=True)
class PpoConfig:
    """[ppo]: Brax PPO's settings and the networks."""
    num_timesteps: int
    num_envs: int
    unroll_length: int
    batch_size: int
    num_minibatches: int
    num_updates_per_batch: int
    learning_rate: float
    learning_rate_schedule: Literal["constant", "adaptive_kl"]
    desired_kl: float
    discounting: float
    gae_lambda: float
    clipping_epsilon: float
    entropy_cost: float
    vf_loss_coefficient: float
    max_grad_norm: float
    std: Literal["fixed", "learned"]
    action_std: float
    policy_hidden: tuple[int, ...]
    value_hidden: tuple[int, ...]
    activation: Literal["relu", "tanh", "swish", "elu"]
    normalize_observations: bool
    reward_scaling: float
    bootstrap_timeouts: bool
    critic_obs: Literal["policy", "privileged"]


@dataclass(frozen=True)
class TrainConfig:
    """[train]: seed, evaluations, checkpoints, which policy is exported."""
    seed: int
    num_evals: int
    num_eval_envs: int
    checkpoint_every: int
    export: Literal["last", "best"]
    export_score: Literal["distance", "goal"]


@dataclass(frozen=True)
class PerturbConfig:
    """[perturb]: the perturbed episodes (KickEnv.perturbed_reset) and where they apply."""
    evaluation: bool
    training: bool
    ball_offset_m: float
    obs_noise: float
    latency: float
    push_force: float
    friction_scale: float
    mass_scale: float
    kp_scale: float

    @property
    def randomizes_dynamics(self) -> bool:
        """Whether perturbed episodes scale the robot's floor friction, trunk mass or servo kp."""
        return self.friction_scale > 0.0 or self.mass_scale > 0.0 or self.kp_scale > 0.0


@dataclass(frozen=True)
class Config:
    """The whole resolved config (the sections of configs/default.toml)."""
    kick: KickConfig
    sim: SimConfig
    env: EnvConfig
    cartesian: CartesianConfig
    reward: RewardConfig
    ppo: PpoConfig
    train: TrainConfig
    perturb: PerturbConfig

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Config":
        """Parse the complete config mapping; ConfigError names the first key that does not fit."""
        return _parse(cls, data, "")

    @classmethod
    def of(cls, config: "Config | Mapping[str, Any]") -> "Config":
        """`config` itself if it is a Config, else the mapping parsed."""
        return config if isinstance(config, Config) else cls.from_dict(config)

    def to_dict(self) -> dict:
        """The plain mapping (lists for tuples), as Rust sent it: for JSON files and digests."""
        return _plain(self)

    def replace(self, **sections: Mapping[str, Any]) -> "Config":
        """A copy with some keys of some sections changed, e.g. cfg.replace(env={"observation": "GyroState"}),
        each change type-checked as from_dict does."""
        data = self.to_dict()
        for name, changes in sections.items():
            if name not in data:
                raise ConfigError(f"config has no [{name}] section")
            data[name] = {**data[name], **changes}
        return Config.from_dict(data)


DEFAULT_TOML = Path(__file__).resolve().parents[2] / "configs" / "default.toml"


@functools.cache
def load_default() -> Config:
    """configs/default.toml as a Config: the values the project's defaults are (Rust embeds the same file)."""
    with open(DEFAULT_TOML, "rb") as f:
        return Config.from_dict(tomllib.load(f))


def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _parse(cls, data: Any, where: str):
    label = f"[{where}]" if where else "the config"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{label} must be a table, got {type(data).__name__}")
    hints = _hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        what = "section" if not where else "key"
        raise ConfigError(f"{label} has unknown {what}{'s' if len(unknown) > 1 else ''} "
                          f"{', '.join(map(repr, unknown))} (known: {', '.join(names)})")
    values = {}
    for name in names:
        if name not in data:
            raise ConfigError(f"config has no [{name}] section" if not where else f"config [{where}] lacks '{name}'")
        kind = hints[name]
        if dataclasses.is_dataclass(kind):
            values[name] = _parse(kind, data[name], name)
        else:
            values[name] = _value(kind, data[name], f"{where}.{name}")
    return cls(**values)


def _value(kind, v: Any, key: str):
    origin = typing.get_origin(kind)
    if origin is Literal:
        choices = typing.get_args(kind)
        if v not in choices:
            raise ConfigError(f"config {key} must be one of {', '.join(map(repr, choices))}, got {v!r}")
        return v
    if origin in (Union, types.UnionType):
        options = typing.get_args(kind)
        for option in options:
            try:
                return _value(option, v, key)
            except ConfigError:
                pass
        raise ConfigError(f"config {key} must be {' or '.join(map(_what, options))}, got {v!r}")
    if origin is tuple:
        args = typing.get_args(kind)
        if not isinstance(v, (list, tuple)):
            raise ConfigError(f"config {key} must be a list, got {v!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], x, key) for x in v)
        if len(v) != len(args):
            raise ConfigError(f"config {key} must be a list of {len(args)}, got {len(v)} values")
        return tuple(_value(a, x, key) for a, x in zip(args, v))
    if kind is bool:
        if not isinstance(v, bool):
            raise ConfigError(f"config {key} must be true or false, got {v!r}")
        return v
    if kind is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(f"config {key} must be an integer, got {v!r}")
        return v
    if kind is float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"config {key} must be a number, got {v!r}")
        return float(v)
    if kind is str:
        if not isinstance(v, str):
            raise ConfigError(f"config {key} must be a string, got {v!r}")
        return v
    raise TypeError(f"no parser for {kind!r} ({key})")  # a field type this module does not handle: a bug


def _what(kind) -> str:
    """What a value of `kind` is, in the words of the error messages."""
    if typing.get_origin(kind) is tuple:
        return "a list of numbers"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(kind, str(kind))


def _plain(v):
    if dataclasses.is_dataclass(v):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v
