//! The final report (printed as text, or as one JSON object with `--json`) and the live line.
//!
//! The JSON keys are what the end-to-end tests read; units are in the key names (`_m`, `_us`,
//! `_ms`, `_s`). Values that do not exist yet (no FK-checked setpoint, no latency sample) are
//! `null` rather than a made-up number.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use messages::{LoopStatus, TeleopCounters};
use serde::Serialize;

use crate::checker::Window;

/// Status name → count.
pub type StatusCounts = BTreeMap<String, u64>;

/// Everything about one run.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// `hold`, `circle` or `line`.
    pub pattern: String,
    /// The config file read.
    pub config: String,
    /// The command service.
    pub command_service: String,
    /// The setpoint service.
    pub setpoint_service: String,
    /// Command rate asked for, Hz.
    pub rate_hz: f64,
    /// Time the pattern ran, s (from the first setpoint to the end of publishing).
    pub duration_s: f64,
    /// Publishing deadlines missed because the client itself ran late (skipped, not sent late).
    pub publish_deadlines_skipped: u64,
    /// Commands not sent because of `--pause-after`/`--pause-for`.
    pub paused_commands: u64,
    /// Receive or publish calls that failed (each retried on the next iteration).
    pub port_errors: u64,
    /// Whether the run ended early on SIGINT/SIGTERM.
    pub interrupted: bool,
    /// The checks.
    #[serde(flatten)]
    pub check: CheckReport,
    /// The daemon's last loop status, if one arrived.
    pub loop_status: Option<LoopStatusReport>,
    /// The simulated drive (`--simulate-drive`), if one ran.
    pub drive: Option<crate::drive::DriveStats>,
}

/// What the checker found.
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    /// Commands published (good and spoiled).
    pub commands_sent: u64,
    /// Setpoint sequence.
    pub setpoints: SetpointCounts,
    /// Setpoints per status.
    pub statuses: StatusCounts,
    /// Runs of equal status, in order: `[name, count]`.
    pub timeline: Vec<(String, u64)>,
    /// Status changes after the timeline filled up.
    pub timeline_changes_dropped: u64,
    /// Status of the last setpoint received.
    pub last_status: Option<String>,
    /// Forward-kinematics check.
    pub fk: FkReport,
    /// End-to-end latency.
    pub latency: LatencyReport,
    /// Joint steps against the velocity limits.
    pub joint_steps: StepReport,
    /// Jacobian determinant.
    pub det_j: DetReport,
    /// Answers to injected faults, per kind.
    pub faults: Vec<FaultReport>,
    /// Velocity, acceleration and jerk of the setpoint stream by finite differences at the
    /// stamps, against the configured limits, and the position limits.
    pub motion: dujd_otg::StreamReport,
}

/// Setpoint sequence numbers.
#[derive(Debug, Clone, Serialize)]
pub struct SetpointCounts {
    /// Setpoints received.
    pub received: u64,
    /// Setpoints missing from the sequence (gaps in `seq`).
    pub lost: u64,
    /// Of `lost`: setpoints lost while the client drained late (the setpoint after the gap was
    /// already half the subscriber buffer's depth old on arrival): the client's scheduling, not
    /// the daemon's (see [`crate::checker`]).
    pub lost_late_drain: u64,
    /// Times the daemon restarted: `seq` went backwards, or (soak) another process took the
    /// setpoint publisher.
    pub daemon_restarts: u64,
    /// Ticks' worth of time without setpoints across restarts (not counted as lost).
    pub restart_gap_ticks: u64,
    /// The restarts, in order (the first [`crate::checker::MAX_RESTART_EVENTS`]).
    pub restarts: Vec<RestartReport>,
    /// Receive gaps of at least 100 ms (restarts included): times the daemon went silent.
    pub silences: u64,
    /// `seq` of the first setpoint received.
    pub first_seq: Option<u64>,
    /// `seq` of the last setpoint received.
    pub last_seq: Option<u64>,
    /// Setpoints with a NaN or infinite joint (a daemon bug).
    pub non_finite_joints: u64,
    /// Longest time between two received setpoints, ms.
    pub max_receive_gap_ms: f64,
}

/// One daemon restart seen in the setpoint stream.
#[derive(Debug, Clone, Serialize)]
pub struct RestartReport {
    /// When the new daemon's first setpoint arrived, s after the first setpoint of the run.
    pub at_s: f64,
    /// `seq` of the old daemon's last setpoint.
    pub last_seq_before: u64,
    /// `seq` of the new daemon's first setpoint received.
    pub first_seq_after: u64,
    /// Ticks' worth of time between the two without a setpoint.
    pub gap_ticks: u64,
    /// The time between the two setpoints' stamps, ms.
    pub gap_ms: f64,
}

/// FK error of the setpoints that claim to solve their command (tracking, not clamped).
#[derive(Debug, Clone, Serialize)]
pub struct FkReport {
    /// The solver's ε from the config, m.
    pub eps_m: f64,
    /// Setpoints checked.
    pub checked: u64,
    /// Checked setpoints whose FK position error exceeds ε.
    pub over_eps: u64,
    /// Tracking setpoints answering a command this client did not send (or no longer remembers).
    pub unmatched_tracking: u64,
    /// Median FK position error, m.
    pub p50_m: Option<f64>,
    /// 99th percentile, m.
    pub p99_m: Option<f64>,
    /// Largest, m (exact; the percentiles come from a histogram with 3 significant digits).
    pub max_m: Option<f64>,
    /// Largest orientation error (sin of the angle).
    pub orientation_max: f64,
    /// Tracking setpoints flagged motion-limited: the trajectory generator had not arrived on
    /// the IK solution (a start transient, a jump, a command beyond the limits); not checked.
    pub motion_limited: u64,
    /// When the last motion-limited tracking setpoint arrived, s after the first setpoint
    /// (`null`: none): on a stream within the limits, the end of the start transient.
    pub motion_limited_last_s: Option<f64>,
    /// When the first tracking setpoint that solved its command arrived, s after the first
    /// setpoint (`null`: never): the end of the start transient.
    pub arrived_s: Option<f64>,
    /// Tracking setpoints FK-checked from then on, motion-limited ones included (the tracking
    /// error of a stream within the limits).
    pub after_arrival_checked: u64,
    /// Their largest FK position error, m (`null`: none).
    pub after_arrival_max_m: Option<f64>,
}

/// Receive time − command stamp, for the first setpoint answering each command.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyReport {
    /// Commands measured.
    pub samples: u64,
    /// Median, µs.
    pub p50_us: Option<f64>,
    /// 99th percentile, µs.
    pub p99_us: Option<f64>,
    /// Largest, µs.
    pub max_us: Option<f64>,
}

/// Joint steps between consecutive setpoints.
#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    /// Pairs of consecutive setpoints checked.
    pub checked: u64,
    /// Pairs where a joint moved more than its limit × period (+1e-9).
    pub violations: u64,
    /// Largest step / limit over all joints (1.0 = at the limit).
    pub max_ratio: f64,
    /// Largest step per joint, rad or m.
    pub max_step: [f64; 6],
    /// The limit per tick per joint, rad or m (`null` = unlimited).
    pub limit_per_tick: [Option<f64>; 6],
}

/// |det J| of the setpoints.
#[derive(Debug, Clone, Serialize)]
pub struct DetReport {
    /// The config's `singularity.det-threshold`.
    pub threshold: f64,
    /// Smallest |det_j| reported by the daemon.
    pub min_abs_reported: Option<f64>,
    /// Smallest |det J| recomputed from the setpoint joints.
    pub min_abs_computed: Option<f64>,
    /// Setpoints whose reported |det_j| is below the threshold.
    pub below_threshold: u64,
}

/// Answers to one kind of injected fault.
#[derive(Debug, Clone, Serialize)]
pub struct FaultReport {
    /// The fault kind.
    pub kind: String,
    /// Spoiled commands sent.
    pub sent: u64,
    /// Setpoints answering them, per status.
    pub answered: StatusCounts,
}

/// The daemon's [`LoopStatus`], in report form.
#[derive(Debug, Clone, Serialize)]
pub struct LoopStatusReport {
    /// The loop's counters (flattened: they are `loop_status`'s own keys).
    #[serde(flatten)]
    pub counters: LoopCounters,
    /// Wake-up lateness p99 over the last window, µs.
    pub wake_lateness_p99_us: f64,
    /// Tick duration p99 over the last window, µs.
    pub tick_duration_p99_us: f64,
}

/// The counters of a daemon's [`LoopStatus`] that a report states (the soak sums them over
/// daemon processes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LoopCounters {
    /// Ticks run.
    pub ticks: u64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Skipped periods.
    pub skipped_periods: u64,
    /// Commands rejected.
    pub rejected_commands: u64,
    /// Commands unreachable.
    pub unreachable_commands: u64,
    /// Ticks held stale.
    pub stale_ticks: u64,
    /// Failed port operations of the daemon's loop (command receives, setpoint and status sends).
    pub port_errors: u64,
    /// The twist and jog counters (v5), flattened: their own names in the report.
    #[serde(flatten)]
    pub teleop: TeleopCounters,
}

impl LoopCounters {
    /// The counters of one status message.
    pub fn of(s: &LoopStatus) -> Self {
        Self {
            ticks: s.ticks,
            deadline_misses: s.deadline_misses,
            skipped_periods: s.skipped_periods,
            rejected_commands: s.rejected_commands,
            unreachable_commands: s.unreachable_commands,
            stale_ticks: s.stale_ticks,
            port_errors: s.command_receive_errors + s.setpoint_send_errors + s.status_send_errors,
            teleop: s.teleop,
        }
    }

    /// The twist and jog counters in a line.
    pub fn teleop_text(&self) -> String {
        format!(
            "kind switches={} refused by kind={} guard decelerating={} guard halting={} guard stops={} \
             speed limited={} receive errors={}",
            self.teleop.kind_switches,
            self.teleop.kind_refused_commands,
            self.teleop.guard_decelerate_ticks,
            self.teleop.guard_halt_ticks,
            self.teleop.guard_stops,
            self.teleop.speed_limited_ticks,
            self.teleop.velocity_receive_errors
        )
    }

    /// Whether any twist or jog counter is nonzero.
    pub fn had_teleop(&self) -> bool {
        self.teleop.any()
    }

    /// The sum of two processes' counters.
    pub fn plus(self, o: Self) -> Self {
        Self {
            ticks: self.ticks + o.ticks,
            deadline_misses: self.deadline_misses + o.deadline_misses,
            skipped_periods: self.skipped_periods + o.skipped_periods,
            rejected_commands: self.rejected_commands + o.rejected_commands,
            unreachable_commands: self.unreachable_commands + o.unreachable_commands,
            stale_ticks: self.stale_ticks + o.stale_ticks,
            port_errors: self.port_errors + o.port_errors,
            teleop: self.teleop.zip_with(o.teleop, u64::saturating_add),
        }
    }
}

impl From<&LoopStatus> for LoopStatusReport {
    fn from(s: &LoopStatus) -> Self {
        Self {
            counters: LoopCounters::of(s),
            wake_lateness_p99_us: s.wake_lateness_ns[LoopStatus::P99] as f64 * 1e-3,
            tick_duration_p99_us: s.tick_duration_ns[LoopStatus::P99] as f64 * 1e-3,
        }
    }
}

fn metres(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_owned(), |v| format!("{v:.2e} m"))
}

fn micros(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_owned(), |v| format!("{v:.0} µs"))
}

/// `p50=… p99=… max=…`, each value written by `unit`.
fn quantiles(unit: fn(Option<f64>) -> String, [p50, p99, max]: [Option<f64>; 3]) -> String {
    format!("p50={} p99={} max={}", unit(p50), unit(p99), unit(max))
}

fn statuses(counts: &StatusCounts) -> String {
    if counts.is_empty() {
        return "-".to_owned();
    }
    counts.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
}

/// The line printed once a second: totals so far, and the last second's FK error and statuses.
pub fn live_line(elapsed_s: f64, tracked_total: u64, lost_total: u64, window: &Window) -> String {
    format!(
        "t={elapsed_s:5.1}s tracked={tracked_total} lost={lost_total} | last 1 s: setpoints={} fk_err p50={} max={} | {}",
        window.setpoints,
        metres(window.fk_quantile_m(0.5)),
        metres(window.fk_max_m()),
        statuses(&window.status_counts()),
    )
}

impl Report {
    /// The human-readable report.
    pub fn to_text(&self) -> String {
        let c = &self.check;
        let mut s = String::new();
        // Writing to a String cannot fail.
        let _ = writeln!(
            s,
            "duj-client {} on {} ({}): {:.1} s at {} Hz{}",
            self.pattern,
            self.command_service,
            self.config,
            self.duration_s,
            self.rate_hz,
            if self.interrupted { ", interrupted" } else { "" }
        );
        let _ = writeln!(
            s,
            "  commands    sent={} paused={} deadlines skipped={} port errors={}",
            c.commands_sent, self.paused_commands, self.publish_deadlines_skipped, self.port_errors
        );
        let sp = &c.setpoints;
        let _ = writeln!(
            s,
            "  setpoints   received={} lost={}{} daemon restarts={}{} max gap={:.1} ms{}",
            sp.received,
            sp.lost,
            if sp.lost > 0 {
                format!(" ({} while the client drained late)", sp.lost_late_drain)
            } else {
                String::new()
            },
            sp.daemon_restarts,
            if sp.daemon_restarts > 0 {
                format!(" (restart gap={} ticks)", sp.restart_gap_ticks)
            } else {
                String::new()
            },
            sp.max_receive_gap_ms,
            if sp.non_finite_joints > 0 {
                format!(" NON-FINITE JOINTS={}", sp.non_finite_joints)
            } else {
                String::new()
            }
        );
        for r in &sp.restarts {
            let _ = writeln!(
                s,
                "  restart     at {:.1} s: seq {} -> {}, gap {} ticks ({:.0} ms)",
                r.at_s, r.last_seq_before, r.first_seq_after, r.gap_ticks, r.gap_ms
            );
        }
        let _ = writeln!(s, "  statuses    {}", statuses(&c.statuses));
        let fk = &c.fk;
        let _ = writeln!(
            s,
            "  fk error    checked={} {} over eps ({:.0e} m)={} orientation max={:.1e}",
            fk.checked,
            quantiles(metres, [fk.p50_m, fk.p99_m, fk.max_m]),
            fk.eps_m,
            fk.over_eps,
            fk.orientation_max
        );
        let l = &c.latency;
        let _ = writeln!(
            s,
            "  latency     samples={} {}",
            l.samples,
            quantiles(micros, [l.p50_us, l.p99_us, l.max_us])
        );
        let j = &c.joint_steps;
        let _ = writeln!(
            s,
            "  joint steps checked={} violations={} max step/limit={:.3}",
            j.checked, j.violations, j.max_ratio
        );
        let m = &c.motion;
        let max = |r: &[f64; 6]| r.iter().fold(0.0f64, |a, &b| a.max(b));
        let _ = writeln!(
            s,
            "  motion      max v/limit={:.4} a/limit={:.4} j/limit={:.4} position violations={}: {}",
            max(&m.velocity_ratio),
            max(&m.acceleration_ratio),
            max(&m.jerk_ratio),
            m.position_violations,
            if m.within_limits() { "within the limits" } else { "BEYOND THE LIMITS" }
        );
        let d = &c.det_j;
        let _ = writeln!(
            s,
            "  |det J|     min reported={} min recomputed={} below {}={}",
            d.min_abs_reported.map_or("-".to_owned(), |v| format!("{v:.2e}")),
            d.min_abs_computed.map_or("-".to_owned(), |v| format!("{v:.2e}")),
            d.threshold,
            d.below_threshold
        );
        for f in &c.faults {
            let _ =
                writeln!(s, "  injected    {} sent={} answered: {}", f.kind, f.sent, statuses(&f.answered));
        }
        if let Some(ls) = &self.loop_status {
            let n = &ls.counters;
            let _ = writeln!(
                s,
                "  daemon      ticks={} deadline misses={} skipped={} rejected={} unreachable={} stale ticks={} \
                 port errors={} wake p99={:.0} µs tick p99={:.0} µs",
                n.ticks,
                n.deadline_misses,
                n.skipped_periods,
                n.rejected_commands,
                n.unreachable_commands,
                n.stale_ticks,
                n.port_errors,
                ls.wake_lateness_p99_us,
                ls.tick_duration_p99_us
            );
            if n.had_teleop() {
                let _ = writeln!(s, "  teleop      {}", n.teleop_text());
            }
        }
        s
    }
}

#[cfg(test)]
mod motion_object_tests {
    use dujd_otg::{JointLimits, StreamCheck};

    const MS: u64 = 1_000_000;

    #[test]
    fn the_stream_check_serialises_as_the_motion_object() {
        let l = [JointLimits { velocity: 2.0, acceleration: 4.0, jerk: 100.0, min: -10.0, max: 10.0 }; 6];
        let mut c = StreamCheck::new(&l);
        let empty = serde_json::to_value(c.report()).unwrap();
        assert_eq!(empty["worst"], serde_json::Value::Null);
        assert_eq!(empty["velocity_peak"][0], serde_json::Value::Null);
        for k in 0..5u64 {
            let t = k as f64 * 1e-3;
            c.push(k * MS, [0.0, 0.0, 0.3 + 0.5 * t - t * t / 2.0 + 10.0 * t * t * t / 6.0, 0.0, 0.0, 0.0]);
        }
        let json = serde_json::json!({ "motion": c.report() });
        let m = &json["motion"];
        for key in ["velocity_ratio", "acceleration_ratio", "jerk_ratio", "position_excess"] {
            assert_eq!(m[key].as_array().map(Vec::len), Some(6), "{key}: {m}");
        }
        assert_eq!(m["position_violations"], 0);
        assert_eq!(m["worst"]["quantity"], "velocity");
        assert_eq!(m["worst"]["joint"], 3);
        assert!(m["jerk_peak"][2]["stamp_ns"].as_u64().is_some_and(|s| s >= 3 * MS), "{m}");
        assert!((m["jerk_peak"][2]["value"].as_f64().unwrap() - 10.0).abs() < 1e-3, "{m}");
    }

    #[test]
    fn a_shipped_config_gives_the_checker_its_position_limits() {
        let config = dujd_settings::Config::load(&dujd_test_support::default_config_path()).unwrap();
        let mut c = StreamCheck::new(&config.generator_limits());
        // θ5 beyond its ±90° limit.
        c.push(0, [0.0, 0.0, 0.0, 0.0, 1.6, 0.0]);
        assert_eq!(c.report().position_violations_per_joint, [0, 0, 0, 0, 1, 0]);
    }
}

#[cfg(test)]
mod loop_counter_tests {
    use super::*;

    #[test]
    fn the_teleop_counters_of_a_status_are_read_and_summed_over_daemons() {
        let poses = LoopCounters::of(&LoopStatus { ticks: 10, ..LoopStatus::default() });
        assert!(!poses.had_teleop());
        let s = LoopStatus {
            teleop: TeleopCounters::from_values([1, 2, 3, 4, 5, 6, 7]),
            ..LoopStatus::default()
        };
        let n = LoopCounters::of(&s).plus(LoopCounters::of(&s)).plus(poses);
        assert!(n.had_teleop());
        assert!(n.teleop_text().starts_with("kind switches=4 refused by kind=2 guard decelerating=6"));
        assert_eq!((n.teleop.values(), n.ticks), ([2, 4, 6, 8, 10, 12, 14], 10));
        // The report keeps them flat, by their own names.
        let json = serde_json::to_value(n).unwrap();
        for (name, v) in TeleopCounters::NAMES.iter().zip(n.teleop.values()) {
            assert_eq!(json[name], v, "{name} in {json}");
        }
    }
}
