//! Benchmarks (not tests): one leg IK solve, and the whole reference kick at 240 Hz including IK.
//! `cargo bench -p kick_engine --bench engine`; figures go to BENCHMARKS.md.
use kick_engine::engine::KickGoal;
use kick_engine::ik::{stance, LegIk};
use kick_engine::joints::Side;
use kick_engine::model::RobotModel;
use kick_engine::params::KickParams;
use kick_engine::reference::{generate, SamplingOptions};
use std::hint::black_box;
use std::time::Instant;

/// Best-of-`rounds` mean time per call, in microseconds.
fn time<F: FnMut()>(rounds: usize, iters: usize, mut f: F) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let t = Instant::now();
        for _ in 0..iters {
            f();
        }
        best = best.min(t.elapsed().as_secs_f64() * 1e6 / iters as f64);
    }
    best
}

fn main() {
    let m = RobotModel::load_default().unwrap();
    let start = stance(&m, 0.05, 0.10, 0.40).unwrap();
    let ik = LegIk::new(m.leg_chain(Side::Left).unwrap());
    // Goals from random configurations around walkready: cold solve (closed-form seed + Newton).
    let mut goals = Vec::new();
    let mut state = 12345u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64) - 0.5
    };
    for _ in 0..256 {
        let q: [f64; 6] = std::array::from_fn(|k| start[k] + 0.6 * rnd());
        goals.push((ik.chain().fk(&q), q));
    }
    let mut i = 0;
    let cold = time(5, 20_000, || {
        let (g, _) = &goals[i % goals.len()];
        black_box(ik.solve(black_box(g), None).ok());
        i += 1;
    });
    // Warm solve along a trajectory: seeded by a nearby solution.
    let warm = time(5, 20_000, || {
        let (g, q) = &goals[i % goals.len()];
        let seed: [f64; 6] = std::array::from_fn(|k| q[k] + 0.01);
        black_box(ik.solve(black_box(g), Some(&seed)).ok());
        i += 1;
    });
    let p = KickParams::thesis();
    let g = KickGoal::thesis();
    let opts = SamplingOptions {
        rate_hz: 240.0,
        start,
    };
    let full = time(5, 20, || {
        black_box(generate(&m, &p, &g, &opts).unwrap());
    });
    let opts30 = SamplingOptions {
        rate_hz: 30.0,
        start,
    };
    let full30 = time(5, 100, || {
        black_box(generate(&m, &p, &g, &opts30).unwrap());
    });
    println!("ik_solve_cold_us        {cold:.2}");
    println!("ik_solve_seeded_us      {warm:.2}");
    println!("reference_240hz_ms      {:.3}  (394 samples: one IK solve per leg each, velocities through the Jacobian)", full / 1000.0);
    println!("reference_30hz_ms       {:.3}", full30 / 1000.0);
}
