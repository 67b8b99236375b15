//! dujd's protocol, all a controller needs: the payloads exchanged over iceoryx2, their status
//! codes, the service names they travel on, the services' QoS ([`qos`]), the stamp clock
//! ([`clock`]) and typed ports for both sides ([`ports`]: [`DaemonPorts`](ports::DaemonPorts),
//! [`ControllerPorts`](ports::ControllerPorts)). The daemon and every Rust controller use these
//! same definitions, so they cannot disagree; a foreign peer reads them from the README's
//! "Messages" section or the protocol JSON ([`layout::protocol_json`]).
//!
//! The payloads are data only (no logic beyond decoding). [`ports`] is the one module with
//! I/O (besides the test helpers of [`testing`]), and its per-tick calls lock, format and log
//! nothing.
//!
//! The layout is a cross-language protocol (a Python `ctypes` mirror reads the same bytes), so
//! every payload is `#[repr(C)]`, holds only primitives and fixed arrays, has explicit padding
//! fields (no implicit padding anywhere: a compile-time assertion checks it) and carries an
//! explicit, versioned iceoryx2 type name. Field order is part of the protocol: changing a field
//! means a new `.vN` type name. [`layout::describe`] reports the layout computed by the compiler
//! so a foreign mirror can be checked against it.
//!
//! Frames: {B} is the manipulator's base frame, {H} the hand (end-effector) frame.
//! Times are `CLOCK_MONOTONIC` nanoseconds of the host (all peers share the machine; see [`clock`]).
//!
//! # Layouts (little-endian, natural alignment, every type aligned to 8)
//!
//! `PoseCommand` — `"dujd.PoseCommand.v1"`, 80 bytes, controller → daemon:
//!
//! | offset | size | field              | type       |
//! |-------:|-----:|--------------------|------------|
//! |      0 |    8 | `seq`              | `u64`      |
//! |      8 |    8 | `stamp_ns`         | `u64`      |
//! |     16 |   24 | `position_m`       | `f64[3]`   |
//! |     40 |   32 | `orientation_xyzw` | `f64[4]`   |
//! |     72 |    4 | `flags`            | `u32`      |
//! |     76 |    4 | `_reserved`        | `u32`      |
//!
//! `JointSetpoint` — `"dujd.JointSetpoint.v1"`, 112 bytes, daemon → controllers, every tick:
//!
//! | offset | size | field              | type       |
//! |-------:|-----:|--------------------|------------|
//! |      0 |    8 | `seq`              | `u64`      |
//! |      8 |    8 | `stamp_ns`         | `u64`      |
//! |     16 |    8 | `command_seq`      | `u64`      |
//! |     24 |    8 | `command_stamp_ns` | `u64`      |
//! |     32 |   48 | `joints`           | `f64[6]`   |
//! |     80 |    8 | `cpe_m`            | `f64`      |
//! |     88 |    8 | `det_j`            | `f64`      |
//! |     96 |    4 | `status`           | `u32`      |
//! |    100 |    4 | `branch`           | `u32`      |
//! |    104 |    4 | `iterations`       | `u32`      |
//! |    108 |    4 | `flags`            | `u32`      |
//!
//! `LoopStatus` — `"dujd.LoopStatus.v2"`, 176 bytes, daemon → monitors, about 10 Hz (v2 added
//! the three port-error counters):
//!
//! | offset | size | field                    | type       |
//! |-------:|-----:|--------------------------|------------|
//! |      0 |    8 | `seq`                    | `u64`      |
//! |      8 |    8 | `stamp_ns`               | `u64`      |
//! |     16 |    8 | `ticks`                  | `u64`      |
//! |     24 |    8 | `deadline_misses`        | `u64`      |
//! |     32 |    8 | `skipped_periods`        | `u64`      |
//! |     40 |    8 | `rejected_commands`      | `u64`      |
//! |     48 |    8 | `unreachable_commands`   | `u64`      |
//! |     56 |    8 | `stale_ticks`            | `u64`      |
//! |     64 |    8 | `log_records_lost`       | `u64`      |
//! |     72 |    8 | `window_ticks`           | `u64`      |
//! |     80 |   32 | `wake_lateness_ns`       | `u64[4]`   |
//! |    112 |   32 | `tick_duration_ns`       | `u64[4]`   |
//! |    144 |    4 | `rate_hz`                | `u32`      |
//! |    148 |    4 | `mode`                   | `u32`      |
//! |    152 |    8 | `command_receive_errors` | `u64`      |
//! |    160 |    8 | `setpoint_send_errors`   | `u64`      |
//! |    168 |    8 | `status_send_errors`     | `u64`      |

pub mod clock;
pub mod layout;
pub mod ports;
pub mod qos;
mod service_names;
mod status;
pub mod testing;

pub use service_names::{ServiceNameError, ServiceNames};
pub use status::SetpointStatus;

use iceoryx2::prelude::ZeroCopySend;

/// An end-effector pose command from a controller to the daemon.
///
/// Published on [`ServiceNames::command`]. The daemon tracks the newest command it has
/// received; a command whose numbers are non-finite or whose quaternion is not unit-norm is
/// rejected (see [`SetpointStatus::Rejected`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("dujd.PoseCommand.v1")]
pub struct PoseCommand {
    /// The controller's sequence number (its own counter; the daemon echoes it back in
    /// [`JointSetpoint::command_seq`]).
    pub seq: u64,
    /// When the command was produced: `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// Position of the {H} origin in the base frame {B}, m, `[x, y, z]`.
    pub position_m: [f64; 3],
    /// Orientation of {H} in {B} as a unit quaternion, `[x, y, z, w]` (scalar last), unitless.
    pub orientation_xyzw: [f64; 4],
    /// Reserved bit field; must be 0 in `v1`.
    pub flags: u32,
    /// Explicit padding to the 8-byte alignment; write 0, ignore on read.
    pub _reserved: u32,
}

impl PoseCommand {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.PoseCommand.v1";
}

impl Default for PoseCommand {
    /// Sequence 0, stamp 0, the {B} origin and the identity orientation (`[0, 0, 0, 1]`), so a
    /// default command is well-formed.
    fn default() -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            position_m: [0.0; 3],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            flags: 0,
            _reserved: 0,
        }
    }
}

/// The joint setpoint the daemon publishes every tick.
///
/// Published on [`ServiceNames::setpoint`]. `status` says how `joints` was obtained; when no
/// valid solution exists the daemon keeps publishing its last good setpoint with a status that
/// says why.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("dujd.JointSetpoint.v1")]
pub struct JointSetpoint {
    /// The daemon's own sequence number, +1 every tick (first tick: 1).
    pub seq: u64,
    /// When this setpoint was published: `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// [`PoseCommand::seq`] of the command this setpoint answers; 0 if none was received yet.
    pub command_seq: u64,
    /// [`PoseCommand::stamp_ns`] of the command this setpoint answers, ns; 0 if none yet.
    pub command_stamp_ns: u64,
    /// Joint values `[q1, q2, q3, θ4, θ5, θ6]`: rad for revolute joints, m for prismatic ones.
    pub joints: [f64; 6],
    /// Cartesian position error of the solution (distance between the commanded and the
    /// solution's {H} origin), m.
    pub cpe_m: f64,
    /// Determinant of the 6×6 manipulator Jacobian at `joints` (mixed units; its magnitude
    /// measures the distance to a singularity, 0 at one).
    pub det_j: f64,
    /// A [`SetpointStatus`] code (see [`SetpointStatus::from_u32`]).
    pub status: u32,
    /// The 1-based inverse-kinematics solution branch used; 0 = none.
    pub branch: u32,
    /// Position/Orientation Iteration (POI, Section 4.3 of NASA TM-104212) passes used for this
    /// setpoint.
    pub iterations: u32,
    /// Bit field: [`JointSetpoint::FLAG_VELOCITY_LIMITED`], [`JointSetpoint::FLAG_POSITION_LIMITED`].
    pub flags: u32,
}

impl JointSetpoint {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.JointSetpoint.v1";
    /// `flags` bit 0: at least one joint was clamped by its velocity limit.
    pub const FLAG_VELOCITY_LIMITED: u32 = 1 << 0;
    /// `flags` bit 1: at least one joint was clamped by its position limit.
    pub const FLAG_POSITION_LIMITED: u32 = 1 << 1;

    /// `status` decoded; `None` for a code this version does not know.
    pub fn setpoint_status(&self) -> Option<SetpointStatus> {
        SetpointStatus::from_u32(self.status)
    }
}

/// The daemon's loop health, published about every 100 ms.
///
/// Published on [`ServiceNames::status`]. Counters are totals since the daemon started; the
/// percentile arrays cover the last window of `window_ticks` ticks.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("dujd.LoopStatus.v2")]
pub struct LoopStatus {
    /// The daemon's sequence number for status messages, +1 per message (first: 1).
    pub seq: u64,
    /// When this status was published: `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// Ticks run since start, count.
    pub ticks: u64,
    /// Ticks whose work ended after the next deadline, count.
    pub deadline_misses: u64,
    /// Periods skipped after overruns (never run late in a burst), count.
    pub skipped_periods: u64,
    /// Commands rejected as malformed, count.
    pub rejected_commands: u64,
    /// Commands with no reachable solution, count.
    pub unreachable_commands: u64,
    /// Ticks spent holding because the last command was stale, count.
    pub stale_ticks: u64,
    /// Log records dropped because the RT→logger ring was full, count.
    pub log_records_lost: u64,
    /// Ticks in the window the percentiles below cover, count.
    pub window_ticks: u64,
    /// Wake-up lateness over the window, ns: `[p50, p99, p99.9, max]`.
    pub wake_lateness_ns: [u64; 4],
    /// Tick work duration over the window, ns: `[p50, p99, p99.9, max]`.
    pub tick_duration_ns: [u64; 4],
    /// The configured loop rate, Hz.
    pub rate_hz: u32,
    /// The [`SetpointStatus`] code of the latest tick.
    pub mode: u32,
    /// Ticks whose receive on the command subscriber failed (the tick went on without a new
    /// command), count.
    pub command_receive_errors: u64,
    /// Setpoints whose loan or send failed (not published), count.
    pub setpoint_send_errors: u64,
    /// Status messages whose loan or send failed (not published), count.
    pub status_send_errors: u64,
}

impl LoopStatus {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.LoopStatus.v2";
    /// Index of the median in the percentile arrays.
    pub const P50: usize = 0;
    /// Index of the 99th percentile in the percentile arrays.
    pub const P99: usize = 1;
    /// Index of the 99.9th percentile in the percentile arrays.
    pub const P999: usize = 2;
    /// Index of the maximum in the percentile arrays.
    pub const MAX: usize = 3;

    /// `mode` decoded; `None` for a code this version does not know.
    pub fn mode_status(&self) -> Option<SetpointStatus> {
        SetpointStatus::from_u32(self.mode)
    }
}

// The protocol sizes, checked by the compiler: a field change that adds implicit padding or
// changes a size fails the build (the field-by-field check lives in `layout`'s tests).
const _: () = assert!(core::mem::size_of::<PoseCommand>() == 80);
const _: () = assert!(core::mem::align_of::<PoseCommand>() == 8);
const _: () = assert!(core::mem::size_of::<JointSetpoint>() == 112);
const _: () = assert!(core::mem::align_of::<JointSetpoint>() == 8);
const _: () = assert!(core::mem::size_of::<LoopStatus>() == 176);
const _: () = assert!(core::mem::align_of::<LoopStatus>() == 8);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_sizes_match_the_protocol() {
        assert_eq!(core::mem::size_of::<PoseCommand>(), 80);
        assert_eq!(core::mem::size_of::<JointSetpoint>(), 112);
        assert_eq!(core::mem::size_of::<LoopStatus>(), 176);
    }

    #[test]
    fn default_pose_command_has_identity_orientation() {
        let c = PoseCommand::default();
        assert_eq!(c.orientation_xyzw, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!((c.seq, c.stamp_ns, c.flags, c._reserved), (0, 0, 0, 0));
    }

    #[test]
    fn default_setpoint_is_waiting_with_no_branch() {
        let s = JointSetpoint::default();
        assert_eq!(s.setpoint_status(), Some(SetpointStatus::Waiting));
        assert_eq!(s.branch, 0);
    }

    #[test]
    fn setpoint_flags_are_distinct_bits() {
        assert_eq!(JointSetpoint::FLAG_VELOCITY_LIMITED & JointSetpoint::FLAG_POSITION_LIMITED, 0);
    }
}
