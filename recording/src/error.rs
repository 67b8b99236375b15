//! The recording's typed errors.

use std::path::PathBuf;

/// What went wrong reading a recording or a bag.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP layer failed.
    #[error("{what}: {source}")]
    Mcap {
        /// What was being done.
        what: &'static str,
        /// The MCAP error.
        source: mcap::McapError,
    },
    /// A message does not decode as its schema.
    #[error("a message on {topic} (MCAP sequence {sequence}) does not decode: {reason}")]
    Cdr {
        /// The topic (or type).
        topic: &'static str,
        /// Its MCAP sequence number.
        sequence: u32,
        /// Why.
        reason: String,
    },
    /// An MCAP file, but not one `dujd run --record` wrote.
    #[error("not a dujd recording: {reason}")]
    NotARecording {
        /// Why not.
        reason: String,
    },
    /// The recording's messages do not fit together.
    #[error("tick {tick}: {reason}")]
    Inconsistent {
        /// The tick.
        tick: u64,
        /// What does not fit.
        reason: String,
    },
    /// No `geometry_msgs/msg/PoseStamped` topic (or not the one asked for).
    #[error(
        "no geometry_msgs/msg/PoseStamped topic{} in the file; its topics: {}",
        wanted.as_ref().map_or(String::new(), |t| format!(" named {t:?}")),
        if topics.is_empty() { "none".to_owned() } else {
            topics.iter().map(|(t, s)| format!("{t} [{s}]")).collect::<Vec<_>>().join(", ")
        }
    )]
    NoPoseTopic {
        /// The topic asked for.
        wanted: Option<String>,
        /// The other topics, with their schema and encoding.
        topics: Vec<(String, String)>,
    },
    /// Several `PoseStamped` topics and none named.
    #[error("several geometry_msgs/msg/PoseStamped topics ({}): name one with --topic", topics.join(", "))]
    SeveralPoseTopics {
        /// Their names.
        topics: Vec<String>,
    },
}
