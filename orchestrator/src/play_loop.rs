//! A kick played in MuJoCo C with the robot-side policy runtime (kick_policy) in a Rust loop
//! (crate kick_sim), no Python involved: the deployment rehearsal behind `orchestrator play`, with its
//! sensor noise, latency, solver and servo-gain options, its measures, the per-step CSV and states
//! file, and the runtime's cost per step. Built with the cargo feature `play` (it links the MuJoCo
//! library of the Python environment, see README).

use std::path::PathBuf;

use anyhow::{bail, Result};

use crate::inputs::SourceArgs;

/// What to play and how: `orchestrator play`'s arguments.
#[derive(clap::Args, Debug)]
pub struct PlayArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// The MJCF scene (default: assets/wolfgang/scene.xml, the scene training builds).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Episode length [s] (default: the config's sim.horizon_s).
    #[arg(long, value_name = "S")]
    pub horizon: Option<f64>,
    /// Newton solver iterations (default: the training physics' solver, sim.solver_iterations for
    /// MJX or sim.mujoco_iterations for MuJoCo C).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub solver_iterations: Option<u32>,
    /// Line-search iterations (default: the training physics' line search).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub ls_iterations: Option<u32>,
    /// MuJoCo's full solver (100 iterations, 50 line-search iterations) instead of training's.
    #[arg(long, conflicts_with_all = ["solver_iterations", "ls_iterations"])]
    pub full_solver: bool,
    /// Factor on the 12 leg servos' position gain kp (1 = the scene's 100 Nm/rad).
    #[arg(long, value_name = "F", default_value_t = 1.0)]
    pub leg_gain_scale: f64,
    /// Control latency: the targets reach the servos this many physics steps after the sensors
    /// were read (0 = at once, as in training; 8 = one control step at 240/30 Hz).
    #[arg(long, value_name = "K", default_value_t = 0,
          value_parser = clap::value_parser!(u32).range(0..=240))]
    pub latency: u32,
    /// IMU orientation noise: std of a random rotation per axis [deg].
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub noise_orientation: f64,
    /// Gyro noise std [rad/s].
    #[arg(long, value_name = "RAD_S", default_value_t = 0.0)]
    pub noise_gyro: f64,
    /// Joint encoder noise std [rad].
    #[arg(long, value_name = "RAD", default_value_t = 0.0)]
    pub noise_joints: f64,
    /// Cleat force sensor noise std [N] (every physics step).
    #[arg(long, value_name = "N", default_value_t = 0.0)]
    pub noise_cleats: f64,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Push the trunk with this horizontal force [N] for 1/3 s (the evaluation's sustained push).
    #[arg(long, value_name = "N")]
    pub push: Option<f64>,
    /// Kick time at which the push starts [s] (default: 1.0 for one episode; drawn per episode,
    /// uniform over the kick, with --episodes > 1).
    #[arg(long, value_name = "S", requires = "push")]
    pub push_time: Option<f64>,
    /// Direction of the push in the horizontal plane [deg] (0 = +x, the kick direction; default: 0
    /// for one episode, drawn uniformly per episode with --episodes > 1).
    #[arg(long, value_name = "DEG", requires = "push")]
    pub push_direction: Option<f64>,
    /// Apply the push on the first physics step of each control step only, as the thesis code did
    /// (`eval --thesis-push`: 1/8 of the impulse; 30 N -> 1.25 N s).
    #[arg(long, requires = "push")]
    pub thesis_push: bool,
    /// Play this many kicks (the push test of `eval`: each its own push time and direction unless
    /// given, and its own noise seed, seed + i); prints the fall rate and ball distance over them.
    /// --csv, --states and --video record the first.
    #[arg(long, value_name = "N", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub episodes: u32,
    /// Close the demonstration's loop with the kick engine's centre-of-pressure stabiliser: the
    /// engine runs online (IK every control step) and two PIDs move the trunk towards the support
    /// foot's CoP measured by its cleat sensors (gains: the kick parameters' [stabilizer], or
    /// --pid-x / --pid-y). Only with --demonstration.
    #[arg(long, requires = "demonstration")]
    pub stabilize: bool,
    /// Do not kick: hold the kick's start pose (both feet down) for the whole episode. With --push
    /// and --episodes it is the push test of a robot that just stands: the most any kick could be
    /// asked to survive. Only with --demonstration.
    #[arg(long, requires = "demonstration", conflicts_with = "stabilize")]
    pub stand: bool,
    /// Stabiliser gains on the trunk x error: P,I,D (e.g. 0.2,0,0).
    #[arg(long, value_name = "P,I,D", value_parser = parse_pid, requires = "stabilize")]
    pub pid_x: Option<[f64; 3]>,
    /// Stabiliser gains on the trunk y error: P,I,D.
    #[arg(long, value_name = "P,I,D", value_parser = parse_pid, requires = "stabilize")]
    pub pid_y: Option<[f64; 3]>,
    /// Write one row per control step (time, observation, action, targets, joint positions,
    /// trunk pose and tilt, ball, fall, runtime) to this CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Film the played kick (.mp4 or .gif, 640x480 at 30 fps, the reference as a ghost) through
    /// the project's renderer (jax_env.evaluation.render, Python; after the loop, which stays Python-free).
    #[arg(long, value_name = "FILE")]
    pub video: Option<PathBuf>,
    /// Write the measures and settings as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write every control step's physics state (qpos, qvel), the readings the controller got and
    /// the physics-rate cleat samples to this safetensors file (docs/contracts.md, play states).
    #[arg(long, value_name = "FILE")]
    pub states: Option<PathBuf>,
}

fn parse_pid(s: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("{s:?}: expected P,I,D numbers"))
        })
        .collect::<std::result::Result<_, _>>()?;
    match v.as_slice() {
        [p, i, d] if v.iter().all(|x| x.is_finite()) => Ok([*p, *i, *d]),
        _ => Err(format!("{s:?}: expected three finite numbers P,I,D")),
    }
}

#[cfg(not(feature = "play"))]
pub fn run(_args: &PlayArgs) -> Result<()> {
    bail!(
        "this orchestrator was built without MuJoCo C (cargo feature `play`). Set it up and rebuild:\n  \
         cargo run --release -p orchestrator -- setup   (creates .venv and copies its MuJoCo library to target/mujoco-lib)\n  \
         cargo run --release -p orchestrator --features play -- play ..."
    )
}

#[cfg(feature = "play")]
pub use imp::run;

#[cfg(feature = "play")]
mod imp {
    use super::*;
    use anyhow::Context;
    use kick_engine::joints::LEG_JOINTS;
    use kick_policy::Policy;
    use kick_sim::episode::States;
    use kick_sim::{
        Controller, Demonstration, Episode, EpisodeOptions, FrictionCone, PolicyController, Push,
        Scene, SensorNoise, SimSettings, StabilizedDemonstration, MUJOCO_VERSION,
    };
    use serde_json::json;
    use std::collections::HashMap;
    use std::fmt::Write as _;

    /// `trained`: the [sim] that trained the policy (its solver is the default, as in training).
    fn settings(
        args: &PlayArgs,
        cfg: &crate::config::Config,
        trained: &crate::config::SimSection,
    ) -> Result<SimSettings> {
        let (it, ls) = if args.full_solver {
            (100, 50)
        } else {
            let (it, ls, _) = trained.solver();
            (
                args.solver_iterations.unwrap_or(it),
                args.ls_iterations.unwrap_or(ls),
            )
        };
        Ok(SimSettings {
            physics_hz: cfg.sim.physics_hz as f64,
            control_hz: cfg.sim.control_hz as f64,
            solver_iterations: it as i32,
            ls_iterations: ls as i32,
            leg_gain_scale: args.leg_gain_scale,
            friction_cone: FrictionCone::parse(trained.friction_cone.as_str())?,
        })
    }

    /// Checks what can be checked before any work: numbers, and that every output can be written.
    fn check(args: &PlayArgs) -> Result<()> {
        if let Some(h) = args.horizon {
            if !(h.is_finite() && h > 0.0 && h <= 60.0) {
                bail!("--horizon must be in (0, 60] s, got {h}");
            }
        }
        if !(args.leg_gain_scale.is_finite() && args.leg_gain_scale > 0.0) {
            bail!("--leg-gain-scale must be > 0, got {}", args.leg_gain_scale);
        }
        if let Some(f) = args.push {
            if !(f.is_finite() && f >= 0.0) {
                bail!("--push must be >= 0 newtons, got {f}");
            }
            if !args.push_time.unwrap_or(0.0).is_finite() {
                bail!(
                    "--push-time must be a finite kick time in seconds, got {}",
                    args.push_time.unwrap_or(0.0)
                );
            }
            if !args.push_direction.unwrap_or(0.0).is_finite() {
                bail!(
                    "--push-direction must be a finite angle in degrees, got {}",
                    args.push_direction.unwrap_or(0.0)
                );
            }
        }
        for (flag, v) in [
            ("--noise-orientation", args.noise_orientation),
            ("--noise-gyro", args.noise_gyro),
            ("--noise-joints", args.noise_joints),
            ("--noise-cleats", args.noise_cleats),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                bail!("{flag}: the noise std must be finite and >= 0, got {v}");
            }
        }
        if args.video.is_some() && args.scene.is_some() {
            bail!("--video films the training scene; it cannot be combined with --scene");
        }
        if let Some(v) = &args.video {
            let ext = v
                .extension()
                .map(|e| e.to_string_lossy().to_lowercase())
                .unwrap_or_default();
            if ext != "mp4" && ext != "gif" {
                bail!(
                    "--video {}: the format is chosen by the extension: .mp4 or .gif",
                    v.display()
                );
            }
        }
        for (flag, p) in [
            ("--csv", &args.csv),
            ("--json", &args.json),
            ("--states", &args.states),
            ("--video", &args.video),
        ] {
            if let Some(p) = p {
                kick_engine::atomic::check_writable(p)
                    .with_context(|| format!("{flag}: cannot write {}", p.display()))?;
            }
        }
        Ok(())
    }

    pub fn run(args: &PlayArgs) -> Result<()> {
        check(args)?;
        let src = args.source.resolve()?;
        let cfg = &src.cfg.config;
        let trained = src.trained.as_ref().unwrap_or(&cfg.sim);
        let settings = settings(args, cfg, trained)?;
        let scene_path = args
            .scene
            .clone()
            .unwrap_or_else(|| crate::paths::project_root().join("assets/wolfgang/scene.xml"));
        let mut scene = Scene::load(&scene_path, settings)?;
        let noise = SensorNoise {
            orientation: args.noise_orientation.to_radians(),
            gyro: args.noise_gyro,
            joints: args.noise_joints,
            cleats: args.noise_cleats,
        };
        let options = EpisodeOptions {
            horizon_s: args.horizon.unwrap_or(cfg.sim.horizon_s),
            early_termination: cfg.env.early_termination,
            latency_steps: args.latency as usize,
            noise,
            seed: args.seed,
            push: args.push.map(|force| Push {
                force,
                start: args.push_time.unwrap_or(1.0),
                direction: args.push_direction.unwrap_or(0.0).to_radians(),
                window: kick_sim::Push::THESIS_WINDOW_S,
                thesis: args.thesis_push,
            }),
            record_states: args.states.is_some() || args.video.is_some(),
        };
        // Only the stabiliser reads the cleat geometry.
        let cleats = if args.stabilize {
            Some(scene.cleat_positions()?)
        } else {
            None
        };
        let policy = match &src.policy {
            Some(path) => Some(Policy::load(path)?),
            None => None,
        };
        // A fresh controller per episode (the stabiliser's PIDs and the engine's IK seed start over).
        let make = || -> Result<(String, Box<dyn Controller + '_>)> {
            Ok(match &src.policy {
                Some(path) => {
                    let policy = policy.clone().expect("loaded above");
                    let m = policy.metadata();
                    if m.rates.physics_hz != settings.physics_hz
                        || m.rates.control_hz != settings.control_hz
                    {
                        bail!(
                        "the policy was trained at {} Hz physics / {} Hz control, the config says {} / {}",
                        m.rates.physics_hz, m.rates.control_hz, settings.physics_hz, settings.control_hz
                    );
                    }
                    let label = format!(
                        "policy {} ({}, {} action, {:?} network)",
                        path.display(),
                        m.observation.name,
                        m.action.kind,
                        m.layers
                    );
                    (label, Box::new(PolicyController::new(policy, &src.traj)?))
                }
                None if args.stabilize => {
                    let mut gains = src.traj.meta.kick_params.stabilizer;
                    let pid = |v: [f64; 3]| kick_engine::params::PidGains {
                        p: v[0],
                        i: v[1],
                        d: v[2],
                    };
                    if let Some(v) = args.pid_x {
                        gains.pid_x = pid(v);
                    }
                    if let Some(v) = args.pid_y {
                        gains.pid_y = pid(v);
                    }
                    let label = format!(
                    "the demonstration, closed loop: the engine online with its CoP stabiliser (x PID {:?}, y PID {:?})",
                    [gains.pid_x.p, gains.pid_x.i, gains.pid_x.d],
                    [gains.pid_y.p, gains.pid_y.i, gains.pid_y.d]
                );
                    let c = StabilizedDemonstration::new(
                        &src.traj,
                        &gains,
                        cleats.expect("read when stabilising"),
                        settings.control_hz,
                    )?;
                    (label, Box::new(c))
                }
                None if args.stand => (
                    "no kick: the kick's start pose held (both feet down)".into(),
                    Box::new(Demonstration::standing(&src.traj)),
                ),
                None => (
                    "the demonstration (reference joint targets, open loop)".into(),
                    Box::new(Demonstration::new(&src.traj)),
                ),
            })
        };
        let (label, mut controller) = make()?;
        let episode = kick_sim::run_episode(&mut scene, &src.traj, controller.as_mut(), &options)?;
        print_summary(&label, &settings, &options, &episode);
        let many = (args.episodes > 1).then(|| -> Result<serde_json::Value> {
            let draws = kick_sim::episode::push_draws(args.episodes as usize, args.seed, src.traj.meta.duration);
            let mut rows = Vec::new();
            for (i, (t, d)) in draws.into_iter().enumerate() {
                let mut o = options.clone();
                o.seed = args.seed + i as u64;
                o.record_states = false;
                if let Some(p) = o.push.as_mut() {
                    p.start = args.push_time.unwrap_or(t);
                    p.direction = args.push_direction.map_or(d, f64::to_radians);
                }
                let (_, mut c) = make()?;
                let e = kick_sim::run_episode(&mut scene, &src.traj, c.as_mut(), &o)?;
                rows.push(json!({
                    "push_time": o.push.map(|p| p.start), "push_direction_rad": o.push.map(|p| p.direction),
                    "ball_distance": e.summary.ball_distance, "fell": e.summary.fell,
                    "fall_time": e.summary.fall_time, "time_to_stability": e.summary.time_to_stability,
                }));
            }
            let n = rows.len() as f64;
            let falls = rows.iter().filter(|r| r["fell"] == true).count();
            let balls: Vec<f64> = rows.iter().map(|r| r["ball_distance"].as_f64().unwrap_or(0.0)).collect();
            let mean = balls.iter().sum::<f64>() / n;
            let std = (balls.iter().map(|b| (b - mean).powi(2)).sum::<f64>() / n).sqrt();
            println!(
                "  over {} episodes{}: fell {falls} of {} ({:.0} %), ball distance {mean:.3} +- {std:.3} m",
                rows.len(),
                if options.push.is_some() { " (pushed)" } else { "" },
                rows.len(),
                100.0 * falls as f64 / n
            );
            Ok(json!({"episodes": rows.len(), "falls": falls, "fall_rate": falls as f64 / n,
                      "ball_distance": {"mean": mean, "std": std}, "per_episode": rows}))
        }).transpose()?;
        if let Some(p) = &args.csv {
            kick_engine::atomic::write_atomic(p, csv(&episode).as_bytes())?;
            println!("wrote {}", p.display());
        }
        if let Some(p) = &args.json {
            let mut v = result_json(args, &src, &scene_path, &settings, &options, &episode);
            if let Some(m) = &many {
                v["episodes"] = m.clone();
            }
            kick_engine::atomic::write_atomic(p, serde_json::to_string_pretty(&v)?.as_bytes())?;
            println!("wrote {}", p.display());
        }
        if let (Some(p), Some(states)) = (&args.states, &episode.states) {
            kick_engine::atomic::write_atomic(p, &states_file(&episode, states, &settings)?)?;
            println!("wrote {}", p.display());
        }
        if let (Some(p), Some(states)) = (&args.video, &episode.states) {
            let qpos: Vec<serde_json::Value> = states.qpos.iter().map(|q| json!(q)).collect();
            let mut time = vec![0.0];
            time.extend(episode.steps.iter().map(|r| r.time));
            let label = if src.policy.is_some() {
                "policy, MuJoCo C"
            } else {
                "demonstration, MuJoCo C"
            };
            let mut kw = serde_json::Map::new();
            kw.insert("label".into(), label.into());
            #[derive(serde::Deserialize)]
            struct Filmed {
                frames: u64,
                gl: String,
            }
            let r: Filmed = serde_json::from_value(crate::inputs::call_python(
                &src,
                "render_states",
                &[json!(qpos), json!(time), json!(p.to_string_lossy())],
                &kw,
            )?)
            .context("the renderer's result is malformed")?;
            println!(
                "wrote {} ({} frames, OpenGL: {})",
                p.display(),
                r.frames,
                r.gl
            );
        }
        Ok(())
    }

    fn print_summary(label: &str, s: &SimSettings, o: &EpisodeOptions, e: &Episode) {
        let m = &e.summary;
        println!(
            "play: MuJoCo C {MUJOCO_VERSION} in Rust, {} Hz physics / {} Hz control, Newton {} / {} iterations{}, leg kp x{}{}{}",
            s.physics_hz, s.control_hz, s.solver_iterations, s.ls_iterations,
            if s.friction_cone == FrictionCone::Elliptic { ", elliptic cone" } else { "" },
            s.leg_gain_scale,
            if o.latency_steps > 0 { format!(", latency {} physics steps", o.latency_steps) } else { String::new() },
            if o.noise.is_none() { String::new() } else { ", sensor noise".into() },
        );
        println!("  {label}");
        if let Some(p) = o.push {
            println!(
                "  push {} N at {:.2} s towards {:.0} deg for {:.3} s{}",
                p.force,
                p.start,
                p.direction.to_degrees(),
                p.window,
                if p.thesis {
                    " (thesis push: first physics step of each control step)"
                } else {
                    ""
                }
            );
        }
        println!("  ball distance       {:.3} m", m.ball_distance);
        match m.fall_time {
            Some(t) => println!("  fallen              yes, at {t:.3} s"),
            None => println!("  fallen              no"),
        }
        match m.time_to_stability {
            Some(t) => println!("  time to stability   {t:.3} s"),
            None => println!("  time to stability   - (fell)"),
        }
        println!("  max trunk tilt      {:.1} deg", m.max_tilt.to_degrees());
        let (p50, p99, max) = e.runtime_percentiles();
        println!(
            "  runtime per control step (observation + policy + decoding): p50 {p50:.1} us, p99 {p99:.1} us, max {max:.1} us over {} steps",
            m.control_steps
        );
        println!(
            "  physics: {} steps in {:.3} s ({:.0} steps/s, loop included)",
            m.physics_steps,
            m.wall_s,
            m.physics_steps as f64 / m.wall_s.max(1e-9)
        );
    }

    fn result_json(
        args: &PlayArgs,
        src: &crate::inputs::Source,
        scene: &std::path::Path,
        s: &SimSettings,
        o: &EpisodeOptions,
        e: &Episode,
    ) -> serde_json::Value {
        let m = &e.summary;
        let (p50, p99, max) = e.runtime_percentiles();
        json!({
            "format": "deepkick.play",
            "version": 1,
            "source": if src.policy.is_some() { "policy" } else if args.stand { "stand" } else { "demonstration" },
            "stabilize": args.stabilize,
            "policy": src.policy.as_ref().map(|p| p.display().to_string()),
            "config_digest": src.cfg.digest(),
            "scene": scene.display().to_string(),
            "mujoco": MUJOCO_VERSION,
            "settings": {
                "physics_hz": s.physics_hz, "control_hz": s.control_hz,
                "solver_iterations": s.solver_iterations, "ls_iterations": s.ls_iterations,
                "leg_gain_scale": s.leg_gain_scale, "horizon_s": o.horizon_s,
                "friction_cone": s.friction_cone.as_str(),
                "early_termination": o.early_termination, "latency_steps": o.latency_steps,
                "noise": {"orientation_rad": o.noise.orientation, "gyro": o.noise.gyro,
                          "joints": o.noise.joints, "cleats": o.noise.cleats},
                "seed": args.seed,
                "push": o.push.map(|p| json!({"force": p.force, "start": p.start,
                                              "direction_rad": p.direction, "window_s": p.window,
                                              "mode": if p.thesis { "thesis" } else { "window" }})),
            },
            "ball_distance": m.ball_distance,
            "fell": m.fell,
            "fall_time": m.fall_time,
            "time_to_stability": m.time_to_stability,
            "max_tilt": m.max_tilt,
            "control_steps": m.control_steps,
            "physics_steps": m.physics_steps,
            "wall_s": m.wall_s,
            "runtime_us": {"p50": p50, "p99": p99, "max": max},
            "trunk_pos": e.steps.iter().map(|r| r.trunk_pos).collect::<Vec<_>>(),
            "time": e.steps.iter().map(|r| r.time).collect::<Vec<_>>(),
        })
    }

    fn csv(e: &Episode) -> String {
        let n_obs = e.steps.first().map_or(0, |s| s.observation.len());
        let n_act = e.steps.first().map_or(0, |s| s.action.len());
        let mut out = String::from("time");
        for i in 0..n_obs {
            let _ = write!(out, ",obs_{i}");
        }
        for i in 0..n_act {
            let _ = write!(out, ",action_{i}");
        }
        for j in LEG_JOINTS {
            let _ = write!(out, ",target_{j}");
        }
        for j in LEG_JOINTS {
            let _ = write!(out, ",q_{j}");
        }
        out.push_str(",trunk_x,trunk_y,trunk_z,roll,pitch,tilt,ball_x,ball_y,ball_z,ball_distance,fallen,runtime_us\n");
        for r in &e.steps {
            let _ = write!(out, "{:.6}", r.time);
            for v in &r.observation {
                let _ = write!(out, ",{v}");
            }
            for v in &r.action {
                let _ = write!(out, ",{v}");
            }
            for v in r.targets.iter().chain(&r.joints).chain(&r.trunk_pos) {
                let _ = write!(out, ",{v:.6}");
            }
            for v in [r.roll, r.pitch, r.tilt] {
                let _ = write!(out, ",{v:.6}");
            }
            for v in r.ball.iter().chain(std::iter::once(&r.ball_distance)) {
                let _ = write!(out, ",{v:.6}");
            }
            let _ = writeln!(out, ",{},{:.2}", u8::from(r.fallen), r.runtime_us);
        }
        out
    }

    fn f64_bytes<'a>(v: impl Iterator<Item = &'a f64>) -> Vec<u8> {
        v.flat_map(|x| x.to_le_bytes()).collect()
    }

    fn states_file(e: &Episode, st: &States, s: &SimSettings) -> Result<Vec<u8>> {
        use safetensors::tensor::{Dtype, TensorView};
        let n = st.readings.len();
        let nq = st.qpos.first().map_or(0, Vec::len);
        let nv = st.qvel.first().map_or(0, Vec::len);
        let sub = st.cleats.first().map_or(0, Vec::len);
        let n_obs = e.steps.first().map_or(0, |r| r.observation.len());
        let n_act = e.steps.first().map_or(0, |r| r.action.len());
        let mut time = vec![0.0];
        time.extend(e.steps.iter().map(|r| r.time));
        let f64s: Vec<(&str, Vec<usize>, Vec<u8>)> = vec![
            ("time", vec![n + 1], f64_bytes(time.iter())),
            ("qpos", vec![n + 1, nq], f64_bytes(st.qpos.iter().flatten())),
            ("qvel", vec![n + 1, nv], f64_bytes(st.qvel.iter().flatten())),
            (
                "orientation",
                vec![n, 4],
                f64_bytes(st.readings.iter().flat_map(|r| r.orientation.iter())),
            ),
            (
                "gyro",
                vec![n, 3],
                f64_bytes(st.readings.iter().flat_map(|r| r.gyro.iter())),
            ),
            (
                "joints",
                vec![n, 12],
                f64_bytes(st.readings.iter().flat_map(|r| r.joints.iter())),
            ),
            (
                "cleats_read",
                vec![n, 8],
                f64_bytes(st.readings.iter().flat_map(|r| r.cleats.iter())),
            ),
            (
                "cleats",
                vec![n, sub, 8],
                f64_bytes(st.cleats.iter().flatten().flatten()),
            ),
        ];
        let f32s: Vec<(&str, Vec<usize>, Vec<u8>)> = vec![
            (
                "observation",
                vec![n, n_obs],
                e.steps
                    .iter()
                    .flat_map(|r| r.observation.iter())
                    .flat_map(|x| x.to_le_bytes())
                    .collect(),
            ),
            (
                "action",
                vec![n, n_act],
                e.steps
                    .iter()
                    .flat_map(|r| r.action.iter())
                    .flat_map(|x| x.to_le_bytes())
                    .collect(),
            ),
        ];
        let mut views = Vec::new();
        for (name, shape, bytes) in &f64s {
            views.push((
                name.to_string(),
                TensorView::new(Dtype::F64, shape.clone(), bytes)?,
            ));
        }
        for (name, shape, bytes) in &f32s {
            views.push((
                name.to_string(),
                TensorView::new(Dtype::F32, shape.clone(), bytes)?,
            ));
        }
        let meta = json!({
            "format": "deepkick.play_states", "version": 1,
            "joint_order": LEG_JOINTS, "cleats": kick_policy::CLEATS,
            "physics_hz": s.physics_hz, "control_hz": s.control_hz,
        });
        let meta = HashMap::from([("deepkick".to_string(), meta.to_string())]);
        Ok(safetensors::serialize(views, Some(meta))?)
    }
}
