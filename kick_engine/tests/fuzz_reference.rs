//! The reference reader never panics on generated inputs (20k here; `cargo run --release -p
//! kick_engine --example fuzz_reference -- 1000000` runs more).
#[path = "common/fuzz.rs"]
mod fuzz;
use fuzz::{mutate, Rng};
use kick_engine::reference::{generate, ReferenceTrajectory, SamplingOptions};

#[test]
fn reader_survives_mutated_files() {
    let m = kick_engine::model::RobotModel::load_default().unwrap();
    let t = generate(
        &m,
        &kick_engine::params::KickParams::thesis(),
        &kick_engine::engine::KickGoal::thesis(),
        &SamplingOptions::default(),
    )
    .unwrap();
    let base = t.to_safetensors().unwrap();
    let mut rng = Rng::new(1);
    let (mut ok, mut rejected) = (0, 0);
    for _ in 0..20_000 {
        match ReferenceTrajectory::from_safetensors(&mutate(&base, &mut rng)) {
            Ok(r) => {
                // Whatever is accepted is a consistent trajectory.
                assert_eq!(r.joint_pos.len(), r.len());
                assert_eq!(r.trunk.len(), r.len());
                ok += 1
            }
            Err(_) => rejected += 1,
        }
    }
    assert!(rejected > 10_000 && ok > 0, "ok {ok}, rejected {rejected}");
}
