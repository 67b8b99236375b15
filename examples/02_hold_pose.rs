//! 02: hold a pose: command one pose every millisecond for 3 s; the arm moves there and stays.
//!
//! The daemon moves the arm within its velocity, acceleration and jerk limits (`FLAG_MOTION_LIMITED`
//! on the way), then holds it: `tracking`, the joints at rest; exits 1 unless the last setpoint
//! is that. When the commands stop, the daemon stops the arm under control (`holding-stale`).
//!
//! ```sh
//! cargo run --release --bin dujd -- run --config config/articulated-fts.toml    # terminal 1
//! cargo run -p dujd-examples --example 02_hold_pose [SERVICE_PREFIX]             # terminal 2
//! ```

use std::error::Error;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use messages::clock::monotonic_now_ns;
use messages::ports::{ControllerPorts, PortConfig};
use messages::{JointSetpoint, PoseCommand, ServiceNames, SetpointStatus};

fn run() -> Result<(), Box<dyn Error>> {
    let prefix = std::env::args().nth(1).unwrap_or_else(|| "dujd".to_owned());
    let names = ServiceNames::new(&prefix, "articulated-fts")?;
    let mut ports = ControllerPorts::open(&PortConfig::new(names, "example-02"))?;

    let orientation_xyzw = [-0.17259, -0.54715, 0.55336, 0.60385];
    let mut pose = PoseCommand { position_m: [0.6, 0.3, 0.6], orientation_xyzw, ..PoseCommand::default() };
    let (start, started_ns, mut last, mut in_step) = (Instant::now(), monotonic_now_ns(), None, None);
    // In step: tracking the pose, no longer held back by the limits (the arm follows with no lag).
    let follows = |s: &JointSetpoint| {
        s.status == SetpointStatus::Tracking.as_u32() && s.flags & JointSetpoint::FLAG_MOTION_LIMITED == 0
    };
    while start.elapsed() < Duration::from_secs(3) {
        (pose.seq, pose.stamp_ns) = (pose.seq + 1, monotonic_now_ns()); // the time this pose is for
        ports.publish_command(&pose)?;
        ports.receive_setpoints(|s| {
            let ours = s.command_stamp_ns >= started_ns; // not an older controller's answer
            if ours && in_step.is_none() && follows(s) {
                in_step = Some(start.elapsed());
            }
            last = if ours { Some(*s) } else { last };
        })?;
        std::thread::sleep(Duration::from_millis(1));
    }
    let s = last.ok_or(format!("no setpoint answered in 3 s: is dujd running on {prefix}/?"))?;
    let fastest = s.velocities.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let status = s.setpoint_status().map_or("unknown", |st| st.as_str());
    let in_step = in_step.map_or("never".to_owned(), |d| format!("after {d:.0?}"));
    println!("in step {in_step}; the last setpoint: {status}, flags {}, {fastest:.0e} rad/s", s.flags);
    println!("  joints (deg) {:.3?}, position error {:.0e} m", s.positions.map(f64::to_degrees), s.cpe_m);
    if !follows(&s) || fastest > 1e-9 {
        return Err("the arm does not hold the pose (in step with it and at rest)".into());
    }
    Ok(())
}

fn main() -> ExitCode {
    let Err(e) = run() else { return ExitCode::SUCCESS };
    eprintln!("02_hold_pose: {e}");
    ExitCode::FAILURE
}
