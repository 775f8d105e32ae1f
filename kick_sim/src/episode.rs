//! One kick from kick time 0: the control loop, the measures `orchestrator eval` reports, and the
//! runtime's cost per control step.

use std::collections::VecDeque;
use std::time::Instant;

use kick_engine::joints::N_LEG;
use kick_engine::reference::ReferenceTrajectory;
use kick_policy::NUM_CLEATS;

use crate::controller::Controller;
use crate::error::SimError;
use crate::noise::{Noise, SensorNoise};
use crate::scene::{Scene, Sensors};

/// A trunk angular velocity component above this [rad/s] counts as not stable (the env's
/// STABLE_THRESHOLD, thesis: time to stability).
pub const STABLE_THRESHOLD: f64 = 0.1;

/// A horizontal push on the trunk's centre of mass (the evaluation's push test): `force` newtons
/// towards `direction` on every physics step of the control steps that start in
/// [start, start + window), or only on the first physics step of each of them (`thesis`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Force [N].
    pub force: f64,
    /// Kick time at which the push starts [s].
    pub start: f64,
    /// Direction in the horizontal plane [rad] (0 = +x).
    pub direction: f64,
    /// Duration [s] (the thesis's push test: [`Push::THESIS_WINDOW_S`]).
    pub window: f64,
    /// The thesis code's push: the force acts on the first physics step of each control step only
    /// (1/8 of the impulse at 240/30 Hz; `eval --thesis-push`).
    pub thesis: bool,
}

impl Push {
    /// The push test's window [s]: 1/3 s = 10 control steps (docs/contracts.md, "Episode"; the
    /// Python side's `jax_env.env.pushes.WINDOW_S`).
    pub const THESIS_WINDOW_S: f64 = 1.0 / 3.0;

    /// Whether the push acts on the control step that starts at kick time `t` [s]: `t` in
    /// [start, start + window), with the Python side's 1e-5 s slack on both ends.
    pub fn acts_at(&self, t: f64) -> bool {
        t >= self.start - 1e-5 && t < self.start + self.window - 1e-5
    }
}

/// How an episode is run.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeOptions {
    /// Episode length [s] (the env's sim.horizon_s).
    pub horizon_s: f64,
    /// End the episode at the first fall (the env's env.early_termination).
    pub early_termination: bool,
    /// The targets of a control step reach the servos this many physics steps after its sensors
    /// were read (0 = at once, as in training).
    pub latency_steps: usize,
    /// Noise on the readings the controller sees.
    pub noise: SensorNoise,
    /// Seed of the noise.
    pub seed: u64,
    /// An optional push.
    pub push: Option<Push>,
    /// Keep every control step's full physics state and the physics-rate cleat readings
    /// ([`Episode::states`]).
    pub record_states: bool,
}

impl Default for EpisodeOptions {
    fn default() -> Self {
        EpisodeOptions {
            horizon_s: 3.0,
            early_termination: true,
            latency_steps: 0,
            noise: SensorNoise::default(),
            seed: 0,
            push: None,
            record_states: false,
        }
    }
}

/// One control step, recorded after its physics steps.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    /// Kick time at the end of the step [s].
    pub time: f64,
    /// The observation the controller built at the start of the step (empty for the demonstration).
    pub observation: Vec<f32>,
    /// Its action in [-1, 1] (empty for the demonstration).
    pub action: Vec<f32>,
    /// The 12 leg targets commanded for this step [rad], `LEG_JOINTS` order.
    pub targets: [f64; N_LEG],
    /// Leg joint positions at the end of the step [rad].
    pub joints: [f64; N_LEG],
    /// Trunk (base_link) position [m].
    pub trunk_pos: [f64; 3],
    /// Trunk roll, pitch (the env's fall test) and tilt from upright [rad].
    pub roll: f64,
    /// See `roll`.
    pub pitch: f64,
    /// See `roll`.
    pub tilt: f64,
    /// Ball centre [m].
    pub ball: [f64; 3],
    /// Planar ball distance from the reference's ball start [m].
    pub ball_distance: f64,
    /// The env's fall test held at this step.
    pub fallen: bool,
    /// Wall time of the controller's work for this step (observation + policy + decoding) [us].
    pub runtime_us: f64,
}

/// The episode's measures, as `orchestrator eval` defines them.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Ball distance from its start at the episode's end [m].
    pub ball_distance: f64,
    /// Whether the robot fell.
    pub fell: bool,
    /// Kick time of the first fall [s].
    pub fall_time: Option<f64>,
    /// Last kick time with a trunk angular velocity component over [`STABLE_THRESHOLD`] [s]; None
    /// when the robot fell.
    pub time_to_stability: Option<f64>,
    /// Largest trunk tilt from upright before any fall [rad].
    pub max_tilt: f64,
    /// Control steps run.
    pub control_steps: usize,
    /// Physics steps run.
    pub physics_steps: usize,
    /// Wall time of the whole loop (physics included) [s].
    pub wall_s: f64,
}

/// Every control step's physics state (qpos, qvel at kick time k / control_hz, k = 0..=steps), the
/// readings the controller was given and the physics-rate cleat samples it was fed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct States {
    /// (steps + 1) x nq.
    pub qpos: Vec<Vec<f64>>,
    /// (steps + 1) x nv.
    pub qvel: Vec<Vec<f64>>,
    /// The (noisy) readings of each control step (steps).
    pub readings: Vec<Sensors>,
    /// The (noisy) cleat samples after each physics step (steps x substeps).
    pub cleats: Vec<Vec<[f64; NUM_CLEATS]>>,
}

/// A played kick.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// One record per control step.
    pub steps: Vec<StepRecord>,
    /// The measures.
    pub summary: Summary,
    /// The states, when [`EpisodeOptions::record_states`] was set.
    pub states: Option<States>,
}

impl Episode {
    /// The controller's cost per control step [us]: (p50, p99, max).
    pub fn runtime_percentiles(&self) -> (f64, f64, f64) {
        let mut v: Vec<f64> = self.steps.iter().map(|s| s.runtime_us).collect();
        if v.is_empty() {
            return (0.0, 0.0, 0.0);
        }
        v.sort_by(f64::total_cmp);
        let at = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
        (at(0.5), at(0.99), v[v.len() - 1])
    }
}

/// `n` push draws (start time uniform in [0, duration) [s], direction uniform in [-pi, pi) [rad]),
/// seeded: the push test's episodes.
pub fn push_draws(n: usize, seed: u64, duration: f64) -> Vec<(f64, f64)> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    (0..n)
        .map(|_| {
            (
                rng.random_range(0.0..duration.max(1e-9)),
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            )
        })
        .collect()
}

/// Roll, pitch (as the env computes them) and tilt from upright of a (w, x, y, z) quaternion.
fn roll_pitch_tilt(q: &[f64]) -> (f64, f64, f64) {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let tilt = (1.0 - 2.0 * (x * x + y * y)).clamp(-1.0, 1.0).acos();
    (roll, pitch, tilt)
}

/// Plays one kick of `reference` from kick time 0 with `controller` closing the loop.
pub fn run_episode(
    scene: &mut Scene,
    reference: &ReferenceTrajectory,
    controller: &mut dyn Controller,
    options: &EpisodeOptions,
) -> Result<Episode, SimError> {
    options.noise.check().map_err(SimError::Setting)?;
    if !(options.horizon_s.is_finite() && options.horizon_s > 0.0) {
        return Err(SimError::Setting(format!(
            "the horizon must be > 0 s, got {}",
            options.horizon_s
        )));
    }
    if let Some(p) = options.push {
        if !(p.force.is_finite() && p.force >= 0.0 && p.window > 0.0 && p.start.is_finite()) {
            return Err(SimError::Setting(format!("bad push {p:?}")));
        }
    }
    let control_hz = scene.settings.control_hz;
    let substeps = scene.substeps;
    let n_steps = (options.horizon_s * control_hz).round() as usize;
    if n_steps == 0 {
        return Err(SimError::Setting(format!(
            "the horizon ({} s) is shorter than one control step (1/{control_hz} s)",
            options.horizon_s
        )));
    }
    let mut noise = Noise::new(options.noise, options.seed);
    let started = Instant::now();

    scene.reset(reference);
    let start_z = scene.qpos()[2];
    let ball0 = [reference.ball_start.x, reference.ball_start.y];
    let mut states = options.record_states.then(|| States {
        qpos: vec![scene.qpos().to_vec()],
        qvel: vec![scene.qvel().to_vec()],
        ..States::default()
    });
    // The sensors of the current state, read once per control step (the next step's readings and
    // this step's record).
    let mut sensed = scene.sensors();
    let mut readings = noise.readings(&sensed);
    controller.reset(&readings)?;

    let mut steps = Vec::with_capacity(n_steps);
    let mut pending: VecDeque<(usize, [f64; N_LEG])> = VecDeque::new();
    let mut physics = 0usize;
    let (mut fall_time, mut unstable_time, mut max_tilt) = (None, 0.0f64, 0.0f64);
    for n in 0..n_steps {
        let t = n as f64 / control_hz;
        let t_next = (n + 1) as f64 / control_hz;
        if n > 0 {
            readings = noise.readings(&sensed);
        }
        let tick = Instant::now();
        let targets = controller.control(&readings, t, t_next)?;
        let runtime_us = tick.elapsed().as_secs_f64() * 1e6;
        pending.push_back((physics + options.latency_steps, targets));
        let force = match options.push {
            Some(p) if p.acts_at(t) => [
                p.force * p.direction.cos(),
                p.force * p.direction.sin(),
                0.0,
            ],
            _ => [0.0; 3],
        };
        scene.set_trunk_force(force);
        let mut cleats = Vec::new();
        for sub in 0..substeps {
            if sub == 1 && options.push.is_some_and(|p| p.thesis) {
                scene.set_trunk_force([0.0; 3]);
            }
            while pending.front().is_some_and(|(at, _)| *at <= physics) {
                let (_, q) = pending.pop_front().expect("front exists");
                scene.set_leg_targets(&q);
            }
            scene.step();
            physics += 1;
            let c = noise.cleats(&scene.cleat_forces());
            controller.push_pressure(&c)?;
            if states.is_some() {
                cleats.push(c);
            }
        }
        scene.forward();
        sensed = scene.sensors();
        let qpos = scene.qpos();
        let qvel = scene.qvel();
        if scene.diverged() || !qpos.iter().chain(qvel).all(|v| v.is_finite()) {
            return Err(SimError::Diverged {
                time: t_next,
                what: if scene.diverged() {
                    "MuJoCo reported bad positions, velocities or accelerations and reset the state"
                        .into()
                } else {
                    "non-finite positions or velocities".into()
                },
            });
        }
        let (roll, pitch, tilt) = roll_pitch_tilt(&qpos[3..7]);
        let half_pi = 0.5 * std::f64::consts::PI;
        let fallen = roll.abs() > half_pi || pitch.abs() > half_pi || scene.head_height() < start_z;
        if fallen && fall_time.is_none() {
            fall_time = Some(t_next);
        }
        if fall_time.is_none() {
            max_tilt = max_tilt.max(tilt);
        }
        if qvel[3..6].iter().any(|w| w.abs() > STABLE_THRESHOLD) {
            unstable_time = t_next;
        }
        let ball = scene.ball();
        let ball_distance = ((ball[0] - ball0[0]).powi(2) + (ball[1] - ball0[1]).powi(2)).sqrt();
        if let Some(s) = states.as_mut() {
            s.qpos.push(qpos.to_vec());
            s.qvel.push(qvel.to_vec());
            s.readings.push(readings);
            s.cleats.push(cleats);
        }
        steps.push(StepRecord {
            time: t_next,
            observation: controller.observation().to_vec(),
            action: controller.action().to_vec(),
            targets,
            joints: sensed.joints,
            trunk_pos: [qpos[0], qpos[1], qpos[2]],
            roll,
            pitch,
            tilt,
            ball,
            ball_distance,
            fallen,
            runtime_us,
        });
        if fallen && options.early_termination {
            break;
        }
    }
    let last = steps.last();
    let summary = Summary {
        ball_distance: last.map_or(0.0, |s| s.ball_distance),
        fell: fall_time.is_some(),
        fall_time,
        time_to_stability: fall_time.is_none().then_some(unstable_time),
        max_tilt,
        control_steps: steps.len(),
        physics_steps: physics,
        wall_s: started.elapsed().as_secs_f64(),
    };
    Ok(Episode {
        steps,
        summary,
        states,
    })
}
