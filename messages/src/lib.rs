//! dujd's protocol, all a controller or a robot driver needs: the payloads exchanged over
//! iceoryx2, their status codes, the service names they travel on, the services' QoS
//! ([`qos`]), the stamp clock ([`clock`]), the rule that joins commands into the commanded
//! path a setpoint answers ([`path`]) and typed ports for every side ([`ports`]:
//! [`DaemonPorts`](ports::DaemonPorts), [`ControllerPorts`](ports::ControllerPorts),
//! [`DrivePorts`](ports::DrivePorts)). The daemon, every Rust controller and every Rust drive
//! use these same definitions, so they cannot disagree; a foreign peer reads them from the
//! README's "Messages" section or the protocol JSON ([`layout::protocol_json`]).
//!
//! The data flow: a controller publishes [`PoseCommand`]s (or a teleop device
//! [`TwistCommand`]s, a commissioning tool [`JointJogCommand`]s: one [`CommandKind`] is
//! followed at a time); the robot's driver publishes the measured [`JointState`]; every tick
//! the daemon publishes a [`JointSetpoint`] (position, velocity and acceleration of each joint:
//! motion the drive accepts), which the driver executes and controllers check; [`LoopStatus`]
//! reports the loop's health.
//!
//! The payloads are data only (no logic beyond decoding). [`ports`] is the one module with
//! I/O (besides the test helpers of [`testing`]), and its per-tick calls lock, format and log
//! nothing.
//!
//! The layout is a cross-language protocol (a Python `ctypes` mirror reads the same bytes), so
//! every payload is `#[repr(C)]`, holds only primitives and fixed arrays, has explicit padding
//! fields (no implicit padding anywhere: a compile-time assertion checks it) and carries an
//! explicit, versioned iceoryx2 type name. Field order is part of the protocol: changing a field
//! means a new `.vN` type name. The payloads are also `bytemuck::Pod`: their bytes, exactly the
//! shared-memory layout, are what `dujd-bridge` carries over Zenoh between hosts. [`layout::describe`] reports the layout computed by the compiler
//! so a foreign mirror can be checked against it.
//!
//! Frames: {B} is the manipulator's base frame, {H} the hand (end-effector) frame, {W} the world
//! (the cell; {B} is mounted in it by the daemon's `[base]`, the identity by default) and {T}
//! the tool frame (`[tool]` in {H}, the identity by default). Commands name the tool in the
//! world: with both transforms the identity (every shipped file but the cell example) that is
//! {H} in {B}, as it always was.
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
//! `JointSetpoint` — `"dujd.JointSetpoint.v4"`, 280 bytes, daemon → drive and controllers,
//! every tick (v2 added `published_ns`, `velocities` and `accelerations` and renamed `joints`
//! to `positions`; v3 added `path_time_ns`, and `stamp_ns` became the stream's own clock; v4
//! the tool's pose in {W} at `positions`, `tool_position_m` and `tool_orientation_xyzw`):
//!
//! | offset | size | field                   | type       |
//! |-------:|-----:|-------------------------|------------|
//! |      0 |    8 | `seq`                   | `u64`      |
//! |      8 |    8 | `stamp_ns`              | `u64`      |
//! |     16 |    8 | `published_ns`          | `u64`      |
//! |     24 |    8 | `command_seq`           | `u64`      |
//! |     32 |    8 | `command_stamp_ns`      | `u64`      |
//! |     40 |   48 | `positions`             | `f64[6]`   |
//! |     88 |   48 | `velocities`            | `f64[6]`   |
//! |    136 |   48 | `accelerations`         | `f64[6]`   |
//! |    184 |    8 | `cpe_m`                 | `f64`      |
//! |    192 |    8 | `det_j`                 | `f64`      |
//! |    200 |    4 | `status`                | `u32`      |
//! |    204 |    4 | `branch`                | `u32`      |
//! |    208 |    4 | `iterations`            | `u32`      |
//! |    212 |    4 | `flags`                 | `u32`      |
//! |    216 |    8 | `path_time_ns`          | `u64`      |
//! |    224 |   24 | `tool_position_m`       | `f64[3]`   |
//! |    248 |   32 | `tool_orientation_xyzw` | `f64[4]`   |
//!
//! `LoopStatus` — `"dujd.LoopStatus.v5"`, 360 bytes, daemon → monitors, about 10 Hz (v2 added
//! the three port-error counters; v3 the stream's clocks, the stalls and the command clock; v4
//! the latest setpoint's tool pose in {W}; v5 the twist and jog counters, the nested
//! [`TeleopCounters`] `teleop`, whose seven `u64` a foreign mirror reads in place, as below):
//!
//! | offset | size | field                     | type       |
//! |-------:|-----:|---------------------------|------------|
//! |      0 |    8 | `seq`                     | `u64`      |
//! |      8 |    8 | `stamp_ns`                | `u64`      |
//! |     16 |    8 | `ticks`                   | `u64`      |
//! |     24 |    8 | `deadline_misses`         | `u64`      |
//! |     32 |    8 | `skipped_periods`         | `u64`      |
//! |     40 |    8 | `rejected_commands`       | `u64`      |
//! |     48 |    8 | `unreachable_commands`    | `u64`      |
//! |     56 |    8 | `stale_ticks`             | `u64`      |
//! |     64 |    8 | `log_records_lost`        | `u64`      |
//! |     72 |    8 | `window_ticks`            | `u64`      |
//! |     80 |   32 | `wake_lateness_ns`        | `u64[4]`   |
//! |    112 |   32 | `tick_duration_ns`        | `u64[4]`   |
//! |    144 |    4 | `rate_hz`                 | `u32`      |
//! |    148 |    4 | `mode`                    | `u32`      |
//! |    152 |    8 | `command_receive_errors`  | `u64`      |
//! |    160 |    8 | `setpoint_send_errors`    | `u64`      |
//! |    168 |    8 | `status_send_errors`      | `u64`      |
//! |    176 |    8 | `stall_faults`            | `u64`      |
//! |    184 |    8 | `longest_stall_ns`        | `u64`      |
//! |    192 |    8 | `stamp_lag_ns`            | `u64`      |
//! |    200 |    8 | `path_lag_ns`             | `u64`      |
//! |    208 |    8 | `command_delay_ns`        | `u64`      |
//! |    216 |    8 | `command_period_ns`       | `u64`      |
//! |    224 |    8 | `command_jitter_ns`       | `u64`      |
//! |    232 |    8 | `remote_clock_offset_ns`  | `i64`      |
//! |    240 |    4 | `command_clock`           | `u32`      |
//! |    244 |    4 | `command_kind`            | `u32`      |
//! |    248 |   24 | `tool_position_m`         | `f64[3]`   |
//! |    272 |   32 | `tool_orientation_xyzw`   | `f64[4]`   |
//! |    304 |    8 | `kind_refused_commands`   | `u64`      |
//! |    312 |    8 | `kind_switches`           | `u64`      |
//! |    320 |    8 | `guard_decelerate_ticks`  | `u64`      |
//! |    328 |    8 | `guard_halt_ticks`        | `u64`      |
//! |    336 |    8 | `guard_stops`             | `u64`      |
//! |    344 |    8 | `speed_limited_ticks`     | `u64`      |
//! |    352 |    8 | `velocity_receive_errors` | `u64`      |
//!
//! `JointState` — `"dujd.JointState.v1"`, 120 bytes, robot driver → daemon, at the drive's
//! rate:
//!
//! | offset | size | field              | type       |
//! |-------:|-----:|--------------------|------------|
//! |      0 |    8 | `seq`              | `u64`      |
//! |      8 |    8 | `stamp_ns`         | `u64`      |
//! |     16 |   48 | `positions`        | `f64[6]`   |
//! |     64 |   48 | `velocities`       | `f64[6]`   |
//! |    112 |    4 | `valid`            | `u32`      |
//! |    116 |    4 | `_reserved`        | `u32`      |
//!
//! `TwistCommand` — `"dujd.TwistCommand.v1"`, 72 bytes, teleop controller → daemon:
//!
//! | offset | size | field              | type       |
//! |-------:|-----:|--------------------|------------|
//! |      0 |    8 | `seq`              | `u64`      |
//! |      8 |    8 | `stamp_ns`         | `u64`      |
//! |     16 |   24 | `linear_m_s`       | `f64[3]`   |
//! |     40 |   24 | `angular_rad_s`    | `f64[3]`   |
//! |     64 |    4 | `frame`            | `u32`      |
//! |     68 |    4 | `flags`            | `u32`      |
//!
//! `JointJogCommand` — `"dujd.JointJogCommand.v1"`, 72 bytes, jog controller → daemon:
//!
//! | offset | size | field              | type       |
//! |-------:|-----:|--------------------|------------|
//! |      0 |    8 | `seq`              | `u64`      |
//! |      8 |    8 | `stamp_ns`         | `u64`      |
//! |     16 |   48 | `velocities`       | `f64[6]`   |
//! |     64 |    4 | `mask`             | `u32`      |
//! |     68 |    4 | `flags`            | `u32`      |

pub mod clock;
pub mod layout;
pub mod path;
#[cfg(feature = "ipc")]
pub mod ports;
pub mod qos;
mod service_names;
mod status;
#[cfg(feature = "ipc")]
pub mod testing;

pub use service_names::{ServiceNameError, ServiceNames};
pub use status::{Guard, SetpointStatus};

use bytemuck::{Pod, Zeroable};
#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

/// An end-effector pose command from a controller to the daemon.
///
/// Published on [`ServiceNames::command`]. The daemon tracks the newest command it has
/// received; a command whose numbers are non-finite or whose quaternion is not unit-norm is
/// rejected (see [`SetpointStatus::Rejected`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("dujd.PoseCommand.v1"))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PoseCommand {
    /// The controller's sequence number (its own counter; the daemon echoes it back in
    /// [`JointSetpoint::command_seq`]).
    pub seq: u64,
    /// The time the pose is for (when it was produced, for a controller that sends at once):
    /// `CLOCK_MONOTONIC` of the daemon's host, ns. The daemon places the command on the
    /// commanded path by it and follows the path `loop.command-delay-ms` behind each tick; a stamp
    /// it cannot place (0, ahead of its clock, too old, not after the previous command's) makes
    /// the command a step taken when it arrives.
    pub stamp_ns: u64,
    /// Position of the {H} origin in the base frame {B}, m, `[x, y, z]`.
    pub position_m: [f64; 3],
    /// Orientation of {H} in {B} as a unit quaternion, `[x, y, z, w]` (scalar last), unitless.
    pub orientation_xyzw: [f64; 4],
    /// Bit field: [`PoseCommand::FLAG_ALLOW_BRANCH_CHANGE`]. Every bit outside
    /// [`PoseCommand::KNOWN_FLAGS`] must be 0: the daemon rejects a command with an unknown bit
    /// (a sender of a newer protocol must not be half understood).
    pub flags: u32,
    /// Explicit padding to the 8-byte alignment; write 0, ignore on read.
    pub _reserved: u32,
}

impl PoseCommand {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.PoseCommand.v1";
    /// `flags` bit 0: the daemon may switch IK branch (shoulder, elbow, wrist row) to reach
    /// this pose; without it the branch never changes while the arm moves (a pose only another
    /// branch reaches stops the arm: [`SetpointStatus::BranchChangeNeeded`]).
    pub const FLAG_ALLOW_BRANCH_CHANGE: u32 = 1 << 0;
    /// Every `flags` bit this version defines; the others must be 0.
    pub const KNOWN_FLAGS: u32 = Self::FLAG_ALLOW_BRANCH_CHANGE;

    /// Whether [`FLAG_ALLOW_BRANCH_CHANGE`](Self::FLAG_ALLOW_BRANCH_CHANGE) is set.
    pub const fn allows_branch_change(&self) -> bool {
        self.flags & Self::FLAG_ALLOW_BRANCH_CHANGE != 0
    }

    /// The `flags` bits this version does not know (0 for a well-formed command).
    pub const fn unknown_flags(&self) -> u32 {
        self.flags & !Self::KNOWN_FLAGS
    }

    /// Checks the command as the daemon does (the protocol's rule): a finite position, a finite
    /// quaternion of norm 1 within `quaternion_tolerance`, no unknown `flags` bit, `_reserved` 0.
    /// Returns the quaternion normalised.
    pub fn check(&self, quaternion_tolerance: f64) -> Result<[f64; 4], CommandError> {
        if !self.position_m.iter().all(|v| v.is_finite()) {
            return Err(CommandError::NonFinitePosition);
        }
        let xyzw = unit_quaternion(self.orientation_xyzw, quaternion_tolerance)?;
        if self.unknown_flags() != 0 {
            return Err(CommandError::UnknownFlags);
        }
        if self._reserved != 0 {
            return Err(CommandError::ReservedNotZero);
        }
        Ok(xyzw)
    }
}

/// `xyzw` normalised, if it is finite and its norm is 1 within `tolerance` (a zero quaternion
/// is not; neither is NaN).
pub fn unit_quaternion(xyzw: [f64; 4], tolerance: f64) -> Result<[f64; 4], CommandError> {
    if !xyzw.iter().all(|v| v.is_finite()) {
        return Err(CommandError::NonFiniteQuaternion);
    }
    let norm = xyzw.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() <= tolerance {
        Ok(xyzw.map(|v| v / norm))
    } else {
        Err(CommandError::QuaternionNorm)
    }
}

/// Why a command is refused ([`PoseCommand::check`], [`TwistCommand::check`],
/// [`JointJogCommand::check`]): a `Copy` code, so refusing never allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum CommandError {
    /// The position has a NaN or infinity.
    NonFinitePosition,
    /// The quaternion has a NaN or infinity.
    NonFiniteQuaternion,
    /// The quaternion's norm is not 1 within the tolerance (a zero quaternion included).
    QuaternionNorm,
    /// A `flags` bit this protocol version does not define.
    UnknownFlags,
    /// `_reserved` is not 0 (a sender of another layout, or garbage).
    ReservedNotZero,
    /// A twist's linear or angular velocity has a NaN or infinity.
    NonFiniteTwist,
    /// A jog's velocity of a masked joint is a NaN or infinity.
    NonFiniteJog,
    /// A twist's `frame` is neither [`TwistCommand::FRAME_WORLD`] nor [`TwistCommand::FRAME_TOOL`].
    UnknownFrame,
    /// A jog's `mask` has a bit beyond the six joints.
    UnknownMaskBits,
    /// A unitless value (`FLAG_UNITLESS`) lies outside [−1, 1].
    UnitlessOutOfRange,
    /// The stamp of a velocity command is 0 (unset).
    StampZero,
    /// The stamp of a velocity command is ahead of the daemon's clock by more than a period
    /// (another clock than this host's `CLOCK_MONOTONIC`, or a pose's future time).
    StampAhead,
    /// The stamp of a velocity command is older than the stale timeout: a velocity is never
    /// taken from the past (a late-joining daemon must not replay an old twist).
    StampTooOld,
}

impl CommandError {
    /// Human text, for logs (the deadline log's `rejected` records).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::NonFinitePosition => "non-finite position",
            Self::NonFiniteQuaternion => "non-finite quaternion",
            Self::QuaternionNorm => "quaternion norm not 1 within tolerance",
            Self::UnknownFlags => "unknown flag bits",
            Self::ReservedNotZero => "reserved field not 0",
            Self::NonFiniteTwist => "non-finite twist",
            Self::NonFiniteJog => "non-finite jog velocity",
            Self::UnknownFrame => "unknown twist frame",
            Self::UnknownMaskBits => "unknown jog mask bits",
            Self::UnitlessOutOfRange => "unitless value outside [-1, 1]",
            Self::StampZero => "stamp 0 (unset)",
            Self::StampAhead => "stamp ahead of the daemon's clock by more than a period",
            Self::StampTooOld => "stamp older than the stale timeout",
        }
    }
}

impl core::fmt::Display for CommandError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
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

/// The kind of command the daemon follows ([`LoopStatus::command_kind`]): one at a time (the
/// switch rule is the daemon's, README "Command kinds"). The numbers are part of the protocol.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CommandKind {
    /// Nothing followed yet.
    #[default]
    None = 0,
    /// [`PoseCommand`]s: the tool's pose, joined into the commanded path.
    Pose = 1,
    /// [`TwistCommand`]s: the tool's velocity, integrated from the last commanded pose.
    Twist = 2,
    /// [`JointJogCommand`]s: joint velocities.
    Jog = 3,
}

impl CommandKind {
    /// Every kind, in code order.
    pub const ALL: [CommandKind; 4] = [Self::None, Self::Pose, Self::Twist, Self::Jog];

    /// The wire code.
    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    /// Decodes a wire code; `None` if this version does not know it.
    pub const fn from_u32(code: u32) -> Option<Self> {
        match code {
            0 => Some(Self::None),
            1 => Some(Self::Pose),
            2 => Some(Self::Twist),
            3 => Some(Self::Jog),
            _ => None,
        }
    }

    /// `"none"`, `"pose"`, `"twist"`, `"jog"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Pose => "pose",
            Self::Twist => "twist",
            Self::Jog => "jog",
        }
    }
}

/// Whether `stamp_ns` is a plausible stamp of a velocity command arriving at `now_ns`: not 0,
/// not ahead by more than `period_ns`, not older than `stale_timeout_ns`; the error says which.
const fn fresh_stamp(
    stamp_ns: u64,
    now_ns: u64,
    stale_timeout_ns: u64,
    period_ns: u64,
) -> Result<(), CommandError> {
    if stamp_ns == 0 {
        Err(CommandError::StampZero)
    } else if stamp_ns > now_ns.saturating_add(period_ns) {
        Err(CommandError::StampAhead)
    } else if stamp_ns.saturating_add(stale_timeout_ns) < now_ns {
        Err(CommandError::StampTooOld)
    } else {
        Ok(())
    }
}

/// Whether every value is within [−1, 1] (NaN is not).
fn unit_range(values: &[f64]) -> bool {
    values.iter().all(|v| (-1.0..=1.0).contains(v))
}

/// A velocity of the tool, from a teleop device (a space mouse, a joystick, a VR controller) to
/// the daemon: what MoveIt Servo's `TwistStamped` command is.
///
/// Published on [`ServiceNames::twist`]. The daemon integrates it, every tick, from the pose it
/// commanded last (never from the measured pose), at the tool point: `linear_m_s` moves the
/// tool point, `angular_rad_s` turns the tool about it. A twist holds until the next one; none
/// within `loop.stale-timeout-ms` stops the arm along its path, and it is never taken again
/// (the service keeps no history). The daemon limits its speed, acceleration and jerk to the
/// `[twist]` limits and slows it near singularities, the fence, self-collision and joint
/// limits (README "Twist and jog").
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("dujd.TwistCommand.v1"))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TwistCommand {
    /// The controller's sequence number (echoed in [`JointSetpoint::command_seq`]).
    pub seq: u64,
    /// When the twist was produced: `CLOCK_MONOTONIC` of the daemon's host, ns. A stamp 0, ahead
    /// of the daemon's clock by more than a period or older than `loop.stale-timeout-ms` is
    /// rejected ([`CommandError::StampZero`], [`CommandError::StampAhead`],
    /// [`CommandError::StampTooOld`]).
    pub stamp_ns: u64,
    /// Velocity of the tool point, m/s `[x, y, z]`, in `frame`'s axes (unitless in [−1, 1] of
    /// `twist.max-linear-speed` with [`TwistCommand::FLAG_UNITLESS`]).
    pub linear_m_s: [f64; 3],
    /// Angular velocity of the tool, rad/s `[x, y, z]`, in `frame`'s axes, about the tool point
    /// (unitless in [−1, 1] of `twist.max-angular-speed` with `FLAG_UNITLESS`).
    pub angular_rad_s: [f64; 3],
    /// [`TwistCommand::FRAME_WORLD`] (0) or [`TwistCommand::FRAME_TOOL`] (1).
    pub frame: u32,
    /// Bit field: [`TwistCommand::FLAG_UNITLESS`]; every other bit must be 0.
    pub flags: u32,
}

impl TwistCommand {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.TwistCommand.v1";
    /// `frame`: the axes of the world frame {W} ({B} unless the daemon's `[base]` mounts it).
    pub const FRAME_WORLD: u32 = 0;
    /// `frame`: the axes of the tool frame {T} as commanded last (they turn with the tool).
    pub const FRAME_TOOL: u32 = 1;
    /// `flags` bit 0: the velocities are fractions in [−1, 1] of the daemon's
    /// `twist.max-linear-speed` and `twist.max-angular-speed` (a joystick's axes).
    pub const FLAG_UNITLESS: u32 = 1 << 0;
    /// Every `flags` bit this version defines; the others must be 0.
    pub const KNOWN_FLAGS: u32 = Self::FLAG_UNITLESS;

    /// Checks the command as the daemon does when it arrives at `now_ns` (the protocol's
    /// rule): finite velocities (within [−1, 1] when unitless), a known frame and flags, a
    /// stamp within `stale_timeout_ns` behind and `period_ns` ahead of `now_ns`.
    pub fn check(&self, now_ns: u64, stale_timeout_ns: u64, period_ns: u64) -> Result<(), CommandError> {
        if !self.linear_m_s.iter().chain(&self.angular_rad_s).all(|v| v.is_finite()) {
            return Err(CommandError::NonFiniteTwist);
        }
        if self.frame > Self::FRAME_TOOL {
            return Err(CommandError::UnknownFrame);
        }
        if self.flags & !Self::KNOWN_FLAGS != 0 {
            return Err(CommandError::UnknownFlags);
        }
        if self.flags & Self::FLAG_UNITLESS != 0
            && !(unit_range(&self.linear_m_s) && unit_range(&self.angular_rad_s))
        {
            return Err(CommandError::UnitlessOutOfRange);
        }
        fresh_stamp(self.stamp_ns, now_ns, stale_timeout_ns, period_ns)
    }
}

/// Joint velocities, from a jog controller (a teach pendant, a commissioning tool) to the
/// daemon: MoveIt Servo's `JointJog`.
///
/// Published on [`ServiceNames::jog`]. The joints whose `mask` bit is set move at their
/// velocity, the others hold; the daemon limits each to its velocity, acceleration and jerk
/// limits, slows it near its position limits and near the fence and self-collision, and, as for
/// a twist, stops the arm when no jog arrives within `loop.stale-timeout-ms`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("dujd.JointJogCommand.v1"))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct JointJogCommand {
    /// The controller's sequence number (echoed in [`JointSetpoint::command_seq`]).
    pub seq: u64,
    /// When the jog was produced, `CLOCK_MONOTONIC`, ns (the rule of [`TwistCommand::stamp_ns`]).
    pub stamp_ns: u64,
    /// Joint velocities `[q1, q2, q3, θ4, θ5, θ6]`: rad/s (revolute) or m/s (prismatic); unitless
    /// in [−1, 1] of each joint's jog speed with [`JointJogCommand::FLAG_UNITLESS`]. A joint
    /// whose `mask` bit is clear holds, whatever its slot holds.
    pub velocities: [f64; 6],
    /// Bit `i` (0–5): joint `i` is jogged ([`JointJogCommand::MASK_ALL`]); bits 6–31 must be 0.
    pub mask: u32,
    /// Bit field: [`JointJogCommand::FLAG_UNITLESS`]; every other bit must be 0.
    pub flags: u32,
}

impl JointJogCommand {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.JointJogCommand.v1";
    /// `mask` with every joint.
    pub const MASK_ALL: u32 = 0x3f;
    /// `flags` bit 0: the velocities are fractions in [−1, 1] of each joint's jog speed (the
    /// fastest jog: 0.98 of its velocity limit, the rest the generator's margin).
    pub const FLAG_UNITLESS: u32 = 1 << 0;
    /// Every `flags` bit this version defines; the others must be 0.
    pub const KNOWN_FLAGS: u32 = Self::FLAG_UNITLESS;

    /// Whether joint `i` is jogged; `false` for `i >= 6`.
    pub const fn jogged(&self, i: usize) -> bool {
        i < 6 && self.mask & (1 << i) != 0
    }

    /// Checks the command as the daemon does when it arrives at `now_ns` (the protocol's
    /// rule): finite velocities for the masked joints (within [−1, 1] when unitless), no
    /// unknown mask or flag bit, a stamp as [`TwistCommand::check`] wants it.
    pub fn check(&self, now_ns: u64, stale_timeout_ns: u64, period_ns: u64) -> Result<(), CommandError> {
        let masked = |i: &usize| self.jogged(*i);
        if !(0..6).filter(masked).all(|i| self.velocities[i].is_finite()) {
            return Err(CommandError::NonFiniteJog);
        }
        if self.mask & !Self::MASK_ALL != 0 {
            return Err(CommandError::UnknownMaskBits);
        }
        if self.flags & !Self::KNOWN_FLAGS != 0 {
            return Err(CommandError::UnknownFlags);
        }
        if self.flags & Self::FLAG_UNITLESS != 0
            && !(0..6).filter(masked).all(|i| (-1.0..=1.0).contains(&self.velocities[i]))
        {
            return Err(CommandError::UnitlessOutOfRange);
        }
        fresh_stamp(self.stamp_ns, now_ns, stale_timeout_ns, period_ns)
    }
}

/// The joint setpoint the daemon publishes every tick: motion a drive accepts.
///
/// Published on [`ServiceNames::setpoint`], once per period. `positions`, `velocities` and
/// `accelerations` are one consistent point of a jerk-limited trajectory: the velocity,
/// acceleration and jerk limits hold between consecutive setpoints, so a drive with position
/// and velocity modes may use `velocities` and `accelerations` as feed-forward. `status` says
/// how the point was obtained; when no valid solution exists, or the drive faulted, the daemon
/// keeps publishing, with a status that says why (a controlled stop to rest, then holding).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("dujd.JointSetpoint.v4"))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct JointSetpoint {
    /// The daemon's own sequence number, +1 every published setpoint (first: 1). With
    /// `loop.start-from = "state"` nothing is published, and nothing counted, until the first
    /// fresh joint state.
    pub seq: u64,
    /// The stream's own time, `CLOCK_MONOTONIC`, ns: the previous setpoint's stamp plus exactly
    /// one period. The motion between two consecutive setpoints is one period of motion
    /// whatever the host did between the two ticks, so a drive taking one setpoint per cycle
    /// and a checker differencing at the stamps see the same stream. Until the daemon's first
    /// stall in motion it is the tick's nominal time (the period boundary the tick belongs to,
    /// not when it was sent); after one it lags the nominal grid by the stalled time, and is
    /// set back to the tick's nominal time when the arm is at rest (this setpoint and the one
    /// before at rest at the same position).
    pub stamp_ns: u64,
    /// When this setpoint was sent (the clock just before the send): `CLOCK_MONOTONIC`, ns.
    /// `published_ns - stamp_ns` is the tick's lateness plus its work.
    pub published_ns: u64,
    /// The `seq` of the command this setpoint answers ([`PoseCommand::seq`], or a twist's or a
    /// jog's: [`LoopStatus::command_kind`] says which kind is followed); 0 if none yet.
    pub command_seq: u64,
    /// The `stamp_ns` of the command this setpoint answers, ns; 0 if none yet.
    pub command_stamp_ns: u64,
    /// Joint positions `[q1, q2, q3, θ4, θ5, θ6]`: rad for revolute joints, m for prismatic
    /// ones.
    pub positions: [f64; 6],
    /// Joint velocities at `stamp_ns`, same order: rad/s for revolute joints, m/s for
    /// prismatic ones.
    pub velocities: [f64; 6],
    /// Joint accelerations at `stamp_ns`, same order: rad/s² for revolute joints, m/s² for
    /// prismatic ones (feed-forward for drives with position and velocity modes).
    pub accelerations: [f64; 6],
    /// Cartesian position error of the published point: the distance between the commanded tool
    /// point (the command's position; for a twist, the pose it integrated to) and the forward
    /// kinematics of `positions` at the tool point, m. It includes the trajectory
    /// generator's lag while [`JointSetpoint::FLAG_MOTION_LIMITED`] is set. NaN during a
    /// controlled stop, except `unreachable` and `not-converged`: the closest solution's error.
    pub cpe_m: f64,
    /// Determinant of the 6×6 manipulator Jacobian at `positions` (mixed units; its magnitude
    /// measures the distance to a singularity, 0 at one).
    pub det_j: f64,
    /// A [`SetpointStatus`] code (see [`SetpointStatus::from_u32`]).
    pub status: u32,
    /// The 1-based inverse-kinematics solution branch used; 0 = none.
    pub branch: u32,
    /// Solver work behind this setpoint's branch, count: its Position/Orientation Iteration
    /// (POI, Section 4.3 of NASA TM-104212) passes, the zero-offset pass counted as the first,
    /// plus the evaluations the complete search spent on its root when the setpoint came from a
    /// full solve; 0 when no solve ran (a stop, a held setpoint).
    pub iterations: u32,
    /// Bit field: [`JointSetpoint::FLAG_MOTION_LIMITED`], [`JointSetpoint::FLAG_POSITION_LIMITED`],
    /// [`JointSetpoint::FLAG_STOPPING`], [`JointSetpoint::FLAG_EXTRAPOLATED`],
    /// [`JointSetpoint::FLAG_REMOTE_COMMAND`], [`JointSetpoint::FLAG_SPEED_LIMITED`]; other bits
    /// are 0 (a reader ignores bits it does not know).
    pub flags: u32,
    /// The time on the commanded path whose pose was this tick's IK target, `CLOCK_MONOTONIC`,
    /// ns: the tick's nominal time less `loop.command-delay-ms`, or behind that while the
    /// daemon takes back a stall (the path is then followed from where the arm was, slightly
    /// faster, until it is on time again). 0 when the tick followed no target (a stop, or
    /// waiting). A checker compares the setpoint with the path at this time.
    pub path_time_ns: u64,
    /// Forward kinematics of `positions` at the tool point: the position of the {T} origin in the
    /// world frame {W}, m, `[x, y, z]` (the frame and conventions of [`PoseCommand::position_m`];
    /// with `[tool]` and `[base]` the identity, the {H} origin in {B}). Set on every published
    /// setpoint, whatever its status: where this setpoint puts the tool.
    pub tool_position_m: [f64; 3],
    /// Orientation of {T} in {W} at `positions`, a unit quaternion `[x, y, z, w]` (scalar last,
    /// the convention of [`PoseCommand::orientation_xyzw`]; its sign is not chosen to match the
    /// command's: `q` and `-q` are the same orientation).
    pub tool_orientation_xyzw: [f64; 4],
}

impl JointSetpoint {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.JointSetpoint.v4";
    /// `flags` bit 0: the published point is not the IK solution: the velocity, acceleration
    /// or jerk limits did not let it arrive this tick.
    pub const FLAG_MOTION_LIMITED: u32 = 1 << 0;
    /// `flags` bit 1: at least one joint was clamped by its position limit.
    pub const FLAG_POSITION_LIMITED: u32 = 1 << 1;
    /// `flags` bit 2: a controlled stop is under way: the arm is decelerating to rest.
    pub const FLAG_STOPPING: u32 = 1 << 2;
    /// `flags` bit 3: no command for this point of the path had arrived (the controller is later
    /// than `loop.command-delay-ms`): the tick followed the path extrapolated past the newest
    /// command.
    pub const FLAG_EXTRAPOLATED: u32 = 1 << 3;
    /// `flags` bit 4: the command this setpoint answers (`command_seq`) came from the remote
    /// command service (`remote/pose_command`, a controller on another host through the
    /// tunnel), not from the local controller.
    pub const FLAG_REMOTE_COMMAND: u32 = 1 << 4;
    /// `flags` bit 5: the twist or jog answered asked for more than the configured speed
    /// (`[twist]` limits, the joints' velocity limits): it was scaled down to them, its
    /// direction kept.
    pub const FLAG_SPEED_LIMITED: u32 = 1 << 5;
    /// Every `flags` bit this version defines.
    pub const KNOWN_FLAGS: u32 = Self::FLAG_MOTION_LIMITED
        | Self::FLAG_POSITION_LIMITED
        | Self::FLAG_STOPPING
        | Self::FLAG_EXTRAPOLATED
        | Self::FLAG_REMOTE_COMMAND
        | Self::FLAG_SPEED_LIMITED;

    /// `status` decoded; `None` for a code this version does not know.
    pub fn setpoint_status(&self) -> Option<SetpointStatus> {
        SetpointStatus::from_u32(self.status)
    }
}

/// The measured joint state the robot's driver publishes.
///
/// Published on [`ServiceNames::state`] by the one driver (a real drive's bridge or a
/// simulation), at the drive's rate; the daemon reads the newest each tick. A value the drive
/// could not measure has its `valid` bit clear (and any number in its slot).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("dujd.JointState.v1"))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct JointState {
    /// The driver's sequence number, +1 per message (first: 1).
    pub seq: u64,
    /// When the state was measured (not when it was sent): `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// Measured joint positions `[q1, q2, q3, θ4, θ5, θ6]`: rad for revolute joints, m for
    /// prismatic ones.
    pub positions: [f64; 6],
    /// Measured joint velocities, same order: rad/s for revolute joints, m/s for prismatic
    /// ones.
    pub velocities: [f64; 6],
    /// Bit field, unitless: bit `i` (0–5) set = `positions[i]` is valid, bit `8 + i` (8–13)
    /// set = `velocities[i]` is valid ([`JointState::VALID_POSITIONS`],
    /// [`JointState::VALID_VELOCITIES`]); other bits are 0.
    pub valid: u32,
    /// Explicit padding to the 8-byte alignment; write 0, ignore on read.
    pub _reserved: u32,
}

impl JointState {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.JointState.v1";
    /// `valid` with every position bit (0–5) set.
    pub const VALID_POSITIONS: u32 = 0x3f;
    /// `valid` with every velocity bit (8–13) set.
    pub const VALID_VELOCITIES: u32 = 0x3f00;

    /// Whether `positions[i]` is valid; `false` for `i >= 6`.
    pub const fn position_valid(&self, i: usize) -> bool {
        i < 6 && self.valid & (1 << i) != 0
    }

    /// Whether `velocities[i]` is valid; `false` for `i >= 6`.
    pub const fn velocity_valid(&self, i: usize) -> bool {
        i < 6 && self.valid & (1 << (8 + i)) != 0
    }
}

/// The daemon's loop health, published about every 100 ms.
///
/// Published on [`ServiceNames::status`]. Counters are totals since the daemon started; the
/// percentile arrays cover the last window of `window_ticks` ticks.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("dujd.LoopStatus.v5"))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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
    /// Commands rejected as malformed, count (each command, checked as it arrives).
    pub rejected_commands: u64,
    /// Commands solved and found to have no reachable solution, count. A tick solves one pose
    /// (the commanded path's, the newest command's when the delay is 0), so of several commands
    /// in one tick only that one is solved and counted; each command once.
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
    /// Stalls of the loop longer than `loop.stall-timeout-ms` (or path lags beyond it), count:
    /// each a `stalled` fault (a controlled stop) unless a fault was already under way.
    pub stall_faults: u64,
    /// The longest time the loop lost between two ticks (periods skipped), ns.
    pub longest_stall_ns: u64,
    /// How far the latest setpoint's `stamp_ns` lags the tick's nominal time, ns: 0 until a
    /// stall in motion; set back to 0 at rest.
    pub stamp_lag_ns: u64,
    /// How far the path time (`JointSetpoint::path_time_ns`) lags the nominal time less
    /// `command_delay_ns`, ns: a stall being taken back.
    pub path_lag_ns: u64,
    /// The delay the commanded path is followed at, ns: at least `loop.command-delay-ms`, longer
    /// while the controller's commands arrive later (at most `loop.command-delay-max-ms`).
    pub command_delay_ns: u64,
    /// The controller's period as its stamps show it, ns (0: not estimated yet).
    pub command_period_ns: u64,
    /// The spread of the controller's stamps around its period's grid, ns (0: not estimated).
    pub command_jitter_ns: u64,
    /// The estimated offset of a remote controller's clock to this host's (plus the link's
    /// smallest latency), ns; 0 without remote commands.
    pub remote_clock_offset_ns: i64,
    /// Where the followed controller's commands are placed on the path: 0 at their stamps, 1 on
    /// the grid estimated from their stamps (a controller that stamps its send time).
    pub command_clock: u32,
    /// The kind of command followed ([`CommandKind`]): 0 none yet, 1 pose, 2 twist, 3 jog.
    pub command_kind: u32,
    /// The latest setpoint's [`JointSetpoint::tool_position_m`]: the tool point in {W}, m
    /// (`[NaN; 3]` before the first setpoint).
    pub tool_position_m: [f64; 3],
    /// The latest setpoint's [`JointSetpoint::tool_orientation_xyzw`]: {T} in {W}, unit
    /// quaternion `[x, y, z, w]` (`[NaN; 4]` before the first setpoint).
    pub tool_orientation_xyzw: [f64; 4],
    /// The twist and jog (teleop) counters, at offsets 304 to 359 (module docs' table).
    pub teleop: TeleopCounters,
}

/// Declares [`TeleopCounters`] from its one field list: the struct, [`TeleopCounters::NAMES`]
/// and [`TeleopCounters::values`] in declaration (= memory) order, so a name, a value and an
/// offset cannot drift apart.
macro_rules! teleop_counters {
    ($(#[$doc:meta])* pub struct $ty:ident { $($(#[$field_doc:meta])* pub $field:ident: u64,)+ }) => {
        $(#[$doc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
        #[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        pub struct $ty {
            $($(#[$field_doc])* pub $field: u64,)+
        }

        impl $ty {
            /// The field names, in declaration (= memory) order: the keys of [`Self::values`].
            pub const NAMES: [&'static str; 7] = [$(stringify!($field)),+];

            /// The counts, in the order of [`Self::NAMES`].
            pub const fn values(&self) -> [u64; 7] {
                [$(self.$field),+]
            }

            /// The counters with these counts, in the order of [`Self::NAMES`].
            pub const fn from_values(values: [u64; 7]) -> Self {
                let [$($field),+] = values;
                Self { $($field),+ }
            }

            /// Each count of `self` and `other` combined by `f` (`u64::saturating_add`: the
            /// counters of several daemons; `u64::saturating_sub`: what a window added).
            pub fn zip_with(self, other: Self, f: impl Fn(u64, u64) -> u64) -> Self {
                Self { $($field: f(self.$field, other.$field)),+ }
            }
        }
    };
}

teleop_counters! {
    /// The twist and jog (teleop) counters: totals since the daemon started, all zero in a run
    /// that followed only poses.
    ///
    /// One struct wherever they travel: [`LoopStatus::teleop`] (its last 56 bytes; a foreign
    /// mirror reads the seven `u64` in place, and [`layout`] lists them so), the deadline log's
    /// `teleop` totals, `duj-client`'s report and the ROS 2 diagnostics (their keys:
    /// [`TeleopCounters::NAMES`]).
    pub struct TeleopCounters {
        /// Twist or jog commands (or poses) of another kind than the one followed, refused by
        /// the switch rule, count.
        pub kind_refused_commands: u64,
        /// Take-overs of one command kind by another, count.
        pub kind_switches: u64,
        /// Ticks a twist or jog was slowed by a guard (a `decelerate-*` mode), count.
        pub guard_decelerate_ticks: u64,
        /// Ticks a guard held the motion (a `halt-*` mode), count.
        pub guard_halt_ticks: u64,
        /// Brakes of the guard on the published setpoints (a margin would have broken), count.
        pub guard_stops: u64,
        /// Setpoints answering a twist or jog faster than the limits allow
        /// ([`JointSetpoint::FLAG_SPEED_LIMITED`]), count.
        pub speed_limited_ticks: u64,
        /// Failed receives on `twist_command` and `joint_jog_command` (the tick went on
        /// without a new command), count.
        pub velocity_receive_errors: u64,
    }
}

impl TeleopCounters {
    /// Whether any count is above 0 (the run followed twists or jogs in a way that left counts).
    pub fn any(&self) -> bool {
        self.values().iter().any(|&v| v > 0)
    }
}

impl LoopStatus {
    /// The iceoryx2 type name (the same literal as the `#[type_name]` attribute).
    pub const TYPE_NAME: &'static str = "dujd.LoopStatus.v5";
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

    /// `command_kind` decoded; `None` for a code this version does not know.
    pub fn kind(&self) -> Option<CommandKind> {
        CommandKind::from_u32(self.command_kind)
    }
}

// The protocol sizes, checked by the compiler: a field change that adds implicit padding or
// changes a size fails the build (the field-by-field check lives in `layout`'s tests).
const _: () = assert!(core::mem::size_of::<PoseCommand>() == 80);
const _: () = assert!(core::mem::align_of::<PoseCommand>() == 8);
const _: () = assert!(core::mem::size_of::<JointSetpoint>() == 280);
const _: () = assert!(core::mem::align_of::<JointSetpoint>() == 8);
const _: () = assert!(core::mem::size_of::<LoopStatus>() == 360);
const _: () = assert!(core::mem::offset_of!(LoopStatus, teleop) == 304);
const _: () = assert!(core::mem::size_of::<TeleopCounters>() == 56);
const _: () = assert!(core::mem::align_of::<LoopStatus>() == 8);
const _: () = assert!(core::mem::size_of::<JointState>() == 120);
const _: () = assert!(core::mem::align_of::<JointState>() == 8);
const _: () = assert!(core::mem::size_of::<TwistCommand>() == 72);
const _: () = assert!(core::mem::align_of::<TwistCommand>() == 8);
const _: () = assert!(core::mem::size_of::<JointJogCommand>() == 72);
const _: () = assert!(core::mem::align_of::<JointJogCommand>() == 8);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_sizes_match_the_protocol() {
        assert_eq!(core::mem::size_of::<PoseCommand>(), 80);
        assert_eq!(core::mem::size_of::<JointSetpoint>(), 280);
        assert_eq!(core::mem::size_of::<LoopStatus>(), 360);
        assert_eq!(core::mem::size_of::<JointState>(), 120);
        assert_eq!(core::mem::size_of::<TwistCommand>(), 72);
        assert_eq!(core::mem::size_of::<JointJogCommand>(), 72);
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
    fn setpoint_flags_are_bits_0_to_5() {
        assert_eq!(
            [
                JointSetpoint::FLAG_MOTION_LIMITED,
                JointSetpoint::FLAG_POSITION_LIMITED,
                JointSetpoint::FLAG_STOPPING,
                JointSetpoint::FLAG_EXTRAPOLATED,
                JointSetpoint::FLAG_REMOTE_COMMAND,
                JointSetpoint::FLAG_SPEED_LIMITED,
            ],
            [1, 2, 4, 8, 16, 32]
        );
        assert_eq!(JointSetpoint::KNOWN_FLAGS, 0b11_1111);
    }

    const NOW: u64 = 10_000_000_000;
    const STALE: u64 = 100_000_000;
    const PERIOD: u64 = 1_000_000;

    fn twist() -> TwistCommand {
        TwistCommand {
            seq: 1,
            stamp_ns: NOW,
            linear_m_s: [0.1, 0.0, -0.05],
            angular_rad_s: [0.0, 0.2, 0.0],
            ..TwistCommand::default()
        }
    }

    #[test]
    fn a_twist_is_checked_field_by_field_and_its_stamp_must_be_fresh() {
        assert_eq!(twist().check(NOW, STALE, PERIOD), Ok(()));
        let bad = |f: fn(&mut TwistCommand)| {
            let mut c = twist();
            f(&mut c);
            c.check(NOW, STALE, PERIOD)
        };
        assert_eq!(bad(|c| c.linear_m_s[2] = f64::NAN), Err(CommandError::NonFiniteTwist));
        assert_eq!(bad(|c| c.angular_rad_s[0] = f64::NEG_INFINITY), Err(CommandError::NonFiniteTwist));
        assert_eq!(bad(|c| c.linear_m_s[0] = 1e6), Ok(()), "fast is the daemon's to limit, not malformed");
        assert_eq!(bad(|c| c.frame = TwistCommand::FRAME_TOOL), Ok(()));
        assert_eq!(bad(|c| c.frame = 2), Err(CommandError::UnknownFrame));
        assert_eq!(bad(|c| c.frame = u32::MAX), Err(CommandError::UnknownFrame));
        assert_eq!(bad(|c| c.flags = 1 << 3), Err(CommandError::UnknownFlags));
        assert_eq!(bad(|c| c.flags = TwistCommand::FLAG_UNITLESS), Ok(()));
        assert_eq!(
            bad(|c| {
                c.flags = TwistCommand::FLAG_UNITLESS;
                c.angular_rad_s[1] = 1.5;
            }),
            Err(CommandError::UnitlessOutOfRange)
        );
        assert_eq!(bad(|c| c.stamp_ns = 0), Err(CommandError::StampZero));
        assert_eq!(bad(|c| c.stamp_ns = NOW - STALE), Ok(()));
        assert_eq!(bad(|c| c.stamp_ns = NOW - STALE - 1), Err(CommandError::StampTooOld));
        assert_eq!(bad(|c| c.stamp_ns = NOW + PERIOD), Ok(()));
        assert_eq!(bad(|c| c.stamp_ns = NOW + PERIOD + 1), Err(CommandError::StampAhead));
        assert_eq!(bad(|c| c.stamp_ns = u64::MAX), Err(CommandError::StampAhead));
    }

    #[test]
    fn a_jog_checks_only_the_masked_joints_and_knows_six_mask_bits() {
        let jog = JointJogCommand {
            stamp_ns: NOW,
            velocities: [0.1, f64::NAN, 0.0, 0.0, 2.0, 0.0],
            mask: 0b1_0001,
            ..JointJogCommand::default()
        };
        assert_eq!(jog.check(NOW, STALE, PERIOD), Ok(()), "joint 2's NaN is not jogged");
        assert!(jog.jogged(0) && !jog.jogged(1) && jog.jogged(4) && !jog.jogged(6));
        let with = |f: fn(&mut JointJogCommand)| {
            let mut c = jog;
            f(&mut c);
            c.check(NOW, STALE, PERIOD)
        };
        assert_eq!(with(|c| c.mask |= 0b10), Err(CommandError::NonFiniteJog));
        assert_eq!(with(|c| c.mask = 1 << 6), Err(CommandError::UnknownMaskBits));
        assert_eq!(with(|c| c.flags = 2), Err(CommandError::UnknownFlags));
        assert_eq!(with(|c| c.flags = JointJogCommand::FLAG_UNITLESS), Err(CommandError::UnitlessOutOfRange));
        assert_eq!(
            with(|c| {
                c.flags = JointJogCommand::FLAG_UNITLESS;
                c.velocities[4] = -1.0;
            }),
            Ok(())
        );
        assert_eq!(with(|c| c.stamp_ns = NOW + 2 * PERIOD), Err(CommandError::StampAhead));
        assert_eq!(with(|c| c.stamp_ns = 0), Err(CommandError::StampZero));
        assert_eq!(with(|c| c.stamp_ns = NOW - STALE - 1), Err(CommandError::StampTooOld));
        assert_eq!(with(|c| c.mask = 0), Ok(()), "no joint jogged: every joint holds");
    }

    #[test]
    fn command_kinds_round_trip_through_their_codes() {
        for (i, k) in CommandKind::ALL.iter().enumerate() {
            assert_eq!(k.as_u32(), i as u32);
            assert_eq!(CommandKind::from_u32(k.as_u32()), Some(*k));
        }
        assert_eq!(CommandKind::from_u32(4), None);
        assert_eq!(CommandKind::ALL.map(CommandKind::as_str), ["none", "pose", "twist", "jog"]);
        let status = LoopStatus { command_kind: 2, ..LoopStatus::default() };
        assert_eq!(status.kind(), Some(CommandKind::Twist));
    }

    #[test]
    fn a_command_is_checked_field_by_field_and_its_quaternion_normalised() {
        let good = PoseCommand { orientation_xyzw: [0.0, 0.0, 0.0, 1.0005], ..PoseCommand::default() };
        assert_eq!(good.check(1e-3), Ok([0.0, 0.0, 0.0, 1.0]));
        let bad = |f: fn(&mut PoseCommand)| {
            let mut c = PoseCommand::default();
            f(&mut c);
            c.check(1e-3)
        };
        assert_eq!(bad(|c| c.position_m[1] = f64::NAN), Err(CommandError::NonFinitePosition));
        assert_eq!(bad(|c| c.orientation_xyzw[0] = f64::INFINITY), Err(CommandError::NonFiniteQuaternion));
        assert_eq!(bad(|c| c.orientation_xyzw = [0.0; 4]), Err(CommandError::QuaternionNorm));
        assert_eq!(bad(|c| c.orientation_xyzw[3] = 1.1), Err(CommandError::QuaternionNorm));
        assert_eq!(bad(|c| c.flags = 1 << 9), Err(CommandError::UnknownFlags));
        assert_eq!(bad(|c| c._reserved = 1), Err(CommandError::ReservedNotZero));
    }

    #[test]
    fn pose_command_knows_only_the_branch_change_flag() {
        let mut c = PoseCommand::default();
        assert!(!c.allows_branch_change());
        assert_eq!(c.unknown_flags(), 0);
        c.flags = PoseCommand::FLAG_ALLOW_BRANCH_CHANGE;
        assert!(c.allows_branch_change());
        assert_eq!(c.unknown_flags(), 0);
        c.flags |= 1 << 5;
        assert_eq!(c.unknown_flags(), 1 << 5);
        assert_eq!(PoseCommand::KNOWN_FLAGS, 1);
    }

    #[test]
    fn joint_state_valid_bits_are_positions_0_to_5_and_velocities_8_to_13() {
        let all = JointState {
            valid: JointState::VALID_POSITIONS | JointState::VALID_VELOCITIES,
            ..JointState::default()
        };
        assert!((0..6).all(|i| all.position_valid(i) && all.velocity_valid(i)));
        assert!(!all.position_valid(6) && !all.velocity_valid(6) && !all.position_valid(usize::MAX));

        let some = JointState { valid: (1 << 2) | (1 << (8 + 4)), ..JointState::default() };
        let positions: Vec<usize> = (0..6).filter(|&i| some.position_valid(i)).collect();
        let velocities: Vec<usize> = (0..6).filter(|&i| some.velocity_valid(i)).collect();
        assert_eq!((positions, velocities), (vec![2], vec![4]));

        assert!((0..6).all(|i| !JointState::default().position_valid(i)), "default: nothing valid");
        assert_eq!(JointState::VALID_POSITIONS & JointState::VALID_VELOCITIES, 0);
    }
}
