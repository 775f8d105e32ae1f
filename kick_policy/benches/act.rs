//! Times `Actor::act` for the thesis network (512x512, ReLU) with 1, 3 and 6 inputs
//! (PhaseState, OrientationState, GyroState), and one whole control step on the robot for the
//! richest state: ComprehensiveState observation (foot FK, pressure filter over 8 physics samples),
//! `act`, and a Cartesian action decoded through the leg IK.
//! Run: `cargo bench -p kick_policy --bench act`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use kick_policy::{ActionDecoder, ActionSpec, Actor, ObservationBuilder, Policy, SensorReadings};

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
    control_step(iters);
}

/// Best-of-5 mean time per call of `f`, in microseconds.
fn time_us(iters: u32, mut f: impl FnMut(u32)) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        for k in 0..iters {
            f(k);
        }
        best = best.min(start.elapsed().as_secs_f64() / iters as f64);
    }
    best * 1e6
}

fn control_step(iters: u32) {
    let f = common::PolicyFile::random("ComprehensiveState", &[512, 512], "relu", 7);
    let policy = Policy::from_bytes(&f.to_bytes()).expect("bench policy is valid");
    let mut builder = ObservationBuilder::for_policy(&policy).expect("builder");
    let mut actor = Actor::new(policy);
    let model = kick_engine::model::RobotModel::load_default().expect("project URDF");
    let (low, high): (Vec<f64>, Vec<f64>) = kick_engine::joints::LEG_JOINTS
        .iter()
        .map(|n| {
            let j = model.joint(n).expect("leg joint");
            (j.lower, j.upper)
        })
        .unzip();
    let spec: ActionSpec =
        serde_json::from_value(common::cartesian_action(&low, &high, model.digest())).unwrap();
    let walkready = kick_engine::ik::stance(&model, 0.05, 0.10, 0.40).expect("walkready stance");
    let mut decoder = ActionDecoder::new(&spec, walkready).expect("decoder");
    let mut obs = vec![0.0f32; builder.size()];
    let mut action = [0.0f32; 12];
    let readings = |k: u32| SensorReadings {
        orientation: [1.0, 0.001 * (k % 50) as f64, 0.0, 0.0],
        gyro: [0.1, 0.2, 0.3],
        time: 0.01 * (k % 160) as f64,
        duration: 1.64,
        joint_positions: walkready,
        cleat_forces: [8.0; 8],
    };
    let build = time_us(iters, |k| {
        for _ in 0..8 {
            builder.push_pressure(&[8.0 + (k % 3) as f64; 8]).unwrap();
        }
        builder.build(black_box(&readings(k)), &mut obs).unwrap();
    });
    let act = time_us(iters, |_| {
        actor.act(black_box(&obs), &mut action).unwrap();
    });
    // Small actions around the box centre: reachable, so every decode solves both legs.
    let decode = time_us(iters, |k| {
        let mut a = [0.0f32; 12];
        a[0] = 0.001 * (k % 100) as f32;
        let d = decoder.decode(black_box(&a)).unwrap();
        assert!(d.applied, "the benchmark's actions must be reachable");
        black_box(d);
    });
    println!(
        "ComprehensiveState control step: observation {build:.2} us + act {act:.2} us + Cartesian decode {decode:.2} us = {:.2} us",
        build + act + decode
    );
}
