//! The recording's typed errors.

use std::path::PathBuf;

/// What went wrong reading a recording or a bag.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// The file could not be read.
    #[error("{}: cannot read: {cause}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error (in the message, not as `source()`: a caller printing the chain would
        /// say it twice).
        cause: std::io::Error,
    },
    /// The MCAP layer failed.
    #[error("{what}: {cause}")]
    Mcap {
        /// What was being done.
        what: &'static str,
        /// The MCAP error (in the message, not as `source()`).
        cause: mcap::McapError,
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
    /// A dujd recording of a format this dujd does not read (a newer or older dujd wrote it).
    #[error("a dujd recording of format {found:?}: this dujd reads {reads:?} only (replay it with the dujd that recorded it, {version})")]
    OtherFormat {
        /// The recording's format.
        found: String,
        /// The one this dujd reads.
        reads: &'static str,
        /// The dujd version that wrote it, as it says (or "unknown").
        version: String,
    },
    /// The recording's messages do not fit together.
    #[error("tick {tick}: {reason}")]
    Inconsistent {
        /// The tick.
        tick: u64,
        /// What does not fit.
        reason: String,
    },
    /// A `PoseStamped` whose header stamp is no time ([`crate::rosbag`]'s module docs).
    #[error(
        "{topic}: message {index} (from 0; MCAP sequence {sequence}, log time {log_time_ns} ns) has the header stamp \
         {{sec: {sec}, nanosec: {nanosec}}}: {problem}"
    )]
    MalformedStamp {
        /// The topic.
        topic: String,
        /// Its place among the topic's messages in the file, from 0.
        index: usize,
        /// Its MCAP sequence number (as the recorder wrote it; rosbag2 may leave it 0).
        sequence: u32,
        /// Its MCAP log time, ns.
        log_time_ns: u64,
        /// The stamp's seconds, as written.
        sec: i32,
        /// The stamp's nanoseconds, as written.
        nanosec: u32,
        /// What is wrong with it.
        problem: StampProblem,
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

/// Why a header stamp is no time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum StampProblem {
    /// `nanosec` ≥ 10⁹.
    #[error("nanosec must be below 10⁹ (1000000000)")]
    NanosecOutOfRange,
    /// Before zero.
    #[error("a negative time (an unstamped message is {{sec: 0, nanosec: 0}})")]
    Negative,
}

#[cfg(test)]
mod tests {
    use std::error::Error as _;
    use std::path::Path;

    use crate::Recording;

    /// The message with its whole `source()` chain, as `anyhow`'s `{:#}` prints it.
    fn with_chain(e: &dyn std::error::Error) -> String {
        let mut text = e.to_string();
        let mut next = e.source();
        while let Some(cause) = next {
            text = format!("{text}: {cause}");
            next = cause.source();
        }
        text
    }

    #[test]
    fn a_file_that_cannot_be_read_names_the_os_error_once_even_with_the_chain_printed() {
        let err = Recording::read(Path::new("/nonexistent/dujd.mcap")).unwrap_err();
        let text = with_chain(&err);
        assert!(text.starts_with("/nonexistent/dujd.mcap: cannot read: "), "{text}");
        assert_eq!(text.matches("os error 2").count(), 1, "{text}");
        assert!(err.source().is_none());
    }
}
