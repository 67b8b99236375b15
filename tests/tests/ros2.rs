//! End-to-end: a ROS 2 node that nobody here wrote the DDS of drives a real `dujd` through the
//! real `dujd-ros2` bridge.
//!
//! The ROS 2 node is `tests/ros2/cyclone_peer.py`: Cyclone DDS from PyPI (`cyclonedds`, its own C
//! library, no ROS installation) speaking ROS 2's wire conventions (`rt/` topics,
//! `geometry_msgs::msg::dds_::PoseStamped_` type names, CDR). It commands PoseStamped targets,
//! plays the drive's driver on the joint-state topic, and checks the bridge's three outputs
//! (setpoint JointState, Float64MultiArray, DiagnosticArray), the answered-pose headers and the
//! ROS graph entry. Beside it, in the same run, `duj-client` drives a second daemon over
//! iceoryx2 directly, so the two latencies are measured under the same load.
//!
//! Each test has its own iceoryx2 prefix and service prefix ([`Scenario`]), a DDS domain and a
//! ROS namespace of its own (every topic is under it), so tests and other runs on the machine
//! do not see each other. No test asserts a time: the latencies are printed, not judged.
//!
//! The peer needs a Python with `cyclonedds` ([`ros2_peer_python`]); without one the tests skip
//! with a message, unless `DUJD_ROS2_PEER_REQUIRED=1` (`scripts/test` sets it).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use dujd_tests::{
    assert_daemon_answered_throughout, binaries, bridge_binary, bridge_humble_binary, load_average, num,
    repo_root, ros2_peer_python, Proc, Scenario, CLIENT_WAIT_S, DEFAULT_NAME,
};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(120);
/// `loop.command-delay-ms` for a 100 Hz controller (the README's advice; the Python client's
/// circle test uses the same).
const DELAY_MS: u32 = 15;
/// The joint names of the test's bridge config.
const JOINTS: &str = "joint_1,joint_2,joint_3,joint_4,joint_5,joint_6";
/// The commanded path's tolerance for the FK check: a 100 Hz circle followed 15 ms behind is
/// micrometres off its chords; a stalled peer or daemon on a loaded two-CPU machine makes the
/// daemon extrapolate (the Python client's test bounds the same at 2 mm).
const PATH_TOLERANCE_M: f64 = 2e-3;
/// The largest share of a tracking run's setpoints (those after the settling time, every other
/// one) that the peer may leave out of the FK check: it excludes 2 s after each of its own send
/// gaps, each gap in the setpoint stream and each pose answered later than the delay + 30 ms
/// (`cyclone_peer.py` `fk_check`), and without a bound a run where every pose answered late
/// would pass on nothing judged (every window reaches 2 s past its cause: the share goes to 1).
/// Observed in three runs on the shared two-core machine at load 6.5-8.6: the circle (10 s)
/// 34-46 %, the Humble run (6 s: 4 s judged, so each window is half of it) 51-60 %, the restart
/// (16 s, with its outage) 55-58 %, with one to six windows. Three quarters keeps at least a quarter of every run judged
/// (above the 300-setpoint floor in each), with a margin over the worst share seen.
const MAX_EXCLUDED_SHARE: f64 = 0.75;

static NEXT: AtomicU32 = AtomicU32::new(0);

/// One test's ROS side: a DDS domain and namespace of its own, the configs in the scenario's
/// directory.
struct Ros2 {
    python: PathBuf,
    domain: u16,
    namespace: String,
    arm_config: PathBuf,
    bridge_config: PathBuf,
}

impl Ros2 {
    /// The daemon's config (`loop.command-delay-ms` = [`DELAY_MS`]) and a bridge config for it;
    /// `None` (the test skips) without a Python with cyclonedds.
    fn new(s: &mut Scenario, status_rate_hz: u32) -> Option<Ros2> {
        let python = ros2_peer_python()?;
        let n = NEXT.fetch_add(1, Ordering::SeqCst);
        let pid = std::process::id();
        let domain = 1 + ((pid.wrapping_mul(7) + n) % 200) as u16;
        let namespace = format!("/e2e_{pid}_{n}");
        let text = std::fs::read_to_string(&s.config).expect("reading the default config");
        assert!(text.contains("command-delay-ms = 2 "), "the default config changed: adapt this test");
        let arm_config = s.dir.join("arm.toml");
        std::fs::write(
            &arm_config,
            text.replace("command-delay-ms = 2 ", &format!("command-delay-ms = {DELAY_MS} ")),
        )
        .expect("writing the arm config");
        s.config = arm_config.clone();
        let bridge_config = s.dir.join("bridge.toml");
        let joints: Vec<String> = JOINTS.split(',').map(|j| format!("{j:?}")).collect();
        std::fs::write(
            &bridge_config,
            format!(
                r#"[ros]
domain-id = {domain}
namespace = "{namespace}"
node-name = "bridge"

[arm]
config = "arm.toml"
base-frame = "base_link"
tool-frame = "tool0"
joint-names = [{joints}]

[topics]
pose-target = "~/pose_target_cmds"
twist = "~/delta_twist_cmds"
joint-jog = "~/delta_joint_cmds"
joint-states = "joint_states"
setpoints = "~/joint_setpoints"
forward-commands = "forward_position_controller/commands"
answered-pose = "~/answered_pose"
diagnostics = "diagnostics"

[limits]
status-rate-hz = {status_rate_hz}
"#,
                joints = joints.join(", ")
            ),
        )
        .expect("writing the bridge config");
        Some(Ros2 { python, domain, namespace, arm_config, bridge_config })
    }

    /// Starts the scenario's daemon from the joint state (which the peer's drive reports
    /// through the bridge), then the bridge `bin` against it; both for at most `duration_s`.
    fn start(&self, s: &mut Scenario, bin: &Path, duration_s: f64) -> Proc {
        s.start_daemon_with(duration_s + 5.0, &["--start-from", "state"]);
        s.wait_for_daemon(Duration::from_secs(30));
        self.start_bridge(s, bin, duration_s)
    }

    /// Starts the bridge against the scenario's daemon and waits for its start line.
    fn start_bridge(&self, s: &Scenario, bin: &Path, duration_s: f64) -> Proc {
        let mut cmd = s.run_command(bin, &self.bridge_config, duration_s);
        cmd.env("RUST_LOG", "info,rustdds=warn,ros2_client=error");
        let mut bridge = Proc::spawn("dujd-ros2", cmd);
        bridge.wait_for_stderr(&format!("dujd-ros2 {DEFAULT_NAME} on DDS domain"), Duration::from_secs(30));
        bridge
    }

    /// The peer in `mode` with the topics of the bridge config.
    fn peer(&self, mode: &str, distro: &str, args: &[&str]) -> Command {
        let ns = &self.namespace;
        let mut cmd = Command::new(&self.python);
        cmd.arg(repo_root().join("tests/ros2/cyclone_peer.py"))
            .arg(mode)
            .args(["--domain", &self.domain.to_string()])
            .args(["--pose-topic", &format!("{ns}/bridge/pose_target_cmds")])
            .args(["--twist-topic", &format!("{ns}/bridge/delta_twist_cmds")])
            .args(["--jog-topic", &format!("{ns}/bridge/delta_joint_cmds")])
            .args(["--setpoint-topic", &format!("{ns}/bridge/joint_setpoints")])
            .args(["--forward-topic", &format!("{ns}/forward_position_controller/commands")])
            .args(["--answered-topic", &format!("{ns}/bridge/answered_pose")])
            .args(["--diagnostics-topic", &format!("{ns}/diagnostics")])
            .args(["--joint-states-topic", &format!("{ns}/joint_states")])
            .args(["--bridge-node", &format!("{ns}/bridge")])
            .args(["--distro", distro])
            .args(["--joint-names", JOINTS])
            .arg("--dujd")
            .arg(&binaries().dujd)
            .arg("--config")
            .arg(&self.arm_config)
            .args(["--delay-ms", &DELAY_MS.to_string()])
            .args(args);
        cmd
    }
}

/// The peer's JSON report; panics with everyone's output if it failed.
fn report_of(run: &dujd_tests::Finished, context: &dyn Fn() -> String) -> Value {
    assert_eq!(run.code(), Some(0), "the Cyclone peer failed:\n{}\n{}", run.stderr, context());
    serde_json::from_str(run.stdout.trim()).unwrap_or_else(|e| {
        panic!("the peer's stdout is not JSON ({e}):\n{}\n{}\n{}", run.stdout, run.stderr, context())
    })
}

/// Everyone's output, for a failure message: the peer's stderr, then each named process's.
fn outputs(peer: &dujd_tests::Finished, procs: &[(&str, String)]) -> String {
    let mut out = format!("--- peer stderr:\n{}", peer.stderr);
    for (name, text) in procs {
        out.push_str(&format!("\n--- {name}:\n{text}"));
    }
    out
}

/// A bridge counter from the last `/diagnostics` the peer received (0 if absent).
fn bridge_count(r: &Value, key: &str) -> u64 {
    r["diagnostics"]["last_bridge"]["values"][key].as_str().and_then(|v| v.parse().ok()).unwrap_or(0)
}

/// A loop-status value from the last `/diagnostics`.
fn loop_value(r: &Value, key: &str) -> Option<f64> {
    r["diagnostics"]["last_loop"]["values"][key].as_str().and_then(|v| v.parse().ok())
}

fn us(v: &Value) -> String {
    v.as_f64().map_or_else(|| "-".to_owned(), |x| format!("{x:.0}"))
}

/// How much of the run the FK check left out, and why (the peer's `fk` report).
fn excluded(fk: &Value) -> String {
    let pct = |key: &str| fk[key].as_f64().map_or_else(|| "-".to_owned(), |x| format!("{:.1}", 100.0 * x));
    format!(
        "{} of {} setpoints after the settling time excluded ({} %; the windows cover {} % of the time; windows {})",
        fk["excluded"],
        fk["eligible"],
        pct("excluded_share"),
        pct("excluded_time_share"),
        fk["excluded_windows_by_cause"]
    )
}

/// What every tracking run must show: the outputs flowed, with the configured names, the
/// forward commands are the setpoints, the setpoints lie on the commanded path, the diagnostics
/// carry both statuses, and the ROS graph lists the bridge's node in the distribution's layout.
/// Sends the bridge `SIGTERM` and requires a clean stop: exit 0, and the signal taken by the
/// bridge's own thread, not rustdds's event loop (whose poll failed with EINTR, before, and the
/// participant logged an error for every reader and writer). Returns what it wrote.
fn stop_cleanly(bridge: Proc) -> dujd_tests::Finished {
    bridge.ask_to_stop();
    let done = bridge.finish(Duration::from_secs(20));
    assert_eq!(done.code(), Some(0), "the bridge did not stop cleanly:\n{}", done.stderr);
    assert!(
        !done.stderr.contains("dp_event_loop") && !done.stderr.contains("Interrupted system call"),
        "the signal reached the DDS event loop:\n{}",
        done.stderr
    );
    done
}

fn assert_tracked(r: &Value, duration_s: f64, gid_bytes: u64, context: &dyn Fn() -> String) {
    let setpoints = num(r, "setpoints");
    assert!(
        setpoints >= 0.5 * 1000.0 * duration_s,
        "{setpoints} setpoints in {duration_s} s at 1 kHz: {r:#}\n{}",
        context()
    );
    assert_eq!(r["setpoint_names_ok"], Value::Bool(true), "setpoint names: {r:#}");
    let forward = num(r, "forward");
    assert!(forward >= 0.5 * setpoints, "{forward} forward commands for {setpoints} setpoints: {r:#}");
    // Each forward command carries a setpoint's positions in q1..q6 order (a JointState the peer
    // lost under load, or the one a killed bridge did not send, leaves its twin unmatched).
    let matched = num(r, "forward_matching_a_setpoint");
    assert!(matched >= 0.999 * forward, "{} forward commands are no setpoint: {r:#}", forward - matched);
    assert_eq!(num(r, "answered_unknown"), 0.0, "an answered header the peer never sent: {r:#}");
    let commands = num(r, "commands");
    assert!(
        num(r, "latency.samples") >= 0.5 * commands,
        "{commands} poses sent, answers: {r:#}\n{}",
        context()
    );

    let fk = &r["fk"];
    let share = fk["excluded_share"].as_f64();
    eprintln!("FK check of the setpoints: {} judged; {}", fk["judged"], excluded(fk));
    assert!(
        num(fk, "judged") >= 300.0,
        "too few setpoints judged by FK ({}): {fk:#}\n{}",
        excluded(fk),
        context()
    );
    assert!(
        share.is_some_and(|x| x <= MAX_EXCLUDED_SHARE),
        "{}: more than {:.0} % left out of the FK check: {fk:#}\n{}",
        excluded(fk),
        100.0 * MAX_EXCLUDED_SHARE,
        context()
    );
    assert!(num(fk, "worst_m") < PATH_TOLERANCE_M, "setpoints off the commanded path: {fk:#}\n{}", context());
    assert!(num(fk, "orientation_worst_rad") < 1e-2, "setpoints off the commanded orientation: {fk:#}");

    let d = &r["diagnostics"];
    assert!(num(d, "received") >= 2.0, "diagnostics: {d:#}");
    let names: Vec<&str> = d["names"].as_array().into_iter().flatten().filter_map(Value::as_str).collect();
    assert_eq!(
        names,
        [format!("dujd: {DEFAULT_NAME} loop"), format!("dujd_ros2: {DEFAULT_NAME} bridge")],
        "{d:#}"
    );
    assert!(d["loop_modes"]["tracking"].as_u64() >= Some(1), "the loop never reported tracking: {d:#}");
    // Good input is refused only when it arrived older than [stamps] max-age-ms (100 ms: the
    // peer or the bridge stalled that long on a loaded machine; the daemon would hold it stale
    // anyway), and then rarely.
    for input in ["pose_target", "joint_states"] {
        let refused = bridge_count(r, &format!("rejected.{input}"));
        let stale = bridge_count(r, &format!("rejected.{input}.stamp-too-old"));
        let received = bridge_count(r, &format!("received.{input}"));
        assert_eq!(refused, stale, "good {input} refused for another reason than a stall: {d:#}");
        assert!(stale * 50 <= received, "{stale} of {received} {input} arrived stale: {d:#}");
        if stale > 0 {
            eprintln!("{stale} of {received} {input} arrived older than max-age-ms (the machine stalled)");
        }
    }

    let g = &r["graph"];
    assert_eq!(
        g["found"],
        Value::Bool(true),
        "the bridge's node is not in ros_discovery_info: {g:#}\n{}",
        context()
    );
    assert_eq!(num(g, "gid_bytes"), gid_bytes as f64, "{g:#}");
    // Its subscriptions (pose targets, joint states) and publications (setpoints, forward
    // commands, answered poses, diagnostics, ros2-client's parameter events).
    assert!(num(g, "readers") >= 2.0 && num(g, "writers") >= 5.0, "{g:#}");
}

#[test]
fn a_ros2_node_on_cyclone_dds_drives_the_arm_around_a_circle_beside_an_iceoryx2_client() {
    let mut s = Scenario::new("ros2-circle");
    let Some(ros) = Ros2::new(&mut s, 10) else { return };
    const DURATION_S: f64 = 10.0;
    // The ROS path: daemon A and the bridge.
    let bridge = ros.start(&mut s, bridge_binary(), DURATION_S + 35.0);
    // The iceoryx2 path: daemon B, same config, its own service prefix, commanded by duj-client.
    let prefix_b = format!("{}_b", s.env.service_prefix);
    let mut daemon_b = Proc::spawn("dujd B", {
        let mut cmd = Command::new(&binaries().dujd);
        cmd.arg("run")
            .arg("--config")
            .arg(&ros.arm_config)
            .args(["--service-prefix", &prefix_b, "--iceoryx-prefix", &s.env.iox_prefix])
            .args(["--duration", &(DURATION_S + 40.0).to_string(), "--start-from", "home"])
            .arg("--deadline-log")
            .arg(s.dir.join("deadline-b.log"));
        cmd
    });
    daemon_b.wait_for_stderr(&format!("dujd {DEFAULT_NAME} on"), Duration::from_secs(30));

    let load_before = load_average();
    let peer =
        Proc::spawn("cyclone peer", ros.peer("track", "jazzy", &["--duration", &DURATION_S.to_string()]));
    // The client drives daemon B (the scenario's helpers name daemon A's prefix).
    let mut client = Command::new(&binaries().client);
    client
        .arg("--config")
        .arg(&ros.arm_config)
        .args(["--service-prefix", &prefix_b, "--iceoryx-prefix", &s.env.iox_prefix, "--wait", CLIENT_WAIT_S])
        .args(["--rate-hz", "100", "--duration", &DURATION_S.to_string(), "--json", "circle"]);
    let client = Proc::spawn("duj-client", client);
    let peer_run = peer.finish(TIMEOUT);
    let client_run = client.finish(TIMEOUT);
    let load_after = load_average();
    let context = || {
        outputs(
            &peer_run,
            &[("bridge", bridge.stderr()), ("dujd A", s.daemon_output()), ("dujd B", daemon_b.stderr())],
        )
    };
    let r = report_of(&peer_run, &context);
    assert_eq!(client_run.code(), Some(0), "duj-client: {}\n{}", client_run.stderr, context());
    let c = client_run.report();

    let l = &r["latency"];
    let cl = &c["latency"];
    eprintln!(
        "PoseStamped -> setpoint JointState over DDS + dujd-ros2: p50 {} µs, p99 {} µs, max {} µs ({} poses; answered header p50 {} p99 {} µs)\n\
         PoseCommand -> JointSetpoint, duj-client over iceoryx2:     p50 {} µs, p99 {} µs, max {} µs ({} commands)\n\
         same run, both at 100 Hz, two daemons at 1 kHz; load average before {load_before}, after {load_after}\n\
         FK of the ROS setpoints against the path: {} judged, median {:.2e} m, p99 {:.2e} m, worst {:.2e} m \
         (nearest point behind the stamp less the delay: median {:.1} ms, p95 {:.1} ms)",
        us(&l["p50_us"]),
        us(&l["p99_us"]),
        us(&l["max_us"]),
        l["samples"],
        us(&l["answered_header_p50_us"]),
        us(&l["answered_header_p99_us"]),
        us(&cl["p50_us"]),
        us(&cl["p99_us"]),
        us(&cl["max_us"]),
        cl["samples"],
        num(&r["fk"], "judged"),
        num(&r["fk"], "median_m"),
        num(&r["fk"], "p99_m"),
        num(&r["fk"], "worst_m"),
        num(&r["fk"], "lag_p50_ms"),
        num(&r["fk"], "lag_p95_ms"),
    );
    assert_tracked(&r, DURATION_S, 16, &context);
    assert_daemon_answered_throughout(&c);
    assert!(num(&c, "latency.samples") > 0.0, "{c:#}");
    // Nothing malformed reached daemon A: the bridge refused nothing and the daemon rejected nothing.
    assert_eq!(loop_value(&r, "rejected_commands"), Some(0.0), "{:#}", r["diagnostics"]);
}

#[test]
fn bad_ros_input_is_refused_counted_and_logged_at_a_limited_rate_and_nothing_reaches_the_daemon() {
    let mut s = Scenario::new("ros2-bad");
    let Some(ros) = Ros2::new(&mut s, 10) else { return };
    const K: u64 = 20;
    let bridge = ros.start(&mut s, bridge_binary(), 55.0);
    let run = Proc::spawn("cyclone peer", ros.peer("bad", "jazzy", &["--bad-count", &K.to_string()]))
        .finish(TIMEOUT);
    let context = || outputs(&run, &[("bridge", bridge.stderr()), ("dujd", s.daemon_output())]);
    let r = report_of(&run, &context);
    eprintln!(
        "bad input: sent {}; bridge counters {:#}",
        r["sent_bad"], r["diagnostics"]["last_bridge"]["values"]
    );

    for (kind, key) in [
        ("wrong-frame", "rejected.pose_target.wrong-frame"),
        ("non-finite", "rejected.pose_target.non-finite"),
        ("non-unit-quaternion", "rejected.pose_target.non-unit-quaternion"),
        ("stamp-too-old", "rejected.pose_target.stamp-too-old"),
        ("stamp-in-future", "rejected.pose_target.stamp-in-future"),
        ("malformed-stamp", "rejected.pose_target.malformed-stamp"),
        ("stamp-out-of-order", "rejected.pose_target.stamp-out-of-order"),
        ("undecodable", "rejected.pose_target.undecodable"),
        ("joint-names", "rejected.joint_states.joint-names"),
        ("joint-count", "rejected.joint_states.joint-count"),
        ("joint-non-finite", "rejected.joint_states.non-finite"),
    ] {
        assert_eq!(r["sent_bad"][kind].as_u64(), Some(K), "{kind} sent: {r:#}");
        let input = if key.contains("joint_states") { "joint_states" } else { "pose_target" };
        let lost = bridge_count(&r, &format!("lost_in_dds.{input}"));
        let counted = bridge_count(&r, key);
        // Every one counted, unless DDS dropped samples before the bridge read them (counted
        // too); too old also counts the rare good pose that a stalled machine delivered late.
        let late_good =
            if kind == "stamp-too-old" { bridge_count(&r, "received.pose_target") / 50 } else { 0 };
        assert!(
            counted <= K + late_good && counted + lost >= K,
            "{key} = {counted} of {K} sent ({lost} lost in DDS): {r:#}\n{}",
            context()
        );
    }
    let flood = bridge_count(&r, "rejected.pose_target.flood");
    assert!(flood > 0, "a flood of {} poses in {} s was not cut: {r:#}", r["flood_sent"], r["flood_s"]);
    // The daemon saw none of it and still follows: tracking, no rejected command, answers after the flood.
    assert_eq!(loop_value(&r, "rejected_commands"), Some(0.0), "{:#}", r["diagnostics"]);
    assert!(
        r["diagnostics"]["loop_modes_after"]["tracking"].as_u64() >= Some(1),
        "the loop did not report tracking after the flood: {:#}",
        r["diagnostics"]
    );
    assert!(num(&r, "answered_after_flood") > 0.0, "{r:#}");
    assert!(
        r["diagnostics"]["bridge_levels"]["1"].as_u64() >= Some(1),
        "no WARN for the refusals: {:#}",
        r["diagnostics"]
    );

    // Nothing crashed; the log named each refusal, at most once a second per kind.
    let done = stop_cleanly(bridge);
    let lines = |needle: &str| done.stderr.lines().filter(|l| l.contains(needle)).count();
    assert!(
        lines("pose_target refused (wrong-frame: frame_id \"map\" is not the base frame") >= 1,
        "{}",
        done.stderr
    );
    assert!(lines("joint_states refused (joint-names: joint \"not_a_joint\"") >= 1, "{}", done.stderr);
    for kind in ["wrong-frame", "non-finite", "stamp-too-old", "flood"] {
        let n = lines(&format!("pose_target refused ({kind}"));
        assert!(
            n < K as usize,
            "{n} log lines for {K} refusals of {kind}: the log is not rate-limited\n{}",
            done.stderr
        );
    }
}

/// A spin's tool point may move this much (m): the daemon integrates a pure rotation about the
/// tool point, which stays where it was on the target; the setpoints follow the targets through
/// the jerk-limited generator (micrometres behind a 0.3 rad/s turn).
const SPIN_TOOL_POINT_M: f64 = 1e-3;

#[test]
fn twist_and_joint_jog_from_ros_move_the_arm_as_commanded_and_bad_ones_are_refused_and_counted() {
    let mut s = Scenario::new("ros2-teleop");
    let Some(ros) = Ros2::new(&mut s, 10) else { return };
    const K: u64 = 10;
    let bridge = ros.start(&mut s, bridge_binary(), 60.0);
    let run = Proc::spawn("cyclone peer", ros.peer("teleop", "jazzy", &["--bad-count", &K.to_string()]))
        .finish(TIMEOUT);
    let context = || outputs(&run, &[("bridge", bridge.stderr()), ("dujd", s.daemon_output())]);
    let r = report_of(&run, &context);
    eprintln!(
        "teleop over ROS 2 (load {}): spin {}; translate {}; jog {}; bridge counters {:#}",
        load_average(),
        r["spin"],
        r["translate"],
        r["jog"],
        r["diagnostics"]["last_bridge"]["values"]
    );

    // The spin turned the tool about its point: turned, and the point stayed.
    let spin = &r["spin"];
    assert!(num(spin, "setpoints") >= 500.0, "{spin:#}\n{}", context());
    assert!(num(spin, "turned_rad") >= 0.2, "the spin did not turn the tool: {spin:#}\n{}", context());
    assert!(
        num(spin, "tool_point_moved_m") < SPIN_TOOL_POINT_M,
        "the spin moved the tool point: {spin:#}\n{}",
        context()
    );
    // The translation moved along x, kept the orientation and stayed on its axis.
    let tr = &r["translate"];
    assert!(
        num(tr, "along_x_m") >= 0.03,
        "the translation did not move the tool along x: {tr:#}\n{}",
        context()
    );
    assert!(num(tr, "off_axis_m") < 1e-3, "the translation left its axis: {tr:#}");
    assert!(num(tr, "turned_rad") < 1e-3, "the translation turned the tool: {tr:#}");
    // The jog moved the jogged joint only.
    let jog = &r["jog"];
    assert!(num(jog, "jogged_moved_rad") >= 0.15, "the jogged joint did not move: {jog:#}\n{}", context());
    assert!(num(jog, "others_moved_rad") < 1e-9, "a joint that was not jogged moved: {jog:#}");

    // Every good twist and jog forwarded (less the rare stale arrival on a stalled machine).
    for input in ["twist", "joint_jog"] {
        let received = bridge_count(&r, &format!("received.{input}"));
        let forwarded = bridge_count(&r, &format!("forwarded.{input}"));
        let stale = bridge_count(&r, &format!("rejected.{input}.stamp-too-old"));
        assert!(forwarded >= 100, "{forwarded} of {received} {input} forwarded: {r:#}");
        assert!(stale * 50 <= received, "{stale} of {received} {input} arrived stale");
    }
    // Each bad one refused for its reason, counted (DDS lost none of these reliable samples, or
    // says so).
    for (kinds, key) in [
        (&["twist-wrong-frame"][..], "rejected.twist.wrong-frame"),
        (&["twist-non-finite"], "rejected.twist.non-finite"),
        (&["jog-unknown-joint", "jog-joint-twice"], "rejected.joint_jog.joint-names"),
        (&["jog-non-finite"], "rejected.joint_jog.non-finite"),
        (&["jog-displacements"], "rejected.joint_jog.displacements"),
        (&["jog-count"], "rejected.joint_jog.joint-count"),
    ] {
        let sent: u64 = kinds.iter().map(|k| r["sent_bad"][k].as_u64().unwrap_or(0)).sum();
        assert_eq!(sent, K * kinds.len() as u64, "{kinds:?} sent: {r:#}");
        let input = if key.contains("joint_jog") { "joint_jog" } else { "twist" };
        let lost = bridge_count(&r, &format!("lost_in_dds.{input}"));
        let counted = bridge_count(&r, key);
        assert!(
            counted <= sent && counted + lost >= sent,
            "{key} = {counted} of {sent} ({lost} lost): {r:#}"
        );
    }
    // Nothing bad reached the daemon.
    assert_eq!(loop_value(&r, "rejected_commands"), Some(0.0), "{:#}", r["diagnostics"]);
    let done = stop_cleanly(bridge);
    for line in [
        "twist refused (wrong-frame: frame_id \"map\" is neither the base frame \"base_link\" nor the tool frame \"tool0\"",
        "joint_jog refused (displacements:",
        "joint_jog refused (joint-names: joint \"not_a_joint\"",
    ] {
        assert!(done.stderr.contains(line), "no log line {line:?}:\n{}", done.stderr);
    }
}

#[test]
fn a_killed_bridge_stops_the_arm_and_a_restarted_one_takes_over() {
    let mut s = Scenario::new("ros2-restart");
    let Some(ros) = Ros2::new(&mut s, 10) else { return };
    const DURATION_S: f64 = 16.0;
    let mut first = ros.start(&mut s, bridge_binary(), DURATION_S + 30.0);
    let peer =
        Proc::spawn("cyclone peer", ros.peer("track", "jazzy", &["--duration", &DURATION_S.to_string()]));
    std::thread::sleep(Duration::from_secs(6));
    // A crash: no clean-up of its iceoryx2 ports or its DDS participant.
    first.kill();
    std::thread::sleep(Duration::from_secs(1));
    let second = ros.start_bridge(&s, bridge_binary(), DURATION_S + 30.0);
    let run = peer.finish(TIMEOUT);
    s.stop_daemon(Duration::from_secs(10));
    let context = || {
        outputs(
            &run,
            &[
                ("first bridge", first.stderr()),
                ("second bridge", second.stderr()),
                ("dujd", s.daemon_output()),
            ],
        )
    };
    let r = report_of(&run, &context);

    // The peer saw the outage, and setpoints and answers again after it.
    let gaps: Vec<f64> =
        r["setpoint_gaps_ms"].as_array().into_iter().flatten().filter_map(Value::as_f64).collect();
    assert!(gaps.iter().any(|&g| g >= 500.0), "no outage in the setpoint stream: {gaps:?}\n{}", context());
    // The second bridge freed the dead one's iceoryx2 slots (its command and joint-state publishers).
    assert!(second.stderr().contains("removed stale resources of dead iceoryx2 nodes"), "{}", context());
    // Tracking again, on the path, after the restart (the FK check skips 2 s after the outage).
    assert_tracked(&r, DURATION_S - 4.0, 16, &context);

    // The daemon stopped on the missing joint state and commands, as documented, then followed.
    let log = s.deadline_log();
    let review = s.run_dujd(
        &[std::ffi::OsStr::new("review"), log.as_os_str(), std::ffi::OsStr::new("--json")],
        TIMEOUT,
    );
    assert_eq!(review.code(), Some(0), "dujd review: {}", review.stderr);
    let v: Value = serde_json::from_str(&review.stdout).unwrap_or_else(|e| panic!("{e}: {}", review.stdout));
    let drive = v["events"]["drive"]["listed"].as_array().cloned().unwrap_or_default();
    assert!(
        drive.iter().any(|e| e.to_string().contains("state-stale")),
        "no state-stale drive fault while the bridge was away: {:#}\n{}",
        v["events"],
        context()
    );
    let modes = &r["diagnostics"]["loop_modes"];
    assert!(modes["tracking"].as_u64() >= Some(1), "{modes:#}");

    // Stopped for 30 ms and continued (a debugger, Ctrl-Z and `fg`, a frozen container): the
    // interrupted poll ends rustdds's threads, and the bridge exits 1 for its supervisor to start
    // it again (it ran on cut off from ROS, every write failing, and exited 0).
    // (A thread not in its poll at that instant goes on: up to five tries.)
    for _ in 0..5 {
        second.signal(19);
        std::thread::sleep(Duration::from_millis(30));
        second.signal(18);
        std::thread::sleep(Duration::from_millis(1500));
        if second.stderr().contains("the DDS participant stopped") {
            break;
        }
    }
    let done = second.finish(Duration::from_secs(10));
    assert_eq!(done.code(), Some(1), "{}", done.stderr);
    assert!(done.stderr.contains("the DDS participant stopped"), "{}", done.stderr);
}

#[test]
fn the_humble_build_speaks_humbles_graph_layout_and_drives_the_arm() {
    let mut s = Scenario::new("ros2-humble");
    let Some(ros) = Ros2::new(&mut s, 10) else { return };
    let Some(bin) = bridge_humble_binary() else { return };
    const DURATION_S: f64 = 6.0;
    let bridge = ros.start(&mut s, &bin, DURATION_S + 35.0);
    assert!(bridge.stderr().contains("(humble)"), "not a Humble build: {}", bridge.stderr());
    let run =
        Proc::spawn("cyclone peer", ros.peer("track", "humble", &["--duration", &DURATION_S.to_string()]))
            .finish(TIMEOUT);
    let context = || outputs(&run, &[("bridge", bridge.stderr()), ("dujd", s.daemon_output())]);
    let r = report_of(&run, &context);
    eprintln!(
        "humble: PoseStamped -> JointState p50 {} µs p99 {} µs; graph {}",
        us(&r["latency"]["p50_us"]),
        us(&r["latency"]["p99_us"]),
        r["graph"]
    );
    assert_tracked(&r, DURATION_S, 24, &context);
}
