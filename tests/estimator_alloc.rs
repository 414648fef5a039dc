//! No heap allocation per IMU sample in steady state: a counting global
//! allocator wraps the system one, the estimator is warmed up (initialised,
//! converged, output filter full), and then 60 s of sensor data (7680 IMU
//! samples, 60 star-tracker measurements, 480 outputs polled) must not
//! allocate at all.
//!
//! `unsafe` is needed here, and only here, because `GlobalAlloc` is an unsafe
//! trait: the implementation forwards every call unchanged to `System` and
//! only counts, so it upholds the trait's contract exactly as `System` does.
#![allow(unsafe_code, clippy::unwrap_used)]

mod estimator_support;

use ads_gateway::estimator::config::EstimatorConfig;
use ads_gateway::estimator::core::Estimator;
use estimator_support::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct CountingAllocator;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn no_allocation_per_imu_sample_in_steady_state() {
    let truth = Truth::slowly_turning();
    let sensors = Sensors::default();
    let all = events(&truth, &sensors, 180.0, 11);
    let split = all.partition_point(|(arrival, _)| *arrival < 120.0);
    let (warm_up, measured) = all.split_at(split);

    let mut est = Estimator::new(EstimatorConfig::default()).unwrap();
    for (_, event) in warm_up {
        feed(&mut est, event);
        while est.poll_output().is_some() {}
    }
    let before = *est.stats();

    // The counter works: one deliberate allocation is seen.
    COUNTING.store(true, Ordering::SeqCst);
    std::hint::black_box(vec![0u8; 16]);
    COUNTING.store(false, Ordering::SeqCst);
    assert_eq!(ALLOCATIONS.swap(0, Ordering::SeqCst), 1);

    COUNTING.store(true, Ordering::SeqCst);
    let mut outputs = 0u64;
    for (_, event) in measured {
        feed(&mut est, event);
        while est.poll_output().is_some() {
            outputs += 1;
        }
    }
    COUNTING.store(false, Ordering::SeqCst);
    let allocations = ALLOCATIONS.load(Ordering::SeqCst);

    let after = *est.stats();
    let samples = after.imu_samples - before.imu_samples;
    let fused = after.star_fused - before.star_fused;
    println!("{samples} IMU samples, {fused} star-tracker updates, {outputs} outputs: {allocations} allocations");
    assert!(samples >= 7600);
    assert!(fused >= 55);
    assert!(outputs >= 470);
    assert_eq!(allocations, 0);
}
