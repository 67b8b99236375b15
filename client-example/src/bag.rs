//! Pose tracks recorded as MCAP (`duj-client soak --trajectory X.mcap`): the
//! `geometry_msgs/msg/PoseStamped` messages of a rosbag2 recording (a teleop session on a real
//! robot, MoveIt Servo's pose targets), of Foxglove, or of dujd's own flight recording
//! (`/dujd/ros/pose_command`), played with their recorded timing.
//!
//! Each message is a row of a [`Trajectory`]: its time the message's MCAP log time (rosbag2's
//! receive time) from the first one, its pose the {H} origin and orientation in {B} as written
//! (the header's frame is reported, not transformed: record the poses in the arm's base
//! frame). The client samples the trajectory's spline at its own rate, so a 100 Hz teleop bag
//! is commanded at 1 kHz along the recorded path and pace, looping past its end. Messages
//! closer in time than [`MIN_ROW_SPACING_S`] to the previous one are dropped (counted); any
//! other that breaks a trajectory rule (NaN, a quaternion of norm far from 1) is an error naming
//! the message. The header stamps do not time the play (a zero stamp, ROS's "no stamp", plays
//! like any other), but a stamp that is no time is an error naming the message
//! ([`dujd_recording::rosbag`]). A file is taken as MCAP by its magic bytes, else as a CSV
//! trajectory.

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::Context;
use dujd_recording::rosbag::{read_pose_track, PoseTrack};
use dujd_settings::trajectory::{Trajectory, MIN_ROW_SPACING_S};

/// What a bag gave.
#[derive(Debug, Clone, PartialEq)]
pub struct BagTrack {
    /// The topic played.
    pub topic: String,
    /// Its messages.
    pub messages: usize,
    /// Messages dropped for coming within [`MIN_ROW_SPACING_S`] of the previous one.
    pub dropped: usize,
    /// The frames named in the headers.
    pub frames: BTreeSet<String>,
    /// Its length, s.
    pub duration_s: f64,
    /// The file was cut short: these are the messages before where it ends.
    pub cut_short: bool,
}

/// The trajectory of `path`: a CSV trajectory file, or the `PoseStamped` track of an MCAP file
/// (`topic`, or its one such topic), with what the bag gave.
pub fn load_trajectory(path: &Path, topic: Option<&str>) -> anyhow::Result<(Trajectory, Option<BagTrack>)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading the trajectory {}", path.display()))?;
    if !dujd_recording::is_mcap(&bytes) {
        anyhow::ensure!(topic.is_none(), "--pose-topic is for an MCAP file; {} is not one", path.display());
        let trajectory =
            Trajectory::load(path).with_context(|| format!("reading the trajectory {}", path.display()))?;
        return Ok((trajectory, None));
    }
    let track =
        read_pose_track(&bytes, topic).with_context(|| format!("reading the poses of {}", path.display()))?;
    let (trajectory, bag) = track_trajectory(&track)
        .with_context(|| format!("{}: the poses on {} as a trajectory", path.display(), track.topic))?;
    Ok((trajectory, Some(bag)))
}

/// A pose track as a trajectory (module docs).
fn track_trajectory(track: &PoseTrack) -> anyhow::Result<(Trajectory, BagTrack)> {
    let first_ns = track.samples.first().map_or(0, |s| s.log_time_ns);
    let mut rows: Vec<[f64; 8]> = Vec::with_capacity(track.samples.len());
    let mut dropped = 0;
    for s in &track.samples {
        let t_s = (s.log_time_ns - first_ns) as f64 * 1e-9;
        if rows.last().is_some_and(|r| t_s - r[0] < MIN_ROW_SPACING_S) {
            dropped += 1;
            continue;
        }
        let [x, y, z] = s.position;
        let [qx, qy, qz, qw] = s.xyzw;
        rows.push([t_s, x, y, z, qx, qy, qz, qw]);
    }
    let duration_s = rows.last().map_or(0.0, |r| r[0]);
    let trajectory = Trajectory::from_rows(rows)?;
    let frames = track.samples.iter().map(|s| s.frame_id.clone()).collect();
    let bag = BagTrack {
        topic: track.topic.clone(),
        messages: track.samples.len(),
        dropped,
        frames,
        duration_s,
        cut_short: track.cut_short,
    };
    Ok((trajectory, bag))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dujd_recording::rosbag::PoseSample;

    fn sample(log_time_ns: u64, x: f64, w: f64) -> PoseSample {
        PoseSample {
            log_time_ns,
            stamp_ns: Some(log_time_ns),
            frame_id: "base_link".into(),
            position: [x, 0.2, 0.3],
            xyzw: [0.0, 0.0, 0.0, w],
        }
    }

    #[test]
    fn a_track_keeps_its_recorded_timing_and_drops_messages_at_the_same_time() {
        let track = PoseTrack {
            cut_short: false,
            topic: "/servo/pose".into(),
            samples: vec![
                sample(5_000_000_000, 0.1, 1.0),
                sample(5_010_000_000, 0.2, 1.0),
                sample(5_010_000_000, 0.9, 1.0),
                sample(5_030_000_000, 0.4, 1.0),
            ],
        };
        let (t, bag) = track_trajectory(&track).unwrap();
        assert_eq!((bag.messages, bag.dropped, bag.frames.len()), (4, 1, 1));
        assert!((bag.duration_s - 0.03).abs() < 1e-12, "{bag:?}");
        // The spline passes through each kept message at its recorded time.
        assert!((t.sample(0.01).0[0] - 0.2).abs() < 1e-12);
        assert!((t.sample(0.0299999).0[0] - 0.4).abs() < 1e-5);
    }

    #[test]
    fn a_message_that_breaks_a_rule_is_named() {
        let track = PoseTrack {
            topic: "/p".into(),
            samples: vec![sample(0, 0.1, 1.0), sample(1_000_000, 0.1, 0.5)],
            cut_short: false,
        };
        let e = format!("{:#}", track_trajectory(&track).unwrap_err());
        assert!(e.contains("row 1, column qw") && e.contains("norm 1"), "{e}");
    }
}
