//! `orchestrator policy info|act`: inspect a policy file and run the Rust inference on it.

use anyhow::{Context, Result};
use kick_policy::{Actor, Policy};
use serde::Serialize;
use std::path::PathBuf;

/// What `policy act` prints (fields in this order).
#[derive(Serialize)]
struct ActOutput<'a, A: Serialize> {
    action: &'a [f32],
    applied: A,
    joint_targets: JointTargets<'a>,
}

/// Joint targets keyed by name in the policy's joint order (a JSON object keeps the order it is
/// written in; serde_json's own map would sort the names).
struct JointTargets<'a>(Vec<(&'a str, f64)>);

impl Serialize for JointTargets<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(k, v)| (k, v)))
    }
}

/// Policy subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum Cmd {
    /// Print what a policy.safetensors holds: observation layout, network, action mapping, provenance.
    Info {
        /// The policy file.
        file: PathBuf,
    },
    /// Run the Rust inference on one observation and print the action and the joint targets
    /// (Cartesian actions through the leg IK; if it fails, the walkready targets are kept, as a
    /// robot keeps its previous targets).
    Act {
        /// The policy file.
        file: PathBuf,
        /// The raw (unnormalised) observation as a JSON array, e.g. '[0.5]' for PhaseState.
        #[arg(long)]
        obs: String,
        /// Kick time [s] of the control instant the targets are for (the end of the control step);
        /// a residual action adds to the reference there. Joint and Cartesian actions ignore it.
        #[arg(long, default_value_t = 0.0)]
        time: f64,
    },
}

/// Run a policy subcommand.
pub fn run(cmd: &Cmd) -> Result<()> {
    match cmd {
        Cmd::Info { file } => {
            let p = Policy::load(file)?;
            p.check_joint_order(&kick_engine::joints::LEG_JOINTS)?;
            let m = p.metadata();
            println!("file           {}", file.display());
            println!(
                "observation    {} ({} values)",
                m.observation.name,
                p.obs_size()
            );
            for c in &m.observation.components {
                println!("  - {:<14} {}", c.name, c.size);
            }
            println!(
                "network        {:?} {} (obs clip {})",
                p.layer_sizes(),
                format!("{:?}", p.activation()).to_lowercase(),
                p.obs_clip()
            );
            println!(
                "action         {} ({} values) -> joint targets",
                m.action.kind,
                p.action_size()
            );
            for (i, j) in m.action.joint_order.iter().enumerate() {
                println!(
                    "  - {:<12} [{:+.4}, {:+.4}] rad",
                    j, m.action.low[i], m.action.high[i]
                );
            }
            if let Some(r) = &m.action.residual {
                let (lo, hi) = r
                    .scale
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), &s| (a.min(s), b.max(s)));
                println!(
                    "  residual: reference + [{lo:.3}, {hi:.3}] rad x a, reference table of {} samples over {:.3} s (read at the next control instant; --time)",
                    r.time.len(),
                    r.time.last().copied().unwrap_or(0.0) - r.time[0]
                );
            }
            println!(
                "rates          physics {} Hz (timestep {:.4} ms), control {} Hz ({} physics steps each)",
                m.rates.physics_hz,
                1000.0 / m.rates.physics_hz,
                m.rates.control_hz,
                (m.rates.physics_hz / m.rates.control_hz).round()
            );
            match &m.physics {
                Some(p) => println!("trained in     {} (tolerance {:e})", p.label(), p.tolerance),
                None => {
                    println!("trained in     MJX (a file written before the physics was recorded)")
                }
            }
            println!("config digest  {}", m.config_digest);
            println!(
                "reference      sha256 {} (docs/contracts.md)",
                m.reference_digest
            );
            println!("created by     {}", m.created_by);
            Ok(())
        }
        Cmd::Act { file, obs, time } => {
            let obs: Vec<f32> =
                serde_json::from_str(obs).context("--obs must be a JSON array of numbers")?;
            let p = Policy::load(file)?;
            p.check_joint_order(&kick_engine::joints::LEG_JOINTS)?;
            let mut actor = Actor::new(p);
            let mut action = vec![0.0f32; actor.policy().action_size()];
            actor.act(&obs, &mut action)?;
            let mut decoder = actor
                .policy()
                .action_decoder(kick_engine::joints::WALKREADY)?;
            let decoded = decoder.decode_at(&action, *time)?;
            let targets = decoded.targets;
            let out = ActOutput {
                action: &action,
                applied: decoded.applied,
                joint_targets: JointTargets(
                    actor
                        .policy()
                        .joint_order()
                        .iter()
                        .map(String::as_str)
                        .zip(targets)
                        .collect(),
                ),
            };
            println!("{}", serde_json::to_string_pretty(&out)?);
            Ok(())
        }
    }
}
