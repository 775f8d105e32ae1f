//! Reference trajectories: the planned kick sampled at a fixed rate, with IK joint targets, their
//! velocities and the resulting trunk and sole poses, plus the versioned file format
//! (`deepkick.reference` v1, docs/contracts.md) shared with the Python trainer.

use crate::atomic::write_atomic;
use crate::engine::{plan, KickGoal, KickPlan, Phase};
use crate::error::{Error, Result};
use crate::geometry::wxyz;
use crate::ik::LegIk;
use crate::joints::{Side, LEG_JOINTS, N_LEG};
use crate::model::RobotModel;
use crate::params::KickParams;
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use safetensors::{tensor::TensorView, Dtype, SafeTensors};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// File format name written into the metadata.
pub const FORMAT: &str = "deepkick.reference";
/// Current format version.
pub const VERSION: u32 = 1;
/// Ball radius of the project's scene [m] (0.14 m ball).
pub const BALL_RADIUS: f64 = 0.07;
/// Step of the central differences of the goal poses for joint velocities [s].
const VEL_STEP: f64 = 1e-3;

/// How to sample the kick.
#[derive(Debug, Clone)]
pub struct SamplingOptions {
    /// Samples per second (30 = the policy rate; 240 = the physics rate).
    pub rate_hz: f64,
    /// Start joint state (12 leg joints, canonical order).
    pub start: [f64; N_LEG],
}

impl Default for SamplingOptions {
    fn default() -> Self {
        SamplingOptions {
            rate_hz: 30.0,
            start: crate::joints::WALKREADY,
        }
    }
}

/// Descriptive metadata of a trajectory (the JSON header of the file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceMeta {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// Sampling rate [Hz].
    pub rate_hz: f64,
    /// Kick duration [s].
    pub duration: f64,
    /// Middle of the KICK phase [s].
    pub t_kick: f64,
    /// Cumulative phase end times [s].
    pub phase_ends: [f64; 7],
    /// Kicking foot.
    pub kicking_side: Side,
    /// Joint order of every 12-column array.
    pub joint_order: Vec<String>,
    /// The engine parameters used.
    pub kick_params: KickParams,
    /// The goal.
    pub goal: KickGoal,
    /// Start joint state.
    pub walkready: [f64; N_LEG],
    /// Worst IK residual over all samples ([m], [rad]).
    pub max_ik_residual: [f64; 2],
    /// Windup point in the world (support-sole) frame.
    pub windup: [f64; 3],
    /// sha256 of the URDF the IK used.
    pub urdf_digest: String,
}

/// A sampled reference kick. World frame = the support sole at the start of the kick.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTrajectory {
    /// Metadata (rates, timing, parameters, goal).
    pub meta: ReferenceMeta,
    /// Sample times [s].
    pub time: Vec<f64>,
    /// Progress in [0, 1].
    pub progress: Vec<f64>,
    /// Phase of each sample.
    pub phase: Vec<Phase>,
    /// Leg joint targets [rad].
    pub joint_pos: Vec<[f64; N_LEG]>,
    /// Leg joint velocities [rad/s].
    pub joint_vel: Vec<[f64; N_LEG]>,
    /// base_link pose.
    pub trunk: Vec<Isometry3<f64>>,
    /// Left sole pose.
    pub left_sole: Vec<Isometry3<f64>>,
    /// Right sole pose.
    pub right_sole: Vec<Isometry3<f64>>,
    /// Ball centre at rest before the kick.
    pub ball_start: Point3<f64>,
}

/// Both legs' IK, seeded along the trajectory.
struct Solver {
    left: LegIk,
    right: LegIk,
}

impl Solver {
    fn new(model: &RobotModel) -> Result<Self> {
        Ok(Solver {
            left: LegIk::new(model.leg_chain(Side::Left)?),
            right: LegIk::new(model.leg_chain(Side::Right)?),
        })
    }

    /// Sole goals of both legs in base_link at kick time `t` (trunk sampled at `t_trunk`).
    fn goals(plan: &KickPlan, t: f64, t_trunk: f64) -> [Isometry3<f64>; 2] {
        let trunk = plan.trunk(t_trunk);
        let support_goal = trunk.inverse();
        let flying_goal = trunk.inverse() * plan.flying_foot(t);
        match plan.side {
            Side::Left => [flying_goal, support_goal],
            Side::Right => [support_goal, flying_goal],
        }
    }

    /// Joint angles and velocities at time `t`, and the IK residual. Velocities come from the
    /// leg Jacobian applied to the goal's twist (central differences of the splines), which is
    /// exact up to the spline differencing and needs no extra IK solve.
    fn solve(
        &self,
        plan: &KickPlan,
        t: f64,
        lag: f64,
        seed: Option<&[f64; N_LEG]>,
    ) -> Result<([f64; N_LEG], [f64; N_LEG], [f64; 2])> {
        let d = plan.duration();
        let goals = Self::goals(plan, t, (t + lag).min(d));
        let (ta, tb) = ((t - VEL_STEP).max(0.0), (t + VEL_STEP).min(d));
        let before = Self::goals(plan, ta, (ta + lag).min(d));
        let after = Self::goals(plan, tb, (tb + lag).min(d));
        let mut q = [0.0; N_LEG];
        let mut qd = [0.0; N_LEG];
        let mut res = [0.0f64; 2];
        for (leg, ik) in [&self.left, &self.right].into_iter().enumerate() {
            let off = ik.side().offset();
            let s: Option<[f64; 6]> = seed.map(|s| std::array::from_fn(|k| s[off + k]));
            let sol = ik
                .solve(&goals[leg], s.as_ref())
                .map_err(|source| Error::Unreachable {
                    time: t,
                    phase: plan.phase_at(t).name(),
                    leg: ik.side().name(),
                    source,
                })?;
            q[off..off + 6].copy_from_slice(&sol.q);
            res[0] = res[0].max(sol.position_error);
            res[1] = res[1].max(sol.rotation_error);
            let h = tb - ta;
            let lin = (after[leg].translation.vector - before[leg].translation.vector) / h;
            let ang =
                crate::geometry::rotation_error(&before[leg].rotation, &after[leg].rotation) / h;
            let twist = nalgebra::Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z);
            let (_, jac) = ik.chain().fk_jacobian(&sol.q);
            let v = jac
                .lu()
                .solve(&twist)
                .unwrap_or_else(nalgebra::Vector6::zeros);
            qd[off..off + 6].copy_from_slice(v.as_slice());
        }
        Ok((q, qd, res))
    }
}

/// Plan the kick and sample it.
pub fn generate(
    model: &RobotModel,
    params: &KickParams,
    goal: &KickGoal,
    opts: &SamplingOptions,
) -> Result<ReferenceTrajectory> {
    if !(opts.rate_hz.is_finite() && opts.rate_hz >= 1.0 && opts.rate_hz <= 10_000.0) {
        return Err(Error::Goal(format!(
            "sampling rate {} Hz must be in [1, 10000]",
            opts.rate_hz
        )));
    }
    let plan = plan(model, params, goal, &opts.start)?;
    let solver = Solver::new(model)?;
    let duration = plan.duration();
    let dt = 1.0 / opts.rate_hz;
    // Uniform samples k * dt before the end, then one at exactly the end, so that the last sample
    // is the final pose (progress 1).
    let uniform = ((duration - 1e-9) * opts.rate_hz).floor() as usize + 1;
    let n = uniform + 1;
    let lag = if params.quirks.thesis_sample_lag {
        dt
    } else {
        0.0
    };
    let mut traj = ReferenceTrajectory {
        meta: ReferenceMeta {
            format: FORMAT.into(),
            version: VERSION,
            rate_hz: opts.rate_hz,
            duration,
            t_kick: plan.t_kick(),
            phase_ends: plan.phase_ends,
            kicking_side: plan.side,
            joint_order: LEG_JOINTS.iter().map(|s| s.to_string()).collect(),
            kick_params: params.clone(),
            goal: *goal,
            walkready: opts.start,
            max_ik_residual: [0.0, 0.0],
            windup: plan.windup.coords.into(),
            urdf_digest: model.digest().to_string(),
        },
        time: Vec::with_capacity(n),
        progress: Vec::with_capacity(n),
        phase: Vec::with_capacity(n),
        joint_pos: Vec::with_capacity(n),
        joint_vel: Vec::with_capacity(n),
        trunk: Vec::with_capacity(n),
        left_sole: Vec::with_capacity(n),
        right_sole: Vec::with_capacity(n),
        ball_start: Point3::new(plan.ball.x, plan.ball.y, BALL_RADIUS),
    };
    let mut seed: Option<[f64; N_LEG]> = None;
    let mut worst = [0.0f64; 2];
    for k in 0..n {
        let t = if k < uniform { k as f64 * dt } else { duration };
        let (q, qd, res) = solver.solve(&plan, t, lag, seed.as_ref())?;
        worst = [worst[0].max(res[0]), worst[1].max(res[1])];
        let trunk = plan.trunk((t + lag).min(duration));
        let ql: [f64; 6] = std::array::from_fn(|k| q[k]);
        let qr: [f64; 6] = std::array::from_fn(|k| q[6 + k]);
        let progress = if params.quirks.integer_progress {
            (t / duration * 100.0).floor() / 100.0
        } else {
            t / duration
        };
        traj.time.push(t);
        traj.progress.push(progress.clamp(0.0, 1.0));
        traj.phase.push(plan.phase_at(t));
        traj.joint_pos.push(q);
        traj.joint_vel.push(qd);
        traj.left_sole.push(trunk * solver.left.chain().fk(&ql));
        traj.right_sole.push(trunk * solver.right.chain().fk(&qr));
        traj.trunk.push(trunk);
        seed = Some(q);
    }
    traj.meta.max_ik_residual = worst;
    Ok(traj)
}

/// A named array: name, shape, row-major values.
pub type Array = (&'static str, Vec<usize>, Vec<f64>);

fn flat<const N: usize>(rows: &[[f64; N]]) -> Vec<f64> {
    rows.iter().flat_map(|r| r.iter().copied()).collect()
}

fn positions(p: &[Isometry3<f64>]) -> Vec<f64> {
    p.iter()
        .flat_map(|x| x.translation.vector.iter().copied().collect::<Vec<_>>())
        .collect()
}

fn quats(p: &[Isometry3<f64>]) -> Vec<f64> {
    p.iter().flat_map(|x| wxyz(&x.rotation)).collect()
}

impl ReferenceTrajectory {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Kick time t_k [s].
    pub fn t_kick(&self) -> f64 {
        self.meta.t_kick
    }

    /// All arrays of the contract, as (name, shape, values). The single definition used by the
    /// file writer and the Python bridge.
    pub fn arrays(&self) -> Vec<Array> {
        let t = self.len();
        vec![
            ("time", vec![t], self.time.clone()),
            ("progress", vec![t], self.progress.clone()),
            ("joint_pos", vec![t, N_LEG], flat(&self.joint_pos)),
            ("joint_vel", vec![t, N_LEG], flat(&self.joint_vel)),
            ("trunk_pos", vec![t, 3], positions(&self.trunk)),
            ("trunk_quat", vec![t, 4], quats(&self.trunk)),
            ("left_sole_pos", vec![t, 3], positions(&self.left_sole)),
            ("left_sole_quat", vec![t, 4], quats(&self.left_sole)),
            ("right_sole_pos", vec![t, 3], positions(&self.right_sole)),
            ("right_sole_quat", vec![t, 4], quats(&self.right_sole)),
            (
                "ball_start",
                vec![3],
                self.ball_start.coords.iter().copied().collect(),
            ),
        ]
    }

    /// Phase indices (0 = MOVE_TRUNK ... 6 = MOVE_TRUNK_BACK).
    pub fn phase_indices(&self) -> Vec<i32> {
        self.phase.iter().map(|p| *p as i32).collect()
    }

    /// The metadata as JSON.
    pub fn meta_json(&self) -> String {
        serde_json::to_string(&self.meta).expect("metadata serialises")
    }

    /// Serialise to safetensors bytes.
    pub fn to_safetensors(&self) -> Result<Vec<u8>> {
        let arrays = self.arrays();
        let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = arrays
            .into_iter()
            .map(|(n, s, v)| {
                (
                    n.to_string(),
                    s,
                    v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                )
            })
            .collect();
        let phase: Vec<u8> = self
            .phase_indices()
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let mut views: Vec<(String, TensorView)> = Vec::new();
        for (n, s, b) in &bytes {
            views.push((
                n.clone(),
                TensorView::new(Dtype::F64, s.clone(), b).expect("consistent shapes"),
            ));
        }
        views.push((
            "phase".into(),
            TensorView::new(Dtype::I32, vec![self.len()], &phase).expect("consistent shapes"),
        ));
        let meta = HashMap::from([("deepkick".to_string(), self.meta_json())]);
        safetensors::serialize(views, Some(meta)).map_err(|e| Error::ReferenceFile {
            path: "<memory>".into(),
            message: e.to_string(),
        })
    }

    /// Write `reference.safetensors` atomically.
    pub fn write_safetensors(&self, path: &Path) -> Result<()> {
        write_atomic(path, &self.to_safetensors()?)
    }

    /// Read a file written by [`Self::write_safetensors`], validating format, version and shapes.
    pub fn read_safetensors(path: &Path) -> Result<ReferenceTrajectory> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_safetensors(&bytes).map_err(|e| match e {
            Error::ReferenceFile { message, .. } => Error::ReferenceFile {
                path: path.display().to_string(),
                message,
            },
            other => other,
        })
    }

    /// Parse safetensors bytes.
    pub fn from_safetensors(bytes: &[u8]) -> Result<ReferenceTrajectory> {
        let bad = |message: String| Error::ReferenceFile {
            path: "<memory>".into(),
            message,
        };
        let (_, header) = SafeTensors::read_metadata(bytes)
            .map_err(|e| bad(format!("not a safetensors file: {e}")))?;
        let st = SafeTensors::deserialize(bytes)
            .map_err(|e| bad(format!("not a safetensors file: {e}")))?;
        let json = header
            .metadata()
            .as_ref()
            .and_then(|m| m.get("deepkick"))
            .ok_or_else(|| bad("no `deepkick` metadata".into()))?;
        let probe: serde_json::Value =
            serde_json::from_str(json).map_err(|e| bad(format!("metadata is not JSON: {e}")))?;
        if probe.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
            return Err(bad(format!(
                "format is {:?}, expected {FORMAT:?}",
                probe.get("format")
            )));
        }
        let version = probe.get("version").and_then(|v| v.as_u64());
        if version != Some(VERSION as u64) {
            return Err(bad(format!(
                "unknown format version {version:?} (this build reads version {VERSION})"
            )));
        }
        let meta: ReferenceMeta =
            serde_json::from_str(json).map_err(|e| bad(format!("bad metadata: {e}")))?;
        if meta
            .joint_order
            .iter()
            .map(String::as_str)
            .ne(LEG_JOINTS.iter().copied())
        {
            return Err(bad(format!(
                "joint order {:?} differs from {:?}",
                meta.joint_order, LEG_JOINTS
            )));
        }
        let get = |name: &str, cols: usize| -> Result<Vec<f64>> {
            let v = st
                .tensor(name)
                .map_err(|_| bad(format!("missing tensor {name}")))?;
            if v.dtype() != Dtype::F64 {
                return Err(bad(format!(
                    "tensor {name} is {:?}, expected F64",
                    v.dtype()
                )));
            }
            let shape = v.shape();
            let ok = match cols {
                0 => shape.len() == 1,
                c => shape.len() == 2 && shape[1] == c,
            };
            if !ok {
                return Err(bad(format!("tensor {name} has shape {shape:?}")));
            }
            let vals: Vec<f64> = v
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            if vals.iter().any(|x| !x.is_finite()) {
                return Err(bad(format!("tensor {name} contains non-finite values")));
            }
            Ok(vals)
        };
        let time = get("time", 0)?;
        let t = time.len();
        if t == 0 {
            return Err(bad("empty trajectory".into()));
        }
        let rows = |name: &str, cols: usize| -> Result<Vec<f64>> {
            let v = get(name, cols)?;
            if v.len() != t * cols.max(1) {
                return Err(bad(format!(
                    "tensor {name} has {} rows, expected {t}",
                    v.len() / cols.max(1)
                )));
            }
            Ok(v)
        };
        let progress = rows("progress", 0)?;
        let jp = rows("joint_pos", N_LEG)?;
        let jv = rows("joint_vel", N_LEG)?;
        let poses = |p: &str, q: &str| -> Result<Vec<Isometry3<f64>>> {
            let pv = rows(p, 3)?;
            let qv = rows(q, 4)?;
            Ok((0..t)
                .map(|i| {
                    let quat =
                        Quaternion::new(qv[4 * i], qv[4 * i + 1], qv[4 * i + 2], qv[4 * i + 3]);
                    Isometry3::from_parts(
                        Translation3::new(pv[3 * i], pv[3 * i + 1], pv[3 * i + 2]),
                        UnitQuaternion::from_quaternion(quat),
                    )
                })
                .collect())
        };
        let trunk = poses("trunk_pos", "trunk_quat")?;
        let left_sole = poses("left_sole_pos", "left_sole_quat")?;
        let right_sole = poses("right_sole_pos", "right_sole_quat")?;
        let ball = get("ball_start", 0)?;
        if ball.len() != 3 {
            return Err(bad("ball_start must have 3 values".into()));
        }
        let pv = st
            .tensor("phase")
            .map_err(|_| bad("missing tensor phase".into()))?;
        if pv.dtype() != Dtype::I32 || pv.shape() != [t] {
            return Err(bad(format!("tensor phase must be I32 of shape [{t}]")));
        }
        let phase = pv
            .data()
            .chunks_exact(4)
            .map(|c| {
                let i = i32::from_le_bytes(c.try_into().unwrap());
                Phase::ALL
                    .get(i as usize)
                    .copied()
                    .ok_or_else(|| bad(format!("phase index {i} out of range")))
            })
            .collect::<Result<Vec<_>>>()?;
        let to_rows = |v: Vec<f64>| {
            v.chunks_exact(N_LEG)
                .map(|c| c.try_into().unwrap())
                .collect()
        };
        Ok(ReferenceTrajectory {
            meta,
            time,
            progress,
            phase,
            joint_pos: to_rows(jp),
            joint_vel: to_rows(jv),
            trunk,
            left_sole,
            right_sole,
            ball_start: Point3::new(ball[0], ball[1], ball[2]),
        })
    }

    /// The CSV text: one row per sample, one named column per quantity.
    pub fn to_csv(&self) -> String {
        let mut header = vec!["time".to_string(), "progress".into(), "phase".into()];
        header.extend(LEG_JOINTS.iter().map(|j| j.to_string()));
        header.extend(LEG_JOINTS.iter().map(|j| format!("{j}_vel")));
        for f in ["trunk", "l_sole", "r_sole"] {
            for c in [
                "x", "y", "z", "qw", "qx", "qy", "qz", "roll", "pitch", "yaw",
            ] {
                header.push(format!("{f}_{c}"));
            }
        }
        let mut out = header.join(",") + "\n";
        let pose_cols = |p: &Isometry3<f64>| -> Vec<f64> {
            let v = p.translation.vector;
            let q = wxyz(&p.rotation);
            let r: Vector3<f64> = crate::geometry::rpy(&p.rotation);
            vec![v.x, v.y, v.z, q[0], q[1], q[2], q[3], r.x, r.y, r.z]
        };
        for i in 0..self.len() {
            let mut row = vec![
                format!("{:.6}", self.time[i]),
                format!("{:.6}", self.progress[i]),
                self.phase[i].name().to_string(),
            ];
            row.extend(self.joint_pos[i].iter().map(|v| format!("{v:.8}")));
            row.extend(self.joint_vel[i].iter().map(|v| format!("{v:.8}")));
            for p in [&self.trunk[i], &self.left_sole[i], &self.right_sole[i]] {
                row.extend(pose_cols(p).iter().map(|v| format!("{v:.8}")));
            }
            out += &(row.join(",") + "\n");
        }
        out
    }

    /// Write the CSV atomically.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_csv().as_bytes())
    }
}
