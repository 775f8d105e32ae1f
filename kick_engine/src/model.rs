//! The robot model: kinematic tree from the project's URDF (parsed with urdf-rs) and forward kinematics.
//!
//! Poses are nalgebra [`Isometry3`]; every pose is expressed in `base_link` unless a function says
//! otherwise. Joint angles are passed as [`JointPositions`], indexed by the model's joint indices
//! (names resolve through [`RobotModel::joint_index`]).

use crate::error::{Error, Result};
use crate::joints::{leg_joints, Side, LEG_JOINTS, N_LEG};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::Path;

/// The project's URDF, embedded so that the inference side needs no file next to the binary.
pub const DEFAULT_URDF: &str = include_str!("../../assets/wolfgang/wolfgang.urdf");

/// Joint kinds the model distinguishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// A hinge with limits.
    Revolute,
    /// A rigid connection.
    Fixed,
}

/// One joint of the kinematic tree.
#[derive(Debug, Clone)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Hinge or fixed.
    pub kind: JointKind,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Pose of the joint frame in the parent link frame.
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint (= child) frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower position limit [rad].
    pub lower: f64,
    /// Upper position limit [rad].
    pub upper: f64,
    /// Maximum torque [Nm].
    pub effort: f64,
    /// Maximum speed [rad/s].
    pub velocity: f64,
    /// Viscous damping [Nm s/rad].
    pub damping: f64,
    /// Coulomb friction [Nm].
    pub friction: f64,
}

impl Joint {
    /// Transform from the parent link to the child link at angle `q`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Fixed => self.origin,
            JointKind::Revolute => self.origin * UnitQuaternion::from_axis_angle(&self.axis, q),
        }
    }
}

/// Joint angles of the whole robot, indexed by joint index (fixed joints are ignored).
#[derive(Debug, Clone, PartialEq)]
pub struct JointPositions(pub Vec<f64>);

/// The kinematic model of the robot.
#[derive(Debug, Clone)]
pub struct RobotModel {
    links: Vec<String>,
    joints: Vec<Joint>,
    /// For each link, the index of the joint whose child it is (None for the root).
    parent_joint: Vec<Option<usize>>,
    link_index: HashMap<String, usize>,
    joint_index: HashMap<String, usize>,
    leg_joint_index: [usize; N_LEG],
    digest: String,
}

fn v3(v: &urdf_rs::Vec3) -> Vector3<f64> {
    Vector3::new(v.0[0], v.0[1], v.0[2])
}

impl RobotModel {
    /// The project's robot (`assets/wolfgang/wolfgang.urdf`, embedded at build time).
    pub fn load_default() -> Result<Self> {
        Self::from_urdf_str(DEFAULT_URDF)
    }

    /// Load a URDF file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_urdf_str(&text).map_err(|e| Error::Model(format!("{}: {e}", path.display())))
    }

    /// Parse a URDF document.
    pub fn from_urdf_str(text: &str) -> Result<Self> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| Error::Model(e.to_string()))?;
        let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        let link_index: HashMap<String, usize> = links
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), i))
            .collect();
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut parent_joint = vec![None; links.len()];
        for j in &robot.joints {
            let parent = *link_index.get(&j.parent.link).ok_or_else(|| {
                Error::Model(format!(
                    "joint {}: unknown parent link {}",
                    j.name, j.parent.link
                ))
            })?;
            let child = *link_index.get(&j.child.link).ok_or_else(|| {
                Error::Model(format!(
                    "joint {}: unknown child link {}",
                    j.name, j.child.link
                ))
            })?;
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(Error::Model(format!(
                        "joint {}: unsupported type {other:?}",
                        j.name
                    )))
                }
            };
            let xyz = v3(&j.origin.xyz);
            let rpy = v3(&j.origin.rpy);
            let origin = Isometry3::from_parts(
                Translation3::from(xyz),
                UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z),
            );
            let axis_v = v3(&j.axis.xyz);
            let axis = if kind == JointKind::Revolute {
                Unit::try_new(axis_v, 1e-9)
                    .ok_or_else(|| Error::Model(format!("joint {}: zero axis", j.name)))?
            } else {
                Vector3::z_axis()
            };
            if parent_joint[child].is_some() {
                return Err(Error::Model(format!(
                    "link {} has two parent joints",
                    j.child.link
                )));
            }
            parent_joint[child] = Some(joints.len());
            let (damping, friction) = j
                .dynamics
                .as_ref()
                .map(|d| (d.damping, d.friction))
                .unwrap_or((0.0, 0.0));
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin,
                axis,
                lower: j.limit.lower,
                upper: j.limit.upper,
                effort: j.limit.effort,
                velocity: j.limit.velocity,
                damping,
                friction,
            });
        }
        let joint_index: HashMap<String, usize> = joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.clone(), i))
            .collect();
        let mut leg_joint_index = [0; N_LEG];
        for (k, name) in LEG_JOINTS.iter().enumerate() {
            let i = *joint_index
                .get(*name)
                .ok_or_else(|| Error::Model(format!("missing leg joint {name}")))?;
            if joints[i].kind != JointKind::Revolute {
                return Err(Error::Model(format!("leg joint {name} is not revolute")));
            }
            leg_joint_index[k] = i;
        }
        let digest = format!("{:x}", Sha256::digest(text.as_bytes()));
        let model = RobotModel {
            links,
            joints,
            parent_joint,
            link_index,
            joint_index,
            leg_joint_index,
            digest,
        };
        for frame in ["base_link", "l_sole", "r_sole"] {
            model.link(frame)?;
        }
        Ok(model)
    }

    /// sha256 of the URDF text, written into every file derived from this model.
    pub fn digest(&self) -> &str {
        &self.digest
    }

    /// All joints (revolute and fixed).
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Names of all links and frames.
    pub fn links(&self) -> &[String] {
        &self.links
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Result<usize> {
        self.joint_index
            .get(name)
            .copied()
            .ok_or_else(|| Error::Model(format!("unknown joint {name}")))
    }

    /// A joint by name.
    pub fn joint(&self, name: &str) -> Result<&Joint> {
        Ok(&self.joints[self.joint_index(name)?])
    }

    fn link(&self, name: &str) -> Result<usize> {
        self.link_index
            .get(name)
            .copied()
            .ok_or_else(|| Error::Model(format!("unknown frame {name}")))
    }

    /// Joint positions with every joint at zero.
    pub fn zero(&self) -> JointPositions {
        JointPositions(vec![0.0; self.joints.len()])
    }

    /// Joint positions with the 12 leg joints from `legs` (canonical order) and everything else zero.
    pub fn with_legs(&self, legs: &[f64; N_LEG]) -> JointPositions {
        let mut q = self.zero();
        self.set_legs(&mut q, legs);
        q
    }

    /// Overwrite the leg joints of `q`.
    pub fn set_legs(&self, q: &mut JointPositions, legs: &[f64; N_LEG]) {
        for (k, &i) in self.leg_joint_index.iter().enumerate() {
            q.0[i] = legs[k];
        }
    }

    /// The 12 leg joints of `q`, canonical order.
    pub fn legs(&self, q: &JointPositions) -> [f64; N_LEG] {
        std::array::from_fn(|k| q.0[self.leg_joint_index[k]])
    }

    /// Pose of `frame` in base_link.
    pub fn fk(&self, frame: &str, q: &JointPositions) -> Result<Isometry3<f64>> {
        let mut link = self.link(frame)?;
        let mut pose = Isometry3::identity();
        while let Some(j) = self.parent_joint[link] {
            let joint = &self.joints[j];
            pose = joint.transform(q.0[j]) * pose;
            link = joint.parent;
        }
        if self.links[link] != "base_link" {
            return Err(Error::Model(format!(
                "frame {frame} is not below base_link"
            )));
        }
        Ok(pose)
    }

    /// Pose of `frame` relative to frame `of`.
    pub fn relative(&self, of: &str, frame: &str, q: &JointPositions) -> Result<Isometry3<f64>> {
        Ok(self.fk(of, q)?.inverse() * self.fk(frame, q)?)
    }

    /// The serial chain from base_link to one sole, for the IK.
    pub fn leg_chain(&self, side: Side) -> Result<LegChain> {
        let names = leg_joints(side);
        let sole = self.link(side.sole_frame())?;
        // Collect joints from the sole up to base_link.
        let mut path = Vec::new();
        let mut link = sole;
        while let Some(j) = self.parent_joint[link] {
            path.push(j);
            link = self.joints[j].parent;
        }
        path.reverse();
        let mut base = Isometry3::identity();
        let mut segments: Vec<(Isometry3<f64>, Unit<Vector3<f64>>)> = Vec::new();
        let mut pending = Isometry3::identity();
        let mut found = Vec::new();
        for &j in &path {
            let joint = &self.joints[j];
            match joint.kind {
                JointKind::Fixed => pending *= joint.origin,
                JointKind::Revolute => {
                    if segments.is_empty() && found.is_empty() {
                        base = pending;
                        pending = Isometry3::identity();
                        segments.push((joint.origin, joint.axis));
                    } else {
                        segments.push((pending * joint.origin, joint.axis));
                        pending = Isometry3::identity();
                    }
                    found.push(joint.name.clone());
                }
            }
        }
        if found.iter().map(String::as_str).ne(names.iter().copied()) {
            return Err(Error::Model(format!(
                "{} leg chain is {:?}, expected {:?}",
                side.name(),
                found,
                names
            )));
        }
        let joints = std::array::from_fn(|k| segments[k]);
        let limits = std::array::from_fn(|k| {
            let j = &self.joints[self.leg_joint_index[side.offset() + k]];
            (j.lower, j.upper)
        });
        Ok(LegChain {
            side,
            base,
            joints,
            tip: pending,
            limits,
        })
    }
}

/// One leg as a serial chain base_link -> 6 hinges -> sole, precomputed for fast IK.
#[derive(Debug, Clone)]
pub struct LegChain {
    /// Which leg.
    pub side: Side,
    /// Fixed transform from base_link to the parent frame of the first hinge.
    pub base: Isometry3<f64>,
    /// For each hinge: its origin relative to the previous hinge frame, and its axis.
    pub joints: [(Isometry3<f64>, Unit<Vector3<f64>>); 6],
    /// Fixed transform from the last hinge frame to the sole.
    pub tip: Isometry3<f64>,
    /// Joint limits (lower, upper).
    pub limits: [(f64, f64); 6],
}

impl LegChain {
    /// Sole pose in base_link for the six joint angles.
    pub fn fk(&self, q: &[f64; 6]) -> Isometry3<f64> {
        let mut t = self.base;
        for (k, (origin, axis)) in self.joints.iter().enumerate() {
            t = t * origin * UnitQuaternion::from_axis_angle(axis, q[k]);
        }
        t * self.tip
    }

    /// Sole pose and the geometric Jacobian (rows: linear xyz, angular xyz; in base_link).
    pub fn fk_jacobian(&self, q: &[f64; 6]) -> (Isometry3<f64>, nalgebra::Matrix6<f64>) {
        let mut t = self.base;
        let mut axes = [Vector3::zeros(); 6];
        let mut points = [Vector3::zeros(); 6];
        for (k, (origin, axis)) in self.joints.iter().enumerate() {
            t *= origin;
            axes[k] = t.rotation * axis.into_inner();
            points[k] = t.translation.vector;
            t *= UnitQuaternion::from_axis_angle(axis, q[k]);
        }
        let tip = t * self.tip;
        let p = tip.translation.vector;
        let mut jac = nalgebra::Matrix6::zeros();
        for k in 0..6 {
            let lin = axes[k].cross(&(p - points[k]));
            jac.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, k).copy_from(&axes[k]);
        }
        (tip, jac)
    }
}
