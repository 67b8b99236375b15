//! Two hosts on one machine: two iceoryx2 domains (two `global.prefix`es), joined by
//! `dujd-bridge`, one per domain (`--side arm` in A, `--side supervisor` in B; Zenoh over TCP on
//! 127.0.0.1 only, scouting off). Domain A runs `dujd run` with `[remote]`; domain B runs a
//! monitor and a controller on the remote copies.
//!
//! The bridge is a workspace binary, built with the others: these tests always run (in CI
//! too). The figures (loss, latency, CPU, the tick) are measured by `scripts/tunnel-bench`;
//! these tests check behaviour only.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;

use dujd_tests::{binaries, config_path, num, repo_root, status_count, Proc, DEFAULT_CONFIG, DEFAULT_NAME};

const TIMEOUT: Duration = Duration::from_secs(90);

/// One test at a time: each runs a daemon at 1 kHz and two bridges on a two-core machine.
static SERIAL: Mutex<()> = Mutex::new(());

/// One iceoryx2 domain: a scratch directory and an iceoryx2 prefix of its own.
#[derive(Debug)]
struct Domain {
    dir: PathBuf,
    prefix: String,
}

impl Domain {
    fn new(tag: &str) -> Domain {
        let pid = std::process::id();
        let dir = std::env::temp_dir().join(format!("dujd-tunnel-{tag}-{pid}"));
        std::fs::create_dir_all(&dir).expect("creating the domain's directory");
        Domain { dir, prefix: format!("tun_{tag}_{pid}_") }
    }

    /// Starts `dujd run` in this domain on `config` for `duration_s` seconds.
    fn daemon(&self, config: &Path, service_prefix: &str, duration_s: &str) -> Proc {
        let mut dujd = Command::new(&binaries().dujd);
        dujd.arg("run")
            .arg("--config")
            .arg(config)
            .args([
                "--service-prefix",
                service_prefix,
                "--iceoryx-prefix",
                &self.prefix,
                "--duration",
                duration_s,
            ])
            .arg("--deadline-log")
            .arg(self.dir.join(format!(
                "{}.deadline.log",
                config.file_stem().and_then(|s| s.to_str()).unwrap_or("dujd")
            )));
        Proc::spawn("dujd", dujd)
    }

    /// Starts this domain's bridge on `side` (`arm` listens on `port`, `supervisor` connects).
    fn bridge(&self, side: &str, port: u16, service_prefix: &str) -> Proc {
        let endpoint = format!("\"tcp/127.0.0.1:{port}\"");
        let (l, c) = if side == "arm" { (endpoint.as_str(), "") } else { ("", endpoint.as_str()) };
        let zenoh = self.dir.join("zenoh.json5");
        std::fs::write(
            &zenoh,
            format!(
                "{{ mode: \"peer\", listen: {{ endpoints: [{l}] }}, connect: {{ endpoints: [{c}], timeout_ms: -1, \
                 retry: {{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 }} }}, \
                 scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}\n"
            ),
        )
        .expect("writing the zenoh config");
        let mut cmd = Command::new(&binaries().bridge);
        cmd.args(["--side", side, "--service-prefix", service_prefix, "--iceoryx-prefix", &self.prefix])
            .arg("-z")
            .arg(&zenoh)
            // Its output as a service manager gets it (a pipe, no colour asked for or refused).
            .env_remove("NO_COLOR")
            .env_remove("DUJD_IOX2_LOG")
            .env_remove("IOX2_LOG_LEVEL");
        Proc::spawn(&format!("dujd-bridge {side}"), cmd)
    }
}

impl Drop for Domain {
    fn drop(&mut self) {
        messages::testing::remove_iceoryx_files(&self.prefix);
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

/// A daemon config with `[remote]` enabled and remote commands accepted.
fn remote_config(dir: &Path) -> PathBuf {
    remote_config_of(dir, DEFAULT_CONFIG)
}

/// The shipped config `file` with `[remote]` enabled and remote commands accepted, in `dir`.
fn remote_config_of(dir: &Path, file: &str) -> PathBuf {
    let base = std::fs::read_to_string(config_path(file)).expect("reading the shipped config");
    let path = dir.join(format!("remote-{file}"));
    std::fs::write(&path, format!("{base}\n[remote]\nenabled = true\naccept-commands = true\n"))
        .expect("writing the config");
    path
}

/// The Python of the client's virtual environment (`DUJD_PYTHON`, else `<repo>/.venv`, which
/// `scripts/test` sets up before the Rust tests), if it has the iceoryx2 bindings.
fn python_with_iceoryx2() -> Option<PathBuf> {
    let python = std::env::var_os("DUJD_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    let ok = Command::new(&python).args(["-c", "import iceoryx2"]).output().is_ok_and(|o| o.status.success());
    ok.then_some(python)
}

fn client(config: &Path, service_prefix: &str, iceoryx_prefix: &str, args: &[&str]) -> Command {
    let mut cmd = Command::new(&binaries().client);
    cmd.arg("--config")
        .arg(config)
        .args(["--service-prefix", service_prefix, "--iceoryx-prefix", iceoryx_prefix, "--wait", "40"])
        .args(args);
    cmd
}

/// The security properties: a bridge opens nothing but remote copies, so a local controller
/// started while both bridges run is served (its slot is free), and domain B holds the arm's
/// remote copies and no drive-facing service of it.
#[test]
fn telemetry_and_poses_cross_two_domains_only_as_remote_copies_and_the_local_controller_keeps_its_slot() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let (a, b) = (Domain::new("a"), Domain::new("b"));
    let service_prefix = format!("tun_{}", std::process::id());
    let config = remote_config(&a.dir);

    let mut daemon = a.daemon(&config, &service_prefix, "120");
    daemon.wait_for_stderr("remote copies for a bridge", TIMEOUT);
    let port = free_port();
    let mut bridge_a = a.bridge("arm", port, &service_prefix);
    let mut bridge_b = b.bridge("supervisor", port, &service_prefix);
    bridge_a.wait_for_stderr(&format!("exporting arm {DEFAULT_NAME}"), TIMEOUT);

    // A local controller in A while both bridges run: served, never refused.
    let local = Proc::spawn(
        "duj-client",
        client(&config, &service_prefix, &a.prefix, &["circle", "--duration", "4", "--json"]),
    )
    .finish(TIMEOUT);
    assert_eq!(
        local.code(),
        Some(0),
        "local controller with the bridges running:\n{}\n--- dujd:\n{}\n--- bridge A:\n{}",
        local.stderr,
        daemon.stderr(),
        bridge_a.stderr()
    );
    let r = local.report();
    assert!(status_count(&r, "tracking") > 0, "{r:#}");

    // B: a monitor of the remote copies, and a controller on the remote command copy.
    let monitor = Proc::spawn(
        "duj-client",
        client(&config, &service_prefix, &b.prefix, &["--remote", "monitor", "--duration", "12", "--json"]),
    );
    let remote = Proc::spawn(
        "duj-client",
        client(&config, &service_prefix, &b.prefix, &["--remote", "circle", "--duration", "6", "--json"]),
    )
    .finish(TIMEOUT);
    let bridges = format!("--- bridge A:\n{}\n--- bridge B:\n{}", bridge_a.stderr(), bridge_b.stderr());
    assert_eq!(
        remote.code(),
        Some(0),
        "remote controller in B:\n{}\n--- dujd:\n{}\n{bridges}",
        remote.stderr,
        daemon.stderr()
    );
    let r = remote.report();
    eprintln!(
        "B: {} setpoints received, {} lost, latency p50 {} p99 {} max {} µs, statuses {}",
        num(&r, "setpoints.received"),
        num(&r, "setpoints.lost"),
        r["latency"]["p50_us"],
        r["latency"]["p99_us"],
        r["latency"]["max_us"],
        r["statuses"]
    );
    assert!(num(&r, "setpoints.received") > 0.0, "{r:#}");
    assert!(status_count(&r, "tracking") > 0, "poses from B were not tracked: {r:#}");
    assert!(num(&r, "latency.samples") > 0.0, "{r:#}");

    let monitor = monitor.finish(TIMEOUT);
    assert_eq!(monitor.code(), Some(0), "monitor in B:\n{}\n{bridges}", monitor.stderr);
    let m = monitor.report();
    let arm = &m["arms"][0];
    assert!(num(arm, "setpoints") > 0.0 && num(arm, "statuses") > 0.0, "monitor saw nothing: {m:#}");
    assert!(monitor.stderr.contains(&format!("arm {DEFAULT_NAME}: ")), "{}", monitor.stderr);

    // B has the arm's remote copies and none of its drive-facing services; the bridges moved
    // samples and refused none.
    let arms_in_b =
        |remote| messages::ports::list_arms(Some(&b.prefix), &service_prefix, remote).expect("listing B");
    assert_eq!(arms_in_b(true), [DEFAULT_NAME], "remote copies in B");
    assert!(arms_in_b(false).is_empty(), "a drive-facing service reached B: {:?}", arms_in_b(false));
    bridge_b.ask_to_stop();
    bridge_a.ask_to_stop();
    for (side, bridge) in [("B", &mut bridge_b), ("A", &mut bridge_a)] {
        let summary = bridge.wait_for_stderr("dujd-bridge stopped", TIMEOUT);
        assert!(
            summary.contains("(0 put failures)") && summary.contains("(0 refused, 0 publish failures)"),
            "bridge {side}: {summary}\n{bridges}"
        );
        // Output hygiene as every dujd process (rt/src/term.rs): on a pipe, no escape codes, and
        // iceoryx2's "No config file was loaded" notice (info, running on its defaults) not shown.
        let stderr = bridge.stderr();
        assert!(!stderr.contains('\x1b'), "bridge {side}: escape codes on a pipe: {stderr:?}");
        assert!(!stderr.contains("No config file was loaded"), "bridge {side}: {stderr}");
    }
    bridge_b.kill();
    bridge_a.kill();
    daemon.terminate(Duration::from_secs(5));
}

/// A cell: two arms on host A (two daemons, one bridge for both), a supervisor on host B that
/// finds both by listing the services the bridge brings
/// (`monitor --discover`) and summarises each, and the Python client in B tracking a circle on
/// the remote copies, unchanged but for `--remote`.
#[test]
fn a_supervisor_in_b_finds_two_arms_and_a_python_controller_tracks_through_the_bridges() {
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let (a, b) = (Domain::new("cell_a"), Domain::new("cell_b"));
    let service_prefix = format!("tun_cell_{}", std::process::id());
    let arms = [DEFAULT_CONFIG, "cartesian.toml"].map(|file| remote_config_of(&a.dir, file));
    let mut daemons: Vec<Proc> = arms.iter().map(|c| a.daemon(c, &service_prefix, "120")).collect();
    for d in &mut daemons {
        d.wait_for_stderr("remote copies for a bridge", TIMEOUT);
    }
    let port = free_port();
    let mut bridge_a = a.bridge("arm", port, &service_prefix);
    let mut bridge_b = b.bridge("supervisor", port, &service_prefix);

    let monitor = Proc::spawn(
        "duj-client",
        client(
            &arms[0],
            &service_prefix,
            &b.prefix,
            &["--remote", "monitor", "--discover", "--duration", "12", "--json"],
        ),
    );
    let python = python_with_iceoryx2();
    let tracked = python.as_ref().map(|python| {
        let mut cmd = Command::new(python);
        cmd.arg(repo_root().join("client-example/python/track_circle.py"))
            .arg("--config")
            .arg(&arms[0])
            .arg("--dujd")
            .arg(&binaries().dujd)
            .args(["--service-prefix", &service_prefix, "--iceoryx-prefix", &b.prefix, "--remote"])
            // Its FK check judges setpoints against the commanded path at their own time, so
            // through the bridges it measures their latency times the speed (0.08 m/s: 1 mm is
            // 12.5 ms). 2 cm tells tracking from not following (an arm left at the start is up
            // to 10 cm off the circle), not the latency.
            .args(["--duration", "8", "--settle", "3", "--tolerance", "0.02"]);
        Proc::spawn("track_circle.py", cmd).finish(TIMEOUT)
    });
    let monitor = monitor.finish(TIMEOUT);
    let bridges = format!("--- bridge A:\n{}\n--- bridge B:\n{}", bridge_a.stderr(), bridge_b.stderr());
    assert_eq!(monitor.code(), Some(0), "supervisor in B:\n{}\n{bridges}", monitor.stderr);
    let m = monitor.report();
    let names: Vec<&str> =
        m["arms"].as_array().map_or(vec![], |a| a.iter().filter_map(|x| x["name"].as_str()).collect());
    assert_eq!(names, [DEFAULT_NAME, "cartesian"], "{m:#}\n{}", monitor.stderr);
    for arm in m["arms"].as_array().into_iter().flatten() {
        assert!(num(arm, "setpoints") > 0.0 && num(arm, "statuses") > 0.0, "an arm seen but silent: {m:#}");
        assert!(
            monitor.stderr.contains(&format!("arm {}: ", arm["name"].as_str().unwrap_or("?"))),
            "{}",
            monitor.stderr
        );
    }
    eprintln!("supervisor in B: {}", m["arms"]);
    match tracked {
        Some(done) => {
            eprintln!("track_circle.py in B:\n{}", done.stdout);
            assert_eq!(
                done.code(),
                Some(0),
                "the Python controller in B:\n{}\n{}\n--- dujd:\n{}\n{bridges}",
                done.stdout,
                done.stderr,
                daemons[0].stderr()
            );
            assert!(done.stdout.contains("ok: every settled setpoint within"), "{}", done.stdout);
        }
        // CI sets up the virtual environment first (scripts/test): there it must not skip.
        None if std::env::var("CI").as_deref() == Ok("true") => {
            panic!("CI=true but no Python with iceoryx2 (DUJD_PYTHON, or <repo>/.venv from client-example/python/setup-venv.sh)")
        }
        None => eprintln!(
            "SKIPPED the Python part: no Python with iceoryx2 (DUJD_PYTHON, or <repo>/.venv from \
             client-example/python/setup-venv.sh)"
        ),
    }
    bridge_b.kill();
    bridge_a.kill();
    for d in &mut daemons {
        d.terminate(Duration::from_secs(5));
    }
}

/// `SIGSTOP` and `SIGCONT` on Linux (x86-64 and arm64).
const SIGSTOP: i32 = 19;
const SIGCONT: i32 = 18;

#[test]
fn a_bridge_stopped_and_continued_goes_on_and_stops_only_when_asked() {
    // A SIGSTOP/SIGCONT pair interrupts the bridge's wait; iceoryx2 names that `Interrupt`, and
    // the bridge took it for SIGINT: it exited 0, "dujd-bridge stopped", after a 0.2 s stop.
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let b = Domain::new("stopcont");
    let mut bridge = b.bridge("supervisor", free_port(), "stopcont");
    bridge.wait_for_stderr("dujd-bridge Supervisor", TIMEOUT);
    for pause in [Duration::from_millis(200), Duration::from_secs(1)] {
        bridge.signal(SIGSTOP);
        std::thread::sleep(pause);
        bridge.signal(SIGCONT);
        std::thread::sleep(Duration::from_millis(700));
        assert!(
            !bridge.stderr().contains("dujd-bridge stopped"),
            "the bridge ended after a stop of {pause:?}:\n{}",
            bridge.stderr()
        );
    }
    bridge.ask_to_stop();
    let done = bridge.finish(Duration::from_secs(10));
    assert_eq!(done.status.and_then(|s| s.code()), Some(0), "{}", done.stderr);
    assert!(done.stderr.contains("dujd-bridge stopped"), "{}", done.stderr);
}
