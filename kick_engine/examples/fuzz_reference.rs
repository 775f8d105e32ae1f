//! Robustness run of the reference reader: `cargo run --release -p kick_engine --example fuzz_reference -- N`.
#[path = "../tests/common/fuzz.rs"]
mod fuzz;
use fuzz::{mutate, Rng};
use kick_engine::reference::{generate, ReferenceTrajectory, SamplingOptions};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let m = kick_engine::model::RobotModel::load_default().unwrap();
    let t = generate(
        &m,
        &kick_engine::params::KickParams::thesis(),
        &kick_engine::engine::KickGoal::thesis(),
        &SamplingOptions::default(),
    )
    .unwrap();
    let base = t.to_safetensors().unwrap();
    let mut rng = Rng::new(42);
    let start = std::time::Instant::now();
    let mut accepted = 0usize;
    for _ in 0..n {
        if ReferenceTrajectory::from_safetensors(&mutate(&base, &mut rng)).is_ok() {
            accepted += 1;
        }
    }
    println!(
        "{n} inputs, {accepted} accepted, {} rejected, no panic, {:.1} s",
        n - accepted,
        start.elapsed().as_secs_f64()
    );
}
