//! The tracker allocates nothing per sample (issue 4: "no allocation per sample"),
//! checked with a counting global allocator around the stepping of every engine.

// A global allocator needs `unsafe impl`; it only forwards to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

mod support;

use sightline_tracker::{FilterKind, Tracker, TrackerConfig};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_the_tracker_allocates_nothing() {
    // The counter counts.
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    std::hint::black_box(vec![1u8; 64]);
    assert!(ALLOCATIONS.load(Ordering::Relaxed) > before);
    let (samples, _) = support::session_samples(2, 10.0);
    for filter in FilterKind::ALL {
        let mut tracker = Tracker::new(TrackerConfig { filter, ..TrackerConfig::default() });
        // The first second may allocate (VQF is created at the second gyro sample, the
        // declination model is read at the first fix); after it, nothing may.
        let split = samples.iter().position(|(t, _)| *t > 1.0).expect("longer than 1 s");
        for (t, s) in &samples[..split] {
            tracker.push(*t, s);
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for (t, s) in &samples[split..] {
            tracker.push(*t, s);
            std::hint::black_box(tracker.estimate());
        }
        let after = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "{filter:?}: {} allocations over {} samples",
            after - before,
            samples.len() - split
        );
    }
}
