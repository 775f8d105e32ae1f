//! The project's MuJoCo scene in MuJoCo C: loading, the settings of a run, the addresses the loop
//! reads and writes, and the robot's sensors.

use std::path::{Path, PathBuf};

use kick_engine::joints::{LEG_JOINTS, N_LEG, UPPER_BODY_TARGETS};
use kick_engine::reference::ReferenceTrajectory;
use kick_policy::{CLEATS, NUM_CLEATS};
use mujoco_rs::prelude::*;

use crate::error::SimError;

/// The MuJoCo release this crate is built for (mujoco-rs 7.0.0+mj-3.17.0, the pinned wheel's).
pub const MUJOCO_VERSION: &str = "3.17.0";

/// Names in the scene written by `jax_env.env.scene` (kept in step with it by the scene test there).
const ROOT_BODY: &str = "base_link";
const BALL_JOINT: &str = "ball";
const HEAD_SITE: &str = "head";
const GYRO: &str = "imu_gyro";
const ORIENTATION: &str = "imu_quat";

/// MuJoCo's friction cone (`sim.friction_cone`): the pyramid MuJoCo uses by default, or the exact
/// elliptic cone (a ball that slides while it spins keeps its direction).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrictionCone {
    /// MuJoCo's default, `mjCONE_PYRAMIDAL`.
    #[default]
    Pyramidal,
    /// `mjCONE_ELLIPTIC`.
    Elliptic,
}

impl FrictionCone {
    /// The config's name of the cone.
    pub fn as_str(self) -> &'static str {
        match self {
            FrictionCone::Pyramidal => "pyramidal",
            FrictionCone::Elliptic => "elliptic",
        }
    }

    /// The config's name: "pyramidal" or "elliptic".
    pub fn parse(name: &str) -> Result<FrictionCone, SimError> {
        match name {
            "pyramidal" => Ok(FrictionCone::Pyramidal),
            "elliptic" => Ok(FrictionCone::Elliptic),
            other => Err(SimError::Setting(format!(
                "friction cone {other:?} is not \"pyramidal\" or \"elliptic\""
            ))),
        }
    }
}

/// The physics and control settings of a run: the policy's `[sim]` section unless overridden.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// Physics rate [Hz] (MuJoCo timestep 1 / physics_hz).
    pub physics_hz: f64,
    /// Control rate [Hz]; physics_hz must be a multiple of it.
    pub control_hz: f64,
    /// Newton solver iterations (MJX training uses 3; MuJoCo's default is 100).
    pub solver_iterations: i32,
    /// Line-search iterations (training 5; MuJoCo's default 50).
    pub ls_iterations: i32,
    /// Factor on the 12 leg servos' position gain kp (1 = the scene's; jax_env.env.scene explains it).
    pub leg_gain_scale: f64,
    /// The friction cone (the scene file's own is pyramidal).
    pub friction_cone: FrictionCone,
}

impl SimSettings {
    /// Physics steps per control step.
    pub fn substeps(&self) -> Result<usize, SimError> {
        let ratio = self.physics_hz / self.control_hz;
        if !(self.physics_hz > 0.0 && self.control_hz > 0.0)
            || (ratio - ratio.round()).abs() > 1e-9
            || ratio.round() < 1.0
        {
            return Err(SimError::Setting(format!(
                "physics_hz ({}) must be a positive multiple of control_hz ({})",
                self.physics_hz, self.control_hz
            )));
        }
        Ok(ratio.round() as usize)
    }

    fn check(&self) -> Result<usize, SimError> {
        if self.solver_iterations < 1 || self.ls_iterations < 1 {
            return Err(SimError::Setting(format!(
                "solver iterations ({}) and line-search iterations ({}) must be >= 1",
                self.solver_iterations, self.ls_iterations
            )));
        }
        if !(self.leg_gain_scale.is_finite() && self.leg_gain_scale > 0.0) {
            return Err(SimError::Setting(format!(
                "the leg servo gain scale must be > 0, got {}",
                self.leg_gain_scale
            )));
        }
        self.substeps()
    }
}

/// Raw sensor values of the current state, as the robot's hardware reports them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// IMU orientation (w, x, y, z) in the world.
    pub orientation: [f64; 4],
    /// IMU angular velocity in the trunk frame [rad/s].
    pub gyro: [f64; 3],
    /// Leg joint encoders [rad], `kick_engine::joints::LEG_JOINTS` order.
    pub joints: [f64; N_LEG],
    /// Cleat normal forces [N] (>= 0), `kick_policy::CLEATS` order.
    pub cleats: [f64; NUM_CLEATS],
}

/// The scene loaded in MuJoCo C with the addresses the kick loop uses.
pub struct Scene {
    pub(crate) data: MjData<Box<MjModel>>,
    pub(crate) settings: SimSettings,
    pub(crate) substeps: usize,
    leg_qadr: [usize; N_LEG],
    leg_act: [usize; N_LEG],
    fixed: Vec<(usize, usize, f64)>,
    ball_qadr: usize,
    pub(crate) root_body: usize,
    head_site: usize,
    gyro_adr: usize,
    quat_adr: usize,
    cleat_adr: [usize; NUM_CLEATS],
}

/// The version string of the MuJoCo library loaded at run time (mj_versionString).
pub fn linked_version() -> String {
    // SAFETY: MuJoCo returns a pointer to a static NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(mujoco_rs::mujoco_c::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}

fn id(m: &MjModel, kind: MjtObjBase, label: &'static str, name: &str) -> Result<usize, SimError> {
    m.name_to_id(kind, name).ok_or_else(|| SimError::Missing {
        kind: label,
        name: name.to_string(),
    })
}

impl Scene {
    /// `assets/wolfgang/scene.xml` of this repository.
    pub fn default_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/wolfgang/scene.xml")
    }

    /// Loads the MJCF scene and applies `settings` (timestep, solver iterations, leg gains).
    pub fn load(path: &Path, settings: SimSettings) -> Result<Scene, SimError> {
        let substeps = settings.check()?;
        let version = linked_version();
        if version != MUJOCO_VERSION {
            return Err(SimError::Setting(format!(
                "the linked MuJoCo library is {version}, kick_sim is built for {MUJOCO_VERSION}: run \
                 `orchestrator setup` with the pinned environment and rebuild"
            )));
        }
        if !path.is_file() {
            return Err(SimError::Load {
                path: path.display().to_string(),
                message: "no such file".into(),
            });
        }
        let mut model = MjModel::from_xml(path).map_err(|e| SimError::Load {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let joint = |m: &MjModel, n: &str| id(m, MjtObjBase::mjOBJ_JOINT, "joint", n);
        let act = |m: &MjModel, n: &str| id(m, MjtObjBase::mjOBJ_ACTUATOR, "actuator", n);
        let sensor = |m: &MjModel, n: &str| id(m, MjtObjBase::mjOBJ_SENSOR, "sensor", n);
        let mut leg_qadr = [0; N_LEG];
        let mut leg_act = [0; N_LEG];
        for (k, name) in LEG_JOINTS.iter().enumerate() {
            leg_qadr[k] = model.jnt_qposadr()[joint(&model, name)?] as usize;
            leg_act[k] = act(&model, name)?;
        }
        let mut fixed = Vec::with_capacity(UPPER_BODY_TARGETS.len());
        for (name, q) in UPPER_BODY_TARGETS {
            fixed.push((
                model.jnt_qposadr()[joint(&model, name)?] as usize,
                act(&model, name)?,
                q,
            ));
        }
        let ball_qadr = model.jnt_qposadr()[joint(&model, BALL_JOINT)?] as usize;
        let root_body = id(&model, MjtObjBase::mjOBJ_BODY, "body", ROOT_BODY)?;
        let head_site = id(&model, MjtObjBase::mjOBJ_SITE, "site", HEAD_SITE)?;
        let gyro_adr = model.sensor_adr()[sensor(&model, GYRO)?] as usize;
        let quat_adr = model.sensor_adr()[sensor(&model, ORIENTATION)?] as usize;
        let mut cleat_adr = [0; NUM_CLEATS];
        for (k, c) in CLEATS.iter().enumerate() {
            cleat_adr[k] = model.sensor_adr()
                [sensor(&model, &format!("{}_force", c.to_lowercase()))?]
                as usize;
        }
        let opt = model.opt_mut();
        opt.timestep = 1.0 / settings.physics_hz;
        opt.iterations = settings.solver_iterations;
        opt.ls_iterations = settings.ls_iterations;
        opt.cone = match settings.friction_cone {
            FrictionCone::Pyramidal => MjtCone::mjCONE_PYRAMIDAL,
            FrictionCone::Elliptic => MjtCone::mjCONE_ELLIPTIC,
        } as i32;
        if settings.leg_gain_scale != 1.0 {
            // Position servo: force = kp (ctrl - q), i.e. gainprm[0] = kp and biasprm[1] = -kp.
            // SAFETY: plain numbers of the model, written before any MjData exists.
            unsafe {
                for &a in &leg_act {
                    model.actuator_gainprm_mut()[a][0] *= settings.leg_gain_scale;
                    model.actuator_biasprm_mut()[a][1] *= settings.leg_gain_scale;
                }
            }
        }
        Ok(Scene {
            data: MjData::new(Box::new(model)),
            settings,
            substeps,
            leg_qadr,
            leg_act,
            fixed,
            ball_qadr,
            root_body,
            head_site,
            gyro_adr,
            quat_adr,
            cleat_adr,
        })
    }

    /// The settings the scene runs with.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// Physics steps per control step.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Number of position coordinates.
    pub fn nq(&self) -> usize {
        self.data.model().nq() as usize
    }

    /// Number of degrees of freedom.
    pub fn nv(&self) -> usize {
        self.data.model().nv() as usize
    }

    /// Puts robot and ball where an episode from kick time 0 starts, as the env's reset does: trunk
    /// and leg joints on the reference's first sample, arms and head on their fixed targets, the ball
    /// at rest at the reference's ball start, every servo commanding that pose; then mj_forward.
    pub fn reset(&mut self, reference: &ReferenceTrajectory) {
        self.data.reset();
        let trunk = reference.trunk[0];
        let q0 = reference.joint_pos[0];
        let (t, r) = (trunk.translation.vector, trunk.rotation);
        let ball = reference.ball_start;
        {
            let qpos = self.data.qpos_mut();
            qpos[0..3].copy_from_slice(&[t.x, t.y, t.z]);
            qpos[3..7].copy_from_slice(&[r.w, r.i, r.j, r.k]);
            for k in 0..N_LEG {
                qpos[self.leg_qadr[k]] = q0[k];
            }
            for &(qa, _, q) in &self.fixed {
                qpos[qa] = q;
            }
            let b = self.ball_qadr;
            qpos[b..b + 7].copy_from_slice(&[ball.x, ball.y, ball.z, 1.0, 0.0, 0.0, 0.0]);
        }
        self.data.qvel_mut().fill(0.0);
        for &(_, a, q) in &self.fixed {
            self.data.ctrl_mut()[a] = q;
        }
        self.set_leg_targets(&q0);
        self.data.forward();
    }

    /// Commands the 12 leg servos ([`LEG_JOINTS`] order) [rad].
    pub fn set_leg_targets(&mut self, q: &[f64; N_LEG]) {
        let ctrl = self.data.ctrl_mut();
        for k in 0..N_LEG {
            ctrl[self.leg_act[k]] = q[k];
        }
    }

    /// One physics step (mj_step).
    pub fn step(&mut self) {
        self.data.step();
    }

    /// Recomputes the derived quantities and the sensors of the current state (mj_forward; the next
    /// mj_step is unaffected).
    pub fn forward(&mut self) {
        self.data.forward();
    }

    /// The cleat force sensors as of the last mj_step (computed on that step's pre-integration state,
    /// as the env's pressure reads the constraint solve of each substep) or mj_forward.
    pub fn cleat_forces(&self) -> [f64; NUM_CLEATS] {
        let s = self.data.sensordata();
        std::array::from_fn(|k| s[self.cleat_adr[k]].max(0.0))
    }

    /// Every sensor of the current state (call [`Scene::forward`] after stepping).
    pub fn sensors(&self) -> Sensors {
        let s = self.data.sensordata();
        let q = self.data.qpos();
        Sensors {
            orientation: std::array::from_fn(|k| s[self.quat_adr + k]),
            gyro: std::array::from_fn(|k| s[self.gyro_adr + k]),
            joints: std::array::from_fn(|k| q[self.leg_qadr[k]]),
            cleats: self.cleat_forces(),
        }
    }

    /// Position coordinates of the current state.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Velocities of the current state.
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    /// Simulation time [s].
    pub fn time(&self) -> f64 {
        self.data.time()
    }

    /// The ball's centre (x, y, z) [m].
    pub fn ball(&self) -> [f64; 3] {
        let q = self.data.qpos();
        [
            q[self.ball_qadr],
            q[self.ball_qadr + 1],
            q[self.ball_qadr + 2],
        ]
    }

    /// The head site's height [m] (the fall test's head criterion).
    pub fn head_height(&self) -> f64 {
        self.data.site_xpos()[self.head_site][2]
    }

    /// The trunk's horizontal push force: sets xfrc_applied of the trunk body (world frame) [N].
    pub fn set_trunk_force(&mut self, f: [f64; 3]) {
        let b = self.root_body;
        let x = self.data.xfrc_applied_mut();
        x[b] = [f[0], f[1], f[2], 0.0, 0.0, 0.0];
    }

    /// The cleats' positions (x, y) in their foot's sole frame [m], [`CLEATS`] order (the scene's
    /// cleat and sole sites; both are fixed to the foot).
    pub fn cleat_positions(&mut self) -> Result<[[f64; 2]; NUM_CLEATS], SimError> {
        self.data.forward();
        let m = self.data.model();
        let site = |n: &str| id(m, MjtObjBase::mjOBJ_SITE, "site", n);
        let mut out = [[0.0; 2]; NUM_CLEATS];
        for (k, c) in CLEATS.iter().enumerate() {
            let b = c.as_bytes();
            let foot = if b[0] == b'L' { "l" } else { "r" };
            let name = format!(
                "{foot}_cleat_{}_{}",
                if b[1] == b'L' { "l" } else { "r" },
                if b[2] == b'B' { "back" } else { "front" }
            );
            let (s, sole) = (site(&name)?, site(&format!("{foot}_sole"))?);
            let (p, o) = (self.data.site_xpos()[s], self.data.site_xpos()[sole]);
            let r = self.data.site_xmat()[sole]; // row-major: columns are the sole's axes
            let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
            out[k] = [
                r[0] * d[0] + r[3] * d[1] + r[6] * d[2],
                r[1] * d[0] + r[4] * d[1] + r[7] * d[2],
            ];
        }
        Ok(out)
    }

    /// Whether MuJoCo warned of a diverging simulation (bad qpos, qvel or qacc; it then resets the
    /// state to qpos0, which is finite, so the warnings are what shows it).
    pub(crate) fn diverged(&self) -> bool {
        use mujoco_rs::mujoco_c::mjtWarning;
        let w = &self.data.ffi().warning;
        [
            mjtWarning::mjWARN_BADQACC,
            mjtWarning::mjWARN_BADQPOS,
            mjtWarning::mjWARN_BADQVEL,
        ]
        .iter()
        .any(|k| w[*k as usize].number > 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> SimSettings {
        SimSettings {
            physics_hz: 240.0,
            control_hz: 30.0,
            solver_iterations: 3,
            ls_iterations: 5,
            leg_gain_scale: 1.0,
            friction_cone: FrictionCone::Pyramidal,
        }
    }

    #[test]
    fn settings_are_checked() {
        assert_eq!(settings().substeps().unwrap(), 8);
        let bad = [
            SimSettings {
                control_hz: 70.0,
                ..settings()
            },
            SimSettings {
                solver_iterations: 0,
                ..settings()
            },
            SimSettings {
                leg_gain_scale: -1.0,
                ..settings()
            },
        ];
        for s in bad {
            assert!(Scene::load(&Scene::default_path(), s).is_err(), "{s:?}");
        }
    }

    #[test]
    fn the_scene_loads_with_the_settings_and_its_sensors_read_the_state() {
        let mut scene = Scene::load(
            &Scene::default_path(),
            SimSettings {
                leg_gain_scale: 2.0,
                ..settings()
            },
        )
        .unwrap();
        let m = scene.data.model();
        assert!((m.opt().timestep - 1.0 / 240.0).abs() < 1e-15);
        assert_eq!((m.opt().iterations, m.opt().ls_iterations), (3, 5));
        assert_eq!(m.opt().cone, MjtCone::mjCONE_PYRAMIDAL as i32);
        let elliptic = Scene::load(
            &Scene::default_path(),
            SimSettings {
                friction_cone: FrictionCone::parse("elliptic").unwrap(),
                ..settings()
            },
        )
        .unwrap();
        assert_eq!(
            elliptic.data.model().opt().cone,
            MjtCone::mjCONE_ELLIPTIC as i32
        );
        assert!(FrictionCone::parse("round").is_err());
        // kp 100 doubled on the legs, the arms' 25.5 untouched.
        let knee = m.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, "LKnee").unwrap();
        let elbow = m.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, "LElbow").unwrap();
        assert!((m.actuator_gainprm()[knee][0] - 200.0).abs() < 1e-9);
        assert!((m.actuator_biasprm()[knee][1] + 200.0).abs() < 1e-9);
        assert!((m.actuator_gainprm()[elbow][0] - 25.5).abs() < 1e-9);
        let r = kick_engine::reference::ReferenceTrajectory::read_safetensors(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../policies/residual-kick-quick/reference/reference.safetensors"),
        )
        .unwrap();
        scene.reset(&r);
        let s = scene.sensors();
        // The IMU reads the trunk's pose (its frame has no rotation against the trunk), the encoders
        // the reference's first sample, and the standing robot's weight is on the cleats.
        for k in 0..4 {
            assert!((s.orientation[k] - scene.qpos()[3 + k]).abs() < 1e-9);
        }
        assert_eq!(s.joints, r.joint_pos[0]);
        // The reset pose barely touches the floor; after a settling tenth of a second the weight
        // (about 50 N) is on the cleats.
        for _ in 0..24 {
            scene.step();
        }
        scene.forward();
        let weight: f64 = scene.sensors().cleats.iter().sum();
        assert!(weight > 20.0, "cleat forces {:?}", scene.sensors().cleats);
    }
}
