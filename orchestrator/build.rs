//! Bake an rpath to the build interpreter's libpython into the binary, so the embedded Python is the
//! one pyo3 was built against (and not, e.g., a distribution libpython found through the ld cache),
//! and remember that interpreter and its version for creating a matching venv at run time.
fn main() {
    let cfg = pyo3_build_config::get();
    if let Some(dir) = cfg.lib_dir() {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
    let exe = cfg.executable().map(|s| s.to_string()).unwrap_or_default();
    println!("cargo:rustc-env=DEEPKICK_BUILD_PYTHON={exe}");
    println!(
        "cargo:rustc-env=DEEPKICK_BUILD_PYTHON_VERSION={}.{}",
        cfg.version().major,
        cfg.version().minor
    );
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    println!("cargo:rerun-if-env-changed=PYO3_CONFIG_FILE");
    // `play` links MuJoCo C from target/mujoco-lib (kick_sim/build.rs); the binary finds it there.
    if std::env::var_os("CARGO_FEATURE_PLAY").is_some() {
        if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
        }
    }
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
}
