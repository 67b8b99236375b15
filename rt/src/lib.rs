#![allow(unsafe_code)]
//! `dujd-rt`: the OS plumbing of dujd's processes. The daemon's loop uses all of it; a
//! controller (`duj-client`) uses the stop flag, `SCHED_FIFO`, the timer slack and [`term`].
//! It is a crate of its own so that a controller needs neither the daemon crate nor a copy of
//! these functions.
//!
//! This crate is the only place in dujd's programs with `unsafe` (each block carries a
//! `// SAFETY:` comment; the daemon and the client deny `unsafe_code`): every OS call lives
//! here behind a safe function, through `rustix` (clock, sleep, CPU, mlock, timer slack: no
//! `unsafe`), `signal-hook` (the stop handler) or, where neither has the call, libc
//! (`SCHED_FIFO`, `sigaction` queries, `pthread_kill`, the allocator's `malloc`/`free`).
//!
//! - [`clock`]: the [`Clock`] trait, [`MonotonicClock`] (`CLOCK_MONOTONIC`, the protocol's
//!   stamp clock, with absolute-deadline `clock_nanosleep`) and [`MockClock`] so tests
//!   drive time deterministically.
//! - [`pacer`]: [`Pacer`], absolute-deadline periodic scheduling that skips (and counts) missed
//!   periods after an overrun instead of bursting.
//! - [`thread`]: pinning, `SCHED_FIFO`, `mlockall`, stack prefaulting, timer slack. Each returns
//!   an [`RtError`] naming what was attempted and the errno; the caller decides whether a
//!   failure is a warning (a developer laptop) or fatal (a production host).
//! - [`signal`]: a stop flag set by every signal whose default would end the process (those
//!   not ignored on purpose), coexisting with iceoryx2's own handlers (read [`signal`]'s docs for
//!   which signal does what, and why it works in any order with the iceoryx2 ports).
//! - [`alloc`]: `dujd`'s global allocator, with a block pool for the loop thread.
//! - [`term`]: every process's output: colour only on a terminal, iceoryx2's log quiet below
//!   warnings. Not real-time, but process set-up that both binaries run first thing in `main`.

pub mod alloc;
pub mod clock;
pub mod pacer;
pub mod signal;
pub mod term;
pub mod thread;

pub use alloc::RtPoolAllocator;
pub use clock::{monotonic_now_ns, Clock, MockClock, MonotonicClock};
pub use pacer::{Pacer, Wake};
pub use signal::{
    exit_code_for, first_stop_signal, install_stop_flag, raise_stop_signal, send_stop_signal_to,
    signal_blocked, stop_handlers_installed, stop_requested, stop_signal_disposition, with_signals_blocked,
    SignalDisposition, StopSignal,
};
pub use thread::{
    current_cpu, lock_memory, pin_current_thread, prefault_stack, set_fifo_priority, set_timer_slack_ns,
};

/// `Result` with [`RtError`] as the default error.
pub type Result<T, E = RtError> = core::result::Result<T, E>;

/// A real-time set-up step that failed. Each variant names what was attempted; `errno` is the
/// OS error code (printed with its text).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RtError {
    /// The CPU index cannot be used by this process (not in its allowed set, or out of range).
    #[error("cannot pin the current thread to CPU {cpu}: this process may use CPUs {available:?}")]
    NoSuchCpu {
        /// The requested CPU index.
        cpu: usize,
        /// The CPUs this thread may run on.
        available: Vec<usize>,
    },
    /// `sched_setaffinity` failed.
    #[error("pinning the current thread to CPU {cpu} failed: {}", errno_text(*errno))]
    Affinity {
        /// The requested CPU index.
        cpu: usize,
        /// The OS error code.
        errno: i32,
    },
    /// The priority is outside what `SCHED_FIFO` accepts.
    #[error("SCHED_FIFO priority {prio} is outside the accepted range {min}..={max}")]
    PriorityOutOfRange {
        /// The requested priority.
        prio: i32,
        /// `sched_get_priority_min(SCHED_FIFO)`.
        min: i32,
        /// `sched_get_priority_max(SCHED_FIFO)`.
        max: i32,
    },
    /// `pthread_setschedparam(SCHED_FIFO)` failed.
    #[error("setting SCHED_FIFO priority {prio} on the current thread failed: {}{}", errno_text(*errno), permission_hint(*errno, "CAP_SYS_NICE or an RLIMIT_RTPRIO"))]
    FifoPriority {
        /// The requested priority.
        prio: i32,
        /// The OS error code.
        errno: i32,
    },
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` failed.
    #[error("locking the process memory (mlockall MCL_CURRENT|MCL_FUTURE) failed: {}{}", errno_text(*errno), permission_hint(*errno, "CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK"))]
    MemoryLock {
        /// The OS error code.
        errno: i32,
    },
    /// `prctl(PR_SET_TIMERSLACK)` failed.
    #[error("setting the timer slack to {ns} ns (prctl PR_SET_TIMERSLACK) failed: {}", errno_text(*errno))]
    TimerSlack {
        /// The requested slack, ns.
        ns: u64,
        /// The OS error code.
        errno: i32,
    },
    /// `sigaction` (or `raise`) failed for a stop signal.
    #[error("{what} for {signal} failed: {}", errno_text(*errno))]
    Signal {
        /// What was attempted (`"installing the stop handler"`, ...).
        what: &'static str,
        /// `"SIGINT"` or `"SIGTERM"`.
        signal: &'static str,
        /// The OS error code.
        errno: i32,
    },
    /// `pthread_sigmask` failed ([`with_signals_blocked`]).
    #[error("blocking the signals for the threads about to start (pthread_sigmask) failed: {}", errno_text(*errno))]
    SignalMask {
        /// The OS error code.
        errno: i32,
    },
}

fn errno_text(errno: i32) -> String {
    format!("{} (errno {errno})", std::io::Error::from_raw_os_error(errno))
}

fn permission_hint(errno: i32, need: &str) -> String {
    if errno == libc::EPERM {
        format!("; this needs root, {need}")
    } else {
        String::new()
    }
}

/// The calling thread's last OS error code.
fn last_errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}
