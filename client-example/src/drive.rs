//! A simulated drive: `duj-client` playing the robot for a daemon that starts from the measured
//! joint state (`loop.start-from = "state"`).
//!
//! Every period it publishes a [`JointState`] on `joint_state`: the start posture until the
//! daemon's first setpoint arrives, then the positions and velocities of the setpoints it
//! received, each applied `lag` after it was published (an ideal servo behind a transport
//! delay). It keeps the last posture when the setpoints stop, as a stopped arm does, so a
//! daemon killed and started again finds the arm where it left it. It runs standalone
//! (`duj-client drive`) or beside another pattern on its own thread (`--simulate-drive`).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context as _;
use messages::clock::monotonic_now_ns;
use messages::ports::{DrivePorts, PortConfig};
use messages::JointState;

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
}

/// What a drive run did.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct DriveStats {
    /// Joint states published.
    pub states_published: u64,
    /// Setpoints received.
    pub setpoints_received: u64,
    /// Publish or receive errors.
    pub port_errors: u64,
    /// The last posture published (rad / m).
    pub last_positions: [f64; 6],
}

/// Runs the drive until `stop` is set or `until_ns` (monotonic) passes.
pub fn run(ports: &mut DrivePorts, cfg: &DriveConfig, stop: &AtomicBool, until_ns: Option<u64>) -> DriveStats {
    let mut stats = DriveStats { last_positions: cfg.start, ..DriveStats::default() };
    let mut pending: VecDeque<(u64, [f64; 6], [f64; 6])> = VecDeque::new();
    let mut positions = cfg.start;
    let mut velocities = [0.0; 6];
    let mut next = monotonic_now_ns();
    let mut seq = 0;
    while !stop.load(Ordering::Relaxed) && until_ns.is_none_or(|u| next < u) {
        let received = ports.receive_setpoints(|s| {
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
            Ok(()) => stats.states_published += 1,
            Err(_) => stats.port_errors += 1,
        }
        stats.last_positions = positions;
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
    DrivePorts::open(io).context("opening the simulated drive's ports (is another drive publishing joint_state?)")
}

/// Runs the drive on its own thread beside another pattern, until `stop` is set.
pub fn spawn(
    io: PortConfig,
    cfg: DriveConfig,
    stop: &'static AtomicBool,
) -> anyhow::Result<std::thread::JoinHandle<DriveStats>> {
    let mut ports = open(&io)?;
    std::thread::Builder::new()
        .name("drive".into())
        .spawn(move || run(&mut ports, &cfg, stop, None))
        .context("starting the simulated drive's thread")
}
