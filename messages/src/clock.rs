//! The stamp clock of the protocol: every `stamp_ns` field is `CLOCK_MONOTONIC` of the host, in
//! nanoseconds (all peers share the machine, so their stamps are comparable; a foreign peer
//! reads the same clock, e.g. Python's `time.monotonic_ns()` on Linux).
//!
//! The daemon's loop clock (`dujd_rt::MonotonicClock`) is this clock, so a command's stamp and
//! the daemon's idea of "now" (staleness, latency) are on one time line.

const NS_PER_S: u64 = 1_000_000_000;

/// `CLOCK_MONOTONIC` now, ns: what to put into [`PoseCommand::stamp_ns`](crate::PoseCommand::stamp_ns).
/// Cheap (vDSO, no system call) and allocation-free.
pub fn monotonic_now_ns() -> u64 {
    let ts = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    // Monotonic time starts at boot: both fields are non-negative.
    (ts.tv_sec as u64) * NS_PER_S + ts.tv_nsec as u64
}
