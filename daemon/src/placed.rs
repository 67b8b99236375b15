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
//! tick late lasts a tick longer). Placed by stamps, each tick follows the mean of the
//! piecewise-constant command over its window of stream time, from where the last tick ended to
//! its own path time (a command covering part of it counts for that part), for one period: the
//! motion is the integral of the commands over their stamps, whatever the arrival jitter, as
//! long as each command arrives within the delay and the delay stays.
//!
//! The window is one period while the delay stays, and `(1 + ε)` periods while the path time
//! moves to a new delay or takes back a stall (`|ε| ≤` [`crate::stream::CATCH_UP_MAX`]). Its
//! shares are of the window ([`Placed::window`]), so the command a tick follows is the
//! controller's own velocity, never `(1 + ε)` times it: the stamps say when each command holds
//! and its value how fast, and a catch-up brings the latency back without speeding the motion
//! up. (Shares of a period would make the command change with every window's length, by a
//! nanosecond's rounding each tick and by up to 10 % through a catch-up; the followers' filters
//! then chase a command that never stays, and at a twist's steady speed that showed as jerk at
//! the drive's limit and the tool point of a pure rotation moving by a millimetre.) The motion
//! while the delay changes therefore differs from the integral of the commands over their
//! stamps by the speed times the change: a 3 ms stall at 0.1 m/s is 0.3 mm not made up. The
//! windows join end to start, so nothing is followed twice and nothing is skipped.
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
//! The commands must reach back as far as a path time can lag the newest one, the path's
//! *reach* (`loop.command-delay-max-ms + loop.stall-timeout-ms`), as the pose path's knots do
//! ([`crate::path`]), and at any command rate. So the commands kept, but the newest, lie at
//! least [`crate::path::min_spacing_ns`] apart (0.14 ms with the defaults): a command closer than
//! that to the one before the newest merges those two into one, held from the earlier one's
//! time at their mean over the times each held ([`Merge`]). The integral of the commands over
//! their stamps, which is the motion, is unchanged by a merge; only how it is spread within
//! those 0.14 ms is. (A controller at 32 commands a tick otherwise filled the ring within 32 ms,
//! and a 40 ms stall became a `stalled` fault.) Only commands wholly in stream time still to
//! come merge; two twists in different frames do not.
//!
//! Fixed size ([`PLACED`]), a ring, no allocation; a tick touches only the commands its window
//! covers.

/// Commands kept, as many as the pose path's knots ([`crate::path::KNOTS`]), at least
/// [`crate::path::min_spacing_ns`] apart but the newest: twice the path's reach at any command
/// rate. When full the oldest is dropped; [`Placed::dropped_before`] tells the controller a lag
/// went beyond them (a `stalled` fault, as for poses).
pub const PLACED: usize = crate::path::KNOTS;

/// A command value that two commands in a row can be merged into ([`Placed`]'s spacing).
pub trait Merge: Copy + Default {
    /// One value for `self` held `own_ns` followed by `next` held `next_ns`: their mean weighted
    /// by those times, whose integral over the two is theirs (`None`: the two cannot be one).
    fn merged(&self, own_ns: u64, next: &Self, next_ns: u64) -> Option<Self>;
}

impl Merge for [f64; 6] {
    fn merged(&self, own_ns: u64, next: &Self, next_ns: u64) -> Option<Self> {
        Some(weighted_mean(self, own_ns, next, next_ns))
    }
}

/// `a` held `a_ns` and `b` held `b_ns`, as their mean over the two (`b` when both held no time).
/// A convex combination, so it cannot overflow where `a` and `b` are finite.
pub fn weighted_mean(a: &[f64; 6], a_ns: u64, b: &[f64; 6], b_ns: u64) -> [f64; 6] {
    let total = a_ns as f64 + b_ns as f64;
    if total == 0.0 {
        return *b;
    }
    let (wa, wb) = (a_ns as f64 / total, b_ns as f64 / total);
    std::array::from_fn(|i| a[i] * wa + b[i] * wb)
}

/// Commands on the stream's time, oldest first (module docs).
#[derive(Debug, Clone)]
pub struct Placed<T> {
    times: [u64; PLACED],
    values: [T; PLACED],
    /// The oldest command is at `head`; `len` are in use.
    head: usize,
    len: usize,
    /// The stream time integrated up to, ns.
    integrated_ns: u64,
    /// The least time between two commands kept, but the newest and the one before it, ns.
    min_spacing_ns: u64,
}

impl<T: Merge> Placed<T> {
    /// Empty; the commands kept, but the newest, lie at least `min_spacing_ns` apart
    /// ([`crate::path::min_spacing_ns`]; module docs).
    pub fn new(min_spacing_ns: u64) -> Self {
        Self {
            times: [0; PLACED],
            values: [T::default(); PLACED],
            head: 0,
            len: 0,
            integrated_ns: 0,
            min_spacing_ns,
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

    /// Places a command at its stamp, merging the newest command into the one before it when
    /// the two lie closer than the minimum spacing (module docs).
    pub fn place(&mut self, stamp_ns: u64, value: T) {
        let at = stamp_ns.max(self.newest_time().unwrap_or(0)).max(self.integrated_ns);
        if self.len >= 2 {
            let (before, newest) = (self.at(self.len - 2), self.at(self.len - 1));
            let (t_before, t_newest) = (self.times[before], self.times[newest]);
            let to_come = t_before >= self.integrated_ns;
            if to_come && t_newest - t_before < self.min_spacing_ns {
                let merged =
                    self.values[before].merged(t_newest - t_before, &self.values[newest], at - t_newest);
                if let Some(m) = merged {
                    self.values[before] = m;
                    self.len -= 1;
                }
            }
        }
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
    /// less what was followed already: `f(value, share)` for each, `share` the part of the
    /// window it covers (they sum to 1 less the part before the first command: `f`'s values
    /// weighted by their shares are the window's mean command). A window with nothing new in
    /// it (the path time did not pass what was followed) gives the command in force where the
    /// last one ended, whole. Commands wholly in the past are dropped, the one in force kept.
    pub fn window(&mut self, from_ns: u64, to_ns: u64, mut f: impl FnMut(&T, f64)) {
        let (start, end_ns) = (from_ns.max(self.integrated_ns), to_ns);
        if end_ns <= start {
            if self.len > 0 && self.times[self.head] <= self.integrated_ns {
                f(&self.values[self.head], 1.0);
            }
            return;
        }
        let span = (end_ns - start) as f64;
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
                f(&self.values[self.at(i)], (to - from) as f64 / span);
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

    impl Merge for f64 {
        fn merged(&self, own_ns: u64, next: &Self, next_ns: u64) -> Option<Self> {
            Some(weighted_mean(&[*self; 6], own_ns, &[*next; 6], next_ns)[0])
        }
    }

    /// The window `[from, to]`: the commands' sum weighted by their shares (the window's mean
    /// command), and the shares'.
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
        let mut p = Placed::new(0);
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
        let mut p = Placed::new(0);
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
        // A window reaching back into what was followed (a path restarted at a longer delay)
        // counts only what is new; with nothing new, the command in force holds.
        assert_eq!(window(&mut p, 13 * MS, 15 * MS), (5.0, 1.0));
        assert_eq!(window(&mut p, 14 * MS + MS / 2, 15 * MS + MS / 2), (5.0, 1.0));
    }

    #[test]
    fn windows_of_any_length_join_so_the_integral_is_the_commands_whatever_the_delay_does() {
        // Commands every 0.7 ms, values 1, 2, 3, …: their integral up to `t` in closed form.
        let mut p = Placed::new(0);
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
        // The path time moves a period a tick, 10 % slower, faster, and stands for a tick:
        // each window's mean over its length.
        let mut end = stamp(0);
        let mut integral = 0.0;
        for step in [MS, 900_000, 1_100_000, 0, MS, 1_050_000].iter().cycle().take(200) {
            integral += window(&mut p, end, end + step).0 * *step as f64 / MS as f64;
            end += step;
        }
        let want = exact(end);
        assert!(end > stamp(150) && (integral - want).abs() < 1e-12 * want, "{integral} against {want}");
    }

    #[test]
    fn a_steady_command_is_followed_at_its_own_value_whatever_the_windows_length() {
        // The path time catching up (10 % longer windows), slowing down, rounded to a ns, and
        // standing: the mean is the command, never (1 + ε) times it.
        let mut p = Placed::new(0);
        p.place(10 * MS, 0.3);
        let mut end = 10 * MS;
        for step in [MS, 1_100_000, 900_000, MS + 1, MS - 1, 0, 1_000_173] {
            let (mean, covered) = window(&mut p, end, end + step);
            assert!((mean - 0.3).abs() < 1e-15 && (covered - 1.0).abs() < 1e-15, "{step}: {mean} {covered}");
            end += step;
        }
    }

    #[test]
    fn a_full_ring_drops_the_oldest_and_says_a_lag_went_beyond_it() {
        let mut p = Placed::new(0);
        for k in 0..PLACED as u64 + 3 {
            p.place(10 * MS + k * MS, k as f64);
        }
        assert!(p.dropped_before(12 * MS) && !p.dropped_before(13 * MS));
        assert_eq!(p.newest_time(), Some(10 * MS + (PLACED as u64 + 2) * MS));
        assert_eq!(window(&mut p, 13 * MS, 14 * MS), (3.0, 1.0));
        assert!(!p.dropped_before(12 * MS), "no longer full");
    }

    #[test]
    fn a_controller_far_faster_than_the_loop_keeps_twice_the_reach_and_the_integral_of_its_commands() {
        // The defaults' reach (20 ms delay at most, 50 ms stall): commands 0.137 ms apart at least.
        let spacing = crate::path::min_spacing_ns(70 * MS);
        let (mut p, mut unspaced) = (Placed::new(spacing), Placed::new(0));
        // 32 commands a ms, values 1, 2, 3, … for 139 ms, none integrated meanwhile (a stall):
        // 4448 commands, four times what the ring holds.
        let stamp = |k: u64| 10 * MS + k * MS / 32;
        let n = 32 * 139;
        for k in 0..n {
            p.place(stamp(k), (k + 1) as f64);
            unspaced.place(stamp(k), (k + 1) as f64);
        }
        let newest = stamp(n - 1);
        assert_eq!(p.newest_time(), Some(newest));
        assert!(!p.dropped_before(stamp(0)), "a lag of 139 ms is within twice the reach");
        assert!(unspaced.dropped_before(stamp(0)) && !unspaced.dropped_before(newest - 31 * MS));
        // Integrated from the first stamp (a path time that lagged 139 ms), window by window, the
        // motion is the integral of every command over its stamp.
        let exact: f64 = (1..n).map(|k| k as f64 / 32.0).sum();
        let (mut integral, mut end) = (0.0, stamp(0));
        while end < newest {
            integral += window(&mut p, end, end + MS).0;
            end += MS;
        }
        // The last window reaches past the newest stamp, where the newest command holds.
        let past = (end - newest) as f64 / MS as f64 * n as f64;
        assert!((integral - past - exact).abs() < 1e-9 * exact, "{} against {exact}", integral - past);
    }

    #[test]
    fn commands_already_followed_are_never_merged_and_two_that_cannot_be_one_stay_two() {
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        struct Framed(f64, u32);
        impl Merge for Framed {
            fn merged(&self, own_ns: u64, next: &Self, next_ns: u64) -> Option<Self> {
                (self.1 == next.1).then(|| Framed(self.0.merged(own_ns, &next.0, next_ns).unwrap(), self.1))
            }
        }
        let mut p = Placed::new(MS);
        p.place(10 * MS, Framed(1.0, 0));
        p.place(10 * MS + MS / 4, Framed(2.0, 1));
        p.place(10 * MS + MS / 2, Framed(3.0, 1));
        p.place(10 * MS + 3 * MS / 4, Framed(4.0, 1));
        let mut seen = Vec::new();
        p.window(10 * MS, 11 * MS, |v, share| seen.push((*v, share)));
        // The first two are in different frames; the next two merged into their mean.
        assert_eq!(seen, [(Framed(1.0, 0), 0.25), (Framed(2.5, 1), 0.5), (Framed(4.0, 1), 0.25)]);
        // The command in force where the window ended was followed in part: it does not merge
        // with the next, which is placed after it.
        p.place(11 * MS + MS / 4, Framed(8.0, 1));
        p.place(11 * MS + MS / 2, Framed(9.0, 1));
        let mut seen = Vec::new();
        p.window(11 * MS, 12 * MS, |v, share| seen.push((*v, share)));
        assert_eq!(seen, [(Framed(4.0, 1), 0.25), (Framed(8.0, 1), 0.25), (Framed(9.0, 1), 0.5)]);
    }
}
