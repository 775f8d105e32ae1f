//! act() and build() must not allocate: counted with a global allocator (alone in this test binary,
//! so no other test's allocations are counted).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use kick_policy::{Actor, ObservationBuilder, Policy, SensorReadings};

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
fn act_and_build_do_not_allocate() {
    let f = common::PolicyFile::random("GyroState", &[64, 64], "swish", 3);
    let policy = Policy::from_bytes(&f.to_bytes()).unwrap();
    let builder = ObservationBuilder::for_policy(&policy).unwrap();
    let mut actor = Actor::new(policy);
    let mut obs = [0.0f32; 6];
    let mut action = [0.0f32; 12];
    let mut checksum = 0.0f64;
    let before = ALLOCS.load(Ordering::SeqCst);
    for k in 0..100 {
        let r = SensorReadings {
            orientation: [1.0, 0.01 * k as f64, 0.0, 0.0],
            gyro: [0.1, 0.2, 0.3],
            time: 0.02 * k as f64,
            duration: 2.0,
        };
        builder.build(&r, &mut obs).unwrap();
        actor.act(&obs, &mut action).unwrap();
        let q = actor.joint_targets(&action).unwrap();
        checksum += q[0];
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations during 100 control steps");
    assert!(checksum.is_finite());
}
