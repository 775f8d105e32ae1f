//! Long fuzz run of `Policy::from_bytes`: `cargo run --release -p kick_policy --example
//! fuzz_from_bytes -- [CASES] [SEED]` (default 1,000,000 cases, seed 1).

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "../tests/common/fuzz.rs"]
mod fuzz_cases;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map(|a| a.parse().expect("CASES must be an integer"))
        .unwrap_or(1_000_000);
    let seed: u64 = args
        .next()
        .map(|a| a.parse().expect("SEED must be an integer"))
        .unwrap_or(1);
    let stats = fuzz_cases::run(n, seed);
    println!("{n} cases, no panic: {stats:?}");
}
