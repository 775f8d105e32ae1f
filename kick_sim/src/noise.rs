//! Gaussian sensor noise, seeded, applied to the readings the controller sees (never to the physics
//! or to the measures).

use kick_policy::NUM_CLEATS;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

use crate::scene::Sensors;

/// Standard deviations of the sensor noise; all zero means exact readings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorNoise {
    /// IMU orientation: a random rotation with this std per axis, in the trunk frame [rad].
    pub orientation: f64,
    /// Gyro [rad/s], per axis.
    pub gyro: f64,
    /// Joint encoders [rad].
    pub joints: f64,
    /// Cleat force sensors [N] (the noisy reading is clipped at 0), every physics step.
    pub cleats: f64,
}

impl SensorNoise {
    /// Whether every std is zero.
    pub fn is_none(&self) -> bool {
        *self == SensorNoise::default()
    }

    /// Checks that every std is finite and >= 0.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("orientation", self.orientation),
            ("gyro", self.gyro),
            ("joints", self.joints),
            ("cleats", self.cleats),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "the {name} noise std must be finite and >= 0, got {v}"
                ));
            }
        }
        Ok(())
    }
}

/// The noise source of one episode.
pub(crate) struct Noise {
    std: SensorNoise,
    rng: StdRng,
}

impl Noise {
    pub(crate) fn new(std: SensorNoise, seed: u64) -> Noise {
        Noise {
            std,
            rng: StdRng::seed_from_u64(seed),
        }
    }

    fn normal(&mut self, std: f64) -> f64 {
        let z: f64 = StandardNormal.sample(&mut self.rng);
        std * z
    }

    /// Noisy copy of the control-rate readings (the cleats are noised at the physics rate instead).
    pub(crate) fn readings(&mut self, s: &Sensors) -> Sensors {
        let mut out = *s;
        if self.std.orientation > 0.0 {
            let o = self.std.orientation;
            let d = Vector3::new(self.normal(o), self.normal(o), self.normal(o));
            let q = UnitQuaternion::from_quaternion(Quaternion::new(
                s.orientation[0],
                s.orientation[1],
                s.orientation[2],
                s.orientation[3],
            )) * UnitQuaternion::from_scaled_axis(d);
            out.orientation = [q.w, q.i, q.j, q.k];
        }
        if self.std.gyro > 0.0 {
            for v in &mut out.gyro {
                *v += self.normal(self.std.gyro);
            }
        }
        if self.std.joints > 0.0 {
            for v in &mut out.joints {
                *v += self.normal(self.std.joints);
            }
        }
        out.cleats = self.cleats(&s.cleats);
        out
    }

    /// Noisy cleat forces (>= 0).
    pub(crate) fn cleats(&mut self, raw: &[f64; NUM_CLEATS]) -> [f64; NUM_CLEATS] {
        if self.std.cleats == 0.0 {
            return *raw;
        }
        let std = self.std.cleats;
        std::array::from_fn(|k| (raw[k] + self.normal(std)).max(0.0))
    }
}
