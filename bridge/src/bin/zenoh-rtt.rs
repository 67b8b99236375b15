//! `zenoh-rtt`: the floor under the bridge, raw Zenoh's round trip between two processes.
//!
//! `zenoh-rtt pong -z B.json5` answers every `rtt/ping` sample on `rtt/pong` from Zenoh's
//! callback; `zenoh-rtt ping -z A.json5 --rate-hz 1000 --duration 10` publishes a payload of
//! `--size` bytes (default: a `JointSetpoint`'s) on absolute deadlines, `express` like the
//! bridge, and prints the round trips it saw (p50 / p99 / max, µs), and the samples lost, as one
//! JSON line. `scripts/tunnel-bench` runs it beside the bridge, in the same
//! run, so the bridge's figures read against the wire's.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use hdrhistogram::Histogram;
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "zenoh-rtt", about = "Raw Zenoh round trip between two processes (the bridge's floor)")]
struct Cli {
    #[command(subcommand)]
    role: Role,
}

#[derive(Debug, Subcommand)]
enum Role {
    /// Answers every ping.
    Pong {
        /// Zenoh config (JSON5).
        #[arg(short = 'z', long)]
        zenoh_config: std::path::PathBuf,
    },
    /// Sends pings at a fixed rate and measures the round trips.
    Ping {
        /// Zenoh config (JSON5).
        #[arg(short = 'z', long)]
        zenoh_config: std::path::PathBuf,
        /// Pings per second.
        #[arg(long, default_value_t = 1000.0)]
        rate_hz: f64,
        /// How long to ping, s.
        #[arg(long, default_value_t = 10.0)]
        duration: f64,
        /// Payload size, bytes (at least 16: seq and send time).
        #[arg(long, default_value_t = size_of::<messages::JointSetpoint>())]
        size: usize,
        /// How long to wait for the first pong, s.
        #[arg(long, default_value_t = 20.0)]
        wait: f64,
    },
}

fn session(path: &std::path::Path) -> anyhow::Result<zenoh::Session> {
    let config = zenoh::Config::from_file(path)
        .map_err(|e| anyhow::anyhow!("reading the Zenoh config {}: {e}", path.display()))?;
    zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().role {
        Role::Pong { zenoh_config } => {
            let session = session(&zenoh_config)?;
            let publisher = session
                .declare_publisher("rtt/pong")
                .express(true)
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring rtt/pong: {e}"))?;
            let _sub = session
                .declare_subscriber("rtt/ping")
                .callback(move |sample| {
                    let _ = publisher.put(sample.payload().clone()).wait();
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring rtt/ping: {e}"))?;
            loop {
                std::thread::park();
            }
        }
        Role::Ping { zenoh_config, rate_hz, duration, size, wait } => {
            anyhow::ensure!(size >= 16, "--size must be at least 16 bytes");
            anyhow::ensure!(rate_hz.is_finite() && rate_hz > 0.0, "--rate-hz must be positive");
            let session = session(&zenoh_config)?;
            let start = Instant::now();
            let now_ns = move || start.elapsed().as_nanos() as u64;
            let histogram = Arc::new(Mutex::new(Histogram::<u64>::new_with_bounds(100, 10_000_000_000, 3)?));
            let received = Arc::new(AtomicU64::new(0));
            let (h, r) = (Arc::clone(&histogram), Arc::clone(&received));
            let _sub = session
                .declare_subscriber("rtt/pong")
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes();
                    let sent = u64::from_le_bytes(bytes[8..16].try_into().unwrap_or_default());
                    let seq = u64::from_le_bytes(bytes[..8].try_into().unwrap_or_default());
                    // seq 0 is the warm-up probe.
                    if seq > 0 {
                        r.fetch_add(1, Ordering::Relaxed);
                        if let Ok(mut h) = h.lock() {
                            h.saturating_record(now_ns().saturating_sub(sent).max(100));
                        }
                    }
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring rtt/pong: {e}"))?;
            let publisher = session
                .declare_publisher("rtt/ping")
                .express(true)
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring rtt/ping: {e}"))?;
            let mut payload = vec![0u8; size];
            // Warm-up: until the peer answers, probe every 10 ms.
            let waited = Instant::now();
            let probe = Arc::new(AtomicU64::new(0));
            let p = Arc::clone(&probe);
            let _warm = session
                .declare_subscriber("rtt/pong")
                .callback(move |_| {
                    p.fetch_add(1, Ordering::Relaxed);
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring rtt/pong: {e}"))?;
            while probe.load(Ordering::Relaxed) == 0 {
                anyhow::ensure!(waited.elapsed().as_secs_f64() < wait, "no pong within {wait} s");
                publisher.put(payload.clone()).wait().map_err(|e| anyhow::anyhow!("put: {e}"))?;
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(Duration::from_millis(200));
            let period_ns = (1e9 / rate_hz) as u64;
            let t0 = now_ns();
            let end = t0 + (duration * 1e9) as u64;
            let mut seq = 0u64;
            let mut next = t0;
            while next < end {
                seq += 1;
                payload[..8].copy_from_slice(&seq.to_le_bytes());
                payload[8..16].copy_from_slice(&now_ns().to_le_bytes());
                publisher.put(payload.clone()).wait().map_err(|e| anyhow::anyhow!("put: {e}"))?;
                next += period_ns;
                let now = now_ns();
                if next > now {
                    std::thread::sleep(Duration::from_nanos(next - now));
                }
            }
            std::thread::sleep(Duration::from_millis(200));
            let h = histogram.lock().map_err(|_| anyhow::anyhow!("histogram lock poisoned"))?;
            let got = received.load(Ordering::Relaxed);
            let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
            println!(
                "{{\"sent\": {seq}, \"received\": {got}, \"lost\": {}, \"rtt_us\": {{\"p50\": {:.0}, \"p99\": {:.0}, \"max\": {:.0}}}}}",
                seq.saturating_sub(got),
                us(0.5),
                us(0.99),
                h.max() as f64 / 1e3,
            );
            Ok(())
        }
    }
}
