//! dujd's payloads in, ROS messages out, as pure functions (no I/O):
//!
//! - [`setpoint_joint_state`]: a [`JointSetpoint`] as `sensor_msgs/JointState` (the configured
//!   names; positions and velocities; no efforts), stamped with the setpoint's own time (the
//!   tick it is for, `JointSetpoint::stamp_ns`) as ROS time;
//! - [`forward_command`]: its positions as `std_msgs/Float64MultiArray`, one value per joint in
//!   q1..q6 order (the order of a forward controller's `joints` parameter must be the
//!   configured `joint-names`);
//! - [`diagnostics`]: the daemon's [`LoopStatus`] and the bridge's own counts as
//!   `diagnostic_msgs/DiagnosticArray`, two statuses (`dujd: NAME loop`, `dujd_ros2: NAME
//!   bridge`).

use dujd_ros_msgs::{DiagnosticStatus, KeyValue};
use messages::{JointSetpoint, LoopStatus, SetpointStatus, TeleopCounters};

use crate::counters::{Counters, Input, Reason};
use crate::stamp::ClockPair;

/// A setpoint as `sensor_msgs/JointState`.
pub fn setpoint_joint_state(
    sp: &JointSetpoint,
    names: &[String; 6],
    now: ClockPair,
) -> dujd_ros_msgs::JointState {
    dujd_ros_msgs::JointState {
        header: dujd_ros_msgs::Header { stamp: now.to_ros(sp.stamp_ns), frame_id: String::new() },
        name: names.to_vec(),
        position: sp.positions.to_vec(),
        velocity: sp.velocities.to_vec(),
        effort: Vec::new(),
    }
}

/// A setpoint's positions as `std_msgs/Float64MultiArray` (no layout: a plain vector).
pub fn forward_command(sp: &JointSetpoint) -> dujd_ros_msgs::Float64MultiArray {
    dujd_ros_msgs::Float64MultiArray {
        layout: dujd_ros_msgs::MultiArrayLayout::default(),
        data: sp.positions.to_vec(),
    }
}

/// The diagnostic level of a loop mode: faults are errors, a stop or a wait for something a
/// warning, following the commands OK.
pub fn level_of(mode: Option<SetpointStatus>) -> u8 {
    match mode {
        Some(s) if s.is_fault() => DiagnosticStatus::ERROR,
        Some(SetpointStatus::Waiting | SetpointStatus::Tracking | SetpointStatus::Damped) => {
            DiagnosticStatus::OK
        }
        _ => DiagnosticStatus::WARN,
    }
}

/// A daemon that sent no status for this long is reported STALE, ns.
pub const STATUS_STALE_NS: u64 = 1_000_000_000;

/// What the diagnostics report on besides the counters.
#[derive(Debug, Clone, Copy)]
pub struct DiagnosticsInput<'a> {
    /// The arm's name.
    pub arm: &'a str,
    /// The newest loop status and when it arrived (monotonic ns).
    pub status: Option<(LoopStatus, u64)>,
    /// The bridge's counters now.
    pub counters: &'a Counters,
    /// The counters at the previous diagnostics (for "refused since").
    pub previous: &'a Counters,
    /// Now.
    pub now: ClockPair,
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue { key: key.to_owned(), value: value.to_string() }
}

/// The `/diagnostics` message.
pub fn diagnostics(d: DiagnosticsInput<'_>) -> dujd_ros_msgs::DiagnosticArray {
    dujd_ros_msgs::DiagnosticArray {
        header: dujd_ros_msgs::Header { stamp: d.now.to_ros(d.now.monotonic_ns), frame_id: String::new() },
        status: vec![loop_status(&d), bridge_status(&d)],
    }
}

fn loop_status(d: &DiagnosticsInput<'_>) -> DiagnosticStatus {
    let name = format!("dujd: {} loop", d.arm);
    let Some((s, received_ns)) = d.status else {
        return DiagnosticStatus {
            level: DiagnosticStatus::STALE,
            name,
            message: "no loop status from the daemon yet: is dujd running?".into(),
            hardware_id: d.arm.to_owned(),
            values: Vec::new(),
        };
    };
    let age_ns = d.now.monotonic_ns.saturating_sub(received_ns);
    let mode = s.mode_status();
    let mode_name = mode.map_or_else(|| format!("unknown mode {}", s.mode), |m| m.as_str().to_owned());
    let (level, message) = if age_ns > STATUS_STALE_NS {
        (
            DiagnosticStatus::STALE,
            format!("no loop status for {:.1} s (last: {mode_name}): is dujd running?", age_ns as f64 * 1e-9),
        )
    } else {
        (level_of(mode), mode_name.clone())
    };
    let us = |ns: u64| format!("{:.1}", ns as f64 * 1e-3);
    let [wl50, wl99, wl999, wlmax] = s.wake_lateness_ns.map(us);
    let [td50, td99, td999, tdmax] = s.tick_duration_ns.map(us);
    let mut values = vec![
        kv("mode", mode_name),
        kv("rate_hz", s.rate_hz),
        kv("ticks", s.ticks),
        kv("deadline_misses", s.deadline_misses),
        kv("skipped_periods", s.skipped_periods),
        kv("rejected_commands", s.rejected_commands),
        kv("unreachable_commands", s.unreachable_commands),
        kv("stale_ticks", s.stale_ticks),
        kv("log_records_lost", s.log_records_lost),
        kv("window_ticks", s.window_ticks),
        kv("wake_lateness_p50_us", wl50),
        kv("wake_lateness_p99_us", wl99),
        kv("wake_lateness_p999_us", wl999),
        kv("wake_lateness_max_us", wlmax),
        kv("tick_duration_p50_us", td50),
        kv("tick_duration_p99_us", td99),
        kv("tick_duration_p999_us", td999),
        kv("tick_duration_max_us", tdmax),
        kv("command_receive_errors", s.command_receive_errors),
        kv("setpoint_send_errors", s.setpoint_send_errors),
        kv("status_send_errors", s.status_send_errors),
        kv("stall_faults", s.stall_faults),
        kv("longest_stall_ms", format!("{:.1}", s.longest_stall_ns as f64 * 1e-6)),
    ];
    values.extend(TeleopCounters::NAMES.into_iter().zip(s.teleop.values()).map(|(key, n)| kv(key, n)));
    values.push(kv("status_age_ms", format!("{:.1}", age_ns as f64 * 1e-6)));
    DiagnosticStatus { level, name, message, hardware_id: d.arm.to_owned(), values }
}

fn bridge_status(d: &DiagnosticsInput<'_>) -> DiagnosticStatus {
    let mut recent = Vec::new();
    for input in Input::ALL {
        for reason in Reason::ALL {
            let n = d.counters.rejected_for(input, reason) - d.previous.rejected_for(input, reason);
            if n > 0 {
                recent.push(format!("{} {reason} {n}", input.as_str()));
            }
        }
    }
    let (level, message) = if recent.is_empty() {
        (DiagnosticStatus::OK, "forwarding".to_owned())
    } else {
        (DiagnosticStatus::WARN, format!("refused since the last report: {}", recent.join(", ")))
    };
    DiagnosticStatus {
        level,
        name: format!("dujd_ros2: {} bridge", d.arm),
        message,
        hardware_id: d.arm.to_owned(),
        values: d.counters.entries().into_iter().map(|(k, v)| kv(&k, v)).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOW: ClockPair = ClockPair { realtime_ns: 1_766_000_000_000_000_000, monotonic_ns: 7_000_000_000 };

    fn names() -> [String; 6] {
        std::array::from_fn(|i| format!("j{}", i + 1))
    }

    #[test]
    fn a_setpoint_becomes_a_joint_state_stamped_with_its_tick_in_ros_time() {
        let sp = JointSetpoint {
            stamp_ns: NOW.monotonic_ns - 500_000,
            positions: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            velocities: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            ..JointSetpoint::default()
        };
        let js = setpoint_joint_state(&sp, &names(), NOW);
        assert_eq!(js.name, names().to_vec());
        assert_eq!(js.position, sp.positions.to_vec());
        assert_eq!(js.velocity, sp.velocities.to_vec());
        assert!(js.effort.is_empty());
        assert_eq!(js.header.stamp.to_ns(), Some(NOW.realtime_ns - 500_000));
        assert_eq!(forward_command(&sp).data, sp.positions.to_vec());
        assert!(forward_command(&sp).layout.dim.is_empty());
    }

    #[test]
    fn faults_are_errors_stops_warnings_and_following_ok() {
        assert_eq!(level_of(Some(SetpointStatus::Tracking)), DiagnosticStatus::OK);
        assert_eq!(level_of(Some(SetpointStatus::Damped)), DiagnosticStatus::OK);
        assert_eq!(level_of(Some(SetpointStatus::HoldingStale)), DiagnosticStatus::WARN);
        assert_eq!(level_of(Some(SetpointStatus::StateStale)), DiagnosticStatus::ERROR);
        assert_eq!(level_of(Some(SetpointStatus::FollowingError)), DiagnosticStatus::ERROR);
        assert_eq!(level_of(None), DiagnosticStatus::WARN);
    }

    #[test]
    fn diagnostics_report_the_loop_and_the_refusals_since_the_last_report() {
        let previous = Counters::default();
        let mut counters = Counters::default();
        counters.rejected(Input::PoseTarget, Reason::WrongFrame);
        let status = LoopStatus {
            ticks: 1234,
            mode: SetpointStatus::Tracking.as_u32(),
            tick_duration_ns: [10_000, 20_000, 30_000, 40_000],
            longest_stall_ns: 312_500_000,
            teleop: TeleopCounters::from_values([1, 2, 3, 4, 5, 6, 7]),
            ..LoopStatus::default()
        };
        let a = diagnostics(DiagnosticsInput {
            arm: "arm",
            status: Some((status, NOW.monotonic_ns - 100_000_000)),
            counters: &counters,
            previous: &previous,
            now: NOW,
        });
        let [lp, br] = &a.status[..] else { panic!("two statuses expected: {a:?}") };
        assert_eq!((lp.level, lp.message.as_str()), (DiagnosticStatus::OK, "tracking"));
        assert!(lp.values.contains(&kv("ticks", 1234)));
        assert!(lp.values.contains(&kv("tick_duration_p99_us", "20.0")));
        assert!(lp.values.contains(&kv("longest_stall_ms", "312.5")));
        for (i, key) in TeleopCounters::NAMES.into_iter().enumerate() {
            assert!(lp.values.contains(&kv(key, i + 1)), "{key} = {} in {:?}", i + 1, lp.values);
        }
        // The keys are the field names, as the README documents them.
        assert!(lp.values.contains(&kv("guard_halt_ticks", 4)), "{:?}", lp.values);
        assert_eq!(br.level, DiagnosticStatus::WARN);
        assert!(br.message.contains("pose_target wrong-frame 1"), "{}", br.message);
        assert!(br.values.contains(&kv("rejected.pose_target.wrong-frame", 1)));

        let quiet = diagnostics(DiagnosticsInput {
            arm: "arm",
            status: Some((status, NOW.monotonic_ns - 2 * STATUS_STALE_NS)),
            counters: &counters,
            previous: &counters,
            now: NOW,
        });
        assert_eq!(quiet.status[0].level, DiagnosticStatus::STALE);
        assert_eq!(quiet.status[1].level, DiagnosticStatus::OK);
        let none = diagnostics(DiagnosticsInput {
            arm: "arm",
            status: None,
            counters: &counters,
            previous: &counters,
            now: NOW,
        });
        assert_eq!(none.status[0].level, DiagnosticStatus::STALE);
    }
}
