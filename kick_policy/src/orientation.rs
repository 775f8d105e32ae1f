//! Trunk tilt (roll and pitch relative to gravity) from an IMU quaternion.

/// Roll and pitch (rad) of the trunk relative to gravity, yaw removed, from its orientation
/// quaternion `q = (w, x, y, z)` (trunk frame to world frame, as MuJoCo and the IMU report it).
///
/// Definition (the Python environment uses the same): with `R` the rotation matrix of the
/// normalised `q`, decomposed as `R = Rz(yaw) · Ry(pitch) · Rx(roll)` (intrinsic z-y'-x'', i.e.
/// static-axes xyz),
///
/// ```text
/// R20 = 2 (x z - w y)
/// R21 = 2 (y z + w x)
/// R22 = 1 - 2 (x² + y²)
/// roll  = atan2(R21, R22)
/// pitch = asin(clamp(-R20, -1, 1))
/// ```
///
/// The bottom row of `R` is the world's up axis seen in the trunk frame, so the result does not
/// depend on yaw. At pitch = ±π/2 roll is undefined (`R21 = R22 = 0`) and comes out as whatever
/// `atan2` gives for the rounding residue.
///
/// Returns `None` if `q` is not finite or has (near) zero norm.
pub fn roll_pitch(q: [f64; 4]) -> Option<(f64, f64)> {
    let norm2: f64 = q.iter().map(|v| v * v).sum();
    if !norm2.is_finite() || norm2 < 1e-12 {
        return None;
    }
    // Dividing the quadratic terms by |q|² normalises without a square root.
    let [w, x, y, z] = q;
    let r20 = 2.0 * (x * z - w * y) / norm2;
    let r21 = 2.0 * (y * z + w * x) / norm2;
    let r22 = 1.0 - 2.0 * (x * x + y * y) / norm2;
    let roll = r21.atan2(r22);
    let pitch = (-r20).clamp(-1.0, 1.0).asin();
    Some((roll, pitch))
}
