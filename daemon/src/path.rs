//! The commanded path: the pose commands as knots of a path in time, sampled on the daemon's
//! own tick grid.
//!
//! A controller's commands and the daemon's ticks run on two clocks' worth of scheduling: even
//! at the same rate, a tick sees no new command when the controller woke a little late and two
//! when it then caught up. Taking the newest command as the tick's target turns that jitter into
//! a target that stands still for a tick and then jumps two steps: accelerations of `v/dt` that
//! no jerk-limited generator can follow, so the setpoints fall behind the commands by
//! millimetres. A controller slower than the loop (100 Hz into 1 kHz) gives a staircase.
//!
//! So each command is a knot at its `stamp_ns` (the time its pose is for; or where
//! [`crate::command_clock`] places it), and the tick at nominal time `T` follows the path at
//! its path time ([`crate::stream`]: `T − delay`, the delay adapting to the controller, or
//! behind that while a stall is taken back): a C¹ cubic through the knots, the orientation a
//! normalised blend of their quaternions, by the protocol's rule ([`messages::path`], the same
//! that `duj-client` checks against). The path is then a smooth function
//! of time whatever the arrival jitter, as long as a command arrives within the delay. When none
//! has (the controller is late, stalled, or slower than the delay), the last segment goes on at
//! its velocity for at most `loop.command-extrapolation-ms` past the newest command, then the
//! path holds there; those setpoints carry `FLAG_EXTRAPOLATED`. A controller that stalls for
//! 5–25 ms (this machine's worst) is then ridden out with micrometres of error instead of a stop
//! and a catch-up of millimetres; a controller that died moves the arm on for that time at most,
//! and the stale timeout stops it (`holding-stale`).
//!
//! A knot does not join the path, which restarts at it instead (a step the generator then
//! follows within its limits), when:
//! - its stamp is not plausible on this host's `CLOCK_MONOTONIC`: 0, in the future by more than a
//!   period, older than the stale timeout, or not after the previous knot (its knot time is then
//!   the tick's own time; the next command placed by its own time, after the last knot that was,
//!   starts the path again at that time: the tick's time lies after the stamps of the commands
//!   taken at later ticks, which would otherwise each be "not after" it in turn);
//! - it is a jump: farther from the previous knot than [`JUMP_SPEED_M_S`] or
//!   [`JUMP_RATE_RAD_S`] over the time between them, or more than the stale timeout later.
//!
//! With `delay = 0` the path is the newest command itself (no interpolation).
//!
//! The knots must reach back in time as far as a path time can lag the newest command: the
//! longest delay plus a stall's lag (`loop.command-delay-max-ms + loop.stall-timeout-ms`, the
//! path's *reach*). A fixed number of knots reaches back by their count times their spacing, so
//! the spacing has a floor, [`CommandPath::min_spacing_ns`]: twice the reach over [`KNOTS`]
//! (0.14 ms with the defaults). A command closer than that to the knot before the newest
//! replaces the newest instead of joining after it: the newest knot is always the newest
//! command, and the knots before it lie at least the floor apart, so the path reaches twice its
//! reach back whatever the command rate. (A controller at 32 commands a tick, 32 kHz, otherwise
//! filled the knots within 32 ms, and a 40 ms stall became a `stalled` fault.) Controllers at up
//! to 7 kHz (with the defaults) lose no knot. A faster one's path goes through its commands
//! every 0.14 ms or so: the loop samples the path once a period, and between knots that close
//! the cubic differs from the one through every command by the path's curvature over a fraction
//! of a period squared (nanometres).
//!
//! Fixed size ([`KNOTS`]), no allocation.

use kinematics::Pose;
use messages::path::{self as rule, Knot};

/// Knots kept, at least [`CommandPath::min_spacing_ns`] apart: twice the path's reach (the
/// longest delay plus a stall's lag, [`crate::stream`]) at any command rate, and 1024 commands of
/// a slower controller (a second at 1 kHz); a path time older than the knots cover holds the
/// oldest knot. 64 kB.
pub const KNOTS: usize = 1024;

/// The least time between two knots kept, but the newest and the one before it, for a path
/// whose knots reach back twice `reach_ns` (module docs), ns. The same for the velocity
/// commands' ring ([`crate::placed`]).
pub fn min_spacing_ns(reach_ns: u64) -> u64 {
    reach_ns.saturating_mul(2) / KNOTS as u64
}

/// A translation faster than this between two knots is a jump, not a path, m/s.
pub const JUMP_SPEED_M_S: f64 = 5.0;

/// A rotation faster than this between two knots is a jump, rad/s.
pub const JUMP_RATE_RAD_S: f64 = 20.0;

/// What became of a command offered to the path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandPlacement {
    /// A knot of the path at its stamp.
    Knot,
    /// Its stamp was not plausible: a knot at the tick's time, the path restarted.
    UnalignedStamp,
    /// A jump: the path restarted at it.
    Jump,
}

/// The commanded path (module docs).
#[derive(Debug, Clone)]
pub struct CommandPath {
    delay_ns: u64,
    extrapolation_ns: u64,
    period_ns: u64,
    max_gap_ns: u64,
    min_spacing_ns: u64,
    /// The newest knot is at the tick's time (an unplaceable stamp): the time of the last knot
    /// placed by its own time before it (0: none).
    newest_at_tick: Option<u64>,
    knots: [Knot; KNOTS],
    /// Knots in use; the newest is `knots[(head + len - 1) % KNOTS]`.
    len: usize,
    head: usize,
}

impl CommandPath {
    /// An empty path sampled `delay_ns` behind the tick, extrapolated for at most
    /// `extrapolation_ns` past the newest knot; knots farther apart than `max_gap_ns` (the stale
    /// timeout) do not interpolate. Its knots reach back twice `reach_ns`, the longest a path
    /// time lags the newest command without a fault (module docs).
    pub fn new(delay_ns: u64, extrapolation_ns: u64, period_ns: u64, max_gap_ns: u64, reach_ns: u64) -> Self {
        Self {
            delay_ns,
            extrapolation_ns,
            period_ns,
            max_gap_ns,
            min_spacing_ns: min_spacing_ns(reach_ns),
            newest_at_tick: None,
            knots: [Knot::default(); KNOTS],
            len: 0,
            head: 0,
        }
    }

    /// Forgets every knot (the next command starts the path).
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
        self.newest_at_tick = None;
    }

    fn knot(&self, i: usize) -> &Knot {
        &self.knots[(self.head + i) % KNOTS]
    }

    fn newest(&self) -> Option<&Knot> {
        self.len.checked_sub(1).map(|i| self.knot(i))
    }

    /// The least time between two knots, but the newest and the one before it, ns (module docs).
    pub fn min_spacing_ns(&self) -> u64 {
        self.min_spacing_ns
    }

    /// The time of the newest knot (`None` before the first).
    pub fn newest_time(&self) -> Option<u64> {
        self.newest().map(|k| k.t_ns)
    }

    /// Whether the knots a path time `s` needs were dropped: the path is full and `s` lies
    /// before its oldest knot (a lag longer than [`KNOTS`] commands).
    pub fn dropped_before(&self, s: u64) -> bool {
        self.len == KNOTS && s < self.knot(0).t_ns
    }

    /// Adds a validated command (unit quaternion) received at tick time `now_ns`: after the
    /// newest knot, or in its place when that one is closer than the minimum spacing to the
    /// knot before it (module docs).
    pub fn push(
        &mut self,
        stamp_ns: u64,
        position: [f64; 3],
        xyzw: [f64; 4],
        now_ns: u64,
    ) -> CommandPlacement {
        let on_this_host = stamp_ns != 0
            && stamp_ns <= now_ns.saturating_add(self.period_ns)
            && stamp_ns.saturating_add(self.max_gap_ns) >= now_ns;
        // After a knot at a tick's time, the next command placed by its own time starts the path
        // again there, as long as it is after the last knot placed by its own time: the tick's
        // time is later than the stamps of the commands that arrive at later ticks.
        let at_tick_before = self.newest_at_tick;
        if let Some(own) = at_tick_before {
            if on_this_host && stamp_ns > own && self.newest().is_some_and(|n| stamp_ns <= n.t_ns) {
                self.clear();
            }
        }
        let newest = self.newest().copied();
        let plausible = on_this_host && newest.is_none_or(|p| stamp_ns > p.t_ns);
        // The newest knot gives way when it is too close to the one before: the command then
        // joins the path after that one.
        let replaces = self.len >= 2
            && newest.is_some_and(|n| n.t_ns - self.knot(self.len - 2).t_ns < self.min_spacing_ns);
        let previous = if replaces { Some(*self.knot(self.len - 2)) } else { newest };
        let mut knot = Knot { t_ns: if plausible { stamp_ns } else { now_ns }, position, xyzw };
        let joined = match previous {
            _ if !plausible => CommandPlacement::UnalignedStamp,
            None => CommandPlacement::Knot,
            Some(p) => {
                knot.xyzw = rule::same_hemisphere(&p.xyzw, knot.xyzw);
                let dt = (knot.t_ns - p.t_ns) as f64 * 1e-9;
                let distance = dist3(&p.position, &knot.position);
                let dot: f64 = p.xyzw.iter().zip(&knot.xyzw).map(|(x, y)| x * y).sum();
                let angle = 2.0 * dot.clamp(-1.0, 1.0).acos();
                if knot.t_ns - p.t_ns > self.max_gap_ns
                    || distance > JUMP_SPEED_M_S * dt
                    || angle > JUMP_RATE_RAD_S * dt
                {
                    CommandPlacement::Jump
                } else {
                    CommandPlacement::Knot
                }
            }
        };
        if joined != CommandPlacement::Knot {
            self.clear();
        } else if replaces {
            self.len -= 1;
        }
        if self.len == KNOTS {
            self.head = (self.head + 1) % KNOTS;
            self.len -= 1;
        }
        let at = (self.head + self.len) % KNOTS;
        self.knots[at] = knot;
        self.len += 1;
        self.newest_at_tick = (!plausible).then(|| {
            // The last knot placed by its own time (0: none since the path was cleared).
            at_tick_before.or(newest.map(|n| n.t_ns)).unwrap_or(0)
        });
        joined
    }

    /// The path at path time `s` (the tick's nominal time less the delay, or behind that while
    /// a stall is taken back: [`crate::stream`]), and whether that point lies past the newest
    /// knot (extrapolated, or the newest held); `None` before the first knot.
    pub fn sample(&self, s: u64) -> Option<(Pose, bool)> {
        let newest = *self.newest()?;
        let late = self.delay_ns > 0 && s > newest.t_ns;
        self.interpolate(s).map(|pose| (pose, late))
    }

    fn interpolate(&self, s: u64) -> Option<Pose> {
        let newest = *self.newest()?;
        if self.delay_ns == 0 || self.len == 1 {
            return Some(Pose::from_quaternion(newest.position, newest.xyzw));
        }
        let n = self.len - 1;
        let (position, xyzw) = if s >= newest.t_ns {
            // Ahead of the newest knot: on along its tangent, for a limited time.
            rule::beyond(&self.last_knots(n, 3), (s - newest.t_ns).min(self.extrapolation_ns))
        } else {
            // The segment [a, b] with a.t ≤ s < b.t (i: the first knot after s), or the oldest
            // knot; the knots' times increase, so a binary search finds it.
            let (mut lo, mut hi) = (0, n);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if self.knot(mid).t_ns > s {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            if lo == 0 {
                let oldest = *self.knot(0);
                return Some(Pose::from_quaternion(oldest.position, oldest.xyzw));
            }
            rule::between(&self.last_knots(lo, 4), s)
        };
        Some(Pose::from_quaternion(position, xyzw))
    }

    /// Up to `count` consecutive knots ending at knot `last` (oldest first), in a fixed array.
    fn last_knots(&self, last: usize, count: usize) -> KnotRun {
        let first = (last + 1).saturating_sub(count);
        let mut run = KnotRun { knots: [Knot::default(); 4], len: 0 };
        for i in first..=last {
            run.knots[run.len] = *self.knot(i);
            run.len += 1;
        }
        run
    }
}

/// A few consecutive knots, as the path rule takes them (no allocation).
#[derive(Debug, Clone, Copy)]
struct KnotRun {
    knots: [Knot; 4],
    len: usize,
}

impl std::ops::Deref for KnotRun {
    type Target = [Knot];

    fn deref(&self) -> &[Knot] {
        &self.knots[..self.len]
    }
}

fn dist3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const Q: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

    impl CommandPath {
        /// The path at the tick `tick_ns`: at its nominal time less the delay.
        fn _sample(&self, tick_ns: u64) -> Option<Pose> {
            self.at_tick(tick_ns).map(|(pose, _)| pose)
        }

        fn at_tick(&self, tick_ns: u64) -> Option<(Pose, bool)> {
            self.sample(tick_ns.saturating_sub(self.delay_ns))
        }
    }

    fn path() -> CommandPath {
        CommandPath::new(2 * MS, 2 * MS, MS, 100 * MS, 70 * MS)
    }

    /// x in mm (the tests' knots move 1 mm per ms, well within a path).
    fn x(p: &Pose) -> f64 {
        p.position.x * 1e3
    }

    fn at(mm: f64) -> [f64; 3] {
        [mm * 1e-3, 0.0, 0.0]
    }

    #[test]
    fn samples_the_path_delay_behind_the_tick_whatever_the_arrival() {
        let mut p = path();
        // Knots every ms at x = t (mm): sampled 2 ms behind, each tick sees x = T - 2 exactly
        // (10.75: extrapolated), whatever the arrival.
        for k in 1..=10u64 {
            assert_eq!(p.push(k * MS, at(k as f64), Q, k * MS + 300_000), CommandPlacement::Knot);
        }
        for t in [5.0, 7.25, 10.0, 10.75] {
            let pose = p._sample((t * 1e6) as u64 + 2 * MS).unwrap();
            assert!((x(&pose) - t).abs() < 1e-9, "{t}: {}", x(&pose));
        }
    }

    #[test]
    fn extrapolates_by_the_delay_then_holds_and_holds_the_oldest_before_the_knots() {
        let mut p = path();
        p.push(MS, at(1.0), Q, MS);
        p.push(2 * MS, at(2.0), Q, 2 * MS);
        assert!((x(&p._sample(2 * MS + 2 * MS + MS / 2).unwrap()) - 2.5).abs() < 1e-9);
        // At most 2 ms (the extrapolation here) past the newest knot.
        assert!((x(&p._sample(10 * MS).unwrap()) - 4.0).abs() < 1e-9);
        assert_eq!(p.at_tick(4 * MS).map(|(_, late)| late), Some(false), "on the last knot");
        assert_eq!(p.at_tick(4 * MS + 1).map(|(_, late)| late), Some(true), "past it");
        assert!((x(&p._sample(2 * MS).unwrap()) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn implausible_stamps_and_jumps_restart_the_path_at_the_command() {
        let mut p = path();
        p.push(MS, [0.0; 3], Q, MS);
        assert_eq!(p.push(0, at(1.0), Q, 2 * MS), CommandPlacement::UnalignedStamp);
        assert_eq!(p.push(3_600_000 * MS, at(1.0), Q, 3 * MS), CommandPlacement::UnalignedStamp);
        assert_eq!(p.push(MS, at(1.0), Q, 4 * MS), CommandPlacement::UnalignedStamp, "not after");
        assert_eq!(p.push(5 * MS, at(2.0), Q, 5 * MS), CommandPlacement::Knot);
        // 1 m in 1 ms is a jump: the new pose at once, not a blend.
        assert_eq!(p.push(6 * MS, at(1000.0), Q, 6 * MS), CommandPlacement::Jump);
        assert!((x(&p._sample(6 * MS).unwrap()) - 1000.0).abs() < 1e-9);
        // A half turn in a ms too, and a command 200 ms after the last.
        assert_eq!(p.push(7 * MS, at(1000.0), [1.0, 0.0, 0.0, 0.0], 7 * MS), CommandPlacement::Jump);
        assert_eq!(p.push(207 * MS, at(1000.0), [1.0, 0.0, 0.0, 0.0], 207 * MS), CommandPlacement::Jump);
    }

    #[test]
    fn one_unplaceable_stamp_restarts_the_path_once_not_for_every_command_after_it() {
        // A 1 kHz controller stamping exactly, each command taken at the tick 1.03 ms after its
        // stamp (after the next one's stamp), one of them stamped 0: its knot is at its tick's
        // time, which the next command's stamp is before. That command starts the path again at
        // its own time; the path goes on from there.
        let mut p = path();
        let mut restarts = Vec::new();
        for k in 1..=200u64 {
            let stamp = if k == 100 { 0 } else { k * MS };
            if p.push(stamp, at(k as f64), Q, k * MS + 1_030_000) != CommandPlacement::Knot {
                restarts.push(k);
            }
        }
        assert_eq!(restarts, [100]);
        assert_eq!(p.newest_time(), Some(200 * MS));
        assert!((x(&p.sample(150 * MS + MS / 2).unwrap().0) - 150.5).abs() < 1e-9);
        // Stamps going backwards stay unplaceable: after the last stamp placed by its own time.
        assert_eq!(p.push(0, at(201.0), Q, 201 * MS), CommandPlacement::UnalignedStamp);
        assert_eq!(p.push(199 * MS, at(201.0), Q, 202 * MS), CommandPlacement::UnalignedStamp);
        assert_eq!(p.push(201 * MS, at(201.0), Q, 202 * MS), CommandPlacement::Knot);
    }

    #[test]
    fn orientation_blends_on_the_near_hemisphere() {
        let mut p = path();
        // 10 mrad in a ms (10 rad/s: a path, not a jump).
        let (s, c) = 0.005f64.sin_cos();
        p.push(MS, [0.0; 3], Q, MS);
        // -q of that turn: the same rotation, joined on q's hemisphere.
        p.push(2 * MS, [0.0; 3], [0.0, 0.0, -s, -c], 2 * MS);
        let mid = p._sample(MS + MS / 2 + 2 * MS).unwrap();
        let angle = mid.rotation[(1, 0)].atan2(mid.rotation[(0, 0)]);
        assert!((angle - 0.005).abs() < 1e-9, "{angle}");
    }

    #[test]
    fn without_delay_the_newest_command_is_the_path() {
        let mut p = CommandPath::new(0, 2 * MS, MS, 100 * MS, 70 * MS);
        p.push(MS, at(1.0), Q, MS);
        p.push(2 * MS, at(2.0), Q, 2 * MS);
        assert!((x(&p._sample(2 * MS).unwrap()) - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_controller_far_faster_than_the_loop_keeps_twice_the_reach_in_time() {
        // 32 commands a ms along x = t (mm, ms) for 300 ms: 9600 commands, 1024 knots.
        let mut p = path();
        let step = MS / 32;
        let newest = 300 * 32 * step;
        for k in 1..=300 * 32 {
            let t = k * step;
            assert_eq!(p.push(t, at(t as f64 * 1e-6), Q, t), CommandPlacement::Knot, "{t}");
        }
        // Twice the reach (70 ms) back from the newest command, not 32 ms.
        assert!(!p.dropped_before(newest - 139 * MS));
        assert!(p.knot(0).t_ns < newest - 139 * MS);
        let spacing = p.min_spacing_ns();
        assert_eq!(spacing, 2 * 70 * MS / KNOTS as u64);
        for i in 1..p.len - 1 {
            assert!(p.knot(i).t_ns - p.knot(i - 1).t_ns >= spacing, "knot {i}");
        }
        // The newest command is the newest knot; the path between is the commands' line.
        assert_eq!(p.newest_time(), Some(newest));
        for t in [newest - 139 * MS, newest - 70 * MS + 12_345, newest - 1, newest] {
            let pose = p.sample(t).unwrap().0;
            assert!((x(&pose) - t as f64 * 1e-6).abs() < 1e-9, "{t}: {}", x(&pose));
        }
    }

    #[test]
    fn keeps_the_newest_knots_when_full() {
        let mut p = CommandPath::new(5 * MS, 2 * MS, MS, 100 * MS, 70 * MS);
        for k in 1..=(KNOTS as u64 + 20) {
            p.push(k * MS, at(k as f64), Q, k * MS);
        }
        let newest = KNOTS as f64 + 20.0;
        assert!((x(&p._sample((newest as u64) * MS + 5 * MS).unwrap()) - newest).abs() < 1e-9);
        // Older than the knots kept: the oldest kept one.
        assert!((x(&p._sample(MS + 5 * MS).unwrap()) - (newest - KNOTS as f64 + 1.0)).abs() < 1e-9);
    }
}
