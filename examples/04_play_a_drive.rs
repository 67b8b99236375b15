//! 04: play the robot's drive: report the measured joints, execute the setpoints.
//!
//! A daemon started from the drive's state sends nothing until a drive reports a `JointState`,
//! then starts exactly there. This ideal drive reports its joints every millisecond and executes
//! each setpoint at once until they stop for 2 s (the daemon is gone). Exits 1 if none came in
//! 10 s, the first was not where the arm stood or the last not at rest (what a drive needs).
//!
//! ```sh
//! cargo run --release --bin dujd -- run --config config/articulated-fts.toml --start-from state
//! cargo run -p dujd-examples --example 04_play_a_drive [SERVICE_PREFIX]   # then 01, 02 or 03
//! ```

use std::error::Error;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use messages::clock::monotonic_now_ns;
use messages::ports::{DrivePorts, PortConfig};
use messages::{JointSetpoint, JointState, ServiceNames};

fn run() -> Result<(), Box<dyn Error>> {
    let prefix = std::env::args().nth(1).unwrap_or_else(|| "dujd".to_owned());
    let names = ServiceNames::new(&prefix, "articulated-fts")?;
    let mut ports = DrivePorts::open(&PortConfig::new(names, "example-04"))?;

    // Where the arm stands (the config's `loop.home`, in rad); positions and velocities measured.
    let posture = [25.0, 100.0, -100.0, 130.0, 15.0, 50.0_f64].map(f64::to_radians);
    let valid = JointState::VALID_POSITIONS | JointState::VALID_VELOCITIES;
    let mut state = JointState { positions: posture, valid, ..JointState::default() };
    let (mut first, mut last, mut count) = (None::<JointSetpoint>, None::<JointSetpoint>, 0);
    let mut heard = Instant::now(); // when setpoints last came: the drive's watchdog
    while heard.elapsed() < Duration::from_secs(if first.is_some() { 2 } else { 10 }) {
        ports.receive_setpoints(|s| {
            first.get_or_insert(*s);
            (last, count, heard) = (Some(*s), count + 1, Instant::now());
            state.positions = s.positions; // an ideal servo: where and as fast as it was told
            state.velocities = s.velocities;
        })?;
        state.seq += 1;
        state.stamp_ns = monotonic_now_ns(); // when the joints were measured
        ports.publish_state(&state)?;
        std::thread::sleep(Duration::from_millis(1));
    }
    let (first, last) =
        first.zip(last).ok_or(format!("no setpoint in 10 s: is dujd running on {prefix}/?"))?;
    let no_jump = first.positions == posture;
    let at_rest = last.velocities.iter().chain(&last.accelerations).all(|v| *v == 0.0);
    let status = last.setpoint_status().map_or("unknown", |st| st.as_str());
    println!("{count} setpoints; the first at the posture: {no_jump}; the last {status}, at rest: {at_rest}");
    if no_jump && at_rest {
        return Ok(());
    }
    Err("the first setpoint must be where the arm stood, the last at rest".into())
}

fn main() -> ExitCode {
    let Err(e) = run() else { return ExitCode::SUCCESS };
    eprintln!("04_play_a_drive: {e}");
    ExitCode::FAILURE
}
