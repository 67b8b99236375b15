//! Velocity commands placed on the stream by their stamps, the way pose commands are
//! ([`crate::path`]): each tick follows the commands at the stream time `now − delay`
//! (`loop.command-delay-ms`), not the newest one to arrive.
//!
//! A twist's `stamp_ns` is the time it is for: it holds from its stamp until the next one's.
//! Taking the newest twist to arrive instead makes each one last from its arrival to the next
//! one's, so the distance a side of a square covers depends on when the controller's sends and
//! the daemon's ticks happened to fall (a twist that arrives a tick late lasts a tick longer).
//! Placed by stamps, the tick at `T` integrates the piecewise-constant command over its own
//! period of stream time, `[T − delay − period, T − delay]` (a command covering part of it
//! counts for that part): the motion is the integral of the commands over their stamps,
//! whatever the arrival jitter, as long as each command arrives within the delay.
//!
//! A command is placed at its stamp, or later: never before the one before it (a stamp out of
//! order takes over from the previous one's time) nor inside stream time already integrated
//! (a command later than the delay takes over from the tick it arrives at: nothing is
//! integrated twice or taken back). The newest command holds past its stamp until the next one
//! or until the follower drops it (stale, rejected). With `delay = 0` a command placed at the
//! tick's own time covers none of its period: the delay must be at least a period for stamps
//! on the tick grid to be followed a tick late, and a command-delay of 0 is read as one period.
//!
//! Fixed size ([`PLACED`]), no allocation.

/// Commands kept: the delay's worth at controller rates up to 10 kHz (a 2 ms delay holds 20),
/// with margin. When full the oldest is dropped (a controller far faster than the delay).
pub const PLACED: usize = 64;

/// Commands on the stream's time, oldest first (module docs).
#[derive(Debug, Clone)]
pub struct Placed<T> {
    delay_ns: u64,
    period_ns: u64,
    times: [u64; PLACED],
    values: [T; PLACED],
    len: usize,
    /// The stream time integrated up to, ns (0: nothing yet).
    integrated_ns: u64,
}

impl<T: Copy + Default> Placed<T> {
    /// Empty, followed `delay_ns` behind the tick (at least a period).
    pub fn new(delay_ns: u64, period_ns: u64) -> Self {
        Self {
            delay_ns: delay_ns.max(period_ns),
            period_ns,
            times: [0; PLACED],
            values: [T::default(); PLACED],
            len: 0,
            integrated_ns: 0,
        }
    }

    /// Forgets every command (the follower stopped following: stale, rejected, taken over).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Places a command at its stamp (module docs).
    pub fn place(&mut self, stamp_ns: u64, value: T) {
        let newest = if self.len > 0 { self.times[self.len - 1] } else { 0 };
        let at = stamp_ns.max(newest).max(self.integrated_ns);
        if self.len == PLACED {
            self.times.copy_within(1.., 0);
            self.values.copy_within(1.., 0);
            self.len -= 1;
        }
        self.times[self.len] = at;
        self.values[self.len] = value;
        self.len += 1;
    }

    /// The commands in force over this tick's period of stream time, ending at `now − delay`:
    /// `f(value, share)` for each, `share` the part of the period it covers (the shares sum to
    /// 1 less the part before the first command). Commands wholly in the past are dropped, the
    /// one in force kept.
    pub fn window(&mut self, now_ns: u64, mut f: impl FnMut(&T, f64)) {
        let end = now_ns.saturating_sub(self.delay_ns);
        let start = end.saturating_sub(self.period_ns).max(self.integrated_ns.min(end));
        let span = end.saturating_sub(start);
        if span > 0 {
            for i in 0..self.len {
                let from = self.times[i].max(start);
                let to = if i + 1 < self.len { self.times[i + 1].min(end) } else { end };
                if to > from {
                    f(&self.values[i], (to - from) as f64 / span as f64);
                }
            }
        }
        // Keep the command in force at `end` and the ones after it.
        let in_force = (0..self.len).rev().find(|&i| self.times[i] <= end).unwrap_or(0);
        if in_force > 0 {
            self.times.copy_within(in_force..self.len, 0);
            self.values.copy_within(in_force..self.len, 0);
            self.len -= in_force;
        }
        self.integrated_ns = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn window(p: &mut Placed<f64>, now: u64) -> (f64, f64) {
        let (mut sum, mut covered) = (0.0, 0.0);
        p.window(now, |v, share| {
            sum += v * share;
            covered += share;
        });
        (sum, covered)
    }

    #[test]
    fn a_command_counts_from_its_stamp_for_the_part_of_a_period_it_covers() {
        let mut p = Placed::new(2 * MS, MS);
        // Stamped 0.25 ms into the period [10, 11] ms of stream time, followed at 13 ms.
        p.place(10 * MS + MS / 4, 4.0);
        p.place(11 * MS + MS / 2, 2.0);
        assert_eq!(window(&mut p, 13 * MS), (3.0, 0.75));
        assert_eq!(window(&mut p, 14 * MS), (3.0, 1.0));
        assert_eq!(window(&mut p, 15 * MS), (2.0, 1.0));
        assert_eq!(window(&mut p, 16 * MS), (2.0, 1.0), "it holds until the next");
    }

    #[test]
    fn arrival_order_and_lateness_within_the_delay_change_nothing_and_later_ones_start_on_arrival() {
        let mut p = Placed::new(2 * MS, MS);
        // Two commands arriving in one tick, stamped a period apart.
        p.place(10 * MS, 1.0);
        p.place(11 * MS, 2.0);
        assert_eq!(window(&mut p, 13 * MS), (1.0, 1.0));
        assert_eq!(window(&mut p, 14 * MS), (2.0, 1.0));
        // Stamped in the past of what was integrated: from there on, nothing taken back.
        p.place(5 * MS, 3.0);
        assert_eq!(window(&mut p, 15 * MS), (3.0, 1.0));
        // Out of order: it takes over from the previous one's time.
        p.place(14 * MS, 7.0);
        p.place(13 * MS + MS / 2, 5.0);
        assert_eq!(window(&mut p, 16 * MS), (3.0, 1.0));
        assert_eq!(window(&mut p, 17 * MS), (5.0, 1.0));
    }
}
