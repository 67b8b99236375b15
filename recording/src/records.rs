//! What the loop hands the recorder each tick, as plain `Copy` data (the ring's items), and the
//! run's description and end totals the recording carries besides.
//!
//! The loop pushes one tick's [`Record`]s together, or none of them (the ring's free slots
//! are checked first and counted as a lost tick when short): a recording holds whole ticks
//! only, so that `dujd replay` can tell a lost tick from a changed one.

use messages::{JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, TwistCommand};
use serde::{Deserialize, Serialize};

/// One tick's times and what the controller was given besides the messages (see the schema
/// [`crate::schemas::TICK_TEXT`] for each field). Absolute times, CLOCK_MONOTONIC ns; the
/// phases are derived from them when written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TickRecord {
    /// Grid index.
    pub tick: u64,
    /// 1 + the periods skipped before this tick.
    pub periods: u64,
    /// The tick's period boundary.
    pub nominal_ns: u64,
    /// When the loop woke.
    pub woke_ns: u64,
    /// Compute start: the controller's `now_ns`.
    pub now_ns: u64,
    /// Publish start.
    pub publish_ns: u64,
    /// End of the tick.
    pub finished_ns: u64,
    /// How often the full solve asked the budget.
    pub budget_asked: u32,
    /// How often the budget said yes.
    pub budget_granted: u32,
    /// Pose commands handed to the controller.
    pub commands: u32,
    /// Joint states handed to the controller.
    pub states: u32,
    /// The tick's status code.
    pub status: u32,
    /// A setpoint was published.
    pub published: bool,
    /// The commands came from the remote copy.
    pub remote: bool,
    /// A controlled stop for a stop signal or the end of the run.
    pub shutting_down: bool,
    /// Finished after its deadline.
    pub missed: bool,
}

/// One item of the loop's ring to the recorder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record {
    /// A pose command the tick `tick` received.
    Command {
        /// Grid index.
        tick: u64,
        /// As received.
        command: PoseCommand,
    },
    /// A twist command the tick `tick` received.
    Twist {
        /// Grid index.
        tick: u64,
        /// As received.
        twist: TwistCommand,
    },
    /// A joint jog command the tick `tick` received.
    Jog {
        /// Grid index.
        tick: u64,
        /// As received.
        jog: JointJogCommand,
    },
    /// A joint state the tick `tick` received.
    State {
        /// Grid index.
        tick: u64,
        /// As received.
        state: JointState,
    },
    /// The status the tick `tick` published.
    Status {
        /// Grid index.
        tick: u64,
        /// As published.
        status: LoopStatus,
    },
    /// The tick itself, last of its items, with its setpoint (as published; meaningful only
    /// when `tick.published`).
    Tick {
        /// Times and inputs.
        tick: TickRecord,
        /// The setpoint.
        setpoint: JointSetpoint,
    },
}

impl Record {
    /// The grid index of the tick this item belongs to.
    pub fn tick(&self) -> u64 {
        match self {
            Record::Command { tick, .. }
            | Record::Twist { tick, .. }
            | Record::Jog { tick, .. }
            | Record::State { tick, .. }
            | Record::Status { tick, .. } => *tick,
            Record::Tick { tick, .. } => tick.tick,
        }
    }
}

/// The configured motion limits, per joint (rad or m; see [`crate::schemas::LIMITS_TEXT`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// Lowest position (`-inf`: unlimited).
    pub position_min: [f64; 6],
    /// Highest position (`inf`: unlimited).
    pub position_max: [f64; 6],
    /// Largest |velocity|.
    pub velocity: [f64; 6],
    /// Largest |acceleration|.
    pub acceleration: [f64; 6],
    /// Largest |jerk|.
    pub jerk: [f64; 6],
}

/// What a run was, written once at the start (MCAP metadata `dujd`, the config text as the
/// attachment `config.toml`).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingInfo {
    /// The dujd that recorded it (`CARGO_PKG_VERSION`).
    pub dujd_version: String,
    /// The manipulator's name.
    pub manipulator: String,
    /// The config file's path as given.
    pub config_path: String,
    /// The config file's text, exactly.
    pub config_text: String,
    /// `loop.start-from` in effect (`state` or `home`: `--start-from` overrides the file).
    pub start_from: String,
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Period, ns.
    pub period_ns: u64,
    /// Added to a CLOCK_MONOTONIC time to give the MCAP log time (wall clock, ns since the
    /// Unix epoch), read once at the start.
    pub wall_offset_ns: u64,
    /// When the recording started, CLOCK_MONOTONIC ns.
    pub start_ns: u64,
}

/// The recording's totals, written when it is closed (MCAP metadata `dujd.end`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordingEnd {
    /// Ticks written.
    pub ticks: u64,
    /// Ticks the loop could not hand over (the ring was full): not in the recording.
    pub ticks_lost: u64,
    /// Items that could not be written (a write failed; the recording stopped there).
    pub write_errors: u64,
}
