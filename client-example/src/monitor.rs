//! `duj-client monitor`: a supervisor's view of one or more arms, publishing nothing.
//!
//! For each arm (`--arm NAME`, repeatable, or with `--discover` every arm whose status service
//! it finds under the prefix, [`list_arms`], rescanned once a second) it opens [`MonitorPorts`] (setpoint and status
//! subscribers only, so it never takes a controller's or a drive's slot) on the local services,
//! or with `--remote` on the remote copies a tunnel brings from the arm's host. Once a second
//! it prints one line per arm: setpoints received in that second, setpoints lost (sequence
//! gaps), the daemon's deadline misses (`LoopStatus.deadline_misses`, total and in the last
//! second), its status and |det J| of the newest setpoint, and its loop rate and tick p99 from
//! `LoopStatus`. The final report (`--json`: one JSON object on stdout) sums each arm up.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context as _;
use messages::clock::monotonic_now_ns;
use messages::ports::{list_arms, MonitorPorts, PortConfig};
use messages::{JointSetpoint, LoopStatus, ServiceNames, SetpointStatus};
use serde::Serialize;

/// One arm watched.
#[derive(Debug)]
struct Arm {
    name: String,
    ports: MonitorPorts,
    stats: ArmStats,
    /// Setpoints in the current second.
    window_setpoints: u64,
    /// Misses at the start of the current second.
    window_misses: Option<u64>,
    last_seq: Option<u64>,
    last_setpoint: Option<JointSetpoint>,
    last_status: Option<LoopStatus>,
}

/// The summary of one arm, as the final report prints it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ArmStats {
    /// The manipulator name.
    pub name: String,
    /// The setpoint service watched.
    pub setpoint_service: String,
    /// Setpoints received.
    pub setpoints: u64,
    /// Setpoints lost: gaps in `seq` (a daemon restart's reset of `seq` excluded).
    pub lost: u64,
    /// `LoopStatus` messages received.
    pub statuses: u64,
    /// The newest `LoopStatus.deadline_misses`.
    pub deadline_misses: Option<u64>,
    /// The newest `LoopStatus.rate_hz`.
    pub rate_hz: Option<u32>,
    /// The newest setpoint's status.
    pub last_status: Option<String>,
    /// The newest setpoint's det J.
    pub last_det_j: Option<f64>,
    /// Per-second lines printed for this arm.
    pub lines: u64,
}

/// Which arms to watch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Arms {
    /// These names.
    Named(Vec<String>),
    /// Every arm [`list_arms`] finds, rescanned once a second.
    Discover,
}

/// Watches `arms` for `duration_s` (or until `stop`); returns each arm's summary (empty if
/// discovery found none).
pub fn run(
    io: &PortConfig,
    prefix: &str,
    arms: &Arms,
    duration_s: f64,
    live: bool,
    stop: &AtomicBool,
) -> anyhow::Result<Vec<ArmStats>> {
    let mut watched = Vec::new();
    let watch = |names: &[String], watched: &mut Vec<Arm>| -> anyhow::Result<()> {
        for name in names {
            if !watched.iter().any(|a: &Arm| &a.name == name) {
                watched.push(Arm::open(io, prefix, name, live)?);
            }
        }
        Ok(())
    };
    let discover = || -> anyhow::Result<Vec<String>> {
        list_arms(io.iceoryx_prefix.as_deref(), prefix, io.remote)
            .with_context(|| format!("listing the arms under {prefix:?}"))
    };
    match arms {
        Arms::Named(names) => watch(names, &mut watched)?,
        Arms::Discover => watch(&discover()?, &mut watched)?,
    }
    let start = monotonic_now_ns();
    let end = start + (duration_s * 1e9) as u64;
    let mut next_line = start + 1_000_000_000;
    while !stop.load(Ordering::Relaxed) {
        let now = monotonic_now_ns();
        if now >= end {
            break;
        }
        for arm in &mut watched {
            arm.drain();
        }
        if now >= next_line {
            next_line += 1_000_000_000;
            for arm in &mut watched {
                let line = arm.second_line();
                if live {
                    eprintln!("{line}");
                }
            }
            if *arms == Arms::Discover {
                watch(&discover()?, &mut watched)?;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(watched.into_iter().map(|a| a.stats).collect())
}

impl Arm {
    fn open(io: &PortConfig, prefix: &str, name: &str, live: bool) -> anyhow::Result<Self> {
        let names = ServiceNames::new(prefix, name)
            .with_context(|| format!("building service names from prefix {prefix:?} and arm {name:?}"))?;
        let cfg = PortConfig { service_names: names, node_name: format!("duj-monitor-{name}"), ..io.clone() };
        let ports =
            MonitorPorts::open(&cfg).with_context(|| format!("opening the services of arm {name:?}"))?;
        if live {
            eprintln!("duj-client: monitoring {} ({})", name, ports.names().setpoint);
        }
        let stats = ArmStats {
            name: name.to_owned(),
            setpoint_service: ports.names().setpoint.clone(),
            ..ArmStats::default()
        };
        Ok(Self {
            name: name.to_owned(),
            ports,
            stats,
            window_setpoints: 0,
            window_misses: None,
            last_seq: None,
            last_setpoint: None,
            last_status: None,
        })
    }

    fn drain(&mut self) {
        let (mut n, mut lost, mut last_seq, mut last) = (0u64, 0u64, self.last_seq, None);
        let _ = self.ports.receive_setpoints(|sp| {
            n += 1;
            if let Some(prev) = last_seq {
                // A smaller seq is a restarted daemon (it counts from 1 again): no loss.
                if sp.seq > prev + 1 {
                    lost += sp.seq - prev - 1;
                }
            }
            last_seq = Some(sp.seq);
            last = Some(*sp);
        });
        self.last_seq = last_seq;
        if last.is_some() {
            self.last_setpoint = last;
        }
        self.window_setpoints += n;
        self.stats.setpoints += n;
        self.stats.lost += lost;
        if let Ok(Some(status)) = self.ports.latest_status() {
            self.stats.statuses += 1;
            self.stats.deadline_misses = Some(status.deadline_misses);
            self.stats.rate_hz = Some(status.rate_hz);
            if self.window_misses.is_none() {
                self.window_misses = Some(status.deadline_misses);
            }
            self.last_status = Some(status);
        }
    }

    /// The line for the second that ended; starts the next one.
    fn second_line(&mut self) -> String {
        self.stats.lines += 1;
        let status = self.last_setpoint.map_or_else(
            || "no setpoint".to_owned(),
            |sp| {
                SetpointStatus::from_u32(sp.status)
                    .map_or_else(|| format!("code {}", sp.status), |s| s.as_str().to_owned())
            },
        );
        let det_j = self.last_setpoint.map(|sp| sp.det_j);
        self.stats.last_status = self.last_setpoint.map(|_| status.clone());
        self.stats.last_det_j = det_j;
        let misses = self.last_status.map(|s| s.deadline_misses);
        let new_misses = misses.zip(self.window_misses).map_or(0, |(now, then)| now.saturating_sub(then));
        self.window_misses = misses;
        let (rate, tick_p99) = self.last_status.map_or((String::from("-"), String::from("-")), |s| {
            (s.rate_hz.to_string(), format!("{:.1}", s.tick_duration_ns[LoopStatus::P99] as f64 / 1e3))
        });
        let line = format!(
            "arm {}: {} setpoints/s, lost {}, misses {} (+{}), status {}, det J {}, loop {} Hz, tick p99 {} µs",
            self.name,
            self.window_setpoints,
            self.stats.lost,
            misses.map_or_else(|| "-".to_owned(), |m| m.to_string()),
            new_misses,
            status,
            det_j.map_or_else(|| "-".to_owned(), |d| format!("{d:.3e}")),
            rate,
            tick_p99
        );
        self.window_setpoints = 0;
        line
    }
}
