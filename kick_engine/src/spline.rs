//! Piecewise quintic splines (position, velocity and acceleration continuous at keyframes) and pose
//! splines, as the Bit-Bots `SmoothSpline` / `PoseSpline` the demonstration engine uses.
//!
//! Each segment between consecutive keyframes is the unique quintic matching position, velocity and
//! acceleration at both ends. Evaluation clamps time to the keyframe range.

use crate::geometry::from_rpy;
use nalgebra::{Isometry3, Translation3, Vector3};

/// A keyframe of one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key {
    /// Time [s].
    pub t: f64,
    /// Position.
    pub pos: f64,
    /// Velocity.
    pub vel: f64,
    /// Acceleration.
    pub acc: f64,
}

impl Key {
    /// A keyframe at rest (zero velocity and acceleration).
    pub fn rest(t: f64, pos: f64) -> Key {
        Key {
            t,
            pos,
            vel: 0.0,
            acc: 0.0,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    t0: f64,
    t1: f64,
    c: [f64; 6],
}

/// Segments shorter than this are dropped (their keyframes coincide in time).
const MIN_SEGMENT: f64 = 1e-5;

/// A piecewise quintic spline over one scalar channel.
#[derive(Debug, Clone, Default)]
pub struct SmoothSpline {
    keys: Vec<Key>,
    segments: Vec<Segment>,
}

fn quintic(a: &Key, b: &Key) -> [f64; 6] {
    let t = b.t - a.t;
    let (t2, t3, t4, t5) = (t * t, t * t * t, t * t * t * t, t * t * t * t * t);
    let dp = b.pos - a.pos;
    [
        a.pos,
        a.vel,
        a.acc / 2.0,
        (20.0 * dp - (8.0 * b.vel + 12.0 * a.vel) * t - (3.0 * a.acc - b.acc) * t2) / (2.0 * t3),
        (-30.0 * dp + (14.0 * b.vel + 16.0 * a.vel) * t + (3.0 * a.acc - 2.0 * b.acc) * t2)
            / (2.0 * t4),
        (12.0 * dp - 6.0 * (b.vel + a.vel) * t + (b.acc - a.acc) * t2) / (2.0 * t5),
    ]
}

impl SmoothSpline {
    /// Build from keyframes in any order (sorted by time here).
    pub fn new(mut keys: Vec<Key>) -> Self {
        keys.sort_by(|a, b| a.t.total_cmp(&b.t));
        let segments = keys
            .windows(2)
            .filter(|w| w[1].t - w[0].t >= MIN_SEGMENT)
            .map(|w| Segment {
                t0: w[0].t,
                t1: w[1].t,
                c: quintic(&w[0], &w[1]),
            })
            .collect();
        SmoothSpline { keys, segments }
    }

    /// The keyframes, sorted.
    pub fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn eval(&self, t: f64, order: usize) -> f64 {
        let Some(first) = self.segments.first() else {
            // Zero or one keyframe (or only coincident ones): a constant.
            return if order == 0 {
                self.keys.last().map_or(0.0, |k| k.pos)
            } else {
                0.0
            };
        };
        let last = self.segments.last().unwrap();
        let (seg, tau) = if t <= first.t0 {
            (first, 0.0)
        } else if t >= last.t1 {
            (last, last.t1 - last.t0)
        } else {
            let i = self.segments.partition_point(|s| s.t1 < t);
            let s = &self.segments[i.min(self.segments.len() - 1)];
            (s, t - s.t0)
        };
        let c = &seg.c;
        match order {
            0 => c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5])))),
            1 => {
                c[1] + tau
                    * (2.0 * c[2] + tau * (3.0 * c[3] + tau * (4.0 * c[4] + tau * 5.0 * c[5])))
            }
            _ => 2.0 * c[2] + tau * (6.0 * c[3] + tau * (12.0 * c[4] + tau * 20.0 * c[5])),
        }
    }

    /// Position at `t` (clamped to the keyframe range).
    pub fn pos(&self, t: f64) -> f64 {
        self.eval(t, 0)
    }

    /// Velocity at `t`.
    pub fn vel(&self, t: f64) -> f64 {
        self.eval(t, 1)
    }

    /// Acceleration at `t`.
    pub fn acc(&self, t: f64) -> f64 {
        self.eval(t, 2)
    }
}

/// Six independent splines (x, y, z, roll, pitch, yaw) describing a pose over time.
#[derive(Debug, Clone, Default)]
pub struct PoseSpline {
    /// x, y, z, roll, pitch, yaw.
    pub channels: [SmoothSpline; 6],
}

impl PoseSpline {
    /// Build from per-channel keyframes (x, y, z, roll, pitch, yaw).
    pub fn new(keys: [Vec<Key>; 6]) -> Self {
        PoseSpline {
            channels: keys.map(SmoothSpline::new),
        }
    }

    /// Position at `t`.
    pub fn position(&self, t: f64) -> Vector3<f64> {
        Vector3::new(
            self.channels[0].pos(t),
            self.channels[1].pos(t),
            self.channels[2].pos(t),
        )
    }

    /// Linear velocity at `t`.
    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        Vector3::new(
            self.channels[0].vel(t),
            self.channels[1].vel(t),
            self.channels[2].vel(t),
        )
    }

    /// Roll, pitch, yaw at `t`.
    pub fn rpy(&self, t: f64) -> Vector3<f64> {
        Vector3::new(
            self.channels[3].pos(t),
            self.channels[4].pos(t),
            self.channels[5].pos(t),
        )
    }

    /// The pose at `t`; the orientation is R = Rz(yaw) Ry(pitch) Rx(roll).
    pub fn pose(&self, t: f64) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.position(t)), from_rpy(&self.rpy(t)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rpy;

    fn keys() -> Vec<Key> {
        vec![
            Key {
                t: 0.0,
                pos: 1.0,
                vel: 0.5,
                acc: -1.0,
            },
            Key {
                t: 0.3,
                pos: -2.0,
                vel: 0.0,
                acc: 0.0,
            },
            Key {
                t: 1.0,
                pos: 0.5,
                vel: 3.0,
                acc: 2.0,
            },
            Key {
                t: 1.25,
                pos: 0.0,
                vel: 0.0,
                acc: 0.0,
            },
        ]
    }

    #[test]
    fn matches_keyframes_exactly() {
        let s = SmoothSpline::new(keys());
        for k in keys() {
            assert!((s.pos(k.t) - k.pos).abs() < 1e-12, "pos at {}", k.t);
            assert!((s.vel(k.t) - k.vel).abs() < 1e-9, "vel at {}", k.t);
            assert!((s.acc(k.t) - k.acc).abs() < 1e-7, "acc at {}", k.t);
        }
    }

    #[test]
    fn continuous_across_keyframes() {
        let s = SmoothSpline::new(keys());
        let e = 1e-9;
        for k in &keys()[1..3] {
            assert!((s.pos(k.t - e) - s.pos(k.t + e)).abs() < 1e-7);
            assert!((s.vel(k.t - e) - s.vel(k.t + e)).abs() < 1e-6);
            assert!((s.acc(k.t - e) - s.acc(k.t + e)).abs() < 1e-4);
        }
    }

    #[test]
    fn derivatives_agree_with_finite_differences() {
        let s = SmoothSpline::new(keys());
        let h = 1e-6;
        for i in 1..100 {
            let t = 1.25 * i as f64 / 100.0;
            if keys().iter().any(|k| (k.t - t).abs() < 2.0 * h) {
                continue;
            }
            let fd = (s.pos(t + h) - s.pos(t - h)) / (2.0 * h);
            assert!(
                (fd - s.vel(t)).abs() < 1e-5,
                "t = {t}: {fd} vs {}",
                s.vel(t)
            );
            let fda = (s.vel(t + h) - s.vel(t - h)) / (2.0 * h);
            assert!((fda - s.acc(t)).abs() < 1e-3, "t = {t}");
        }
    }

    #[test]
    fn clamps_outside_range_and_handles_degenerate_input() {
        let s = SmoothSpline::new(keys());
        assert_eq!(s.pos(-5.0), 1.0);
        assert_eq!(s.pos(9.0), 0.0);
        let one = SmoothSpline::new(vec![Key::rest(0.2, 4.0)]);
        assert_eq!(one.pos(0.0), 4.0);
        assert_eq!(one.vel(1.0), 0.0);
        // Coincident keyframes: the short segment is skipped, the rest still interpolates.
        let dup = SmoothSpline::new(vec![
            Key::rest(0.0, 0.0),
            Key::rest(0.0, 0.0),
            Key::rest(1.0, 1.0),
        ]);
        assert!((dup.pos(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn unsorted_keys_are_sorted() {
        let mut k = keys();
        k.reverse();
        let s = SmoothSpline::new(k);
        assert!((s.pos(0.3) + 2.0).abs() < 1e-12);
    }

    #[test]
    fn pose_spline_round_trips_rpy() {
        let k = |v: f64| vec![Key::rest(0.0, v), Key::rest(1.0, v)];
        let ps = PoseSpline::new([k(0.1), k(0.2), k(0.3), k(-0.2), k(0.3), k(0.1)]);
        let r = rpy(&ps.pose(0.5).rotation);
        assert!((r - Vector3::new(-0.2, 0.3, 0.1)).norm() < 1e-12);
    }
}
