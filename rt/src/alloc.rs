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
//! Every block, pooled or not, is a C heap block: `malloc`/`calloc` (or `posix_memalign` for
//! alignments above [`MALLOC_ALIGN`]), `realloc` and `free`, whose contracts do not depend on the
//! Rust layout. A pooled block is a `malloc(BLOCK)` block, so it satisfies any small request;
//! a block freed on the loop thread is pooled only if `malloc_usable_size` shows it is at least
//! that big (a block another thread allocated smaller goes back to `free`). Blocks freed on
//! other threads go to `free` as usual. (The previous version freed pooled blocks through
//! `System` with the caller's layout, not the one they were allocated with: sound only because
//! of how std's `System` happens to call glibc.)

use std::alloc::{GlobalAlloc, Layout};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicU64, Ordering};

/// Size of a pooled block, bytes.
pub const BLOCK: usize = 128;
/// The alignment `malloc` guarantees on the 64-bit Linux targets the daemon runs on (glibc's
/// `MALLOC_ALIGNMENT`, 2 × `size_t`); larger alignments go through `posix_memalign`.
pub const MALLOC_ALIGN: usize = 16;
const CAPACITY: usize = 64;

static SYSTEM_IN_POOL_MODE: AtomicU64 = AtomicU64::new(0);
static POOL_HITS: AtomicU64 = AtomicU64::new(0);
/// Of [`SYSTEM_IN_POOL_MODE`]: small requests that found the pool empty.
static POOL_EMPTY: AtomicU64 = AtomicU64::new(0);
/// The sizes of the last [`RECENT`] requests that reached the system allocator in pool mode
/// (a ring indexed by [`SYSTEM_IN_POOL_MODE`]), to tell a test which requests they were.
const RECENT: usize = 16;
static RECENT_SIZES: [AtomicU64; RECENT] = [const { AtomicU64::new(0) }; RECENT];

/// Counts a request from a thread in pool mode that goes to the system allocator.
fn count_system(size: usize) {
    let n = SYSTEM_IN_POOL_MODE.fetch_add(1, Ordering::Relaxed);
    RECENT_SIZES[n as usize % RECENT].store(size as u64, Ordering::Relaxed);
}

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

/// Of [`system_allocations_in_pool_mode`]: small requests that found the pool empty (the others
/// were larger than [`BLOCK`], over-aligned, or reallocations).
pub fn pool_empty_requests() -> u64 {
    POOL_EMPTY.load(Ordering::Relaxed)
}

/// The sizes, bytes, of the last (up to 16) requests counted by
/// [`system_allocations_in_pool_mode`], oldest first; for a test's failure message.
pub fn recent_system_request_sizes() -> Vec<u64> {
    let n = SYSTEM_IN_POOL_MODE.load(Ordering::Relaxed) as usize;
    (n.saturating_sub(RECENT)..n).map(|i| RECENT_SIZES[i % RECENT].load(Ordering::Relaxed)).collect()
}

#[inline]
fn small(layout: &Layout) -> bool {
    layout.size() <= BLOCK && layout.align() <= MALLOC_ALIGN
}

/// A C heap block for `layout` (null on failure).
///
/// # Safety
/// `layout` has a non-zero size (the `GlobalAlloc` contract).
#[inline]
unsafe fn c_alloc(layout: Layout) -> *mut u8 {
    if layout.align() <= MALLOC_ALIGN {
        // SAFETY: malloc accepts any size; its result is aligned to MALLOC_ALIGN.
        unsafe { libc::malloc(layout.size()).cast() }
    } else {
        let mut out: *mut libc::c_void = std::ptr::null_mut();
        // SAFETY: the alignment is a power of two (Layout guarantees it) and, being above 16,
        // a multiple of sizeof(void*); `out` is a valid place for the result.
        let rc = unsafe { libc::posix_memalign(&mut out, layout.align(), layout.size()) };
        if rc == 0 {
            out.cast()
        } else {
            std::ptr::null_mut()
        }
    }
}

impl RtPoolAllocator {
    /// Puts the calling thread in pool mode with a full pool (start-up: allocates the blocks).
    pub fn enter_pool_mode() {
        let _ = POOL.try_with(|p| {
            while p.len.get() < CAPACITY {
                // SAFETY: malloc with a non-zero size.
                let b: *mut u8 = unsafe { libc::malloc(BLOCK).cast() };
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

// SAFETY: every block handed out is a C heap block at least as large and as aligned as
// requested: `malloc`/`calloc` (alignment <= 16, which malloc guarantees), `posix_memalign`
// (larger alignments), or a pooled `malloc(BLOCK)` block for a small request. Every block is
// released by `free` (valid for all of these, whatever the Rust layout) or kept in the pool of
// the freeing thread; `realloc` is `libc::realloc` for malloc-aligned blocks, and allocate,
// copy, free otherwise. The pool is thread-local and touched only by its thread, and the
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
                        POOL_EMPTY.fetch_add(1, Ordering::Relaxed);
                        count_system(layout.size());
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
                // A full-size block, so that it can join the pool when it is freed here.
                // SAFETY: malloc with a non-zero size.
                return unsafe { libc::malloc(BLOCK).cast() };
            }
        } else if POOL.try_with(|p| p.active.get()).unwrap_or(false) {
            count_system(layout.size());
        }
        // SAFETY: the caller's contract (non-zero size).
        unsafe { c_alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if small(&layout) || layout.align() > MALLOC_ALIGN {
            // SAFETY: the caller's contract; `alloc` returns a block of at least layout.size()
            // bytes (or null, which is passed on).
            let p = unsafe { self.alloc(layout) };
            if !p.is_null() {
                // SAFETY: `p` is valid for layout.size() bytes.
                unsafe { std::ptr::write_bytes(p, 0, layout.size()) };
            }
            return p;
        }
        if POOL.try_with(|p| p.active.get()).unwrap_or(false) {
            count_system(layout.size());
        }
        // SAFETY: calloc accepts any size; its result is aligned to MALLOC_ALIGN.
        unsafe { libc::calloc(1, layout.size()).cast() }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if small(&layout) {
            // SAFETY: every block of this allocator is a C heap block (see above).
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
        // SAFETY: `ptr` is a C heap block of this allocator, not used after this call.
        unsafe { libc::free(ptr.cast()) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if POOL.try_with(|p| p.active.get()).unwrap_or(false) {
            count_system(new_size);
        }
        if layout.align() <= MALLOC_ALIGN {
            // SAFETY: `ptr` is a C heap block (pooled or not) from malloc/calloc; realloc keeps
            // MALLOC_ALIGN and the first min(old, new) bytes.
            return unsafe { libc::realloc(ptr.cast(), new_size).cast() };
        }
        // SAFETY: the caller's contract: `new_size` with `layout.align()` is a valid layout.
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        // SAFETY: non-zero size by the caller's contract.
        let new = unsafe { c_alloc(new_layout) };
        if !new.is_null() {
            // SAFETY: both blocks are valid for the copied length and do not overlap; `ptr` is
            // freed once, after the copy.
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                libc::free(ptr.cast());
            }
        }
        new
    }
}
