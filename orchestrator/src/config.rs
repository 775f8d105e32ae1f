//! Configuration: layered TOML (built-in defaults <- --config file <- --preset <- --set), every key
//! checked against the defaults (unknown keys and wrong types are errors), then typed and
//! range-validated before any work starts. Errors name the source, the key, the value and what is
//! allowed.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A closed set of names that a config key takes: read from its name with an error that lists the
/// others, written as its name (the JSON Python reads, and the digest, are the names themselves).
macro_rules! choice {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $var:ident => $s:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $name {
            $($(#[$vm])* $var),+
        }

        impl $name {
            /// Every name, in order.
            pub const NAMES: &'static [&'static str] = &[$($s),+];

            /// The name the config files and Python use.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$var => $s),+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
                let v = String::deserialize(d)?;
                $(if v == $s {
                    return Ok($name::$var);
                })+
                Err(serde::de::Error::custom(format!(
                    "{v:?} is not one of {}",
                    Self::NAMES.join(", ")
                )))
            }
        }
    };
}

choice! {
    /// `sim.backend`: the physics the env steps.
    Backend {
        /// MuJoCo XLA, inside the jitted env (fast on a GPU).
        Mjx => "mjx",
        /// MuJoCo C worlds on the CPU's threads.
        Mujoco => "mujoco",
        /// MuJoCo Warp through MJX (`impl="warp"`): CUDA kernels, a solver that stops per world.
        Warp => "warp",
    }
}

choice! {
    /// `sim.friction_cone`: MuJoCo's friction cone.
    FrictionCone {
        /// MuJoCo's default pyramid.
        Pyramidal => "pyramidal",
        /// The exact cone.
        Elliptic => "elliptic",
    }
}

choice! {
    /// `env.observation`: the thesis's nine observation states.
    Observation {
        /// The kick's phase.
        Phase => "PhaseState",
        /// Trunk orientation.
        Orientation => "OrientationState",
        /// Orientation and gyro.
        Gyro => "GyroState",
        /// Feet poses.
        Foot => "FootState",
        /// Feet poses and velocities.
        FootVelocity => "FootVelocityState",
        /// Orientation and feet poses.
        OrientationFoot => "OrientationFootState",
        /// Cleat pressures.
        Pressure => "PressureState",
        /// Pressures and feet poses.
        PressureFoot => "PressureFootState",
        /// Everything.
        Comprehensive => "ComprehensiveState",
    }
}

choice! {
    /// `env.action`: the action space.
    Action {
        /// Joint targets over the joint ranges.
        Joint => "joint",
        /// Sole poses, solved by the leg IK.
        Cartesian => "cartesian",
        /// The reference's joints plus a scaled offset.
        Residual => "residual",
    }
}

choice! {
    /// `env.push_mode`: how a push acts.
    PushMode {
        /// On every physics substep of the window.
        Window => "window",
        /// On the first substep of each policy step (the thesis code's).
        Thesis => "thesis",
    }
}

choice! {
    /// `kick.walkready`: the start pose.
    StartPose {
        /// The thesis's stance, re-solved on the project model.
        Stance => "stance",
        /// The thesis's joint values.
        Thesis => "thesis",
    }
}

choice! {
    /// `env.rsi_ball`: where RSI after the kick puts the ball.
    RsiBall {
        /// Where the demonstration replayed in this scene has it.
        Replay => "replay",
        /// At rest, ahead (the thesis code).
        Thesis => "thesis",
    }
}

choice! {
    /// `reward.task`: the task term.
    Task {
        /// The thesis's 1 - exp(-f |v|).
        Velocity => "velocity",
        /// Speed along the goal less lateral_weight x across it.
        Progress => "progress",
        /// Speed along the goal times a Gaussian of the angle off it.
        Aimed => "aimed",
    }
}

choice! {
    /// `ppo.learning_rate_schedule`.
    LrSchedule {
        /// learning_rate throughout.
        Constant => "constant",
        /// brax's KL-adaptive rate.
        AdaptiveKl => "adaptive_kl",
    }
}

choice! {
    /// `ppo.std`: how the action std is set.
    StdMode {
        /// ppo.action_std throughout.
        Fixed => "fixed",
        /// A trained, state-independent log-std.
        Learned => "learned",
    }
}

choice! {
    /// `ppo.critic_obs`: what the value network sees.
    CriticObs {
        /// The policy's observation.
        Policy => "policy",
        /// The policy's observation and the simulator's state.
        Privileged => "privileged",
    }
}

choice! {
    /// `ppo.activation`.
    Activation {
        /// ReLU.
        Relu => "relu",
        /// tanh.
        Tanh => "tanh",
        /// swish.
        Swish => "swish",
        /// ELU.
        Elu => "elu",
    }
}

choice! {
    /// `train.export`: which parameters the policy file gets.
    Export {
        /// The final ones.
        Last => "last",
        /// The best evaluated ones.
        Best => "best",
    }
}

choice! {
    /// `train.export_score`: how `export = "best"` scores a kick.
    ExportScore {
        /// The ball's distance.
        Distance => "distance",
        /// Its travel along the goal less its travel across it.
        Goal => "goal",
    }
}

/// The built-in defaults (configs/default.toml); every valid key appears here.
pub const DEFAULT_TOML: &str = include_str!("../../configs/default.toml");

/// A configuration error, with where it came from.
#[derive(Debug, thiserror::Error)]
#[error("{source_name}: {message}")]
pub struct ConfigError {
    /// The file, preset or `--set` the bad key came from.
    pub source_name: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

fn err(source_name: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError {
        source_name: source_name.into(),
        message: message.into(),
    }
}

/// `[kick]`: the demonstration goal.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KickSection {
    /// Kick-engine parameter file.
    pub params: String,
    /// Ball (x, y) in base_footprint [m].
    pub ball: [f64; 2],
    /// Start pose: "stance" or "thesis".
    pub walkready: StartPose,
    /// Kick direction yaw [rad].
    pub direction: f64,
    /// Foot speed at the ball [m/s].
    pub speed: f64,
}

/// `[sim]`: rates and solver.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Physics rate [Hz].
    pub physics_hz: u32,
    /// Policy rate [Hz].
    pub control_hz: u32,
    /// Episode length [s].
    pub horizon_s: f64,
    /// Physics backend: "mjx" (MuJoCo XLA) or "mujoco" (MuJoCo C worlds on the CPU's threads).
    /// (A run config written before the key existed gets the default's "mjx", which trained it.)
    pub backend: Backend,
    /// MJX's Newton solver iterations.
    pub solver_iterations: u32,
    /// MJX's line-search iterations.
    pub ls_iterations: u32,
    /// MuJoCo C's Newton solver iterations (backend "mujoco"; MuJoCo's default 100).
    pub mujoco_iterations: u32,
    /// MuJoCo C's line-search iterations (MuJoCo's default 50).
    pub mujoco_ls_iterations: u32,
    /// MuJoCo C's solver tolerance (MuJoCo's default 1e-8).
    pub mujoco_tolerance: f64,
    /// Whether the ball collides with the sole cleats too (else only foot plates and shins).
    pub cleats_touch_ball: bool,
    /// MuJoCo's friction cone: "pyramidal" (MuJoCo's default) or "elliptic".
    #[serde(default = "default_friction_cone")]
    pub friction_cone: FrictionCone,
}

fn default_friction_cone() -> FrictionCone {
    FrictionCone::Pyramidal
}

/// The physics backends `sim.backend` (and `--backend`) accept.
pub const BACKENDS: &[&str] = Backend::NAMES;

impl SimSection {
    /// (iterations, line-search iterations, tolerance) of the backend in use.
    pub fn solver(&self) -> (u32, u32, f64) {
        if self.backend == Backend::Mujoco {
            (
                self.mujoco_iterations,
                self.mujoco_ls_iterations,
                self.mujoco_tolerance,
            )
        } else {
            (self.solver_iterations, self.ls_iterations, 1e-8)
        }
    }

    /// The physics record a policy trained in this section carries (its file's `physics`).
    pub fn physics(&self) -> kick_policy::metadata::TrainingPhysics {
        let (iterations, ls_iterations, tolerance) = self.solver();
        kick_policy::metadata::TrainingPhysics {
            backend: self.backend.to_string(),
            solver: "newton".into(),
            iterations,
            ls_iterations,
            tolerance,
            cone: self.friction_cone.to_string(),
        }
    }

    /// How a kick figure names its physics, e.g. "MuJoCo C, Newton 100 / 50".
    pub fn physics_label(&self) -> String {
        self.physics().label()
    }
}

/// `[env]`: observation, action and episode options.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSection {
    /// Observation state name.
    pub observation: Observation,
    /// Action space.
    pub action: Action,
    /// Reference state initialisation.
    pub rsi: bool,
    /// Early termination on falls.
    pub early_termination: bool,
    /// Thesis quirk: env clock restarts at 0 under RSI.
    pub thesis_rsi_clock: bool,
    /// Thesis quirk: foot poses report the ankle (foot link) position instead of the sole.
    pub thesis_foot_frame: bool,
    /// Ball under RSI after t_k: "replay" or "thesis".
    pub rsi_ball: RsiBall,
    /// Observation clipping after normalisation (0 = off).
    pub obs_clip: f64,
    /// Residual action: joint offset per unit action [rad], one value or one per leg joint.
    pub residual_scale: ResidualScale,
    /// Training pushes: every training episode is pushed once, with a force drawn uniformly from
    /// [0, push_force] N, in a random direction, starting at a random kick time between the
    /// episode's start and the kick's end (0 = off). Absent in older run
    /// directories: 0.
    #[serde(default)]
    pub push_force: f64,
    /// How the training pushes act: "window" (every physics substep for 1/3 s, as `eval --push`) or
    /// "thesis" (the first substep of each policy step, as `eval --thesis-push`).
    #[serde(default = "default_push_mode")]
    pub push_mode: PushMode,
}

fn default_push_mode() -> PushMode {
    PushMode::Window
}

/// `env.residual_scale`: one scale for every joint, or one per leg joint (reference joint order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ResidualScale {
    /// The same scale for all 12 joints [rad].
    All(f64),
    /// One scale per leg joint [rad].
    PerJoint(Vec<f64>),
}

/// `[cartesian]`: the Cartesian action's box around each foot and its angle range (used when
/// `env.action = "cartesian"`; see configs/default.toml).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartesianSection {
    /// Centre of the left sole's position box in base_link [m].
    pub left_centre: [f64; 3],
    /// Half-extents of the left box [m] (z inverted: a_z = +1 is the lowest sole).
    pub left_half_extent: [f64; 3],
    /// Centre of the right sole's position box in base_link [m].
    pub right_centre: [f64; 3],
    /// Half-extents of the right box [m].
    pub right_half_extent: [f64; 3],
    /// Roll, pitch and yaw range +- this [deg].
    pub angle_range_deg: f64,
}

/// `[reward]`: weights and factors.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RewardSection {
    pub imitation_weight: f64,
    pub task_weight: f64,
    pub root_weight: f64,
    pub end_effector_weight: f64,
    pub joint_pos_weight: f64,
    pub joint_vel_weight: f64,
    pub root_factor: f64,
    pub end_effector_factor: f64,
    pub joint_pos_factor: f64,
    pub joint_vel_factor: f64,
    pub ball_velocity_factor: f64,
    pub ball_window_s: f64,
    /// "velocity" (the thesis's 1 - exp(-f |v|)), "progress" (velocity along the goal direction, less
    /// lateral_weight x across it) or "aimed" (velocity along the goal times a Gaussian of the angle off it).
    pub task: Task,
    /// "progress" only: weight of the ball's speed across the goal direction, subtracted.
    pub lateral_weight: f64,
    /// Factor on imitation_weight inside the swing window [t_k + swing_start_s, t_k + swing_end_s]
    /// (1 = the thesis's constant weight; below 1 the swing may leave the demonstration more).
    #[serde(default = "default_swing_scale")]
    pub swing_imitation_scale: f64,
    /// Start of the swing window relative to the kick time t_k [s].
    #[serde(default = "default_swing_start")]
    pub swing_start_s: f64,
    /// End of the swing window relative to t_k [s].
    #[serde(default = "default_swing_end")]
    pub swing_end_s: f64,
    /// "aimed" only: the angle off the goal direction [deg] at which the task term falls to
    /// exp(-1/2) of the straight kick's.
    #[serde(default = "default_direction_sigma")]
    pub direction_sigma_deg: f64,
}

fn default_direction_sigma() -> f64 {
    5.0
}

fn default_swing_scale() -> f64 {
    1.0
}

fn default_swing_start() -> f64 {
    -0.3
}

fn default_swing_end() -> f64 {
    0.2
}

/// `[ppo]`: Brax PPO hyperparameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct PpoSection {
    pub num_timesteps: u64,
    pub num_envs: u32,
    pub unroll_length: u32,
    pub batch_size: u32,
    pub num_minibatches: u32,
    pub num_updates_per_batch: u32,
    pub learning_rate: f64,
    /// "constant" (learning_rate throughout, the thesis) or "adaptive_kl" (brax's KL-adaptive schedule:
    /// starts at learning_rate, divided by 1.5 when an update's KL exceeds 2 x desired_kl, multiplied by
    /// 1.5 below desired_kl / 2). Absent in run directories written before it existed: "constant".
    #[serde(default = "default_lr_schedule")]
    pub learning_rate_schedule: LrSchedule,
    /// The KL divergence per update that "adaptive_kl" aims at (rsl_rl's default 0.01).
    #[serde(default = "default_desired_kl")]
    pub desired_kl: f64,
    pub discounting: f64,
    pub gae_lambda: f64,
    pub clipping_epsilon: f64,
    pub entropy_cost: f64,
    pub vf_loss_coefficient: f64,
    pub max_grad_norm: f64,
    pub action_std: f64,
    /// "fixed" (action_std is the std) or "learned" (a state-independent log-std starting at action_std).
    pub std: StdMode,
    pub policy_hidden: Vec<u32>,
    pub value_hidden: Vec<u32>,
    pub activation: Activation,
    pub normalize_observations: bool,
    pub reward_scaling: f64,
    /// Episodes ended by the clock are truncations for PPO's targets (see configs/default.toml).
    pub bootstrap_timeouts: bool,
    /// What the value network sees: "policy" (the policy's observation, the thesis) or "privileged"
    /// (also the simulator's state: trunk, leg joints, ball, kick time, push). Training only; the
    /// exported policy is the same either way.
    #[serde(default = "default_critic_obs")]
    pub critic_obs: CriticObs,
}

fn default_critic_obs() -> CriticObs {
    CriticObs::Policy
}

/// `[train]`: run control.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSection {
    /// Random seed.
    pub seed: u64,
    /// Evaluation/progress points over the run.
    pub num_evals: u32,
    /// Parallel episodes per evaluation.
    pub num_eval_envs: u32,
    /// Checkpoint every N evaluations.
    pub checkpoint_every: u32,
    /// Which parameters become policy.safetensors: "last" or "best" (the best evaluated kick).
    pub export: Export,
    /// What "best" measures: "distance" (the standing kick's ball distance) or "goal" (its travel
    /// along the kick direction less its travel across it).
    #[serde(default = "default_export_score")]
    pub export_score: ExportScore,
}

fn default_export_score() -> ExportScore {
    ExportScore::Distance
}

/// The whole resolved configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Demonstration goal.
    pub kick: KickSection,
    /// Simulation.
    pub sim: SimSection,
    /// Environment.
    pub env: EnvSection,
    /// Cartesian action box.
    pub cartesian: CartesianSection,
    /// Reward.
    pub reward: RewardSection,
    /// PPO.
    pub ppo: PpoSection,
    /// Training run.
    pub train: TrainSection,
    /// Perturbed episodes. Absent in older run directories: the defaults (nothing perturbed).
    #[serde(default)]
    pub perturb: PerturbSection,
}

/// `[perturb]`: the perturbed episodes (not in the thesis): a ball start moved by up to
/// `ball_offset_m`, sensor noise, one-step latency of the servo targets and one thesis push; where
/// they apply: training's evaluations (which pick `train.export = "best"`) and the training episodes
/// (domain randomisation, without the push: training pushes are `env.push_force`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerturbSection {
    /// Training's periodic evaluations (and the run's final one) run perturbed episodes.
    pub evaluation: bool,
    /// The training episodes are perturbed too (ball offset, noise, latency).
    pub training: bool,
    /// Largest ball start offset, uniform over a disc [m].
    pub ball_offset_m: f64,
    /// Std of Gaussian noise on every sensed observation value (all but the phase), scaled units.
    pub obs_noise: f64,
    /// Probability that an episode's servo targets arrive one policy step late.
    pub latency: f64,
    /// Largest force of the episode's push [N] (uniform; the thesis's way: the first substep of each
    /// policy step for 1/3 s, at a random kick time, in a random direction); 0 = no push.
    pub push_force: f64,
    /// Domain randomisation: the robot's floor friction scaled by U(1 - x, 1 + x) per episode.
    pub friction_scale: f64,
    /// The trunk's mass (and inertia) scaled by U(1 - x, 1 + x) per episode.
    pub mass_scale: f64,
    /// The 12 leg servos' position gain kp scaled by U(1 - x, 1 + x) per episode.
    pub kp_scale: f64,
}

impl Default for PerturbSection {
    fn default() -> Self {
        PerturbSection {
            evaluation: false,
            training: false,
            ball_offset_m: 0.01,
            obs_noise: 0.01,
            latency: 0.5,
            push_force: 20.0,
            friction_scale: 0.0,
            mass_scale: 0.0,
            kp_scale: 0.0,
        }
    }
}

/// Keys whose value is one number or a list of numbers.
const NUMBER_OR_LIST: &[&str] = &["env.residual_scale"];
/// Keys with their default values as `to_json` writes them, left out of the digest (see `digest`).
const ADDED_LATER: &[&str] = &[
    ",\"learning_rate_schedule\":\"constant\"",
    ",\"desired_kl\":0.01",
    ",\"push_force\":0.0,\"push_mode\":\"window\"",
    ",\"swing_imitation_scale\":1.0,\"swing_start_s\":-0.3,\"swing_end_s\":0.2",
    ",\"export_score\":\"distance\"",
    ",\"critic_obs\":\"policy\"",
    ",\"direction_sigma_deg\":5.0",
    ",\"friction_cone\":\"pyramidal\"",
    // Before the [perturb] section's own fragment, which it sits inside.
    ",\"friction_scale\":0.0,\"mass_scale\":0.0,\"kp_scale\":0.0",
    ",\"perturb\":{\"evaluation\":false,\"training\":false,\"ball_offset_m\":0.01,\"obs_noise\":0.01,\"latency\":0.5,\"push_force\":20.0}",
];

fn default_lr_schedule() -> LrSchedule {
    LrSchedule::Constant
}

fn default_desired_kl() -> f64 {
    0.01
}

/// Where each leaf key's value came from (for error messages).
type Provenance = BTreeMap<String, String>;

/// Builds a [`Config`] layer by layer.
#[derive(Debug, Clone)]
pub struct ConfigBuilder {
    table: toml::Table,
    provenance: Provenance,
}

fn type_name(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

fn compatible(default: &toml::Value, new: &toml::Value) -> bool {
    use toml::Value::*;
    matches!(
        (default, new),
        (String(_), String(_))
            | (Integer(_), Integer(_))
            | (Float(_), Float(_))
            | (Float(_), Integer(_))
            | (Boolean(_), Boolean(_))
            | (Array(_), Array(_))
    )
}

/// Parse a `--set` value: TOML syntax (numbers, booleans, arrays, quoted strings), or a bare string.
fn parse_value(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t.remove("v").unwrap(),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

impl ConfigBuilder {
    /// Start from the built-in defaults.
    pub fn new() -> Self {
        let table: toml::Table = toml::from_str(DEFAULT_TOML).expect("built-in defaults parse");
        let mut provenance = Provenance::new();
        for (section, v) in &table {
            if let toml::Value::Table(t) = v {
                for k in t.keys() {
                    provenance.insert(format!("{section}.{k}"), "configs/default.toml".into());
                }
            }
        }
        ConfigBuilder { table, provenance }
    }

    /// Overlay a TOML document (a --config file or a preset); `name` is used in errors.
    pub fn layer_str(&mut self, text: &str, name: &str) -> Result<&mut Self, ConfigError> {
        let doc: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            err(
                name,
                format!(
                    "{}{}",
                    e.message(),
                    line.map(|l| format!(" (line {l})")).unwrap_or_default()
                ),
            )
        })?;
        for (section, v) in doc {
            let toml::Value::Table(entries) = v else {
                return Err(err(
                    name,
                    format!(
                        "`{section}` must be a [section]; sections are {}",
                        self.sections()
                    ),
                ));
            };
            for (k, v) in entries {
                self.set(&format!("{section}.{k}"), v, name)?;
            }
        }
        Ok(self)
    }

    /// Overlay a file.
    pub fn layer_file(&mut self, path: &Path) -> Result<&mut Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| err(path.display().to_string(), format!("cannot read: {e}")))?;
        self.layer_str(&text, &path.display().to_string())
    }

    /// Apply one `--set section.key=value`.
    pub fn set_arg(&mut self, arg: &str) -> Result<&mut Self, ConfigError> {
        let name = format!("--set {arg}");
        let (key, value) = arg
            .split_once('=')
            .ok_or_else(|| err(&name, "expected section.key=value"))?;
        self.set(key.trim(), parse_value(value.trim()), &name)?;
        Ok(self)
    }

    fn sections(&self) -> String {
        self.table
            .keys()
            .map(|k| format!("[{k}]"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn set(&mut self, key: &str, value: toml::Value, source: &str) -> Result<(), ConfigError> {
        let (section, field) = key
            .split_once('.')
            .ok_or_else(|| err(source, format!("key `{key}` must be section.key")))?;
        let sections = self.sections();
        let Some(toml::Value::Table(t)) = self.table.get_mut(section) else {
            return Err(err(
                source,
                format!("unknown section `{section}`; sections are {sections}"),
            ));
        };
        let Some(old) = t.get(field) else {
            let known = t.keys().cloned().collect::<Vec<_>>().join(", ");
            return Err(err(
                source,
                format!("unknown key `{key}`; keys of [{section}] are {known}"),
            ));
        };
        // Keys that take one number or a list of numbers (one per joint).
        let number_or_list = NUMBER_OR_LIST.contains(&key)
            && matches!(
                value,
                toml::Value::Float(_) | toml::Value::Integer(_) | toml::Value::Array(_)
            );
        if !number_or_list && !compatible(old, &value) {
            return Err(err(
                source,
                format!(
                    "`{key}` = {value} is {}, expected {}",
                    type_name(&value),
                    type_name(old)
                ),
            ));
        }
        // Integers given for float keys become floats.
        let value = match (old, value) {
            (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
            (_, v) => v,
        };
        t.insert(field.to_string(), value);
        self.provenance.insert(key.to_string(), source.to_string());
        Ok(())
    }

    /// Type and range checks; the result is ready to use.
    pub fn build(&self) -> Result<Resolved, ConfigError> {
        let value = toml::Value::Table(self.table.clone());
        let config: Config = serde_path_to_error::deserialize(value).map_err(|e| {
            let key = e.path().to_string();
            let src = self
                .provenance
                .get(&key)
                .cloned()
                .unwrap_or_else(|| "config".into());
            err(src, format!("`{key}`: {}", e.inner().message()))
        })?;
        if let Err((key, message)) = validate(&config) {
            let src = self
                .provenance
                .get(key)
                .cloned()
                .unwrap_or_else(|| "config".into());
            return Err(err(src, format!("`{key}` {message}")));
        }
        Ok(Resolved { config })
    }
}

impl Default for ConfigBuilder {
    fn default() -> Self {
        Self::new()
    }
}

/// A validated configuration.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The values.
    pub config: Config,
}

impl Resolved {
    /// Canonical JSON (what Python receives and what the digest covers).
    pub fn to_json(&self) -> String {
        serde_json::to_string(&self.config).expect("config serialises")
    }

    /// The resolved config as commented TOML, for the run directory.
    pub fn to_toml(&self) -> String {
        let mut out = String::from(
            "# Resolved configuration of this run (defaults <- --config <- --preset <- --set).\n",
        );
        out += &toml::to_string_pretty(&self.config).expect("config serialises");
        out
    }

    /// sha256 of the canonical JSON, less the keys added after run directories existed while they hold
    /// their defaults (ADDED_LATER): a run started before a key existed keeps its digest and resumes.
    pub fn digest(&self) -> String {
        let mut json = self.to_json();
        for fragment in ADDED_LATER {
            json = json.replacen(fragment, "", 1);
        }
        format!("{:x}", Sha256::digest(json.as_bytes()))
    }
}

type Check = std::result::Result<(), (&'static str, String)>;

fn range(key: &'static str, v: f64, lo: f64, hi: f64) -> Check {
    if !v.is_finite() || v < lo || v > hi {
        return Err((
            key,
            format!("= {v} is outside the allowed range [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

/// Range and consistency checks of every key.
pub fn validate(c: &Config) -> Check {
    let k = &c.kick;
    range("kick.ball", k.ball[0], -1.0, 1.0)?;
    range("kick.ball", k.ball[1], -1.0, 1.0)?;
    range(
        "kick.direction",
        k.direction,
        -std::f64::consts::PI,
        std::f64::consts::PI,
    )?;
    range("kick.speed", k.speed, 0.01, 10.0)?;
    let s = &c.sim;
    range("sim.physics_hz", s.physics_hz as f64, 30.0, 2000.0)?;
    range("sim.control_hz", s.control_hz as f64, 1.0, 500.0)?;
    if s.physics_hz % s.control_hz != 0 {
        return Err((
            "sim.physics_hz",
            format!(
                "= {} must be a multiple of sim.control_hz = {}",
                s.physics_hz, s.control_hz
            ),
        ));
    }
    range("sim.horizon_s", s.horizon_s, 0.1, 60.0)?;
    range(
        "sim.solver_iterations",
        s.solver_iterations as f64,
        1.0,
        100.0,
    )?;
    range("sim.ls_iterations", s.ls_iterations as f64, 1.0, 100.0)?;

    range(
        "sim.mujoco_iterations",
        s.mujoco_iterations as f64,
        1.0,
        1000.0,
    )?;
    range(
        "sim.mujoco_ls_iterations",
        s.mujoco_ls_iterations as f64,
        1.0,
        1000.0,
    )?;
    range("sim.mujoco_tolerance", s.mujoco_tolerance, 0.0, 1e-2)?;
    let e = &c.env;

    range("env.obs_clip", e.obs_clip, 0.0, 1e6)?;
    range("env.push_force", e.push_force, 0.0, 500.0)?;

    match &e.residual_scale {
        ResidualScale::All(v) => range("env.residual_scale", *v, 1e-3, 3.2)?,
        ResidualScale::PerJoint(v) => {
            if v.len() != 12 {
                return Err((
                    "env.residual_scale",
                    format!(
                        "has {} values; give one number or 12 (one per leg joint)",
                        v.len()
                    ),
                ));
            }
            for x in v {
                range("env.residual_scale", *x, 1e-3, 3.2)?;
            }
        }
    }
    let ca = &c.cartesian;
    for (ck, centre, hk, half) in [
        (
            "cartesian.left_centre",
            &ca.left_centre,
            "cartesian.left_half_extent",
            &ca.left_half_extent,
        ),
        (
            "cartesian.right_centre",
            &ca.right_centre,
            "cartesian.right_half_extent",
            &ca.right_half_extent,
        ),
    ] {
        // Sole positions in base_link: the leg reaches about 0.45 m; anything past 1 m is a typo.
        for v in centre {
            range(ck, *v, -1.0, 1.0)?;
        }
        for v in half {
            range(hk, *v, 0.001, 0.5)?;
        }
    }
    // Beyond 90 deg the pitch of R = Rz Ry Rx is not unique (a pose would have two actions).
    range("cartesian.angle_range_deg", ca.angle_range_deg, 0.1, 89.0)?;
    let r = &c.reward;
    for (key, v) in [
        ("reward.imitation_weight", r.imitation_weight),
        ("reward.task_weight", r.task_weight),
        ("reward.root_weight", r.root_weight),
        ("reward.end_effector_weight", r.end_effector_weight),
        ("reward.joint_pos_weight", r.joint_pos_weight),
        ("reward.joint_vel_weight", r.joint_vel_weight),
    ] {
        range(key, v, 0.0, 10.0)?;
    }
    for (key, v) in [
        ("reward.root_factor", r.root_factor),
        ("reward.end_effector_factor", r.end_effector_factor),
        ("reward.joint_pos_factor", r.joint_pos_factor),
        ("reward.joint_vel_factor", r.joint_vel_factor),
        ("reward.ball_velocity_factor", r.ball_velocity_factor),
    ] {
        range(key, v, 0.0, 1e4)?;
    }
    range("reward.ball_window_s", r.ball_window_s, 0.0, 10.0)?;
    range(
        "reward.direction_sigma_deg",
        r.direction_sigma_deg,
        0.5,
        90.0,
    )?;
    range("reward.lateral_weight", r.lateral_weight, 0.0, 100.0)?;
    range(
        "reward.swing_imitation_scale",
        r.swing_imitation_scale,
        0.0,
        10.0,
    )?;
    range("reward.swing_start_s", r.swing_start_s, -5.0, 5.0)?;
    range("reward.swing_end_s", r.swing_end_s, r.swing_start_s, 5.0)?;
    let p = &c.ppo;
    range("ppo.num_timesteps", p.num_timesteps as f64, 1.0, 1e12)?;
    range("ppo.num_envs", p.num_envs as f64, 1.0, 1e6)?;
    range("ppo.unroll_length", p.unroll_length as f64, 1.0, 1e4)?;
    range("ppo.batch_size", p.batch_size as f64, 1.0, 1e6)?;
    range("ppo.num_minibatches", p.num_minibatches as f64, 1.0, 1e5)?;
    range(
        "ppo.num_updates_per_batch",
        p.num_updates_per_batch as f64,
        1.0,
        1e3,
    )?;
    if (p.batch_size as u64 * p.num_minibatches as u64) % p.num_envs as u64 != 0 {
        return Err((
            "ppo.num_envs",
            format!(
                "= {} must divide ppo.batch_size * ppo.num_minibatches = {}",
                p.num_envs,
                p.batch_size * p.num_minibatches
            ),
        ));
    }
    range("ppo.learning_rate", p.learning_rate, 1e-8, 1.0)?;
    range("ppo.desired_kl", p.desired_kl, 1e-6, 10.0)?;
    if p.learning_rate_schedule == LrSchedule::AdaptiveKl
        && !(1e-5..=1e-2).contains(&p.learning_rate)
    {
        // brax keeps the adapted rate in [1e-5, 1e-2]; a start outside is clipped at the first update.
        return Err((
            "ppo.learning_rate",
            format!(
                "= {} must lie in [1e-5, 1e-2] with learning_rate_schedule = \"adaptive_kl\" (the schedule's bounds)",
                p.learning_rate
            ),
        ));
    }
    range("ppo.discounting", p.discounting, 0.0, 1.0)?;
    range("ppo.gae_lambda", p.gae_lambda, 0.0, 1.0)?;
    range("ppo.clipping_epsilon", p.clipping_epsilon, 1e-4, 1.0)?;
    range("ppo.entropy_cost", p.entropy_cost, 0.0, 1.0)?;
    range("ppo.vf_loss_coefficient", p.vf_loss_coefficient, 0.0, 100.0)?;
    range("ppo.max_grad_norm", p.max_grad_norm, 0.0, 1e6)?;
    range("ppo.action_std", p.action_std, 1e-4, 10.0)?;
    if p.std == StdMode::Learned {
        // The learned std is kept in [1e-3, 1] (jax_env/policy/networks.py): it must start inside.
        range("ppo.action_std", p.action_std, 1e-3, 1.0)?;
    }
    range("ppo.reward_scaling", p.reward_scaling, 1e-6, 1e6)?;
    for (key, layers) in [
        ("ppo.policy_hidden", &p.policy_hidden),
        ("ppo.value_hidden", &p.value_hidden),
    ] {
        if layers.is_empty() || layers.len() > 8 || layers.iter().any(|&n| n == 0 || n > 8192) {
            return Err((
                key,
                format!("= {layers:?} must list 1 to 8 layer sizes in [1, 8192]"),
            ));
        }
    }
    let t = &c.train;
    range("train.num_evals", t.num_evals as f64, 1.0, 10_000.0)?;
    range("train.num_eval_envs", t.num_eval_envs as f64, 1.0, 1e6)?;
    range(
        "train.checkpoint_every",
        t.checkpoint_every as f64,
        1.0,
        10_000.0,
    )?;
    let pe = &c.perturb;
    range("perturb.ball_offset_m", pe.ball_offset_m, 0.0, 0.1)?;
    range("perturb.obs_noise", pe.obs_noise, 0.0, 1.0)?;
    range("perturb.latency", pe.latency, 0.0, 1.0)?;
    range("perturb.push_force", pe.push_force, 0.0, 500.0)?;
    range("perturb.friction_scale", pe.friction_scale, 0.0, 0.9)?;
    range("perturb.mass_scale", pe.mass_scale, 0.0, 0.9)?;
    range("perturb.kp_scale", pe.kp_scale, 0.0, 0.9)?;
    Ok(())
}

/// Resolve a project-relative path: as given if it exists, else under the project root.
pub fn project_path(p: &str) -> PathBuf {
    let path = PathBuf::from(p);
    if path.is_absolute() || path.exists() {
        return path;
    }
    crate::paths::project_root().join(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_observations_accepted_are_the_states_of_the_contract_table() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/observations.toml");
        let table: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
        let mut states: Vec<&str> = table["states"]
            .as_table()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut ours = Observation::NAMES.to_vec();
        states.sort();
        ours.sort();
        assert_eq!(ours, states);
        for name in ["phase+angular_velocity", "phase"] {
            let mut b = ConfigBuilder::new();
            b.set_arg(&format!("env.observation={name}")).unwrap();
            let e = b.build().unwrap_err();
            assert!(e.to_string().contains("env.observation"), "{e}");
        }
    }

    #[test]
    fn defaults_are_valid() {
        let r = ConfigBuilder::new().build().unwrap();
        assert_eq!(r.config.sim.physics_hz, 240);
        assert_eq!(r.config.env.observation, Observation::Phase);
    }

    #[test]
    fn set_overrides_and_checks() {
        let mut b = ConfigBuilder::new();
        b.set_arg("ppo.num_envs=4")
            .unwrap()
            .set_arg("env.observation=GyroState")
            .unwrap();
        b.set_arg("reward.root_factor=3").unwrap();
        let r = b.build().unwrap();
        assert_eq!(r.config.ppo.num_envs, 4);
        assert_eq!(r.config.env.observation, Observation::Gyro);
        assert_eq!(r.config.reward.root_factor, 3.0);
        let e = ConfigBuilder::new().set_arg("ppo.nope=1").unwrap_err();
        assert!(e.to_string().contains("unknown key `ppo.nope`"), "{e}");
        let e = ConfigBuilder::new()
            .set_arg("ppo.num_envs=many")
            .unwrap_err();
        assert!(
            e.to_string().contains("is a string, expected an integer"),
            "{e}"
        );
    }

    #[test]
    fn range_errors_name_source_and_key() {
        let mut b = ConfigBuilder::new();
        b.layer_str("[ppo]\nlearning_rate = 5.0\n", "my.toml")
            .unwrap();
        let e = b.build().unwrap_err();
        assert_eq!(e.source_name, "my.toml");
        assert!(
            e.message
                .contains("`ppo.learning_rate` = 5 is outside the allowed range"),
            "{e}"
        );
    }

    #[test]
    fn training_pushes_are_checked() {
        let build = |toml: &str| {
            let mut b = ConfigBuilder::new();
            b.layer_str(toml, "s.toml").unwrap();
            b.build()
        };
        let c = build("[env]\npush_force = 30.0\npush_mode = \"thesis\"\n").unwrap();
        assert_eq!(
            (c.config.env.push_force, c.config.env.push_mode.as_str()),
            (30.0, "thesis")
        );
        let e = build("[env]\npush_force = -1.0\n").unwrap_err();
        assert!(e.message.contains("`env.push_force`"), "{e}");
        let e = build("[env]\npush_mode = \"once\"\n").unwrap_err();
        assert!(e.message.contains("`env.push_mode`"), "{e}");
    }

    #[test]
    fn learning_rate_schedule_is_checked() {
        let build = |toml: &str| {
            let mut b = ConfigBuilder::new();
            b.layer_str(toml, "s.toml").unwrap();
            b.build()
        };
        let c =
            build("[ppo]\nlearning_rate_schedule = \"adaptive_kl\"\ndesired_kl = 0.02\n").unwrap();
        assert_eq!(c.config.ppo.learning_rate_schedule, LrSchedule::AdaptiveKl);
        assert_eq!(c.config.ppo.desired_kl, 0.02);
        let e = build("[ppo]\nlearning_rate_schedule = \"cosine\"\n").unwrap_err();
        assert!(e.message.contains("`ppo.learning_rate_schedule`"), "{e}");
        let e = build("[ppo]\nlearning_rate_schedule = \"adaptive_kl\"\nlearning_rate = 0.05\n")
            .unwrap_err();
        assert!(e.message.contains("must lie in [1e-5, 1e-2]"), "{e}");
        let e = build("[ppo]\ndesired_kl = 0.0\n").unwrap_err();
        assert!(e.message.contains("`ppo.desired_kl`"), "{e}");
    }

    #[test]
    fn keys_added_later_leave_the_digest_of_older_configs_alone() {
        let build = |toml: &str| {
            let mut b = ConfigBuilder::new();
            b.layer_str(toml, "s.toml").unwrap();
            b.build().unwrap()
        };
        let c = build("");
        // Each fragment is in the JSON once the ones before it are gone (a key added inside a
        // section that was itself added later comes first).
        let mut json = c.to_json();
        for f in ADDED_LATER {
            assert!(json.contains(f), "{f} not in {json}");
            json = json.replacen(f, "", 1);
        }
        let json = c.to_json();
        // The digest a config had before the keys existed.
        let mut old = json.clone();
        for f in ADDED_LATER {
            old = old.replace(f, "");
        }
        assert_eq!(c.digest(), format!("{:x}", Sha256::digest(old.as_bytes())));
        // Set away from their defaults they count.
        let kl = build("[ppo]\nlearning_rate_schedule = \"adaptive_kl\"\n");
        let target = build("[ppo]\ndesired_kl = 0.02\n");
        assert_ne!(kl.digest(), c.digest());
        assert_ne!(target.digest(), c.digest());
        assert_ne!(kl.digest(), target.digest());
        let push = build("[env]\npush_force = 30.0\n");
        let thesis = build("[env]\npush_mode = \"thesis\"\n");
        assert_ne!(push.digest(), c.digest());
        assert_ne!(thesis.digest(), c.digest());
        assert_ne!(push.digest(), thesis.digest());
    }
}
