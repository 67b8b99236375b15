//! Pose tracks from any MCAP file with `geometry_msgs/msg/PoseStamped` messages: a rosbag2
//! recording (a teleop session on a real robot), Foxglove's, or dujd's own
//! (`/dujd/ros/pose_command`). What `duj-client soak --trajectory X.mcap` plays.
//!
//! A channel counts when its schema is `geometry_msgs/msg/PoseStamped` (or ROS 1 style
//! `geometry_msgs/PoseStamped`) and its messages are CDR; one such topic is taken by itself,
//! several need the topic named. Messages are ordered by log time (rosbag2's receive time).

use std::collections::BTreeMap;

use mcap::MessageStream;

use crate::{cdr, RecordingError};
use dujd_ros_msgs::PoseStamped;

/// One pose message.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSample {
    /// When it was recorded (MCAP log time), ns.
    pub log_time_ns: u64,
    /// Its header stamp, ns (`None`: negative or malformed, not a time).
    pub stamp_ns: Option<u64>,
    /// Its frame.
    pub frame_id: String,
    /// Position, m.
    pub position: [f64; 3],
    /// Orientation `[x, y, z, w]`, as written (not normalised).
    pub xyzw: [f64; 4],
}

/// The poses of one topic.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseTrack {
    /// The topic.
    pub topic: String,
    /// Its messages by log time.
    pub samples: Vec<PoseSample>,
}

fn is_pose_stamped(schema: &str) -> bool {
    matches!(schema, "geometry_msgs/msg/PoseStamped" | "geometry_msgs/PoseStamped")
}

/// The `PoseStamped` track of `topic`, or of the file's one `PoseStamped` topic.
pub fn read_pose_track(bytes: &[u8], topic: Option<&str>) -> Result<PoseTrack, RecordingError> {
    let stream = MessageStream::new(bytes)
        .map_err(|source| RecordingError::Mcap { what: "opening the MCAP file", source })?;
    let mut tracks: BTreeMap<String, Vec<PoseSample>> = BTreeMap::new();
    let mut others: BTreeMap<String, String> = BTreeMap::new();
    for message in stream {
        let m =
            message.map_err(|source| RecordingError::Mcap { what: "reading the MCAP messages", source })?;
        let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        if !is_pose_stamped(schema) || m.channel.message_encoding != "cdr" {
            others.insert(m.channel.topic.clone(), format!("{schema} ({})", m.channel.message_encoding));
            continue;
        }
        if topic.is_some_and(|t| t != m.channel.topic) {
            continue;
        }
        let p: PoseStamped = cdr::decode(&m.data).map_err(|e| RecordingError::Cdr {
            topic: "PoseStamped",
            sequence: m.sequence,
            reason: format!("{}: {e}", m.channel.topic),
        })?;
        let o = p.pose.orientation;
        tracks.entry(m.channel.topic.clone()).or_default().push(PoseSample {
            log_time_ns: m.log_time,
            stamp_ns: p.header.stamp.to_ns().and_then(|ns| u64::try_from(ns).ok()),
            frame_id: p.header.frame_id,
            position: [p.pose.position.x, p.pose.position.y, p.pose.position.z],
            xyzw: [o.x, o.y, o.z, o.w],
        });
    }
    let found: Vec<String> = tracks.keys().cloned().collect();
    let (topic, mut samples) = match (topic, tracks.len()) {
        (Some(t), 0) => {
            return Err(RecordingError::NoPoseTopic {
                wanted: Some(t.to_owned()),
                topics: others.into_iter().collect(),
            })
        }
        (None, 0) => {
            return Err(RecordingError::NoPoseTopic { wanted: None, topics: others.into_iter().collect() })
        }
        (None, n) if n > 1 => return Err(RecordingError::SeveralPoseTopics { topics: found }),
        _ => tracks.into_iter().next().unwrap_or_else(|| unreachable!("one track")),
    };
    samples.sort_by_key(|s| s.log_time_ns);
    Ok(PoseTrack { topic, samples })
}
