//! A counting global allocator for the allocation tests (rsruckig's
//! `test_tracking_steady_state_is_allocation_free`), written once for every crate that has one.
//!
//! A test binary installs it and arms a *section* on the thread it measures:
//!
//! ```
//! #[global_allocator]
//! static GLOBAL: dujd_alloc_counter::Counting = dujd_alloc_counter::Counting;
//!
//! const TICKS: usize = 1;
//!
//! fn main() {
//!     let mut scratch = Vec::with_capacity(64); // before counting
//!     dujd_alloc_counter::reset();
//!     dujd_alloc_counter::measured(TICKS, || scratch.extend(0..64_u32));
//!     assert_eq!(dujd_alloc_counter::allocs(TICKS), 0);
//!     dujd_alloc_counter::measured(TICKS, || scratch.push(64));
//!     assert_eq!(dujd_alloc_counter::allocs(TICKS), 1, "the push grew the vector");
//! }
//! ```
//!
//! Every allocation (`alloc`, `alloc_zeroed`, `realloc`) and every free is counted in the section
//! armed on the calling thread, then forwarded to the system allocator. Only armed threads are
//! measured: the test harness's main thread may still be allocating (finishing the spawn of the
//! test thread) when a count starts. Section 0 is "nothing armed" and collects the rest.
//!
//! The counters are process-wide: tests of one binary that read the same sections take turns.
//!
//! The allocator needs `unsafe` (`GlobalAlloc` is an unsafe trait): allowed in this crate only.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// How many sections there are, the unarmed section 0 included.
pub const SECTIONS: usize = 16;

static ALLOCS: [AtomicU64; SECTIONS] = [const { AtomicU64::new(0) }; SECTIONS];
static FREES: [AtomicU64; SECTIONS] = [const { AtomicU64::new(0) }; SECTIONS];

thread_local! {
    /// The section armed on this thread (const-initialised: no allocation).
    static SECTION: Cell<usize> = const { Cell::new(0) };
}

fn section() -> usize {
    // `try_with`: the allocator may run during thread teardown, after the slot is gone.
    SECTION.try_with(Cell::get).unwrap_or(0)
}

/// Counts allocations and frees per section of the calling thread, then forwards to
/// [`System`]. Install it with `#[global_allocator]` in the test binary.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counting;

// SAFETY: every method forwards its arguments unchanged to `System`, which upholds the
// GlobalAlloc contract; the counting only touches atomics and a const-initialised thread-local
// `Cell` (no allocation, no re-entrancy).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS[section()].fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded with the caller's guarantees (non-zero-size layout).
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCS[section()].fetch_add(1, Ordering::Relaxed);
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS[section()].fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded with the caller's guarantees (`ptr` from this allocator with
        // `layout`, valid `new_size`); every block comes from `System` underneath.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        FREES[section()].fetch_add(1, Ordering::Relaxed);
        // SAFETY: `ptr` was allocated by `System` (through this allocator) with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Runs `f` with `section` (1 to [`SECTIONS`] - 1) armed on this thread, then re-arms what was
/// armed before.
pub fn measured<R>(section: usize, f: impl FnOnce() -> R) -> R {
    assert!((1..SECTIONS).contains(&section), "section {section} is not in 1..{SECTIONS}");
    let before = SECTION.with(|c| c.replace(section));
    let r = f();
    SECTION.with(|c| c.set(before));
    r
}

/// Sets every section's counters to zero.
pub fn reset() {
    for (allocs, frees) in ALLOCS.iter().zip(&FREES) {
        allocs.store(0, Ordering::SeqCst);
        frees.store(0, Ordering::SeqCst);
    }
}

/// Allocations (`alloc`, `alloc_zeroed`, `realloc`) counted in `section` since the last [`reset`].
pub fn allocs(section: usize) -> u64 {
    ALLOCS[section].load(Ordering::SeqCst)
}

/// Frees counted in `section` since the last [`reset`].
pub fn frees(section: usize) -> u64 {
    FREES[section].load(Ordering::SeqCst)
}
