//! `dujd-log-schema`: the deadline log, the one definition that the daemon writes and
//! `dujd review` reads, so the two cannot disagree.
//!
//! - [`schema`]: every line a [`LogLine`], a wall-clock stamp and one [`DeadlineRecord`] tagged
//!   by `event`; the daemon's logger thread serialises these very types and the review
//!   deserialises them (damaged lines diagnosed down to the key).
//! - [`time`]: the wall-clock [`Timestamp`] of each line, and the durations' human forms.
//! - [`hist`]: the summaries' latency histograms as the log carries them (encoder and checked
//!   decoder).
//!
//! A crate of its own so that the daemon needs nothing of the review's analysis, SVG or CLI to
//! write a log.

pub mod hist;
pub mod schema;
pub mod time;

pub use schema::{Corruption, DeadlineRecord, LogLine, Percentiles, Start};
pub use time::{human_ns, Timestamp};
