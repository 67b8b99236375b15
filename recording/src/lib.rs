//! dujd-recording: the flight recorder's format. `dujd run --record FILE.mcap` writes every
//! input of a run (each pose command and joint state as received), every tick's times and what
//! its controller was given, and every output (setpoints, status, the deadline log), so that
//! `dujd replay` runs the controller again on exactly those inputs and `dujd review` reports on
//! the run from the one file. The file is [MCAP](https://mcap.dev) (rosbag2's storage and
//! Foxglove's native format), messages in CDR with `ros2msg` schemas ([`schemas`]), so
//! Foxglove, the `mcap` CLI, `rosbags` and PlotJuggler open it without dujd.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/dujd/tick` | `dujd_msgs/msg/Tick` | every tick: wake, nominal time, phases, the budget's answers, status |
//! | `/dujd/pose_command` | `dujd_msgs/msg/PoseCommand` | every command a tick received, exactly |
//! | `/dujd/joint_state` | `dujd_msgs/msg/JointState` | every joint state a tick received, exactly |
//! | `/dujd/twist_command` | `dujd_msgs/msg/TwistCommand` | every twist a tick received, exactly |
//! | `/dujd/joint_jog_command` | `dujd_msgs/msg/JointJogCommand` | every joint jog a tick received, exactly |
//! | `/dujd/joint_setpoint` | `dujd_msgs/msg/JointSetpoint` | every published setpoint |
//! | `/dujd/loop_status` | `dujd_msgs/msg/LoopStatus` | every published status |
//! | `/dujd/limits` | `dujd_msgs/msg/Limits` | the motion limits, once a second |
//! | `/dujd/deadline_log` | `dujd_msgs/msg/DeadlineLogLine` | every deadline-log line (`string line`: the JSON of the log file) |
//! | `/dujd/ros/pose_command` | `geometry_msgs/msg/PoseStamped` | the commands, for ROS tools (frame `base`) |
//! | `/dujd/ros/joint_states` | `sensor_msgs/msg/JointState` | the measured joint states (NaN where a value is not valid; `velocity` empty, as ROS has it, when none is) |
//! | `/dujd/ros/joint_setpoints` | `sensor_msgs/msg/JointState` | the setpoints' positions and velocities |
//!
//! The run's description (dujd's version, the manipulator, `start-from`, rate, the clock
//! offset) is the MCAP metadata record `dujd`, the config file's text the attachment
//! `config.toml`, and the totals (ticks written and lost) the metadata `dujd.end`.
//!
//! The loop thread never touches this crate's writer: it pushes [`Record`]s into a ring, and
//! the daemon's logger thread hands them to a [`Recorder`]. Each command kind (a pose, a twist, a
//! joint jog) is a [`Record`] variant with its payload, a `/dujd/...` channel whose schema is
//! generated from the payload's layout, and a field of [`RecordedTick`]; a new kind slots in the
//! same way. (Twists and jogs have no ROS view yet: a `geometry_msgs/msg/TwistStamped` channel
//! would take its type from [`dujd_ros_msgs`], which has it.)

mod cdr;
mod error;
mod reader;
mod records;
pub mod rosbag;
mod scan;
pub mod schemas;
mod writer;

pub use cdr::{decode, encode, CdrError};
pub use error::{RecordingError, StampProblem};
pub use reader::{is_mcap, Item, ReadOutcome, RecordedTick, Recording, MCAP_MAGIC};
pub use records::{Limits, Record, RecordingEnd, RecordingInfo, TickRecord};
pub use writer::{Recorder, CONFIG_ATTACHMENT, END_METADATA, FORMAT, INFO_METADATA};

/// The joint names in the ROS views (`sensor_msgs/msg/JointState.name`): the config's keys.
pub const JOINT_NAMES: [&str; 6] = ["q1", "q2", "q3", "q4", "q5", "q6"];

/// The recording's topics (the table above).
pub mod topics {
    /// Every tick.
    pub const TICK: &str = "/dujd/tick";
    /// The pose commands, exactly.
    pub const POSE_COMMAND: &str = "/dujd/pose_command";
    /// The joint states, exactly.
    pub const JOINT_STATE: &str = "/dujd/joint_state";
    /// The twist commands, exactly.
    pub const TWIST_COMMAND: &str = "/dujd/twist_command";
    /// The joint jog commands, exactly.
    pub const JOINT_JOG_COMMAND: &str = "/dujd/joint_jog_command";
    /// The setpoints.
    pub const JOINT_SETPOINT: &str = "/dujd/joint_setpoint";
    /// The status.
    pub const LOOP_STATUS: &str = "/dujd/loop_status";
    /// The limits.
    pub const LIMITS: &str = "/dujd/limits";
    /// The deadline log.
    pub const DEADLINE_LOG: &str = "/dujd/deadline_log";
    /// The commands as `geometry_msgs/msg/PoseStamped`.
    pub const ROS_POSE_COMMAND: &str = "/dujd/ros/pose_command";
    /// The joint states as `sensor_msgs/msg/JointState`.
    pub const ROS_JOINT_STATES: &str = "/dujd/ros/joint_states";
    /// The setpoints as `sensor_msgs/msg/JointState`.
    pub const ROS_JOINT_SETPOINTS: &str = "/dujd/ros/joint_setpoints";
}
