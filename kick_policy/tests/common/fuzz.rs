//! Generator of random and mutated policy files, shared by the fuzz test and the
//! `fuzz_from_bytes` example.

use std::panic::{catch_unwind, AssertUnwindSafe};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use safetensors::Dtype;
use serde_json::{json, Value};

use crate::common::{PolicyFile, Raw};
use kick_policy::{InvalidPolicy, Policy};

/// How the cases ended.
#[derive(Debug, Default, Clone, Copy)]
pub struct Stats {
    /// Parsed fine.
    pub valid: usize,
    /// Rejected by the safetensors layer.
    pub not_safetensors: usize,
    /// Rejected by the policy checks (metadata, tensors).
    pub past_safetensors: usize,
}

fn bases() -> Vec<PolicyFile> {
    vec![
        PolicyFile::random("PhaseState", &[3], "relu", 1),
        PolicyFile::random("OrientationState", &[4, 2], "tanh", 2),
        PolicyFile::random("GyroState", &[2], "elu", 3),
    ]
}

fn weird_value(rng: &mut StdRng) -> Value {
    match rng.random_range(0..14) {
        0 => Value::Null,
        1 => json!(true),
        2 => json!(-1),
        3 => json!(0),
        4 => json!(1e308),
        5 => json!(1.5),
        6 => json!(u64::MAX),
        7 => json!(i64::MIN),
        8 => json!("x"),
        9 => json!([]),
        10 => json!({}),
        11 => json!(rng.random_range(0..20)),
        12 => json!([1, 2, 3]),
        _ => json!(1u64 << 62),
    }
}

/// Replaces (or deletes) one randomly chosen node of the JSON tree.
fn mutate_json(v: &mut Value, rng: &mut StdRng) {
    let stop = rng.random_bool(0.25);
    match v {
        Value::Object(map) if !map.is_empty() && !stop => {
            let keys: Vec<String> = map.keys().cloned().collect();
            let key = &keys[rng.random_range(0..keys.len())];
            if rng.random_bool(0.15) {
                map.remove(key);
            } else {
                mutate_json(map.get_mut(key).unwrap(), rng);
            }
        }
        Value::Array(items) if !items.is_empty() && !stop => {
            let i = rng.random_range(0..items.len());
            match rng.random_range(0..10) {
                0 => {
                    items.remove(i);
                }
                1 => {
                    let copy = items[i].clone();
                    items.push(copy);
                }
                _ => mutate_json(&mut items[i], rng),
            }
        }
        _ => *v = weird_value(rng),
    }
}

/// Changes the tensors while keeping the file valid safetensors (shapes, dtypes, names).
fn mutate_tensors(f: &mut PolicyFile, rng: &mut StdRng) {
    let names: Vec<String> = f.tensors.keys().cloned().collect();
    let name = names[rng.random_range(0..names.len())].clone();
    match rng.random_range(0..5) {
        0 => {
            f.tensors.remove(&name);
        }
        1 => {
            let raw = f.tensors.remove(&name).unwrap();
            f.tensors.insert(format!("{name}x"), raw);
        }
        2 => {
            let raw = f.tensors.get_mut(&name).unwrap();
            let n = raw.bytes.len() / 4;
            raw.shape = if rng.random_bool(0.5) {
                vec![n]
            } else {
                vec![1, n]
            };
        }
        3 => {
            let raw = f.tensors.get_mut(&name).unwrap();
            raw.dtype = [Dtype::I32, Dtype::U32, Dtype::F16, Dtype::U8][rng.random_range(0..4)];
            let bits = raw.dtype.bitsize();
            let n = raw.bytes.len() * 8 / bits;
            raw.shape = vec![n];
        }
        _ => {
            let raw = f.tensors.get_mut(&name).unwrap();
            let len = raw.bytes.len();
            if len > 0 {
                let i = rng.random_range(0..len);
                raw.bytes[i] = rng.random();
            }
        }
    }
    if rng.random_bool(0.1) {
        let n = rng.random_range(0..5);
        f.tensors.insert(
            "extra".into(),
            Raw {
                dtype: Dtype::F32,
                shape: vec![n],
                bytes: vec![0; 4 * n],
            },
        );
    }
}

fn header_len(bytes: &[u8]) -> usize {
    u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize
}

fn case(rng: &mut StdRng, bases: &[PolicyFile]) -> Vec<u8> {
    let base = &bases[rng.random_range(0..bases.len())];
    match rng.random_range(0..8) {
        0 => {
            let n = rng.random_range(0..300);
            let mut v: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            if n >= 8 && rng.random_bool(0.5) {
                // A plausible header length makes the parser read further.
                let len = rng.random_range(0..(n as u64 - 7));
                v[..8].copy_from_slice(&len.to_le_bytes());
            }
            v
        }
        1 => {
            let mut v = base.to_bytes();
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..v.len());
                v[i] = rng.random();
            }
            v
        }
        2 => {
            // Flip bytes inside the JSON header only.
            let mut v = base.to_bytes();
            let end = 8 + header_len(&v);
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(8..end);
                v[i] = match rng.random_range(0..3) {
                    0 => rng.random(),
                    1 => b"0123456789"[rng.random_range(0..10)],
                    _ => b"{}[],:\"-.eE"[rng.random_range(0..11)],
                };
            }
            v
        }
        3 => {
            let mut v = base.to_bytes();
            let n = rng.random_range(0..v.len() + 16);
            v.resize(n, rng.random());
            v
        }
        4 => {
            let mut v = base.to_bytes();
            let len = header_len(&v) as i64 + rng.random_range(-20i64..20);
            let len = if rng.random_bool(0.2) {
                rng.random::<u64>()
            } else {
                len.max(0) as u64
            };
            v[..8].copy_from_slice(&len.to_le_bytes());
            v
        }
        5 | 6 => {
            let mut f = base.clone();
            for _ in 0..rng.random_range(1..3) {
                mutate_json(&mut f.meta, rng);
            }
            f.to_bytes()
        }
        _ => {
            let mut f = base.clone();
            mutate_tensors(&mut f, rng);
            if rng.random_bool(0.3) {
                mutate_json(&mut f.meta, rng);
            }
            f.to_bytes()
        }
    }
}

/// Runs `n` cases from `seed`; panics with the offending input (hex) if the loader panics.
pub fn run(n: usize, seed: u64) -> Stats {
    let bases = bases();
    for b in &bases {
        Policy::from_bytes(&b.to_bytes()).expect("fuzz bases are valid");
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let mut stats = Stats::default();
    for k in 0..n {
        let bytes = case(&mut rng, &bases);
        match catch_unwind(AssertUnwindSafe(|| Policy::from_bytes(&bytes))) {
            Ok(Ok(_)) => stats.valid += 1,
            Ok(Err(e)) => match e.invalid() {
                Some(InvalidPolicy::NotSafetensors(_)) => stats.not_safetensors += 1,
                Some(_) => stats.past_safetensors += 1,
                None => panic!("case {k}: loading from bytes gave a non-Invalid error {e:?}"),
            },
            Err(_) => {
                let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
                panic!(
                    "case {k}: Policy::from_bytes panicked on {} bytes: {hex}",
                    bytes.len()
                );
            }
        }
    }
    stats
}
