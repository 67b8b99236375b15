//! Pose tracks from any MCAP file with `geometry_msgs/msg/PoseStamped` messages: a rosbag2
//! recording (a teleop session on a real robot), Foxglove's, or dujd's own
//! (`/dujd/ros/pose_command`). What `duj-client soak --trajectory X.mcap` plays.
//!
//! A channel counts when its schema is `geometry_msgs/msg/PoseStamped` (or ROS 1 style
//! `geometry_msgs/PoseStamped`) and its messages are CDR; one such topic is taken by itself,
//! several need the topic named. Messages are ordered by log time (rosbag2's receive time).
//!
//! A header stamp `{sec: 0, nanosec: 0}` is ROS's "no stamp" (what `ros2 topic pub` without a
//! stamp sends, and rclcpp's zero time) and reads as [`PoseSample::stamp_ns`] `None`. A stamp
//! that is no time at all is an error naming the topic, the message and the stamp as written
//! ([`RecordingError::MalformedStamp`]): `nanosec` of 10⁹ or more (the message definition's range
//! is `[0, 10⁹)`), or negative seconds (before the epoch or the simulation's start: rclcpp
//! refuses to hold such a time, and no recorder writes one). A file is outside input, so it is
//! refused rather than read with those messages quietly taken as unstamped.

use std::collections::BTreeMap;

use crate::scan::{Messages, ScanOptions};
use crate::{cdr, RecordingError, StampProblem};
use dujd_ros_msgs::{PoseStamped, Time};

/// One pose message.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSample {
    /// When it was recorded (MCAP log time), ns.
    pub log_time_ns: u64,
    /// Its header stamp, ns since the epoch of the ROS clock (`None`: `{0, 0}`, unstamped).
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
    /// The file ends in the middle of a record (a recording cut short: its process killed):
    /// the track is what came before, up to the last whole chunk.
    pub cut_short: bool,
}

fn is_pose_stamped(schema: &str) -> bool {
    matches!(schema, "geometry_msgs/msg/PoseStamped" | "geometry_msgs/PoseStamped")
}

/// A header stamp as ns (`None`: `{0, 0}`, unstamped), or why it is no time (module docs).
fn stamp_ns(stamp: Time) -> Result<Option<u64>, StampProblem> {
    let ns = stamp.to_ns().ok_or(StampProblem::NanosecOutOfRange)?;
    let ns = u64::try_from(ns).map_err(|_| StampProblem::Negative)?;
    Ok((ns != 0).then_some(ns))
}

/// The `PoseStamped` track of `topic`, or of the file's one `PoseStamped` topic.
pub fn read_pose_track(bytes: &[u8], topic: Option<&str>) -> Result<PoseTrack, RecordingError> {
    // As `dujd replay` reads: a file cut short up to where it ends, each chunk's CRC checked
    // before any of its messages is taken (a damaged chunk is named, not played).
    let stream = Messages::new(bytes, ScanOptions { ignore_end_magic: true, validate_chunk_crcs: true });
    let mut tracks: BTreeMap<String, Vec<PoseSample>> = BTreeMap::new();
    let mut others: BTreeMap<String, String> = BTreeMap::new();
    let mut cut_short = false;
    for message in stream {
        let m = match message {
            Ok(m) => m,
            Err(mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc) => {
                cut_short = true;
                break;
            }
            Err(cause) => return Err(RecordingError::Mcap { what: "reading the MCAP messages", cause }),
        };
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
        let samples = tracks.entry(m.channel.topic.clone()).or_default();
        let stamp = p.header.stamp;
        let stamp_ns = stamp_ns(stamp).map_err(|problem| RecordingError::MalformedStamp {
            topic: m.channel.topic.clone(),
            index: samples.len(),
            sequence: m.sequence,
            log_time_ns: m.log_time,
            sec: stamp.sec,
            nanosec: stamp.nanosec,
            problem,
        })?;
        let o = p.pose.orientation;
        samples.push(PoseSample {
            log_time_ns: m.log_time,
            stamp_ns,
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
    Ok(PoseTrack { topic, samples, cut_short })
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use dujd_ros_msgs::{Header, Point, Pose, Quaternion};

    use super::*;
    use crate::schemas;

    const TOPIC: &str = "/teleop/pose_target";

    /// An MCAP file (the `mcap` crate's writer, rosbag2's layout: a ros2msg schema, CDR) with one
    /// PoseStamped on [`TOPIC`] per stamp, 10 ms apart in log time, MCAP sequence from 1.
    fn bag(stamps: &[Time]) -> Vec<u8> {
        bag_in_chunks(stamps, mcap::WriteOptions::new())
    }

    /// [`bag`] written with `options` (small chunks: a file to cut short in the middle).
    fn bag_in_chunks(stamps: &[Time], options: mcap::WriteOptions) -> Vec<u8> {
        let mut out = options.create(Cursor::new(Vec::new())).unwrap();
        let text = schemas::pose_stamped_ros();
        let schema = out.add_schema(schemas::POSE_STAMPED_ROS, "ros2msg", text.as_bytes()).unwrap();
        let channel = out.add_channel(schema, TOPIC, "cdr", &BTreeMap::new()).unwrap();
        let mut buf = Vec::new();
        for (k, &stamp) in stamps.iter().enumerate() {
            let msg = PoseStamped {
                header: Header { stamp, frame_id: "base_link".into() },
                pose: Pose {
                    position: Point { x: 0.1 * k as f64, y: 0.2, z: 0.3 },
                    orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
                },
            };
            cdr::encode(&mut buf, &msg);
            let log_time = 1_766_000_000_000_000_000 + 10_000_000 * k as u64;
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: k as u32 + 1,
                log_time,
                publish_time: log_time,
            };
            out.write_to_known_channel(&header, &buf).unwrap();
        }
        out.finish().unwrap();
        out.into_inner().into_inner()
    }

    const GOOD: Time = Time { sec: 1_766_000_000, nanosec: 5_000_000 };

    #[test]
    fn a_file_cut_short_gives_the_poses_before_the_cut_and_a_damaged_chunk_is_an_error() {
        // Uncompressed chunks of about ten messages: the chunk's CRC, not the decompressor,
        // catches a flipped byte.
        let options = || mcap::WriteOptions::new().compression(None).chunk_size(Some(1024));
        let file = bag_in_chunks(&[GOOD; 100], options());
        let whole = read_pose_track(&file, None).unwrap();
        assert_eq!((whole.samples.len(), whole.cut_short), (100, false));
        // A recorder killed: the file ends in the middle of a chunk (soak refused it whole).
        let cut = read_pose_track(&file[..file.len() * 6 / 10], None).unwrap();
        assert!(cut.cut_short);
        assert!(cut.samples.len() > 10 && cut.samples.len() < 100, "{}", cut.samples.len());
        for (k, s) in cut.samples.iter().enumerate() {
            assert_eq!(s.position[0], 0.1 * k as f64, "the first poses, in order");
        }
        // A byte flipped inside a message's data (soak played it without a word).
        let mut damaged = file.clone();
        let at = file.windows(9).position(|w| w == b"base_link").expect("a frame id") + 2;
        damaged[at] ^= 0x20;
        let e = read_pose_track(&damaged, None).unwrap_err();
        assert!(e.to_string().to_lowercase().contains("crc"), "{e}");
    }

    #[test]
    fn a_zero_stamp_reads_as_unstamped_and_a_real_one_as_its_nanoseconds() {
        let tiny = Time { sec: 0, nanosec: 1 };
        let track = read_pose_track(&bag(&[GOOD, Time { sec: 0, nanosec: 0 }, tiny]), None).unwrap();
        let stamps: Vec<_> = track.samples.iter().map(|s| s.stamp_ns).collect();
        assert_eq!(stamps, [Some(1_766_000_000_005_000_000), None, Some(1)]);
    }

    #[test]
    fn nanoseconds_of_a_second_or_more_are_an_error_naming_the_topic_message_and_stamp() {
        let bad = Time { sec: 1_766_000_000, nanosec: 1_000_000_000 };
        let e = read_pose_track(&bag(&[GOOD, GOOD, bad, GOOD]), None).unwrap_err();
        assert!(
            matches!(
                e,
                RecordingError::MalformedStamp {
                    ref topic,
                    index: 2,
                    sequence: 3,
                    sec: 1_766_000_000,
                    nanosec: 1_000_000_000,
                    problem: StampProblem::NanosecOutOfRange,
                    ..
                } if topic == TOPIC
            ),
            "{e:?}"
        );
        let text = e.to_string();
        for part in [TOPIC, "message 2", "MCAP sequence 3", "sec: 1766000000, nanosec: 1000000000", "10⁹"] {
            assert!(text.contains(part), "{part:?} not in {text:?}");
        }
    }

    #[test]
    fn a_negative_stamp_is_an_error_not_unstamped() {
        for bad in [
            Time { sec: -1, nanosec: 0 },
            Time { sec: -1, nanosec: 999_999_999 },
            Time { sec: i32::MIN, nanosec: 0 },
        ] {
            let e = read_pose_track(&bag(&[bad]), Some(TOPIC)).unwrap_err();
            assert!(
                matches!(
                    e,
                    RecordingError::MalformedStamp {
                        index: 0,
                        sequence: 1,
                        problem: StampProblem::Negative,
                        ..
                    }
                ),
                "{bad:?}: {e:?}"
            );
            let text = e.to_string();
            assert!(text.contains(&format!("sec: {}, nanosec: {}", bad.sec, bad.nanosec)), "{text}");
        }
    }
}
