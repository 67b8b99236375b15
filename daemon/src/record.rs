//! The flight recorder's two ends (`dujd run --record FILE.mcap`, `loop.record`): the loop's
//! [`RecordRing`], and the logger thread's [`RecordSink`], which writes what arrives into the
//! MCAP file ([`dujd_recording::Recorder`]).
//!
//! The tick hands over its items through a preallocated lock-free SPSC ring (rtrb), as the
//! deadline log's events go: the tick copies plain `Copy` data into slots and never waits,
//! allocates, formats or writes. A tick is recorded whole or not at all:
//! [`RecordRing::begin`] checks that the ring has room for the tick's commands (poses, twists,
//! jogs) and states, a status and its tick record before it pushes anything (only the loop pushes, so the room
//! cannot shrink before [`RecordRing::end`]); a tick without room is lost and counted
//! (`Counters::recorded_ticks_lost`, part of `LoopStatus.log_records_lost`, the deadline log's
//! `records_lost` and the recording's own `dujd.end` totals). `dujd replay` tells a lost tick
//! from a changed one.
//!
//! The logger thread drains the ring every few milliseconds and writes the ticks (zstd, in that
//! thread: no compression threads), every deadline-log line (the same JSON as the log file),
//! and once a second the limits and a flush of the finished chunk. A failed write is warned
//! about once; the recording stops there and the rest is counted as not written.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

use dujd_recording::{Limits, Record, Recorder, RecordingEnd, RecordingInfo, TickRecord};
use dujd_settings::{Config, StartFrom};
use messages::{JointSetpoint, LoopStatus};

use crate::control::TickInput;

/// Items a tick puts in the ring besides its commands and states: its status and its tick.
const ITEMS_BESIDES_INPUTS: usize = 2;

/// How long the ring holds the loop's items when the writer does not drain it (a slow disk), s.
/// A slot is 376 bytes (the largest item: a `LoopStatus` v5 with its tick; the tick record and
/// its setpoint take 360); four slots a tick (a command, a state, a status, the tick) make 3.0 MB
/// at 1 kHz (the floor of 4096 ticks: 6.2 MB) and 30 MB at 10 kHz, touched at start-up.
pub const RING_SECONDS: f64 = 2.0;

/// Ring slots per tick (what one tick with one command and one joint state uses).
const SLOTS_PER_TICK: usize = 4;

/// The loop's end of the recording's ring.
#[derive(Debug)]
pub struct RecordRing {
    tx: rtrb::Producer<Record>,
    /// The tick being recorded has its room (set by `begin`, cleared by `end`).
    open: bool,
    ticks_lost: u64,
}

impl RecordRing {
    /// Begins tick `tick`: pushes the messages of the controller's `input` if the ring has room
    /// for them and the tick's other items; otherwise the tick is lost (counted). No
    /// allocation, no waiting. (A new kind of command in [`TickInput`] is pushed here too.)
    pub fn begin(&mut self, tick: u64, input: &TickInput<'_>) {
        let (commands, twists, jogs, states) = (input.commands, input.twists, input.jogs, input.states);
        let inputs = commands.len() + twists.len() + jogs.len() + states.len();
        self.open = self.tx.slots() >= inputs + ITEMS_BESIDES_INPUTS;
        if !self.open {
            self.ticks_lost += 1;
            return;
        }
        for &command in commands {
            self.push_in_room(Record::Command { tick, command });
        }
        for &twist in twists {
            self.push_in_room(Record::Twist { tick, twist });
        }
        for &jog in jogs {
            self.push_in_room(Record::Jog { tick, jog });
        }
        for &state in states {
            self.push_in_room(Record::State { tick, state });
        }
    }

    /// The status the tick published (within its room).
    pub fn status(&mut self, tick: u64, status: &LoopStatus) {
        if self.open {
            self.push_in_room(Record::Status { tick, status: *status });
        }
    }

    /// Ends the tick with its record and setpoint (within its room).
    pub fn end(&mut self, tick: TickRecord, setpoint: &JointSetpoint) {
        if std::mem::take(&mut self.open) {
            self.push_in_room(Record::Tick { tick, setpoint: *setpoint });
        }
    }

    /// Pushes one item of the open tick: [`RecordRing::begin`] checked the room for it, so the
    /// push cannot fail.
    fn push_in_room(&mut self, record: Record) {
        let pushed = self.tx.push(record);
        debug_assert!(pushed.is_ok(), "room was checked");
    }

    /// Ticks lost so far (the ring was full).
    pub fn ticks_lost(&self) -> u64 {
        self.ticks_lost
    }
}

/// The logger's end: the open recording (and, once [`RecordSink::ring`] made it, the ring's
/// consumer).
#[derive(Debug)]
pub struct RecordSink {
    recorder: Recorder<BufWriter<File>>,
    rx: Option<rtrb::Consumer<Record>>,
    /// The ring's size in ticks ([`RING_SECONDS`] at the run's rate, at least 4096).
    ring_ticks: usize,
    path: PathBuf,
    warned: bool,
}

/// The recording's description of a run on `config` (start-up: allocates).
pub fn recording_info(config: &Config, start_ns: u64) -> RecordingInfo {
    let l = config.control_loop();
    let wall_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
    RecordingInfo {
        dujd_version: env!("CARGO_PKG_VERSION").to_owned(),
        manipulator: config.name().to_owned(),
        config_path: config.path().display().to_string(),
        config_text: config.text().to_owned(),
        start_from: match l.start_from {
            StartFrom::State => "state",
            StartFrom::Home => "home",
        }
        .to_owned(),
        rate_hz: l.rate_hz,
        period_ns: l.period_ns,
        wall_offset_ns: wall_ns.saturating_sub(dujd_rt::monotonic_now_ns()),
        start_ns,
    }
}

/// The configured limits, as the recording's `/dujd/limits` channel carries them.
pub fn limits(config: &Config) -> Limits {
    let g = config.generator_limits();
    Limits {
        position_min: g.map(|j| j.min),
        position_max: g.map(|j| j.max),
        velocity: g.map(|j| j.velocity),
        acceleration: g.map(|j| j.acceleration),
        jerk: g.map(|j| j.jerk),
    }
}

impl RecordSink {
    /// Creates `path` and starts the recording in it (start-up).
    pub fn create(path: PathBuf, info: &RecordingInfo, limits: Limits) -> anyhow::Result<Self> {
        use anyhow::Context as _;
        let file =
            File::create(&path).with_context(|| format!("creating the recording {}", path.display()))?;
        let recorder = Recorder::new(BufWriter::with_capacity(1 << 20, file), info, limits)
            .with_context(|| format!("starting the recording {}", path.display()))?;
        let ring_ticks = ((info.rate_hz * RING_SECONDS) as usize).max(4096);
        Ok(Self { recorder, rx: None, ring_ticks, path, warned: false })
    }

    /// The ring ([`RING_SECONDS`] of ticks, touched whole at once so its pages are resident),
    /// and this sink with its consumer.
    pub fn ring(mut self) -> (RecordRing, Self) {
        let (mut tx, mut rx) =
            rtrb::RingBuffer::<Record>::new(self.ring_ticks.saturating_mul(SLOTS_PER_TICK));
        let fill = Record::Tick { tick: TickRecord::default(), setpoint: JointSetpoint::default() };
        crate::log::prefault(&mut tx, &mut rx, fill);
        self.rx = Some(rx);
        (RecordRing { tx, open: false, ticks_lost: 0 }, self)
    }

    /// Writes everything the ring holds.
    pub fn drain(&mut self) {
        let Some(rx) = self.rx.as_mut() else { return };
        while let Ok(r) = rx.pop() {
            let written = self.recorder.write(&r);
            Self::warn_once(&mut self.warned, &self.path, written);
        }
    }

    /// Writes a deadline-log line (its JSON).
    pub fn deadline_line(&mut self, json: &[u8]) {
        let written = self.recorder.deadline_line(json, dujd_rt::monotonic_now_ns());
        Self::warn_once(&mut self.warned, &self.path, written);
    }

    /// Once a summary interval: the limits again, and the finished chunk to the file.
    pub fn window(&mut self, now_ns: u64) {
        let written = self.recorder.limits(now_ns).and_then(|()| self.recorder.flush());
        Self::warn_once(&mut self.warned, &self.path, written);
    }

    fn warn_once<E: std::fmt::Display>(warned: &mut bool, path: &std::path::Path, written: Result<(), E>) {
        if let Err(e) = written {
            if !std::mem::replace(warned, true) {
                tracing::warn!(
                    "writing the recording {} failed: {e}; the recording stops here",
                    path.display()
                );
            }
        }
    }

    /// Drains the ring and closes the recording with the loop's count of lost ticks.
    pub fn finish(mut self, ticks_lost: u64) -> Result<RecordingEnd, String> {
        self.drain();
        let path = self.path.display().to_string();
        self.recorder.finish(ticks_lost).map_err(|e| format!("closing the recording {path}: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use messages::PoseCommand;

    fn sink(name: &str, rate_hz: f64) -> (RecordSink, PathBuf) {
        let path = std::env::temp_dir().join(format!("dujd-record-{name}-{}.mcap", std::process::id()));
        let info = RecordingInfo {
            dujd_version: "test".into(),
            manipulator: "arm".into(),
            config_path: "c.toml".into(),
            config_text: String::new(),
            start_from: "home".into(),
            rate_hz,
            period_ns: (1e9 / rate_hz) as u64,
            wall_offset_ns: 0,
            start_ns: 0,
        };
        (RecordSink::create(path.clone(), &info, Limits::default()).unwrap(), path)
    }

    #[test]
    fn a_slot_is_small_enough_for_the_documented_ring_sizes() {
        // RING_SECONDS' figures: 376 bytes a slot.
        let slot = std::mem::size_of::<Record>();
        assert_eq!(slot, 376, "{slot} bytes a slot");
    }

    #[test]
    fn a_tick_without_room_for_all_its_items_is_lost_whole_and_counted() {
        let (sink, path) = sink("room", 1000.0);
        let (mut ring, mut sink) = sink.ring();
        let slots = ring.tx.slots();
        assert_eq!(slots, 4096 * SLOTS_PER_TICK);
        let command = PoseCommand::default();
        // Fill the ring with ticks of one command each (three slots a tick with the status).
        let many = vec![command; 1];
        let mut k = 0;
        while ring.tx.slots() >= 3 {
            ring.begin(k, &TickInput { commands: &many, ..TickInput::at(k) });
            ring.status(k, &LoopStatus::default());
            ring.end(TickRecord { tick: k, ..TickRecord::default() }, &JointSetpoint::default());
            k += 1;
        }
        assert_eq!(ring.ticks_lost(), 0);
        // One slot short: the tick is lost, none of its items pushed.
        let before = ring.tx.slots();
        ring.begin(k, &TickInput { commands: &many, ..TickInput::at(k) });
        ring.status(k, &LoopStatus::default());
        ring.end(TickRecord { tick: k, ..TickRecord::default() }, &JointSetpoint::default());
        assert_eq!((ring.ticks_lost(), ring.tx.slots()), (1, before));
        sink.drain();
        let end = sink.finish(ring.ticks_lost()).unwrap();
        assert_eq!((end.ticks, end.ticks_lost, end.write_errors), (k, 1, 0));
        let _ = std::fs::remove_file(path);
    }
}
