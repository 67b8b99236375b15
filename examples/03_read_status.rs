//! 03: read the loop's status, as a monitor does: no publisher, so it takes no controller's slot.
//!
//! The daemon publishes a `LoopStatus` about every 100 ms (`loop.status-rate-hz`): totals since
//! it started (ticks, deadline misses, rejected commands, ...), the mode (the latest setpoint's
//! status) and the wake-up lateness and tick duration percentiles of the last window. This
//! prints five of them. Exits 1 if five fresh ones do not come within 10 s, or the ticks do not
//! advance.
//!
//! ```sh
//! cargo run --release --bin dujd -- run --config config/articulated-fts.toml    # terminal 1
//! cargo run -p dujd-examples --example 03_read_status [SERVICE_PREFIX]           # terminal 2
//! ```

use std::error::Error;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use messages::clock::monotonic_now_ns;
use messages::ports::{MonitorPorts, PortConfig};
use messages::{LoopStatus, ServiceNames};

fn run() -> Result<(), Box<dyn Error>> {
    let prefix = std::env::args().nth(1).unwrap_or_else(|| "dujd".to_owned());
    let names = ServiceNames::new(&prefix, "articulated-fts")?;
    let mut ports = MonitorPorts::open(&PortConfig::new(names, "example-03"))?;

    let give_up = Instant::now() + Duration::from_secs(10);
    let (mut seen, mut ticks) = (0, 0);
    while seen < 5 && Instant::now() < give_up {
        // A new subscriber first gets the service's last status (history 1): skip it if stale.
        let fresh = |st: &LoopStatus| monotonic_now_ns().saturating_sub(st.stamp_ns) < 1_000_000_000;
        if let Some(st) = ports.latest_status()?.filter(fresh) {
            if st.ticks <= ticks {
                return Err(format!("ticks went from {ticks} to {}", st.ticks).into());
            }
            let us = |ns: u64| ns as f64 * 1e-3;
            let mode = st.mode_status().map_or("unknown", |m| m.as_str());
            let [t50, t99, _, _] = st.tick_duration_ns.map(us);
            let wake = us(st.wake_lateness_ns[LoopStatus::P99]);
            println!(
                "{} ticks, {mode}, {} misses, tick p50 {t50:.0} p99 {t99:.0} µs, wake-up p99 {wake:.0} µs",
                st.ticks, st.deadline_misses
            );
            (seen, ticks) = (seen + 1, st.ticks);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    if seen < 5 {
        return Err(format!("{seen} fresh statuses in 10 s, not 5: is dujd running on {prefix}/?").into());
    }
    Ok(())
}

fn main() -> ExitCode {
    let Err(e) = run() else { return ExitCode::SUCCESS };
    eprintln!("03_read_status: {e}");
    ExitCode::FAILURE
}
