//! The review's typed errors: what stops a review (as opposed to what it reports).
//!
//! Damaged lines, truncated files and unreadable histograms are findings, listed in the report.
//! Errors are only: nothing to read, nothing found, a bad flag value, or failing to write.

use std::path::PathBuf;

use crate::time::Timestamp;

/// `Result` with [`ReviewError`].
pub type Result<T, E = ReviewError> = std::result::Result<T, E>;

/// Why a review could not produce a report.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReviewError {
    /// No log file was given.
    #[error("no log file given")]
    NoFiles,
    /// None of the files could be opened or read.
    #[error("no log file could be read: {}", errors.join("; "))]
    NoReadableFiles {
        /// `path: reason` for each file.
        errors: Vec<String>,
    },
    /// The files were read but held no usable record.
    #[error(
        "no deadline-log records found in {files} file(s) ({corrupt} corrupt line(s), \
         {truncated} truncated line(s)); {}",
        if *old_schema > 0 {
            format!(
                "{old_schema} line(s) are schema-1 records from a dujd before deadline-log schema {}: \
                 the format changed, review them with that dujd's `dujd review`",
                crate::schema::SCHEMA
            )
        } else {
            "is this a dujd deadline log?".to_owned()
        }
    )]
    NoRecords {
        /// Files read.
        files: usize,
        /// Corrupt lines seen (the old-schema ones included).
        corrupt: u64,
        /// Truncated lines seen.
        truncated: u64,
        /// Corrupt lines that are schema-1 records.
        old_schema: u64,
    },
    /// Records exist, but none within `--since`/`--until`.
    #[error(
        "no records between {} and {} (the log spans {} to {})",
        fmt_opt(*.since), fmt_opt(*.until), fmt_opt(*.log_first), fmt_opt(*.log_last)
    )]
    NoRecordsInRange {
        /// Resolved lower bound.
        since: Option<Timestamp>,
        /// Resolved upper bound.
        until: Option<Timestamp>,
        /// First record in the logs.
        log_first: Option<Timestamp>,
        /// Last record in the logs.
        log_last: Option<Timestamp>,
    },
    /// A `--since`/`--until` value did not parse.
    #[error("invalid time {input:?}: {reason}")]
    InvalidTimeBound {
        /// The value given.
        input: String,
        /// Why it is invalid.
        reason: String,
    },
    /// A duration (`--burst-gap`) did not parse.
    #[error("invalid duration {input:?}: {reason}")]
    InvalidDuration {
        /// The value given.
        input: String,
        /// Why it is invalid.
        reason: String,
    },
    /// Writing the report failed.
    #[error("cannot write the report: {0}")]
    Output(#[from] std::io::Error),
    /// Writing the SVG failed.
    #[error("cannot write the SVG to {}: {source}", path.display())]
    Svg {
        /// The `--svg` path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl ReviewError {
    /// There was nothing to review (the CLI exits with status 2 for these).
    pub fn is_no_data(&self) -> bool {
        matches!(
            self,
            Self::NoFiles
                | Self::NoReadableFiles { .. }
                | Self::NoRecords { .. }
                | Self::NoRecordsInRange { .. }
        )
    }
}

fn fmt_opt(t: Option<Timestamp>) -> String {
    t.map_or_else(|| "…".to_string(), |t| t.to_string())
}
