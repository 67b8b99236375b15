//! 01: publish a pose, read the setpoint that answers it.
//!
//! A controller's round trip: publish a `PoseCommand` (the paper's Eq. 16 pose, stamped with
//! `CLOCK_MONOTONIC`) every millisecond until a `JointSetpoint` answers one, and print it. From
//! an arm at rest elsewhere that is one period of motion toward the pose (`FLAG_MOTION_LIMITED`);
//! 02 follows the motion to its end. Exits 1 if no answer comes within 10 s.
//!
//! ```sh
//! cargo run --release --bin dujd -- run --config config/articulated-fts.toml    # terminal 1
//! cargo run -p dujd-examples --example 01_pose_to_setpoint [SERVICE_PREFIX]      # terminal 2
//! ```

use std::error::Error;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use messages::clock::monotonic_now_ns;
use messages::ports::{ControllerPorts, PortConfig};
use messages::{JointSetpoint, PoseCommand, ServiceNames};

fn run() -> Result<(), Box<dyn Error>> {
    // The services are `PREFIX/NAME/...`: `--service-prefix` (default `dujd`) and the config's `name`.
    let prefix = std::env::args().nth(1).unwrap_or_else(|| "dujd".to_owned());
    let names = ServiceNames::new(&prefix, "articulated-fts")?;
    let mut ports = ControllerPorts::open(&PortConfig::new(names, "example-01"))?;

    let give_up = Instant::now() + Duration::from_secs(10);
    let (started_ns, mut seq, mut answer) = (monotonic_now_ns(), 0, None::<JointSetpoint>);
    while answer.is_none() && Instant::now() < give_up {
        seq += 1;
        ports.publish_command(&PoseCommand {
            seq,
            stamp_ns: monotonic_now_ns(), // the time this pose is for: now
            position_m: [0.6, 0.3, 0.6],  // of the hand {H} in the base frame {B}, m
            orientation_xyzw: [-0.17259, -0.54715, 0.55336, 0.60385], // of {H} in {B}
            ..PoseCommand::default()
        })?;
        // A setpoint answers one of our commands when it carries one of our stamps.
        ports.receive_setpoints(|s| {
            if answer.is_none() && s.command_stamp_ns >= started_ns {
                answer = Some(*s);
            }
        })?;
        std::thread::sleep(Duration::from_millis(1));
    }
    let s = answer.ok_or(format!("no setpoint answered within 10 s: is dujd running on {prefix}/?"))?;
    let status = s.setpoint_status().map_or("unknown", |st| st.as_str());
    let latency_us = s.published_ns.saturating_sub(s.command_stamp_ns) as f64 * 1e-3;
    println!("setpoint {} answers command {}: status {status}, flags {:#x}", s.seq, s.command_seq, s.flags);
    println!("  joints (deg) {:.2?}", s.positions.map(f64::to_degrees));
    println!("  published {latency_us:.0} µs after the command's stamp");
    Ok(())
}

fn main() -> ExitCode {
    let Err(e) = run() else { return ExitCode::SUCCESS };
    eprintln!("01_pose_to_setpoint: {e}");
    ExitCode::FAILURE
}
