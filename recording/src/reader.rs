//! Reading a recording back: the run's description and config, then its ticks, each with the
//! commands and joint states it received, its setpoint and status, in the order the loop ran
//! them; and the deadline-log lines it carries. The file is read whole into memory.
//!
//! A recording cut short (the process killed, the disk full) reads up to its last complete
//! chunk: [`Recording::items`] then reports where and why it stopped
//! ([`ReadOutcome::stopped`]) instead of failing.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::path::Path;

use mcap::read::{LinearReader, Options};
use mcap::records::Record as McapRecord;
use messages::{JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, TwistCommand};
use serde::Deserialize;

use crate::records::{RecordingEnd, RecordingInfo, TickRecord};
use crate::scan::{Messages, ScanOptions};
use crate::writer::{TickMsg, CONFIG_ATTACHMENT, END_METADATA, FORMAT, INFO_METADATA};
use crate::{cdr, topics, RecordingError};

/// The magic bytes every MCAP file starts and ends with.
pub const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// One tick as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedTick {
    /// Its times and what the controller was given besides the messages.
    pub record: TickRecord,
    /// The pose commands it received, oldest first.
    pub commands: Vec<PoseCommand>,
    /// The twist commands it received, oldest first.
    pub twists: Vec<TwistCommand>,
    /// The joint jog commands it received, oldest first.
    pub jogs: Vec<JointJogCommand>,
    /// The joint states it received, oldest first.
    pub states: Vec<JointState>,
    /// Its setpoint (none while waiting for the first joint state).
    pub setpoint: Option<JointSetpoint>,
    /// The status it published, if it was a status tick.
    pub status: Option<LoopStatus>,
}

/// An item of a recording, in file order.
#[derive(Debug)]
pub enum Item<'a> {
    /// A tick with everything that belongs to it (boxed: a tick is large beside a line).
    Tick(Box<RecordedTick>),
    /// A deadline-log line (JSON, no newline).
    DeadlineLine(&'a [u8]),
}

/// How reading ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadOutcome {
    /// The file ended early or is damaged: why reading stopped there (what was read before
    /// counts).
    pub stopped: Option<String>,
}

/// A recording in memory.
#[derive(Debug)]
pub struct Recording {
    bytes: Vec<u8>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Tick,
    Command,
    Twist,
    Jog,
    State,
    Setpoint,
    Status,
    DeadlineLog,
    Other,
}

impl Kind {
    fn of(topic: &str) -> Self {
        match topic {
            topics::TICK => Kind::Tick,
            topics::POSE_COMMAND => Kind::Command,
            topics::TWIST_COMMAND => Kind::Twist,
            topics::JOINT_JOG_COMMAND => Kind::Jog,
            topics::JOINT_STATE => Kind::State,
            topics::JOINT_SETPOINT => Kind::Setpoint,
            topics::LOOP_STATUS => Kind::Status,
            topics::DEADLINE_LOG => Kind::DeadlineLog,
            _ => Kind::Other,
        }
    }
}

/// Whether `head` (a file's first bytes) is an MCAP file's.
pub fn is_mcap(head: &[u8]) -> bool {
    head.starts_with(MCAP_MAGIC)
}

impl Recording {
    /// Reads the file.
    pub fn read(path: &Path) -> Result<Self, RecordingError> {
        let bytes =
            std::fs::read(path).map_err(|cause| RecordingError::Read { path: path.to_owned(), cause })?;
        Ok(Self::from_bytes(bytes))
    }

    /// A recording from its bytes.
    pub fn from_bytes(bytes: Vec<u8>) -> Self {
        Self { bytes }
    }

    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    fn top_level(&self) -> Result<LinearReader<'_>, RecordingError> {
        if !is_mcap(&self.bytes) {
            return Err(RecordingError::NotARecording { reason: "not an MCAP file (no MCAP magic)".into() });
        }
        LinearReader::new_with_options(&self.bytes, Options::IgnoreEndMagic.into())
            .map_err(|cause| RecordingError::Mcap { what: "reading the MCAP header", cause })
    }

    /// The run's description (metadata `dujd` and the attachment `config.toml`).
    pub fn info(&self) -> Result<RecordingInfo, RecordingError> {
        let mut meta = None;
        let mut config = None;
        let (mut records, mut damage) = (0usize, None);
        for record in self.top_level()? {
            match record {
                Ok(McapRecord::Metadata(m)) if m.name == INFO_METADATA => meta = Some(m.metadata),
                Ok(McapRecord::Attachment { header, data, .. }) if header.name == CONFIG_ATTACHMENT => {
                    config = Some(String::from_utf8_lossy(&data).into_owned());
                }
                Ok(_) => {}
                Err(cause) => {
                    damage = Some(cause);
                    break;
                }
            }
            records += 1;
            if meta.is_some() && config.is_some() {
                break;
            }
        }
        let not = |reason: String| RecordingError::NotARecording { reason };
        let meta = match (meta, damage) {
            (Some(meta), _) => meta,
            // The run's description is written first: damage before it is damage, not another
            // file (a flipped length right after the header was "not written by dujd").
            (None, Some(cause)) => {
                return Err(RecordingError::Mcap {
                    what: "reading the recording up to its dujd metadata",
                    cause,
                })
            }
            (None, None) if records == 0 => {
                return Err(not("an MCAP file with no records (cut short right after its header?)".into()))
            }
            (None, None) => {
                return Err(not(format!(
                    "no MCAP metadata record {INFO_METADATA:?}: not written by dujd run --record"
                )))
            }
        };
        let get = |key: &str| {
            meta.get(key).cloned().ok_or_else(|| not(format!("metadata {INFO_METADATA:?} has no {key:?}")))
        };
        let format = get("format")?;
        if format != FORMAT {
            let version = meta.get("dujd_version").cloned().unwrap_or_else(|| "unknown".into());
            return Err(RecordingError::OtherFormat { found: format, reads: FORMAT, version });
        }
        let num = |key: &str| -> Result<u64, RecordingError> {
            get(key)?.parse().map_err(|e| not(format!("metadata {key}: {e}")))
        };
        Ok(RecordingInfo {
            dujd_version: get("dujd_version")?,
            manipulator: get("manipulator")?,
            config_path: get("config_path")?,
            config_text: config.ok_or_else(|| not(format!("no attachment {CONFIG_ATTACHMENT:?}")))?,
            start_from: get("start_from")?,
            rate_hz: get("rate_hz")?.parse().map_err(|e| not(format!("metadata rate_hz: {e}")))?,
            period_ns: num("period_ns")?,
            wall_offset_ns: num("wall_offset_ns")?,
            start_ns: num("start_ns")?,
        })
    }

    /// The totals written when the recording was closed (`None`: it was not closed, the
    /// process ended without a clean stop).
    pub fn end(&self) -> Option<RecordingEnd> {
        let records = self.top_level().ok()?;
        let m = records.map_while(Result::ok).find_map(|r| match r {
            McapRecord::Metadata(m) if m.name == END_METADATA => Some(m.metadata),
            _ => None,
        })?;
        let n = |k: &str| m.get(k).and_then(|v| v.parse().ok()).unwrap_or(0);
        Some(RecordingEnd { ticks: n("ticks"), ticks_lost: n("ticks_lost"), write_errors: n("write_errors") })
    }

    /// Calls `each` with every item in file order, until it breaks or the file ends.
    pub fn items(
        &self,
        mut each: impl FnMut(Item<'_>) -> ControlFlow<()>,
    ) -> Result<ReadOutcome, RecordingError> {
        let mut pending = Pending::default();
        self.messages(|kind, sequence, data| {
            match kind {
                Kind::Command => {
                    pending.put(data, topics::POSE_COMMAND, sequence, |t, c| t.commands.push(c))?
                }
                Kind::Twist => pending.put(data, topics::TWIST_COMMAND, sequence, |t, c| t.twists.push(c))?,
                Kind::Jog => pending.put(data, topics::JOINT_JOG_COMMAND, sequence, |t, c| t.jogs.push(c))?,
                Kind::State => pending.put(data, topics::JOINT_STATE, sequence, |t, s| t.states.push(s))?,
                Kind::Setpoint => {
                    pending.put(data, topics::JOINT_SETPOINT, sequence, |t, s| t.setpoint = Some(s))?
                }
                Kind::Status => {
                    pending.put(data, topics::LOOP_STATUS, sequence, |t, s| t.status = Some(s))?
                }
                Kind::Tick => {
                    let t = decode::<TickMsg>(data, topics::TICK, sequence)?.record;
                    return Ok(each(Item::Tick(Box::new(pending.close(t)?))));
                }
                Kind::DeadlineLog => {
                    let line = decode::<String>(data, topics::DEADLINE_LOG, sequence)?;
                    return Ok(each(Item::DeadlineLine(line.as_bytes())));
                }
                Kind::Other => {}
            }
            Ok(ControlFlow::Continue(()))
        })
    }

    /// Calls `each` with every deadline-log line (JSON, no newline) in file order, decoding
    /// nothing else: what `dujd review` reads.
    pub fn deadline_lines(&self, mut each: impl FnMut(&[u8])) -> Result<ReadOutcome, RecordingError> {
        self.messages(|kind, sequence, data| {
            if kind == Kind::DeadlineLog {
                each(decode::<String>(data, topics::DEADLINE_LOG, sequence)?.as_bytes());
            }
            Ok(ControlFlow::Continue(()))
        })
    }

    /// The first chunk whose CRC does not match its data (bits flipped on disk or in a copy),
    /// as the MCAP reader words it; `None` when every chunk checks out (or carries no CRC). A
    /// file cut short is not damage here: the readers report where it ends.
    pub fn damage(&self) -> Option<String> {
        let options = ScanOptions { ignore_end_magic: true, validate_chunk_crcs: true };
        for record in Messages::new(&self.bytes, options) {
            match record {
                // The file ends: cut short, not damaged (the readers say where it stops).
                Err(mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc) => return None,
                Err(e) => return Some(e.to_string()),
                Ok(_) => {}
            }
        }
        None
    }

    /// Calls `each` with every message's channel kind, MCAP sequence number and data, in file
    /// order, until it breaks, fails or the file ends (a damaged or cut file: the outcome says
    /// where reading stopped).
    fn messages(
        &self,
        mut each: impl FnMut(Kind, u32, &[u8]) -> Result<ControlFlow<()>, RecordingError>,
    ) -> Result<ReadOutcome, RecordingError> {
        self.top_level()?;
        let mut kinds: HashMap<u16, Kind> = HashMap::new();
        // Each chunk's CRC checked: a damaged chunk ends the reading there, named, before any of
        // its messages is taken (read unchecked, a flipped bit made ticks of garbage, or an
        // error about tick numbers that named no damage).
        for message in
            Messages::new(&self.bytes, ScanOptions { ignore_end_magic: true, validate_chunk_crcs: true })
        {
            let message = match message {
                Ok(m) => m,
                Err(e @ mcap::McapError::BadChunkCrc { .. }) => {
                    let stopped = format!("a damaged chunk ({e}): read up to it");
                    return Ok(ReadOutcome { stopped: Some(stopped) });
                }
                Err(e) => return Ok(ReadOutcome { stopped: Some(e.to_string()) }),
            };
            let channel = &message.channel;
            let kind = *kinds.entry(channel.id).or_insert_with(|| Kind::of(&channel.topic));
            if each(kind, message.sequence, &message.data)?.is_break() {
                return Ok(ReadOutcome::default());
            }
        }
        Ok(ReadOutcome { stopped: self.cut_in_its_end_magic() })
    }

    /// Why a file whose records all read is still cut short: it does not end in MCAP's end
    /// magic (a copy or a disk that lost its last bytes). Every record is there, but readers
    /// that start from the summary (Foxglove, `mcap info`) refuse the file.
    fn cut_in_its_end_magic(&self) -> Option<String> {
        (!self.bytes.ends_with(MCAP_MAGIC)).then(|| {
            format!(
                "the file ({} bytes) does not end in MCAP's end magic: cut short after its last record",
                self.bytes.len()
            )
        })
    }
}

/// The items of the tick being read, before its tick record.
#[derive(Debug, Default)]
struct Pending {
    tick: Option<u64>,
    items: Option<RecordedTick>,
}

impl Pending {
    fn add(&mut self, tick: u64) -> Result<&mut RecordedTick, RecordingError> {
        if let Some(t) = self.tick.filter(|t| *t != tick) {
            return Err(RecordingError::Inconsistent {
                tick,
                reason: format!("its messages follow those of tick {t}, which has no tick record"),
            });
        }
        self.tick = Some(tick);
        Ok(self.items.get_or_insert_with(|| RecordedTick {
            record: TickRecord::default(),
            commands: Vec::new(),
            twists: Vec::new(),
            jogs: Vec::new(),
            states: Vec::new(),
            setpoint: None,
            status: None,
        }))
    }

    /// Decodes a `(tick, message)` of `topic` (MCAP `sequence`) and has `place` put the message
    /// among its tick's items.
    fn put<'de, T: Deserialize<'de>>(
        &mut self,
        data: &'de [u8],
        topic: &'static str,
        sequence: u32,
        place: impl FnOnce(&mut RecordedTick, T),
    ) -> Result<(), RecordingError> {
        let (tick, message) = decode::<(u64, T)>(data, topic, sequence)?;
        place(self.add(tick)?, message);
        Ok(())
    }

    fn close(&mut self, record: TickRecord) -> Result<RecordedTick, RecordingError> {
        self.add(record.tick)?.record = record;
        self.tick = None;
        Ok(self.items.take().unwrap_or_else(|| unreachable!("add put the tick's items there")))
    }
}

/// Decodes one message of `topic` (MCAP `sequence`); one that does not decode is a
/// [`RecordingError::Cdr`] naming them.
fn decode<'de, T: Deserialize<'de>>(
    data: &'de [u8],
    topic: &'static str,
    sequence: u32,
) -> Result<T, RecordingError> {
    cdr::decode(data).map_err(|e| RecordingError::Cdr { topic, sequence, reason: e.to_string() })
}
