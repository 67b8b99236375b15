//! Helpers for dujd's end-to-end tests: the real `dujd` and `duj-client` processes, talking over
//! iceoryx2 shared memory.
//!
//! - [`binaries`] builds the binaries once per test process (`cargo build --bin dujd --bin
//!   duj-client --bin dujd-bridge`) and finds them from cargo's JSON messages; `DUJD_BIN`,
//!   `DUJ_CLIENT_BIN` and `DUJD_BRIDGE_BIN` override (for a release build, or a CI step that
//!   built them already).
//! - [`Scenario`] is one test's world: a unique service prefix and iceoryx2 prefix (two tests
//!   never see each other, nor a daemon a developer runs with the defaults), a scratch
//!   directory, and teardown that stops every process it started and removes the files the
//!   iceoryx2 prefix left in `/dev/shm` and `/tmp/iceoryx2`. Scenarios run one at a time
//!   (a process-wide lock): the machine has two cores and a 1 kHz daemon plus a client polling
//!   every 150 µs each want one, so running tests side by side would measure the scheduler.
//! - [`Proc`] is a child process whose stdout and stderr are read on threads (a full pipe never
//!   blocks it), whose stderr lines can be awaited, and which is killed when dropped.
//!
//! Waits have generous timeouts and fail with the processes' output; no test asserts how long
//! anything took.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use messages::testing::TestEnv;
use serde_json::Value;

/// The manipulator name in [`DEFAULT_CONFIG`] (part of the service names).
pub const DEFAULT_NAME: &str = "articulated-fts";
/// How long a client waits for the daemon's first setpoint in a test, s (a debug daemon on a
/// busy two-core machine may take a while to start).
pub const CLIENT_WAIT_S: &str = "20";

/// Paths of the binaries under test.
#[derive(Debug, Clone)]
pub struct Binaries {
    /// `dujd`.
    pub dujd: PathBuf,
    /// `duj-client`.
    pub client: PathBuf,
    /// `dujd-bridge`.
    pub bridge: PathBuf,
}

pub use dujd_test_support::{config_path, repo_root, trajectory_path, DEFAULT_CONFIG};

/// The binaries, built once per test process (or taken from `DUJD_BIN` / `DUJ_CLIENT_BIN` /
/// `DUJD_BRIDGE_BIN`).
pub fn binaries() -> &'static Binaries {
    static BINARIES: OnceLock<Binaries> = OnceLock::new();
    BINARIES.get_or_init(|| {
        let from_env = |var: &str| std::env::var_os(var).map(PathBuf::from);
        match (from_env("DUJD_BIN"), from_env("DUJ_CLIENT_BIN"), from_env("DUJD_BRIDGE_BIN")) {
            (Some(dujd), Some(client), Some(bridge)) => Binaries { dujd, client, bridge },
            (dujd, client, bridge) => {
                let built = build_binaries();
                Binaries {
                    dujd: dujd.unwrap_or(built.dujd),
                    client: client.unwrap_or(built.client),
                    bridge: bridge.unwrap_or(built.bridge),
                }
            }
        }
    })
}

fn build_binaries() -> Binaries {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let output = Command::new(cargo)
        .current_dir(repo_root())
        .args([
            "build",
            "--bin",
            "dujd",
            "--bin",
            "duj-client",
            "--bin",
            "dujd-bridge",
            "--message-format=json-render-diagnostics",
        ])
        .stderr(Stdio::inherit())
        .output()
        .expect("running cargo build for dujd, duj-client and dujd-bridge");
    assert!(
        output.status.success(),
        "cargo build --bin dujd --bin duj-client --bin dujd-bridge failed ({})",
        output.status
    );
    let mut dujd = None;
    let mut client = None;
    let mut bridge = None;
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        let Ok(msg) = serde_json::from_str::<Value>(line) else { continue };
        let (Some(name), Some(exe)) = (msg["target"]["name"].as_str(), msg["executable"].as_str()) else {
            continue;
        };
        match name {
            "dujd" => dujd = Some(PathBuf::from(exe)),
            "duj-client" => client = Some(PathBuf::from(exe)),
            "dujd-bridge" => bridge = Some(PathBuf::from(exe)),
            _ => {}
        }
    }
    Binaries {
        dujd: dujd.expect("cargo build reported no dujd executable"),
        client: client.expect("cargo build reported no duj-client executable"),
        bridge: bridge.expect("cargo build reported no dujd-bridge executable"),
    }
}

/// The ROS 2 bridge `dujd-ros2` (default features: Jazzy), built once per test process, or
/// `DUJD_ROS2_BIN`.
pub fn bridge_binary() -> &'static Path {
    static BRIDGE: OnceLock<PathBuf> = OnceLock::new();
    BRIDGE.get_or_init(|| {
        if let Some(bin) = std::env::var_os("DUJD_ROS2_BIN") {
            return PathBuf::from(bin);
        }
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let output = Command::new(cargo)
            .current_dir(repo_root())
            .args(["build", "--bin", "dujd-ros2", "--message-format=json-render-diagnostics"])
            .stderr(Stdio::inherit())
            .output()
            .expect("running cargo build for dujd-ros2");
        assert!(output.status.success(), "cargo build --bin dujd-ros2 failed ({})", output.status);
        String::from_utf8_lossy(&output.stdout)
            .lines()
            .filter_map(|line| serde_json::from_str::<Value>(line).ok())
            .find(|msg| msg["target"]["name"] == "dujd-ros2" && msg["executable"].is_string())
            .map(|msg| PathBuf::from(msg["executable"].as_str().unwrap_or_default()))
            .expect("cargo build reported no dujd-ros2 executable")
    })
}

/// Whether the ROS 2 end-to-end tests must run (`DUJD_ROS2_PEER_REQUIRED=1`, set by
/// `scripts/test`): then a missing peer or Humble build fails them instead of skipping.
fn ros2_required() -> bool {
    std::env::var_os("DUJD_ROS2_PEER_REQUIRED").is_some_and(|v| v == "1")
}

/// `Some(found)`, or `None` after a skip message (a panic when [`ros2_required`]).
fn found_or_skip<T>(found: Option<T>, what: &str) -> Option<T> {
    if found.is_none() {
        assert!(!ros2_required(), "DUJD_ROS2_PEER_REQUIRED=1 but {what}");
        eprintln!("SKIPPED: {what}");
    }
    found
}

/// The Python that runs the ROS 2 peer of the bridge's tests (Cyclone DDS from PyPI):
/// `DUJD_PYTHON`, else `<repo>/.venv/bin/python` (`client-example/python/setup-venv.sh`
/// installs `cyclonedds` there), if it imports `cyclonedds`. `None` otherwise, and then a test
/// skips with a message, unless `DUJD_ROS2_PEER_REQUIRED=1` (`scripts/test` sets it): then the
/// missing peer fails the test.
pub fn ros2_peer_python() -> Option<PathBuf> {
    venv_python_with("cyclonedds.domain", "cyclonedds")
}

/// The Python that writes the rosbag2 bags of the recorder's tests with `rosbags` from PyPI (an
/// independent writer): found, skipped or required as [`ros2_peer_python`].
pub fn rosbags_python() -> Option<PathBuf> {
    venv_python_with("rosbags.rosbag2", "rosbags")
}

/// The Python with `mcap` (PyPI: the format's reference reader) for `tests/bags/read_mcap.py`:
/// `None` (skip) or a panic as for [`rosbags_python`].
pub fn mcap_python() -> Option<PathBuf> {
    venv_python_with("mcap.reader", "mcap")
}

/// `DUJD_PYTHON`, else the repository's `.venv` Python, if it imports `module` (`package`
/// names it in the skip message).
fn venv_python_with(module: &str, package: &str) -> Option<PathBuf> {
    let python = std::env::var_os("DUJD_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    let ok = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    let what = format!(
        "{} cannot import {package} (DUJD_PYTHON, or <repo>/.venv from client-example/python/setup-venv.sh)",
        python.display()
    );
    found_or_skip(ok.then_some(python), &what)
}

/// The Humble build of the bridge (`--no-default-features --features humble`):
/// `DUJD_ROS2_HUMBLE_BIN`, else `dujd-ros2-humble` beside [`bridge_binary`], which
/// `scripts/test` builds. `None` (skip) or a panic as for [`ros2_peer_python`].
pub fn bridge_humble_binary() -> Option<PathBuf> {
    let bin = std::env::var_os("DUJD_ROS2_HUMBLE_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| bridge_binary().with_file_name("dujd-ros2-humble"));
    let what = format!("no Humble build of dujd-ros2 at {} (scripts/test builds it)", bin.display());
    found_or_skip(bin.is_file().then_some(bin), &what)
}

/// The load average line of `/proc/loadavg` ("1.23 0.98 0.75 ..."), for figures printed by tests.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".to_owned())
}

/// One scenario at a time in a test process; a failed (panicked) test does not block the others.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A child process with its output captured.
#[derive(Debug)]
pub struct Proc {
    name: String,
    child: Child,
    stdout: Option<JoinHandle<String>>,
    stderr_done: Option<JoinHandle<()>>,
    stderr_lines: Receiver<String>,
    stderr: Arc<Mutex<String>>,
}

/// What a finished process left.
#[derive(Debug)]
pub struct Finished {
    /// Its exit status (`None`: it was killed after the timeout).
    pub status: Option<ExitStatus>,
    /// Everything it wrote to stdout.
    pub stdout: String,
    /// Everything it wrote to stderr.
    pub stderr: String,
}

impl Finished {
    /// The exit code (`None` if killed by a signal or by the timeout).
    pub fn code(&self) -> Option<i32> {
        self.status.and_then(|s| s.code())
    }

    /// stdout parsed as the client's `--json` report; panics with the output if it is not one.
    pub fn report(&self) -> Value {
        serde_json::from_str(self.stdout.trim()).unwrap_or_else(|e| {
            panic!(
                "the client's stdout is not a JSON report ({e}):\n{}\nstderr:\n{}",
                self.stdout, self.stderr
            )
        })
    }
}

impl Proc {
    /// Asks a `duj-client drive` (or any client) to stop, requires exit 0 and returns its JSON
    /// report.
    pub fn stop_and_report(self) -> Value {
        self.ask_to_stop();
        let done = self.finish(Duration::from_secs(10));
        assert_eq!(done.code(), Some(0), "the client failed:\n{}", done.stderr);
        done.report()
    }

    /// Starts `cmd` with piped output.
    pub fn spawn(name: &str, mut cmd: Command) -> Proc {
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name} ({cmd:?}): {e}"));
        let mut out = child.stdout.take().expect("stdout is piped");
        let stdout = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        let err = child.stderr.take().expect("stderr is piped");
        let stderr = Arc::new(Mutex::new(String::new()));
        let (tx, stderr_lines) = mpsc::channel();
        let all = Arc::clone(&stderr);
        let stderr_done = std::thread::spawn(move || {
            for line in BufReader::new(err).lines() {
                let Ok(line) = line else { break };
                let mut all = all.lock().unwrap_or_else(|p| p.into_inner());
                all.push_str(&line);
                all.push('\n');
                let _ = tx.send(line);
            }
        });
        Proc {
            name: name.to_owned(),
            child,
            stdout: Some(stdout),
            stderr_done: Some(stderr_done),
            stderr_lines,
            stderr,
        }
    }

    /// Its pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Everything written to stderr so far.
    pub fn stderr(&self) -> String {
        self.stderr.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Waits for a stderr line containing `needle`; panics with the output after `timeout`.
    pub fn wait_for_stderr(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.stderr_lines.recv_timeout(left) {
                Ok(line) if line.contains(needle) => return line,
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) => {
                    panic!(
                        "{} wrote no line containing {needle:?} within {timeout:?}; stderr:\n{}",
                        self.name,
                        self.stderr()
                    )
                }
                Err(RecvTimeoutError::Disconnected) => panic!(
                    "{} ended ({:?}) without writing a line containing {needle:?}; stderr:\n{}",
                    self.name,
                    self.child.try_wait(),
                    self.stderr()
                ),
            }
        }
    }

    /// Waits for the process to exit (killing it after `timeout`) and returns its output.
    pub fn finish(mut self, timeout: Duration) -> Finished {
        let deadline = Instant::now() + timeout;
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(status)) => break Some(status),
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
                _ => {
                    self.kill();
                    break None;
                }
            }
        };
        let stdout = self.stdout.take().and_then(|h| h.join().ok()).unwrap_or_default();
        if let Some(h) = self.stderr_done.take() {
            let _ = h.join();
        }
        Finished { status, stdout, stderr: self.stderr() }
    }

    /// `SIGKILL`, then reaps it.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Sends signal number `sig` (through `kill(1)`) and returns at once.
    pub fn signal(&self, sig: i32) {
        let _ = Command::new("kill")
            .args([format!("-{sig}"), self.child.id().to_string()])
            .stderr(Stdio::null())
            .status();
    }

    /// Sends `SIGTERM` and returns at once (then [`Proc::finish`] collects what it wrote).
    pub fn ask_to_stop(&self) {
        let _ =
            Command::new("kill").args(["-TERM", &self.child.id().to_string()]).stderr(Stdio::null()).status();
    }

    /// `SIGTERM` (through `kill(1)`: the workspace forbids `unsafe`), then `SIGKILL` if it has
    /// not exited after `grace`.
    pub fn terminate(&mut self, grace: Duration) {
        if let Ok(None) = self.child.try_wait() {
            let _ = Command::new("kill")
                .args(["-TERM", &self.child.id().to_string()])
                .stderr(Stdio::null())
                .status();
            let deadline = Instant::now() + grace;
            while Instant::now() < deadline {
                if let Ok(Some(_)) = self.child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        self.kill();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.kill();
        }
    }
}

static NEXT_SCENARIO: AtomicU32 = AtomicU32::new(0);

/// One test's isolated world; see the module docs. Declare it first in a test so it drops last.
#[derive(Debug)]
pub struct Scenario {
    /// The service prefix (`{prefix}/{name}/pose_command`, ...) and the iceoryx2
    /// `global.prefix` of this scenario; dropping it removes the prefix's files.
    pub env: TestEnv,
    /// The config file both processes read.
    pub config: PathBuf,
    /// Scratch directory (deadline log); removed at teardown unless the test failed.
    pub dir: PathBuf,
    daemon: Option<Proc>,
    /// The stderr of daemons killed earlier in the scenario.
    earlier_daemons: String,
    _serial: MutexGuard<'static, ()>,
}

impl Scenario {
    /// A fresh scenario with the default config.
    pub fn new(tag: &str) -> Scenario {
        let serial = serial();
        let _ = binaries();
        let n = NEXT_SCENARIO.fetch_add(1, Ordering::SeqCst);
        let pid = std::process::id();
        let dir = std::env::temp_dir().join(format!("dujd-tests-{tag}-{pid}-{n}"));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
        Scenario {
            env: TestEnv::with_prefix(format!("e2e_{pid}_{n}_"), &format!("e2e_{pid}_{n}")),
            config: config_path(DEFAULT_CONFIG),
            dir,
            daemon: None,
            earlier_daemons: String::new(),
            _serial: serial,
        }
    }

    /// The command service name of this scenario.
    pub fn command_service(&self) -> String {
        format!("{}/{DEFAULT_NAME}/pose_command", self.env.service_prefix)
    }

    /// Starts `dujd run` for at most `duration_s` (it is stopped at teardown anyway).
    pub fn start_daemon(&mut self, duration_s: f64) {
        self.start_daemon_with(duration_s, &[]);
    }

    /// [`Scenario::start_daemon`] with more `dujd run` arguments (`--start-from state`).
    pub fn start_daemon_with(&mut self, duration_s: f64, extra: &[&str]) {
        let mut cmd = self.run_command(&binaries().dujd, &self.config, duration_s);
        cmd.arg("--deadline-log").arg(self.deadline_log()).args(extra);
        self.daemon = Some(Proc::spawn("dujd", cmd));
    }

    /// `bin run --config config` in this scenario's service and iceoryx2 prefixes, for at most
    /// `duration_s`: the daemon, and the ROS 2 bridge, which takes the same run options.
    pub fn run_command(&self, bin: &Path, config: &Path, duration_s: f64) -> Command {
        let mut cmd = Command::new(bin);
        cmd.arg("run")
            .arg("--config")
            .arg(config)
            .args(["--service-prefix", &self.env.service_prefix])
            .args(["--iceoryx-prefix", &self.env.iox_prefix])
            .args(["--duration", &duration_s.to_string()]);
        cmd
    }

    /// Waits until the running daemon has opened its ports (its start line, logged after the
    /// dead-node clean-up): a peer started afterwards finds the clean-up done.
    pub fn wait_for_daemon(&mut self, timeout: Duration) {
        let daemon = self.daemon.as_mut().expect("no daemon started in this scenario");
        daemon.wait_for_stderr(&format!("dujd {DEFAULT_NAME} on"), timeout);
    }

    /// The pid of the running daemon; panics if none was started.
    pub fn daemon_pid(&self) -> u32 {
        self.daemon.as_ref().map(Proc::pid).expect("no daemon started in this scenario")
    }

    /// Kills the daemon with `SIGKILL`, as a crash would (no clean-up of its iceoryx2 resources),
    /// and reaps it; its output stays in [`Scenario::daemon_output`]. A daemon started again
    /// afterwards runs on the same prefixes.
    pub fn kill_daemon(&mut self) {
        if let Some(mut daemon) = self.daemon.take() {
            daemon.kill();
            self.earlier_daemons.push_str(&format!("(pid {}, killed)\n{}", daemon.pid(), daemon.stderr()));
        }
    }

    /// Stops the daemon with `SIGTERM` (a clean stop: its deadline log gets a `final` record),
    /// `SIGKILL` after `grace`; its output stays in [`Scenario::daemon_output`].
    pub fn stop_daemon(&mut self, grace: Duration) {
        if let Some(mut daemon) = self.daemon.take() {
            daemon.terminate(grace);
            self.earlier_daemons.push_str(&format!("(pid {}, stopped)\n{}", daemon.pid(), daemon.stderr()));
        }
    }

    /// Sends signal number `sig` to the running daemon and returns at once.
    pub fn signal_daemon(&self, sig: i32) {
        self.daemon.as_ref().expect("no daemon started in this scenario").signal(sig);
    }

    /// Sends signal number `sig` to the running daemon and waits for it to exit (killing it after
    /// `timeout`); its output stays in [`Scenario::daemon_output`].
    pub fn signal_daemon_and_wait(&mut self, sig: i32, timeout: Duration) -> Finished {
        let daemon = self.daemon.take().expect("no daemon started in this scenario");
        daemon.signal(sig);
        let pid = daemon.pid();
        let done = daemon.finish(timeout);
        self.earlier_daemons.push_str(&format!("(pid {pid}, signal {sig})\n{}", done.stderr));
        done
    }

    /// The deadline log every daemon of this scenario appends to.
    pub fn deadline_log(&self) -> PathBuf {
        self.dir.join("deadline.log")
    }

    /// Runs `dujd ARGS` (a tool such as `review`) to its end, killing it after `timeout`.
    pub fn run_dujd(&self, args: &[&std::ffi::OsStr], timeout: Duration) -> Finished {
        let mut cmd = Command::new(&binaries().dujd);
        cmd.args(args);
        Proc::spawn("dujd", cmd).finish(timeout)
    }

    /// Asserts that `done` (a client of this scenario, `what`) exited 0, showing its stderr and
    /// the daemon's output otherwise.
    pub fn assert_exited_ok(&self, done: &Finished, what: &str) {
        assert_eq!(done.code(), Some(0), "{what}:\n{}\n--- dujd:\n{}", done.stderr, self.daemon_output());
    }

    /// The daemons' stderr so far, earlier (killed) ones first (for failure messages).
    pub fn daemon_output(&self) -> String {
        let current = self.daemon.as_ref().map_or_else(|| "(no daemon running)".to_owned(), Proc::stderr);
        format!("{}{current}", self.earlier_daemons)
    }

    /// A `duj-client` command with this scenario's config and prefixes, `--wait` [`CLIENT_WAIT_S`]
    /// unless `args` give one, then `args`.
    pub fn client_command(&self, args: &[&str]) -> Command {
        let mut cmd = Command::new(&binaries().client);
        cmd.arg("--config")
            .arg(&self.config)
            .args(["--service-prefix", &self.env.service_prefix])
            .args(["--iceoryx-prefix", &self.env.iox_prefix]);
        if !args.contains(&"--wait") {
            cmd.args(["--wait", CLIENT_WAIT_S]);
        }
        cmd.args(args);
        cmd
    }

    /// Starts a client in the background.
    pub fn spawn_client(&self, args: &[&str]) -> Proc {
        Proc::spawn("duj-client", self.client_command(args))
    }

    /// Runs a client to its end (killing it after `timeout`).
    pub fn run_client(&self, args: &[&str], timeout: Duration) -> Finished {
        self.spawn_client(args).finish(timeout)
    }

    /// `dujd replay FILE --json [extra]` (within `timeout`): its exit code and report; a panic
    /// with its output when it printed no JSON.
    pub fn replay(&self, file: &Path, extra: &[&std::ffi::OsStr], timeout: Duration) -> (Option<i32>, Value) {
        let mut args = vec![std::ffi::OsStr::new("replay"), file.as_os_str(), std::ffi::OsStr::new("--json")];
        args.extend_from_slice(extra);
        let done = self.run_dujd(&args, timeout);
        let report = serde_json::from_str(&done.stdout).unwrap_or_else(|e| {
            panic!("dujd replay printed no JSON ({e}):\n{}\n{}", done.stdout, done.stderr)
        });
        (done.code(), report)
    }

    /// Runs a client with `--json` and returns its report, failing with both processes' output
    /// if it does not exit with 0.
    pub fn client_report(&self, args: &[&str], timeout: Duration) -> Value {
        let mut all = args.to_vec();
        all.push("--json");
        let run = self.run_client(&all, timeout);
        assert_eq!(
            run.code(),
            Some(0),
            "duj-client {args:?} failed:\n{}\n--- dujd stderr:\n{}",
            run.stderr,
            self.daemon_output()
        );
        run.report()
    }
}

impl Drop for Scenario {
    fn drop(&mut self) {
        if let Some(mut daemon) = self.daemon.take() {
            daemon.terminate(Duration::from_secs(3));
            if std::thread::panicking() {
                eprintln!("--- dujd stderr:\n{}{}", self.earlier_daemons, daemon.stderr());
            }
        }
        if std::thread::panicking() {
            eprintln!("scenario files kept in {}", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// The worst finite-difference ratio (velocity, acceleration or jerk over its limit) of a
/// report's `motion` section; 0 when none was measured.
pub fn worst_ratio(motion: &Value) -> f64 {
    motion["worst"]["ratio"].as_f64().unwrap_or(0.0)
}

/// A number in a report by dotted path (`"setpoints.lost"`); panics naming the path and the report.
pub fn num(report: &Value, path: &str) -> f64 {
    let v = path.split('.').fold(report, |v, key| &v[key]);
    v.as_f64().unwrap_or_else(|| panic!("report has no number at {path}: {report:#}"))
}

/// Asserts that the daemon answered throughout the client's run: no restart, and at least half
/// the setpoints its rate promises (a liveness check with a wide margin, not a timing one).
pub fn assert_daemon_answered_throughout(report: &Value) {
    assert_eq!(num(report, "setpoints.daemon_restarts"), 0.0, "the daemon restarted: {report:#}");
    let expected = num(report, "rate_hz") * num(report, "duration_s");
    let received = num(report, "setpoints.received");
    assert!(received >= 0.5 * expected, "{received} setpoints, {expected} ticks' worth expected: {report:#}");
}

/// Asserts that no setpoint was lost except while the client drained late.
///
/// The daemon numbers its setpoints +1 per tick, so a gap in `seq` is the daemon's fault or the
/// client's: a client that does not drain its 256-deep setpoint buffer for longer than 256 periods
/// loses the oldest. Whether that happens on a loaded two-CPU machine depends on how the client
/// was scheduled, whatever its priority (a soak with the client at SCHED_FIFO lost 94 of 457,000
/// setpoints in 8 minutes here while others compiled), so it is printed, not asserted. What is asserted is the daemon's
/// part: no gap whose next setpoint arrived fresh (the client's checker counts the others as
/// `setpoints.lost_late_drain`).
pub fn assert_lost_only_while_the_client_drained_late(report: &Value) {
    let lost = num(report, "setpoints.lost");
    let late = num(report, "setpoints.lost_late_drain");
    if lost > 0.0 {
        eprintln!("{lost} setpoints lost, {late} of them while the client drained late");
    }
    assert_eq!(lost - late, 0.0, "setpoints lost although the client drained in time: {report:#}");
}

/// A status count (`statuses.<name>`; 0 if absent).
pub fn status_count(report: &Value, name: &str) -> u64 {
    report["statuses"][name].as_u64().unwrap_or(0)
}

/// The status timeline `[(name, count)]` of a report.
pub fn timeline(report: &Value) -> Vec<(String, u64)> {
    report["timeline"]
        .as_array()
        .unwrap_or_else(|| panic!("report has no timeline: {report:#}"))
        .iter()
        .map(|run| (run[0].as_str().unwrap_or("?").to_owned(), run[1].as_u64().unwrap_or(0)))
        .collect()
}
