//! A stop flag set by `SIGINT` and `SIGTERM`, coexisting with iceoryx2's own signal handlers.
//!
//! # What iceoryx2 0.10 does with signals (`iceoryx2-bb-posix` 0.10 `signal.rs`, and tests)
//!
//! iceoryx2 keeps a process-wide `SignalHandler` singleton, created lazily the first time it is
//! touched. Creating it installs a handler (`capture_signal`, which only stores the signal
//! number in an atomic) for every "non-fatal fetchable" signal: `SIGINT`, `SIGTERM`, `SIGQUIT`,
//! `SIGTSTP`, `SIGCONT`, `SIGABRT`, `SIGUSR1`, `SIGTTIN`, `SIGTTOU`, `SIGPROF`, `SIGURG`,
//! `SIGVTALRM`. It replaces whatever handler was there and does not chain to it. On the `ipc`
//! service it is touched only by `Node::wait` and `WaitSet::wait_and_process*` when their
//! `SignalHandlingMode` is the default `HandleTerminationRequests` (they poll it to return on
//! `SIGINT`/`SIGTERM`). Creating nodes, services and ports does not touch it, nor does any
//! call under `SignalHandlingMode::Disabled`.
//!
//! Consequences, verified in `daemon/tests/rt_signals_iceoryx2.rs`:
//! - After the first `Node::wait`/`WaitSet` run, `SIGINT`/`SIGTERM` (and, by the source,
//!   `SIGQUIT`, `SIGTSTP`) no longer terminate the process: they are only recorded, and only a
//!   program that polls iceoryx2 notices. Only `SIGKILL` still stops a program that does not.
//! - A handler installed before that point is silently replaced.
//!
//! # How this module coexists
//!
//! [`install_stop_flag`] installs our handler for `SIGINT` and `SIGTERM` and **chains** to the
//! handler it replaces (iceoryx2's `capture_signal`, when there is one), so both our flag and
//! iceoryx2's `termination_requested()` (and therefore `WaitSet`/`Node::wait`) see the signal.
//! It is idempotent: a call when our handler is in place does nothing; a call after iceoryx2
//! replaced it re-installs it, chained to iceoryx2's. [`restore_stop_handlers`] does the same,
//! but only if [`install_stop_flag`] was called before.
//!
//! `DaemonPorts::open` makes the order irrelevant: it has iceoryx2 install its handlers right
//! then (a zero-length `Node::wait`), so no later `WaitSet` can replace ours mid-run, and calls
//! [`restore_stop_handlers`]. So [`install_stop_flag`] may be called before or after it; check
//! [`stop_handlers_installed`] once start-up is complete. The flip side: from
//! `DaemonPorts::open` on, a daemon that never installs the flag ignores Ctrl-C.
//!
//! Our handler stores to the atomic flag, then calls the chained handler (saving and restoring
//! `errno`): async-signal-safe. It is installed without `SA_RESTART`, so a blocking
//! `clock_nanosleep` in the thread that receives the signal returns `EINTR` at once and
//! [`MonotonicClock::with_stop_flag`](super::MonotonicClock::with_stop_flag) stops sleeping.
//! A previous disposition of `SIG_IGN` (a background job of a non-interactive shell ignores
//! `SIGINT`) is overridden: the daemon always stops on both signals.

use core::ffi::c_void;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::{last_errno, Result, RtError};

/// The stop signals this module handles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// `SIGINT` (Ctrl-C).
    Interrupt,
    /// `SIGTERM` (`kill`, systemd stop).
    Terminate,
}

impl StopSignal {
    /// Both, in the order of their chaining slots.
    pub const ALL: [StopSignal; 2] = [StopSignal::Interrupt, StopSignal::Terminate];

    /// The signal number.
    pub fn number(self) -> libc::c_int {
        match self {
            Self::Interrupt => libc::SIGINT,
            Self::Terminate => libc::SIGTERM,
        }
    }

    /// `"SIGINT"` or `"SIGTERM"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Interrupt => "SIGINT",
            Self::Terminate => "SIGTERM",
        }
    }

    fn slot(self) -> usize {
        match self {
            Self::Interrupt => 0,
            Self::Terminate => 1,
        }
    }
}

/// Who handles a signal right now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalDisposition {
    /// `SIG_DFL`: the default action (terminate, for both stop signals).
    Default,
    /// `SIG_IGN`.
    Ignore,
    /// This module's stop handler.
    Ours,
    /// Some other handler (iceoryx2's, typically).
    Other,
}

static STOP: AtomicBool = AtomicBool::new(false);
/// Whether [`install_stop_flag`] was ever called (for [`restore_stop_handlers`]).
static WANTED: AtomicBool = AtomicBool::new(false);

/// The handler ours replaced, per stop signal: its address (0 = none) and whether it takes
/// `SA_SIGINFO` arguments.
struct Chained {
    handler: AtomicUsize,
    siginfo: AtomicBool,
}

static CHAINED: [Chained; 2] = [
    Chained { handler: AtomicUsize::new(0), siginfo: AtomicBool::new(false) },
    Chained { handler: AtomicUsize::new(0), siginfo: AtomicBool::new(false) },
];

extern "C" fn on_stop_signal(sig: libc::c_int, info: *mut libc::siginfo_t, ctx: *mut c_void) {
    STOP.store(true, Ordering::SeqCst);
    let slot = match sig {
        libc::SIGINT => 0,
        libc::SIGTERM => 1,
        _ => return,
    };
    let handler = CHAINED[slot].handler.load(Ordering::Acquire);
    if handler == 0 {
        return;
    }
    let siginfo = CHAINED[slot].siginfo.load(Ordering::Acquire);
    // SAFETY: __errno_location returns the calling thread's errno slot, valid for the thread's
    // lifetime; saving it and restoring it keeps the interrupted code's errno intact.
    let saved_errno = unsafe { *libc::__errno_location() };
    if siginfo {
        // SAFETY: `handler` is the `sa_sigaction` of the disposition we replaced, neither
        // SIG_DFL nor SIG_IGN (those are never stored), installed with SA_SIGINFO: a function
        // with this signature, which the kernel would have called with these same arguments.
        let f: extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut c_void) =
            unsafe { core::mem::transmute::<usize, _>(handler) };
        f(sig, info, ctx);
    } else {
        // SAFETY: as above, for a handler installed without SA_SIGINFO: `fn(c_int)`.
        let f: extern "C" fn(libc::c_int) = unsafe { core::mem::transmute::<usize, _>(handler) };
        f(sig);
    }
    // SAFETY: as for the read above.
    unsafe { *libc::__errno_location() = saved_errno };
}

fn our_handler_address() -> usize {
    on_stop_signal as *const () as usize
}

fn current_action(sig: StopSignal, what: &'static str) -> Result<libc::sigaction> {
    // SAFETY: an all-zero sigaction is a valid value (SIG_DFL, empty mask, no flags).
    let mut current: libc::sigaction = unsafe { core::mem::zeroed() };
    // SAFETY: a null `act` only queries; `current` is valid and writable for the call.
    let rc = unsafe { libc::sigaction(sig.number(), core::ptr::null(), &mut current) };
    if rc == 0 {
        Ok(current)
    } else {
        Err(RtError::Signal { what, signal: sig.name(), errno: last_errno() })
    }
}

/// Installs the stop handler for `SIGINT` and `SIGTERM` (chaining to the handlers it replaces;
/// see the module docs) and returns the flag it sets. Idempotent; call it after opening the
/// iceoryx2 ports.
pub fn install_stop_flag() -> Result<&'static AtomicBool> {
    WANTED.store(true, Ordering::SeqCst);
    for sig in StopSignal::ALL {
        let what = "installing the stop handler";
        let current = current_action(sig, what)?;
        if current.sa_sigaction == our_handler_address() {
            continue;
        }
        let chained = match current.sa_sigaction {
            libc::SIG_DFL | libc::SIG_IGN => 0,
            h => h,
        };
        let slot = &CHAINED[sig.slot()];
        slot.siginfo.store(current.sa_flags & libc::SA_SIGINFO != 0, Ordering::Release);
        slot.handler.store(chained, Ordering::Release);

        // SAFETY: an all-zero sigaction is a valid value; the fields are set below.
        let mut action: libc::sigaction = unsafe { core::mem::zeroed() };
        action.sa_sigaction = our_handler_address();
        // No SA_RESTART: blocking sleeps must return EINTR so the loop sees the flag promptly.
        action.sa_flags = libc::SA_SIGINFO;
        // SAFETY: `action.sa_mask` is a valid sigset_t owned by this frame.
        unsafe { libc::sigemptyset(&mut action.sa_mask) };
        // SAFETY: `action` is a fully initialised sigaction whose handler is an
        // async-signal-safe `extern "C"` function with the SA_SIGINFO signature; a null
        // `oldact` is allowed.
        let rc = unsafe { libc::sigaction(sig.number(), &action, core::ptr::null_mut()) };
        if rc != 0 {
            return Err(RtError::Signal { what, signal: sig.name(), errno: last_errno() });
        }
    }
    Ok(&STOP)
}

/// Re-installs the stop handlers (chained to whatever replaced them) if [`install_stop_flag`]
/// was called before; returns whether it was. For code that makes iceoryx2 install its
/// handlers (`DaemonPorts::open`).
pub fn restore_stop_handlers() -> Result<bool> {
    if WANTED.load(Ordering::SeqCst) {
        install_stop_flag()?;
        Ok(true)
    } else {
        Ok(false)
    }
}

/// Whether a stop signal has arrived since [`install_stop_flag`] (or since the flag was last
/// cleared by its owner).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Acquire)
}

/// Whether our handler is in place for both `SIGINT` and `SIGTERM`; `false` means something
/// (iceoryx2, typically) replaced it after [`install_stop_flag`]: call that again.
pub fn stop_handlers_installed() -> Result<bool> {
    for sig in StopSignal::ALL {
        if stop_signal_disposition(sig)? != SignalDisposition::Ours {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Who handles `sig` right now (for start-up diagnostics and tests).
pub fn stop_signal_disposition(sig: StopSignal) -> Result<SignalDisposition> {
    let current = current_action(sig, "querying the handler")?;
    Ok(match current.sa_sigaction {
        libc::SIG_DFL => SignalDisposition::Default,
        libc::SIG_IGN => SignalDisposition::Ignore,
        h if h == our_handler_address() => SignalDisposition::Ours,
        _ => SignalDisposition::Other,
    })
}

/// Sends `sig` to the calling thread (`raise`); its handler has run when this returns. For
/// tests and for a process that wants to stop itself the same way an operator would.
///
/// A process-directed signal (`kill PID`, Ctrl-C) goes to any one thread that does not block
/// it, usually not the loop thread: the loop then sees the flag when its current sleep ends,
/// within one period. [`send_stop_signal_to`] targets a given thread, so its sleep ends at once.
pub fn raise_stop_signal(sig: StopSignal) -> Result<()> {
    // SAFETY: raise takes a signal number and only delivers the signal.
    let rc = unsafe { libc::raise(sig.number()) };
    if rc == 0 {
        Ok(())
    } else {
        Err(RtError::Signal { what: "raising", signal: sig.name(), errno: last_errno() })
    }
}

/// Sends `sig` to the thread of `thread` (`pthread_kill`): a blocking sleep in that thread
/// returns `EINTR` (our handler has no `SA_RESTART`), so a
/// [`MonotonicClock::with_stop_flag`](super::MonotonicClock::with_stop_flag) sleep ends at once.
/// A thread that already finished is fine (the call has no effect).
pub fn send_stop_signal_to<T>(thread: &std::thread::JoinHandle<T>, sig: StopSignal) -> Result<()> {
    use std::os::unix::thread::JoinHandleExt;
    let target = thread.as_pthread_t();
    // SAFETY: the JoinHandle is borrowed, so the thread has not been joined or detached: its
    // pthread_t stays valid (even if the thread has exited) for the duration of the call.
    let rc = unsafe { libc::pthread_kill(target, sig.number()) };
    if rc == 0 {
        Ok(())
    } else {
        Err(RtError::Signal { what: "sending to a thread", signal: sig.name(), errno: rc })
    }
}
