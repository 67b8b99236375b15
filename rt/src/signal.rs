//! A stop flag set by `SIGINT` and `SIGTERM`, coexisting with iceoryx2's own signal handlers.
//! The handler is [`signal_hook`]'s (`signal_hook::flag::register`), not a hand-written one.
//!
//! # What iceoryx2 0.10 does with signals (`iceoryx2-bb-posix` 0.10 `signal.rs`, and tests)
//!
//! iceoryx2 keeps a process-wide `SignalHandler` singleton, created lazily the first time it is
//! touched. Creating it installs a handler (`capture_signal`, which only stores the signal
//! number in an atomic) for every "non-fatal fetchable" signal: `SIGINT`, `SIGTERM`, `SIGQUIT`,
//! `SIGTSTP`, `SIGCONT`, `SIGABRT`, `SIGUSR1`, `SIGTTIN`, `SIGTTOU`, `SIGPROF`, `SIGURG`,
//! `SIGVTALRM`. It replaces whatever handler was there and does not chain to it. On the `ipc`
//! service it is touched by `Node::wait` and `WaitSet::wait_and_process*` when their
//! `SignalHandlingMode` is the default `HandleTerminationRequests` (they poll it to return on
//! `SIGINT`/`SIGTERM`). Creating nodes, services and ports does not touch it, nor does any
//! call under `SignalHandlingMode::Disabled`. After it exists it never installs again.
//!
//! Consequences, verified in `rt/tests/signals_iceoryx2.rs`:
//! - After the first `Node::wait`/`WaitSet` run, `SIGINT`/`SIGTERM` (and, by the source,
//!   `SIGQUIT`, `SIGTSTP`) no longer terminate the process: they are only recorded, and only a
//!   program that polls iceoryx2 notices.
//! - A handler installed before that point is silently replaced.
//!
//! # How this module coexists
//!
//! `signal-hook` installs its handler once per signal and chains to the handler it found
//! (unless that was `SIG_DFL` or `SIG_IGN`); it cannot install again after something replaced
//! it. So the order is fixed here: [`install_stop_flag`] first has iceoryx2 create its
//! singleton (`SignalHandler::termination_requested`, the poll `Node::wait` performs), then
//! registers the stop flag with `signal-hook` on top, chained to iceoryx2's `capture_signal`.
//! Both our flag and iceoryx2's `termination_requested()` (and so `WaitSet`/`Node::wait`) see
//! every `SIGINT`/`SIGTERM`, and nothing iceoryx2 does later replaces ours. It is idempotent.
//! A termination signal iceoryx2 had recorded before the call sets the flag too.
//!
//! The cost: a process that calls [`install_stop_flag`] has iceoryx2's handlers for the other
//! signals above as well (Ctrl-Z and Ctrl-\ are recorded, not acted on), which a daemon
//! accepts, and so does a controller that wants Ctrl-C to end its run with a report.
//!
//! The iceoryx2 ports of [`messages::ports`] create nodes, services and ports only and never
//! wait, so they leave signals alone: the stop flag may be installed before or after opening
//! them (`rt/tests/signals_with_ports.rs`). Check [`stop_handlers_installed`] once start-up is
//! complete; `false` means a third party replaced the handler, which `signal-hook` cannot undo.
//!
//! `signal-hook`'s handler stores to the flag (async-signal-safe) and saves and restores
//! `errno`. A blocking `clock_nanosleep` in the thread that receives the signal returns `EINTR`
//! at once (it is never restarted after a handler, `SA_RESTART` or not), and
//! [`MonotonicClock::with_stop_flag`](super::MonotonicClock::with_stop_flag) stops sleeping. A
//! previous disposition of `SIG_IGN` (a background job of a non-interactive shell ignores
//! `SIGINT`) is overridden: the daemon always stops on both signals.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, LazyLock, OnceLock};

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
    /// Both.
    pub const ALL: [StopSignal; 2] = [StopSignal::Interrupt, StopSignal::Terminate];

    /// The signal number.
    pub fn number(self) -> libc::c_int {
        match self {
            Self::Interrupt => signal_hook::consts::SIGINT,
            Self::Terminate => signal_hook::consts::SIGTERM,
        }
    }

    /// `"SIGINT"` or `"SIGTERM"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Interrupt => "SIGINT",
            Self::Terminate => "SIGTERM",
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
    /// This module's stop handler (`signal-hook`'s).
    Ours,
    /// Some other handler (iceoryx2's, typically).
    Other,
}

/// The flag; an `Arc` because `signal_hook::flag::register` keeps a clone, in a static so that
/// callers get a `&'static AtomicBool`.
static STOP: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));

/// The result of the one installation: the address of `signal-hook`'s handler (to recognise
/// it in [`stop_signal_disposition`]), or why it failed.
static INSTALLED: OnceLock<Result<usize>> = OnceLock::new();

fn install_once() -> Result<usize> {
    // iceoryx2's handlers first, so that ours chain to them and are never replaced by them.
    if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
        STOP.store(true, Ordering::SeqCst);
    }
    for sig in StopSignal::ALL {
        signal_hook::flag::register(sig.number(), Arc::clone(&STOP)).map_err(|e| RtError::Signal {
            what: "installing the stop handler",
            signal: sig.name(),
            errno: e.raw_os_error().unwrap_or(0),
        })?;
    }
    current_handler(StopSignal::Interrupt, "installing the stop handler")
}

/// The current handler of `sig`: its address (`SIG_DFL`, `SIG_IGN` or a function).
fn current_handler(sig: StopSignal, what: &'static str) -> Result<usize> {
    // SAFETY: an all-zero sigaction is a valid value (SIG_DFL, empty mask, no flags).
    let mut current: libc::sigaction = unsafe { core::mem::zeroed() };
    // SAFETY: a null `act` only queries; `current` is valid and writable for the call.
    let rc = unsafe { libc::sigaction(sig.number(), core::ptr::null(), &mut current) };
    if rc == 0 {
        Ok(current.sa_sigaction)
    } else {
        Err(RtError::Signal { what, signal: sig.name(), errno: last_errno() })
    }
}

/// Makes sure iceoryx2's signal handlers exist, then installs the stop handler for `SIGINT`
/// and `SIGTERM` on top of them (chained; see the module docs), and returns the flag it sets.
/// Idempotent.
pub fn install_stop_flag() -> Result<&'static AtomicBool> {
    INSTALLED.get_or_init(install_once).clone()?;
    Ok(&STOP)
}

/// Whether a stop signal has arrived since [`install_stop_flag`] (or since the flag was last
/// cleared by its owner).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Acquire)
}

/// Whether our handler is in place for both `SIGINT` and `SIGTERM`; `false` before
/// [`install_stop_flag`], or when a third party replaced it since.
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
    let handler = current_handler(sig, "querying the handler")?;
    let ours = INSTALLED.get().and_then(|r| r.as_ref().ok().copied());
    Ok(match handler {
        libc::SIG_DFL => SignalDisposition::Default,
        libc::SIG_IGN => SignalDisposition::Ignore,
        h if Some(h) == ours => SignalDisposition::Ours,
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
    signal_hook::low_level::raise(sig.number()).map_err(|e| RtError::Signal {
        what: "raising",
        signal: sig.name(),
        errno: e.raw_os_error().unwrap_or(0),
    })
}

/// Sends `sig` to the thread of `thread` (`pthread_kill`): a blocking sleep in that thread
/// returns `EINTR`, so a [`MonotonicClock::with_stop_flag`](super::MonotonicClock::with_stop_flag)
/// sleep ends at once. A thread that already finished is fine (the call has no effect).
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
