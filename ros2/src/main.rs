//! `dujd-ros2`: the ROS 2 bridge of one dujd arm (see the library's docs and the README's
//! "ROS 2" section).
//!
//! Exit codes: 0 stopped (SIGINT/SIGTERM or `--duration`), 1 start-up failure, 2 usage error
//! or an invalid configuration, 3 another controller or drive holds the daemon's slot.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use dujd_ros2::bridge::{self, RunOptions, StartError};
use dujd_ros2::config;

#[derive(Debug, Parser)]
#[command(
    name = "dujd-ros2",
    version,
    about = "ROS 2 bridge for a dujd arm: PoseStamped, TwistStamped, JointJog and the drive's JointState in; setpoints (JointState, Float64MultiArray) and diagnostics out"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the bridge.
    Run {
        /// The bridge's configuration (TOML).
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
        /// Override `arm.service-prefix` (the daemon's `--service-prefix`).
        #[arg(long, value_name = "P")]
        service_prefix: Option<String>,
        /// iceoryx2 prefix (`global.prefix`): must equal the daemon's `--iceoryx-prefix`.
        #[arg(long, value_name = "X")]
        iceoryx_prefix: Option<String>,
        /// Override `ros.domain-id` (0..=232).
        #[arg(long, value_name = "ID")]
        domain_id: Option<u16>,
        /// Stop after this many seconds.
        #[arg(long, value_name = "S")]
        duration: Option<f64>,
    },
    /// Check configuration files: exit 0, or print every problem (key, value, rule) and exit 2.
    CheckConfig {
        /// The files.
        #[arg(value_name = "FILE", required = true)]
        files: Vec<PathBuf>,
    },
}

fn init_logging() {
    // RustDDS and ros2-client log through `log`, shown from warnings up unless RUST_LOG says
    // otherwise; ros2-client's "ROS_DISTRO is not set" warning only from errors up (a host
    // without ROS never sets it; a ROS_DISTRO that differs from the build is still an error),
    // the start-up line names the distribution built for. `rustdds::dds::pubsub` not at all:
    // its four messages are about telling rustdds's own threads of a reader, writer or topic,
    // at every clean exit "Cannot remove Writer ... Disconnected" in ERROR once the participant
    // has stopped (rustdds's comment: "shouldn't be that serious").
    dujd_rt::term::init_stderr_tracing(
        "info,rustdds=warn,rustdds::dds::pubsub=off,ros2_client=warn,ros2_client::distributions=error",
    );
}

fn main() -> ExitCode {
    dujd_rt::term::init_process_output();
    init_logging();
    let cli = Cli::parse();
    match cli.command {
        Command::CheckConfig { files } => {
            let mut ok = true;
            for f in &files {
                match config::load(f) {
                    Ok(c) => println!(
                        "{}: ok (arm {}, domain {}, {} joints)",
                        f.display(),
                        c.arm.name,
                        c.domain_id,
                        c.arm.joint_names.len()
                    ),
                    Err(e) => {
                        eprintln!("{e}");
                        ok = false;
                    }
                }
            }
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            }
        }
        Command::Run { config: path, service_prefix, iceoryx_prefix, domain_id, duration } => {
            let mut cfg = match config::load(&path) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("dujd-ros2: {e}");
                    return ExitCode::from(2);
                }
            };
            if let Some(p) = service_prefix {
                cfg.arm.service_prefix = p;
            }
            if let Some(d) = domain_id {
                if d > 232 {
                    eprintln!("dujd-ros2: --domain-id {d} must be within 0..=232");
                    return ExitCode::from(2);
                }
                cfg.domain_id = d;
            }
            if let Some(s) = duration.filter(|s| !(s.is_finite() && *s > 0.0)) {
                eprintln!("dujd-ros2: --duration {s} must be finite and > 0");
                return ExitCode::from(2);
            }
            static NEVER: AtomicBool = AtomicBool::new(false);
            let stop = dujd_rt::install_stop_flag().unwrap_or_else(|e| {
                eprintln!("dujd-ros2: warning: {e}; SIGINT/SIGTERM will kill the bridge without a summary");
                &NEVER
            });
            let until_ns = duration.map(|s| messages::clock::monotonic_now_ns() + (s * 1e9) as u64);
            let opts = RunOptions { iceoryx_prefix, until_ns };
            match bridge::run(&cfg, &opts, stop).with_context(|| format!("bridge for {}", path.display())) {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("dujd-ros2: error: {e:#}");
                    if e.downcast_ref::<StartError>().is_some() {
                        ExitCode::from(3)
                    } else {
                        ExitCode::from(1)
                    }
                }
            }
        }
    }
}
