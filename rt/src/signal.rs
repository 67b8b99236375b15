//! What dujd's processes do with signals: every signal whose default action would end the
//! process either sets the stop flag (the controlled stop: the daemon brings the arm to rest,
//! writes its `final` record and exits with a code that names the signal) or is deliberately
//! ignored, and the flag coexists with iceoryx2's own signal handlers. The handler is
//! [`signal_hook`]'s, not a hand-written one.
//!
//! # Which signals do what
//!
//! | signals | action | why |
//! |---|---|---|
//! | `SIGINT`, `SIGTERM` | stop; exit 0 | Ctrl-C, `kill`, `systemctl stop`: the normal way to end a run |
//! | `SIGHUP` | stop; exit 129 | the terminal or ssh session closed (the README's "Terminal 1") |
//! | `SIGQUIT` | stop; exit 131 | Ctrl-\: a user who wants out |
//! | `SIGUSR1`, `SIGUSR2`, `SIGALRM`, `SIGSTKFLT`, `SIGRTMIN`…`SIGRTMAX` | stop; exit 128 + n | no meaning in dujd; their default ends the process, so whoever sent one wanted it ended: ended under control |
//! | `SIGXCPU` | stop; exit 152 | `RLIMIT_RTTIME` or `RLIMIT_CPU` reached (the kernel sends `SIGKILL` at the hard limit: set it above the soft one plus the stop time) |
//! | `SIGPWR` | stop; exit 158 | the power is failing: stop the arm while it can be stopped |
//! | `SIGSYS` | stop; exit 159 | a forbidden system call (seccomp) or a `kill`: the call failed, the loop can still stop the arm |
//! | `SIGPIPE` | ignored | a closed pipe or socket: the write fails with `EPIPE` and is handled there (a closed terminal must not stop the log) |
//! | `SIGXFSZ` | ignored | `RLIMIT_FSIZE` reached: the deadline log's write fails with `EFBIG`, the logger counts the lost records; a log limit does not stop an arm |
//! | `SIGIO`/`SIGPOLL` | ignored | dujd asks for no signal-driven I/O; a stray one means nothing |
//! | `SIGPROF`, `SIGVTALRM` | ignored | profilers' timers (iceoryx2 records them too) |
//! | `SIGKILL`, `SIGSTOP` | the kernel's | cannot be caught: after `SIGKILL` the drive must stop on its own; a `SIGSTOP` is a stall ([`crate::pacer`], the daemon's `stalled` fault) |
//! | `SIGSEGV`, `SIGBUS`, `SIGILL`, `SIGFPE`, `SIGTRAP`, `SIGABRT` | default (core) | the program itself is broken: it cannot be trusted to stop the arm, and the drive's own watchdog must |
//!
//! `SIGTSTP`, `SIGTTIN`, `SIGTTOU` (default: stop the process) and `SIGCONT`, `SIGURG`,
//! `SIGCHLD`, `SIGWINCH` (default: nothing) are left as iceoryx2 sets them: recorded, not acted
//! on (Ctrl-Z does not freeze the loop).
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
//! The iceoryx2 ports of `messages::ports` create nodes, services and ports only and never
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

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::OnceLock;

use super::{last_errno, Result, RtError};

/// The signals whose arrival asks for the controlled stop (module docs), besides the real-time
/// signals `SIGRTMIN..=SIGRTMAX` ([`realtime_signals`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopSignal {
    /// `SIGINT` (Ctrl-C).
    Interrupt,
    /// `SIGTERM` (`kill`, systemd stop).
    Terminate,
    /// `SIGHUP` (the terminal closed).
    Hangup,
    /// `SIGQUIT` (Ctrl-\).
    Quit,
    /// `SIGUSR1`.
    User1,
    /// `SIGUSR2`.
    User2,
    /// `SIGALRM`.
    Alarm,
    /// `SIGXCPU` (`RLIMIT_RTTIME`, `RLIMIT_CPU`).
    CpuLimit,
    /// `SIGPWR`.
    PowerFailure,
    /// `SIGSTKFLT`.
    StackFault,
    /// `SIGSYS`.
    BadSystemCall,
}

impl StopSignal {
    /// Every one of them.
    pub const ALL: [StopSignal; 11] = [
        StopSignal::Interrupt,
        StopSignal::Terminate,
        StopSignal::Hangup,
        StopSignal::Quit,
        StopSignal::User1,
        StopSignal::User2,
        StopSignal::Alarm,
        StopSignal::CpuLimit,
        StopSignal::PowerFailure,
        StopSignal::StackFault,
        StopSignal::BadSystemCall,
    ];

    /// The signal number.
    pub fn number(self) -> libc::c_int {
        match self {
            Self::Interrupt => libc::SIGINT,
            Self::Terminate => libc::SIGTERM,
            Self::Hangup => libc::SIGHUP,
            Self::Quit => libc::SIGQUIT,
            Self::User1 => libc::SIGUSR1,
            Self::User2 => libc::SIGUSR2,
            Self::Alarm => libc::SIGALRM,
            Self::CpuLimit => libc::SIGXCPU,
            Self::PowerFailure => libc::SIGPWR,
            Self::StackFault => libc::SIGSTKFLT,
            Self::BadSystemCall => libc::SIGSYS,
        }
    }

    /// `"SIGINT"`, `"SIGTERM"`, ...
    pub fn name(self) -> &'static str {
        match self {
            Self::Interrupt => "SIGINT",
            Self::Terminate => "SIGTERM",
            Self::Hangup => "SIGHUP",
            Self::Quit => "SIGQUIT",
            Self::User1 => "SIGUSR1",
            Self::User2 => "SIGUSR2",
            Self::Alarm => "SIGALRM",
            Self::CpuLimit => "SIGXCPU",
            Self::PowerFailure => "SIGPWR",
            Self::StackFault => "SIGSTKFLT",
            Self::BadSystemCall => "SIGSYS",
        }
    }
}

/// The real-time signals, `SIGRTMIN..=SIGRTMAX` (the ones the C library leaves to programs).
pub fn realtime_signals() -> std::ops::RangeInclusive<libc::c_int> {
    libc::SIGRTMIN()..=libc::SIGRTMAX()
}

/// The signals ignored on purpose (module docs), with their names.
pub const IGNORED_SIGNALS: [(libc::c_int, &str); 5] = [
    (libc::SIGPIPE, "SIGPIPE"),
    (libc::SIGXFSZ, "SIGXFSZ"),
    (libc::SIGIO, "SIGIO"),
    (libc::SIGPROF, "SIGPROF"),
    (libc::SIGVTALRM, "SIGVTALRM"),
];

/// The exit code of a process that stopped under control because of signal `sig` (module docs):
/// 0 for `SIGINT` and `SIGTERM`, the shell's 128 + n for the others.
pub fn exit_code_for(sig: libc::c_int) -> u8 {
    if sig == libc::SIGINT || sig == libc::SIGTERM {
        0
    } else {
        (128 + sig).clamp(0, 255) as u8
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

/// The flag, set by every stop signal.
static STOP: AtomicBool = AtomicBool::new(false);

/// The first stop signal received (0: none yet).
static FIRST: AtomicI32 = AtomicI32::new(0);

/// The result of the one installation: the address of `signal-hook`'s handler (to recognise
/// it in [`stop_signal_disposition`]), or why it failed.
static INSTALLED: OnceLock<Result<usize>> = OnceLock::new();

fn install_once() -> Result<usize> {
    // iceoryx2's handlers first, so that ours chain to them and are never replaced by them.
    if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
        let _ = FIRST.compare_exchange(0, libc::SIGTERM, Ordering::SeqCst, Ordering::SeqCst);
        STOP.store(true, Ordering::SeqCst);
    }
    let stops = StopSignal::ALL
        .iter()
        .map(|s| (s.number(), s.name()))
        .chain(realtime_signals().map(|n| (n, "SIGRT")));
    for (number, name) in stops {
        // SAFETY: the action only stores to two atomics (async-signal-safe); signal-hook saves
        // and restores errno around it and chains to the handler it found (iceoryx2's).
        let registered = unsafe {
            signal_hook::low_level::register(number, move || {
                let _ = FIRST.compare_exchange(0, number, Ordering::SeqCst, Ordering::SeqCst);
                STOP.store(true, Ordering::SeqCst);
            })
        };
        registered.map_err(|e| RtError::Signal {
            what: "installing the stop handler",
            signal: name,
            errno: e.raw_os_error().unwrap_or(0),
        })?;
    }
    for (number, name) in IGNORED_SIGNALS {
        // SAFETY: SIG_IGN is a valid disposition for these (none is SIGKILL or SIGSTOP).
        if unsafe { libc::signal(number, libc::SIG_IGN) } == libc::SIG_ERR {
            return Err(RtError::Signal { what: "ignoring", signal: name, errno: last_errno() });
        }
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

/// Makes sure iceoryx2's signal handlers exist, then installs the stop handler for every
/// [`StopSignal`] and real-time signal on top of them (chained; see the module docs), ignores
/// the [`IGNORED_SIGNALS`], and returns the flag the stop signals set. Idempotent.
pub fn install_stop_flag() -> Result<&'static AtomicBool> {
    INSTALLED.get_or_init(install_once).clone()?;
    Ok(&STOP)
}

/// Whether a stop signal has arrived since [`install_stop_flag`] (or since the flag was last
/// cleared by its owner).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Acquire)
}

/// The first stop signal that arrived, if any (its number: see [`exit_code_for`]).
pub fn first_stop_signal() -> Option<libc::c_int> {
    Some(FIRST.load(Ordering::Acquire)).filter(|&n| n != 0)
}

/// Whether our handler is in place for every [`StopSignal`]; `false` before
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

/// The signals [`with_signals_blocked`] blocks: every one but those the kernel sends for
/// a fault of the thread itself (`SIGSEGV`, `SIGBUS`, `SIGILL`, `SIGFPE`, `SIGTRAP`: blocked,
/// they would kill without a handler), `SIGABRT` (`abort` unblocks it anyway) and the two that
/// cannot be blocked.
fn spawned_threads_mask() -> libc::sigset_t {
    // SAFETY: an all-zero sigset_t is valid storage for sigfillset, which initialises it.
    let mut set: libc::sigset_t = unsafe { core::mem::zeroed() };
    // SAFETY: `set` is valid and writable; the signal numbers are valid.
    unsafe {
        libc::sigfillset(&mut set);
        for sig in [
            libc::SIGSEGV,
            libc::SIGBUS,
            libc::SIGILL,
            libc::SIGFPE,
            libc::SIGTRAP,
            libc::SIGABRT,
            libc::SIGKILL,
            libc::SIGSTOP,
        ] {
            libc::sigdelset(&mut set, sig);
        }
    }
    set
}

/// Restores the calling thread's signal mask when dropped (a panic in `f` included).
struct RestoreMask(libc::sigset_t);

impl Drop for RestoreMask {
    fn drop(&mut self) {
        // SAFETY: `self.0` is the mask `pthread_sigmask` returned; a null `oldset` is allowed.
        unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &self.0, core::ptr::null_mut()) };
    }
}

/// Runs `f` with the process's asynchronous signals blocked in the calling thread, then
/// restores its mask: the threads `f` starts (a library's worker threads) inherit the blocked
/// mask, so a signal sent to the process (Ctrl-C, `kill`) is delivered to a thread that does
/// not block it (the caller, once `f` returned), never to a worker's `epoll_wait`, which would
/// fail with `EINTR`. rustdds's event loop ends on that error, and the DDS participant then
/// logs a page of errors while it is dropped (`dujd-ros2` on a clean `SIGINT`, before). A
/// signal that arrives while `f` runs is delivered when it returns. The stop flag
/// ([`install_stop_flag`]) is process-wide: it is set whichever thread takes the signal.
pub fn with_signals_blocked<T>(f: impl FnOnce() -> T) -> Result<T> {
    let mask = spawned_threads_mask();
    // SAFETY: an all-zero sigset_t is valid storage for the old mask pthread_sigmask writes.
    let mut old: libc::sigset_t = unsafe { core::mem::zeroed() };
    // SAFETY: both sets are valid for the call.
    let rc = unsafe { libc::pthread_sigmask(libc::SIG_BLOCK, &mask, &mut old) };
    if rc != 0 {
        return Err(RtError::SignalMask { errno: rc });
    }
    let _restore = RestoreMask(old);
    Ok(f())
}

/// Whether the calling thread blocks `sig` (for tests and diagnostics).
pub fn signal_blocked(sig: libc::c_int) -> bool {
    // SAFETY: an all-zero sigset_t is valid storage; a null `set` only queries the mask.
    let mut current: libc::sigset_t = unsafe { core::mem::zeroed() };
    // SAFETY: `current` is valid and writable.
    unsafe {
        libc::pthread_sigmask(libc::SIG_BLOCK, core::ptr::null(), &mut current);
        libc::sigismember(&current, sig) == 1
    }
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
