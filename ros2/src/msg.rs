//! The ROS 2 message types the bridge speaks, field by field as their `.msg` files define them
//! (Humble and Jazzy define these identically), so that serde's CDR encoding through
//! `ros2-client` puts on the wire what `rmw_cyclonedds` or `rmw_fastrtps` puts there. These are
//! ROS's types, not dujd's: dujd's payloads stay in the `messages` crate, and [`crate::inbound`]
//! and [`crate::outbound`] convert between the two.
//!
//! Each type names its ROS package and type ([`RosType`]), from which `ros2-client` builds the
//! DDS type name (`geometry_msgs::msg::dds_::PoseStamped_`).
//!
//! Adding an input type later (issue 20: `geometry_msgs/TwistStamped`, `control_msgs/JointJog`)
//! is a struct here, an `impl RosType`, a conversion in [`crate::inbound`] and a topic in
//! [`crate::config::Topics`].

use ros2_client::{Message, MessageTypeName};
use serde::{Deserialize, Serialize};

/// A ROS message type: its package and name.
pub trait RosType: Message {
    /// The ROS package, `"geometry_msgs"`.
    const PACKAGE: &'static str;
    /// The type's name in the package, `"PoseStamped"`.
    const NAME: &'static str;

    /// The name `ros2-client` builds the DDS type name from.
    fn type_name() -> MessageTypeName {
        MessageTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

macro_rules! ros_type {
    ($t:ty, $package:literal, $name:literal) => {
        impl Message for $t {}
        impl RosType for $t {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
    };
}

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

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data is for (ROS time).
    pub stamp: Time,
    /// The coordinate frame the data is in (`""` where no frame applies, e.g. joint states).
    pub frame_id: String,
}
ros_type!(Header, "std_msgs", "Header");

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

/// `geometry_msgs/msg/PoseStamped`: the target pose of the hand frame {H} in `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp (the time the pose is for) and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}
ros_type!(PoseStamped, "geometry_msgs", "PoseStamped");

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
ros_type!(JointState, "sensor_msgs", "JointState");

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
ros_type!(Float64MultiArray, "std_msgs", "Float64MultiArray");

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
ros_type!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_type_names_are_the_ros2_ones() {
        assert_eq!(PoseStamped::type_name().dds_msg_type(), "geometry_msgs::msg::dds_::PoseStamped_");
        assert_eq!(JointState::type_name().dds_msg_type(), "sensor_msgs::msg::dds_::JointState_");
        assert_eq!(Float64MultiArray::type_name().dds_msg_type(), "std_msgs::msg::dds_::Float64MultiArray_");
        assert_eq!(
            DiagnosticArray::type_name().dds_msg_type(),
            "diagnostic_msgs::msg::dds_::DiagnosticArray_"
        );
        assert_eq!(Header::type_name().dds_msg_type(), "std_msgs::msg::dds_::Header_");
    }
}
