//! ROS time and the daemon's time, and how a stamp crosses between them.
//!
//! ROS header stamps are ROS time: the system clock (`CLOCK_REALTIME`, ns since the Unix epoch)
//! unless the graph runs on simulated time, which the bridge does not support. dujd's stamps
//! (`PoseCommand::stamp_ns`, `JointState::stamp_ns`, `JointSetpoint::stamp_ns`) are
//! `CLOCK_MONOTONIC` of the daemon's host ([`messages::clock`]). The two clocks run at the same
//! rate but differ by an offset that changes whenever the system clock is stepped or slewed
//! (NTP, PTP, an operator), so the bridge never passes a stamp through raw: it reads both
//! clocks back to back ([`ClockPair::now`]) when it converts, and
//!
//! - **in** (a PoseStamped or JointState from ROS): `monotonic = ros − (realtime_now −
//!   monotonic_now)`, after checking the stamp is within `[stamps]`' bounds of `realtime_now`
//!   ([`StampRules`]): older than `max-age-ms` or further ahead than `max-lead-ms` is refused;
//!   ahead by less (clock skew from another host) is taken as now; zero (ROS's "unset") is the
//!   arrival time or refused, as configured;
//! - **out** (a setpoint to ROS): `ros = monotonic + (realtime_now − monotonic_now)`.
//!
//! A stamp therefore keeps its distance from *now* across the bridge: a pose stamped 3 ms ago in
//! ROS time reaches the daemon stamped 3 ms ago in monotonic time. The offset is read at every
//! conversion, so a step of the system clock shifts the ROS side's stamps and the bridge's
//! reading of them together (a peer on the same host) and costs nothing; a peer on another
//! host must keep its clock synchronised to this one (chrony, PTP): its error adds to every
//! stamp, and beyond `max-lead-ms` / `max-age-ms` its commands are refused.
//!
//! Pure functions over a [`ClockPair`] passed in, so tests choose the clocks.

use dujd_ros_msgs::Time;

const NS_PER_S: i64 = 1_000_000_000;

/// Two monotonic reads around the realtime one this close (ns) make a consistent pair.
pub const CONSISTENT_NS: u64 = 20_000;
/// Reads of the pair at most, when preempted.
pub const PAIR_READS: usize = 4;

/// Both clocks read back to back, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockPair {
    /// `CLOCK_REALTIME` (ROS time), ns since the Unix epoch.
    pub realtime_ns: i64,
    /// `CLOCK_MONOTONIC` (the protocol's stamp clock), ns.
    pub monotonic_ns: u64,
}

impl ClockPair {
    /// Reads both clocks: the monotonic one twice around the realtime one, taking the middle,
    /// so the pair is consistent to within the reads' cost (tens of ns, vDSO). A read the
    /// thread was preempted in (the two monotonic reads more than [`CONSISTENT_NS`] apart) is
    /// taken again, up to [`PAIR_READS`] times, keeping the tightest: a pair off by half a
    /// preemption shifts every stamp converted with it (measured in a loaded CI run: a joint
    /// state taken as ahead of now, and the next refused as out of order).
    pub fn now() -> Self {
        let read = || {
            let before = messages::clock::monotonic_now_ns();
            let rt = rustix::time::clock_gettime(rustix::time::ClockId::Realtime);
            let after = messages::clock::monotonic_now_ns();
            let gap = after - before;
            let pair = Self {
                realtime_ns: rt.tv_sec as i64 * NS_PER_S + rt.tv_nsec as i64,
                monotonic_ns: before + gap / 2,
            };
            (gap, pair)
        };
        let mut best = read();
        for _ in 1..PAIR_READS {
            if best.0 <= CONSISTENT_NS {
                break;
            }
            let next = read();
            if next.0 < best.0 {
                best = next;
            }
        }
        best.1
    }

    /// `realtime − monotonic`, ns: add it to a monotonic stamp to get ROS time.
    pub fn offset_ns(&self) -> i64 {
        self.realtime_ns - self.monotonic_ns as i64
    }

    /// A monotonic stamp as ROS time (time zero for a stamp before the epoch,
    /// which a valid monotonic stamp never maps to).
    pub fn to_ros(&self, monotonic_ns: u64) -> Time {
        Time::from_ns(monotonic_ns as i64 + self.offset_ns())
    }
}

/// What to do with a zero stamp (ROS's "unset").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZeroStamp {
    /// Take the time of arrival (what `ros2 topic pub` without a stamp gets).
    Arrival,
    /// Refuse the message.
    Reject,
}

/// The bounds on incoming stamps (`[stamps]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StampRules {
    /// Older than this (against the bridge's clock on arrival) is refused, ns.
    pub max_age_ns: i64,
    /// Further ahead than this is refused; less ahead is taken as now, ns.
    pub max_lead_ns: i64,
    /// A zero stamp.
    pub zero: ZeroStamp,
}

/// Why a stamp was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StampError {
    /// `nanosec` ≥ 10⁹.
    Malformed,
    /// Zero, and `[stamps] zero = "reject"`.
    Unset,
    /// Older than `max-age-ms`.
    TooOld,
    /// Further ahead than `max-lead-ms`.
    InFuture,
}

/// How a stamp was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StampTaken {
    /// As it was.
    AsIs,
    /// Zero: the arrival time was used.
    Arrival,
    /// Ahead of now by less than `max-lead-ms`: now was used.
    Clamped,
}

/// A ROS stamp as `CLOCK_MONOTONIC` ns, checked against `rules` at `now` (see the module
/// docs).
pub fn to_monotonic(
    stamp: Time,
    now: ClockPair,
    rules: &StampRules,
) -> Result<(u64, StampTaken), StampError> {
    let ros_ns = stamp.to_ns().ok_or(StampError::Malformed)?;
    if ros_ns == 0 {
        return match rules.zero {
            ZeroStamp::Arrival => Ok((now.monotonic_ns, StampTaken::Arrival)),
            ZeroStamp::Reject => Err(StampError::Unset),
        };
    }
    let ahead_ns = ros_ns - now.realtime_ns;
    if ahead_ns > rules.max_lead_ns {
        return Err(StampError::InFuture);
    }
    if ahead_ns > 0 {
        return Ok((now.monotonic_ns, StampTaken::Clamped));
    }
    let age_ns = -ahead_ns;
    if age_ns > rules.max_age_ns || age_ns as u64 >= now.monotonic_ns {
        return Err(StampError::TooOld);
    }
    Ok((now.monotonic_ns - age_ns as u64, StampTaken::AsIs))
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOW: ClockPair = ClockPair { realtime_ns: 1_766_000_000_123_456_789, monotonic_ns: 5_000_000_000 };
    const RULES: StampRules =
        StampRules { max_age_ns: 100_000_000, max_lead_ns: 10_000_000, zero: ZeroStamp::Arrival };

    fn ros(ns: i64) -> Time {
        Time::from_ns(ns)
    }

    #[test]
    fn a_stamp_keeps_its_distance_from_now_across_the_bridge() {
        let three_ms_ago = ros(NOW.realtime_ns - 3_000_000);
        assert_eq!(
            to_monotonic(three_ms_ago, NOW, &RULES),
            Ok((NOW.monotonic_ns - 3_000_000, StampTaken::AsIs))
        );
        // And back out: the same ROS time.
        assert_eq!(NOW.to_ros(NOW.monotonic_ns - 3_000_000), three_ms_ago);
    }

    #[test]
    fn nanoseconds_of_a_second_or_more_are_malformed() {
        let bad = Time { sec: 1_766_000_000, nanosec: 1_000_000_000 };
        assert_eq!(to_monotonic(bad, NOW, &RULES), Err(StampError::Malformed));
    }

    #[test]
    fn a_zero_stamp_is_the_arrival_time_or_refused() {
        assert_eq!(to_monotonic(Time::default(), NOW, &RULES), Ok((NOW.monotonic_ns, StampTaken::Arrival)));
        let strict = StampRules { zero: ZeroStamp::Reject, ..RULES };
        assert_eq!(to_monotonic(Time::default(), NOW, &strict), Err(StampError::Unset));
    }

    #[test]
    fn stamps_beyond_the_bounds_are_refused_and_a_small_lead_is_now() {
        let old = ros(NOW.realtime_ns - 100_000_001);
        assert_eq!(to_monotonic(old, NOW, &RULES), Err(StampError::TooOld));
        let at_bound = ros(NOW.realtime_ns - 100_000_000);
        assert!(to_monotonic(at_bound, NOW, &RULES).is_ok());
        let future = ros(NOW.realtime_ns + 10_000_001);
        assert_eq!(to_monotonic(future, NOW, &RULES), Err(StampError::InFuture));
        let slightly_ahead = ros(NOW.realtime_ns + 2_000_000);
        assert_eq!(to_monotonic(slightly_ahead, NOW, &RULES), Ok((NOW.monotonic_ns, StampTaken::Clamped)));
        // A stamp from 1970 (a clock never set) is far off, not a huge age that underflows.
        assert_eq!(to_monotonic(Time { sec: 5, nanosec: 0 }, NOW, &RULES), Err(StampError::TooOld));
    }

    #[test]
    fn an_age_beyond_the_monotonic_clock_is_too_old_even_with_a_huge_bound() {
        let lax = StampRules { max_age_ns: i64::MAX, ..RULES };
        let before_boot = ros(NOW.realtime_ns - NOW.monotonic_ns as i64 - 1);
        assert_eq!(to_monotonic(before_boot, NOW, &lax), Err(StampError::TooOld));
    }

    #[test]
    fn the_clock_pair_is_consistent_with_both_clocks() {
        let a = ClockPair::now();
        let b = ClockPair::now();
        assert!(b.monotonic_ns >= a.monotonic_ns);
        // The offset moves only when the system clock is adjusted: not by seconds between reads.
        assert!((b.offset_ns() - a.offset_ns()).abs() < 1_000_000_000, "{a:?} {b:?}");
    }
}
