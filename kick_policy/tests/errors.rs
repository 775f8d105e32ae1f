//! Every kind of bad input gets its own typed error, naming the problem (and the file, when loaded
//! from disk).

mod common;

use common::{f32_bytes, PolicyFile, Raw};
use kick_policy::{InvalidPolicy, Policy, PolicyError};
use safetensors::Dtype;
use serde_json::json;

fn good() -> PolicyFile {
    PolicyFile::random("OrientationState", &[8, 8], "relu", 11)
}

fn problem(bytes: &[u8]) -> InvalidPolicy {
    match Policy::from_bytes(bytes) {
        Err(PolicyError::Invalid { origin, problem }) => {
            assert_eq!(origin, "<bytes>");
            problem
        }
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

fn bad_metadata(f: &PolicyFile) -> String {
    match problem(&f.to_bytes()) {
        InvalidPolicy::BadMetadata(msg) => msg,
        other => panic!("expected BadMetadata, got {other:?}"),
    }
}

#[test]
fn missing_file_names_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.safetensors");
    let err = Policy::load(&path).unwrap_err();
    assert!(
        matches!(&err, PolicyError::Io { path: p, source } if *p == path && source.kind() == std::io::ErrorKind::NotFound)
    );
    assert!(err.to_string().contains("nope.safetensors"), "{err}");
}

#[test]
fn truncated_file_names_the_path() {
    let bytes = good().to_bytes();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.safetensors");
    for len in [0, 5, 8, 20, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&path, &bytes[..len]).unwrap();
        let err = Policy::load(&path).unwrap_err();
        match &err {
            PolicyError::Invalid {
                origin,
                problem: InvalidPolicy::NotSafetensors(_),
            } => {
                assert!(origin.ends_with("cut.safetensors"))
            }
            other => panic!("len {len}: {other:?}"),
        }
        assert!(err.to_string().contains("cut.safetensors"), "{err}");
    }
    // Trailing garbage is also a broken file (the header must cover the buffer exactly).
    let mut longer = bytes.clone();
    longer.extend_from_slice(b"xx");
    assert!(matches!(problem(&longer), InvalidPolicy::NotSafetensors(_)));
}

#[test]
fn garbage_is_not_safetensors() {
    assert!(matches!(
        problem(b"hello, this is not a policy"),
        InvalidPolicy::NotSafetensors(_)
    ));
    let mut fake = 12u64.to_le_bytes().to_vec();
    fake.extend_from_slice(b"{not json!!}");
    assert!(matches!(problem(&fake), InvalidPolicy::NotSafetensors(_)));
}

#[test]
fn missing_or_unparseable_metadata() {
    let f = good();
    assert_eq!(
        problem(&f.to_bytes_with_meta_str(None)),
        InvalidPolicy::MissingMetadata
    );
    let err = problem(&f.to_bytes_with_meta_str(Some("{\"format\": ")));
    assert!(
        matches!(&err, InvalidPolicy::BadMetadata(m) if m.contains("not valid JSON")),
        "{err:?}"
    );
    let err = problem(&f.to_bytes_with_meta_str(Some("[1, 2]")));
    assert!(matches!(err, InvalidPolicy::BadMetadata(_)));
}

#[test]
fn unknown_version_and_format() {
    let mut f = good();
    f.meta["version"] = 2.into();
    let err = Policy::from_bytes(&f.to_bytes()).unwrap_err();
    assert_eq!(err.invalid(), Some(&InvalidPolicy::UnknownVersion(2)));
    assert!(
        err.to_string().contains("unknown format version 2"),
        "{err}"
    );

    f.meta["version"] = "1".into();
    assert!(bad_metadata(&f).contains("version"));
    f.meta.as_object_mut().unwrap().remove("version");
    assert!(bad_metadata(&f).contains("version"));

    let mut f = good();
    f.meta["format"] = "deepkick.reference".into();
    assert_eq!(
        problem(&f.to_bytes()),
        InvalidPolicy::UnknownFormat("deepkick.reference".into())
    );
}

#[test]
fn missing_tensor() {
    for name in [
        "obs_mean",
        "obs_std",
        "policy.layer1.kernel",
        "policy.layer2.bias",
    ] {
        let mut f = good();
        f.tensors.remove(name);
        assert_eq!(
            problem(&f.to_bytes()),
            InvalidPolicy::MissingTensor(name.into())
        );
    }
}

#[test]
fn unexpected_tensor() {
    let mut f = good();
    f.set_f32("policy.layer3.kernel", &[12, 2], &[0.0; 24]);
    assert_eq!(
        problem(&f.to_bytes()),
        InvalidPolicy::UnexpectedTensor("policy.layer3.kernel".into())
    );
}

#[test]
fn wrong_shapes() {
    // Transposed kernel.
    let mut f = good();
    let k = f.f32s("policy.layer0.kernel");
    f.set_f32("policy.layer0.kernel", &[8, 3], &k);
    assert_eq!(
        problem(&f.to_bytes()),
        InvalidPolicy::WrongShape {
            tensor: "policy.layer0.kernel".into(),
            expected: vec![3, 8],
            got: vec![8, 3]
        }
    );
    // Layer sizes in the metadata disagree with the tensors.
    let mut f = good();
    f.meta["layers"] = json!([3, 16, 8, 12]);
    assert!(matches!(
        problem(&f.to_bytes()),
        InvalidPolicy::WrongShape { tensor, expected, .. } if tensor == "policy.layer0.kernel" && expected == vec![3, 16]
    ));
    // Normaliser of the wrong size.
    let mut f = good();
    f.set_f32("obs_std", &[4], &[1.0; 4]);
    assert!(
        matches!(problem(&f.to_bytes()), InvalidPolicy::WrongShape { tensor, .. } if tensor == "obs_std")
    );
    // Bias given as a (1, n) matrix.
    let mut f = good();
    let b = f.f32s("policy.layer2.bias");
    f.set_f32("policy.layer2.bias", &[1, 12], &b);
    assert!(
        matches!(problem(&f.to_bytes()), InvalidPolicy::WrongShape { tensor, .. } if tensor == "policy.layer2.bias")
    );
}

#[test]
fn wrong_dtype() {
    let mut f = good();
    let k: Vec<u8> = f
        .f32s("policy.layer1.kernel")
        .iter()
        .flat_map(|&x| (x as f64).to_le_bytes())
        .collect();
    f.tensors.insert(
        "policy.layer1.kernel".into(),
        Raw {
            dtype: Dtype::F64,
            shape: vec![8, 8],
            bytes: k,
        },
    );
    assert_eq!(
        problem(&f.to_bytes()),
        InvalidPolicy::WrongDtype {
            tensor: "policy.layer1.kernel".into(),
            got: "F64".into()
        }
    );
    let mut f = good();
    f.tensors.insert(
        "obs_mean".into(),
        Raw {
            dtype: Dtype::F16,
            shape: vec![3],
            bytes: vec![0; 6],
        },
    );
    assert!(
        matches!(problem(&f.to_bytes()), InvalidPolicy::WrongDtype { tensor, .. } if tensor == "obs_mean")
    );
}

#[test]
fn non_finite_weights() {
    for (name, bad) in [
        ("policy.layer1.kernel", f32::NAN),
        ("policy.layer2.bias", f32::INFINITY),
        ("obs_mean", f32::NEG_INFINITY),
    ] {
        let mut f = good();
        let mut v = f.f32s(name);
        v[2] = bad;
        f.tensors.get_mut(name).unwrap().bytes = f32_bytes(&v);
        match problem(&f.to_bytes()) {
            InvalidPolicy::BadValue { tensor, index, .. } => {
                assert_eq!(tensor, name);
                assert_eq!(index, 2);
            }
            other => panic!("{name}: {other:?}"),
        }
    }
}

#[test]
fn std_must_be_positive_and_finite() {
    for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let mut f = good();
        f.set_f32("obs_std", &[3], &[1.0, bad, 1.0]);
        assert!(
            matches!(problem(&f.to_bytes()), InvalidPolicy::BadValue { ref tensor, index: 1, .. } if tensor == "obs_std"),
            "std {bad}"
        );
    }
}

#[test]
fn inconsistent_metadata() {
    let cases: Vec<(&str, serde_json::Value, &str)> = vec![
        ("/action/size", json!(6), "action.size"),
        ("/layers", json!([3, 8, 8, 6]), "action.size"),
        ("/observation/size", json!(4), "observation"),
        ("/observation/components/1/size", json!(3), "sum"),
        ("/activation", json!("gelu"), "gelu"),
        ("/action/type", json!("cartesian"), "cartesian"),
        ("/action/low/0", json!(5.0), "low"),
        ("/action/high", json!([1.0, 2.0]), "high"),
        ("/obs_clip", json!(-1.0), "obs_clip"),
        ("/rates/control_hz", json!(0), "rates"),
        ("/layers", json!([3]), "layers"),
        ("/layers", json!([3, 0, 12]), "layers"),
        ("/observation/components", json!([]), "components"),
    ];
    for (pointer, value, needle) in cases {
        let mut f = good();
        *f.meta.pointer_mut(pointer).unwrap() = value;
        let msg = bad_metadata(&f);
        assert!(msg.contains(needle), "{pointer}: {msg}");
    }
    // Joint order of the wrong length, with a duplicate, or with an empty name.
    let mut f = good();
    f.meta["action"]["joint_order"]
        .as_array_mut()
        .unwrap()
        .pop();
    assert!(bad_metadata(&f).contains("joint_order has 11"));
    let mut f = good();
    f.meta["action"]["joint_order"][5] = "LHipYaw".into();
    assert!(bad_metadata(&f).contains("twice"));
    let mut f = good();
    f.meta["action"]["joint_order"][5] = "".into();
    assert!(bad_metadata(&f).contains("empty"));
    // A key the contract requires is missing.
    for key in [
        "observation",
        "layers",
        "action",
        "rates",
        "obs_clip",
        "config_digest",
    ] {
        let mut f = good();
        f.meta.as_object_mut().unwrap().remove(key);
        let msg = bad_metadata(&f);
        assert!(msg.contains(key), "{key}: {msg}");
    }
}

#[test]
fn act_checks_its_buffers_and_inputs() {
    let p = Policy::from_bytes(&good().to_bytes()).unwrap();
    let mut s = p.scratch();
    let mut out = [0.0f32; 12];
    let err = p.act_with(&[0.0; 4], &mut out, &mut s).unwrap_err();
    assert!(matches!(
        err,
        PolicyError::ObservationSizeMismatch {
            expected: 3,
            got: 4
        }
    ));
    assert!(err.to_string().contains("expects 3"), "{err}");
    assert!(matches!(
        p.act_with(&[0.0; 3], &mut [0.0; 11], &mut s),
        Err(PolicyError::ActionSizeMismatch {
            expected: 12,
            got: 11
        })
    ));
    assert!(matches!(
        p.act_with(&[0.0, f32::NAN, 0.0], &mut out, &mut s),
        Err(PolicyError::NonFiniteObservation { index: 1, .. })
    ));
    // A scratch from another (smaller) policy is grown rather than overrun.
    let small =
        Policy::from_bytes(&PolicyFile::random("OrientationState", &[2], "relu", 1).to_bytes())
            .unwrap();
    let mut small_scratch = small.scratch();
    p.act_with(&[0.1, 0.2, 0.3], &mut out, &mut small_scratch)
        .unwrap();
    let mut expected = [0.0f32; 12];
    p.act_with(&[0.1, 0.2, 0.3], &mut expected, &mut s).unwrap();
    assert_eq!(out, expected);
}
