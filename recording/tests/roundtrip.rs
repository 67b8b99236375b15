//! A recording written by [`Recorder`] reads back as it was given: every tick with its inputs,
//! setpoint and status, bit for bit (NaN payloads included), the deadline-log lines, the run's
//! description and totals; a file cut short reads up to its last whole chunk and says so.

use std::io::Cursor;
use std::ops::ControlFlow;

use dujd_recording::rosbag::read_pose_track;
use dujd_recording::{
    topics, Item, Limits, Record, Recorder, Recording, RecordingEnd, RecordingInfo, TickRecord, MCAP_MAGIC,
};
use dujd_test_support::Rng;
use messages::{JointJogCommand, JointSetpoint, JointState, LoopStatus, PoseCommand, TwistCommand};

fn info() -> RecordingInfo {
    RecordingInfo {
        dujd_version: "0.1.0".into(),
        manipulator: "arm".into(),
        config_path: "c.toml".into(),
        config_text: "name = \"arm\"\n# é\n".into(),
        start_from: "home".into(),
        rate_hz: 1000.0,
        period_ns: 1_000_000,
        wall_offset_ns: 1_700_000_000_000_000_000,
        start_ns: 5_000_000,
    }
}

/// Tick `k`'s items: a command every tick (a NaN one at k = 3), a twist every 3rd tick (two at
/// k = 6), a jog every 5th, a state every other tick, a status every 4th, the setpoint published
/// from k = 1.
fn ticks(n: u64) -> Vec<Record> {
    let mut out = Vec::new();
    for k in 0..n {
        let tick = 10 + 2 * k;
        let mut command = PoseCommand {
            seq: k,
            stamp_ns: 1_000 * k,
            position_m: [0.1 * k as f64, 0.2, 0.3],
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            flags: 0,
            _reserved: 0,
        };
        if k == 3 {
            command.position_m[1] = f64::from_bits(0x7ff8_0000_dead_beef);
        }
        out.push(Record::Command { tick, command });
        if k % 3 == 0 {
            for i in 0..1 + u64::from(k == 6) {
                let twist = TwistCommand {
                    seq: 100 + k + i,
                    stamp_ns: 1_000 * k + i,
                    linear_m_s: [0.01 * k as f64, -0.2, 0.0],
                    angular_rad_s: [0.0, 0.1, -0.3 * i as f64],
                    frame: TwistCommand::FRAME_TOOL,
                    flags: 0,
                };
                out.push(Record::Twist { tick, twist });
            }
        }
        if k % 5 == 0 {
            let jog = JointJogCommand {
                seq: 200 + k,
                stamp_ns: 1_000 * k,
                velocities: [0.1, -0.1, 0.0, 0.2 * k as f64, 0.0, 1e-3],
                mask: 0b10_1011,
                flags: JointJogCommand::FLAG_UNITLESS,
            };
            out.push(Record::Jog { tick, jog });
        }
        if k % 2 == 0 {
            let state = JointState { seq: k, positions: [k as f64; 6], valid: 0x3f, ..JointState::default() };
            out.push(Record::State { tick, state });
        }
        if k % 4 == 0 {
            out.push(Record::Status {
                tick,
                status: LoopStatus { seq: k, ticks: k, ..LoopStatus::default() },
            });
        }
        let setpoint = JointSetpoint {
            seq: k,
            positions: [0.5 * k as f64; 6],
            cpe_m: f64::NAN,
            tool_position_m: [0.6, -0.1 * k as f64, 0.3],
            tool_orientation_xyzw: [0.0, 0.0, 0.6, 0.8],
            ..JointSetpoint::default()
        };
        let record = TickRecord {
            tick,
            periods: 2,
            nominal_ns: tick * 1_000_000,
            woke_ns: tick * 1_000_000 + 30_000,
            now_ns: tick * 1_000_000 + 31_000,
            publish_ns: tick * 1_000_000 + 50_000,
            finished_ns: tick * 1_000_000 + 55_000,
            budget_asked: k as u32,
            budget_granted: k as u32 / 2,
            commands: 1,
            states: u32::from(k % 2 == 0),
            status: 1,
            published: k > 0,
            remote: false,
            shutting_down: k + 1 == n,
            missed: k == 2,
        };
        out.push(Record::Tick { tick: record, setpoint });
    }
    out
}

/// `ticks(n)` recorded in memory, `between(recorder, k, record)` called after the `k`-th record
/// (to write a deadline line or flush there), finished with `ticks_lost`: the file's bytes and
/// the end the recorder returned.
fn recorded(
    n: u64,
    ticks_lost: u64,
    mut between: impl FnMut(&mut Recorder<&mut Cursor<Vec<u8>>>, usize, &Record),
) -> (Vec<u8>, RecordingEnd) {
    let mut cursor = Cursor::new(Vec::new());
    let mut r = Recorder::new(&mut cursor, &info(), Limits::default()).unwrap();
    for (k, rec) in ticks(n).iter().enumerate() {
        r.write(rec).unwrap();
        between(&mut r, k, rec);
    }
    let end = r.finish(ticks_lost).unwrap();
    (cursor.into_inner(), end)
}

#[test]
fn every_tick_reads_back_bit_for_bit_with_its_inputs_and_outputs() {
    let n = 50;
    let (bytes, end) = recorded(n, 3, |r, _, rec| {
        if matches!(rec, Record::Tick { .. }) && rec.tick() == 10 {
            r.deadline_line(br#"{"timestamp":"2026-12-24T00:00:00Z","event":"summary"}"#, 9).unwrap();
        }
    });
    assert_eq!((end.ticks, end.ticks_lost, end.write_errors), (n, 3, 0));
    let recording = Recording::from_bytes(bytes);
    assert_eq!(recording.info().unwrap(), info());
    let end = recording.end().unwrap();
    assert_eq!((end.ticks, end.ticks_lost), (n, 3));
    let expected = ticks(n);
    let mut read = Vec::new();
    let mut lines = 0;
    let outcome = recording
        .items(|item| {
            match item {
                Item::Tick(t) => read.push(t),
                Item::DeadlineLine(l) => {
                    assert!(l.starts_with(b"{\"timestamp\""));
                    lines += 1;
                }
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(outcome.stopped, None);
    assert_eq!((read.len() as u64, lines), (n, 1));
    // Each tick's items, in the ring's order, against what was read.
    let mut i = 0;
    for t in &read {
        let mine: Vec<&Record> = expected[i..].iter().take_while(|r| r.tick() == t.record.tick).collect();
        i += mine.len();
        let commands: Vec<PoseCommand> = mine
            .iter()
            .filter_map(|r| if let Record::Command { command, .. } = r { Some(*command) } else { None })
            .collect();
        assert_eq!(commands.len(), t.commands.len());
        for (a, b) in commands.iter().zip(&t.commands) {
            let bits = |c: &PoseCommand| c.position_m.map(f64::to_bits);
            assert_eq!((a.seq, a.stamp_ns, bits(a)), (b.seq, b.stamp_ns, bits(b)));
        }
        let twists: Vec<TwistCommand> = mine
            .iter()
            .filter_map(|r| if let Record::Twist { twist, .. } = r { Some(*twist) } else { None })
            .collect();
        assert_eq!(twists, t.twists);
        let jogs: Vec<JointJogCommand> = mine
            .iter()
            .filter_map(|r| if let Record::Jog { jog, .. } = r { Some(*jog) } else { None })
            .collect();
        assert_eq!(jogs, t.jogs);
        let states = mine.iter().filter(|r| matches!(r, Record::State { .. })).count();
        assert_eq!(states, t.states.len());
        assert_eq!(mine.iter().any(|r| matches!(r, Record::Status { .. })), t.status.is_some());
        let Some(Record::Tick { tick, setpoint }) = mine.last() else { panic!("no tick last") };
        assert_eq!(*tick, t.record);
        assert_eq!(t.setpoint.map(|s| s.positions), tick.published.then_some(setpoint.positions));
        let pose = |s: &JointSetpoint| (s.tool_position_m, s.tool_orientation_xyzw);
        assert_eq!(t.setpoint.as_ref().map(pose), tick.published.then(|| pose(setpoint)));
        assert!(t.setpoint.is_none_or(|s| s.cpe_m.is_nan()));
    }
    assert_eq!(i, expected.len());
    // The commands' PoseStamped view is a pose track for the soak.
    let track = read_pose_track(recording.bytes(), None).unwrap();
    assert_eq!((track.topic.as_str(), track.samples.len() as u64), (topics::ROS_POSE_COMMAND, n));
    assert_eq!(track.samples[1].position, [0.1, 0.2, 0.3]);
    assert_eq!(track.samples[1].frame_id, "base");
}

#[test]
fn a_recording_cut_short_reads_its_whole_chunks_and_says_where_it_stopped() {
    let n = 3000;
    let (mut bytes, _) = recorded(n, 0, |r, k, _| {
        if k % 2000 == 1999 {
            r.flush().unwrap();
        }
    });
    let whole = bytes.len();
    bytes.truncate(whole * 2 / 3);
    let recording = Recording::from_bytes(bytes);
    assert_eq!(recording.info().unwrap().manipulator, "arm");
    assert!(recording.end().is_none(), "a cut file has no end record");
    let mut ticks_read = 0;
    let outcome = recording
        .items(|item| {
            ticks_read += u64::from(matches!(item, Item::Tick(_)));
            ControlFlow::Continue(())
        })
        .unwrap();
    assert!(outcome.stopped.is_some(), "{outcome:?}");
    assert!(ticks_read > 0 && ticks_read < n, "{ticks_read} of {n} ticks");
}

#[test]
fn a_file_that_is_not_a_dujd_recording_is_refused_with_the_reason() {
    let e = Recording::from_bytes(b"hello".to_vec()).info().unwrap_err().to_string();
    assert!(e.contains("not an MCAP file"), "{e}");
}

#[test]
fn damage_before_the_runs_description_is_named_damage_not_another_file() {
    // Both were "not written by dujd run --record".
    let (file, _) = recorded(10, 0, |_, _, _| {});
    // The magic alone: cut short right after it.
    let e = Recording::from_bytes(file[..8].to_vec()).info().unwrap_err().to_string();
    assert!(!e.contains("not written by dujd"), "{e}");
    // The first record's length (after the magic and its opcode) made 2^40.
    let mut damaged = file.clone();
    damaged[9..17].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let e = Recording::from_bytes(damaged).info().unwrap_err().to_string();
    assert!(!e.contains("not written by dujd") && e.contains("reading the recording"), "{e}");
}

#[test]
fn a_recording_with_flipped_bits_is_named_damaged_and_an_intact_one_is_not() {
    let (bytes, _) = recorded(3000, 0, |_, _, _| {});
    assert_eq!(Recording::from_bytes(bytes.clone()).damage(), None, "the intact file");
    // 64 bytes flipped a third into the file: inside a chunk, as a disk or a copy would.
    let mut cut = bytes.clone();
    cut.truncate(bytes.len() * 2 / 3);
    assert_eq!(Recording::from_bytes(cut).damage(), None, "a file cut short is not damaged");
    let mut flipped = bytes.clone();
    let at = flipped.len() / 3;
    for b in &mut flipped[at..at + 64] {
        *b ^= 0xff;
    }
    let damage = Recording::from_bytes(flipped).damage();
    assert!(damage.is_some(), "{damage:?}");
    // One bit flipped where the chunk still decompresses, into other bytes: only its CRC tells.
    let recording = (bytes.len() / 3..bytes.len() * 2 / 3)
        .step_by(97)
        .map(|at| {
            let mut one = bytes.clone();
            one[at] ^= 0x10;
            Recording::from_bytes(one)
        })
        .find(|r| r.damage().is_some_and(|d| d.contains("CRC")))
        .expect("a flipped bit the chunk's CRC tells");
    // Reading stops before the damaged chunk, naming it, and every tick read is as recorded
    // (read unchecked, the damaged chunk's messages came out first: ticks of garbage, or an
    // error about tick numbers that named no damage).
    let mut expected = Vec::new();
    Recording::from_bytes(bytes)
        .items(|item| {
            if let Item::Tick(t) = item {
                expected.push(*t);
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    let mut read = 0;
    let outcome = recording
        .items(|item| {
            if let Item::Tick(t) = item {
                // (Debug: a NaN cpe_m equals itself there.)
                assert_eq!(format!("{t:?}"), format!("{:?}", expected[read]), "tick {read} differs");
                read += 1;
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    let stopped = outcome.stopped.expect("reading says where it stopped");
    assert!(stopped.contains("damaged chunk") && stopped.contains("CRC"), "{stopped}");
    assert!(read > 0 && read < expected.len(), "{read} of {} ticks", expected.len());
}

#[test]
fn a_recording_missing_its_last_bytes_reads_every_tick_and_says_it_was_cut() {
    let n = 500;
    let (whole, _) = recorded(n, 0, |_, _, _| {});
    let read_all = |bytes: Vec<u8>| {
        let mut ticks_read = 0;
        let outcome = Recording::from_bytes(bytes)
            .items(|item| {
                ticks_read += u64::from(matches!(item, Item::Tick(_)));
                ControlFlow::Continue(())
            })
            .unwrap();
        (ticks_read, outcome.stopped)
    };
    assert_eq!(read_all(whole.clone()), (n, None), "the whole file");
    // One byte off the end magic, then the whole magic: the records are all there.
    for lost in [1, MCAP_MAGIC.len()] {
        let cut = whole[..whole.len() - lost].to_vec();
        let (ticks_read, stopped) = read_all(cut);
        assert_eq!(ticks_read, n, "{lost} bytes lost");
        let why = stopped.unwrap_or_else(|| panic!("{lost} bytes lost, and reading did not say so"));
        assert!(why.contains("end magic"), "{lost} bytes lost: {why}");
    }
}

/// One random damage to a file: 8 bytes overwritten with a length-like value (all ones, random,
/// or random shifted small), a bit flipped, the file cut, or a byte inserted.
fn damage(rng: &mut Rng, bytes: &mut Vec<u8>) -> String {
    let at = rng.below(bytes.len());
    match rng.below(4) {
        0 => {
            let value = match rng.below(3) {
                0 => u64::MAX,
                1 => rng.next_u64(),
                _ => rng.next_u64() >> rng.below(60),
            };
            let end = (at + 8).min(bytes.len());
            bytes[at..end].copy_from_slice(&value.to_le_bytes()[..end - at]);
            format!("{value:#x} written at {at}")
        }
        1 => {
            let bit = rng.below(8);
            bytes[at] ^= 1 << bit;
            format!("bit {bit} flipped at {at}")
        }
        2 => {
            bytes.truncate(at.max(1));
            format!("cut to {} bytes", at.max(1))
        }
        _ => {
            let byte = rng.next_u64() as u8;
            bytes.insert(at, byte);
            format!("{byte:#04x} inserted at {at}")
        }
    }
}

#[test]
fn a_damaged_file_is_read_up_to_its_damage_or_refused_and_never_crashes_the_reader() {
    // Lengths inside zstd chunks decompressed from damaged bytes once reached the allocator as
    // they were: "capacity overflow", or an abort on "memory allocation of 360287970189639689
    // bytes failed", within the first 1500 damaged files of every seed tried.
    let (whole, _) = recorded(300, 0, |r, _, rec| {
        if rec.tick() == 20 {
            r.deadline_line(br#"{"event":"summary"}"#, 9).unwrap();
        }
    });
    let mut rng = Rng::from_env_or_clock("DAMAGE_SEED", "damaged recordings");
    for file in 0..1500 {
        let mut bytes = whole.clone();
        let damages: Vec<String> = (0..1 + rng.below(3)).map(|_| damage(&mut rng, &mut bytes)).collect();
        let read = std::panic::catch_unwind(|| {
            let recording = Recording::from_bytes(bytes);
            let _ = recording.info();
            let _ = recording.end();
            let _ = recording.items(|_| ControlFlow::Continue(()));
            let _ = recording.deadline_lines(|_| {});
            let _ = recording.damage();
            let _ = read_pose_track(recording.bytes(), None);
        });
        assert!(read.is_ok(), "damaged file {file} ({}) crashed a reader", damages.join(", "));
    }
}
