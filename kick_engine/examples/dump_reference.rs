//! Write the default reference kick to a folder (the orchestrator's `reference` command does more).
fn main() {
    let out =
        std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "runs/ref".into()));
    std::fs::create_dir_all(&out).unwrap();
    let model = kick_engine::model::RobotModel::load_default().unwrap();
    let start = kick_engine::ik::stance(&model, 0.05, 0.10, 0.40).unwrap();
    let opts = kick_engine::reference::SamplingOptions {
        rate_hz: 30.0,
        start,
    };
    let r = kick_engine::reference::generate(
        &model,
        &kick_engine::params::KickParams::thesis(),
        &kick_engine::engine::KickGoal::thesis(),
        &opts,
    )
    .unwrap();
    r.write_safetensors(&out.join("reference.safetensors"))
        .unwrap();
    r.write_csv(&out.join("reference.csv")).unwrap();
    println!("{} samples, t_k {:.3}", r.len(), r.t_kick());
}
