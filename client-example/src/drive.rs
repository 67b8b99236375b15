//! A simulated drive: `duj-client` playing the robot for a daemon that starts from the measured
//! joint state (`loop.start-from = "state"`).
//!
//! Every period it publishes a [`JointState`] on `joint_state`: the start posture until the
//! daemon's first setpoint arrives, then the positions and velocities of the setpoints it
//! received, each applied `lag` after it was published (an ideal servo behind a transport
//! delay). It keeps the last posture when the setpoints stop, as a stopped arm does, so a
//! daemon killed and started again finds the arm where it left it. It runs standalone
//! (`duj-client drive`) or beside another pattern on its own thread (`--simulate-drive`).
//!
//! As a drive would, it checks what it is sent: the stream's velocity, acceleration and jerk
//! by finite differences against the configured limits ([`StreamCheck`], reset when a new
//! daemon starts numbering from 1), in two views: at the setpoints' stamps (`motion`), and one
//! setpoint per cycle as a drive in cyclic position mode takes them, whatever the time between
//! their arrivals (`motion_per_cycle`: setpoint `seq` n at n periods; a lost setpoint is a
//! missing sample); and, at each daemon start, how far the first setpoint is from the state the
//! drive was reporting (a drive rejects a first point that is not where it stands).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context as _;
use messages::clock::monotonic_now_ns;
use messages::ports::{DrivePorts, PortConfig};
use messages::{JointSetpoint, JointState, SetpointStatus};

use dujd_otg::{StreamCheck, StreamReport};

/// Received setpoints waiting for their lag to pass; beyond this many the oldest are applied
/// at once (a lag longer than the buffer at the daemon's rate is cut short).
const MAX_PENDING: usize = 100_000;

/// How the drive behaves.
#[derive(Debug, Clone, Copy)]
pub struct DriveConfig {
    /// State publishing period, ns (the daemon's period).
    pub period_ns: u64,
    /// Time from a setpoint's publication to the state reporting it, ns.
    pub lag_ns: u64,
    /// The posture before any setpoint (rad / m).
    pub start: [f64; 6],
    /// Per joint, the limits the stream is checked against (motion and position).
    pub limits: [dujd_otg::JointLimits; 6],
}

/// What a drive run did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DriveStats {
    /// Joint states published.
    pub states_published: u64,
    /// Setpoints received.
    pub setpoints_received: u64,
    /// Publish or receive errors.
    pub port_errors: u64,
    /// The last posture published (rad / m).
    pub last_positions: [f64; 6],
    /// Daemon starts seen (a setpoint stream beginning at seq 1, or going backwards).
    pub daemon_starts: u64,
    /// Per daemon start, the largest |first setpoint − the state reported then| over the
    /// joints, rad or m.
    pub first_setpoint_errors: Vec<f64>,
    /// Per daemon start, the state reported when its first setpoint arrived (rad / m).
    pub start_positions: Vec<[f64; 6]>,
    /// The last setpoint's status (`null`: none received).
    pub last_status: Option<String>,
    /// Whether the last setpoint's velocities and accelerations were all 0.
    pub last_at_rest: bool,
    /// Setpoints of a controlled stop (`FLAG_STOPPING`), by status (`"shutting-down"`, ...).
    pub stopping_by_status: std::collections::BTreeMap<String, u64>,
    /// The setpoint stream against the limits, differenced at its stamps.
    pub motion: StreamReport,
    /// The same, one setpoint per cycle (`seq` × the period), as a cyclic drive takes it.
    pub motion_per_cycle: StreamReport,
}

/// Runs the drive until `stop` is set or `until_ns` (monotonic) passes.
pub fn run(
    ports: &mut DrivePorts,
    cfg: &DriveConfig,
    stop: &AtomicBool,
    until_ns: Option<u64>,
) -> DriveStats {
    let mut check = StreamCheck::new(&cfg.limits);
    let mut per_cycle = StreamCheck::new(&cfg.limits);
    let mut stats = run_nothing(cfg);
    let mut last_seq = 0;
    let mut pending: VecDeque<(u64, [f64; 6], [f64; 6])> = VecDeque::new();
    let mut positions = cfg.start;
    let mut velocities = [0.0; 6];
    let mut next = monotonic_now_ns();
    let mut seq = 0;
    while !stop.load(Ordering::Relaxed) && until_ns.is_none_or(|u| next < u) {
        let reported = positions;
        let received = ports.receive_setpoints(|s| {
            if s.seq <= last_seq || last_seq == 0 {
                stats.daemon_starts += 1;
                check.reset();
                per_cycle.reset();
                let error = (0..6).map(|i| (s.positions[i] - reported[i]).abs()).fold(0.0, f64::max);
                stats.first_setpoint_errors.push(error);
                stats.start_positions.push(reported);
                // The new daemon's stream replaces what the old one had sent.
                pending.clear();
            }
            last_seq = s.seq;
            check.push(s.stamp_ns, s.positions);
            per_cycle.push(s.seq.saturating_mul(cfg.period_ns), s.positions);
            let status = SetpointStatus::from_u32(s.status)
                .map_or_else(|| format!("unknown-{}", s.status), |x| x.as_str().to_owned());
            if s.flags & JointSetpoint::FLAG_STOPPING != 0 {
                *stats.stopping_by_status.entry(status.clone()).or_default() += 1;
            }
            stats.last_status = Some(status);
            stats.last_at_rest = s.velocities.iter().chain(&s.accelerations).all(|v| *v == 0.0);
            if pending.len() == MAX_PENDING {
                pending.pop_front();
            }
            pending.push_back((s.published_ns, s.positions, s.velocities));
            stats.setpoints_received += 1;
        });
        if received.is_err() {
            stats.port_errors += 1;
        }
        let now = monotonic_now_ns();
        while let Some((published, p, v)) = pending.front().copied() {
            if published.saturating_add(cfg.lag_ns) > now {
                break;
            }
            pending.pop_front();
            positions = p;
            velocities = v;
        }
        if pending.is_empty() && stats.setpoints_received > 0 && now > next + 10 * cfg.period_ns {
            // No setpoints for a while: the arm has stopped where it is.
            velocities = [0.0; 6];
        }
        seq += 1;
        let state = JointState {
            seq,
            stamp_ns: now,
            positions,
            velocities,
            valid: JointState::VALID_POSITIONS | JointState::VALID_VELOCITIES,
            ..JointState::default()
        };
        match ports.publish_state(&state) {
            Ok(_) => stats.states_published += 1,
            Err(_) => stats.port_errors += 1,
        }
        stats.last_positions = positions;
        stats.motion = check.report();
        stats.motion_per_cycle = per_cycle.report();
        next += cfg.period_ns;
        let now = monotonic_now_ns();
        if next > now {
            std::thread::sleep(Duration::from_nanos(next - now));
        } else {
            // Late: the next state goes out now, no burst to catch up.
            next = now;
        }
    }
    stats
}

/// Opens the drive's ports (the `joint_state` publisher: one drive per daemon).
pub fn open(io: &PortConfig) -> anyhow::Result<DrivePorts> {
    DrivePorts::open(io)
        .context("opening the simulated drive's ports (is another drive publishing joint_state?)")
}

/// Runs the drive on its own thread beside another pattern, until `stop` is set. The ports are
/// opened on that thread (iceoryx2 ports stay on the thread that made them); an open error is
/// returned here.
pub fn spawn(
    io: PortConfig,
    cfg: DriveConfig,
    stop: &'static AtomicBool,
) -> anyhow::Result<std::thread::JoinHandle<DriveStats>> {
    let (opened, result) = std::sync::mpsc::channel();
    let thread = std::thread::Builder::new()
        .name("drive".into())
        .spawn(move || match open(&io) {
            Ok(mut ports) => {
                let _ = opened.send(Ok(()));
                run(&mut ports, &cfg, stop, None)
            }
            Err(e) => {
                let stats = run_nothing(&cfg);
                let _ = opened.send(Err(e));
                stats
            }
        })
        .context("starting the simulated drive's thread")?;
    match result.recv() {
        Ok(Ok(())) => Ok(thread),
        Ok(Err(e)) => Err(e),
        Err(_) => anyhow::bail!("the simulated drive's thread ended before opening its ports"),
    }
}

/// The stats of a drive that has not run (yet): the start of every run, and what a drive whose
/// ports did not open reports.
fn run_nothing(cfg: &DriveConfig) -> DriveStats {
    DriveStats {
        states_published: 0,
        setpoints_received: 0,
        port_errors: 0,
        last_positions: cfg.start,
        daemon_starts: 0,
        first_setpoint_errors: Vec::new(),
        start_positions: Vec::new(),
        last_status: None,
        last_at_rest: false,
        stopping_by_status: std::collections::BTreeMap::new(),
        motion: StreamCheck::new(&cfg.limits).report(),
        motion_per_cycle: StreamCheck::new(&cfg.limits).report(),
    }
}
