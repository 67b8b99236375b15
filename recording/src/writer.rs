//! [`Recorder`]: writes a run into an MCAP file, off the loop's thread (the daemon's logger
//! thread owns it). One MCAP channel per stream ([`crate::topics`]), chunked and compressed
//! with zstd (single-threaded: no compression threads beside the loop), a summary with an
//! index at the end ([`Recorder::finish`]), so Foxglove seeks in it; a file cut short (the
//! process killed) still reads up to its last whole chunk.
//!
//! Times: every message of a tick has the tick's wake as its MCAP log time, on the wall clock
//! (CLOCK_MONOTONIC plus [`RecordingInfo::wall_offset_ns`], read once at the start), so a
//! viewer shows real dates and all channels on one time line; its publish time is the
//! message's own stamp (the command's `stamp_ns`, the setpoint's stream clock), mapped the
//! same way. The dujd messages carry the monotonic times themselves, unchanged.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use dujd_ros_msgs::{Header, JointStateRef, Point, Pose, PoseStamped, Quaternion, Time};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, McapError, WriteOptions, Writer};
use messages::{JointSetpoint, JointState, PoseCommand};
use serde::Serialize;

use crate::records::{Limits, Record, RecordingEnd, RecordingInfo, TickRecord};
use crate::{cdr, schemas, topics, JOINT_NAMES};

/// The MCAP metadata record describing the run.
pub const INFO_METADATA: &str = "dujd";
/// The MCAP metadata record with the totals, written at the end.
pub const END_METADATA: &str = "dujd.end";
/// The attachment holding the config text.
pub const CONFIG_ATTACHMENT: &str = "config.toml";
/// The value of the `format` key of [`INFO_METADATA`].
/// (3: `LoopStatus.v5` recorded, with the twist and jog counters; 2: `JointSetpoint.v4` and
/// `LoopStatus.v4`, with the tool pose, and the twist and jog channels; files of formats 1 and
/// 2 hold payloads this dujd cannot decode.)
pub const FORMAT: &str = "dujd-recording 3";

/// The writer's channel ids.
#[derive(Debug, Clone, Copy)]
struct Channels {
    tick: u16,
    command: u16,
    twist: u16,
    jog: u16,
    state: u16,
    setpoint: u16,
    status: u16,
    limits: u16,
    deadline_log: u16,
    ros_command: u16,
    ros_states: u16,
    ros_setpoints: u16,
}

/// The tick as written (`dujd_msgs/msg/Tick`): the record, then the phases derived from it
/// (CDR lays a nested struct's fields in line, so the schema is flat).
#[derive(Debug, Serialize, serde::Deserialize)]
pub(crate) struct TickMsg {
    pub record: TickRecord,
    pub wake_lateness_ns: u64,
    pub receive_ns: u64,
    pub compute_ns: u64,
    pub publish_phase_ns: u64,
    pub tick_ns: u64,
}

impl TickMsg {
    fn of(t: &TickRecord) -> Self {
        Self {
            record: *t,
            wake_lateness_ns: t.woke_ns.saturating_sub(t.nominal_ns),
            receive_ns: t.now_ns.saturating_sub(t.woke_ns),
            compute_ns: t.publish_ns.saturating_sub(t.now_ns),
            publish_phase_ns: t.finished_ns.saturating_sub(t.publish_ns),
            tick_ns: t.finished_ns.saturating_sub(t.woke_ns),
        }
    }
}

/// Writes one run (module docs).
pub struct Recorder<W: Write + Seek> {
    out: Writer<W>,
    ch: Channels,
    buf: Vec<u8>,
    wall_offset_ns: u64,
    limits: Limits,
    sequence: u32,
    /// The items of the tick being received, until its tick record.
    pending: Vec<Record>,
    end: RecordingEnd,
    /// A write failed: nothing more is written (counted in `end.write_errors`).
    failed: bool,
}

impl<W: Write + Seek> std::fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("end", &self.end)
            .field("failed", &self.failed)
            .finish_non_exhaustive()
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// Starts a recording in `out`: the header, the schemas and channels, the run's
    /// description and the config text, and the limits once.
    pub fn new(out: W, info: &RecordingInfo, limits: Limits) -> Result<Self, McapError> {
        let options = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            // rosbag2's profile: ROS tools (rosbags, ros2 bag) open the file as a bag.
            .profile("ros2")
            .library(format!("dujd {}", info.dujd_version));
        let mut out = options.create(out)?;
        let none = BTreeMap::new();
        let mut add = |topic: &str, name: &str, encoding: &str, text: &str, msg_encoding: &str| {
            let schema = out.add_schema(name, encoding, text.as_bytes())?;
            out.add_channel(schema, topic, msg_encoding, &none)
        };
        let payload = |rust_name: &str| {
            let text = schemas::payload_schema(rust_name)
                .unwrap_or_else(|| unreachable!("messages describes {rust_name}"));
            (schemas::payload_schema_name(rust_name), text)
        };
        let mut add_payload = |topic: &str, rust_name: &str| {
            let (name, text) = payload(rust_name);
            add(topic, &name, "ros2msg", &text, "cdr")
        };
        let command = add_payload(topics::POSE_COMMAND, "PoseCommand")?;
        let twist = add_payload(topics::TWIST_COMMAND, "TwistCommand")?;
        let jog = add_payload(topics::JOINT_JOG_COMMAND, "JointJogCommand")?;
        let state = add_payload(topics::JOINT_STATE, "JointState")?;
        let setpoint = add_payload(topics::JOINT_SETPOINT, "JointSetpoint")?;
        let status = add_payload(topics::LOOP_STATUS, "LoopStatus")?;
        let ch = Channels {
            tick: add(topics::TICK, schemas::TICK, "ros2msg", schemas::TICK_TEXT, "cdr")?,
            command,
            twist,
            jog,
            state,
            setpoint,
            status,
            limits: add(topics::LIMITS, schemas::LIMITS, "ros2msg", schemas::LIMITS_TEXT, "cdr")?,
            deadline_log: add(
                topics::DEADLINE_LOG,
                schemas::DEADLINE_LOG_LINE,
                "ros2msg",
                schemas::DEADLINE_LOG_LINE_TEXT,
                "cdr",
            )?,
            ros_command: add(
                topics::ROS_POSE_COMMAND,
                schemas::POSE_STAMPED_ROS,
                "ros2msg",
                &schemas::pose_stamped_ros(),
                "cdr",
            )?,
            ros_states: add(
                topics::ROS_JOINT_STATES,
                schemas::JOINT_STATE_ROS,
                "ros2msg",
                &schemas::joint_state_ros(),
                "cdr",
            )?,
            ros_setpoints: add(
                topics::ROS_JOINT_SETPOINTS,
                schemas::JOINT_STATE_ROS,
                "ros2msg",
                &schemas::joint_state_ros(),
                "cdr",
            )?,
        };
        let meta = [
            ("format", FORMAT.to_owned()),
            ("dujd_version", info.dujd_version.clone()),
            ("manipulator", info.manipulator.clone()),
            ("config_path", info.config_path.clone()),
            ("start_from", info.start_from.clone()),
            ("rate_hz", info.rate_hz.to_string()),
            ("period_ns", info.period_ns.to_string()),
            ("wall_offset_ns", info.wall_offset_ns.to_string()),
            ("start_ns", info.start_ns.to_string()),
        ];
        out.write_metadata(&Metadata {
            name: INFO_METADATA.to_owned(),
            metadata: meta.into_iter().map(|(k, v)| (k.to_owned(), v)).collect(),
        })?;
        out.attach(&Attachment {
            log_time: info.start_ns.saturating_add(info.wall_offset_ns),
            create_time: info.start_ns.saturating_add(info.wall_offset_ns),
            name: CONFIG_ATTACHMENT.to_owned(),
            media_type: "application/toml".to_owned(),
            data: info.config_text.as_bytes().into(),
        })?;
        let mut recorder = Self {
            out,
            ch,
            buf: Vec::with_capacity(1024),
            wall_offset_ns: info.wall_offset_ns,
            limits,
            sequence: 0,
            pending: Vec::with_capacity(64),
            end: RecordingEnd::default(),
            failed: false,
        };
        let limits = recorder.limits;
        recorder.message(recorder.ch.limits, info.start_ns, info.start_ns, &limits)?;
        Ok(recorder)
    }

    fn wall(&self, mono_ns: u64) -> u64 {
        mono_ns.saturating_add(self.wall_offset_ns)
    }

    /// Encodes and writes one message (log time and publish time in monotonic ns).
    fn message<T: Serialize>(
        &mut self,
        channel: u16,
        log_ns: u64,
        publish_ns: u64,
        value: &T,
    ) -> Result<(), McapError> {
        cdr::encode(&mut self.buf, value);
        self.raw(channel, log_ns, publish_ns)
    }

    /// Writes `self.buf` as one message.
    fn raw(&mut self, channel: u16, log_ns: u64, publish_ns: u64) -> Result<(), McapError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: self.wall(log_ns),
            publish_time: self.wall(publish_ns),
        };
        self.out.write_to_known_channel(&header, &self.buf)
    }

    /// Takes one item of the loop's ring. A tick's commands, states and status wait for its
    /// tick record (whose wake dates them all), then are written with it. After a failed write
    /// nothing more is written (counted).
    pub fn write(&mut self, record: &Record) -> Result<(), McapError> {
        let Record::Tick { tick, .. } = record else {
            self.pending.push(*record);
            return Ok(());
        };
        let woke_ns = tick.woke_ns;
        let mut pending = std::mem::take(&mut self.pending);
        pending.push(*record);
        let mut written = Ok(());
        for r in pending.drain(..) {
            if self.failed {
                self.end.write_errors += 1;
            } else if let Err(e) = self.write_record(&r, woke_ns) {
                self.failed = true;
                self.end.write_errors += 1;
                written = Err(e);
            }
        }
        self.pending = pending;
        written
    }

    fn write_record(&mut self, record: &Record, woke_ns: u64) -> Result<(), McapError> {
        match *record {
            Record::Command { tick, command } => {
                self.message(self.ch.command, woke_ns, command.stamp_ns, &(tick, command))?;
                self.ros_pose(&command, woke_ns)
            }
            Record::Twist { tick, twist } => {
                self.message(self.ch.twist, woke_ns, twist.stamp_ns, &(tick, twist))
            }
            Record::Jog { tick, jog } => self.message(self.ch.jog, woke_ns, jog.stamp_ns, &(tick, jog)),
            Record::State { tick, state } => {
                self.message(self.ch.state, woke_ns, state.stamp_ns, &(tick, state))?;
                self.ros_state(&state, woke_ns)
            }
            Record::Status { tick, status } => {
                self.message(self.ch.status, woke_ns, status.stamp_ns, &(tick, status))
            }
            Record::Tick { tick, setpoint } => {
                if tick.published {
                    self.message(self.ch.setpoint, tick.woke_ns, setpoint.stamp_ns, &(tick.tick, setpoint))?;
                    self.ros_setpoint(&setpoint, tick.woke_ns)?;
                }
                self.message(self.ch.tick, tick.woke_ns, tick.nominal_ns, &TickMsg::of(&tick))?;
                self.end.ticks += 1;
                Ok(())
            }
        }
    }

    fn header(&self, stamp_ns: u64, frame_id: &str) -> Header {
        let wall_ns = i64::try_from(self.wall(stamp_ns)).unwrap_or(i64::MAX);
        Header { stamp: Time::from_ns(wall_ns), frame_id: frame_id.to_owned() }
    }

    fn ros_pose(&mut self, c: &PoseCommand, woke_ns: u64) -> Result<(), McapError> {
        let [x, y, z] = c.position_m;
        let [qx, qy, qz, qw] = c.orientation_xyzw;
        let msg = PoseStamped {
            header: self.header(c.stamp_ns, "base"),
            pose: Pose {
                position: Point { x, y, z },
                orientation: Quaternion { x: qx, y: qy, z: qz, w: qw },
            },
        };
        self.message(self.ch.ros_command, woke_ns, c.stamp_ns, &msg)
    }

    fn ros_state(&mut self, s: &JointState, woke_ns: u64) -> Result<(), McapError> {
        let valid = |bit: u32| s.valid & bit != 0;
        let position: [f64; 6] =
            std::array::from_fn(|i| if valid(1 << i) { s.positions[i] } else { f64::NAN });
        let velocity: [f64; 6] =
            std::array::from_fn(|i| if valid(1 << (8 + i)) { s.velocities[i] } else { f64::NAN });
        let any_velocity = s.valid & JointState::VALID_VELOCITIES != 0;
        let msg = JointStateRef {
            header: self.header(s.stamp_ns, ""),
            name: &JOINT_NAMES,
            position: &position,
            velocity: if any_velocity { &velocity } else { &[] },
            effort: &[],
        };
        self.message(self.ch.ros_states, woke_ns, s.stamp_ns, &msg)
    }

    fn ros_setpoint(&mut self, s: &JointSetpoint, woke_ns: u64) -> Result<(), McapError> {
        let msg = JointStateRef {
            header: self.header(s.stamp_ns, ""),
            name: &JOINT_NAMES,
            position: &s.positions,
            velocity: &s.velocities,
            effort: &[],
        };
        self.message(self.ch.ros_setpoints, woke_ns, s.stamp_ns, &msg)
    }

    /// Writes one deadline-log line (its JSON without the newline), logged at `mono_ns`, and
    /// the limits again (a plot draws them as lines).
    pub fn deadline_line(&mut self, json: &[u8], mono_ns: u64) -> Result<(), McapError> {
        if self.failed {
            self.end.write_errors += 1;
            return Ok(());
        }
        // serde_json writes UTF-8; anything else would be shown, not dropped.
        let line = String::from_utf8_lossy(json);
        let written = self.message(self.ch.deadline_log, mono_ns, mono_ns, &line);
        if written.is_err() {
            self.failed = true;
            self.end.write_errors += 1;
        }
        written
    }

    /// Writes the limits (at the start, and once a second from the logger).
    pub fn limits(&mut self, mono_ns: u64) -> Result<(), McapError> {
        if self.failed {
            return Ok(());
        }
        let limits = self.limits;
        self.message(self.ch.limits, mono_ns, mono_ns, &limits).inspect_err(|_| {
            self.failed = true;
            self.end.write_errors += 1;
        })
    }

    /// Finishes the current chunk and flushes it to the file (once a second: a process killed
    /// afterwards loses less).
    pub fn flush(&mut self) -> Result<(), McapError> {
        if self.failed {
            return Ok(());
        }
        self.out.flush()
    }

    /// What was written so far.
    pub fn totals(&self) -> RecordingEnd {
        self.end
    }

    /// Closes the recording: the totals (with `ticks_lost` from the loop), then the summary
    /// and index.
    pub fn finish(mut self, ticks_lost: u64) -> Result<RecordingEnd, McapError> {
        self.end.ticks_lost = ticks_lost;
        let e = self.end;
        let meta = [("ticks", e.ticks), ("ticks_lost", e.ticks_lost), ("write_errors", e.write_errors)];
        if !self.failed {
            self.out.write_metadata(&Metadata {
                name: END_METADATA.to_owned(),
                metadata: meta.into_iter().map(|(k, v)| (k.to_owned(), v.to_string())).collect(),
            })?;
            self.out.finish()?;
        }
        Ok(e)
    }
}
