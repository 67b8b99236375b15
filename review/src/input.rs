//! Reading deadline-log files: plain or gzip (by magic bytes), line by line, never failing; or
//! the deadline log a flight recording carries (`dujd run --record`, MCAP by its magic bytes:
//! its `/dujd/deadline_log` channel holds the same lines, numbered from 1 in the channel's
//! order), so one file reviews a whole field run.
//!
//! A log under review may still be written to (its last line cut short), may be a gzip member
//! that is itself unfinished, and may hold damaged lines. None of that stops the review: every
//! line either becomes a [`LogLine`] or is listed with its file, line number and reason.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use flate2::bufread::MultiGzDecoder;
use serde::Serialize;

use crate::schema::{Corruption, LogLine};

/// What happened to one input file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FileReport {
    /// The path as given.
    pub path: PathBuf,
    /// It was gzip-compressed (detected by its magic bytes).
    pub gzip: bool,
    /// It was a flight recording (MCAP, detected by its magic bytes): its deadline-log lines
    /// were read.
    pub recording: bool,
    /// Lines seen (including empty, corrupt and truncated ones).
    pub lines: u64,
    /// Lines that became records.
    pub records: u64,
    /// Why the file could not be opened or read to its end, if so (reading stops there; what
    /// was read before still counts).
    pub error: Option<String>,
}

/// A line that was not used: where it is and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LineRef {
    /// Index into the report's `files`.
    pub file: usize,
    /// 1-based line number.
    pub line: u64,
    /// What was wrong.
    pub reason: Corruption,
}

/// A record with the place it came from.
#[derive(Debug, Clone)]
pub(crate) struct Located {
    pub file: usize,
    pub line: u64,
    pub record: LogLine,
}

/// Everything read from one file.
#[derive(Debug)]
pub(crate) struct FileContents {
    pub report: FileReport,
    pub records: Vec<Located>,
    pub corrupt: Vec<LineRef>,
    pub truncated: Vec<LineRef>,
}

const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// Reads and parses one file. `index` is the file's position in the report.
pub(crate) fn read_file(path: &Path, index: usize) -> FileContents {
    let mut out = FileContents {
        report: FileReport {
            path: path.to_owned(),
            gzip: false,
            recording: false,
            lines: 0,
            records: 0,
            error: None,
        },
        records: Vec::new(),
        corrupt: Vec::new(),
        truncated: Vec::new(),
    };
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) => {
            out.report.error = Some(format!("cannot open: {e}"));
            return out;
        }
    };
    let mut raw = BufReader::with_capacity(1 << 16, file);
    let (gzip, mcap) = match raw.fill_buf() {
        Ok(head) => (head.starts_with(&GZIP_MAGIC), dujd_recording::is_mcap(head)),
        Err(e) => {
            out.report.error = Some(format!("cannot read: {e}"));
            return out;
        }
    };
    if mcap {
        drop(raw);
        read_recording(path, index, &mut out);
        return out;
    }
    out.report.gzip = gzip;
    let mut reader: Box<dyn BufRead> = if gzip {
        Box::new(BufReader::with_capacity(1 << 16, MultiGzDecoder::new(raw)))
    } else {
        Box::new(raw)
    };
    read_lines(&mut reader, index, &mut out);
    out
}

/// The deadline-log lines of a flight recording (a recording cut short: up to its last whole
/// chunk, with the reason as the file's error).
fn read_recording(path: &Path, index: usize, out: &mut FileContents) {
    out.report.recording = true;
    let recording = match dujd_recording::Recording::read(path) {
        Ok(r) => r,
        Err(e) => {
            out.report.error = Some(e.to_string());
            return;
        }
    };
    let mut line_no = 0_u64;
    let read = recording.deadline_lines(|line| {
        line_no += 1;
        out.report.lines += 1;
        match LogLine::parse(line) {
            Ok(record) => {
                out.report.records += 1;
                out.records.push(Located { file: index, line: line_no, record });
            }
            Err(reason) => out.corrupt.push(LineRef { file: index, line: line_no, reason }),
        }
    });
    match read {
        Ok(outcome) => {
            out.report.error = outcome
                .stopped
                .map(|why| format!("the recording stops after deadline-log line {line_no}: {why}"));
        }
        Err(e) => out.report.error = Some(e.to_string()),
    }
}

fn read_lines(reader: &mut dyn BufRead, index: usize, out: &mut FileContents) {
    let mut buf = Vec::with_capacity(4096);
    let mut line_no = 0_u64;
    loop {
        buf.clear();
        let (n, stop) = match reader.read_until(b'\n', &mut buf) {
            Ok(0) => break,
            Ok(n) => (n, false),
            Err(e) => {
                // A gzip stream cut short (the compressor is still writing) or damaged; keep
                // what was read. Whatever partial line is in `buf` is handled as the last line.
                out.report.error = Some(format!("stopped reading at line {}: {e}", line_no + 1));
                (buf.len(), true)
            }
        };
        if n == 0 {
            break;
        }
        line_no += 1;
        out.report.lines += 1;
        let complete = buf.last() == Some(&b'\n');
        let mut line: &[u8] = &buf;
        while let [rest @ .., b'\n' | b'\r'] = line {
            line = rest;
        }
        if line.iter().all(u8::is_ascii_whitespace) {
            if stop {
                break;
            }
            continue;
        }
        match LogLine::parse(line) {
            Ok(record) => {
                out.report.records += 1;
                out.records.push(Located { file: index, line: line_no, record });
            }
            // A last line without its newline that does not parse: the writer was mid-line.
            Err(reason) if !complete => {
                out.truncated.push(LineRef { file: index, line: line_no, reason });
            }
            Err(reason) => out.corrupt.push(LineRef { file: index, line: line_no, reason }),
        }
        if stop || !complete {
            break;
        }
    }
}
