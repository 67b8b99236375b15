//! Velocity commands placed on the stream by their stamps, the way pose commands are
//! ([`crate::path`]): each tick follows the commands at the stream's path time
//! ([`crate::stream::StreamClock::path_time`]: the tick's nominal time less the adaptive delay
//! of [`crate::stream::DelayEstimate`], the one the pose path follows), not the newest one to
//! arrive. One rule for twists ([`crate::twist`]) and joint jogs ([`crate::jog`]).
//!
//! A command's `stamp_ns` is the time it is for: it holds from its stamp until the next one's.
//! Taking the newest command to arrive instead makes each one last from its arrival to the next
//! one's, so the distance a side of a square covers (or a jogged joint turns) depends on when
//! the controller's sends and the daemon's ticks happened to fall (a command that arrives a
//! tick late lasts a tick longer). Placed by stamps, each tick integrates the piecewise-constant
//! command over the stream time from where the last tick ended to its own path time (a command
//! covering part of it counts for that part): the motion is the integral of the commands over
//! their stamps, whatever the arrival jitter, as long as each command arrives within the delay.
//!
//! The stream time advances one period per tick, or `(1 + ε)` periods while the path time moves
//! to a new delay or takes back a stall (`|ε| ≤` [`crate::stream::CATCH_UP_MAX`], changing
//! smoothly): [`Placed::window`]'s shares are of a period, so a window longer than a period
//! asks for proportionally more motion this tick, a shorter one for less. The windows join end
//! to start, so when the delay changes nothing is integrated twice and nothing is skipped: the
//! motion is moved in time, not changed.
//!
//! A command is placed at its stamp, or later: never before the one before it (a stamp out of
//! order takes over from the previous one's time) nor inside stream time already integrated
//! (a command later than the delay takes over from the tick it arrives at: nothing is
//! integrated twice or taken back). The newest command holds past its stamp until the next one
//! or until the follower drops it (stale, rejected: [`Placed::clear`]). A tick that follows no
//! command (a stop, stale, rejected) releases the path time; the first window after that is
//! the period ending at the new path time (what the stop left out is not made up: the follower
//! starts again from the arm). A path time at a period or less behind the tick covers none of
//! the commands stamped at the tick's own time: the follower is given at least a period of
//! delay.
//!
//! Fixed size ([`PLACED`]), a ring, no allocation; a tick touches only the commands its window
//! covers.

/// Commands kept, as many as the pose path's knots ([`crate::path::KNOTS`]): the longest delay
/// plus a stall's lag at controller rates up to 10 kHz. When full the oldest is dropped;
/// [`Placed::dropped_before`] tells the controller a lag went beyond them (a `stalled` fault,
/// as for poses).
pub const PLACED: usize = crate::path::KNOTS;

/// Commands on the stream's time, oldest first (module docs).
#[derive(Debug, Clone)]
pub struct Placed<T> {
    period_ns: u64,
    times: [u64; PLACED],
    values: [T; PLACED],
    /// The oldest command is at `head`; `len` are in use.
    head: usize,
    len: usize,
    /// The stream time integrated up to, ns.
    integrated_ns: u64,
}

impl<T: Copy + Default> Placed<T> {
    /// Empty, for a loop of `period_ns` (what a share is of).
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns,
            times: [0; PLACED],
            values: [T::default(); PLACED],
            head: 0,
            len: 0,
            integrated_ns: 0,
        }
    }

    fn at(&self, i: usize) -> usize {
        (self.head + i) % PLACED
    }

    /// Forgets every command (the follower stopped following: stale, rejected, taken over).
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// The newest command's place on the stream, ns (`None`: none).
    pub fn newest_time(&self) -> Option<u64> {
        (self.len > 0).then(|| self.times[self.at(self.len - 1)])
    }

    /// Whether the stream time `s` lies before the oldest command kept, which is full: a lag
    /// longer than [`PLACED`] commands (their motion would be lost).
    pub fn dropped_before(&self, s: u64) -> bool {
        self.len == PLACED && s < self.times[self.head]
    }

    /// Places a command at its stamp (module docs).
    pub fn place(&mut self, stamp_ns: u64, value: T) {
        let at = stamp_ns.max(self.newest_time().unwrap_or(0)).max(self.integrated_ns);
        if self.len == PLACED {
            self.head = (self.head + 1) % PLACED;
            self.len -= 1;
        }
        let i = self.at(self.len);
        self.times[i] = at;
        self.values[i] = value;
        self.len += 1;
    }

    /// The commands in force over this tick's window of stream time `[from_ns, to_ns]` (the
    /// last tick's path time to this one's; a period before it after the path was released),
    /// less what was integrated already: `f(value, share)` for each, `share` the part of a
    /// period it covers (they sum to the window's length in periods less the part before the
    /// first command). Commands wholly in the past are dropped, the one in force kept.
    pub fn window(&mut self, from_ns: u64, to_ns: u64, mut f: impl FnMut(&T, f64)) {
        let (start, end_ns) = (from_ns.max(self.integrated_ns), to_ns);
        if end_ns <= start {
            return;
        }
        let period = self.period_ns as f64;
        // From the oldest kept (the one in force at `start`) to the one in force at `end_ns`.
        let mut in_force = 0;
        for i in 0..self.len {
            let t = self.times[self.at(i)];
            if t > end_ns {
                break;
            }
            let next = if i + 1 < self.len { self.times[self.at(i + 1)] } else { u64::MAX };
            let (from, to) = (t.max(start), next.min(end_ns));
            if to > from {
                f(&self.values[self.at(i)], (to - from) as f64 / period);
            }
            in_force = i;
        }
        // Keep the command in force at `end_ns` and the ones after it.
        self.head = self.at(in_force);
        self.len -= in_force;
        self.integrated_ns = end_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// The window `[from, to]`: the commands' sum weighted by their shares, and the shares'.
    fn window(p: &mut Placed<f64>, from: u64, to: u64) -> (f64, f64) {
        let (mut sum, mut covered) = (0.0, 0.0);
        p.window(from, to, |v, share| {
            sum += v * share;
            covered += share;
        });
        (sum, covered)
    }

    #[test]
    fn a_command_counts_from_its_stamp_for_the_part_of_a_period_it_covers() {
        let mut p = Placed::new(MS);
        // Stamped 0.25 ms into the period [10, 11] ms of stream time.
        p.place(10 * MS + MS / 4, 4.0);
        p.place(11 * MS + MS / 2, 2.0);
        assert_eq!(window(&mut p, 10 * MS, 11 * MS), (3.0, 0.75));
        assert_eq!(window(&mut p, 11 * MS, 12 * MS), (3.0, 1.0));
        assert_eq!(window(&mut p, 12 * MS, 13 * MS), (2.0, 1.0));
        assert_eq!(window(&mut p, 13 * MS, 14 * MS), (2.0, 1.0), "it holds until the next");
    }

    #[test]
    fn arrival_order_and_lateness_within_the_delay_change_nothing_and_later_ones_start_on_arrival() {
        let mut p = Placed::new(MS);
        // Two commands arriving in one tick, stamped a period apart.
        p.place(10 * MS, 1.0);
        p.place(11 * MS, 2.0);
        assert_eq!(window(&mut p, 10 * MS, 11 * MS), (1.0, 1.0));
        assert_eq!(window(&mut p, 11 * MS, 12 * MS), (2.0, 1.0));
        // Stamped in the past of what was integrated: from there on, nothing taken back.
        p.place(5 * MS, 3.0);
        assert_eq!(window(&mut p, 12 * MS, 13 * MS), (3.0, 1.0));
        // Out of order: it takes over from the previous one's time.
        p.place(14 * MS, 7.0);
        p.place(13 * MS + MS / 2, 5.0);
        assert_eq!(window(&mut p, 13 * MS, 14 * MS), (3.0, 1.0));
        assert_eq!(window(&mut p, 14 * MS, 15 * MS), (5.0, 1.0));
        // A window reaching back into what was integrated (a path restarted at a longer
        // delay) counts only what is new.
        assert_eq!(window(&mut p, 13 * MS, 15 * MS), (0.0, 0.0));
        assert_eq!(window(&mut p, 14 * MS, 16 * MS), (5.0, 1.0));
    }

    #[test]
    fn windows_of_any_length_join_so_the_integral_is_the_commands_whatever_the_delay_does() {
        // Commands every 0.7 ms, values 1, 2, 3, …: their integral up to `t` in closed form.
        let mut p = Placed::new(MS);
        let stamp = |k: u64| 100 * MS + k * 700_000;
        let exact = |t: u64| -> f64 {
            (0..)
                .take_while(|&k| stamp(k) < t)
                .map(|k| (k + 1) as f64 * (stamp(k + 1).min(t) - stamp(k)) as f64 / MS as f64)
                .sum()
        };
        for k in 0..400 {
            p.place(stamp(k), (k + 1) as f64);
        }
        // The path time moves a period a tick, 10 % slower, faster, and stands for a tick.
        let mut end = stamp(0);
        let mut integral = 0.0;
        for step in [MS, 900_000, 1_100_000, 0, MS, 1_050_000].iter().cycle().take(200) {
            integral += window(&mut p, end, end + step).0;
            end += step;
        }
        let want = exact(end);
        assert!(end > stamp(150) && (integral - want).abs() < 1e-12 * want, "{integral} against {want}");
    }

    #[test]
    fn a_full_ring_drops_the_oldest_and_says_a_lag_went_beyond_it() {
        let mut p = Placed::new(MS);
        for k in 0..PLACED as u64 + 3 {
            p.place(10 * MS + k * MS, k as f64);
        }
        assert!(p.dropped_before(12 * MS) && !p.dropped_before(13 * MS));
        assert_eq!(p.newest_time(), Some(10 * MS + (PLACED as u64 + 2) * MS));
        assert_eq!(window(&mut p, 13 * MS, 14 * MS), (3.0, 1.0));
        assert!(!p.dropped_before(12 * MS), "no longer full");
    }
}
