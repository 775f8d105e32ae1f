//! act() and build() must not allocate: counted with a global allocator, on the test's own thread
//! only (libtest's main thread may allocate meanwhile, e.g. for its output capture).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use kick_policy::{Actor, ObservationBuilder, Policy, SensorReadings};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Const-initialised without a destructor: reading it never allocates.
    static COUNTED_THREAD: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED_THREAD.try_with(Cell::get).unwrap_or(false) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn act_and_build_do_not_allocate() {
    // GyroState (stateless components) and ComprehensiveState (every component: forward
    // kinematics, foot velocities, the pressure filter fed both ways). One test function, so that no
    // other test allocates meanwhile.
    COUNTED_THREAD.with(|c| c.set(true));
    for (state, n_obs) in [("GyroState", 6usize), ("ComprehensiveState", 38)] {
        let f = common::PolicyFile::random(state, &[64, 64], "swish", 3);
        let policy = Policy::from_bytes(&f.to_bytes()).unwrap();
        let mut builder = ObservationBuilder::for_policy(&policy).unwrap();
        let mut actor = Actor::new(policy);
        let mut obs = [0.0f32; 38];
        let obs = &mut obs[..n_obs];
        let mut action = [0.0f32; 12];
        let mut checksum = 0.0f64;
        let before = ALLOCS.load(Ordering::SeqCst);
        builder.reset();
        for k in 0..100 {
            let mut joint_positions = kick_engine::joints::WALKREADY;
            joint_positions[3] += 0.002 * k as f64;
            let r = SensorReadings {
                orientation: [1.0, 0.01 * k as f64, 0.0, 0.0],
                gyro: [0.1, 0.2, 0.3],
                time: 0.02 * k as f64,
                duration: 2.0,
                joint_positions,
                cleat_forces: [10.0 + k as f64; 8],
            };
            // Half of the steps push physics-rate samples, the others hold the reading.
            if k % 2 == 0 {
                for j in 0..8 {
                    builder.push_pressure(&[j as f64; 8]).unwrap();
                }
            }
            builder.build(&r, obs).unwrap();
            actor.act(obs, &mut action).unwrap();
            let q = actor.joint_targets(&action).unwrap();
            checksum += q[0];
        }
        let after = ALLOCS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{state}: allocations during 100 control steps"
        );
        assert!(checksum.is_finite());
    }
}
