//! The MuJoCo C library comes from the Python environment: `orchestrator setup` copies the pinned
//! wheel's `libmujoco.so.3.17.0` into `target/mujoco-lib/` (MUJOCO_DYNAMIC_LINK_DIR, set in
//! .cargo/config.toml), where mujoco-rs links it. The rpath lets this crate's tests and examples find
//! it at run time; binaries of other crates that use kick_sim emit the same rpath themselves (a
//! library's link arguments do not reach its dependents).
fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) => {
            if !std::path::Path::new(&dir).join("libmujoco.so").exists() {
                panic!(
                    "no MuJoCo C library in {dir}: run `cargo run --release -p orchestrator -- setup` \
                     first (it creates the Python environment and copies the pinned mujoco wheel's \
                     libmujoco there), then build again"
                );
            }
            // Applies to this package's tests, examples and benches (the rlib is not linked).
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
        }
        Err(_) => println!(
            "cargo:warning=MUJOCO_DYNAMIC_LINK_DIR is not set (.cargo/config.toml sets it to target/mujoco-lib)"
        ),
    }
}
