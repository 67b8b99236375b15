//! Two hosts on one machine: two iceoryx2 domains (two `global.prefix`es, each in the
//! `config/iceoryx2.toml` of its own working directory), joined by iceoryx2's Zenoh tunnel
//! (`iox2-link-tunnel-zenoh`, one per domain, Zenoh over TCP on 127.0.0.1 only, scouting off).
//! Domain A runs `dujd run` with `[remote]`; domain B runs a monitor and a controller on the
//! remote copies.
//!
//! The tunnel binary is found through `DUJD_TUNNEL_BIN`, `PATH` or `~/.cargo/bin`. Missing, the
//! tests are skipped with a message, unless `DUJD_TUNNEL_TEST=1`, which builds it first with
//! `scripts/tunnel-install` (8-20 minutes). The figures (loss, latency, tick) are measured by
//! `scripts/tunnel-bench`; these tests check behaviour only.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;

use dujd_tests::{binaries, config_path, num, repo_root, status_count, Proc, DEFAULT_CONFIG, DEFAULT_NAME};

const TIMEOUT: Duration = Duration::from_secs(90);
const TUNNEL: &str = "iox2-link-tunnel-zenoh";

/// One test at a time: each runs a daemon at 1 kHz and two tunnels on a two-core machine.
static SERIAL: Mutex<()> = Mutex::new(());

/// The tunnel executable, building it when `DUJD_TUNNEL_TEST=1` asks for that.
fn tunnel_binary() -> Option<PathBuf> {
    let find = || {
        if let Some(p) = std::env::var_os("DUJD_TUNNEL_BIN") {
            return Some(PathBuf::from(p));
        }
        let path = std::env::var_os("PATH").unwrap_or_default();
        let cargo_bin = std::env::var_os("CARGO_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".cargo")))
            .map(|c| c.join("bin"));
        std::env::split_paths(&path).chain(cargo_bin).map(|d| d.join(TUNNEL)).find(|p| p.is_file())
    };
    if let Some(p) = find() {
        return Some(p);
    }
    if std::env::var("DUJD_TUNNEL_TEST").as_deref() == Ok("1") {
        let status = Command::new(repo_root().join("scripts/tunnel-install"))
            .status()
            .expect("running scripts/tunnel-install");
        assert!(status.success(), "scripts/tunnel-install failed ({status})");
        return find();
    }
    eprintln!(
        "SKIPPED: {TUNNEL} not found (DUJD_TUNNEL_BIN, PATH, ~/.cargo/bin); run scripts/tunnel-install, \
         or set DUJD_TUNNEL_TEST=1 to build it here (8-20 minutes)"
    );
    None
}

/// The iceoryx2 version in Cargo.lock.
fn locked_iceoryx2_version() -> String {
    let lock = std::fs::read_to_string(repo_root().join("Cargo.lock")).expect("reading Cargo.lock");
    let mut lines = lock.lines();
    while let Some(l) = lines.next() {
        if l == "name = \"iceoryx2\"" {
            let v = lines.next().expect("a version line after the name");
            return v.trim_start_matches("version = ").trim_matches('"').to_owned();
        }
    }
    panic!("no iceoryx2 package in Cargo.lock")
}

/// One iceoryx2 domain: a working directory whose `config/iceoryx2.toml` sets its prefix and
/// dujd's remote QoS as the defaults (the tunnel creates its mirrors with them).
#[derive(Debug)]
struct Domain {
    dir: PathBuf,
    prefix: String,
}

impl Domain {
    fn new(tag: &str) -> Domain {
        let pid = std::process::id();
        let dir = std::env::temp_dir().join(format!("dujd-tunnel-{tag}-{pid}"));
        std::fs::create_dir_all(dir.join("config")).expect("creating the domain's directory");
        let prefix = format!("tun_{tag}_{pid}_");
        let shipped = std::fs::read_to_string(repo_root().join("config/tunnel/config/iceoryx2.toml"))
            .expect("reading config/tunnel/config/iceoryx2.toml");
        std::fs::write(
            dir.join("config/iceoryx2.toml"),
            format!("[global]\nprefix = \"{prefix}\"\n\n{shipped}"),
        )
        .expect("writing the domain's iceoryx2.toml");
        Domain { dir, prefix }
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

    /// Starts this domain's tunnel: listening on `port` (`listen`) or connecting to it.
    fn tunnel(&self, bin: &Path, port: u16, listen: bool, allow: &str) -> Proc {
        let endpoint = format!("\"tcp/127.0.0.1:{port}\"");
        let (l, c) = if listen { (endpoint.as_str(), "") } else { ("", endpoint.as_str()) };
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
        let mut cmd = Command::new(bin);
        cmd.current_dir(&self.dir).arg("-z").arg(&zenoh).args([
            "--allow",
            allow,
            "--reactive",
            "--poll",
            "1",
        ]);
        Proc::spawn("tunnel", cmd)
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

#[test]
fn the_installed_tunnel_matches_the_iceoryx2_version_in_cargo_lock() {
    let Some(bin) = tunnel_binary() else { return };
    let out = Command::new(&bin).arg("--version").output().expect("running the tunnel --version");
    let text = String::from_utf8_lossy(&out.stdout);
    let version = text.split_whitespace().last().unwrap_or_default().to_owned();
    assert_eq!(version, locked_iceoryx2_version(), "{} --version printed {text:?}", bin.display());
}

#[test]
fn telemetry_and_poses_cross_two_domains_and_the_local_controller_keeps_its_slot() {
    let Some(bin) = tunnel_binary() else { return };
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let (a, b) = (Domain::new("a"), Domain::new("b"));
    let service_prefix = format!("tun_{}", std::process::id());
    let config = remote_config(&a.dir);
    let allow = format!("{service_prefix}/{DEFAULT_NAME}/remote/*");

    let mut daemon = a.daemon(&config, &service_prefix, "120");
    daemon.wait_for_stderr("remote copies for a tunnel", TIMEOUT);
    let port = free_port();
    let mut tunnel_a = a.tunnel(&bin, port, true, &allow);
    let mut tunnel_b = b.tunnel(&bin, port, false, &allow);

    // A local controller in A while both tunnels run: served, never refused.
    let local = Proc::spawn(
        "duj-client",
        client(&config, &service_prefix, &a.prefix, &["circle", "--duration", "4", "--json"]),
    )
    .finish(TIMEOUT);
    assert_eq!(
        local.code(),
        Some(0),
        "local controller with a tunnel running:\n{}\n--- dujd:\n{}\n--- tunnel A:\n{}",
        local.stderr,
        daemon.stderr(),
        tunnel_a.stderr()
    );
    let r = local.report();
    assert!(status_count(&r, "tracking") > 0, "{r:#}");
    assert!(!tunnel_a.stderr().contains("Failed to bridge"), "tunnel A:\n{}", tunnel_a.stderr());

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
    let tunnels = format!("--- tunnel A:\n{}\n--- tunnel B:\n{}", tunnel_a.stderr(), tunnel_b.stderr());
    assert_eq!(
        remote.code(),
        Some(0),
        "remote controller in B:\n{}\n--- dujd:\n{}\n{tunnels}",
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
    assert_eq!(monitor.code(), Some(0), "monitor in B:\n{}\n{tunnels}", monitor.stderr);
    let m = monitor.report();
    let arm = &m["arms"][0];
    assert!(num(arm, "setpoints") > 0.0 && num(arm, "statuses") > 0.0, "monitor saw nothing: {m:#}");
    assert!(monitor.stderr.contains(&format!("arm {DEFAULT_NAME}: ")), "{}", monitor.stderr);

    tunnel_b.kill();
    tunnel_a.kill();
    daemon.terminate(Duration::from_secs(5));
}

/// Why the allow pattern is mandatory: a tunnel that may bridge every service takes the one
/// publisher slot of the local `pose_command` (a controller started after it is refused) and
/// fails on `joint_setpoint`, whose only slot the daemon holds. The remote copies exist to
/// avoid exactly this.
#[test]
fn a_tunnel_without_an_allow_pattern_takes_the_local_command_slot() {
    let Some(bin) = tunnel_binary() else { return };
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let a = Domain::new("noallow");
    let service_prefix = format!("tun_na_{}", std::process::id());
    let config = config_path(DEFAULT_CONFIG);
    let mut daemon = a.daemon(&config, &service_prefix, "60");
    daemon.wait_for_stderr("dujd articulated-fts on", TIMEOUT);
    let mut tunnel = a.tunnel(&bin, free_port(), true, "*");
    tunnel.wait_for_stderr("Failed to bridge", TIMEOUT);
    std::thread::sleep(Duration::from_secs(1));
    let refused =
        Proc::spawn("duj-client", client(&config, &service_prefix, &a.prefix, &["hold", "--duration", "1"]))
            .finish(TIMEOUT);
    assert_eq!(
        refused.code(),
        Some(3),
        "a controller after an unrestricted tunnel:\n{}\n--- tunnel:\n{}",
        refused.stderr,
        tunnel.stderr()
    );
    assert!(refused.stderr.contains(&format!("pid {}", tunnel.pid())), "{}", refused.stderr);
    assert!(tunnel.stderr().contains("joint_setpoint"), "{}", tunnel.stderr());
    tunnel.kill();
    daemon.terminate(Duration::from_secs(5));
}

/// A cell: two arms on host A (two daemons, one tunnel with one allow pattern for both), a
/// supervisor on host B that finds both by listing the services the tunnel brings
/// (`monitor --discover`) and summarises each, and the Python client in B tracking a circle on
/// the remote copies, unchanged but for `--remote`.
#[test]
fn a_supervisor_in_b_finds_two_arms_and_a_python_controller_tracks_through_the_tunnel() {
    let Some(bin) = tunnel_binary() else { return };
    let _serial = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let (a, b) = (Domain::new("cell_a"), Domain::new("cell_b"));
    let service_prefix = format!("tun_cell_{}", std::process::id());
    let arms = [DEFAULT_CONFIG, "cartesian.toml"].map(|file| remote_config_of(&a.dir, file));
    let allow = format!("{service_prefix}/*/remote/*");
    let mut daemons: Vec<Proc> = arms.iter().map(|c| a.daemon(c, &service_prefix, "120")).collect();
    for d in &mut daemons {
        d.wait_for_stderr("remote copies for a tunnel", TIMEOUT);
    }
    let port = free_port();
    let mut tunnel_a = a.tunnel(&bin, port, true, &allow);
    let mut tunnel_b = b.tunnel(&bin, port, false, &allow);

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
            // through the tunnel it measures the tunnel's latency times the speed (0.08 m/s:
            // 11-50 ms here give 1-4 mm). 2 cm tells tracking from not following (an arm left
            // at the start is up to 10 cm off the circle), not the latency.
            .args(["--duration", "8", "--settle", "3", "--tolerance", "0.02"]);
        Proc::spawn("track_circle.py", cmd).finish(TIMEOUT)
    });
    let monitor = monitor.finish(TIMEOUT);
    let tunnels = format!("--- tunnel A:\n{}\n--- tunnel B:\n{}", tunnel_a.stderr(), tunnel_b.stderr());
    assert_eq!(monitor.code(), Some(0), "supervisor in B:\n{}\n{tunnels}", monitor.stderr);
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
                "the Python controller in B:\n{}\n{}\n--- dujd:\n{}\n{tunnels}",
                done.stdout,
                done.stderr,
                daemons[0].stderr()
            );
            assert!(done.stdout.contains("ok: every settled setpoint within"), "{}", done.stdout);
        }
        None => eprintln!(
            "SKIPPED the Python part: no Python with iceoryx2 (DUJD_PYTHON, or <repo>/.venv from \
             client-example/python/setup-venv.sh)"
        ),
    }
    tunnel_b.kill();
    tunnel_a.kill();
    for d in &mut daemons {
        d.terminate(Duration::from_secs(5));
    }
}
