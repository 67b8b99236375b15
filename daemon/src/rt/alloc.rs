//! The global allocator of `dujd`: the system allocator, plus a small per-thread block pool
//! for the loop thread.
//!
//! Why: iceoryx2 0.10 allocates one small block (an `Rc` of about 48 bytes, upstream issue
//! #101) on every loan/send and frees it before the send returns; no publish API avoids it.
//! On the loop thread, after [`RtPoolAllocator::enter_pool_mode`], requests of at most
//! [`BLOCK`] bytes (alignment ≤ 16) are served from a thread-local stack of preallocated
//! blocks and returned to it on free: O(1), no lock, no system call, no page fault. Only when
//! the pool is empty does a request reach the system allocator; those are counted
//! ([`system_allocations_in_pool_mode`]) and a test asserts that after warm-up there are none.
//!
//! Blocks are taken from the system with the fixed layout of [`BLOCK`] bytes, so any pooled
//! block satisfies any small request; a block freed on the loop thread is pooled only if
//! `malloc_usable_size` shows it is that big (a block that another thread allocated smaller
//! goes back to the system). Blocks freed on other threads go back to the system as usual.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicU64, Ordering};

/// Size of a pooled block, bytes.
pub const BLOCK: usize = 128;
const ALIGN: usize = 16;
const CAPACITY: usize = 64;

static SYSTEM_IN_POOL_MODE: AtomicU64 = AtomicU64::new(0);
static POOL_HITS: AtomicU64 = AtomicU64::new(0);

struct Pool {
    blocks: UnsafeCell<[*mut u8; CAPACITY]>,
    len: Cell<usize>,
    active: Cell<bool>,
}

thread_local! {
    static POOL: Pool = const {
        Pool { blocks: UnsafeCell::new([std::ptr::null_mut(); CAPACITY]), len: Cell::new(0), active: Cell::new(false) }
    };
}

/// The allocator; install with `#[global_allocator]`.
#[derive(Debug, Clone, Copy, Default)]
pub struct RtPoolAllocator;

/// Requests that reached the system allocator from a thread in pool mode.
pub fn system_allocations_in_pool_mode() -> u64 {
    SYSTEM_IN_POOL_MODE.load(Ordering::Relaxed)
}

/// Requests served from a pool.
pub fn pool_hits() -> u64 {
    POOL_HITS.load(Ordering::Relaxed)
}

fn block_layout() -> Layout {
    // SAFETY-free: constants form a valid layout.
    Layout::from_size_align(BLOCK, ALIGN).unwrap_or(Layout::new::<[u128; BLOCK / 16]>())
}

#[inline]
fn small(layout: &Layout) -> bool {
    layout.size() <= BLOCK && layout.align() <= ALIGN
}

impl RtPoolAllocator {
    /// Puts the calling thread in pool mode with a full pool (start-up: allocates the blocks).
    pub fn enter_pool_mode() {
        let _ = POOL.try_with(|p| {
            while p.len.get() < CAPACITY {
                // SAFETY: a valid, non-zero layout.
                let b = unsafe { System.alloc(block_layout()) };
                if b.is_null() {
                    break;
                }
                // SAFETY: only this thread touches its pool; len < CAPACITY.
                unsafe { (*p.blocks.get())[p.len.get()] = b };
                p.len.set(p.len.get() + 1);
            }
            p.active.set(true);
        });
    }

    /// Leaves pool mode (the pooled blocks stay for a later return).
    pub fn leave_pool_mode() {
        let _ = POOL.try_with(|p| p.active.set(false));
    }
}

// SAFETY: every block handed out is either from `System` with a layout at least as large and
// as aligned as requested (small requests get BLOCK bytes aligned to 16), or a pooled block of
// exactly that kind; frees go to `System` (glibc `free` ignores the layout size) or back to the
// pool of the freeing thread. The pool is thread-local and touched only by its thread, and the
// thread-local is const-initialised, so no allocation happens inside the allocator.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for RtPoolAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if small(&layout) {
            let pooled = POOL
                .try_with(|p| {
                    if !p.active.get() {
                        return None;
                    }
                    let n = p.len.get();
                    if n == 0 {
                        SYSTEM_IN_POOL_MODE.fetch_add(1, Ordering::Relaxed);
                        return None;
                    }
                    p.len.set(n - 1);
                    POOL_HITS.fetch_add(1, Ordering::Relaxed);
                    // SAFETY: n - 1 < CAPACITY, filled slot, only this thread.
                    Some(unsafe { (*p.blocks.get())[n - 1] })
                })
                .ok()
                .flatten();
            if let Some(b) = pooled {
                return b;
            }
            if POOL.try_with(|p| p.active.get()).unwrap_or(false) {
                // SAFETY: valid layout.
                return unsafe { System.alloc(block_layout()) };
            }
        } else if POOL.try_with(|p| p.active.get()).unwrap_or(false) {
            SYSTEM_IN_POOL_MODE.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if small(&layout) {
            // SAFETY: ptr came from malloc (System) with align <= 16.
            let usable = unsafe { libc::malloc_usable_size(ptr.cast()) };
            let pooled = usable >= BLOCK
                && POOL
                    .try_with(|p| {
                        let n = p.len.get();
                        if !p.active.get() || n >= CAPACITY {
                            return false;
                        }
                        // SAFETY: n < CAPACITY, only this thread.
                        unsafe { (*p.blocks.get())[n] = ptr };
                        p.len.set(n + 1);
                        true
                    })
                    .unwrap_or(false);
            if pooled {
                return;
            }
        }
        // SAFETY: the caller's contract; glibc free does not use the size.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if POOL.try_with(|p| p.active.get()).unwrap_or(false) {
            SYSTEM_IN_POOL_MODE.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: the caller's contract; the block is a malloc block whatever its origin.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
