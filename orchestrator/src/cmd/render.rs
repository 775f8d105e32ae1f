//! `orchestrator render`: film one kick (policy or demonstration) with MuJoCo's renderer, headless, with
//! the reference motion drawn as a transparent ghost robot; writes an mp4 or gif (`jax_env.evaluation.render`).

use crate::inputs::{call_python, PushArgs, SourceArgs};
use anyhow::{bail, Context, Result};
use serde_json::Value;
use std::path::PathBuf;

/// Arguments of `orchestrator render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub source: SourceArgs,
    /// Output video: .mp4 (H.264, needs imageio-ffmpeg) or .gif. Written to a temporary file and
    /// renamed, so a failed render leaves no partial video.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Frame width [px] (even for mp4).
    #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(16..=4096))]
    pub width: u32,
    /// Frame height [px] (even for mp4).
    #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u32).range(16..=4096))]
    pub height: u32,
    /// Frames per second of episode time (30 = the control rate, real-time playback; other rates
    /// interpolate between the simulated control steps).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Film only the first SECONDS of the episode (default: all of it, until the 3 s horizon or a fall).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Camera: "kick" keeps the robot and the ball in view (it looks at their midpoint and backs off
    /// as the ball rolls away); "robot" follows the trunk at a fixed distance.
    #[arg(long, value_enum, default_value_t = Camera::Kick)]
    pub camera: Camera,
    /// Leave out the transparent ghost robot that follows the reference motion.
    #[arg(long)]
    pub no_ghost: bool,
    #[command(flatten)]
    pub push: PushArgs,
}

/// The camera of `render --camera`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Camera {
    /// Robot and ball in view.
    Kick,
    /// Follow the trunk.
    Robot,
}

impl Camera {
    fn as_str(self) -> &'static str {
        match self {
            Camera::Kick => "kick",
            Camera::Robot => "robot",
        }
    }
}

/// Run the command.
pub fn run(args: &Args) -> Result<()> {
    let ext = args
        .out
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext != "mp4" && ext != "gif" {
        bail!(
            "{}: the video format is chosen by the extension: .mp4 or .gif",
            args.out.display()
        );
    }
    if ext == "mp4" && (args.width % 2 == 1 || args.height % 2 == 1) {
        bail!(
            "--width {} --height {}: mp4 (H.264) needs an even width and height (or write a .gif)",
            args.width,
            args.height
        );
    }
    if !(args.fps > 0.0 && args.fps <= 240.0) {
        bail!("--fps must be in (0, 240], got {}", args.fps);
    }
    if let Some(d) = args.duration {
        if !(d > 0.0 && d.is_finite()) {
            bail!("--duration must be a positive number of seconds, got {d}");
        }
    }
    kick_engine::atomic::check_writable(&args.out).context("--out: cannot write the video")?;
    let src = args.source.resolve()?;
    eprintln!(
        "simulating the episode (compiling first; about a minute on CPU), then rendering {}x{} at {} fps ...",
        args.width, args.height, args.fps
    );
    let mut kw = serde_json::Map::new();
    kw.insert("width".into(), args.width.into());
    kw.insert("height".into(), args.height.into());
    kw.insert("fps".into(), args.fps.into());
    kw.insert(
        "duration".into(),
        args.duration.map(Value::from).unwrap_or(Value::Null),
    );
    kw.insert("ghost".into(), (!args.no_ghost).into());
    kw.insert("camera".into(), args.camera.as_str().into());
    kw.insert(
        "push".into(),
        args.push.push.map(Value::from).unwrap_or(Value::Null),
    );
    kw.insert("push_mode".into(), args.push.mode().into());
    kw.insert("seed".into(), args.push.seed.into());
    let out = args.out.to_string_lossy().into_owned();
    let r: Rendered = serde_json::from_value(call_python(&src, "render", &[out.into()], &kw)?)
        .map_err(|e| anyhow::anyhow!("the renderer's result is malformed: {e}"))?;
    let fall = match r.fall_time {
        Some(t) => format!("fell at {t:.2} s"),
        None => "did not fall".into(),
    };
    println!(
        "wrote {} ({} frames, {}x{}, {} fps, {:.2} s; OpenGL: {}{})",
        r.out,
        r.frames,
        r.width,
        r.height,
        r.fps,
        r.seconds,
        r.gl,
        if r.ghost {
            "; ghost = reference motion"
        } else {
            ""
        }
    );
    println!(
        "episode: ball {:.3} m from its start, {fall}; {}",
        r.ball_distance,
        src.physics_note()
    );
    Ok(())
}

/// What `jax_env.evaluation.render` returns.
#[derive(Debug, serde::Deserialize)]
struct Rendered {
    out: String,
    frames: u64,
    width: u64,
    height: u64,
    fps: f64,
    seconds: f64,
    gl: String,
    #[serde(default)]
    ghost: bool,
    ball_distance: f64,
    fall_time: Option<f64>,
}
