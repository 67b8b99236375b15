//! dujd-ros-msgs: the standard ROS 2 messages dujd speaks, as serde structs field by field in
//! the order their `.msg` files define them (Humble and Jazzy define these identically). CDR is
//! positional, so serialising one of these with any CDR encoder gives the bytes a ROS 2 node
//! puts on the wire and into a bag: the flight recorder (`dujd-recording`, through
//! `cdr-encoding`) writes and reads them, and the ROS 2 bridge (`dujd-ros2`, through
//! `ros2-client`) sends and receives them.
//!
//! These are ROS's types, not dujd's: dujd's payloads stay in the `messages` crate, and each
//! user converts between the two. Data only: no DDS, no encoder, no clock. Each type names its
//! ROS package and name ([`RosMessage`]), from which a user builds the DDS type name
//! (`geometry_msgs::msg::dds_::PoseStamped_`) or the schema name
//! (`geometry_msgs/msg/PoseStamped`).
//!
//! Adding a type: a struct here with the `.msg` file's fields in order, and a line in
//! the `ros_message!` list below.

use serde::{Deserialize, Serialize};

/// A ROS message type: its package and name.
pub trait RosMessage {
    /// The ROS package, `"geometry_msgs"`.
    const PACKAGE: &'static str;
    /// The type's name in the package, `"PoseStamped"`.
    const NAME: &'static str;

    /// `package/msg/Name`, as `ros2 topic pub`, rosbag2 and MCAP schemas name it.
    fn ros_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
}

macro_rules! ros_message {
    ($($t:ty => $package:literal / $name:literal),* $(,)?) => {
        $(impl RosMessage for $t {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        })*
    };
}

ros_message! {
    Time => "builtin_interfaces" / "Time",
    Header => "std_msgs" / "Header",
    PoseStamped => "geometry_msgs" / "PoseStamped",
    TwistStamped => "geometry_msgs" / "TwistStamped",
    JointState => "sensor_msgs" / "JointState",
    JointStateRef<'_> => "sensor_msgs" / "JointState",
    JointJog => "control_msgs" / "JointJog",
    Float64MultiArray => "std_msgs" / "Float64MultiArray",
    DiagnosticArray => "diagnostic_msgs" / "DiagnosticArray",
}

const NS_PER_S: i64 = 1_000_000_000;

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the Unix epoch on the ROS clock
/// (the system clock unless the graph uses simulated time). Kept as on the wire, so that a
/// `nanosec` of 10⁹ or more can be refused rather than silently carried into the seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds, s.
    pub sec: i32,
    /// Nanoseconds within the second, ns; `< 1_000_000_000` in a valid stamp.
    pub nanosec: u32,
}

impl Time {
    /// From ns since the epoch, saturating at the 32-bit seconds' range (0 before the epoch,
    /// `i32::MAX` s in 2038).
    pub fn from_ns(ns: i64) -> Self {
        let sec = ns.div_euclid(NS_PER_S).clamp(0, i32::MAX as i64);
        let nanosec = if ns < 0 { 0 } else { ns.rem_euclid(NS_PER_S) };
        Self { sec: sec as i32, nanosec: nanosec as u32 }
    }

    /// To ns since the epoch; `None` if `nanosec` is out of range.
    pub fn to_ns(self) -> Option<i64> {
        (self.nanosec < NS_PER_S as u32).then(|| self.sec as i64 * NS_PER_S + self.nanosec as i64)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// When the data is for (ROS time).
    pub stamp: Time,
    /// The coordinate frame the data is in (`""` where no frame applies, e.g. joint states).
    pub frame_id: String,
}

/// `geometry_msgs/msg/Point`, m.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`: a free vector (a velocity's components).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`, scalar last, unitless.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w (the scalar part).
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity, as ROS's message default.
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`: a pose in `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp (the time the pose is for) and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// `geometry_msgs/msg/Twist`: a velocity, linear and angular.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistStamped`: a velocity in `header.frame_id`'s axes (MoveIt Servo's
/// `~/delta_twist_cmds`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Stamp (when the twist was produced) and frame (the axes it is in).
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}

/// `sensor_msgs/msg/JointState`: parallel arrays by joint name; `velocity` and `effort` may be
/// empty.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp (when the state was measured, or what time a setpoint is for); no frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad or m.
    pub position: Vec<f64>,
    /// Velocities, rad/s or m/s (empty: not given).
    pub velocity: Vec<f64>,
    /// Efforts, N·m or N (empty: not given).
    pub effort: Vec<f64>,
}

/// `sensor_msgs/msg/JointState` borrowed, for writing without an owned copy of the arrays (the
/// same bytes as [`JointState`]).
#[derive(Debug, Clone, Serialize)]
pub struct JointStateRef<'a> {
    /// As [`JointState::header`].
    pub header: Header,
    /// As [`JointState::name`].
    pub name: &'a [&'a str],
    /// As [`JointState::position`].
    pub position: &'a [f64],
    /// As [`JointState::velocity`].
    pub velocity: &'a [f64],
    /// As [`JointState::effort`].
    pub effort: &'a [f64],
}

/// `control_msgs/msg/JointJog`: joint displacements or velocities by joint name (MoveIt Servo's
/// `~/delta_joint_cmds`); a subset of the robot's joints may be named.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointJog {
    /// Stamp (when the jog was produced) and frame (unused for joints).
    pub header: Header,
    /// The joints jogged, case-sensitive.
    pub joint_names: Vec<String>,
    /// Position deltas, rad or m, in `joint_names` order (empty: none).
    pub displacements: Vec<f64>,
    /// Velocities, rad/s or m/s, in `joint_names` order (empty: none).
    pub velocities: Vec<f64>,
    /// How long the motion should take, s (with displacements).
    pub duration: f64,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Size of the dimension.
    pub size: u32,
    /// Stride of the dimension.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions (empty: a plain vector, what ros2_control's forward controllers send).
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`: what ros2_control's forward controllers
/// (`position_controllers/JointGroupPositionController`) take, one value per joint in the order
/// of the controller's `joints` parameter.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Layout.
    pub layout: MultiArrayLayout,
    /// Values.
    pub data: Vec<f64>,
}

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`DiagnosticStatus::OK`], `WARN`, `ERROR` or `STALE` (a ROS `byte`).
    pub level: u8,
    /// What is reported on, `"dujd: articulated-fts loop"`.
    pub name: String,
    /// A one-line summary.
    pub message: String,
    /// The hardware (here: the arm's name).
    pub hardware_id: String,
    /// The values.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// Level OK.
    pub const OK: u8 = 0;
    /// Level WARN.
    pub const WARN: u8 = 1;
    /// Level ERROR.
    pub const ERROR: u8 = 2;
    /// Level STALE (nothing heard from what is reported on).
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`, what `/diagnostics` carries.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp: when the array was published.
    pub header: Header,
    /// One status per thing reported on.
    pub status: Vec<DiagnosticStatus>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_time_splits_nanoseconds_and_joins_them_again() {
        for ns in [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901, 1_766_000_000_123_456_789] {
            assert_eq!(Time::from_ns(ns).to_ns(), Some(ns), "{ns}");
        }
        assert_eq!(Time::from_ns(12_345_678_901), Time { sec: 12, nanosec: 345_678_901 });
    }

    #[test]
    fn times_outside_the_wire_range_saturate_and_a_malformed_one_has_no_ns() {
        assert_eq!(Time::from_ns(-5), Time { sec: 0, nanosec: 0 });
        assert_eq!(Time::from_ns(i64::MAX).sec, i32::MAX);
        assert_eq!(Time { sec: 1, nanosec: 1_000_000_000 }.to_ns(), None);
        assert_eq!(Time { sec: -1, nanosec: 0 }.to_ns(), Some(-1_000_000_000));
    }

    #[test]
    fn each_type_names_its_ros_package_and_type() {
        assert_eq!(PoseStamped::ros_name(), "geometry_msgs/msg/PoseStamped");
        assert_eq!(TwistStamped::ros_name(), "geometry_msgs/msg/TwistStamped");
        assert_eq!(JointJog::ros_name(), "control_msgs/msg/JointJog");
        assert_eq!(JointStateRef::ros_name(), JointState::ros_name());
        assert_eq!(DiagnosticArray::ros_name(), "diagnostic_msgs/msg/DiagnosticArray");
    }
}
