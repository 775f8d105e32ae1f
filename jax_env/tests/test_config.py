"""The typed config (jax_env.support.config) against the files and the Rust side that define the config's shape.

Nothing here compiles: configs/default.toml, the presets and the study specs are parsed, and the
choices of each `Literal` field are compared with the tables the Python modules dispatch on and with
orchestrator/src/config.rs's lists of allowed values."""

from __future__ import annotations

import dataclasses
import re
import tomllib
import typing

import pytest

from _common import REPO, default_config
from jax_env.support import config as C


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def test_default_toml_and_the_config_fields_are_the_same_keys():
    raw = default_config()
    cfg = C.Config.from_dict(raw)
    # Every key of the file is a field and every field a key (from_dict refuses both kinds of mismatch),
    # and nothing is lost or changed on the way.
    assert cfg.to_dict() == raw
    assert [f.name for f in dataclasses.fields(C.Config)] == list(raw)
    for name, section in typing.get_type_hints(C.Config).items():
        assert [f.name for f in dataclasses.fields(section)] == list(raw[name]), name
    assert C.load_default() == cfg


@pytest.mark.parametrize("path", sorted((REPO / "configs" / "presets").glob("*.toml")), ids=lambda p: p.name)
def test_every_preset_layered_on_the_defaults_is_a_valid_config(path):
    with open(path, "rb") as f:
        preset = tomllib.load(f)
    cfg = C.Config.from_dict(_merge(default_config(), preset))
    for section, values in preset.items():
        for key, value in values.items():
            got = getattr(getattr(cfg, section), key)
            assert got == (tuple(value) if isinstance(value, list) else value), f"{path.name}: {section}.{key}"


@pytest.mark.parametrize("path", sorted((REPO / "configs" / "studies").glob("*.toml")), ids=lambda p: p.name)
def test_every_key_a_study_sets_is_a_config_field(path):
    with open(path, "rb") as f:
        spec = tomllib.load(f)
    sets = list(spec.get("set", [])) + [s for v in spec.get("variant", []) for s in v.get("set", [])]
    assert sets, f"{path.name} sets nothing"
    hints = typing.get_type_hints(C.Config)
    for item in sets:
        key = item.split("=", 1)[0].strip()
        section, name = key.split(".", 1)
        assert section in hints, f"{path.name}: {item}"
        assert name in {f.name for f in dataclasses.fields(hints[section])}, f"{path.name}: {item}"


def _choices(cls, name):
    return set(typing.get_args(typing.get_type_hints(cls)[name]))


def test_the_literal_choices_are_what_the_modules_dispatch_on():
    from jax_env.env import actions, observations, pushes
    from jax_env.training import plan as train
    from jax_env.policy import networks

    assert _choices(C.EnvConfig, "action") == set(actions.ACTIONS)
    with pytest.raises(ValueError, match="env.action must be one of joint, cartesian, residual"):
        actions.make_action("polar", None, (), None, None)
    assert _choices(C.PpoConfig, "activation") == set(networks.ACTIVATIONS)
    assert _choices(C.PpoConfig, "learning_rate_schedule") == set(train.LR_SCHEDULES)
    assert _choices(C.EnvConfig, "push_mode") == set(pushes.MODES)
    assert C.load_default().env.observation in observations.STATES


def _rust_choice(source: str, name: str) -> set[str]:
    """The names of a `choice!` enum of config.rs."""
    m = re.search(rf"choice! \{{.*?\n    {name} \{{(.*?)\n    \}}", source, re.S)
    assert m, f"orchestrator/src/config.rs has no choice {name}"
    return set(re.findall(r'=> "([^"]+)"', m.group(1)))


def test_the_literal_choices_are_the_rust_configs():
    source = (REPO / "orchestrator" / "src" / "config.rs").read_text()
    assert _choices(C.EnvConfig, "action") == _rust_choice(source, "Action")
    assert _choices(C.EnvConfig, "push_mode") == _rust_choice(source, "PushMode")
    assert _choices(C.SimConfig, "backend") == _rust_choice(source, "Backend")
    assert _choices(C.SimConfig, "friction_cone") == _rust_choice(source, "FrictionCone")
    assert _choices(C.PpoConfig, "std") == _rust_choice(source, "StdMode")
    assert _choices(C.PpoConfig, "learning_rate_schedule") == _rust_choice(source, "LrSchedule")
    assert _choices(C.PpoConfig, "activation") == _rust_choice(source, "Activation")
    assert _choices(C.KickConfig, "walkready") == _rust_choice(source, "StartPose")
    assert _choices(C.PpoConfig, "critic_obs") == _rust_choice(source, "CriticObs")
    assert _choices(C.RewardConfig, "task") == _rust_choice(source, "Task")
    assert _choices(C.TrainConfig, "export") == _rust_choice(source, "Export")
    assert _choices(C.TrainConfig, "export_score") == _rust_choice(source, "ExportScore")
    assert _choices(C.EnvConfig, "rsi_ball") == _rust_choice(source, "RsiBall")
    from jax_env.env import observations

    assert set(observations.STATES) == _rust_choice(source, "Observation")


def test_a_config_that_does_not_fit_names_the_key():
    raw = default_config()
    cases = [
        ({k: v for k, v in raw.items() if k != "reward"}, r"no \[reward\] section"),
        (_merge(raw, {"extra": {}}), "unknown section 'extra'"),
        ({**raw, "env": {k: v for k, v in raw["env"].items() if k != "push_mode"}}, r"\[env\] lacks 'push_mode'"),
        (_merge(raw, {"env": {"pushforce": 1.0}}), r"\[env\] has unknown key 'pushforce'"),
        (_merge(raw, {"env": {"rsi": 1}}), "env.rsi must be true or false"),
        (_merge(raw, {"ppo": {"num_envs": 8.0}}), "ppo.num_envs must be an integer"),
        (_merge(raw, {"ppo": {"num_envs": True}}), "ppo.num_envs must be an integer"),
        (_merge(raw, {"ppo": {"learning_rate": "fast"}}), "ppo.learning_rate must be a number"),
        (_merge(raw, {"env": {"action": "polar"}}), "env.action must be one of"),
        (_merge(raw, {"kick": {"ball": [0.2]}}), "kick.ball must be a list of 2"),
        (_merge(raw, {"env": {"residual_scale": "big"}}), "env.residual_scale must be a number or"),
        (_merge(raw, {"ppo": {"policy_hidden": 512}}), "ppo.policy_hidden must be a list"),
    ]
    for bad, message in cases:
        with pytest.raises(C.ConfigError, match=message):
            C.Config.from_dict(bad)
    # A ConfigError is a user error (Rust shows its message alone) and a ValueError.
    assert issubclass(C.ConfigError, ValueError)
    from jax_env.support.errors import UserError

    assert issubclass(C.ConfigError, UserError)


def test_the_config_is_frozen_and_replace_checks_what_it_changes():
    cfg = C.load_default()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.env.observation = "GyroState"  # type: ignore[misc]
    other = cfg.replace(env={"observation": "GyroState", "residual_scale": [0.1] * 12}, sim={"horizon_s": 1})
    assert other.env.observation == "GyroState" and other.env.residual_scale == (0.1,) * 12
    assert other.sim.horizon_s == 1.0 and isinstance(other.sim.horizon_s, float)
    assert cfg.env.observation == "PhaseState", "replace changed the original"
    assert hash(other) != hash(cfg)  # frozen and hashable: usable as a cache key
    with pytest.raises(C.ConfigError, match="env.push_mode"):
        cfg.replace(env={"push_mode": "sideways"})
    with pytest.raises(C.ConfigError, match="no \\[physics\\] section"):
        cfg.replace(physics={"x": 1})
    assert C.Config.of(cfg) is cfg and C.Config.of(cfg.to_dict()) == cfg
    assert cfg.sim.n_substeps == 8  # 240 Hz physics under 30 Hz control
