//! Times `Actor::act` for the thesis network (512x512, ReLU) with 1, 3 and 6 inputs
//! (PhaseState, OrientationState, GyroState). Run: `cargo bench -p kick_policy --bench act`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use kick_policy::{Actor, Policy};

fn main() {
    // `cargo test --benches` passes --bench-less args; keep that run short.
    let quick = !std::env::args().any(|a| a == "--bench");
    let iters: u32 = if quick { 200 } else { 20_000 };
    println!("act() on a 512x512 ReLU policy, {iters} calls per run, best of 5 runs");
    for state in ["PhaseState", "OrientationState", "GyroState"] {
        let f = common::PolicyFile::random(state, &[512, 512], "relu", 42);
        let policy = Policy::from_bytes(&f.to_bytes()).expect("bench policy is valid");
        let n = policy.obs_size();
        let mut actor = Actor::new(policy);
        let mut out = [0.0f32; 12];
        let mut obs = vec![0.0f32; n];
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let start = Instant::now();
            for k in 0..iters {
                // Vary the input so the work cannot be hoisted out of the loop.
                obs[0] = (k % 90) as f32 / 90.0;
                actor.act(black_box(&obs), &mut out).expect("act");
                black_box(&out);
            }
            best = best.min(start.elapsed().as_secs_f64() / iters as f64);
        }
        println!("{state:>17} ({n} inputs): {:8.2} us per call", best * 1e6);
    }
}
