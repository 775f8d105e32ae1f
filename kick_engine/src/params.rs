//! Kick-engine parameters, read from TOML and validated before use.
//!
//! Names follow the Bit-Bots `bitbots_dynamic_kick` configuration one-to-one, so the thesis
//! appendix values map directly (`configs/kick_params/thesis.toml`).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// PID gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain.
    pub p: f64,
    /// Integral gain.
    pub i: f64,
    /// Derivative gain.
    pub d: f64,
}

/// The optional centre-of-pressure stabiliser.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StabilizerParams {
    /// Enable the CoP PID (off in the thesis).
    pub use_center_of_pressure: bool,
    /// Gains on the trunk x error.
    pub pid_x: PidGains,
    /// Gains on the trunk y error.
    pub pid_y: PidGains,
}

impl Default for StabilizerParams {
    fn default() -> Self {
        StabilizerParams {
            use_center_of_pressure: false,
            pid_x: PidGains {
                p: 0.2,
                i: 0.0,
                d: 0.0,
            },
            pid_y: PidGains {
                p: 0.5,
                i: 0.0015,
                d: 1.5,
            },
        }
    }
}

/// Switches that reproduce behaviours of the thesis-era engine (each documented in docs/deviations.md).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quirks {
    /// Start and end the trunk spline at (0, s*foot_distance/2) with the flying foot's rotation.
    pub thesis_trunk_start: bool,
    /// Sample each trunk pose one sample after its joint targets.
    pub thesis_sample_lag: bool,
    /// Report progress in integer percent.
    pub integer_progress: bool,
}

/// All parameters of the kick engine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KickParams {
    /// Height of the raised flying foot [m].
    pub foot_rise: f64,
    /// Lateral foot separation while raised [m].
    pub foot_distance: f64,
    /// Distance behind the ball where the fast kick starts [m].
    pub kick_windup_distance: f64,
    /// Trunk height above the support sole [m].
    pub trunk_height: f64,
    /// Trunk roll during single support [rad] (mirrored by the kicking side).
    pub trunk_roll: f64,
    /// Trunk pitch [rad].
    pub trunk_pitch: f64,
    /// Trunk yaw [rad] (mirrored by the kicking side).
    pub trunk_yaw: f64,
    /// MOVE_TRUNK duration [s].
    pub move_trunk_time: f64,
    /// RAISE_FOOT duration [s].
    pub raise_foot_time: f64,
    /// WINDUP duration [s].
    pub move_to_ball_time: f64,
    /// KICK duration [s].
    pub kick_time: f64,
    /// MOVE_BACK duration [s].
    pub move_back_time: f64,
    /// LOWER_FOOT duration [s].
    pub lower_foot_time: f64,
    /// MOVE_TRUNK_BACK duration [s].
    pub move_trunk_back_time: f64,
    /// Corridor width of the foot-choice rule [m].
    pub choose_foot_corridor_width: f64,
    /// Trunk x target over the support sole [m].
    pub stabilizing_point_x: f64,
    /// Trunk y target (negative toward base_footprint) [m].
    pub stabilizing_point_y: f64,
    /// The CoP stabiliser.
    #[serde(default)]
    pub stabilizer: StabilizerParams,
    /// Thesis-behaviour switches.
    #[serde(default)]
    pub quirks: Quirks,
}

/// Embedded copy of `configs/kick_params/thesis.toml`.
pub const THESIS_TOML: &str = include_str!("../../configs/kick_params/thesis.toml");

impl KickParams {
    /// The thesis parameter set.
    pub fn thesis() -> KickParams {
        Self::from_toml_str(THESIS_TOML, "<thesis>").expect("embedded thesis parameters are valid")
    }

    /// Read and validate a TOML parameter file.
    pub fn load(path: impl AsRef<Path>) -> Result<KickParams> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse and validate TOML text; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<KickParams> {
        let p: KickParams = toml::from_str(text).map_err(|e| Error::Params {
            path: origin.to_string(),
            message: e.message().to_string() + &span_hint(text, e.span()),
        })?;
        p.validate().map_err(|message| Error::Params {
            path: origin.to_string(),
            message,
        })?;
        Ok(p)
    }

    /// The names of the plain numeric parameters (top-level fields), the ones a study may vary.
    pub fn numeric_names() -> Vec<String> {
        let value = toml::Value::try_from(Self::thesis()).expect("parameters serialise");
        let mut names: Vec<String> = value
            .as_table()
            .expect("a table")
            .iter()
            .filter(|(_, v)| v.is_float() || v.is_integer())
            .map(|(k, _)| k.clone())
            .collect();
        names.sort();
        names
    }

    /// A copy with the named numeric parameters set to new values, validated; an unknown name or an
    /// invalid value is an error naming it.
    pub fn with_values(&self, values: &[(String, f64)]) -> Result<KickParams> {
        let origin = "<parameter values>";
        let mut value = toml::Value::try_from(self).map_err(|e| Error::Params {
            path: origin.into(),
            message: e.to_string(),
        })?;
        let table = value
            .as_table_mut()
            .expect("KickParams serialises to a table");
        for (name, v) in values {
            match table.get(name) {
                Some(old) if old.is_float() || old.is_integer() => {
                    table.insert(name.clone(), toml::Value::Float(*v));
                }
                _ => {
                    return Err(Error::Params {
                        path: origin.into(),
                        message: format!(
                            "'{name}' is not a numeric kick parameter (known: {})",
                            Self::numeric_names().join(", ")
                        ),
                    })
                }
            }
        }
        let p: KickParams = value
            .try_into()
            .map_err(|e: toml::de::Error| Error::Params {
                path: origin.into(),
                message: e.message().to_string(),
            })?;
        p.validate().map_err(|message| Error::Params {
            path: origin.into(),
            message,
        })?;
        Ok(p)
    }

    /// The parameters as TOML text (what [`KickParams::from_toml_str`] reads back).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("parameters serialise")
    }

    /// The seven phase durations, in order.
    pub fn phase_durations(&self) -> [f64; 7] {
        [
            self.move_trunk_time,
            self.raise_foot_time,
            self.move_to_ball_time,
            self.kick_time,
            self.move_back_time,
            self.lower_foot_time,
            self.move_trunk_back_time,
        ]
    }

    /// Check every value (finite, inside the engine's documented ranges, positive durations).
    pub fn validate(&self) -> std::result::Result<(), String> {
        let ranges: [(&str, f64, f64, f64); 10] = [
            ("foot_rise", self.foot_rise, 0.0, 0.3),
            ("foot_distance", self.foot_distance, 0.05, 0.5),
            ("kick_windup_distance", self.kick_windup_distance, 0.0, 0.6),
            ("trunk_height", self.trunk_height, 0.2, 0.45),
            ("trunk_roll", self.trunk_roll, -1.0, 1.0),
            ("trunk_pitch", self.trunk_pitch, -1.0, 1.0),
            ("trunk_yaw", self.trunk_yaw, -1.0, 1.0),
            (
                "choose_foot_corridor_width",
                self.choose_foot_corridor_width,
                0.0,
                3.0,
            ),
            ("stabilizing_point_x", self.stabilizing_point_x, -0.5, 0.5),
            ("stabilizing_point_y", self.stabilizing_point_y, -0.5, 0.5),
        ];
        for (name, v, lo, hi) in ranges {
            if !v.is_finite() {
                return Err(format!("{name} = {v} is not a finite number"));
            }
            if v < lo || v > hi {
                return Err(format!(
                    "{name} = {v} is outside the allowed range [{lo}, {hi}]"
                ));
            }
        }
        let names = [
            "move_trunk_time",
            "raise_foot_time",
            "move_to_ball_time",
            "kick_time",
            "move_back_time",
            "lower_foot_time",
            "move_trunk_back_time",
        ];
        for (name, v) in names.iter().zip(self.phase_durations()) {
            if !v.is_finite() || v <= 0.0 || v > 10.0 {
                return Err(format!(
                    "{name} = {v}: phase durations must be positive, finite and at most 10 s"
                ));
            }
        }
        for (name, g) in [
            ("stabilizer.pid_x", self.stabilizer.pid_x),
            ("stabilizer.pid_y", self.stabilizer.pid_y),
        ] {
            if ![g.p, g.i, g.d].iter().all(|v| v.is_finite()) {
                return Err(format!("{name} gains must be finite"));
            }
        }
        Ok(())
    }
}

/// " (line N)" for a TOML error span, so users find the bad key quickly.
pub(crate) fn span_hint(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    match span {
        Some(s) => format!(
            " (line {})",
            text[..s.start.min(text.len())].matches('\n').count() + 1
        ),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_values_sets_validates_and_round_trips() {
        let base = KickParams::thesis();
        let p = base
            .with_values(&[("kick_time".into(), 0.2), ("trunk_pitch".into(), 0.05)])
            .unwrap();
        assert_eq!(p.kick_time, 0.2);
        assert_eq!(p.trunk_pitch, 0.05);
        assert_eq!(p.foot_rise, base.foot_rise);
        assert_eq!(
            KickParams::from_toml_str(&p.to_toml(), "round trip").unwrap(),
            p
        );
        let names = KickParams::numeric_names();
        assert!(names.contains(&"move_trunk_back_time".to_string()));
        assert!(!names.contains(&"stabilizer".to_string()));
        let e = base.with_values(&[("kick_tme".into(), 0.2)]).unwrap_err();
        assert!(e.to_string().contains("'kick_tme'"), "{e}");
        let e = base.with_values(&[("kick_time".into(), -1.0)]).unwrap_err();
        assert!(e.to_string().contains("kick_time"), "{e}");
    }
}
