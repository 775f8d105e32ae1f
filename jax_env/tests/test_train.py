"""Tests of the training side: compat shim, networks, export/load parity, PPO training with stop/resume,
divergence handling and evaluation on the real MJX KickEnv.

Run: .venv/bin/python -m pytest jax_env/tests/test_train.py -x -q
All training tests share one small fixed set of shapes (TINY below) so XLA compiles each function once
(and the persistent cache in .jax_cache makes later runs cheap).
"""

from __future__ import annotations

import copy
import csv
import json
import os
import tomllib
import warnings

# The JAX environment (log level, compile cache) is set in conftest.py, before jax is imported.
_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from brax.training.acme import running_statistics, specs  # noqa: E402
from safetensors import safe_open  # noqa: E402
from safetensors.numpy import load_file  # noqa: E402

from jax_env.training import brax_patches, metrics_log, wrappers  # noqa: E402
from jax_env.policy import checkpoints
from jax_env.policy import export, networks
from jax_env.support import compat
from jax_env.support.config import Config  # noqa: E402


def _default_config() -> dict:
    with open(os.path.join(_ROOT, "configs", "default.toml"), "rb") as f:
        return tomllib.load(f)


# The one small training setup every training test uses (shapes fixed => compiled once). With brax's
# KL-adaptive learning rate, a program of its own: the CLI tests train with the default constant rate.
# On the MuJoCo C backend: the trainer is the same whatever steps the physics (multi_device.rs trains
# through MJX), and its programs compile in seconds instead of a minute.
TINY = {
    "sim": dict(backend="mujoco"),
    "ppo": dict(num_timesteps=256, num_envs=4, unroll_length=8, batch_size=4, num_minibatches=2,
                num_updates_per_batch=2, policy_hidden=[32, 32], value_hidden=[32, 32],
                learning_rate_schedule="adaptive_kl", desired_kl=0.01),
    "train": dict(num_evals=3, num_eval_envs=2, checkpoint_every=1, seed=0),
}
TINY_EPOCH = 128  # 256 steps over num_evals - 1 = 2 epochs of 2 training steps of 4*8*2 = 64 env steps
TINY_CHUNK = 64  # each epoch runs as 2 brax epochs of one training step (a stop waits for one of them)


def tiny_config() -> dict:
    cfg = _default_config()
    for section, values in TINY.items():
        cfg[section].update(values)
    return cfg


# ------------------------------------------------------------------------------------------------ shim


def test_shim_matches_device_put_replicated_semantics():
    devices = jax.local_devices()
    tree = {"a": jnp.arange(6, dtype=jnp.float32).reshape(2, 3), "b": (np.int32(7), np.ones(4, np.uint32)),
            "c": 2.5}
    out = compat.device_put_replicated(tree, devices)
    n = len(devices)
    for leaf_in, leaf_out in zip(jax.tree_util.tree_leaves(tree), jax.tree_util.tree_leaves(out)):
        leaf_in = np.asarray(leaf_in)
        assert leaf_out.shape == (n,) + leaf_in.shape
        assert leaf_out.dtype == jnp.asarray(leaf_in).dtype
        np.testing.assert_array_equal(np.asarray(leaf_out), np.stack([leaf_in] * n))
        # slice i lives on device i
        shard_devices = [s.device for s in sorted(leaf_out.addressable_shards, key=lambda s: s.index[0].start or 0)]
        assert shard_devices == devices
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        native = getattr(jax, "device_put_replicated", None)
    if native is not None and native is not compat.device_put_replicated:
        ref = native(tree, devices)
        for a, b in zip(jax.tree_util.tree_leaves(ref), jax.tree_util.tree_leaves(out)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
            assert a.shape == b.shape and a.dtype == b.dtype
    with pytest.raises(ValueError, match="non-empty"):
        compat.device_put_replicated(tree, [])


def test_shim_install_is_idempotent_and_only_fills_a_gap(monkeypatch):
    had = "device_put_replicated" in jax.__dict__
    before = jax.__dict__.get("device_put_replicated")
    try:
        if compat._has_native():
            assert compat.install() is False  # jax < 0.10: untouched
            assert jax.__dict__.get("device_put_replicated") is before
        # Pretend this jax removed it (as 0.10 did).
        monkeypatch.setattr(compat, "_has_native", lambda: False)
        assert compat.install() is True
        assert jax.device_put_replicated is compat.device_put_replicated
        assert compat.install() is True
        assert jax.device_put_replicated is compat.device_put_replicated
        y = jax.device_put_replicated(jnp.ones(3), jax.local_devices())
        assert y.shape == (len(jax.local_devices()), 3)
    finally:
        if had:
            jax.__dict__["device_put_replicated"] = before
        else:
            jax.__dict__.pop("device_put_replicated", None)


# -------------------------------------------------------------------------------------------- networks


def _small_net_config(activation="relu", obs_clip=5.0):
    cfg = _default_config()
    cfg["ppo"].update(action_std=0.1, policy_hidden=[16, 16], value_hidden=[8], activation=activation,
                      normalize_observations=True)
    cfg["env"]["obs_clip"] = obs_clip
    return cfg


BIAS = np.linspace(-0.6, 0.6, 12).astype(np.float32)


def _make_net(cfg, n_obs=3, bias=BIAS):
    c = Config.from_dict(cfg)
    return networks.network_factory(c.ppo, c.env.obs_clip, bias)(
        n_obs, 12, preprocess_observations_fn=running_statistics.normalize)


def _normalizer(n_obs=3, seed=2):
    ns = running_statistics.init_state(specs.Array((n_obs,), jnp.dtype("float32")))
    data = jax.random.normal(jax.random.PRNGKey(seed), (500, n_obs)) * jnp.array([3.0, 0.2, 1.0][:n_obs]) + 1.0
    return running_statistics.update(ns, data)


def test_network_shapes_fixed_std_and_output_bias():
    net = _make_net(_small_net_config())
    pp = net.policy_network.init(jax.random.PRNGKey(0))
    vp = net.value_network.init(jax.random.PRNGKey(1))
    shapes = jax.tree_util.tree_map(lambda a: a.shape, pp)["params"]
    assert shapes == {"hidden_0": {"kernel": (3, 16), "bias": (16,)}, "hidden_1": {"kernel": (16, 16), "bias": (16,)},
                      "hidden_2": {"kernel": (16, 12), "bias": (12,)}}
    vshapes = jax.tree_util.tree_map(lambda a: a.shape, vp)["params"]
    assert vshapes == {"hidden_0": {"kernel": (3, 8), "bias": (8,)}, "hidden_1": {"kernel": (8, 1), "bias": (1,)}}
    # Output bias is exactly the given action bias; hidden biases start at zero.
    np.testing.assert_array_equal(np.asarray(pp["params"]["hidden_2"]["bias"]), BIAS)
    assert not np.any(np.asarray(pp["params"]["hidden_0"]["bias"]))
    ns = _normalizer()
    obs = jax.random.normal(jax.random.PRNGKey(3), (64, 3)) * 3
    mean = net.policy_network.apply(ns, pp, obs)
    assert mean.shape == (64, 12)
    # Small head gain (0.01): at init the mean is the bias (walkready) up to a few hundredths.
    assert float(jnp.max(jnp.abs(mean - BIAS))) < 0.1
    assert net.value_network.apply(ns, vp, obs).shape == (64,)

    # Fixed std: the network outputs only the mean (param_size = action size), the std is the config value.
    dist = net.parametric_action_distribution
    assert dist.param_size == 12
    d = dist.create_dist(mean)
    np.testing.assert_allclose(np.asarray(d.scale), 0.1)
    samples = dist.sample(jnp.broadcast_to(mean[0], (20000, 12)), jax.random.PRNGKey(4))
    np.testing.assert_allclose(np.std(np.asarray(samples), axis=0), 0.1, rtol=0.05)
    np.testing.assert_allclose(np.mean(np.asarray(samples), axis=0), np.asarray(mean[0]), atol=0.005)
    # Deterministic action = mean, no squashing (identity postprocessing).
    np.testing.assert_array_equal(np.asarray(dist.mode(mean)), np.asarray(mean))
    # log_prob of a diagonal Gaussian with sigma 0.1, summed over the 12 dims.
    x = mean + 0.05
    expected = 12 * (-0.5 * 0.5 ** 2 - np.log(0.1) - 0.5 * np.log(2 * np.pi)) * np.ones(64)
    np.testing.assert_allclose(np.asarray(dist.log_prob(mean, x)), expected, rtol=1e-5)
    ent = np.asarray(dist.entropy(mean, jax.random.PRNGKey(0)))
    np.testing.assert_allclose(ent, 12 * (0.5 + 0.5 * np.log(2 * np.pi) + np.log(0.1)), rtol=1e-5)
    # The std is not a parameter anywhere: no leaf of size 12 other than the output bias.
    sizes = [a.size for a in jax.tree_util.tree_leaves(pp)]
    assert sizes.count(12) == 1


def test_learned_std_is_a_trained_parameter_and_the_export_is_the_mean(tmp_path):
    cfg = _small_net_config()
    cfg["ppo"] = dict(cfg["ppo"], std="learned", action_std=0.2)
    net = _make_net(cfg)
    pp = net.policy_network.init(jax.random.PRNGKey(0))
    assert np.asarray(pp["params"]["log_std"]).shape == (12,)
    np.testing.assert_allclose(networks.learned_std(pp), 0.2, rtol=1e-6)
    ns = _normalizer()
    obs = jax.random.normal(jax.random.PRNGKey(3), (64, 3))
    logits = net.policy_network.apply(ns, pp, obs)
    dist = net.parametric_action_distribution
    assert dist.param_size == 24 and logits.shape == (64, 24)
    mean = logits[:, :12]
    np.testing.assert_array_equal(np.asarray(dist.mode(logits)), np.asarray(mean))
    x = mean + 0.1
    expected = 12 * (-0.5 * 0.5 ** 2 - np.log(0.2) - 0.5 * np.log(2 * np.pi)) * np.ones(64)
    np.testing.assert_allclose(np.asarray(dist.log_prob(logits, x)), expected, rtol=1e-5)
    # The PPO loss reaches the std: the gradient of the log-likelihood of wide samples widens it.
    far = mean + 0.6

    def nll(p):
        return -jnp.mean(dist.log_prob(net.policy_network.apply(ns, p, obs), far))

    g = jax.grad(nll)(pp)["params"]["log_std"]
    assert np.all(np.asarray(g) < 0), "wide samples must push log_std up"
    ent = np.asarray(dist.entropy(logits, jax.random.PRNGKey(0)))
    np.testing.assert_allclose(ent, 12 * (0.5 + 0.5 * np.log(2 * np.pi) + np.log(0.2)), rtol=1e-5)
    # Export writes the mean network only, and the numpy reader reproduces the JAX mean.
    path = export.export_policy((ns, pp, None), Config.from_dict(cfg),
                                {"name": "T", "components": [{"name": "x", "size": 3}],
                                "size": 3}, {"type": "joint", "size": 12, "joint_order": [f"j{i}" for i in range(12)],
                                             "low": [-1.0] * 12, "high": [1.0] * 12}, tmp_path / "p.safetensors")
    loaded = export.load_policy(path)
    assert [k.shape[1] for k, _ in loaded.layers][-1] == 12
    np.testing.assert_allclose(export.act(loaded, np.asarray(obs), clip=False), np.asarray(mean), atol=1e-5)
    with pytest.raises(ValueError, match="learned std"):
        bad = _small_net_config()
        bad["ppo"] = dict(bad["ppo"], std="learned", action_std=3.0)
        _make_net(bad)


@pytest.mark.parametrize("activation", ["relu", "tanh", "swish", "elu"])
def test_activations_build(activation):
    net = _make_net(_small_net_config(activation))
    pp = net.policy_network.init(jax.random.PRNGKey(0))
    assert net.policy_network.apply(_normalizer(), pp, jnp.ones((2, 3))).shape == (2, 12)


def test_network_factory_rejects_bad_settings():
    with pytest.raises(ValueError, match="activation"):
        _make_net(_small_net_config("sigmoid"))
    with pytest.raises(ValueError, match="action_bias"):
        _make_net(_small_net_config(), bias=np.zeros(5))
    cfg = _small_net_config()
    cfg["ppo"]["action_std"] = 0.0
    with pytest.raises(ValueError, match="action_std"):
        _make_net(cfg)
    cfg = _small_net_config()
    cfg["ppo"]["policy_hidden"] = []
    with pytest.raises(ValueError, match="policy_hidden"):
        _make_net(cfg)


# ---------------------------------------------------------------------------------------------- export

LAYOUT = {"name": "OrientationState", "components": [{"name": "phase", "size": 1}, {"name": "orientation", "size": 2}],
          "size": 3}
ACTION = {"type": "joint", "size": 12, "joint_order": [f"J{i}" for i in range(12)],
          "low": [-1.5 - 0.1 * i for i in range(12)], "high": [1.0 + 0.1 * i for i in range(12)]}


def _random_params(cfg, seed=0):
    """Network params with non-trivial weights everywhere (the init head gain is tiny)."""
    net = _make_net(cfg)
    pp = net.policy_network.init(jax.random.PRNGKey(seed))
    vp = net.value_network.init(jax.random.PRNGKey(seed + 1))
    leaves, tdef = jax.tree_util.tree_flatten(pp)
    keys = jax.random.split(jax.random.PRNGKey(seed + 2), len(leaves))
    leaves = [jax.random.normal(k, l.shape) * 0.5 for k, l in zip(keys, leaves)]
    return (_normalizer(), jax.tree_util.tree_unflatten(tdef, leaves), vp)


@pytest.mark.parametrize("activation", ["relu", "tanh", "swish", "elu"])
def test_export_round_trip_and_numpy_parity(tmp_path, activation):
    cfg = _small_net_config(activation, obs_clip=2.0)
    params = _random_params(cfg)
    path = export.export_policy(params, Config.from_dict(cfg), LAYOUT, ACTION, tmp_path / "policy.safetensors",
                                reference_digest="abc",
                                config_digest="d" * 64)
    assert sorted(os.listdir(tmp_path)) == ["policy.safetensors"]  # no temp file left behind
    with safe_open(path, framework="numpy") as f:
        names = sorted(f.keys())
        meta = json.loads(f.metadata()["deepkick"])
        assert all(f.get_tensor(k).dtype == np.float32 for k in names)
    assert names == sorted(["obs_mean", "obs_std"] + [f"policy.layer{i}.{w}" for i in range(3) for w in ("kernel", "bias")])
    assert meta["format"] == "deepkick.policy" and meta["version"] == 1
    assert meta["layers"] == [3, 16, 16, 12] and meta["activation"] == activation and meta["obs_clip"] == 2.0
    assert meta["observation"] == LAYOUT and meta["action"]["low"] == ACTION["low"]
    assert meta["rates"] == {"physics_hz": 240, "control_hz": 30} and meta["reference_digest"] == "abc"
    assert meta["config_digest"] == "d" * 64  # recorded as handed over (the orchestrator computes it)

    pol = export.load_policy(path)
    np.testing.assert_array_equal(pol.obs_mean, np.asarray(params[0].mean, np.float32))
    np.testing.assert_array_equal(pol.obs_std, np.asarray(params[0].std, np.float32))
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(1000, 3)) * np.array([4.0, 0.5, 2.0]) + 1.0  # some inputs exceed the clip
    jax_mean = np.asarray(export.deterministic_action(params, obs, Config.from_dict(cfg)))
    np_mean = export.act(pol, obs, clip=False)
    assert np.max(np.abs(np_mean)) > 1.0  # the weights are large enough that clipping matters
    np.testing.assert_allclose(np_mean, jax_mean, atol=1e-5, rtol=0)
    np.testing.assert_allclose(export.act(pol, obs), np.clip(jax_mean, -1, 1), atol=1e-5, rtol=0)
    # Without the clip the answer differs: the clip is really applied on both sides.
    cfg_noclip = _small_net_config(activation, obs_clip=0.0)
    noclip_mean = np.asarray(export.deterministic_action(params, obs, Config.from_dict(cfg_noclip)))
    assert np.max(np.abs(noclip_mean - jax_mean)) > 1e-3


def test_export_rejects_bad_input_and_leaves_no_file(tmp_path):
    cfg = _small_net_config()
    params = _random_params(cfg)
    target = tmp_path / "policy.safetensors"
    with pytest.raises(ValueError, match="obs_layout"):
        export.export_policy(params, Config.from_dict(cfg), {**LAYOUT, "size": 4}, ACTION, target)
    with pytest.raises(ValueError, match="action_meta"):
        export.export_policy(params, Config.from_dict(cfg), LAYOUT, {**ACTION, "low": ACTION["low"][:5]}, target)
    bad = (params[0], jax.tree_util.tree_map(lambda a: a.at[0].set(jnp.nan) if a.ndim == 1 else a, params[1]), params[2])
    with pytest.raises(ValueError, match="non-finite"):
        export.export_policy(bad, Config.from_dict(cfg), LAYOUT, ACTION, target)
    assert os.listdir(tmp_path) == []
    # A wrong version is refused by the reader.
    export.export_policy(params, Config.from_dict(cfg), LAYOUT, ACTION, target)
    with safe_open(target, framework="numpy") as f:
        tensors = {k: f.get_tensor(k) for k in f.keys()}
        meta = json.loads(f.metadata()["deepkick"])
    from safetensors.numpy import save_file

    save_file(tensors, tmp_path / "v2.safetensors", metadata={"deepkick": json.dumps({**meta, "version": 2})})
    with pytest.raises(ValueError, match="version"):
        export.load_policy(tmp_path / "v2.safetensors")
    with pytest.raises(FileNotFoundError):
        export.load_policy(tmp_path / "missing.safetensors")


def test_the_reference_digest_is_what_docs_contracts_md_says():
    """A reader with the contract alone recomputes a shipped policy's reference_digest from its run's
    reference.safetensors (numpy, hashlib and json only; no project code)."""
    import hashlib


    run = os.path.join(os.path.dirname(__file__), "..", "..", "policies", "residual-kick-converged-cpu")
    path = os.path.join(run, "reference", "reference.safetensors")
    arrays = load_file(path)
    with safe_open(path, framework="numpy") as f:
        meta = json.loads(f.metadata()["deepkick"])
    h = hashlib.sha256()
    for name in ("time", "progress", "phase", "joint_pos", "joint_vel", "trunk_pos", "trunk_quat", "left_sole_pos",
                 "right_sole_pos", "left_sole_quat", "right_sole_quat", "ball_start"):
        a = np.ascontiguousarray(arrays[name].astype(np.int32 if name == "phase" else np.float32))
        h.update(f"{name}:{a.dtype}:{a.shape}".encode())
        h.update(a.astype(a.dtype.newbyteorder("<")).tobytes())
    h.update(json.dumps(meta, sort_keys=True).encode())
    recorded = export.load_policy(os.path.join(run, "policy.safetensors")).metadata["reference_digest"]
    assert h.hexdigest() == recorded


# ------------------------------------------------------------------------------------------- training


def test_plan_and_settings_follow_brax_batch_semantics():
    from jax_env.training import plan as T

    cfg = tiny_config()
    assert T.steps_per_training_step(Config.from_dict(cfg).ppo) == 4 * 8 * 2
    assert T.plan(Config.from_dict(cfg)) == {"epochs": 2, "epoch_steps": TINY_EPOCH, "total": 256, "per_training_step": 64,
                                             "chunk_steps": TINY_CHUNK}
    cfg["ppo"]["num_timesteps"] = 300  # rounded up to whole training steps per epoch, as brax does
    assert T.plan(Config.from_dict(cfg))["total"] == 2 * 192
    # A stop waits for at most 1/16 of an evaluation epoch where its training steps divide so (kick_cpu:
    # 32 training steps of 2048 env steps per epoch), else for the largest divisor below 16.
    cfg["ppo"]["num_timesteps"] = 2 * 32 * 64
    assert T.plan(Config.from_dict(cfg))["chunk_steps"] == 2 * 64
    cfg["ppo"]["num_timesteps"] = 2 * 13 * 64  # 13 training steps per epoch: each its own brax epoch
    assert T.plan(Config.from_dict(cfg))["chunk_steps"] == 64
    cfg["ppo"]["num_timesteps"] = 2 * 17 * 64  # 17, a prime above 16: the epoch stays whole
    assert T.plan(Config.from_dict(cfg))["chunk_steps"] == 17 * 64
    cfg["ppo"]["num_timesteps"] = 2 * 36 * 64
    assert T.plan(Config.from_dict(cfg))["chunk_steps"] == 3 * 64
    bad = tiny_config()
    bad["ppo"]["num_minibatches"] = 1
    bad["ppo"]["batch_size"] = 2
    with pytest.raises(ValueError, match="multiple of ppo.num_envs"):
        T.ppo_settings(Config.from_dict(bad))
    assert T.ppo_settings(Config.from_dict(tiny_config()))["max_grad_norm"] == 0.5
    assert T.ppo_settings(Config.from_dict(tiny_config()))["learning_rate_schedule"] == "ADAPTIVE_KL"
    constant = Config.from_dict(tiny_config()).replace(ppo={"learning_rate_schedule": "constant"})
    assert T.ppo_settings(constant)["learning_rate_schedule"] == "NONE"
    # Device split: more devices than the host has, or envs/segments that do not divide, are refused.
    n = jax.local_device_count()
    assert T.resolve_devices(None) == n and T.resolve_devices(n) == n
    for bad_count in (0, n + 1):
        with pytest.raises(ValueError, match="local"):
            T.ppo_settings(Config.from_dict(tiny_config()), devices=bad_count)


def test_divergence_detection_helpers():
    assert metrics_log.bad_metrics({"eval/episode_reward": 3.0, "eval/episode_nan": 0.0}) == []
    assert metrics_log.bad_metrics({"eval/episode_reward": float("nan")}) == ["eval/episode_reward"]
    assert metrics_log.bad_metrics({"episode/nan": 1.0}) == ["episode/nan"]
    assert metrics_log.params_finite(({"a": np.ones(3)}, np.zeros(2)))
    assert not metrics_log.params_finite(({"a": np.array([1.0, np.inf])},))


@pytest.fixture(scope="module")
def kick():
    """The real KickEnv on the synthetic (stand still) reference, with the tiny config."""
    from jax_env.env import scene
    from jax_env.env.kick import KickEnv
    from jax_env.env.reference import synthetic_reference

    cfg = tiny_config()
    ref = synthetic_reference(scene.build_model(Config.from_dict(cfg).sim))
    return ref, cfg, KickEnv(ref, cfg)


@pytest.fixture(scope="module")
def stopped_then_resumed(kick, tmp_path_factory):
    """Run 1 stops after the first epoch (stop() turns True); run 2 resumes it to the end."""
    from jax_env.training import train as T

    ref, cfg, env = kick  # one env for every in-process training: one reset table, the same programs
    run_dir = str(tmp_path_factory.mktemp("run"))
    events1, flag = [], {"stop": False}

    def progress1(info):
        events1.append(info)
        if info["phase"] == "train" and info["step"] >= TINY_EPOCH and "eval" in info:
            flag["stop"] = True  # as if the user pressed Ctrl-C after the first epoch's evaluation

    s1 = T.train(ref, cfg, run_dir, progress=progress1, stop=lambda: flag["stop"], env=env)
    ckpt_files_after_stop = {
        n: open(os.path.join(run_dir, "checkpoints", str(TINY_EPOCH), n), "rb").read()
        for n in ("params.safetensors",)
    }
    events2 = []
    s2 = T.train(ref, cfg, run_dir, progress=events2.append, stop=lambda: False, resume=True, env=env)
    return dict(run_dir=run_dir, s1=s1, s2=s2, events1=events1, events2=events2, ckpt_after_stop=ckpt_files_after_stop)


def test_stop_saves_checkpoint_and_returns_cleanly(stopped_then_resumed):
    r = stopped_then_resumed
    s1 = r["s1"]
    assert s1["interrupted"] is True
    assert s1["step"] == TINY_EPOCH and s1["policy"] is None
    assert s1["checkpoint"].endswith(os.path.join("checkpoints", str(TINY_EPOCH)))
    phases = [e["phase"] for e in r["events1"]]
    assert phases[0] == "setup" and "compile" in phases and phases[-1] == "interrupted"
    # It stopped after the first epoch: no progress beyond it.
    assert max(e["step"] for e in r["events1"]) == TINY_EPOCH
    evals = [e for e in r["events1"] if "eval" in e]
    assert [e["step"] for e in evals] == [0, TINY_EPOCH]
    for e in evals:
        assert np.isfinite(e["episode_reward"]) and e["total"] == 256
        assert set(e["reward_components"]) >= {"reward_joint_pos", "reward_joint_vel", "reward_end_effector",
                                               "reward_root", "reward_imitation", "reward_task"}
        assert e["elapsed"] >= 0


def test_a_stop_inside_an_evaluation_epoch_checkpoints_at_the_next_brax_epoch(kick, tmp_path):
    """A stop (a study's deadline SIGINT) waits for the current brax epoch only, not for the evaluation
    epoch's end: the run checkpoints at step 64 of its 128-step epoch, without evaluating there."""
    from jax_env.training import train as T

    ref, cfg, env = kick
    events, flag = [], {"stop": False}

    def progress(info):
        events.append(info)
        if info["phase"] == "eval":
            flag["stop"] = True  # right after the initial evaluation, before any training

    s = T.train(ref, cfg, str(tmp_path), progress=progress, stop=lambda: flag["stop"], env=env)
    assert s["interrupted"] is True and s["step"] == TINY_CHUNK
    assert s["checkpoint"].endswith(os.path.join("checkpoints", str(TINY_CHUNK)))
    assert checkpoints.list_checkpoints(str(tmp_path / "checkpoints")) == [TINY_CHUNK]
    assert max(e["step"] for e in events) == TINY_CHUNK
    assert [e["step"] for e in events if "eval" in e] == [0]


def test_resume_continues_from_checkpoint_to_the_same_total(stopped_then_resumed, kick):
    r = stopped_then_resumed
    s2, run_dir = r["s2"], r["run_dir"]
    assert s2["interrupted"] is False and s2["step"] == 256 and s2["total_steps"] == 256
    assert s2["resumed_from"].endswith(os.path.join("checkpoints", str(TINY_EPOCH)))
    assert s2["resumed_optimizer_state"] is False
    # The resumed run starts reporting at the checkpoint's step, not at 0.
    steps2 = [e["step"] for e in r["events2"] if e["phase"] not in ("setup",)]
    assert min(steps2) == TINY_EPOCH and max(steps2) == 256
    assert checkpoints.list_checkpoints(os.path.join(run_dir, "checkpoints")) == [TINY_EPOCH, 256]
    # The checkpoint it resumed from is untouched.
    with open(os.path.join(run_dir, "checkpoints", str(TINY_EPOCH), "params.safetensors"), "rb") as f:
        assert f.read() == r["ckpt_after_stop"]["params.safetensors"]
    # metrics.csv: evaluation rows at 0, 128, 256 in order (the resumed run does not repeat 128).
    with open(os.path.join(run_dir, "metrics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    eval_steps = [int(row["step"]) for row in rows if row["kind"] == "eval"]
    assert eval_steps == [0, TINY_EPOCH, 256]
    elapsed = {int(row["step"]): float(row["elapsed_s"]) for row in rows if row["kind"] == "eval"}
    assert elapsed[256] > elapsed[TINY_EPOCH], f"elapsed time must continue across the resume: {elapsed}"
    assert all(np.isfinite(float(row["eval/episode_reward"])) for row in rows if row["kind"] == "eval")
    assert all(float(row["training/sps"]) > 0 for row in rows if row["kind"] == "eval" and int(row["step"]) > 0)
    assert any(n.startswith("events.out.tfevents") for n in os.listdir(os.path.join(run_dir, "tb")))
    assert not [n for n in os.listdir(os.path.join(run_dir, "checkpoints")) if n.startswith(".")]
    assert s2["wall_time_s"] > 0 and s2["final_reward"] is not None


def test_trained_policy_file_matches_jax(stopped_then_resumed, kick):
    ref, cfg, env = kick
    run_dir = stopped_then_resumed["run_dir"]
    template = checkpoints.params_template(env.observation_size, env.action_size, env.config.ppo, env.walkready_bias())
    params, state = checkpoints.load_checkpoint(os.path.join(run_dir, "checkpoints", "256"), template)
    assert state["step"] == 256 and state["total"] == 256
    # Restored in the template's shapes, 0-d counts included: a (1,) count made every resume compile
    # its training epoch and evaluator again.
    shape = lambda tree: jax.tree_util.tree_map(np.shape, tree)  # noqa: E731
    assert shape(params) == shape(template)
    stored = load_file(os.path.join(run_dir, "checkpoints", "256", "params.safetensors"))
    for p, t in jax.tree_util.tree_flatten_with_path(template)[0]:
        assert stored[jax.tree_util.keystr(p)].shape == np.shape(t), jax.tree_util.keystr(p)
    pol = export.load_policy(os.path.join(run_dir, "policy.safetensors"))
    assert pol.metadata["observation"] == env.observation_spec
    assert pol.metadata["action"]["joint_order"] == list(ref.joint_order)
    assert pol.metadata["layers"] == [env.observation_size, 32, 32, 12]
    # The exported file is the final checkpoint's policy.
    np.testing.assert_array_equal(pol.layers[0][0], np.asarray(params[1]["params"]["hidden_0"]["kernel"]))
    # Training changed the policy (output bias no longer exactly the walkready bias).
    assert np.max(np.abs(pol.layers[-1][1] - env.walkready_bias())) > 0
    obs = np.random.default_rng(0).uniform(-1.5, 1.5, size=(1000, env.observation_size))
    np.testing.assert_allclose(export.act(pol, obs, clip=False),
                               np.asarray(export.deterministic_action(params, obs, Config.from_dict(cfg))), atol=1e-5, rtol=0)


def test_run_directory_entries_have_the_umask_mode(stopped_then_resumed):
    """Atomic writes go through private temp files (mkstemp / mkdtemp); what lands in the run directory
    (policy, metrics, checkpoints) has the mode a plain open() / mkdir() gives."""
    mask = os.umask(0)
    os.umask(mask)
    run_dir = stopped_then_resumed["run_dir"]
    seen = set()
    for folder, dirs, names in os.walk(run_dir):
        for d in dirs:
            path = os.path.join(folder, d)
            assert os.stat(path).st_mode & 0o777 == 0o777 & ~mask, f"{path}: {oct(os.stat(path).st_mode)}"
        for n in names:
            path = os.path.join(folder, n)
            assert os.stat(path).st_mode & 0o777 == 0o666 & ~mask, f"{path}: {oct(os.stat(path).st_mode)}"
            seen.add(n)
    assert {"policy.safetensors", "metrics.csv", "params.safetensors", "state.json"} <= seen, seen


def test_divergence_stops_naming_the_step_and_keeps_last_good_checkpoint(stopped_then_resumed, kick, tmp_path,
                                                                        monkeypatch):
    import shutil

    from jax_env.training import train as T

    ref, cfg, _ = kick
    # Start from a copy of the stopped run's checkpoint (one cheap epoch) and make the next epoch diverge.
    src = os.path.join(stopped_then_resumed["run_dir"], "checkpoints", str(TINY_EPOCH))
    shutil.copytree(src, tmp_path / "checkpoints" / str(TINY_EPOCH))
    calls = {"n": 0, "params": None}
    real = T.params_finite

    def fail_on_third_call(params):
        # call 1: the restored params at step 128, call 2: after the epoch's first brax epoch (192),
        # call 3: after the epoch, step 256
        calls["n"] += 1
        if calls["n"] == 3:
            calls["params"] = jax.tree_util.tree_map(np.asarray, params)
        return real(params) and calls["n"] < 3

    monkeypatch.setattr(T, "params_finite", fail_on_third_call)  # the name train() calls
    with pytest.raises(T.TrainingDiverged, match="step 256") as e:
        T.train(ref, cfg, str(tmp_path), stop=lambda: False, resume=True, env=kick[2])
    assert e.value.step == 256
    assert e.value.checkpoint.endswith(os.path.join("checkpoints", str(TINY_EPOCH)))
    assert str(TINY_EPOCH) in str(e.value)
    assert checkpoints.list_checkpoints(str(tmp_path / "checkpoints")) == [TINY_EPOCH]
    assert not (tmp_path / "policy.safetensors").exists()
    # Determinism: this epoch started from the same checkpoint with the same seed as the fixture's resumed
    # run, so it produced exactly that run's step-256 parameters.
    _, _, env = kick
    template = checkpoints.params_template(env.observation_size, env.action_size, env.config.ppo, env.walkready_bias())
    ref256, _ = checkpoints.load_checkpoint(os.path.join(stopped_then_resumed["run_dir"], "checkpoints", "256"), template)
    for a, b in zip(jax.tree_util.tree_leaves(ref256[1]), jax.tree_util.tree_leaves(calls["params"][1])):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_resume_refuses_checkpoints_that_do_not_fit(stopped_then_resumed, kick, tmp_path):
    import shutil

    ref, cfg, env = kick
    shutil.copytree(os.path.join(stopped_then_resumed["run_dir"], "checkpoints", str(TINY_EPOCH)),
                    tmp_path / "checkpoints" / str(TINY_EPOCH))
    other = copy.deepcopy(cfg)
    other["ppo"]["policy_hidden"] = [16, 16]
    template = checkpoints.params_template(env.observation_size, env.action_size, Config.from_dict(other).ppo, env.walkready_bias())
    with pytest.raises(ValueError, match="no checkpoint fits"):
        checkpoints.newest_valid_checkpoint(str(tmp_path / "checkpoints"), template)
    # A newer but broken checkpoint is skipped in favour of the older valid one.
    (tmp_path / "checkpoints" / "999").mkdir()
    (tmp_path / "checkpoints" / "999" / "state.json").write_text("{}")
    template = checkpoints.params_template(env.observation_size, env.action_size, env.config.ppo, env.walkready_bias())
    path, params, state = checkpoints.newest_valid_checkpoint(str(tmp_path / "checkpoints"), template)
    assert path.endswith(str(TINY_EPOCH)) and state["step"] == TINY_EPOCH


def test_evaluate_policy_and_demonstration(stopped_then_resumed, kick):
    from jax_env.evaluation.evaluate import evaluate, evaluate_with_demonstration

    ref, cfg, env = kick
    path = os.path.join(stopped_then_resumed["run_dir"], "policy.safetensors")
    # Side by side in one rollout, as training's final evaluation (one program; test_evaluate.py checks it
    # equals the two separate evaluations).
    res, demo = evaluate_with_demonstration(env, path, episodes=2, seed=0)
    assert res["demonstration"] is False and demo["demonstration"] is True
    for r in (res, demo):
        assert r["episodes"] == 2 and len(r["per_episode"]["ball_distance"]) == 2
        # The summary is what the episodes measured.
        per = r["per_episode"]
        assert r["fall_rate"] == pytest.approx(np.mean([f is not None for f in per["fall_time"]]))
        bd, dist = r["ball_distance"], np.asarray(per["ball_distance"])
        assert (bd["mean"], bd["min"], bd["max"]) == pytest.approx((dist.mean(), dist.min(), dist.max()), abs=1e-6)
        assert 1 <= r["episode_length"]["max"] <= env.episode_length
        assert np.isfinite(r["episode_reward"]["mean"]) and r["nan_episodes"] == 0
    # The synthetic reference stands still: replaying it neither falls nor moves the ball, and it earns
    # close to the full imitation reward (0.7 per step) over the whole horizon.
    assert demo["fall_rate"] == 0.0 and demo["ball_distance"]["max"] < 0.01
    assert demo["episode_length"]["min"] == env.episode_length
    assert demo["episode_reward"]["mean"] > 0.5 * 0.7 * env.episode_length
    # Deterministic: no RSI, deterministic policy, so both episodes are identical.
    assert res["per_episode"]["episode_reward"][0] == pytest.approx(res["per_episode"]["episode_reward"][1], rel=1e-5)
    with pytest.raises(ValueError, match="episodes"):
        evaluate(env, path, episodes=0)


_TRAIN_SCRIPT = """
import json, sys
from jax_env.env import scene
from jax_env.training import train
from jax_env.support.config import Config
from jax_env.env.reference import synthetic_reference
cfg = json.loads(sys.argv[1])
ref = synthetic_reference(scene.build_model(Config.from_dict(cfg).sim))
s = train.train(ref, cfg, sys.argv[2], stop=lambda: False, resume=sys.argv[3] == "1")
print("SUMMARY " + json.dumps(s, default=str))
"""


def _train_in_subprocess(cfg: dict, run_dir, resume: bool = False) -> tuple[dict, str]:
    """train() on the tiny setup in a fresh interpreter: (summary, stderr).

    jaxlib 0.9.2 on CPU was seen to segfault inside its persistent-cache (de)serialisation after several
    trainings in one process; the CLI trains once per process, and so do these tests."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", _TRAIN_SCRIPT, json.dumps(cfg), str(run_dir), "1" if resume else "0"],
                       cwd=_ROOT, capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stderr[-4000:]
    line = [x for x in p.stdout.splitlines() if x.startswith("SUMMARY ")][-1]
    return json.loads(line[len("SUMMARY "):]), p.stderr


# A damaged newest checkpoint on resume: orchestrator/tests/train_e2e.rs (the CLI, with its warning).


def _metric_rows(run_dir) -> list[dict]:
    """metrics.csv without the columns that measure time (they differ between any two runs)."""
    timing = ("elapsed_s",)
    with open(os.path.join(run_dir, "metrics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items()
             if k not in timing and not k.endswith(("sps", "walltime", "eval_time"))} for r in rows]


def test_same_seed_same_device_gives_identical_metrics(best_run, tmp_path):
    """The best-export run again, in a fresh interpreter (as the CLI trains): the same metrics and policy."""
    cfg, run_dir = best_run["cfg"], best_run["run_dir"]
    _train_in_subprocess(cfg, tmp_path / "again")
    a, b = _metric_rows(run_dir), _metric_rows(tmp_path / "again")
    assert len(a) >= 3 and a == b
    assert any(float(r.get("eval/episode_reward") or "nan") > 0 for r in a)
    pa = export.load_policy(os.path.join(run_dir, "policy.safetensors"))
    pb = export.load_policy(str(tmp_path / "again" / "policy.safetensors"))
    np.testing.assert_array_equal(pa.obs_mean, pb.obs_mean)
    for la, lb in zip(pa.layers, pb.layers):
        np.testing.assert_array_equal(la[0], lb[0])
    # The equality is not between constants: every evaluation's reward and every epoch's policy loss
    # differ from the others, as the policy trains. (A third training with another seed would show the
    # same at the price of another process's tracing: minutes on 2 cores.)
    rewards = [r["eval/episode_reward"] for r in a]
    assert len(set(rewards)) == len(rewards), rewards
    losses = [r["training/policy_loss"] for r in a if r.get("training/policy_loss")]
    assert len(losses) >= 2 and len(set(losses)) == len(losses), losses


def test_periodic_evaluations_report_what_brax_reports_from_the_final_evaluations_program(kick, caplog):
    # RolloutEvaluator stands in for brax's Evaluator in training: the same metric names, in the same
    # order, and the same values as brax's own Evaluator gives for the same parameters; one compile
    # whatever the parameters' placement (brax hands its first evaluation uncommitted arrays, later ones
    # committed arrays); and the final evaluation afterwards (the same episodes) compiles nothing.
    from brax.training import acting
    from brax.training.agents.ppo import networks as ppo_networks

    from jax_env.evaluation.evaluate import _side_by_side, evaluate_with_demonstration

    _, _, env = kick  # the module's env and reset table, as the trainings here use: the same programs
    if not env.has_reset_table:
        env.precompute_resets()
    bias = np.asarray(env.walkready_bias(), np.float32)
    net = networks.network_factory(env.config.ppo, env.config.env.obs_clip, bias)(
        int(env.observation_size), int(env.action_size), preprocess_observations_fn=running_statistics.normalize)
    params = checkpoints.params_template(int(env.observation_size), int(env.action_size), env.config.ppo, bias)
    # Larger weights than the initial ones, so that the actions (and the episodes) depend on them.
    params = (params[0], jax.tree_util.tree_map(lambda x: 20.0 * x, params[1]), params[2])
    eval_env = wrappers.wrap_for_training(wrappers.EvalStartWrapper(env), episode_length=int(env.episode_length))
    make_policy = ppo_networks.make_inference_fn(net)
    args = dict(num_eval_envs=2, episode_length=int(env.episode_length), action_repeat=1, key=jax.random.PRNGKey(0))
    brax_metrics = acting.Evaluator(eval_env, lambda p: make_policy(p, deterministic=True), **args).run_evaluation(
        params, {"training/x": 1.0})

    evaluator = brax_patches.RolloutEvaluator(eval_env, None, **args)
    uncommitted = jax.tree_util.tree_map(jnp.asarray, params)
    committed = jax.device_put(params, jax.local_devices()[0])
    assert not jax.tree_util.tree_leaves(uncommitted)[0].committed
    first = evaluator.run_evaluation(uncommitted, {"training/x": 1.0})
    second = evaluator.run_evaluation(committed, {"training/x": 1.0})
    assert list(first) == list(brax_metrics)
    timing = ("eval/walltime", "eval/epoch_eval_time", "eval/sps")
    for k, v in brax_metrics.items():
        if k not in timing:
            assert float(first[k]) == pytest.approx(float(v), rel=1e-4, abs=1e-5), k
            assert float(second[k]) == float(first[k]), k
    assert first["eval/avg_episode_length"] > 0 and first["eval/episode_reward"] != 0.0
    assert second["eval/walltime"] == pytest.approx(first["eval/epoch_eval_time"] + second["eval/epoch_eval_time"])
    fn, _ = _side_by_side(env, export.loaded_from_params(jax.tree_util.tree_map(np.asarray, params), env.config), 2)
    assert fn._cache_size() == 1

    # In training the first evaluation runs in a background thread: brax gets an empty PendingMetrics,
    # the trainer its result; the next evaluation waits for it. On an env of its own (its own compiled
    # rollouts) the program is compiled exactly once, in the thread (jax's compile log is a per-thread
    # setting: set for the process here).
    from jax_env.env.kick import KickEnv

    fresh = KickEnv(env.reference, env.config)
    fresh.precompute_resets()
    fresh_env = wrappers.wrap_for_training(wrappers.EvalStartWrapper(fresh), episode_length=int(fresh.episode_length))
    caplog.set_level("WARNING", logger="jax._src.interpreters.pxla")
    caplog.set_level("WARNING", logger="jax._src.dispatch")  # "Finished XLA compilation": per executable
    brax_patches.RolloutEvaluator.background_first = True
    jax.config.update("jax_log_compiles", True)
    try:
        background = brax_patches.RolloutEvaluator(fresh_env, None, **args)
        pending = background.run_evaluation(uncommitted, {})
        assert isinstance(pending, brax_patches.PendingMetrics) and dict(pending) == {}
        later = background.run_evaluation(committed, {})
    finally:
        jax.config.update("jax_log_compiles", False)
        brax_patches.RolloutEvaluator.background_first = False
    assert caplog.text.count("Compiling jit(run)") == 1, caplog.text[-2000:]
    assert caplog.text.count("Finished XLA compilation of jit(run)") == 1, caplog.text[-2000:]
    caplog.clear()
    assert pending.result()["eval/episode_reward"] == first["eval/episode_reward"]
    assert later["eval/episode_reward"] == first["eval/episode_reward"]

    # The final evaluation of these parameters as a policy file runs the same program: no compile, and
    # its policy half is what the periodic evaluation measured.
    caplog.set_level("WARNING", logger="jax._src.interpreters.pxla")
    with jax.log_compiles():
        learned, demo = evaluate_with_demonstration(
            env, export.loaded_from_params(jax.tree_util.tree_map(np.asarray, params), env.config), episodes=2)
    assert "Compiling jit(run)" not in caplog.text and fn._cache_size() == 1
    assert learned["episode_reward"]["mean"] == pytest.approx(float(first["eval/episode_reward"]), rel=1e-6)
    assert learned["episode_length"]["mean"] == float(first["eval/avg_episode_length"])
    assert demo["demonstration"] and demo["episode_reward"]["mean"] != learned["episode_reward"]["mean"]


def test_training_state_is_replicated_onto_the_pmap_mesh_so_the_epoch_compiles_once(caplog):
    # brax replicates its initial training state with jax.device_put_replicated; inside train() that is
    # the shim, on a mesh named like brax's pmap axis, so the epoch's second call (on the first one's
    # outputs) reuses the first compilation (with jax's own mesh name it compiled again).
    from brax.training.agents.ppo import train as ppo_train

    before = getattr(jax, "device_put_replicated", None)
    epoch = jax.pmap(lambda t: jax.tree_util.tree_map(lambda x: x * 2, t), axis_name=ppo_train._PMAP_AXIS_NAME)
    state = {"w": np.ones((3, 2), np.float32), "n": np.int32(1)}
    caplog.set_level("WARNING", logger="jax._src.interpreters.pxla")
    with brax_patches.BraxPatches(), jax.log_compiles():
        assert ppo_train.acting.Evaluator is brax_patches.RolloutEvaluator
        out = epoch(jax.device_put_replicated(state, jax.local_devices()[:1]))
        first = caplog.text.count("Compiling jit(")
        caplog.clear()
        out = epoch(out)
    assert first >= 1 and "Compiling jit(" not in caplog.text
    np.testing.assert_array_equal(np.asarray(out["w"])[0], 4 * state["w"])
    # Undone on exit.
    assert getattr(jax, "device_put_replicated", None) is before
    assert ppo_train.acting.Evaluator is not brax_patches.RolloutEvaluator


def test_finished_envs_restart_from_a_fresh_rsi_draw_and_push_with_or_without_the_cond(kick):
    from jax_env.env.kick import KickEnv

    ref, cfg, _ = kick
    # With training pushes, so that the auto-reset is seen to redraw the push of a finished env too.
    env = KickEnv(ref, dict(cfg, env=dict(cfg["env"], push_force=30.0, push_mode="thesis")))
    env.precompute_resets()
    n, a = 4, jnp.zeros((4, env.action_size))
    runs = []
    for skip in (True, False):
        w = wrappers.wrap_for_training(env, episode_length=int(env.episode_length), skip_when_none_done=skip)
        s = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(0), n))
        # Env 0 is one policy step from the horizon; the others are not.
        info = dict(s.info, time=s.info["time"].at[0].set(env.horizon_s - env.dt))
        s = s.replace(info=info)
        step = jax.jit(w.step)
        s1 = step(s, a)
        s2 = step(s1, a)
        runs.append((s, s1, s2))
    (s, s1, s2), (_, u1, u2) = runs
    done = np.asarray(s1.done)
    assert done[0] == 1.0 and not done[1:].any()
    # brax reads the finished episode on the step that ends it: its reward and step count stay ...
    assert float(s1.info["steps"][0]) == float(s.info["steps"][0]) + 1
    # ... while the env itself already holds a fresh start: a reference sample, not the horizon.
    t0 = float(s1.info["time"][0])
    assert t0 < env.horizon_s - env.dt and np.isclose(t0 * ref.rate_hz, round(t0 * ref.rate_hz), atol=1e-3)
    np.testing.assert_allclose(float(s1.info["start_time"][0]), t0, atol=1e-6)
    # The next step counts the new episode from 1; the other envs simply went on.
    assert float(s2.info["steps"][0]) == 1.0 and not np.asarray(s2.done).any()
    np.testing.assert_allclose(np.asarray(s1.info["time"][1:]), np.asarray(s.info["time"][1:]) + env.dt, atol=1e-5)
    # The finished env got a new push (drawn in its fresh reset, starting inside its new episode); the
    # others keep theirs.
    for k in ("push_time", "push_force"):
        assert not np.allclose(np.asarray(s1.info[k][0]), np.asarray(s.info[k][0])), k
        np.testing.assert_array_equal(np.asarray(s1.info[k][1:]), np.asarray(s.info[k][1:]), err_msg=k)
    assert float(s1.info["push_time"][0]) >= t0 - 1e-6
    assert 0.0 < float(np.linalg.norm(np.asarray(s1.info["push_force"][0]))) <= 30.0 + 1e-4
    # Skipping the reset with a cond or selecting on every step: the same states.
    for x, y in ((s1, u1), (s2, u2)):
        for (path, p), q in zip(jax.tree_util.tree_flatten_with_path(x)[0], jax.tree_util.tree_leaves(y)):
            np.testing.assert_array_equal(np.asarray(p), np.asarray(q), err_msg=jax.tree_util.keystr(path))


def test_clock_ended_episodes_are_truncations_only_with_bootstrap_timeouts(kick):
    ref, cfg, env = kick
    n, a = 3, jnp.zeros((3, env.action_size))
    out = {}
    for boot in (False, True):
        w = wrappers.wrap_for_training(env, episode_length=int(env.episode_length), bootstrap_timeouts=boot)
        s = jax.jit(w.reset)(jax.random.split(jax.random.PRNGKey(0), n))
        # Env 0 is one policy step from the horizon, env 1 upside down (it falls on its next step).
        info = dict(s.info, time=s.info["time"].at[0].set(env.horizon_s - env.dt))
        ps = s.pipeline_state
        ps = ps.replace(qpos=ps.qpos.at[1, 3:7].set(jnp.asarray([0.0, 1.0, 0.0, 0.0])))
        out[boot] = jax.jit(w.step)(s.replace(info=info, pipeline_state=ps), a)
    for boot, s1 in out.items():
        np.testing.assert_array_equal(np.asarray(s1.done), [1.0, 1.0, 0.0])
        # The env tells a clock-ended episode from a fall ...
        np.testing.assert_array_equal(np.asarray(s1.metrics["fallen"]), [0.0, 1.0, 0.0])
        # ... and the trainer sees a truncation (the step left out of the advantages) only when asked.
        np.testing.assert_array_equal(np.asarray(s1.info["truncation"]), [float(boot), 0.0, 0.0])


@pytest.fixture(scope="module")
def best_run(kick, tmp_path_factory):
    """A TINY run with train.export = best (the export changes no program: they all come from the compile
    cache)."""
    from jax_env.training import train as T

    ref, _, env = kick  # the module's env (its reset table): train.export changes no env program
    cfg = tiny_config()
    cfg["train"] = dict(cfg["train"], export="best")
    run_dir = str(tmp_path_factory.mktemp("best"))
    return dict(cfg=cfg, env=env, run_dir=run_dir, summary=T.train(ref, cfg, run_dir, env=env))


def test_training_exports_the_best_evaluated_kick(best_run):
    """A run with train.export = best: metrics.csv carries the kick curves, checkpoints/best holds the
    evaluation with the best kick score, and policy.safetensors is that policy. The residual action's
    policy file and its training through the CLI: test_actions.py, ik_parity.rs and study_cli.rs."""
    cfg, env, run_dir, s = best_run["cfg"], best_run["env"], best_run["run_dir"], best_run["summary"]
    with open(os.path.join(run_dir, "metrics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    evals = [r for r in rows if r["kind"] == "eval"]
    assert len(evals) == 3
    # The KL-adaptive learning rate: brax logs the rate each update used, and with the TINY steps' small
    # KL it must have been raised from the configured start (constant: logged as is).
    lrs = [float(r["training/learning_rate"]) for r in rows if r.get("training/learning_rate")]
    start = float(cfg["ppo"]["learning_rate"])
    assert lrs and all(1e-5 <= lr <= 1e-2 for lr in lrs), lrs
    assert any(abs(lr - start) > 1e-3 * start for lr in lrs), (lrs, start)
    for r in evals:
        assert float(r["eval/episode_fell"]) in (0.0, 1.0)  # one deterministic episode shape: all or none
        assert float(r["eval/episode_final_ball_distance"]) >= 0.0
        assert float(r["eval/episode_stable_time_standing"]) >= 0.0
        # Scored by where it goes, a kick counts at most its distance (all of it only straight at the goal).
        assert float(r["eval/episode_standing_goal_distance"]) <= float(r["eval/episode_standing_ball_distance"]) + 1e-5
    # Every evaluation competes, the first (the initial parameters, evaluated in a background thread)
    # included.
    scored = [(checkpoints.kick_score({k: float(v) for k, v in r.items() if k.startswith("eval/")}), int(r["step"]))
              for r in evals]
    best_score = max(sc for sc, _ in scored)
    best_step = min(st for sc, st in scored if sc == best_score)  # the first evaluation reaching it is kept
    assert s["exported_step"] == best_step and tuple(s["exported_score"]) == best_score
    template = checkpoints.params_template(int(env.observation_size), 12, env.config.ppo, env.walkready_bias())
    best_params, state = checkpoints.load_checkpoint(os.path.join(run_dir, "checkpoints", checkpoints.BEST_CHECKPOINT), template)
    assert state["step"] == best_step
    loaded = export.load_policy(os.path.join(run_dir, "policy.safetensors"))
    np.testing.assert_array_equal(loaded.layers[-1][0], np.asarray(best_params[1]["params"]["hidden_2"]["kernel"]))
    # The last evaluation's policy differs from the exported one unless it is the best.
    last, _ = checkpoints.load_checkpoint(os.path.join(run_dir, "checkpoints", str(int(evals[-1]["step"]))), template)
    same = np.array_equal(np.asarray(last[1]["params"]["hidden_2"]["kernel"]), loaded.layers[-1][0])
    assert same == (best_step == int(evals[-1]["step"]))


def test_perturbed_evaluations_choose_the_export_on_episodes_that_differ(kick, tmp_path):
    """perturb.evaluation: every periodic evaluation runs perturbed episodes (they differ: the reward
    has a spread, which the deterministic evaluation of identical episodes has not) and the best of them
    is exported; perturb.training perturbs the training episodes in the same run. The run also has a
    privileged critic (ppo.critic_obs): its value network reads the whole observation, the policy and
    the exported file the policy's part, and the file acts as the trained parameters do."""
    from jax_env.evaluation import evaluate as ev
    from jax_env.training import train as T
    from jax_env.env.kick import KickEnv
    from jax_env.env.observations import PRIVILEGED_SIZE

    ref = kick[0]
    cfg = tiny_config()
    cfg["perturb"] = dict(cfg["perturb"], evaluation=True, training=True, push_force=20.0)
    cfg["train"] = dict(cfg["train"], export="best", num_eval_envs=4)
    cfg["ppo"] = dict(cfg["ppo"], critic_obs="privileged")
    env = KickEnv(ref, cfg)
    n_policy = env.policy_observation_size
    assert env.observation_size == n_policy + PRIVILEGED_SIZE
    s = T.train(ref, cfg, str(tmp_path), env=env)
    with open(os.path.join(str(tmp_path), "metrics.csv"), newline="") as f:
        evals = [r for r in csv.DictReader(f) if r["kind"] == "eval"]
    assert len(evals) == 3
    for r in evals:
        assert float(r["eval/episode_reward_std"]) > 1e-3, r["eval/episode_reward_std"]
    assert s["exported_step"] in [int(r["step"]) for r in evals] and s["policy"]

    template = checkpoints.params_template(env.observation_size, 12, env.config.ppo, env.walkready_bias(), n_policy)
    params, _ = checkpoints.load_checkpoint(os.path.join(str(tmp_path), "checkpoints", checkpoints.BEST_CHECKPOINT),
                                            template)
    assert np.shape(params[2]["params"]["hidden_0"]["kernel"])[0] == n_policy + PRIVILEGED_SIZE
    assert np.shape(params[0].mean) == (n_policy + PRIVILEGED_SIZE,)
    pol = export.load_policy(s["policy"])
    assert pol.metadata["layers"][0] == n_policy and pol.obs_mean.shape == (n_policy,)
    np.testing.assert_array_equal(pol.obs_mean, np.asarray(params[0].mean)[:n_policy])
    # The file, fed the policy's part, acts as the parameters fed the whole observation: the critic's
    # inputs do not reach the policy.
    full = np.random.default_rng(1).normal(size=(64, env.observation_size)).astype(np.float32)
    mixed = full.copy()
    mixed[:, n_policy:] *= 100.0
    jax_action = np.asarray(export.deterministic_action(params, full, env.config))
    np.testing.assert_allclose(jax_action, np.asarray(export.deterministic_action(params, mixed, env.config)), atol=0)
    np.testing.assert_allclose(export.act(pol, full[:, :n_policy], clip=False), jax_action, atol=1e-5, rtol=0)
    # The evaluation runs the file on the env's observations (the policy's part of them), in the
    # program of the periodic evaluations; the exported step's evaluation had the same episodes.
    mine, _demo = ev.evaluate_with_demonstration(env, pol, episodes=4, perturbed=True)
    exported = [r for r in evals if int(r["step"]) == s["exported_step"]][0]
    np.testing.assert_allclose(mine["ball_distance"]["mean"], float(exported["eval/episode_final_ball_distance"]),
                               atol=1e-4)


def test_the_export_score_rules_read_their_own_kick():
    m = {"eval/episode_standing_ball_distance": 1.2, "eval/episode_standing_goal_distance": 0.6,
         "eval/episode_fell": 0.25, "eval/episode_reward": 50.0}
    assert checkpoints.kick_score(m) == (1.2, -0.25, 50.0)
    assert checkpoints.kick_score(m, "goal") == (0.6, -0.25, 50.0)
    # A straighter, shorter kick beats a longer one off the goal only by the goal rule.
    off = {**m, "eval/episode_standing_ball_distance": 1.3, "eval/episode_standing_goal_distance": 0.5}
    assert checkpoints.kick_score(off) > checkpoints.kick_score(m)
    assert checkpoints.kick_score(off, "goal") < checkpoints.kick_score(m, "goal")
    assert set(checkpoints.SCORE_RULES) == {"distance", "goal"}
