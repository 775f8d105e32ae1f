//! `Policy::from_bytes` must return an error, never panic, on random and mutated byte strings.
//! 20k cases here; `cargo run --release -p kick_policy --example fuzz_from_bytes -- 1000000` runs more.

mod common;

#[path = "common/fuzz.rs"]
mod fuzz_cases;

#[test]
fn from_bytes_never_panics_on_mutated_input() {
    let stats = fuzz_cases::run(20_000, 0xdeadbeef);
    // The generator must actually reach deep into the loader, not only fail at the header.
    assert!(stats.valid > 0, "{stats:?}");
    assert!(stats.past_safetensors > 1_000, "{stats:?}");
    assert!(stats.not_safetensors > 1_000, "{stats:?}");
}
