//! What the bridge counts, in one place: messages forwarded and refused per input and reason,
//! outputs published and failed, and the rate limit on the log. The diagnostics
//! ([`crate::outbound::diagnostics`]), the log and the exit summary all read these counters, so
//! they cannot disagree.

use std::fmt;

/// An input topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Input {
    /// `geometry_msgs/PoseStamped`, the target pose.
    PoseTarget,
    /// `geometry_msgs/TwistStamped`, the tool's velocity.
    Twist,
    /// `control_msgs/JointJog`, joint velocities.
    JointJog,
    /// `sensor_msgs/JointState` from the drive's driver.
    JointStates,
}

impl Input {
    /// Every input, in counter order.
    pub const ALL: [Input; 4] = [Input::PoseTarget, Input::Twist, Input::JointJog, Input::JointStates];

    /// The name used in logs and diagnostics.
    pub const fn as_str(self) -> &'static str {
        match self {
            Input::PoseTarget => "pose_target",
            Input::Twist => "twist",
            Input::JointJog => "joint_jog",
            Input::JointStates => "joint_states",
        }
    }
}

/// The number of inputs.
const INPUTS: usize = Input::ALL.len();

/// Why an input message was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reason {
    /// `header.frame_id` is not the configured frame.
    WrongFrame,
    /// A NaN or infinite number.
    NonFinite,
    /// The quaternion's norm is off 1 by more than the daemon's tolerance.
    NonUnitQuaternion,
    /// The stamp's `nanosec` is 10⁹ or more.
    MalformedStamp,
    /// A zero stamp, with `[stamps] zero = "reject"`.
    UnsetStamp,
    /// The stamp is older than `[stamps] max-age-ms`.
    StampTooOld,
    /// The stamp is further ahead than `[stamps] max-lead-ms`.
    StampInFuture,
    /// The stamp is not after the previous forwarded message's.
    StampOutOfOrder,
    /// More commands than `[limits] max-command-rate-hz` allows (beyond a burst of the daemon's
    /// command buffer).
    Flood,
    /// A configured joint is missing from `name`, or a name is not configured (with
    /// `extra-joints = "reject"`), or appears twice.
    JointNames,
    /// `name`, `position` and `velocity` disagree in length, or `name` holds too few joints
    /// (a jog: none, or not one velocity per name).
    JointCount,
    /// A jog with `displacements`: dujd jogs by velocity only.
    Displacements,
    /// The sample could not be deserialised as the topic's type (a publisher with another
    /// definition under the same type name, or a corrupt sample).
    Undecodable,
}

impl Reason {
    /// Every reason, in counter order.
    pub const ALL: [Reason; 13] = [
        Reason::WrongFrame,
        Reason::NonFinite,
        Reason::NonUnitQuaternion,
        Reason::MalformedStamp,
        Reason::UnsetStamp,
        Reason::StampTooOld,
        Reason::StampInFuture,
        Reason::StampOutOfOrder,
        Reason::Flood,
        Reason::JointNames,
        Reason::JointCount,
        Reason::Displacements,
        Reason::Undecodable,
    ];

    /// The name used in logs and diagnostics (`rejected.pose_target.wrong-frame`).
    pub const fn as_str(self) -> &'static str {
        match self {
            Reason::WrongFrame => "wrong-frame",
            Reason::NonFinite => "non-finite",
            Reason::NonUnitQuaternion => "non-unit-quaternion",
            Reason::MalformedStamp => "malformed-stamp",
            Reason::UnsetStamp => "unset-stamp",
            Reason::StampTooOld => "stamp-too-old",
            Reason::StampInFuture => "stamp-in-future",
            Reason::StampOutOfOrder => "stamp-out-of-order",
            Reason::Flood => "flood",
            Reason::JointNames => "joint-names",
            Reason::JointCount => "joint-count",
            Reason::Displacements => "displacements",
            Reason::Undecodable => "undecodable",
        }
    }

    const fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An output topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Output {
    /// `sensor_msgs/JointState`, the setpoints.
    Setpoints,
    /// `std_msgs/Float64MultiArray` for a forward position controller.
    ForwardCommands,
    /// `std_msgs/Header`, the answered pose's header.
    AnsweredPose,
    /// `diagnostic_msgs/DiagnosticArray`.
    Diagnostics,
    /// iceoryx2: `PoseCommand` to the daemon.
    PoseCommand,
    /// iceoryx2: `TwistCommand` to the daemon.
    TwistCommand,
    /// iceoryx2: `JointJogCommand` to the daemon.
    JointJogCommand,
    /// iceoryx2: `JointState` to the daemon.
    JointState,
}

impl Output {
    /// Every output, in counter order.
    pub const ALL: [Output; 8] = [
        Output::Setpoints,
        Output::ForwardCommands,
        Output::AnsweredPose,
        Output::Diagnostics,
        Output::PoseCommand,
        Output::TwistCommand,
        Output::JointJogCommand,
        Output::JointState,
    ];

    /// The name used in logs and diagnostics.
    pub const fn as_str(self) -> &'static str {
        match self {
            Output::Setpoints => "setpoints",
            Output::ForwardCommands => "forward_commands",
            Output::AnsweredPose => "answered_pose",
            Output::Diagnostics => "diagnostics",
            Output::PoseCommand => "pose_command",
            Output::TwistCommand => "twist_command",
            Output::JointJogCommand => "joint_jog_command",
            Output::JointState => "joint_state",
        }
    }
}

/// Every count the bridge keeps, totals since it started.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counters {
    received: [u64; INPUTS],
    forwarded: [u64; INPUTS],
    /// Messages that passed every check but reached no subscriber (no daemon ran), per input.
    undelivered: [u64; INPUTS],
    /// The current run of undelivered messages, per input (0 once one is delivered again).
    undelivered_run: [u64; INPUTS],
    rejected: [[u64; Reason::ALL.len()]; INPUTS],
    /// Messages whose zero stamp was replaced by the arrival time, per input.
    stamps_at_arrival: [u64; INPUTS],
    /// Messages stamped slightly ahead (within `max-lead-ms`), taken as now, per input.
    stamps_clamped: [u64; INPUTS],
    /// Samples a ROS publisher sent that never reached the bridge (gaps in its sequence
    /// numbers: a best-effort loss or a full reader history), per input.
    lost_in_dds: [u64; INPUTS],
    published: [u64; Output::ALL.len()],
    publish_failed: [u64; Output::ALL.len()],
    /// Setpoints received from the daemon.
    pub setpoints_received: u64,
    /// Setpoints not forwarded by `[limits] setpoint-every`.
    pub setpoints_skipped: u64,
    /// `JointSetpoint::seq` gaps: setpoints the bridge never received (it drained too late).
    pub setpoints_lost: u64,
}

impl Counters {
    fn i(input: Input) -> usize {
        input as usize
    }

    fn o(output: Output) -> usize {
        output as usize
    }

    /// A message arrived on `input` (before any check).
    pub fn received(&mut self, input: Input) {
        self.received[Self::i(input)] += 1;
    }

    /// A message on `input` passed every check and reached the daemon. Returns the length of the
    /// run of undelivered messages it ends (0 if none).
    pub fn forwarded(&mut self, input: Input) -> u64 {
        self.forwarded[Self::i(input)] += 1;
        std::mem::take(&mut self.undelivered_run[Self::i(input)])
    }

    /// A message on `input` passed every check, but its publish reached no subscriber: no
    /// daemon runs. Returns the length of the run it is part of (1: the first).
    pub fn undelivered(&mut self, input: Input) -> u64 {
        self.undelivered[Self::i(input)] += 1;
        self.undelivered_run[Self::i(input)] += 1;
        self.undelivered_run[Self::i(input)]
    }

    /// A message on `input` was refused for `reason`.
    pub fn rejected(&mut self, input: Input, reason: Reason) {
        self.rejected[Self::i(input)][reason.index()] += 1;
    }

    /// A zero stamp on `input` was replaced by the arrival time.
    pub fn stamp_at_arrival(&mut self, input: Input) {
        self.stamps_at_arrival[Self::i(input)] += 1;
    }

    /// A stamp on `input` slightly ahead was taken as now.
    pub fn stamp_clamped(&mut self, input: Input) {
        self.stamps_clamped[Self::i(input)] += 1;
    }

    /// `n` samples of a publisher on `input` never arrived.
    pub fn lost_in_dds(&mut self, input: Input, n: u64) {
        self.lost_in_dds[Self::i(input)] += n;
    }

    /// A publish on `output` succeeded (`true`) or failed.
    pub fn publish(&mut self, output: Output, ok: bool) {
        if ok {
            self.published[Self::o(output)] += 1;
        } else {
            self.publish_failed[Self::o(output)] += 1;
        }
    }

    /// Messages received on `input`.
    pub fn received_on(&self, input: Input) -> u64 {
        self.received[Self::i(input)]
    }

    /// Messages forwarded from `input` (that reached the daemon).
    pub fn forwarded_from(&self, input: Input) -> u64 {
        self.forwarded[Self::i(input)]
    }

    /// Messages from `input` that passed every check but reached no daemon.
    pub fn undelivered_from(&self, input: Input) -> u64 {
        self.undelivered[Self::i(input)]
    }

    /// Messages on `input` refused for `reason`.
    pub fn rejected_for(&self, input: Input, reason: Reason) -> u64 {
        self.rejected[Self::i(input)][reason.index()]
    }

    /// Messages on `input` refused for any reason.
    pub fn rejected_total(&self, input: Input) -> u64 {
        self.rejected[Self::i(input)].iter().sum()
    }

    /// Zero stamps replaced by the arrival time on `input`.
    pub fn stamps_at_arrival_on(&self, input: Input) -> u64 {
        self.stamps_at_arrival[Self::i(input)]
    }

    /// Stamps taken as now on `input`.
    pub fn stamps_clamped_on(&self, input: Input) -> u64 {
        self.stamps_clamped[Self::i(input)]
    }

    /// Samples lost in DDS on `input`.
    pub fn lost_in_dds_on(&self, input: Input) -> u64 {
        self.lost_in_dds[Self::i(input)]
    }

    /// Successful publishes on `output`.
    pub fn published_on(&self, output: Output) -> u64 {
        self.published[Self::o(output)]
    }

    /// Failed publishes on `output`.
    pub fn publish_failed_on(&self, output: Output) -> u64 {
        self.publish_failed[Self::o(output)]
    }

    /// Every nonzero count as `(key, value)`, keys dotted (`rejected.pose_target.wrong-frame`),
    /// in a fixed order: the diagnostics' values and the exit summary.
    pub fn entries(&self) -> Vec<(String, u64)> {
        let mut out = Vec::new();
        for input in Input::ALL {
            let name = input.as_str();
            out.push((format!("received.{name}"), self.received_on(input)));
            out.push((format!("forwarded.{name}"), self.forwarded_from(input)));
            out.push((format!("rejected.{name}"), self.rejected_total(input)));
            for reason in Reason::ALL {
                let n = self.rejected_for(input, reason);
                if n > 0 {
                    out.push((format!("rejected.{name}.{reason}"), n));
                }
            }
            for (key, n) in [
                ("stamps_at_arrival", self.stamps_at_arrival_on(input)),
                ("stamps_clamped", self.stamps_clamped_on(input)),
                ("lost_in_dds", self.lost_in_dds_on(input)),
                ("undelivered", self.undelivered_from(input)),
            ] {
                if n > 0 {
                    out.push((format!("{key}.{name}"), n));
                }
            }
        }
        out.push(("setpoints.received".into(), self.setpoints_received));
        out.push(("setpoints.lost".into(), self.setpoints_lost));
        if self.setpoints_skipped > 0 {
            out.push(("setpoints.skipped".into(), self.setpoints_skipped));
        }
        for output in Output::ALL {
            out.push((format!("published.{}", output.as_str()), self.published_on(output)));
            let failed = self.publish_failed_on(output);
            if failed > 0 {
                out.push((format!("publish_failed.{}", output.as_str()), failed));
            }
        }
        out
    }
}

/// At most one log line per (input, reason) per interval; the lines suppressed meanwhile are
/// counted and reported with the next one.
#[derive(Debug, Clone)]
pub struct LogLimiter {
    interval_ns: u64,
    last_ns: [[Option<u64>; Reason::ALL.len()]; INPUTS],
    suppressed: [[u64; Reason::ALL.len()]; INPUTS],
}

impl LogLimiter {
    /// A limiter allowing one line per key per `interval_ns`.
    pub fn new(interval_ns: u64) -> Self {
        Self {
            interval_ns,
            last_ns: [[None; Reason::ALL.len()]; INPUTS],
            suppressed: [[0; Reason::ALL.len()]; INPUTS],
        }
    }

    /// Whether to log a refusal of `input` for `reason` at `now_ns`: `Some(n)` with the number of
    /// refusals not logged since the last line, or `None` (this one is counted as suppressed).
    pub fn admit(&mut self, input: Input, reason: Reason, now_ns: u64) -> Option<u64> {
        let (i, r) = (input as usize, reason.index());
        let due = self.last_ns[i][r].is_none_or(|last| now_ns.saturating_sub(last) >= self.interval_ns);
        if due {
            self.last_ns[i][r] = Some(now_ns);
            Some(std::mem::take(&mut self.suppressed[i][r]))
        } else {
            self.suppressed[i][r] += 1;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reason_names_are_unique_and_in_counter_order() {
        for (i, r) in Reason::ALL.iter().enumerate() {
            assert_eq!(r.index(), i, "{r}");
        }
        let mut names: Vec<_> = Reason::ALL.iter().map(|r| r.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Reason::ALL.len());
        for (i, o) in Output::ALL.iter().enumerate() {
            assert_eq!(*o as usize, i);
        }
        for (i, input) in Input::ALL.iter().enumerate() {
            assert_eq!(*input as usize, i);
        }
    }

    #[test]
    fn rejections_are_counted_per_input_and_reason_and_listed() {
        let mut c = Counters::default();
        c.rejected(Input::PoseTarget, Reason::WrongFrame);
        c.rejected(Input::PoseTarget, Reason::WrongFrame);
        c.rejected(Input::JointStates, Reason::JointNames);
        assert_eq!(c.rejected_for(Input::PoseTarget, Reason::WrongFrame), 2);
        assert_eq!(c.rejected_total(Input::PoseTarget), 2);
        assert_eq!(c.rejected_for(Input::JointStates, Reason::WrongFrame), 0);
        let entries = c.entries();
        assert!(entries.contains(&("rejected.pose_target.wrong-frame".into(), 2)));
        assert!(entries.contains(&("rejected.joint_states.joint-names".into(), 1)));
        assert!(!entries.iter().any(|(k, _)| k == "rejected.pose_target.flood"), "zero reasons are left out");
    }

    #[test]
    fn messages_that_reach_no_daemon_are_undelivered_not_forwarded_and_a_run_ends_at_the_next_delivery() {
        let mut c = Counters::default();
        assert_eq!(c.forwarded(Input::Twist), 0);
        assert_eq!(c.undelivered(Input::Twist), 1, "the first of a run");
        assert_eq!(c.undelivered(Input::Twist), 2);
        assert_eq!(c.undelivered(Input::PoseTarget), 1, "each input has its own run");
        assert_eq!(c.forwarded(Input::Twist), 2, "the run it ends");
        assert_eq!(c.forwarded(Input::Twist), 0);
        assert_eq!(c.undelivered(Input::Twist), 1, "a new run");
        assert_eq!((c.forwarded_from(Input::Twist), c.undelivered_from(Input::Twist)), (3, 3));
        let entries = c.entries();
        assert!(entries.contains(&("undelivered.twist".into(), 3)), "{entries:?}");
        assert!(entries.contains(&("forwarded.twist".into(), 3)), "{entries:?}");
        assert!(!entries.iter().any(|(k, _)| k == "undelivered.joint_jog"), "zero counts are left out");
    }

    #[test]
    fn the_log_admits_one_line_per_key_per_interval_and_reports_the_suppressed() {
        let mut log = LogLimiter::new(1_000);
        assert_eq!(log.admit(Input::PoseTarget, Reason::Flood, 10), Some(0));
        assert_eq!(log.admit(Input::PoseTarget, Reason::Flood, 500), None);
        assert_eq!(log.admit(Input::PoseTarget, Reason::Flood, 900), None);
        // Another key is independent.
        assert_eq!(log.admit(Input::PoseTarget, Reason::NonFinite, 900), Some(0));
        assert_eq!(log.admit(Input::PoseTarget, Reason::Flood, 1_010), Some(2));
        assert_eq!(log.admit(Input::PoseTarget, Reason::Flood, 1_011), None);
    }
}
