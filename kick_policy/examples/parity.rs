//! Compares this crate's forward pass with actions computed elsewhere (e.g. by JAX):
//! `cargo run -p kick_policy --example parity -- POLICY.safetensors CASES.safetensors [TOL]`.
//!
//! CASES holds F32 tensors `obs` (N, n_obs) and `action_mean` (N, n_act): the raw network output
//! before clipping. Prints the largest absolute difference; exits 1 above TOL (default 1e-5).

use kick_policy::{Actor, Policy};
use safetensors::{Dtype, SafeTensors};

fn matrix(st: &SafeTensors<'_>, name: &str) -> Result<(usize, usize, Vec<f32>), String> {
    let t = st.tensor(name).map_err(|e| format!("{name}: {e}"))?;
    if t.dtype() != Dtype::F32 || t.shape().len() != 2 {
        return Err(format!(
            "{name} must be a 2-D F32 tensor, got {} {:?}",
            t.dtype(),
            t.shape()
        ));
    }
    let v = t
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    Ok((t.shape()[0], t.shape()[1], v))
}

fn run(args: &[String]) -> Result<bool, String> {
    let [policy_path, cases_path, rest @ ..] = args else {
        return Err("usage: parity POLICY.safetensors CASES.safetensors [TOL]".into());
    };
    let tol: f32 = match rest.first() {
        Some(t) => t
            .parse()
            .map_err(|_| format!("TOL must be a number, got {t:?}"))?,
        None => 1e-5,
    };
    let policy = Policy::load(policy_path).map_err(|e| e.to_string())?;
    let bytes = std::fs::read(cases_path).map_err(|e| format!("cannot read {cases_path}: {e}"))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| format!("{cases_path}: {e}"))?;
    let (n, n_obs, obs) = matrix(&st, "obs")?;
    let (m, n_act, expected) = matrix(&st, "action_mean")?;
    if n != m || n_obs != policy.obs_size() || n_act != policy.action_size() {
        return Err(format!(
            "shapes obs ({n}, {n_obs}) and action_mean ({m}, {n_act}) do not fit the policy ({} -> {})",
            policy.obs_size(),
            policy.action_size()
        ));
    }
    let mut actor = Actor::new(policy);
    let mut out = vec![0.0f32; n_act];
    let (mut worst, mut worst_at) = (0.0f32, (0, 0));
    for i in 0..n {
        actor
            .action_mean(&obs[i * n_obs..(i + 1) * n_obs], &mut out)
            .map_err(|e| format!("case {i}: {e}"))?;
        for (j, (a, b)) in out
            .iter()
            .zip(&expected[i * n_act..(i + 1) * n_act])
            .enumerate()
        {
            let d = (a - b).abs();
            if d > worst || d.is_nan() {
                (worst, worst_at) = (d, (i, j));
            }
        }
    }
    println!(
        "{n} cases, max |rust - reference| = {worst:e} at case {} value {} (tol {tol:e})",
        worst_at.0, worst_at.1
    );
    Ok(worst <= tol)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(true) => {}
        Ok(false) => std::process::exit(1),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    }
}
