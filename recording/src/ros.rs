//! The standard ROS 2 messages the recording writes and reads, as serde structs in their
//! fields' order (CDR is positional), and the time conversion.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds (saturating at `i32::MAX` seconds, the year 2038 of ROS time).
    pub fn from_ns(ns: u64) -> Self {
        let sec = i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX);
        Self { sec, nanosec: (ns % 1_000_000_000) as u32 }
    }

    /// To nanoseconds (`None` before 0).
    pub fn to_ns(self) -> Option<u64> {
        u64::try_from(self.sec).ok().map(|s| s * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// The stamp.
    pub stamp: Time,
    /// The frame.
    pub frame_id: String,
}

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Header.
    pub header: Header,
    /// Pose.
    pub pose: Pose,
}

/// `sensor_msgs/msg/JointState`, borrowed (the writer's side).
#[derive(Debug, Clone, Serialize)]
pub struct JointStateRef<'a> {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: &'a [&'a str],
    /// Positions (NaN where not valid).
    pub position: &'a [f64],
    /// Velocities (empty when none is valid).
    pub velocity: &'a [f64],
    /// Efforts (dujd has none).
    pub effort: &'a [f64],
}

/// `sensor_msgs/msg/JointState`, owned (the reader's side).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct JointStateMsg {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_time_splits_nanoseconds_and_joins_them_again() {
        let t = Time::from_ns(12_345_678_901);
        assert_eq!(t, Time { sec: 12, nanosec: 345_678_901 });
        assert_eq!(t.to_ns(), Some(12_345_678_901));
        assert_eq!(Time { sec: -1, nanosec: 0 }.to_ns(), None);
    }
}
