//! Small geometry helpers on top of nalgebra: roll-pitch-yaw conventions used by the kick engine.
//!
//! The engine's angles are ZYX Euler angles: R = Rz(yaw) Ry(pitch) Rx(roll), the convention of
//! tf2 `setRPY` and of nalgebra's `from_euler_angles`.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Roll, pitch, yaw (ZYX) of a rotation.
pub fn rpy(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (r, p, y) = q.euler_angles();
    Vector3::new(r, p, y)
}

/// Rotation from roll, pitch, yaw (ZYX).
pub fn from_rpy(rpy: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z)
}

/// Pose from a position and roll, pitch, yaw.
pub fn pose(xyz: Vector3<f64>, rpy: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(xyz), from_rpy(&rpy))
}

/// Quaternion as (w, x, y, z), the MuJoCo order used in every file.
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Rotation error vector (axis * angle) taking `from` to `to`, expressed in the parent frame.
pub fn rotation_error(from: &UnitQuaternion<f64>, to: &UnitQuaternion<f64>) -> Vector3<f64> {
    (to * from.inverse()).scaled_axis()
}
