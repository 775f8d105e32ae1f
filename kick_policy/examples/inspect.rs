//! Prints a summary of a policy file, or the reason it is rejected:
//! `cargo run -p kick_policy --example inspect -- path/to/policy.safetensors`.

use kick_policy::{Actor, ObservationBuilder, Policy, SensorReadings};

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: inspect POLICY.safetensors");
        std::process::exit(2);
    };
    let policy = match Policy::load(&path) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let m = policy.metadata();
    println!("{path}");
    println!(
        "  observation: {} {:?} (size {})",
        m.observation.name, m.observation.components, m.observation.size
    );
    println!(
        "  layers: {:?}, activation {}, obs_clip {}",
        m.layers,
        m.activation.name(),
        m.obs_clip
    );
    println!(
        "  rates: {} Hz physics, {} Hz control",
        m.rates.physics_hz, m.rates.control_hz
    );
    println!("  joint order: {:?}", m.action.joint_order);
    println!(
        "  created by {:?}, config {}, reference {}",
        m.created_by, m.config_digest, m.reference_digest
    );
    match ObservationBuilder::for_policy(&policy) {
        Ok(mut builder) => {
            // Upright and at rest at the kick start: a quick smoke test of the whole chain.
            let mut obs = vec![0.0f32; builder.size()];
            builder
                .build(&SensorReadings::default(), &mut obs)
                .expect("default readings are valid");
            let mut actor = Actor::new(policy);
            let mut action = [0.0f32; 12];
            actor
                .act(&obs, &mut action)
                .expect("sizes checked by the builder");
            println!("  action at rest, t = 0: {action:?}");
            println!(
                "  joint targets (rad): {:?}",
                actor.joint_targets(&action).expect("12 values")
            );
        }
        Err(e) => println!("  (no observation builder: {e})"),
    }
}
