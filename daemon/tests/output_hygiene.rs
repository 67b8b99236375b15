//! What `dujd run` writes to a stderr that is not a terminal: no ANSI escape codes, and no
//! iceoryx2 "No config file was loaded" warning unless `DUJD_IOX2_LOG=info` asks for it.

use std::process::{Command, Stdio};

mod watchdog;
use watchdog::wait_or_kill;

fn run_daemon(tag: &str, env: &[(&str, &str)]) -> String {
    let dir = std::env::temp_dir().join(format!("dujd-hygiene-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = dujd_test_support::default_config_path();
    let prefix = format!("hygiene_{tag}_{}", std::process::id());
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_dujd"));
    cmd.args(["run", "--duration", "0.3", "--config"])
        .arg(config)
        .args(["--service-prefix", &prefix, "--iceoryx-prefix", &format!("{prefix}_")])
        .arg("--deadline-log")
        .arg(dir.join("deadline.log"))
        .env_remove("NO_COLOR")
        .env_remove("DUJD_IOX2_LOG")
        .env_remove("IOX2_LOG_LEVEL")
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("spawn dujd");
    let mut stderr = child.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    let status = wait_or_kill(&mut child, "dujd run");
    let text = reader.join().expect("reader");
    let _ = std::fs::remove_dir_all(&dir);
    assert!(status.success(), "{status}: {text}");
    text
}

#[test]
fn stderr_that_is_not_a_terminal_gets_no_colour_and_no_config_file_warning() {
    let text = run_daemon("plain", &[]);
    assert!(text.contains("INFO"), "the daemon's own log is there: {text}");
    assert!(!text.contains('\x1b'), "no escape codes: {text:?}");
    assert!(!text.contains("No config file was loaded"), "{text}");
}

#[test]
fn the_iceoryx2_config_notice_shows_when_asked_for() {
    let text = run_daemon("asked", &[("DUJD_IOX2_LOG", "info")]);
    assert!(text.contains("iceoryx2 INFO"), "{text}");
    assert!(text.contains("No config file was loaded"), "{text}");
    assert!(!text.contains('\x1b'), "{text:?}");
}
