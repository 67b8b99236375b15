//! The flight recorder end to end: a real `dujd run --record` with faults (bad commands of
//! every kind, an unreachable pose, a stale command, a drive whose joint state goes stale, the
//! stop signal's controlled stop), then `dujd replay` on the file must find every setpoint bit
//! for bit; the same recording replayed with a changed config must name the first tick that
//! differs and the key that changed. `dujd review` reads the recording as it reads the deadline
//! log. And `duj-client soak --trajectory X.mcap` plays a rosbag2 bag written by `rosbags` from
//! PyPI (an independent writer) with its recorded timing, and refuses one with a malformed stamp.

use std::ffi::OsStr;
use std::path::Path;
use std::time::Duration;

use dujd_test_support::trajectory_path;
use dujd_tests::{mcap_python, num, rosbags_python, Scenario};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(90);

/// `tests/bags/{script} FILE` run by `python` (a reader from PyPI): its output.
fn bag_script(python: &Path, script: &str, file: &Path) -> std::process::Output {
    let script = dujd_test_support::repo_root().join("tests/bags").join(script);
    std::process::Command::new(python).arg(&script).arg(file).output().unwrap()
}

/// What `tests/bags/{script}` printed of `file` (JSON); a panic with its stderr when `reader`
/// could not read the file.
fn read_with(python: &Path, script: &str, file: &Path, reader: &str) -> Value {
    let read = bag_script(python, script, file);
    let stderr = String::from_utf8_lossy(&read.stderr);
    assert!(read.status.success(), "{reader} could not read {}:\n{stderr}", file.display());
    serde_json::from_slice(&read.stdout).unwrap()
}

/// `rosbags` from PyPI (an independent reader) opens the recording as a rosbag2 bag and
/// deserialises every message with the file's schemas: a tick message per tick, a setpoint per
/// published setpoint on both the dujd and the `sensor_msgs/msg/JointState` topic.
fn rosbags_reads_every_message(record: &Path, ticks: f64, setpoints: f64) {
    let Some(python) = rosbags_python() else { return };
    let topics = read_with(&python, "read_bag.py", record, "rosbags");
    assert_eq!(num(&topics, "/dujd/tick.count"), ticks, "{topics:#}");
    assert_eq!(num(&topics, "/dujd/tick.consistent"), ticks, "{topics:#}");
    assert_eq!(topics["/dujd/ros/joint_setpoints"]["type"], "sensor_msgs/msg/JointState", "{topics:#}");
    assert_eq!(num(&topics, "/dujd/ros/joint_setpoints.count"), setpoints, "{topics:#}");
    assert_eq!(num(&topics, "/dujd/joint_setpoint.count"), setpoints, "{topics:#}");
    assert_eq!(topics["/dujd/ros/joint_setpoints"]["first"]["name"][5], "q6", "{topics:#}");
    assert_eq!(topics["/dujd/ros/pose_command"]["first"]["frame_id"], "base", "{topics:#}");
    assert!(num(&topics, "/dujd/deadline_log.count") > 3.0, "{topics:#}");
    assert!(num(&topics, "/dujd/ros/joint_states.count") > 1000.0, "{topics:#}");
}

/// `mcap` from PyPI (the format's reference reader) opens the recording from its end, as
/// Foxglove does: the summary's statistics count every message the chunk indexes lead to (each
/// chunk's CRC checked), a tick and a setpoint on both setpoint topics per published setpoint, the
/// config attached and both metadata records indexed. The same file less its last byte (its end
/// magic) is refused by that reader, and `dujd replay` says it was cut short: not IDENTICAL.
fn mcap_reads_it_from_its_summary_and_refuses_it_cut(
    s: &Scenario,
    record: &Path,
    ticks: f64,
    setpoints: f64,
) {
    let Some(python) = mcap_python() else { return };
    let file = read_with(&python, "read_mcap.py", record, "mcap");
    let (summary, messages) = (&file["summary"], &file["read"]);
    assert_eq!(&summary["topics"], messages, "the statistics and the messages disagree: {file:#}");
    let counted: f64 = messages.as_object().unwrap().values().filter_map(Value::as_f64).sum();
    assert_eq!(num(summary, "message_count"), counted, "{file:#}");
    assert_eq!(num(messages, "/dujd/tick"), ticks, "{file:#}");
    assert_eq!(num(messages, "/dujd/joint_setpoint"), setpoints, "{file:#}");
    assert_eq!(num(messages, "/dujd/ros/joint_setpoints"), setpoints, "{file:#}");
    assert_eq!(summary["channels"]["/dujd/ros/joint_setpoints"]["schema"], "sensor_msgs/msg/JointState");
    assert_eq!(summary["channels"]["/dujd/tick"]["message_encoding"], "cdr");
    assert_eq!(summary["attachments"], serde_json::json!(["config.toml"]), "{file:#}");
    assert_eq!(summary["metadata"], serde_json::json!(["dujd", "dujd.end"]), "{file:#}");

    let bytes = std::fs::read(record).unwrap();
    let cut = s.dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 1]).unwrap();
    let refused = bag_script(&python, "read_mcap.py", &cut);
    assert!(!refused.status.success(), "mcap read a file without its end magic");
    let (code, r) = s.replay(&cut, &[], TIMEOUT);
    assert_eq!(r["identical"], false, "a file cut short replayed as IDENTICAL: {r:#}");
    assert_eq!(num(&r, "ticks_identical"), ticks, "every tick is still in it: {r:#}");
    assert!(r["stopped"].as_str().is_some_and(|why| why.contains("end magic")), "{r:#}");
    assert_eq!(code, Some(4), "not identical is exit code 4: {r:#}");
}

#[test]
fn a_recorded_run_with_faults_replays_bit_for_bit_and_a_changed_config_is_named() {
    let mut s = Scenario::new("recording");
    let record = s.dir.join("run.mcap");
    // Started from the drive's joint state, so joint states are inputs too; the simulated drive
    // lives in the client, so its state goes stale when the client ends (a fault).
    s.start_daemon_with(60.0, &["--start-from", "state", "--record", record.to_str().unwrap()]);
    s.wait_for_daemon(TIMEOUT);
    let client = s.run_client(
        &[
            "circle",
            "--simulate-drive",
            "--duration",
            "3",
            "--quiet",
            "--inject",
            "nan-at=400..420",
            "--inject",
            "zero-quaternion-at=700",
            "--inject",
            "unnormalised-quaternion-at=900..905",
            "--inject",
            "out-of-reach-at=1100..1300",
            "--inject",
            "infinity-at=1500",
            "--pause-after",
            "2",
            "--pause-for",
            "0.4",
        ],
        TIMEOUT,
    );
    s.assert_exited_ok(&client, "duj-client circle with faults");
    // A second daemon started by mistake on the same names, once the recording has seconds in
    // it, recording to the same file and logging to the same deadline log: it stops at the services, having written nothing (it
    // truncated the running daemon's recording, which no reader could open afterwards).
    let log_before = std::fs::read(s.deadline_log()).unwrap();
    let mut second = s.run_command(&dujd_tests::binaries().dujd, &s.config, 5.0);
    second
        .arg("--deadline-log")
        .arg(s.deadline_log())
        .args(["--start-from", "state", "--record"])
        .arg(&record);
    let second = dujd_tests::Proc::spawn("dujd (second)", second).finish(TIMEOUT);
    assert_eq!(second.code(), Some(1), "{}", second.stderr);
    assert!(second.stderr.contains("another dujd is already running on these names"), "{}", second.stderr);
    let log_after = std::fs::read_to_string(s.deadline_log()).unwrap();
    assert!(log_after.as_bytes().starts_with(&log_before), "the second daemon rewrote the deadline log");
    assert_eq!(log_after.matches(r#""event":"start""#).count(), 1, "a second start record:\n{log_after}");
    // The drive is gone with the client: the state goes stale, the daemon faults and holds.
    std::thread::sleep(Duration::from_millis(700));
    s.stop_daemon(Duration::from_secs(10));
    let out = s.daemon_output();
    assert!(out.contains("0 lost (the ring was full), 0 items not written"), "{out}");

    let (code, r) = s.replay(&record, &[], TIMEOUT);
    assert_eq!(code, Some(0), "{r:#}\n--- dujd:\n{out}");
    assert_eq!(r["identical"], true, "{r:#}");
    assert_eq!(r["recording_ticks_lost"], 0, "{r:#}");
    let ticks = num(&r, "ticks_identical");
    assert!(ticks >= 3000.0 && ticks == num(&r, "ticks_recorded"), "{r:#}");
    assert!(num(&r, "setpoints_identical") >= 2500.0, "{r:#}");
    rosbags_reads_every_message(&record, ticks, num(&r, "setpoints_identical"));
    mcap_reads_it_from_its_summary_and_refuses_it_cut(&s, &record, ticks, num(&r, "setpoints_identical"));
    // The faults are in the recording: the deadline log it carries has the rejections, the
    // unreachable pose and the stale inputs, and the review of the recording says so.
    let review = s.run_dujd(&[OsStr::new("review"), record.as_os_str(), OsStr::new("--json")], TIMEOUT);
    assert_eq!(review.code(), Some(0), "{}\n{}", review.stdout, review.stderr);
    let mut from_recording: Value = serde_json::from_str(&review.stdout).unwrap();
    let log = s.deadline_log();
    let review = s.run_dujd(&[OsStr::new("review"), log.as_os_str(), OsStr::new("--json")], TIMEOUT);
    let mut from_log: Value = serde_json::from_str(&review.stdout).unwrap();
    // Everything but the file list (its path, and "recording") is the same report.
    let files = from_recording.as_object_mut().unwrap().remove("files").unwrap();
    assert_eq!(files[0]["recording"], true, "{files:#}");
    assert_eq!(files[0]["records"], from_log["files"][0]["records"], "{files:#}\n{from_log:#}");
    from_log.as_object_mut().unwrap().remove("files");
    assert_eq!(from_recording, from_log, "the recording's review differs from the deadline log's");
    let events = &from_log["events"];
    for kind in ["rejected", "unreachable", "stale"] {
        assert!(events[kind]["records"].as_u64().unwrap_or(0) > 0, "no {kind} event: {from_log:#}");
    }

    // The same run on a softer acceleration limit differs once the arm accelerates, and the
    // report names the tick and the key.
    let text = std::fs::read_to_string(&s.config).unwrap();
    let changed = text.replacen("q1 = 229.18", "q1 = 200.0", 1);
    assert_ne!(changed, text, "the shipped config has no q1 = 229.18 acceleration limit");
    let other = s.dir.join("changed.toml");
    std::fs::write(&other, changed).unwrap();
    let (code, r) = s.replay(&record, &[OsStr::new("--config"), other.as_os_str()], TIMEOUT);
    assert_eq!(code, Some(4), "{r:#}");
    assert_eq!(r["identical"], false, "{r:#}");
    let d = &r["first_difference"];
    assert!(d["what"].as_str().unwrap().starts_with("joint_setpoint."), "{r:#}");
    assert!(d["why"][0].as_str().unwrap().contains("acceleration-limits.q1: 229.18 -> 200.0"), "{r:#}");
    assert!(num(d, "tick") > 0.0, "{r:#}");
}

#[test]
fn a_recorded_run_of_twists_and_jogs_replays_bit_for_bit() {
    let mut s = Scenario::new("recording_teleop");
    s.config = dujd_tests::config_path("articulated-fts-cell.toml");
    let record = s.dir.join("teleop.mcap");
    // (The clients wait for the daemon's first setpoint.)
    s.start_daemon_with(60.0, &["--record", record.to_str().unwrap()]);
    // A twisted square, then (once the twists are stale and the arm at rest) a jog of joint 2,
    // then a spin: the kind followed changes twice.
    for args in [
        &["twist", "--duration", "2.5", "--side", "0.03", "--rest", "0.1", "--quiet"][..],
        &["jog", "--joint", "2", "--velocity", "8", "--reverse", "0.5", "--duration", "1.5", "--quiet"],
        &["spin", "--rate", "20", "--reverse", "0.5", "--duration", "1.5", "--quiet"],
    ] {
        let client = s.run_client(args, TIMEOUT);
        s.assert_exited_ok(&client, &format!("duj-client {args:?}"));
    }
    s.stop_daemon(Duration::from_secs(10));
    let out = s.daemon_output();
    assert!(out.contains("0 lost (the ring was full), 0 items not written"), "{out}");
    let (code, r) = s.replay(&record, &[], TIMEOUT);
    eprintln!("replay of a teleop run: {r}");
    assert_eq!(code, Some(0), "{r:#}\n--- dujd:\n{out}");
    assert_eq!(r["identical"], true, "{r:#}");
    let ticks = num(&r, "ticks_identical");
    assert!(ticks >= 5000.0 && ticks == num(&r, "ticks_recorded"), "{r:#}");
    // The twists and jogs were in the recording and given to the controller again.
    assert!(num(&r, "commands_replayed.twists") > 3000.0, "{r:#}");
    assert!(num(&r, "commands_replayed.jogs") > 1000.0, "{r:#}");
    assert_eq!(num(&r, "commands_replayed.poses"), 0.0, "{r:#}");
}

/// The Eq. 17 sweep written as a rosbag2 bag by `rosbags` (`tests/bags/write_pose_bag.py`
/// with `args`) in the scenario's directory; the script's output line (the MCAP file's path, the
/// number of poses, the bag's length in s).
fn write_pose_bag(python: &Path, s: &Scenario, args: &[&str]) -> String {
    let csv = trajectory_path("eq17-articulated-fts.csv");
    let script = dujd_test_support::repo_root().join("tests/bags/write_pose_bag.py");
    let written = std::process::Command::new(python)
        .arg(&script)
        .arg(&csv)
        .arg(s.dir.join("teleop"))
        .args(args)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&written.stdout).into_owned();
    assert!(written.status.success(), "{out}\n{}", String::from_utf8_lossy(&written.stderr));
    out
}

#[test]
fn a_rosbag2_bag_written_by_rosbags_plays_through_the_soak_with_its_recorded_timing() {
    let Some(python) = rosbags_python() else { return };
    let mut s = Scenario::new("bag-soak");
    // The Eq. 17 sweep (20 s, a row every 10 ms) as a bag at half speed: 40 s as recorded.
    let out = write_pose_bag(&python, &s, &["--time-scale", "2"]);
    let fields: Vec<&str> = out.split_whitespace().collect();
    assert_eq!(fields[1..], ["2001", "40.0"], "{out}");
    let mcap = fields[0].to_owned();

    s.start_daemon(60.0);
    s.wait_for_daemon(TIMEOUT);
    let run = s.run_client(
        &[
            "soak",
            "--trajectory",
            &mcap,
            "--duration",
            "6",
            "--max-fk-error",
            "1e-4",
            "--max-step-violations",
            "0",
            "--fifo-priority",
            "10",
            "--json",
        ],
        TIMEOUT,
    );
    s.assert_exited_ok(&run, "duj-client soak --trajectory bag.mcap");
    assert!(
        run.stderr.contains("playing 2001 PoseStamped messages of /teleop/pose_target (40.000 s as recorded"),
        "{}",
        run.stderr
    );
    let r = run.report();
    assert_eq!(r["passed"], true, "{r:#}");
    assert!((num(&r, "soak.trajectory_duration_s") - 40.0).abs() < 1e-9, "{r:#}");
    assert!(num(&r, "soak.loops") > 0.1 && num(&r, "soak.loops") < 0.2, "6 s of 40: {r:#}");
    assert!(num(&r, "soak.expected_setpoints") > 5000.0, "{r:#}");
}

/// A trajectory bag is outside input: a pose whose header stamp is no time (here `nanosec` =
/// 10⁹, written by `rosbags`) refuses the file with the topic, the message and the stamp named,
/// before any command is sent (no daemon needed).
#[test]
fn a_bag_with_a_malformed_stamp_is_refused_by_the_soak_naming_the_message_and_stamp() {
    let Some(python) = rosbags_python() else { return };
    let s = Scenario::new("bag-bad-stamp");
    let out = write_pose_bag(&python, &s, &["--bad-stamp", "7"]);
    let mcap = out.split_whitespace().next().unwrap_or_default().to_owned();
    let run = s.run_client(&["soak", "--trajectory", &mcap, "--duration", "1"], TIMEOUT);
    assert_ne!(run.code(), Some(0), "a malformed stamp was played: {}", run.stderr);
    for part in ["/teleop/pose_target: message 7 (from 0;", "{sec: 1766000000, nanosec: 1000000000}", "10⁹"]
    {
        assert!(run.stderr.contains(part), "{part:?} not in {}", run.stderr);
    }
}
