//! The controllers' clocks, estimated: at which time of the commanded path a command belongs.
//!
//! A command's `stamp_ns` is the time its pose is for, and [`crate::path`] places the command
//! there. Two kinds of controllers give stamps that are not that time:
//!
//! - **A fixed-rate loop that stamps its send time.** It computes the pose for its tick, then
//!   stamps it when it sends it: the stamps jitter by the loop's wake-up and work (a Python loop:
//!   up to milliseconds) while the poses lie on an exact grid. Placed at their stamps, the
//!   commands make a path whose velocity jumps from segment to segment (a pose 1 ms late on a
//!   1 ms grid doubles one segment's duration and halves its speed): accelerations no
//!   jerk-limited generator follows, so most setpoints lag, motion-limited.
//! - **A controller on another host** (the remote copy): its `CLOCK_MONOTONIC` is not this
//!   host's, so its stamps are off by an unknown offset.
//!
//! So every command source has a [`CommandClock`]:
//!
//! 1. **Offset** (remote commands only): the offset that maps the controller's clock onto this
//!    host's is the lower envelope of `arrival − stamp` over the last [`WINDOW`] commands (the
//!    fastest transit seen: the clocks' offset plus the link's smallest latency; the minimum
//!    filter NTP uses). It drops at once and rises by at most [`MAX_CORRECTION_NS`] per command.
//!    The command is then taken as stamped `stamp + offset`: at the earliest it could have been
//!    sent, never after it arrived. Steps are not drift: once the offset has settled
//!    ([`OFFSET_SETTLED`] commands), a transit more than [`OFFSET_STEP_NS`] below it (a stamp
//!    ahead of the controller's own clock, or that clock stepped) is kept out of the estimate
//!    and placed by the offset as it is, after its arrival (the path takes it as an unplaceable
//!    stamp), until such transits have come in a row, agreeing with each other, for
//!    [`OFFSET_STEP_CONFIRM_NS`]: then the clock did step, and the offset starts again from
//!    them. An envelope more than [`OFFSET_STEP_NS`] above the offset (the low transits have
//!    left the window) is taken at once. A new sequence (a restarted controller, or another
//!    one, perhaps on another host) starts the offset again. (Five commands stamped 10 s ahead
//!    set the offset 10 s low for good: it rose by 50 ns a command, and every later command
//!    was unplaceable; so did a controller taking over from one whose clock was 5 s ahead.)
//! 2. **Grid**: the period `T` is the slope of a least-squares line of the stamps in `seq`
//!    (exponentially forgotten over about [`FIT_COMMANDS`] commands; a controller with one `seq`
//!    per period: skipped periods skip `seq` numbers), and the grid `seq·T + φ` lies on the
//!    stamps' lower envelope, the lowest `stamp − seq·T` of the last [`WINDOW`] commands (a loop
//!    sends at or after the time its pose is for, never before). The time a command is placed at
//!    follows that grid through a rate-limited filter: from one command to the next its spacing
//!    changes by at most [`MAX_CORRECTION_NS`] (the path's speed by a few parts in 10⁵), smooth
//!    enough for the generator to follow the path's own jerk. The grid is used once it has
//!    [`MATURE`] commands, for a period of [`GRID_PERIOD_LEAST_NS`] or more (a faster controller
//!    keeps its stamps). A stamp more than [`MAX_EARLY_NS`] before the grid (a grid laid too
//!    late, a new timing) drops the grid, and so do late stamps (more than [`MAX_LATE_NS`] after
//!    it) that the loop does not catch up on for [`NOT_CAUGHT_UP_NS`], at least [`LATE_IN_A_ROW`]
//!    of them (a pause that did not skip `seq` numbers, a slower rate); it is fitted again. A
//!    loop held up between computing a pose and sending it (a loaded host: a Python loop
//!    descheduled for 12 ms, or slower than its period for a while) catches up sooner: its late
//!    stamps are placed on the grid and not fitted. A late stamp less late than the latest of them
//!    to be the latest yet, by [`BACKLOG_FALL`] of the periods since or more, is caught up on: a
//!    backlog of any length, however unevenly sent (a loop held up for 20 ms that then sends the
//!    20 poses due meanwhile as fast as it can). (Dropping the grid for a hold-up put the
//!    commands back on their jittered stamps for the next few hundred, and the generator lagged
//!    the path by millimetres: 56 % of the setpoints motion-limited, 6.8 mm off the path, with a
//!    hold-up of 10–30 ms every 500 periods. Three late stamps not caught up on still dropped the
//!    grid of a 200 Hz Python loop on a loaded host that fell 2–3 ms further behind a command,
//!    for up to 86 ms, before it caught up: it was followed on its stamps, millimetres off, for
//!    the 1.6 s its grid took to come back.) Late
//!    stamps are kept out of the fit from its [`LATE_CHECKED_FROM`]th command on, before the
//!    grid is used: a backlog fitted early tilts the period (checked only from the 256th, a
//!    26 ms backlog at the 11th command left the placed times 5 ms off the grid at the 1500th).
//! 3. **Which of the two** (the stamps, or the grid): the one under which the poses move more
//!    smoothly. For each command the third divided difference of the pose over the last four
//!    commands (a sixth of its jerk: what a jerk-limited generator cannot follow) is taken under
//!    both time bases; the means of their squares' logarithms (geometric means, over about
//!    [`EVIDENCE_COMMANDS`] commands: two stamps 20 µs apart weigh as a few commands, not as
//!    thousands) decide, with hysteresis: the grid is used when it is four times smoother,
//!    dropped when no longer twice. (Second differences, accelerations, were swamped by the
//!    path's own: a 200 Hz Python loop sending 0.1 ms late, give or take tens of µs, looked only
//!    2-6 times rougher on its stamps than on its grid while its circle was being drawn, fell
//!    back to its stamps now and then, and was followed for seconds at a time with every
//!    setpoint motion-limited, millimetres off.) A loop that stamps exactly when it computes, at
//!    irregular times (Python's `track_circle.py`), keeps its stamps: the grid would misplace its
//!    poses; one that turns into such a loop gets its stamps back within a few hundred commands.
//!    A controller at rest gives no evidence either way and keeps its choice, and so does one
//!    whose poses are smooth under both: a third difference below
//!    [`THIRD_DIFFERENCE_FLOOR_M_S3`] counts as that floor. (A path's own third difference of
//!    0.002 m/s³, the Eq. 17 replay's, came out smaller on a grid whose spacing drifted by 8 ns a
//!    command, the drift cancelling part of the path's own jerk; the grid, fitted to a
//!    controller that skipped periods without skipping `seq`, was taken twice (34 and 60
//!    commands) and placed exact stamps up to 0.7 ms off, 0.1 mm along the path. Below the
//!    floor, no placement can be worth more than the floor times a period cubed: 0.1 nm at
//!    1 kHz, 0.1 µm at 100 Hz.)
//! 4. **The grid takes over** only where that moves the path's time base little: at a command
//!    whose grid time lies at least [`SWITCH_SEGMENT_LEAST`] of a period after the last
//!    command's stamp; from there the commands are on the grid. Elsewhere the evidence stays and
//!    a later command switches. (The grid used to take over from the current stamp, at any
//!    command up to a period after the grid: in a backlog's tail, sent 1 ms apart by a 200 Hz
//!    loop, that put the placed times up to 4 ms ahead of the clock, and the path took none of
//!    the next second's commands.) A placed time is never after the command arrived.
//!
//! The state (which base, the period, the jitter, the remote offset) is in `LoopStatus`.
//! Fixed size, no allocation, no clock of its own.

/// Commands the grid's period is fitted over (the fit's forgetting time).
pub const FIT_COMMANDS: f64 = 4096.0;

/// Commands the lower envelopes (the grid's phase, the remote offset) are taken over.
pub const WINDOW: usize = 256;

/// Commands fitted before the grid may be used.
pub const MATURE: u64 = 256;

/// The placed times' spacing, and the remote offset, change by at most this much from one
/// command to the next, ns.
pub const MAX_CORRECTION_NS: f64 = 50.0;

/// A stamp this far before the grid drops it, ns (a grid laid too late, or a new timing).
pub const MAX_EARLY_NS: f64 = 2_000_000.0;

/// A stamp this far after the grid is late, ns: placed on the grid and not fitted; late stamps
/// not caught up on for [`NOT_CAUGHT_UP_NS`] drop the grid (a pause, a new rate).
pub const MAX_LATE_NS: f64 = 10_000_000.0;

/// Late stamps in a row ([`MAX_LATE_NS`]), not caught up on, that drop the grid at the least:
/// a controller at 20 Hz or slower, whose third command comes [`NOT_CAUGHT_UP_NS`] or more after
/// its first, drops it at the third.
pub const LATE_IN_A_ROW: u32 = 3;

/// A late stamp less late than the latest of the late stamps before it by this share of the
/// periods since, or more, is part of a backlog the loop is catching up on (counted once). A
/// Python loop catching up at 200 Hz on a loaded host fell by less than a tenth of a period at
/// some steps, and fell behind by 2-3 ms at others; a pause's stamps fall by none but their send
/// jitter, which does not grow with the periods since.
pub const BACKLOG_FALL: f64 = 0.05;

/// Late stamps not caught up on ([`BACKLOG_FALL`]) drop the grid once the first of them is this
/// much older than the newest, ns. A 200 Hz Python loop on a host loaded by two CPU hogs fell
/// behind for up to 86 ms and then caught up. A pause without a skipped `seq` is placed on the old
/// grid for this long before its stamps are used: behind the path's time, so the path
/// extrapolates and then holds its newest command meanwhile.
pub const NOT_CAUGHT_UP_NS: f64 = 100_000_000.0;

/// A controller whose fitted period is shorter than this keeps its stamps, ns (20 kHz: twenty
/// commands a tick at the default 1 kHz). Its [`WINDOW`] spans too little time for the envelope
/// to find its least-late sends, and the placement's [`MAX_CORRECTION_NS`] is a large share of
/// its period: a Python loop flooding the daemon, a command every 5-9 µs, got a 9.5 µs grid
/// whose placed times overshot the arrivals by 0.25 ms, and the stamps that followed lay before
/// them: 31 commands in a tick restarted the path.
pub const GRID_PERIOD_LEAST_NS: f64 = 50_000.0;

/// Commands fitted before late stamps are kept out of the fit (the grid is used later, from
/// [`MATURE`]): a backlog early in a stream would otherwise tilt the fitted period for seconds.
pub const LATE_CHECKED_FROM: u64 = 8;

/// The grid takes over only at a command whose grid time lies at least this share of a period
/// after the last command's placed time (its stamp): the path's first segment on the grid is
/// then at most a quarter shorter than a period, a third faster (the command before it up to a
/// quarter period late), as the stamps' own jitter makes theirs.
pub const SWITCH_SEGMENT_LEAST: f64 = 0.75;

/// The logarithm of the roughness of commands whose times do not increase (the roughest).
const LOG_ROUGHEST: f64 = 690.0;

/// A transit this far below the remote offset is a step, not a faster link (module docs), ns.
pub const OFFSET_STEP_NS: f64 = 10_000_000.0;

/// The remote offset takes no step before it has this many commands (it is still being
/// acquired: the first command may be a late one from the topic's history).
pub const OFFSET_SETTLED: u64 = 16;

/// Transits a step below the offset, in a row, for this long are the controller's clock having
/// stepped (module docs), ns.
pub const OFFSET_STEP_CONFIRM_NS: u64 = 100_000_000;

/// A third divided difference of the pose below this counts as this (module docs), m/s³: the
/// evidence ignores roughness no placement could make worth anything.
pub const THIRD_DIFFERENCE_FLOOR_M_S3: f64 = 0.1;

/// [`THIRD_DIFFERENCE_FLOOR_M_S3`] squared in the evidence's units (times in ns: m²/ns⁶).
const SQUARED_THIRD_DIFFERENCE_FLOOR: f64 =
    (THIRD_DIFFERENCE_FLOOR_M_S3 * 1e-27) * (THIRD_DIFFERENCE_FLOOR_M_S3 * 1e-27);

/// Commands over which the smoothness evidence is averaged.
pub const EVIDENCE_COMMANDS: f64 = 64.0;

/// The placed times approach the grid with this time constant, commands.
const PLACEMENT_COMMANDS: f64 = 128.0;

/// Orientation is weighed as a lever of this length against position, m (1 rad ≈ 0.2 m).
const ORIENTATION_LEVER_M: f64 = 0.2;

/// Which time a command is placed at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeBase {
    /// Its stamp (mapped by the offset for a remote controller).
    #[default]
    Stamps,
    /// The controller's grid, estimated from the stamps.
    Grid,
}

impl TimeBase {
    /// The code in `LoopStatus.command_clock`: 0 stamps, 1 grid.
    pub fn as_u32(self) -> u32 {
        match self {
            TimeBase::Stamps => 0,
            TimeBase::Grid => 1,
        }
    }
}

/// What the clock estimates, for the status.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClockState {
    /// The time base in use.
    pub base: TimeBase,
    /// The controller's period on its grid, ns (0: no grid yet).
    pub period_ns: u64,
    /// The spread of the last [`WINDOW`] stamps around the grid (highest less lowest), ns (0: no
    /// grid yet).
    pub jitter_ns: u64,
    /// The estimated offset from the controller's clock to this host's, plus the link's smallest
    /// latency, ns (0 for a local controller).
    pub offset_ns: i64,
}

/// The last [`WINDOW`] values of a pair `(x, y)`, a ring.
#[derive(Debug, Clone, Copy)]
struct Window {
    xs: [f64; WINDOW],
    ys: [f64; WINDOW],
    len: usize,
    next: usize,
}

impl Window {
    const EMPTY: Window = Window { xs: [0.0; WINDOW], ys: [0.0; WINDOW], len: 0, next: 0 };

    fn push(&mut self, x: f64, y: f64) {
        self.xs[self.next] = x;
        self.ys[self.next] = y;
        self.next = (self.next + 1) % WINDOW;
        self.len = (self.len + 1).min(WINDOW);
    }

    /// The lowest and highest `y − slope·x`.
    fn envelope(&self, slope: f64) -> (f64, f64) {
        let mut low = f64::INFINITY;
        let mut high = f64::NEG_INFINITY;
        for i in 0..self.len {
            let r = self.ys[i] - slope * self.xs[i];
            low = low.min(r);
            high = high.max(r);
        }
        (low, high)
    }
}

/// The grid: the period's least-squares fit (exponentially forgotten), the window of stamps for
/// the lower envelope, and the placed times that follow it.
#[derive(Debug, Clone, Copy)]
struct Grid {
    seq0: u64,
    t0: f64,
    n: u64,
    mean_x: f64,
    mean_y: f64,
    cov_xx: f64,
    cov_xy: f64,
    window: Window,
    /// The envelope's spread over the window, ns.
    spread: f64,
    /// The last placed time (relative to `t0`) and its `x`, and the spacing per `seq`.
    placed: Option<(f64, f64)>,
    spacing: f64,
    /// Stamps in a row more than [`MAX_LATE_NS`] after the grid, not caught up on.
    late_in_a_row: u32,
    /// While stamps are late: the `x` of the latest of them to be the latest yet, and how late
    /// it was, ns.
    late_since: Option<(f64, f64)>,
    /// The stamp of the first of these late stamps, relative to `t0`.
    late_from: f64,
}

impl Grid {
    fn new(seq0: u64, t0: f64) -> Self {
        Self {
            seq0,
            t0,
            n: 0,
            mean_x: 0.0,
            mean_y: 0.0,
            cov_xx: 0.0,
            cov_xy: 0.0,
            window: Window::EMPTY,
            spread: 0.0,
            placed: None,
            spacing: 0.0,
            late_in_a_row: 0,
            late_since: None,
            late_from: 0.0,
        }
    }

    fn slope(&self) -> f64 {
        if self.cov_xx > 0.0 {
            self.cov_xy / self.cov_xx
        } else {
            0.0
        }
    }

    /// Takes the stamp `y` (relative to `t0`) of `seq` number `x` (relative to `seq0`), which
    /// arrived at `arrival` (relative to `t0`); returns the grid's time for it once mature, `None`
    /// before, and `Err` when the stamp breaks it.
    fn take(&mut self, x: f64, y: f64, arrival: f64) -> Result<Option<f64>, ()> {
        let slope = self.slope();
        if self.n >= LATE_CHECKED_FROM {
            let (low, _) = self.window.envelope(slope);
            let r = y - slope * x;
            let mature = self.n >= MATURE;
            let used = self.used(slope);
            if mature && r < low - MAX_EARLY_NS {
                return Err(());
            }
            let lateness = r - low;
            if lateness > MAX_LATE_NS {
                // A backlog the loop is catching up on: less late than the latest of these
                // stamps to be the latest yet, by at least BACKLOG_FALL of the periods since
                // (however unevenly it catches up). Any other late stamp is not caught up on,
                // and drops the grid once they have gone on for NOT_CAUGHT_UP_NS.
                let backlog = match self.late_since {
                    Some((since_x, since)) if lateness <= since => {
                        x > since_x && since - lateness >= BACKLOG_FALL * slope * (x - since_x)
                    }
                    _ => {
                        if self.late_since.is_none() {
                            self.late_from = y;
                        }
                        self.late_since = Some((x, lateness));
                        false
                    }
                };
                if !backlog {
                    self.late_in_a_row += 1;
                    if self.late_in_a_row >= LATE_IN_A_ROW && y - self.late_from >= NOT_CAUGHT_UP_NS {
                        return Err(());
                    }
                }
                // Held up on its way: on the grid once there is one, and kept out of the fit
                // and the envelope.
                return Ok(used.then(|| self.t0 + self.place(x, arrival, slope, slope * x + low)));
            }
            self.late_in_a_row = 0;
            self.late_since = None;
        }
        // The fit, exponentially forgotten (plain means until it has FIT_COMMANDS commands).
        self.n += 1;
        let w = 1.0 / (self.n as f64).min(FIT_COMMANDS);
        let (dx, dy) = (x - self.mean_x, y - self.mean_y);
        self.mean_x += w * dx;
        self.mean_y += w * dy;
        self.cov_xx = (1.0 - w) * (self.cov_xx + w * dx * dx);
        self.cov_xy = (1.0 - w) * (self.cov_xy + w * dx * dy);
        self.window.push(x, y);
        if self.n < MATURE {
            return Ok(None);
        }
        let slope = self.slope();
        let (low, high) = self.window.envelope(slope);
        self.spread = high - low;
        Ok(self.used(slope).then(|| self.t0 + self.place(x, arrival, slope, slope * x + low)))
    }

    /// Whether the grid, with the fitted period `slope`, places commands: mature, and not a
    /// controller faster than [`GRID_PERIOD_LEAST_NS`].
    fn used(&self, slope: f64) -> bool {
        self.n >= MATURE && slope >= GRID_PERIOD_LEAST_NS
    }

    /// The placed time (relative to `t0`) of `seq` number `x`, following the grid's time `wanted`
    /// for it through the rate-limited filter (module docs), with the fitted period `slope`;
    /// never after its `arrival`.
    fn place(&mut self, x: f64, arrival: f64, slope: f64, wanted: f64) -> f64 {
        let placed = match self.placed {
            None => {
                self.spacing = slope;
                wanted
            }
            Some((last, last_x)) => {
                // The spacing per seq goes toward the fitted period plus what closes the gap to
                // the grid in PLACEMENT_COMMANDS commands, changing by at most
                // MAX_CORRECTION_NS per command.
                let ahead = last + self.spacing * (x - last_x);
                let wanted_spacing = slope + (wanted - ahead) / PLACEMENT_COMMANDS;
                self.spacing += (wanted_spacing - self.spacing).clamp(-MAX_CORRECTION_NS, MAX_CORRECTION_NS);
                last + self.spacing * (x - last_x)
            }
        };
        // Placed after it arrived, a command is ahead of this host's clock, and the path does not
        // take it (the grid lies at or before the stamps, so this binds only in a transient).
        let placed = placed.min(arrival);
        self.placed = Some((placed, x));
        placed
    }
}

/// One command as the smoothness evidence sees it.
#[derive(Debug, Clone, Copy, Default)]
struct Seen {
    stamp: f64,
    grid: f64,
    pose: [f64; 7],
}

/// The remote offset: the lower envelope of the transits.
#[derive(Debug, Clone, Copy)]
struct Offset {
    transits: Window,
    value: f64,
    count: u64,
    /// The transits a step below `value` so far, in a row (module docs).
    step: Option<Step>,
}

/// Transits a step below the offset, in a row: since when (arrival), their extremes.
#[derive(Debug, Clone, Copy)]
struct Step {
    since_ns: u64,
    lowest: f64,
    highest: f64,
}

impl Offset {
    fn new(transit: f64) -> Self {
        Self { transits: Window::EMPTY, value: transit, count: 0, step: None }
    }
}

/// The clock of one command source (module docs).
#[derive(Debug, Clone)]
pub struct CommandClock {
    remote: bool,
    offset: Option<Offset>,
    grid: Option<Grid>,
    last_seq: Option<u64>,
    base: TimeBase,
    /// The time the last command was placed at.
    last_placed: f64,
    seen: [Seen; 3],
    seen_len: usize,
    /// The mean logarithm of the squared third differences under either base.
    log_rough_stamps: f64,
    log_rough_grid: f64,
    evidence: f64,
}

impl CommandClock {
    /// The clock of the local controller (`remote = false`: same host, no offset) or of the
    /// remote copy.
    pub fn new(remote: bool) -> Self {
        Self {
            remote,
            offset: None,
            grid: None,
            last_seq: None,
            base: TimeBase::Stamps,
            last_placed: 0.0,
            seen: [Seen::default(); 3],
            seen_len: 0,
            log_rough_stamps: 0.0,
            log_rough_grid: 0.0,
            evidence: 0.0,
        }
    }

    /// Forgets the grid and the remote offset: a new stream of commands begins (a restarted
    /// controller, or another one, perhaps on another host with another clock).
    pub fn reset(&mut self) {
        *self = Self::new(self.remote);
    }

    /// The path restarted at the last command (a jump): the smoothness evidence does not span it.
    pub fn restart_evidence(&mut self) {
        self.seen_len = 0;
    }

    /// What the clock estimates now.
    pub fn state(&self) -> ClockState {
        let grid = self.grid.filter(|g| g.n >= MATURE);
        ClockState {
            base: self.base,
            period_ns: grid.map_or(0, |g| g.slope().max(0.0).round() as u64),
            jitter_ns: grid.map_or(0, |g| g.spread.max(0.0).round() as u64),
            offset_ns: self.offset.map_or(0, |o| o.value.round() as i64),
        }
    }

    /// The time on this host's clock at which the command `seq` stamped `stamp_ns`, received at
    /// `arrival_ns` with this pose, belongs on the path (module docs). A stamp of 0 (none) is
    /// returned as it is, for the path to treat as unplaceable.
    pub fn place(
        &mut self,
        seq: u64,
        stamp_ns: u64,
        arrival_ns: u64,
        position: &[f64; 3],
        xyzw: &[f64; 4],
    ) -> u64 {
        if stamp_ns == 0 {
            self.reset();
            return 0;
        }
        if self.last_seq.is_some_and(|last| seq <= last) {
            // A new sequence: a restarted controller, or another one.
            self.reset();
        }
        let stamp = self.local_time(stamp_ns, arrival_ns);
        self.last_seq = Some(seq);
        let grid_time = self.grid_time(seq, stamp, arrival_ns as f64);
        let pose =
            std::array::from_fn(|k| if k < 3 { position[k] } else { ORIENTATION_LEVER_M * xyzw[k - 3] });
        let base = self.base;
        if let Some(g) = grid_time {
            self.weigh(Seen { stamp, grid: g, pose });
        }
        if let (Some(at), Some(grid)) = (grid_time, self.grid.as_ref()) {
            // The grid takes over only where the path's time base steps little (module docs).
            // The evidence stays; a later command switches.
            let first_segment = at - self.last_placed;
            if (base, self.base) == (TimeBase::Stamps, TimeBase::Grid)
                && first_segment < SWITCH_SEGMENT_LEAST * grid.slope()
            {
                self.base = base;
            }
        }
        let placed = match (self.base, grid_time) {
            (TimeBase::Grid, Some(g)) => g,
            _ => stamp,
        };
        self.last_placed = placed;
        placed.max(1.0).round() as u64
    }

    /// `stamp_ns` on this host's clock: as it is for a local controller; plus the estimated
    /// offset for a remote one.
    fn local_time(&mut self, stamp_ns: u64, arrival_ns: u64) -> f64 {
        if !self.remote {
            return stamp_ns as f64;
        }
        let transit = arrival_ns as f64 - stamp_ns as f64;
        let o = self.offset.get_or_insert(Offset::new(transit));
        if o.count >= OFFSET_SETTLED && transit < o.value - OFFSET_STEP_NS {
            // A step below: kept out until it has lasted (module docs).
            let step = match o.step {
                Some(s) if s.highest.max(transit) - s.lowest.min(transit) <= OFFSET_STEP_NS => {
                    Step { lowest: s.lowest.min(transit), highest: s.highest.max(transit), ..s }
                }
                _ => Step { since_ns: arrival_ns, lowest: transit, highest: transit },
            };
            if arrival_ns.saturating_sub(step.since_ns) < OFFSET_STEP_CONFIRM_NS {
                o.step = Some(step);
                return stamp_ns as f64 + o.value;
            }
            // The controller's clock stepped: the offset starts again.
            *o = Offset::new(step.lowest);
        }
        o.step = None;
        o.count += 1;
        o.transits.push(o.count as f64, transit);
        let (lowest, _) = o.transits.envelope(0.0);
        // Down at once (never place a command after it arrived), up by a bounded step, or at
        // once when the envelope is a step above (the low transits have left the window).
        o.value =
            if lowest > o.value + OFFSET_STEP_NS { lowest } else { lowest.min(o.value + MAX_CORRECTION_NS) };
        stamp_ns as f64 + o.value
    }

    /// The grid's time for `seq` (updating the grid with its stamp), once mature.
    fn grid_time(&mut self, seq: u64, stamp: f64, arrival: f64) -> Option<f64> {
        let g = self.grid.get_or_insert_with(|| Grid::new(seq, stamp));
        // `seq` is never before the grid's first (`place` starts a new sequence at a `seq` not
        // after the last); were it, it starts a grid of its own as a broken one does.
        let taken = match seq.checked_sub(g.seq0) {
            Some(x) => g.take(x as f64, stamp - g.t0, arrival - g.t0),
            None => Err(()),
        };
        match taken {
            Ok(t) => t,
            Err(()) => {
                // Fitted again from this command on: the same sequence, so `last_seq` stays
                // (reset with the rest, the next `seq` back by a few was taken as part of the
                // new grid, before its first, and the subtraction above overflowed).
                let last_seq = self.last_seq;
                self.reset();
                self.last_seq = last_seq;
                let mut fresh = Grid::new(seq, stamp);
                let _ = fresh.take(0.0, 0.0, arrival - stamp);
                self.grid = Some(fresh);
                None
            }
        }
    }

    /// Adds the smoothness evidence of one command and picks the time base.
    fn weigh(&mut self, now: Seen) {
        if self.seen_len < self.seen.len() {
            self.seen[self.seen_len] = now;
            self.seen_len += 1;
            return;
        }
        let [a, b, c] = self.seen;
        // Squared third differences span hundreds of orders of magnitude (two stamps 20 µs apart
        // in a backlog make one 10^14 times a period's): their logarithms are averaged, so that
        // one such command weighs as a few, not as thousands.
        let log_rough = |t: fn(&Seen) -> f64| {
            let ts = [t(&a), t(&b), t(&c), t(&now)];
            if !ts.windows(2).all(|w| w[1] > w[0]) {
                return LOG_ROUGHEST;
            }
            // The third divided difference of each pose component over the four commands: a
            // sixth of the pose's jerk (what a jerk-limited generator cannot follow), which a
            // smooth path's own acceleration, common to both time bases, does not swamp.
            let poses = [&a.pose, &b.pose, &c.pose, &now.pose];
            let third_difference = |k: usize| {
                let first = |i: usize| (poses[i + 1][k] - poses[i][k]) / (ts[i + 1] - ts[i]);
                let second = |i: usize| (first(i + 1) - first(i)) / (ts[i + 2] - ts[i]);
                (second(1) - second(0)) / (ts[3] - ts[0])
            };
            let squares: f64 = (0..7).map(|k| third_difference(k).powi(2)).sum();
            squares.max(SQUARED_THIRD_DIFFERENCE_FLOOR).ln().min(LOG_ROUGHEST)
        };
        // Plain means until EVIDENCE_COMMANDS commands, then exponentially forgotten.
        self.evidence += 1.0;
        let w = 1.0 / self.evidence.min(EVIDENCE_COMMANDS);
        self.log_rough_stamps += w * (log_rough(|x| x.stamp) - self.log_rough_stamps);
        self.log_rough_grid += w * (log_rough(|x| x.grid) - self.log_rough_grid);
        if self.evidence >= EVIDENCE_COMMANDS {
            // The grid when four times smoother, the stamps when it is no longer twice.
            let grid_smoother_by = self.log_rough_stamps - self.log_rough_grid;
            match self.base {
                TimeBase::Stamps if grid_smoother_by > 4f64.ln() => self.base = TimeBase::Grid,
                TimeBase::Grid if grid_smoother_by < 2f64.ln() => self.base = TimeBase::Stamps,
                _ => {}
            }
        }
        self.seen = [b, c, now];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    use dujd_test_support::Rng;

    fn rng() -> Rng {
        Rng::from_env_or_clock("DUJD_SEED", "command_clock")
    }

    fn circle(t_ns: f64) -> [f64; 3] {
        let w = 2.0 * std::f64::consts::PI / 3.0;
        let t = t_ns * 1e-9;
        [0.5 + 0.05 * (w * t).cos(), 0.05 * (w * t).sin(), 0.6]
    }

    const Q: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

    #[test]
    fn send_time_stamps_of_a_grid_controller_are_placed_on_its_grid() {
        let mut rng = rng();
        let mut c = CommandClock::new(false);
        let t0 = 1_000 * MS;
        let mut worst_late = 0.0f64;
        for k in 0..5000u64 {
            let t = (t0 + k * MS) as f64;
            // Sent 0–2 ms after the time its pose is for.
            let stamp = (t + 2e6 * rng.next_f64()) as u64;
            let placed = c.place(k + 1, stamp, stamp, &circle(t), &Q) as f64;
            if k > 1000 {
                worst_late = worst_late.max((placed - t).abs());
            }
        }
        let s = c.state();
        assert_eq!(s.base, TimeBase::Grid);
        assert!((s.period_ns as f64 - 1e6).abs() < 200.0, "{s:?}");
        assert!(s.jitter_ns > 1_500_000 && s.jitter_ns < 2_100_000, "{s:?}");
        // Placed within 0.25 ms of the time the pose is for (the stamps were up to 2 ms off).
        assert!(worst_late < 250_000.0, "{worst_late} ns");
    }

    #[test]
    fn exact_stamps_at_irregular_times_are_kept() {
        let mut rng = rng();
        let mut c = CommandClock::new(false);
        let mut t = 1_000.0 * MS as f64;
        for k in 0..5000u64 {
            // A loop whose period wanders between 0.5 and 2.5 ms, stamping exactly.
            t += 0.5e6 + 2e6 * rng.next_f64();
            let stamp = t as u64;
            assert_eq!(c.place(k + 1, stamp, stamp, &circle(t), &Q), stamp);
        }
        assert_eq!(c.state().base, TimeBase::Stamps);
    }

    #[test]
    fn exact_stamps_of_a_smooth_path_are_kept_when_skipped_periods_skip_no_seq() {
        // duj-client's replay before it skipped `seq` with the periods it missed: exact stamps on
        // a 1 kHz grid, a skip of 1–5 periods now and then (the grid fitted in `seq` is then
        // tilted), along the Eq. 17 sweep's path (0.3 → 1.2 m in 10 s, 0.14 m/s at most, a third
        // difference of 0.002 m/s³): smooth under both bases, no evidence for the grid.
        let mut rng = rng();
        let mut c = CommandClock::new(false);
        let (t0, mut period) = (1_000 * MS, 0u64);
        let sweep = |t_ns: u64| {
            let t = (t_ns - t0) as f64 * 1e-9;
            let s = 0.3 + 0.45 * (1.0 - (std::f64::consts::PI * t / 10.0).cos());
            [0.667 * s, 0.333 * s, 0.667 * s]
        };
        for seq in 1..=10_000u64 {
            if rng.next_f64() < 0.02 {
                period += 1 + (rng.next_f64() * 5.0) as u64;
            }
            period += 1;
            let stamp = t0 + period * MS;
            let arrival = stamp + (0.5e6 * rng.next_f64()) as u64;
            let placed = c.place(seq, stamp, arrival, &sweep(stamp), &Q);
            assert_eq!(placed, stamp, "command {seq}: {:?}", c.state());
        }
    }

    #[test]
    fn a_grid_controller_that_goes_on_at_irregular_times_stamping_exactly_gets_its_stamps_back() {
        // 1 kHz, sent 0-1 ms late, stamped when sent: the grid.
        let on_its_grid =
            Sender { period_ns: 1e6, backlog_gap_ns: |_| 20e3, late_ns: |rng| 1e6 * rng.next_f64() };
        let run = on_its_grid.run(&[], 3000);
        let mut c = run.clock;
        assert_eq!(c.state().base, TimeBase::Grid);
        let mut rng = rng();
        let mut t = run.commands.last().expect("3000 commands").0;
        let mut back = None;
        for k in 3000..6000u64 {
            // Then computing and stamping each pose at once, every 0.7-1.3 ms.
            t += 0.7e6 + 0.6e6 * rng.next_f64();
            let stamp = t as u64;
            let placed = c.place(k + 1, stamp, stamp, &circle(t), &Q);
            if back.is_none() && c.state().base == TimeBase::Stamps {
                back = Some(k);
            }
            if back.is_some() {
                assert_eq!(placed, stamp, "command {k}");
            }
        }
        // The evidence for the grid fades over a few hundred commands (mean squares of third
        // differences, forgotten over EVIDENCE_COMMANDS), and then the stamps stay.
        let back = back.expect("the stamps are used again");
        assert!(back < 3000 + 8 * EVIDENCE_COMMANDS as u64, "from command {back}");
    }

    #[test]
    fn a_remote_clock_is_mapped_by_its_fastest_transit() {
        let (run, c) = remote_run(3000, |_, t| on_the_remote_clock(t), |k| k + 1);
        assert!(run.iter().all(|r| !r.1), "placed after it arrived");
        let worst = worst_placed(&run, 101, run.len());
        assert!(worst < 100_000.0, "{worst} ns from the fastest transit");
        assert!((c.state().offset_ns - (REMOTE_OFFSET + 300_000)).abs() < 100_000, "{:?}", c.state());
    }

    /// A remote controller at 1 kHz, 0.3–1 ms transit: `remote_stamp(k, t)` its stamp for
    /// command `k` (this host's time `t` the pose is for), `seq(k)` its number. Returns, per
    /// command, the placed time less `t` and the fastest transit (ns), and whether it was placed
    /// after it arrived; and the clock.
    fn remote_run(
        n: u64,
        mut remote_stamp: impl FnMut(u64, u64) -> u64,
        mut seq: impl FnMut(u64) -> u64,
    ) -> (Vec<(f64, bool)>, CommandClock) {
        let mut rng = rng();
        let mut c = CommandClock::new(true);
        let run = (0..n)
            .map(|k| {
                let t = 2_000_000 * MS + k * MS;
                let arrival = t + 300_000 + (700_000.0 * rng.next_f64()) as u64;
                let placed = c.place(seq(k), remote_stamp(k, t), arrival, &circle(t as f64), &Q);
                (placed as f64 - t as f64 - 300_000.0, placed > arrival)
            })
            .collect();
        (run, c)
    }

    /// The worst placement error of `run[from..to]`, ns.
    fn worst_placed(run: &[(f64, bool)], from: usize, to: usize) -> f64 {
        run[from..to].iter().map(|r| r.0.abs()).fold(0.0, f64::max)
    }

    const REMOTE_OFFSET: i64 = -5_000_000_000_000; // the other host booted 5000 s later

    fn on_the_remote_clock(t: u64) -> u64 {
        (t as i64 - REMOTE_OFFSET) as u64
    }

    #[test]
    fn remote_commands_stamped_far_ahead_leave_the_offset_as_it_was() {
        // Five commands 10 s ahead, and two at the ends of the u64 range.
        let ahead = |k: u64| (1000..1005).contains(&k) || k == 1500 || k == 1501;
        let (run, _) = remote_run(
            3000,
            |k, t| match k {
                1500 => u64::MAX,
                1501 => 1 << 63,
                _ if ahead(k) => on_the_remote_clock(t) + 10_000_000_000,
                _ => on_the_remote_clock(t),
            },
            |k| k + 1,
        );
        for (k, r) in run.iter().enumerate() {
            assert_eq!(r.1, ahead(k as u64), "command {k}: placed after it arrived {}: {r:?}", r.1);
        }
        let good: Vec<_> =
            run.iter().enumerate().filter(|(k, _)| !ahead(*k as u64)).map(|(_, r)| *r).collect();
        let worst = worst_placed(&good, 100, good.len());
        assert!(worst < 100_000.0, "{worst} ns from the fastest transit");
    }

    #[test]
    fn a_remote_clock_that_steps_is_followed_again_once_the_step_has_lasted() {
        // At command 1000 the controller's clock steps 2 s ahead; at 2000, 3 s back.
        let (run, _) = remote_run(
            4000,
            |k, t| match k {
                0..1000 => on_the_remote_clock(t),
                1000..2000 => on_the_remote_clock(t) + 2_000_000_000,
                _ => on_the_remote_clock(t) - 1_000_000_000,
            },
            |k| k + 1,
        );
        assert!(worst_placed(&run, 100, 1000) < 100_000.0);
        // Ahead: placed by the old offset, after they arrived, for the confirmation's 100 ms.
        assert!(run[1000..1095].iter().all(|r| r.1), "the step is kept out until it has lasted");
        let worst = worst_placed(&run, 1110, 2000);
        assert!(worst < 1_000_000.0, "{worst} ns after the step ahead");
        assert!(worst_placed(&run, 1300, 2000) < 100_000.0);
        // Back: placed early (late commands, never after they arrived) until the window has
        // forgotten the old transits.
        assert!(run[2000..].iter().all(|r| !r.1));
        let worst = worst_placed(&run, 2000 + WINDOW + 10, 4000);
        assert!(worst < 100_000.0, "{worst} ns after the step back");
    }

    #[test]
    fn a_new_remote_sequence_starts_the_offset_again() {
        // Another controller takes over at command 1000, numbering from 1, its clock 5 s behind
        // the first one's.
        let (run, _) = remote_run(
            2000,
            |k, t| if k < 1000 { on_the_remote_clock(t) } else { on_the_remote_clock(t) - 5_000_000_000 },
            |k| if k < 1000 { k + 1 } else { k - 999 },
        );
        assert!(run.iter().all(|r| !r.1), "never placed after it arrived");
        let worst = worst_placed(&run, 1000, 2000);
        assert!(worst < 1_000_000.0, "{worst} ns: the new controller's transits");
        assert!(worst_placed(&run, 1100, 2000) < 100_000.0);
    }

    /// A grid controller on a loaded host: now and then one command is held up 10-30 ms between
    /// computing its pose and sending it. It is placed on the grid (no jump in the placed times),
    /// and the grid stays; a pause that does not skip `seq` numbers (every stamp from then on
    /// late) drops it after `LATE_IN_A_ROW` commands.
    #[test]
    fn a_command_held_up_now_and_then_stays_on_the_grid_and_a_pause_drops_it() {
        let mut rng = rng();
        let mut c = CommandClock::new(false);
        let t0 = 1_000 * MS;
        let mut worst = 0.0f64;
        let mut held_up = 0;
        for k in 0..5000u64 {
            let t = (t0 + k * MS) as f64;
            let late = if k > 1000 && k % 97 == 0 {
                held_up += 1;
                10.5e6 + 20e6 * rng.next_f64()
            } else {
                1e6 * rng.next_f64()
            };
            let stamp = (t + late) as u64;
            let placed = c.place(k + 1, stamp, stamp, &circle(t), &Q) as f64;
            if k > 1000 {
                worst = worst.max((placed - t).abs());
                assert_eq!(c.state().base, TimeBase::Grid, "at command {k}");
            }
        }
        assert!(held_up > 30);
        assert!(worst < 250_000.0, "placed up to {worst} ns off the grid");
        assert!(
            c.state().jitter_ns < 1_100_000,
            "the held-up stamps are not in the envelope: {:?}",
            c.state()
        );
        // A pause of 50 ms without a skipped seq: every stamp from now on is 50 ms late.
        paused(&mut c, 5000, 1e6, |_| 50e6);
    }

    /// Goes on from command `from` of a grid controller at `period_ns` (times from 1000 ms on)
    /// with every stamp `late_ns` late: a pause that skipped no seq. The grid is dropped at the
    /// first command NOT_CAUGHT_UP_NS after the first late stamp (its send jitter aside), and
    /// those before it are placed on the grid.
    fn paused(c: &mut CommandClock, from: u64, period_ns: f64, late_ns: fn(&mut Rng) -> f64) {
        let mut rng = rng();
        let due = (NOT_CAUGHT_UP_NS / period_ns).ceil() as u64 + 1;
        for n in 1..=due + 1 {
            let k = from + n - 1;
            let t = 1_000.0 * MS as f64 + k as f64 * period_ns;
            let stamp = (t + late_ns(&mut rng)) as u64;
            let placed = c.place(k + 1, stamp, stamp, &circle(t), &Q);
            if c.state().base == TimeBase::Stamps {
                assert_eq!(placed, stamp, "dropped: the stamp is used as it is");
                assert!(
                    n + 1 >= due && n >= u64::from(LATE_IN_A_ROW),
                    "dropped at late command {n}, due at {due}"
                );
                return;
            }
            assert!((placed as f64 - t).abs() < 0.5 * period_ns, "the {n}th late command: not on the grid");
        }
        panic!("the grid not dropped by late command {}", due + 1);
    }

    #[test]
    fn a_new_sequence_or_a_pause_drops_the_grid() {
        let mut c = CommandClock::new(false);
        let mut rng = rng();
        for k in 0..1000u64 {
            let t = (1_000 * MS + k * MS) as f64;
            let stamp = (t + 1e6 * rng.next_f64()) as u64;
            c.place(k + 1, stamp, stamp, &circle(t), &Q);
        }
        assert_eq!(c.state().base, TimeBase::Grid);
        // The controller restarts its seq: the grid goes, the stamp is used as it is.
        let stamp = 2_000 * MS;
        assert_eq!(c.place(1, stamp, stamp, &circle(stamp as f64), &Q), stamp);
        assert_eq!(c.state(), ClockState::default());
    }

    #[test]
    fn a_seq_that_skips_ahead_and_then_back_starts_a_new_sequence_without_overflow() {
        // A grid controller's seq skips 5 ahead (its stamp far before the new seq's grid time:
        // the grid is dropped), then goes back by 2 (a new sequence). The grid's seq0 was
        // the skipped-to seq: subtracting it from the next seq overflowed, and the daemon
        // panicked mid-motion (an outsider's `n, n+5, n+3, n+4, …`).
        for skip in [5u64, 10, 100] {
            let mut c = CommandClock::new(false);
            let mut rng = rng();
            let mut seq = 0;
            let mut t = 1_000.0 * MS as f64;
            let send = |c: &mut CommandClock, seq: u64, t: f64, rng: &mut Rng| {
                let stamp = (t + 1e6 * rng.next_f64()) as u64;
                let placed = c.place(seq, stamp, stamp, &circle(t), &Q);
                assert!(placed > 0 && placed <= stamp, "seq {seq}: placed {placed}, stamped {stamp}");
            };
            for _ in 0..2000 {
                seq += 1;
                t += 1e6;
                send(&mut c, seq, t, &mut rng);
            }
            assert_eq!(c.state().base, TimeBase::Grid);
            for step in [skip, skip.wrapping_neg().wrapping_add(3), 1, 1, 1] {
                seq = seq.wrapping_add(step);
                t += 1e6;
                send(&mut c, seq, t, &mut rng);
            }
        }
    }

    #[test]
    fn a_controller_sending_as_fast_as_it_can_keeps_its_stamps() {
        // A Python loop flooding the daemon (an outsider's): a command every 5-9 µs, 0.3 ms
        // at times while it reads the setpoints, each pose for the time just before its stamp;
        // its commands arrive in batches, at the 1 ms tick after they were sent. Its grid
        // (9.5 µs) once took over, ran ahead of the arrivals, and the stamps that followed were
        // before the last placed time: 31 commands in a tick restarted the path.
        let mut rng = rng();
        let mut c = CommandClock::new(false);
        let mut t = 1_000.0 * MS as f64;
        let mut last = 0;
        let mut last_stamp = t;
        let mut on_grid = 0;
        for k in 0..400_000u64 {
            // Computed after the last send, then sent 1-1.5 µs later, or at times up to 30 µs.
            t = last_stamp + if rng.next_f64() < 0.01 { 300e3 } else { 4e3 + 4e3 * rng.next_f64() };
            let delay = if rng.next_f64() < 0.1 { 30e3 * rng.next_f64() } else { 0.0 };
            let stamp = (t + 1e3 + 0.5e3 * rng.next_f64() + delay) as u64;
            last_stamp = stamp as f64;
            let arrival = (stamp / MS + 1) * MS;
            let placed = c.place(k + 1, stamp, arrival, &circle(t), &Q);
            assert!(placed > last, "command {k}: placed {placed}, not after the one before, {last}");
            last = placed;
            on_grid += u64::from(placed != stamp);
        }
        assert_eq!(on_grid, 0, "{on_grid} commands placed off their stamps: {:?}", c.state());
    }

    /// A grid controller at 1 kHz, sending 0-2 ms after each pose's time, whose loop is held up
    /// for `hold_ms` at each command in `holds` and then sends the poses due meanwhile back to
    /// back, 20 µs apart. Returns each command's time, stamp and placed time, and the clock.
    fn held_up(holds: &[(u64, f64)], commands: u64) -> (Vec<(f64, f64, f64)>, CommandClock) {
        let loop_1_khz =
            Sender { period_ns: 1e6, backlog_gap_ns: |_| 20e3, late_ns: |rng| 2e6 * rng.next_f64() };
        let run = loop_1_khz.run(holds, commands);
        (run.commands, run.clock)
    }

    /// What [`Sender::run`] saw: each command's time, stamp and placed time, the time base
    /// after it, and the clock.
    struct Run {
        commands: Vec<(f64, f64, f64)>,
        bases: Vec<TimeBase>,
        clock: CommandClock,
    }

    impl Run {
        /// The first command placed on the grid.
        fn switched(&self) -> usize {
            self.bases.iter().position(|b| *b == TimeBase::Grid).expect("the grid is used")
        }
    }

    /// A grid controller: its period, how late it sends each pose, and how long after the one
    /// before it sends each of a backlog's.
    struct Sender {
        period_ns: f64,
        backlog_gap_ns: fn(&mut Rng) -> f64,
        late_ns: fn(&mut Rng) -> f64,
    }

    impl Sender {
        /// The commands of `commands` periods, the loop held up for `hold_ms` at each command in
        /// `holds`, through a clock.
        fn run(&self, holds: &[(u64, f64)], commands: u64) -> Run {
            let mut rng = rng();
            let mut c = CommandClock::new(false);
            let t0 = 1_000.0 * MS as f64;
            let mut until = 0.0;
            let mut sent = 0.0;
            let mut out = Vec::new();
            let mut bases = Vec::new();
            for k in 0..commands {
                let t = t0 + k as f64 * self.period_ns;
                if let Some(&(_, ms)) = holds.iter().find(|(at, _)| *at == k) {
                    until = t + ms * 1e6;
                }
                let mut stamp = t + (self.late_ns)(&mut rng);
                if t < until {
                    // Caught up on: the first at the end of the hold-up, each after the one before.
                    stamp = stamp.max(until).max(sent + (self.backlog_gap_ns)(&mut rng));
                }
                let stamp = stamp.floor();
                sent = stamp;
                let placed = c.place(k + 1, stamp as u64, stamp as u64, &circle(t), &Q) as f64;
                out.push((t, stamp, placed));
                bases.push(c.state().base);
            }
            Run { commands: out, bases, clock: c }
        }
    }

    /// A Python loop at 200 Hz: it sends 0.1 ms after each pose's time, give or take 30 µs, and
    /// one send in 20 is up to 0.2 ms later still (what `track_circle.py --stamp send` sent).
    fn python_at_200_hz(backlog_gap_ns: fn(&mut Rng) -> f64) -> Sender {
        Sender {
            period_ns: 5e6,
            backlog_gap_ns,
            late_ns: |rng| {
                let spike = if rng.next_f64() < 0.05 { 0.2e6 * rng.next_f64() } else { 0.0 };
                0.1e6 + 0.03e6 * rng.next_f64() + spike
            },
        }
    }

    #[test]
    fn a_200_hz_loop_sending_a_steady_tenth_of_a_ms_late_is_kept_on_its_grid() {
        // Its stamps' second differences are no more than the circle's own acceleration: the
        // jerk they add is what tells them from the grid.
        let run = python_at_200_hz(|_| 1e6).run(&[], 4000);
        let switched = run.switched();
        assert!(switched < 400, "the grid used from command {switched}");
        let back = run.bases[switched..].iter().filter(|b| **b == TimeBase::Stamps).count();
        assert_eq!(back, 0, "{back} commands placed at their stamps after the grid took over");
        let worst = run.commands[switched..].iter().map(|(t, _, p)| (p - t).abs()).fold(0.0, f64::max);
        assert!(worst < 150_000.0, "placed up to {worst} ns off the grid");
    }

    #[test]
    fn a_200_hz_loop_catching_up_unevenly_and_held_up_again_meanwhile_keeps_its_grid() {
        // On a loaded host: each of a backlog's sent 1 ms after the one before, or at times
        // 4.6 ms (the loop's check of the setpoints that came meanwhile took that long): less
        // late than the one before by 0.08 of a period only. Now and then held up again two
        // commands into the catch-up; at other times falling further behind by 2.6 ms first,
        // then less (a trace of such a loop on a host loaded by two CPU hogs: 22.1, 24.7,
        // 23.0 ms late). Judged from one late stamp to the next, three slow steps in a backlog
        // dropped the grid; judged from the first late stamp, the fall from 24.7 to 23.0 did.
        let python = python_at_200_hz(|rng| if rng.next_f64() < 0.4 { 4.6e6 } else { 1e6 });
        let holds: Vec<(u64, f64)> = (0..12u64)
            .flat_map(|i| {
                let k = 600 + 250 * i;
                if i % 2 == 0 {
                    vec![(k, 30.0), (k + 2, 25.0)]
                } else {
                    vec![(k, 30.0), (k + 1, 32.6), (k + 2, 31.0)]
                }
            })
            .collect();
        let run = python.run(&holds, 4000);
        let switched = run.switched();
        assert!(switched < 600, "the grid used from command {switched}");
        let dropped = run.bases[switched..].iter().position(|b| *b == TimeBase::Stamps);
        assert_eq!(dropped, None, "the grid dropped at command {:?}", dropped.map(|k| k + switched));
        let worst = run.commands[switched..].iter().map(|(t, _, p)| (p - t).abs()).fold(0.0, f64::max);
        assert!(worst < 250_000.0, "placed up to {worst} ns off the grid");
    }

    #[test]
    fn a_pause_of_a_200_hz_loop_drops_its_grid_a_tenth_of_a_second_in() {
        // Every command from the 1000th on sent 40 ms later than before, as late as each other
        // but for the loop's send jitter: a pause that skipped no seq.
        let run = python_at_200_hz(|_| 1e6).run(&[], 1000);
        let mut c = run.clock;
        assert_eq!(c.state().base, TimeBase::Grid);
        paused(&mut c, 1000, 5e6, |rng| 40e6 + (python_at_200_hz(|_| 0.0).late_ns)(rng));
    }

    #[test]
    fn a_200_hz_loop_that_turns_50_hz_drops_its_grid_within_a_tenth_of_a_second() {
        // One seq a command still, now every 20 ms: each stamp 15 ms later on the grid than the
        // one before. (Exempting stamps 5 ms later than the latest as a loop held up again kept
        // the grid for 30 commands, the last placed 450 ms behind its stamp.)
        let python = python_at_200_hz(|_| 1e6);
        let run = python.run(&[], 1000);
        let mut c = run.clock;
        assert_eq!(c.state().base, TimeBase::Grid);
        let mut rng = rng();
        let last = 1_000.0 * MS as f64 + 999.0 * 5e6;
        for n in 0..8u64 {
            let t = last + (n + 1) as f64 * 20e6;
            let stamp = (t + (python.late_ns)(&mut rng)) as u64;
            let placed = c.place(1001 + n, stamp, stamp, &circle(t), &Q);
            if c.state().base == TimeBase::Stamps {
                assert_eq!(placed, stamp);
                // The first is 15 ms late; 0.1 s later, the sixth or (its send jitter) seventh.
                assert!((5..=6).contains(&n), "dropped at the {}th of the slower commands", n + 1);
                return;
            }
        }
        panic!("the grid kept for 8 commands of 20 ms");
    }

    #[test]
    fn a_200_hz_loop_falling_behind_for_80_ms_before_it_catches_up_keeps_its_grid() {
        // On a loaded host: from 12 ms late, 2.5 ms later each command for 12 commands (sent
        // 7.5 ms apart for 82.5 ms, 39.5 ms late at the last, as traced: the longest of such runs
        // was 86 ms), then sending the backlog 1 ms apart. Three such late stamps in a row
        // dropped the grid.
        let python = python_at_200_hz(|_| 1e6);
        let mut run = python.run(&[], 1000);
        assert_eq!(run.clock.state().base, TimeBase::Grid);
        let c = &mut run.clock;
        let mut rng = rng();
        let mut worst = 0.0f64;
        let mut sent = 0.0;
        for k in 1000..4000u64 {
            let t = 1_000.0 * MS as f64 + k as f64 * 5e6;
            let into = k % 300;
            let mut stamp = t + (python.late_ns)(&mut rng);
            if into < 12 {
                stamp = t + 12e6 + 2.5e6 * into as f64;
            } else if into < 40 {
                stamp = stamp.max(sent + 1e6);
            }
            sent = stamp;
            let placed = c.place(k + 1, stamp as u64, stamp as u64, &circle(t), &Q) as f64;
            assert_eq!(c.state().base, TimeBase::Grid, "the grid dropped at command {k}: {:?}", c.state());
            worst = worst.max((placed - t).abs());
        }
        assert!(worst < 250_000.0, "placed up to {worst} ns off the grid");
    }

    #[test]
    fn the_grid_takes_over_a_200_hz_loop_on_its_grid_not_ahead_of_its_sends_even_in_a_backlog() {
        // Held up (and catching up 1 ms a command) about when the grid takes over.
        let holds = [(280, 25.0), (300, 20.0), (320, 30.0), (340, 18.0), (360, 22.0), (380, 28.0)];
        let run = python_at_200_hz(|_| 1e6).run(&holds, 2000);
        assert_eq!(run.clock.state().base, TimeBase::Grid);
        let switched = run.switched();
        for (k, w) in run.commands.windows(2).enumerate().skip(switched.saturating_sub(1)) {
            let [(_, _, before), (_, stamp, p)] = [w[0], w[1]];
            // Never after its stamp: the path takes no command stamped ahead of the clock.
            assert!(p <= stamp, "command {}: placed {} ns after its stamp", k + 1, p - stamp);
            let spacing = (p - before) / 5e6;
            assert!(
                (0.75..=1.01).contains(&spacing),
                "command {}: {spacing} periods after the one before",
                k + 1
            );
        }
    }

    #[test]
    fn a_backlog_sent_back_to_back_after_a_hold_up_keeps_the_grid_and_is_placed_on_it() {
        // Hold-ups of 12-30 ms from command 1000 on, each sent as a backlog.
        let holds: Vec<(u64, f64)> = (0..8).map(|i| (1000 + 497 * i, 12.0 + 2.5 * i as f64)).collect();
        let (placed, c) = held_up(&holds, 5000);
        let worst = placed[1000..].iter().map(|(t, _, p)| (p - t).abs()).fold(0.0, f64::max);
        assert_eq!(c.state().base, TimeBase::Grid);
        assert!(worst < 250_000.0, "placed up to {worst} ns off the grid");
        // A pause is still a pause: every stamp from now on 50 ms late.
        let mut c = c;
        paused(&mut c, 5000, 1e6, |_| 50e6);
    }

    #[test]
    fn a_backlog_early_in_a_stream_neither_tilts_the_period_nor_starts_the_grid_late() {
        // Held up 26 ms at the 11th command, before the grid is used; then at the 337th, about
        // when the evidence would switch to the grid (a backlog's stamps are what tip it).
        let holds = [(11, 26.0), (300, 20.0), (330, 18.0), (360, 22.0)];
        let (placed, c) = held_up(&holds, 3000);
        let s = c.state();
        assert_eq!(s.base, TimeBase::Grid);
        assert!((s.period_ns as f64 - 1e6).abs() < 500.0, "{s:?}");
        // From the switch on, every command within 0.25 ms of its time once the placed times
        // steered onto the grid, and never more than 2 ms (its send jitter) off before that.
        let switched = placed.iter().position(|(_, stamp, p)| p != stamp).unwrap();
        let worst = placed[switched..].iter().map(|(t, _, p)| (p - t).abs()).fold(0.0, f64::max);
        let settled = placed[1500..].iter().map(|(t, _, p)| (p - t).abs()).fold(0.0, f64::max);
        assert!(
            worst <= 2.1e6 && settled < 250_000.0,
            "from command {switched}: {worst} ns, {settled} ns settled"
        );
    }
}
