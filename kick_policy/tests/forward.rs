//! act() against hand-computed and independently computed forward passes.

mod common;

use common::{PolicyFile, JOINTS};
use kick_policy::{Activation, Actor, Policy};

/// 2 inputs -> 2 hidden -> 12 outputs with weights chosen so the result is easy to do by hand.
fn tiny(activation: &str) -> PolicyFile {
    let mut f = PolicyFile::random("OrientationState", &[2], activation, 0);
    // OrientationState has 3 inputs; use mean/std so that obs [1, 3, 5] normalises to [1, 1, 0].
    f.set_f32("obs_mean", &[3], &[0.0, 1.0, 5.0]);
    f.set_f32("obs_std", &[3], &[1.0, 2.0, 0.5]);
    // h = [x0 + 2 x1, -x0 + 0.5 x1 + 7 x2] + [0.5, 0] = [3.5, -0.5] for x = [1, 1, 0]
    f.set_f32(
        "policy.layer0.kernel",
        &[3, 2],
        &[1.0, -1.0, 2.0, 0.5, 9.0, 7.0],
    );
    f.set_f32("policy.layer0.bias", &[2], &[0.5, 0.0]);
    // out_j = 0.1 (j - 6) h0 + h1 + 0.05
    let mut k = vec![0.1f32 * 0.0; 24];
    for j in 0..12 {
        k[j] = 0.1 * (j as f32 - 6.0);
        k[12 + j] = 1.0;
    }
    f.set_f32("policy.layer1.kernel", &[2, 12], &k);
    f.set_f32("policy.layer1.bias", &[12], &[0.05; 12]);
    f
}

fn mean_of(f: &PolicyFile, obs: &[f32]) -> Vec<f32> {
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    let mut actor = Actor::new(p);
    let mut out = vec![0.0; 12];
    actor.action_mean(obs, &mut out).unwrap();
    out
}

#[test]
fn relu_by_hand() {
    let f = tiny("relu");
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    let mut actor = Actor::new(p);
    let mut out = [0.0f32; 12];
    actor.act(&[1.0, 3.0, 5.0], &mut out).unwrap();
    // h = relu([3.5, -0.5]) = [3.5, 0]; mean_j = 0.35 (j - 6) + 0.05, then clipped to [-1, 1].
    let expected = [
        -1.0, -1.0, -1.0, -1.0, -0.65, -0.3, 0.05, 0.4, 0.75, 1.0, 1.0, 1.0,
    ];
    for (o, e) in out.iter().zip(expected) {
        assert!((o - e).abs() < 1e-6, "{out:?}");
    }
    let mut mean = [0.0f32; 12];
    actor.action_mean(&[1.0, 3.0, 5.0], &mut mean).unwrap();
    let unclipped = [
        -2.05, -1.7, -1.35, -1.0, -0.65, -0.3, 0.05, 0.4, 0.75, 1.1, 1.45, 1.8,
    ];
    for (o, e) in mean.iter().zip(unclipped) {
        assert!((o - e).abs() < 1e-6, "{mean:?}");
    }
}

#[test]
fn other_activations_by_hand() {
    // Hidden pre-activations are [3.5, -0.5]; values of the activations at those points:
    let cases = [
        ("tanh", [0.998_177_9f32, -0.462_117_16]),
        ("swish", [3.397_407_2, -0.188_770_33]),
        ("elu", [3.5, -0.393_469_34]),
    ];
    for (name, [h0, h1]) in cases {
        let out = mean_of(&tiny(name), &[1.0, 3.0, 5.0]);
        for (j, o) in out.iter().enumerate() {
            let e = 0.1 * (j as f32 - 6.0) * h0 + h1 + 0.05;
            assert!((o - e).abs() < 1e-5, "{name} j={j}: {o} vs {e}");
        }
    }
}

#[test]
fn obs_clip_applies_to_normalised_input() {
    let mut f = tiny("relu");
    f.meta["obs_clip"] = 2.0.into();
    // obs0 = 100 normalises to 100, clipped to 2: h = [2 + 2, -2 + 0.5] + [0.5, 0] -> relu [4.5, 0].
    let out = mean_of(&f, &[100.0, 3.0, 5.0]);
    for (j, o) in out.iter().enumerate() {
        let e = 0.1 * (j as f32 - 6.0) * 4.5 + 0.05;
        assert!((o - e).abs() < 1e-5, "j={j}: {o} vs {e}");
    }
    // obs_clip = 0 disables clipping: h0 = 100 + 2 + 0.5.
    f.meta["obs_clip"] = 0.0.into();
    let out = mean_of(&f, &[100.0, 3.0, 5.0]);
    for (j, o) in out.iter().enumerate() {
        let e = 0.1 * (j as f32 - 6.0) * 102.5 + 0.05;
        assert!((o - e).abs() < 1e-4, "j={j}: {o} vs {e}");
    }
}

#[test]
fn matches_independent_reference_on_random_networks() {
    let obs_sets: [&[f32]; 3] = [&[0.3], &[0.0, -0.2, 0.4], &[1.0, 0.1, -0.1, 2.0, -3.0, 0.5]];
    for (k, state) in ["PhaseState", "OrientationState", "GyroState"]
        .iter()
        .enumerate()
    {
        for act in ["relu", "tanh", "swish", "elu"] {
            let f = PolicyFile::random(state, &[64, 33, 17], act, 100 + k as u64);
            let p = Policy::from_bytes(&f.to_bytes()).unwrap();
            assert_eq!(p.activation().name(), act);
            let mut s = p.scratch();
            let mut out = [0.0f32; 12];
            p.action_mean_with(obs_sets[k], &mut out, &mut s).unwrap();
            let reference = f.reference_mean(obs_sets[k]);
            for (o, r) in out.iter().zip(&reference) {
                assert!(
                    (*o as f64 - r).abs() < 1e-4 * (1.0 + r.abs()),
                    "{state} {act}: {out:?} vs {reference:?}"
                );
            }
            // The deterministic action is the clipped mean.
            p.act_with(obs_sets[k], &mut out, &mut s).unwrap();
            for (o, r) in out.iter().zip(&reference) {
                assert!((*o as f64 - r.clamp(-1.0, 1.0)).abs() < 1e-4);
            }
        }
    }
}

#[test]
fn big_relu_network_matches_reference_and_is_repeatable() {
    let f = PolicyFile::random("GyroState", &[512, 512], "relu", 7);
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    let mut actor = Actor::new(p);
    let obs = [0.5, 0.01, -0.02, 0.3, -0.1, 0.05];
    let mut a = [0.0f32; 12];
    let mut b = [0.0f32; 12];
    actor.action_mean(&obs, &mut a).unwrap();
    actor.action_mean(&obs, &mut b).unwrap();
    assert_eq!(a, b, "scratch reuse must not leak state between calls");
    let reference = f.reference_mean(&obs);
    for (o, r) in a.iter().zip(&reference) {
        assert!(
            (*o as f64 - r).abs() < 1e-4 * (1.0 + r.abs()),
            "{a:?} vs {reference:?}"
        );
    }
}

#[test]
fn accessors_expose_what_parity_needs() {
    let f = PolicyFile::random("GyroState", &[8, 5], "tanh", 3);
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    assert_eq!(p.layer_sizes(), &[6, 8, 5, 12]);
    assert_eq!(p.num_layers(), 3);
    assert_eq!(p.obs_size(), 6);
    assert_eq!(p.action_size(), 12);
    assert_eq!(p.activation(), Activation::Tanh);
    assert_eq!(p.obs_clip(), 10.0);
    assert_eq!(p.obs_mean(), f.f32s("obs_mean").as_slice());
    assert_eq!(p.obs_std(), f.f32s("obs_std").as_slice());
    for (i, l) in p.layers().iter().enumerate() {
        assert_eq!(l.kernel(), f.f32s(&kick_policy::kernel_name(i)).as_slice());
        assert_eq!(l.bias(), f.f32s(&kick_policy::bias_name(i)).as_slice());
    }
    assert_eq!(p.joint_order(), JOINTS);
    let m = p.metadata();
    assert_eq!(m.observation.name, "GyroState");
    assert_eq!(m.rates.control_hz, 30.0);
    assert_eq!(m.created_by, "kick_policy tests");
    p.check_joint_order(&JOINTS).unwrap();
    let mut swapped = JOINTS;
    swapped.swap(0, 6);
    assert!(matches!(
        p.check_joint_order(&swapped),
        Err(kick_policy::PolicyError::JointOrderMismatch { .. })
    ));
}

#[test]
fn joint_targets_decode_onto_limits() {
    let f = PolicyFile::random("PhaseState", &[4], "relu", 1);
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    let low: Vec<f64> = (0..12).map(|i| -1.0 - 0.1 * i as f64).collect();
    let high: Vec<f64> = (0..12).map(|i| 0.5 + 0.05 * i as f64).collect();
    let q = p.joint_targets(&[-1.0; 12]).unwrap();
    for i in 0..12 {
        assert!((q[i] - low[i]).abs() < 1e-12);
    }
    let q = p.joint_targets(&[1.0; 12]).unwrap();
    for i in 0..12 {
        assert!((q[i] - high[i]).abs() < 1e-12);
    }
    let mut a = [0.0f32; 12];
    a[3] = 0.5;
    a[4] = 7.0; // out of range: clamped onto the upper limit
    let q = p.joint_targets(&a).unwrap();
    assert!((q[0] - (low[0] + high[0]) / 2.0).abs() < 1e-12);
    assert!((q[3] - (low[3] + 0.75 * (high[3] - low[3]))).abs() < 1e-12);
    assert!((q[4] - high[4]).abs() < 1e-12);
    assert!(matches!(
        p.joint_targets(&[0.0; 11]),
        Err(kick_policy::PolicyError::ActionSizeMismatch {
            expected: 12,
            got: 11
        })
    ));
}

#[test]
fn load_from_file_equals_from_bytes() {
    let f = PolicyFile::random("OrientationState", &[16], "elu", 9);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.safetensors");
    std::fs::write(&path, f.to_bytes()).unwrap();
    let a = Policy::load(&path).unwrap();
    let b = Policy::from_bytes(&f.to_bytes()).unwrap();
    assert_eq!(a, b);
}

/// The optimised kernel (zero skipping, four fused rows) claims the same per-element summation order
/// as a plain f32 row loop, hence identical results; check that claim exactly.
#[test]
fn optimised_forward_equals_plain_f32_loop_exactly() {
    for (state, act) in [
        ("GyroState", "relu"),
        ("OrientationState", "elu"),
        ("PhaseState", "tanh"),
    ] {
        let f = PolicyFile::random(state, &[37, 64, 19], act, 21);
        let p = Policy::from_bytes(&f.to_bytes()).unwrap();
        let obs: Vec<f32> = (0..p.obs_size()).map(|i| 0.37 * i as f32 - 0.5).collect();
        let mut x: Vec<f32> = obs
            .iter()
            .zip(p.obs_mean())
            .zip(p.obs_std())
            .map(|((o, m), s)| ((o - m) / s).clamp(-10.0, 10.0))
            .collect();
        let n_layers = p.layers().len();
        for (l, layer) in p.layers().iter().enumerate() {
            let mut y = layer.bias().to_vec();
            for (i, xi) in x.iter().enumerate() {
                for (j, yj) in y.iter_mut().enumerate() {
                    *yj += xi * layer.kernel()[i * layer.n_out() + j];
                }
            }
            if l + 1 < n_layers {
                y.iter_mut().for_each(|v| *v = p.activation().apply(*v));
            }
            x = y;
        }
        let mut out = [0.0f32; 12];
        p.action_mean_with(&obs, &mut out, &mut p.scratch())
            .unwrap();
        assert_eq!(out.as_slice(), x.as_slice(), "{state} {act}");
    }
}

#[test]
fn policy_can_be_shared_across_threads() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Policy>();
    assert_send_sync::<Actor>();
    assert_send_sync::<kick_policy::PolicyError>();
}
