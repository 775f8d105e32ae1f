//! A table of bad configurations: each must be rejected before any work starts, with a message that
//! names the source, the key and what is wrong. Runs the real binary (`train`), which resolves and
//! validates the config before touching Python or the run directory.
mod common;

use common::root;
use std::process::Command;

#[test]
fn every_bad_config_is_rejected_with_a_clear_message() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let file = tmp.path().join("bad.toml");
    // (--set value or config-file text, expected message part). A leading "file:" means a config file.
    let cases: &[(&str, &str)] = &[
        ("ppo.nope=1", "unknown key `ppo.nope`; keys of [ppo] are"),
        ("pop.num_envs=1", "unknown section `pop`"),
        ("num_envs=1", "key `num_envs` must be section.key"),
        ("ppo.num_envs", "expected section.key=value"),
        ("ppo.num_envs=many", "`ppo.num_envs` = \"many\" is a string, expected an integer"),
        ("ppo.num_envs=1.5", "is a number, expected an integer"),
        ("ppo.learning_rate=fast", "is a string, expected a number"),
        ("env.rsi=yes", "is a string, expected a boolean"),
        ("ppo.policy_hidden=512", "is an integer, expected an array"),
        ("ppo.num_envs=0", "`ppo.num_envs` = 0 is outside the allowed range [1, 1000000]"),
        ("ppo.num_envs=7", "must divide ppo.batch_size * ppo.num_minibatches = 64"),
        ("ppo.num_envs=-4", "`ppo.num_envs`: invalid value"),
        ("ppo.learning_rate=2.0", "`ppo.learning_rate` = 2 is outside the allowed range"),
        ("ppo.learning_rate=0", "`ppo.learning_rate` = 0 is outside"),
        ("ppo.discounting=1.5", "`ppo.discounting` = 1.5 is outside the allowed range [0, 1]"),
        ("ppo.gae_lambda=-0.1", "`ppo.gae_lambda` = -0.1 is outside"),
        ("ppo.clipping_epsilon=0", "`ppo.clipping_epsilon` = 0 is outside"),
        ("ppo.action_std=0", "`ppo.action_std` = 0 is outside"),
        ("ppo.activation=sigmoid", "`ppo.activation`: \"sigmoid\" is not one of relu, tanh, swish, elu"),
        ("ppo.policy_hidden=[]", "`ppo.policy_hidden` = [] must list 1 to 8 layer sizes"),
        ("ppo.value_hidden=[512, 0]", "`ppo.value_hidden` = [512, 0] must list"),
        ("ppo.learning_rate=nan", "`ppo.learning_rate` = NaN is outside"),
        ("ppo.reward_scaling=inf", "`ppo.reward_scaling` = inf is outside"),
        ("sim.physics_hz=250", "`sim.physics_hz` = 250 must be a multiple of sim.control_hz = 30"),
        ("sim.control_hz=0", "`sim.control_hz` = 0 is outside"),
        ("sim.horizon_s=0", "`sim.horizon_s` = 0 is outside"),
        ("sim.solver_iterations=0", "`sim.solver_iterations` = 0 is outside"),
        ("sim.backend=bullet", "`sim.backend`: \"bullet\" is not one of mjx, mujoco"),
        ("sim.mujoco_iterations=0", "`sim.mujoco_iterations` = 0 is outside the allowed range [1, 1000]"),
        ("sim.mujoco_ls_iterations=5000", "`sim.mujoco_ls_iterations` = 5000 is outside"),
        ("sim.mujoco_tolerance=0.5", "`sim.mujoco_tolerance` = 0.5 is outside"),
        ("sim.cleats_touch_ball=2", "`sim.cleats_touch_ball` = 2 is an integer, expected a boolean"),
        ("reward.task=distance", "`reward.task`: \"distance\" is not one of velocity, progress, aimed"),
        ("reward.direction_sigma_deg=0", "`reward.direction_sigma_deg` = 0 is outside"),
        ("sim.friction_cone=round", "`sim.friction_cone`: \"round\" is not one of pyramidal, elliptic"),
        ("reward.lateral_weight=-1", "`reward.lateral_weight` = -1 is outside"),
        ("reward.swing_imitation_scale=-0.5", "`reward.swing_imitation_scale` = -0.5 is outside"),
        ("reward.swing_end_s=-1", "`reward.swing_end_s` = -1 is outside"),
        ("perturb.latency=2", "`perturb.latency` = 2 is outside"),
        ("perturb.ball_offset_m=0.5", "`perturb.ball_offset_m` = 0.5 is outside"),
        ("perturb.evaluation=maybe", "perturb.evaluation"),
        ("train.export_score=direction", "`train.export_score`: \"direction\" is not one of distance, goal"),
        ("ppo.bootstrap_timeouts=1", "`ppo.bootstrap_timeouts` = 1 is an integer, expected a boolean"),
        ("env.observation=FeetState", "`env.observation`: \"FeetState\" is not one of PhaseState, OrientationState, GyroState, FootState, FootVelocityState, OrientationFootState, PressureState, PressureFootState, ComprehensiveState"),
        ("env.thesis_foot_frame=1", "`env.thesis_foot_frame` = 1 is an integer, expected a boolean"),
        ("env.action=polar", "`env.action`: \"polar\" is not one of joint, cartesian, residual"),
        ("env.residual_scale=0", "`env.residual_scale` = 0 is outside the allowed range [0.001, 3.2]"),
        ("env.residual_scale=[0.1, 0.2]", "`env.residual_scale` has 2 values; give one number or 12"),
        ("ppo.std=wide", "`ppo.std`: \"wide\" is not one of fixed, learned"),
        ("ppo.critic_obs=full", "`ppo.critic_obs`: \"full\" is not one of policy, privileged"),
        ("train.export=first", "`train.export`: \"first\" is not one of last, best"),
        ("cartesian.angle_range_deg=120", "`cartesian.angle_range_deg` = 120 is outside the allowed range [0.1, 89]"),
        ("cartesian.left_half_extent=[0.2, 0, 0.1]", "`cartesian.left_half_extent` = 0 is outside the allowed range [0.001, 0.5]"),
        ("cartesian.right_centre=[0.1, -3, -0.3]", "`cartesian.right_centre` = -3 is outside the allowed range [-1, 1]"),
        ("cartesian.left_centre=[0.1, 0.1]", "`cartesian.left_centre`: invalid length 2"),
        ("cartesian.box=1", "unknown key `cartesian.box`; keys of [cartesian] are"),
        ("env.rsi_ball=ahead", "`env.rsi_ball`: \"ahead\" is not one of replay, thesis"),
        ("env.obs_clip=-1", "`env.obs_clip` = -1 is outside"),
        ("reward.joint_pos_weight=-0.1", "`reward.joint_pos_weight` = -0.1 is outside the allowed range [0, 10]"),
        ("reward.root_factor=-1", "`reward.root_factor` = -1 is outside"),
        ("reward.ball_window_s=20", "`reward.ball_window_s` = 20 is outside"),
        ("kick.ball=[0.2]", "`kick.ball`: invalid length 1"),
        ("kick.speed=0", "`kick.speed` = 0 is outside"),
        ("kick.direction=4", "`kick.direction` = 4 is outside"),
        ("kick.walkready=crouch", "`kick.walkready`: \"crouch\" is not one of stance, thesis"),
        ("kick.params=/nonexistent/k.toml", "/nonexistent/k.toml"),
        ("kick.ball=[0.6, 0.08]", "ball (0.6, 0.08) with direction 0 rad cannot be kicked"),
        ("train.num_evals=0", "`train.num_evals` = 0 is outside"),
        ("train.checkpoint_every=0", "`train.checkpoint_every` = 0 is outside"),
        ("file:[ppo]\nnum_envs = \"x\"\n", "bad.toml: `ppo.num_envs` = \"x\" is a string"),
        ("file:[ppo\nnum_envs = 1\n", "bad.toml: "),
        ("file:ppo = 3\n", "bad.toml: `ppo` must be a [section]"),
        ("file:[ppo]\nlearning_rate = 9.0\n", "bad.toml: `ppo.learning_rate` = 9 is outside"),
    ];
    assert!(cases.len() >= 30);
    for (case, needle) in cases {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_orchestrator"));
        cmd.current_dir(root())
            .args(["train", "--run-dir"])
            .arg(&run);
        if let Some(text) = case.strip_prefix("file:") {
            std::fs::write(&file, text).unwrap();
            cmd.arg("--config").arg(&file);
        } else {
            cmd.args(["--set", case]);
        }
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{case:?} was accepted");
        assert!(
            err.contains(needle),
            "{case:?}: stderr {err:?} lacks {needle:?}"
        );
        if !case.starts_with("file:") {
            assert!(
                err.contains("--set")
                    || err.contains("cannot be kicked")
                    || err.contains("/nonexistent"),
                "{case:?}: names its source: {err}"
            );
        }
        assert!(!run.exists(), "{case:?} created the run directory");
    }
    // A backend that does not exist, on the command line.
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args(["train", "--backend", "bullet", "--run-dir"])
        .arg(&run)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("bullet") && err.contains("mujoco"),
        "{err}"
    );
    assert!(!run.exists());
}
