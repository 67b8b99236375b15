//! The recording's message schemas, as `ros2msg` text (what rosbag2 writes into its MCAP files,
//! and what Foxglove, the `mcap` CLI, PlotJuggler and `rosbags` decode CDR with).
//!
//! - **Standard types** where ROS 2 has one: `sensor_msgs/msg/JointState` (the measured joint
//!   state and the setpoints, as a ROS 2 tool shows them) and `geometry_msgs/msg/PoseStamped`
//!   (the pose commands), with their dependencies, as in ROS 2 Humble.
//! - **dujd's own types**, `dujd_msgs/msg/*`: each protocol payload exactly as the loop saw it,
//!   after a leading `uint64 tick` (the loop tick, the grid index the deadline log uses). Their
//!   text is generated from the payloads' layout ([`messages::layout::describe`]: the field
//!   names, order and kinds the compiler laid out), so it cannot disagree with the structs; the
//!   fields' units and frames are the README's "Messages" tables. The twist and joint-jog
//!   commands get theirs by the same rule, and so would a new payload. `dujd_msgs/msg/Tick` (the loop's times
//!   and what the controller was given) and `dujd_msgs/msg/Limits` are written here, commented.
//!
//! Field names follow ROS 2's rule (lower case, starting with a letter): a payload's `_reserved`
//! is `reserved`.

use messages::layout::{describe, TypeLayout};

/// The separator between a schema's definitions (rosbag2's and `ros2 interface show`'s).
const SEPARATOR: &str = "================================================================================";

const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE_ROS: &str = "sensor_msgs/msg/JointState";
/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED_ROS: &str = "geometry_msgs/msg/PoseStamped";

/// The `ros2msg` text of `sensor_msgs/msg/JointState`.
pub fn joint_state_ros() -> String {
    let top =
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
    join(&[top, HEADER, TIME])
}

/// The `ros2msg` text of `geometry_msgs/msg/PoseStamped`.
pub fn pose_stamped_ros() -> String {
    join(&[
        "std_msgs/Header header\nPose pose\n",
        HEADER,
        TIME,
        "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n",
        "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n",
        "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    ])
}

fn join(parts: &[&str]) -> String {
    parts.join(&format!("{SEPARATOR}\n"))
}

/// The schema name of a payload's recorded form: `dujd_msgs/msg/PoseCommand`.
pub fn payload_schema_name(rust_name: &str) -> String {
    format!("dujd_msgs/msg/{rust_name}")
}

/// The `ros2msg` text of a payload's recorded form: `uint64 tick`, then its fields in order
/// (module docs). `None` for a type `messages` does not describe.
pub fn payload_schema(rust_name: &str) -> Option<String> {
    describe().into_iter().find(|t| t.rust_name == rust_name).map(|t| payload_text(&t))
}

fn payload_text(t: &TypeLayout) -> String {
    let mut out = format!(
        "# {} exactly as dujd's loop saw it, after the loop tick (grid index) it belongs to.\n\
         # Fields, units and frames: dujd's README, \"Messages\". Times are CLOCK_MONOTONIC ns.\n\
         uint64 tick\n",
        t.type_name
    );
    for f in &t.fields {
        let (base, array) =
            f.kind.split_once('[').map_or((f.kind.as_str(), ""), |(b, _)| (b, &f.kind[b.len()..]));
        let ros = match base {
            "u64" => "uint64",
            "u32" => "uint32",
            "i64" => "int64",
            "i32" => "int32",
            "f64" => "float64",
            "f32" => "float32",
            other => other,
        };
        out.push_str(&format!("{ros}{array} {}\n", f.name.trim_start_matches('_')));
    }
    out
}

/// `dujd_msgs/msg/Tick`.
pub const TICK: &str = "dujd_msgs/msg/Tick";

/// The `ros2msg` text of `dujd_msgs/msg/Tick` ([`crate::TickRecord`] and the phases derived
/// from it).
pub const TICK_TEXT: &str = "\
# One tick of dujd's loop: its times (CLOCK_MONOTONIC ns) and what its controller was given.
# The pose commands, twists, joint jogs and joint states it received are on /dujd/pose_command,
# /dujd/twist_command, /dujd/joint_jog_command and /dujd/joint_state with the same tick; its
# setpoint on /dujd/joint_setpoint.
uint64 tick              # grid index: nominal_ns = start + tick * period
uint64 periods           # 1 + the periods skipped before this tick (a stall)
uint64 nominal_ns        # the tick's period boundary
uint64 woke_ns           # when the loop woke
uint64 now_ns            # compute start: the controller's clock this tick
uint64 publish_ns        # publish start
uint64 finished_ns       # end of the tick
uint32 budget_asked      # how often the full solve asked whether the tick's budget had room
uint32 budget_granted    # how often the answer was yes (then no, if asked more often)
uint32 commands          # pose commands handed to the controller
uint32 states            # joint states handed to the controller
uint32 status            # the tick's status code (README, status codes)
bool published           # a setpoint was published (not while waiting for the first state)
bool remote              # the commands came from the remote copy
bool shutting_down       # a stop signal or the end of the run: a controlled stop
bool missed              # finished after the deadline
uint64 wake_lateness_ns  # woke_ns - nominal_ns
uint64 receive_ns        # now_ns - woke_ns: the receive phase
uint64 compute_ns        # publish_ns - now_ns: the controller's tick
uint64 publish_phase_ns  # finished_ns - publish_ns: publish and account
uint64 tick_ns           # finished_ns - woke_ns
";

/// `dujd_msgs/msg/DeadlineLogLine`.
pub const DEADLINE_LOG_LINE: &str = "dujd_msgs/msg/DeadlineLogLine";

/// The `ros2msg` text of `dujd_msgs/msg/DeadlineLogLine`.
pub const DEADLINE_LOG_LINE_TEXT: &str = "\
# One line of dujd's deadline log (schema 2), the same JSON as in the log file: a wall-clock
# timestamp and one record tagged by its event (start, restart, miss, slow-solve, unreachable,
# rejected, damped, stale, port-error, drive, summary, final). Records and fields: dujd's
# docs/deployment.md, section 6, and crate dujd-log-schema. `dujd review FILE.mcap` reads them.
string line
";

/// `dujd_msgs/msg/Limits`.
pub const LIMITS: &str = "dujd_msgs/msg/Limits";

/// The `ros2msg` text of `dujd_msgs/msg/Limits`.
pub const LIMITS_TEXT: &str = "\
# The configured motion limits of joints q1..q6, rad or m (prismatic): the published stream stays
# within them. Written at the start and then once a second, so that a plot draws them as lines
# beside /dujd/joint_setpoint (position within [position_min, position_max], |velocity|,
# |acceleration| below the limits). Unlimited positions are -inf / inf.
float64[6] position_min
float64[6] position_max
float64[6] velocity
float64[6] acceleration
float64[6] jerk
";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_payload_schema_is_tick_then_its_fields_in_order_with_ros_names() {
        let text = payload_schema("PoseCommand").unwrap();
        let fields: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
        assert_eq!(
            fields,
            [
                "uint64 tick",
                "uint64 seq",
                "uint64 stamp_ns",
                "float64[3] position_m",
                "float64[4] orientation_xyzw",
                "uint32 flags",
                "uint32 reserved"
            ]
        );
        let status = payload_schema("LoopStatus").unwrap();
        assert!(
            status.contains("uint64[4] wake_lateness_ns\n")
                && status.contains("int64 remote_clock_offset_ns\n")
        );
        assert!(payload_schema("NoSuchPayload").is_none());
    }

    #[test]
    fn standard_schemas_carry_their_dependencies_after_the_separator() {
        let pose = pose_stamped_ros();
        for dep in ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/Quaternion"] {
            assert!(pose.contains(dep), "{dep}");
        }
        assert_eq!(joint_state_ros().matches(SEPARATOR).count(), 2);
    }
}
