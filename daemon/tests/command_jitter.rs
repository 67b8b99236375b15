//! Tracking a command stream that arrives with jitter, without processes or clocks: the
//! controller is driven tick by tick on a simulated timeline, so the result does not depend on
//! this machine's load, only on the arrival pattern (random, seeded: `DUJD_SEED=N` replays one).
//!
//! The controller process of the e2e tests publishes every shipped trajectory at 1 kHz,
//! stamped with the time its pose is for; here the same commands arrive after a random latency
//! (most within 0.2 ms, some late by up to 3 ms, a few never sent: a controller that skipped a
//! period, rarely a stall of 5–25 ms), and the daemon's ticks wake late by a random amount too,
//! rarely by many periods. So a tick sees zero, one or several new commands ([`LOADED`]). The tracking error is `duj-client`'s: FK of every tracking setpoint
//! after the first that is its command's exact solution (the end of the start transient, and
//! of each damped episode near a singularity, where the damped step leaves the path by design),
//! motion-limited ones included, against the commanded path at the setpoint's `path_time_ns`,
//! by the protocol's rule (`messages::path`) through the commands at the times they were meant for.

use dujd::control::{Controller, TickEvent, TickInput};
use dujd_settings::trajectory::Trajectory;
use dujd_settings::Config;
use dujd_test_support::{repo_root, seed_from_env_or_clock, Rng};
use kinematics::{Joints, Pose};
use messages::path::{self, Knot};
use messages::{JointSetpoint, PoseCommand, SetpointStatus};

const MS: u64 = 1_000_000;

/// A time uniform in [lo, hi) ns.
fn uniform_ns(rng: &mut Rng, lo: f64, hi: f64) -> u64 {
    rng.range(lo, hi) as u64
}

fn seed() -> u64 {
    seed_from_env_or_clock("DUJD_SEED", "command_jitter (one trajectory alone: DUJD_ONLY=NAME)")
}

/// How commands arrive.
#[derive(Debug, Clone, Copy)]
struct Jitter {
    /// Share of commands late by 0.2–1 ms.
    late: f64,
    /// Share late by 1–3 ms (beyond the 2 ms delay: the daemon extrapolates).
    very_late: f64,
    /// Share never sent (the controller skipped a period).
    skipped: f64,
    /// Share of the daemon's ticks that wake 1–2 periods late (the pacer skips those periods).
    daemon_late: f64,
    /// Share of commands at which the controller stalls for 5–25 ms (it sends nothing, then
    /// goes on at its nominal time, as `duj-client` does).
    controller_stall: f64,
    /// Share of the daemon's ticks that stall as long (the pacer skips the periods).
    daemon_stall: f64,
    /// Share of commands at which the controller's loop is held up for 10–30 ms (a loaded
    /// host): the poses due meanwhile are sent when it runs again, back to back, 20 µs apart.
    controller_held_up: f64,
}

/// This machine on a bad day: a tenth of the commands 0.2–1 ms late, 1 % 1–3 ms, 0.5 % never
/// sent, 0.5 % of the ticks 1–2 periods late, and one command and one tick in a thousand where
/// the controller or the daemon stalls for 5–25 ms (two-vCPU VMs stall even SCHED_FIFO threads
/// for 10–21 ms).
const LOADED: Jitter = Jitter {
    late: 0.10,
    very_late: 0.01,
    skipped: 0.005,
    daemon_late: 0.005,
    controller_stall: 0.001,
    daemon_stall: 0.001,
    controller_held_up: 0.0,
};

#[derive(Debug)]
struct Outcome {
    checked: u64,
    max_m: f64,
    over_1e4: u64,
    motion_limited: u64,
    damped: u64,
    /// Commands that restarted the path (a stamp it could not place, or a jump), of those for
    /// 2 s or more after the first.
    restarts_after_2_s: u64,
}

impl Outcome {
    /// The share of the checked setpoints that were motion-limited.
    fn motion_limited_share(&self) -> f64 {
        self.motion_limited as f64 / self.checked as f64
    }
}

/// The commanded path at `at` by the protocol's rule (`messages::path`), through `knots`: the
/// commands at their due times, consecutive, the last one after `at`.
fn path_at(knots: &[(PoseCommand, u64)], at: u64) -> Pose {
    let mut run: Vec<Knot> = Vec::with_capacity(knots.len());
    for (c, due) in knots {
        let xyzw = run
            .last()
            .map_or(c.orientation_xyzw, |p: &Knot| path::same_hemisphere(&p.xyzw, c.orientation_xyzw));
        run.push(Knot { t_ns: *due, position: c.position_m, xyzw });
    }
    let (position, xyzw) = path::between(&run, at);
    Pose::from_quaternion(position, xyzw)
}

fn run(config_file: &str, trajectory_file: &str, seconds: f64, jitter: Jitter, rng: &mut Rng) -> Outcome {
    let trajectory = Trajectory::load(&repo_root().join(trajectory_file)).expect("shipped trajectory");
    let on_time = Sender { period_ns: MS, send_late: SendLateness::NONE, stamping: Stamping::Exact };
    run_with(config_file, &|t| trajectory.sample(t), seconds, jitter, on_time, rng)
}

/// How the controller stamps its commands.
#[derive(Debug, Clone, Copy)]
enum Stamping {
    /// With the time the pose is for (its grid time).
    Exact,
    /// With the time it sends them.
    SendTime,
}

/// How late after the time its pose is for a controller sends a command (a loop that wakes late
/// and works before it sends): `floor_ns` plus a uniform 0..`spread_ns`.
#[derive(Debug, Clone, Copy)]
struct SendLateness {
    floor_ns: f64,
    spread_ns: f64,
}

impl SendLateness {
    /// Sent at the time its pose is for.
    const NONE: SendLateness = SendLateness { floor_ns: 0.0, spread_ns: 0.0 };
}

/// The controller: its period (one `seq` each), how late it sends, and its stamping.
#[derive(Debug, Clone, Copy)]
struct Sender {
    period_ns: u64,
    send_late: SendLateness,
    stamping: Stamping,
}

/// A run against a trajectory given as `t_s -> (position, quaternion xyzw)`.
fn run_with(
    config_file: &str,
    trajectory: &dyn Fn(f64) -> ([f64; 3], [f64; 4]),
    seconds: f64,
    jitter: Jitter,
    sender: Sender,
    rng: &mut Rng,
) -> Outcome {
    let config = Config::load(&repo_root().join(config_file)).expect("shipped config");
    let mut controller = Controller::new(&config);
    let period = config.control_loop().period_ns;
    let Sender { period_ns: command_period, send_late, stamping } = sender;
    let manipulator = config.manipulator();
    // Commands on their own grid, offset from the daemon's by a random phase.
    let t0 = 1_000 * MS;
    let c0 = t0 + uniform_ns(rng, 0.0, command_period as f64);
    let ticks = (seconds * 1e9 / period as f64) as u64;
    let commands = (seconds * 1e9 / command_period as f64) as u64;
    let mut sent: Vec<(PoseCommand, u64, u64)> = Vec::new(); // command, arrival, due time
    let mut stalled_until = 0;
    // The command at which the controller's loop was last held up, and until when (ns).
    let mut held_up = (0, 0);
    for j in 0..commands + 10 {
        if rng.next_f64() < jitter.skipped {
            continue;
        }
        if stalled_until > j {
            continue;
        }
        if rng.next_f64() < jitter.controller_stall {
            stalled_until = j + ((5.0 + rng.next_f64() * 20.0) * MS as f64 / command_period as f64) as u64;
        }
        let due = c0 + j * command_period;
        // Drawn alike for either stamping: both see the same hold-ups and arrivals.
        let mut send = due + (send_late.floor_ns + send_late.spread_ns * rng.next_f64()) as u64;
        if due >= held_up.1 && rng.next_f64() < jitter.controller_held_up {
            held_up = (j, due + uniform_ns(rng, 10e6, 30e6));
        }
        if due < held_up.1 {
            send = send.max(held_up.1 + (j - held_up.0) * 20_000);
        }
        let stamp = match stamping {
            Stamping::Exact => due,
            Stamping::SendTime => send,
        };
        let (position_m, orientation_xyzw) = trajectory(j as f64 * command_period as f64 * 1e-9);
        let r = rng.next_f64();
        let latency = if r < jitter.very_late {
            uniform_ns(rng, 1e6, 3e6)
        } else if r < jitter.very_late + jitter.late {
            uniform_ns(rng, 0.2e6, 1e6)
        } else {
            uniform_ns(rng, 20e3, 200e3)
        };
        let command = PoseCommand {
            seq: j + 1,
            stamp_ns: stamp,
            position_m,
            orientation_xyzw,
            ..PoseCommand::default()
        };
        // One publisher's samples arrive in order: a late one holds back those after it.
        let arrival = sent.last().map_or(0, |&(_, a, _)| a).max(send + latency);
        sent.push((command, arrival, due));
    }
    let mut delivered = 0u64; // newest seq handed over
    let mut arrived = false;
    let mut out =
        Outcome { checked: 0, max_m: 0.0, over_1e4: 0, motion_limited: 0, damped: 0, restarts_after_2_s: 0 };
    let mut k = 0;
    while k < ticks {
        let periods = if rng.next_f64() < jitter.daemon_stall {
            5 + (rng.next_f64() * 20.0) as u64
        } else if rng.next_f64() < jitter.daemon_late {
            2 + (rng.next_f64() < 0.5) as u64
        } else {
            1
        };
        k += periods;
        let nominal = t0 + k * period;
        let now = nominal + uniform_ns(rng, 10e3, 100e3);
        // Every command arrived since the last tick, oldest first (as the run loop drains them).
        let new: Vec<PoseCommand> =
            sent.iter().filter(|(c, a, _)| *a <= now && c.seq > delivered).map(|(c, _, _)| *c).collect();
        delivered = new.last().map_or(delivered, |c| c.seq);
        let d = controller.tick(
            &TickInput { commands: &new, nominal_ns: nominal, periods, ..TickInput::at(now) },
            &mut || true,
        );
        let after_2_s = |seq: u64| (seq - 1) * command_period >= 2_000 * MS;
        out.restarts_after_2_s += d
            .events
            .iter()
            .filter(|e| matches!(e, TickEvent::PathRestarted { seq, .. } if after_2_s(*seq)))
            .count() as u64;
        let sp = d.setpoint;
        if d.status == SetpointStatus::Damped {
            // Near the singularity the damped step leaves the path by design: a new transient.
            arrived = false;
            out.damped += 1;
        }
        if d.status != SetpointStatus::Tracking || sp.flags & JointSetpoint::FLAG_POSITION_LIMITED != 0 {
            continue;
        }
        let limited = sp.flags & JointSetpoint::FLAG_MOTION_LIMITED != 0;
        arrived |= !limited;
        if !arrived {
            continue;
        }
        out.motion_limited += u64::from(limited);
        // The setpoint answers the path at its path time (the nominal time less the delay, or
        // behind that while a stall is taken back).
        // The reference is the path the controller meant: its commands at their due times (the
        // stamps, unless it stamped its send time).
        let at = sp.path_time_ns;
        let Some(i) = sent.iter().rposition(|(_, _, due)| *due <= at) else { continue };
        if i + 1 >= sent.len() {
            continue;
        }
        let around: Vec<(PoseCommand, u64)> =
            sent[i.saturating_sub(2)..=i + 1].iter().map(|&(c, _, due)| (c, due)).collect();
        let reference = path_at(&around, at);
        let reached = manipulator.forward(&Joints::from(sp.positions));
        let error = (reached.position - reference.position).norm();
        out.checked += 1;
        out.max_m = out.max_m.max(error);
        out.over_1e4 += u64::from(error > 1e-4);
    }
    out
}

/// The shipped trajectories within the motion limits, with their configs.
const SHIPPED: [(&str, &str); 7] = [
    ("config/articulated-fts.toml", "config/trajectories/tour-articulated-fts.csv"),
    ("config/articulated-fts.toml", "config/trajectories/eq17-articulated-fts.csv"),
    ("config/articulated-l4-0.toml", "config/trajectories/eq17-articulated-l4-0.csv"),
    ("config/cartesian.toml", "config/trajectories/eq17-cartesian.csv"),
    ("config/cylindrical-1.toml", "config/trajectories/eq17-cylindrical-1.csv"),
    ("config/cylindrical-2.toml", "config/trajectories/eq17-cylindrical-2.csv"),
    ("config/spherical.toml", "config/trajectories/eq17-spherical.csv"),
];

#[test]
fn every_shipped_trajectory_is_tracked_within_0_1_mm_whatever_the_arrival_jitter() {
    let seed = seed();
    let loaded = LOADED;
    let mut failures = Vec::new();
    for (i, (config, trajectory)) in SHIPPED.into_iter().enumerate() {
        // Each trajectory its own stream, so that DUJD_ONLY replays one alone.
        let mut rng = Rng::stream(seed, i as u64);
        if std::env::var("DUJD_ONLY").is_ok_and(|o| !trajectory.contains(&o)) {
            continue;
        }
        let o = run(config, trajectory, 10.0, loaded, &mut rng);
        eprintln!("{trajectory}: {o:?}");
        assert!(o.checked > 5_000, "{trajectory}: too few setpoints checked: {o:?}");
        if o.max_m > 1e-4 {
            failures.push(format!("{trajectory}: {o:?}"));
        }
    }
    assert!(failures.is_empty(), "tracking error above 1e-4 m:\n{}", failures.join("\n"));
}

/// The pass through the elbow singularity is not within the limits: approaching it the IK
/// solution's joint accelerations exceed the configured ones (the generator lags, with or
/// without jitter), and in the middle the damped step leaves the path by design. Only a
/// regression bound here.
#[test]
fn the_singular_pass_stays_within_25_mm() {
    let seed = seed();
    let mut rng = Rng::new(seed);
    let jitter = LOADED;
    let o = run(
        "config/articulated-fts.toml",
        "config/trajectories/singular-articulated-fts.csv",
        10.0,
        jitter,
        &mut rng,
    );
    eprintln!("singular-articulated-fts: {o:?}");
    assert!(o.damped > 0, "the pass reaches the damped region: {o:?}");
    // Seen: 0.8-6.2 mm over 18 seeds here, 12.6 mm in a real run on a loaded machine.
    assert!(o.max_m < 0.025, "{o:?}");
}

/// A 10 cm circle in 3 s in the {B} x-y plane through `start`, its radius eased in over the
/// first second (a quintic: velocity and acceleration continuous), the orientation `xyzw` held.
fn circle(start: [f64; 3], xyzw: [f64; 4]) -> impl Fn(f64) -> ([f64; 3], [f64; 4]) {
    move |t: f64| {
        let u = t.clamp(0.0, 1.0);
        let r = 0.05 * u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
        let phase = 2.0 * std::f64::consts::PI * t / 3.0;
        ([start[0] + r * phase.cos() - r, start[1] + r * phase.sin(), start[2]], xyzw)
    }
}

/// [`circle`] around a posture of `config/articulated-fts.toml` inside the workspace, far from
/// the singularities.
fn circle_inside_the_workspace() -> impl Fn(f64) -> ([f64; 3], [f64; 4]) {
    let config = Config::load(&repo_root().join("config/articulated-fts.toml")).expect("shipped config");
    let start = config.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
    circle(start.position.into(), start.quaternion_xyzw())
}

/// A 20 s run of [`circle_inside_the_workspace`] on `config/articulated-fts.toml`, from a
/// controller with a period of `period_ns` that sends `send_late`, stamping the time each pose
/// is for, and from the same one stamping its send time, under the same sends and arrivals
/// (`run_with` draws alike for both): both outcomes, printed under `label`.
fn exact_and_by_send_time(
    label: &str,
    jitter: Jitter,
    period_ns: u64,
    send_late: SendLateness,
    seed: u64,
) -> [Outcome; 2] {
    let path = circle_inside_the_workspace();
    [Stamping::Exact, Stamping::SendTime].map(|stamping| {
        let mut rng = Rng::stream(seed, 7);
        let sender = Sender { period_ns, send_late, stamping };
        let o = run_with("config/articulated-fts.toml", &path, 20.0, jitter, sender, &mut rng);
        eprintln!("{label}, {stamping:?}: {o:?}, {:.2} % motion-limited", 100.0 * o.motion_limited_share());
        assert!(o.checked > 15_000, "{label}, {stamping:?}: {o:?}");
        o
    })
}

/// Stamped by send time, at most a point more of the setpoints motion-limited than stamped
/// exactly, and the FK error at most a quarter more, plus 20 µm.
fn assert_tracked_as_well(exact: &Outcome, send: &Outcome) {
    let (a, b) = (exact.motion_limited_share(), send.motion_limited_share());
    assert!(b <= a + 0.01, "{:.2} % motion-limited, against {:.2} %", 100.0 * b, 100.0 * a);
    let (a, b) = (exact.max_m, send.max_m);
    assert!(b <= 1.25 * a + 20e-6, "{:.1} µm, against {:.1} µm", b * 1e6, a * 1e6);
}

/// A controller on an exact 1 ms grid that stamps each pose with its send time, 0–2 ms after the
/// time the pose is for (a Python loop's wake-up and work), tracks as well as one stamping the
/// time itself: the daemon estimates its grid (module `command_clock`).
#[test]
fn send_time_stamps_that_jitter_by_two_ms_track_as_well_as_stamps_on_the_grid() {
    // The daemon as loaded as ever; the controller late and skipping as ever, but not
    // stalling (a controller stall costs both stampings the same, see the test above).
    let jitter = Jitter { controller_stall: 0.0, ..LOADED };
    let send_late = SendLateness { floor_ns: 0.0, spread_ns: 2e6 };
    for o in exact_and_by_send_time("circle", jitter, MS, send_late, seed()) {
        let share = o.motion_limited_share();
        assert!(share <= 0.05, "{:.2} % of the tracking setpoints motion-limited: {o:?}", 100.0 * share);
        assert!(o.max_m <= 50e-6, "FK error up to {:.1} µm: {o:?}", o.max_m * 1e6);
    }
}

/// The same controllers on a loaded host: at one period in 500 the loop is held up for 10–30 ms
/// and then sends the poses due meanwhile back to back. Stamped with their send times, the
/// commands of each backlog lie 20 µs apart; the daemon keeps the grid through it (module
/// `command_clock`), so they track as well as commands stamped with the times they are for.
#[test]
fn send_time_stamps_of_a_loop_held_up_now_and_then_track_as_well_as_stamps_on_the_grid() {
    let jitter = Jitter { controller_stall: 0.0, controller_held_up: 0.002, ..LOADED };
    let send_late = SendLateness { floor_ns: 0.0, spread_ns: 2e6 };
    let [exact, send] = exact_and_by_send_time("circle held up", jitter, MS, send_late, seed());
    // Each backlog arrives up to 30 ms late, beyond the 2 ms delay: the path is extrapolated
    // meanwhile and the delay grows, for both alike (over 15 seeds, stamped exactly: 2.2-4.9 %
    // motion-limited, up to 30-149 µm; by send time within 0.34 points and 1.3 % of that.
    // Before, by send time: 56 %, 6.8 mm: the grid was dropped at each backlog).
    assert_tracked_as_well(&exact, &send);
}

/// A 200 Hz Python loop that stamps its send time, 0.1 ms after each pose's time give or take
/// 30 µs, held up as above once a second or so. Its stamps' accelerations hardly differ from its
/// grid's (the circle's own swamps them; their jerk does not), and its backlog's tail lies within
/// a period of the grid: the clock judged on accelerations fell back to the stamps now and then,
/// and took the grid over from a stamp there, placing the commands after it ahead of the clock
/// (each one restarted the path: 3-5 of them after the first 2 s, in 3 runs of 8). A real
/// process: `test_a_200_hz_python_loop_...` in `tests/python/test_roundtrip.py`.
#[test]
fn a_200_hz_loop_whose_send_times_jitter_by_tens_of_us_tracks_as_well_as_stamps_on_the_grid() {
    let jitter = Jitter { controller_stall: 0.0, controller_held_up: 0.005, ..LOADED };
    let send_late = SendLateness { floor_ns: 0.1e6, spread_ns: 0.03e6 };
    let outcomes = exact_and_by_send_time("circle at 200 Hz, held up", jitter, 5 * MS, send_late, seed());
    for o in &outcomes {
        // From its 256th command on, once its grid is used: before that its stamps are followed,
        // and a backlog sent 20 µs apart is a jump.
        assert_eq!(o.restarts_after_2_s, 0, "{o:?}");
    }
    assert_tracked_as_well(&outcomes[0], &outcomes[1]);
}
