//! ActionDecoder::decode must not allocate, for either action type and on IK failure: counted with a
//! global allocator (alone in this test binary, so no other test's allocations are counted).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use kick_policy::{ActionDecoder, ActionSpec, Policy};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn decode_does_not_allocate() {
    let f = common::PolicyFile::random("PhaseState", &[4], "relu", 1);
    let p = Policy::from_bytes(&f.to_bytes()).unwrap();
    let mut joint = p.action_decoder([0.0; 12]).unwrap();
    let spec: ActionSpec =
        serde_json::from_value(common::cartesian_action(&[-3.0; 12], &[3.0; 12], "")).unwrap();
    let mut cart = ActionDecoder::new(&spec, [0.0; 12]).unwrap();
    let z = (-0.40f32 + 0.30) / -0.14;
    let mut action = [-0.2f32, 0.0, z, 0.0, 0.0, 0.0, -0.2, 0.0, z, 0.0, 0.0, 0.0];
    let (mut applied, mut refused, mut checksum) = (0, 0, 0.0f64);
    let before = ALLOCS.load(Ordering::SeqCst);
    for k in 0..100 {
        // Every fourth step out of reach (left sole far ahead and low): the failure path too.
        action[0] = if k % 4 == 3 {
            1.0
        } else {
            -0.2 + 0.002 * k as f32
        };
        action[2] = if k % 4 == 3 { 1.0 } else { z };
        let d = cart.decode(&action).unwrap();
        if d.applied {
            applied += 1;
        } else {
            refused += 1;
        }
        checksum += d.targets[0] + joint.decode(&action).unwrap().targets[0];
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations during 100 decoded actions");
    assert_eq!((applied, refused), (75, 25));
    assert!(checksum.is_finite());
}
