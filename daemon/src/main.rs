//! `dujd`: the daemon and its tools. Thin: parses the command line and calls the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use dujd::run::RunOptions;
use dujd::tools::solve::Tool;
use dujd_settings::Config;

/// The system allocator plus a block pool for the loop thread (see `dujd_rt::alloc`).
#[global_allocator]
static ALLOCATOR: dujd_rt::RtPoolAllocator = dujd_rt::RtPoolAllocator;

/// Real-time inverse kinematics for manipulators with a double universal joint wrist.
#[derive(Debug, Parser)]
#[command(name = "dujd", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the fixed-rate loop: pose commands in, joint setpoints out (iceoryx2).
    Run {
        /// Manipulator configuration (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Override `io.service-prefix`.
        #[arg(long)]
        service_prefix: Option<String>,
        /// iceoryx2 global prefix (isolates test runs).
        #[arg(long)]
        iceoryx_prefix: Option<String>,
        /// Stop after this many seconds (default: until SIGINT/SIGTERM).
        #[arg(long)]
        duration: Option<f64>,
        /// Override `loop.deadline-log`.
        #[arg(long)]
        deadline_log: Option<PathBuf>,
        /// Override `loop.start-from`: `state` (the drive's measured joint state) or `home`.
        #[arg(long, value_enum)]
        start_from: Option<StartFromArg>,
        /// Record every input, tick and output to this MCAP file (overrides `loop.record`).
        #[arg(long, value_name = "FILE.mcap")]
        record: Option<PathBuf>,
    },
    /// Run the controller again on a recording's inputs and times: bit-for-bit equal setpoints
    /// (exit 0), or the first tick that differs and why (exit 4).
    Replay {
        /// The recording (`dujd run --record`).
        #[arg(value_name = "FILE.mcap")]
        file: PathBuf,
        /// Replay with this config instead of the recorded one.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print the report as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Solve poses given as JSON lines on stdin; one JSON line per pose on stdout.
    Solve {
        /// Manipulator configuration (TOML).
        #[arg(long)]
        config: PathBuf,
    },
    /// Forward kinematics: joints as JSON lines on stdin, poses on stdout.
    Fk {
        /// Manipulator configuration (TOML).
        #[arg(long)]
        config: PathBuf,
    },
    /// Validate configuration files: exit 0, or print every error and exit 2.
    CheckConfig {
        /// Files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Generate a trajectory file (CSV `t_s,x,y,z,qx,qy,qz,qw`), checked solvable row by row.
    MakeTrajectory {
        /// Manipulator configuration (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Which trajectory.
        #[arg(long, value_enum)]
        kind: dujd::tools::make_trajectory::Kind,
        /// Length, seconds.
        #[arg(long, default_value_t = 20.0)]
        duration: f64,
        /// Time between rows, seconds.
        #[arg(long, default_value_t = 0.01)]
        step: f64,
        /// Output file (default stdout).
        #[arg(long)]
        output: Option<PathBuf>,
    },
    /// Measure how long this machine takes the CPU from a running thread (the reference for
    /// tick times, as cyclictest is for wake-ups).
    StallProbe {
        /// CPU to pin to (default: any).
        #[arg(long)]
        cpu: Option<usize>,
        /// SCHED_FIFO priority (default: the normal policy; needs root).
        #[arg(long)]
        priority: Option<i32>,
        /// Seconds.
        #[arg(long, default_value_t = 10.0)]
        duration: f64,
        /// Duty-cycle period, µs.
        #[arg(long, default_value_t = 1000)]
        period_us: u64,
        /// Reading time per period, µs.
        #[arg(long, default_value_t = 500)]
        busy_us: u64,
        /// An interval between two reads longer than this is a gap, µs.
        #[arg(long, default_value_t = 5)]
        threshold_us: u64,
        /// Print the summary as one JSON object instead of the report.
        #[arg(long)]
        json: bool,
    },
    /// Review deadline logs written by `dujd run`.
    Review(dujd_review::ReviewArgs),
}

fn load(path: &Path) -> anyhow::Result<Config> {
    Config::load(path).map_err(anyhow::Error::from)
}

fn main() -> ExitCode {
    dujd_rt::term::init_process_output();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            config,
            service_prefix,
            iceoryx_prefix,
            duration,
            deadline_log,
            start_from,
            record,
        } => {
            if let Some(d) = duration {
                if !(d.is_finite() && d > 0.0) {
                    eprintln!("error: --duration {d} must be a positive number of seconds");
                    return ExitCode::from(2);
                }
            }
            load(&config)
                .map(|c| match start_from {
                    Some(StartFromArg::State) => c.with_start_from(dujd_settings::StartFrom::State),
                    Some(StartFromArg::Home) => c.with_start_from(dujd_settings::StartFrom::Home),
                    None => c,
                })
                .and_then(|c| {
                    dujd::run::run(
                        &c,
                        &RunOptions {
                            service_prefix,
                            iceoryx_prefix,
                            duration_s: duration,
                            deadline_log,
                            record,
                        },
                    )
                })
                .map(|end| ExitCode::from(end.exit_code()))
        }
        Command::Replay { file, config, json } => {
            dujd::replay::replay(&dujd::replay::ReplayOptions { file, config }).and_then(|r| {
                if json {
                    println!("{}", serde_json::to_string_pretty(&r)?);
                } else {
                    print!("{}", dujd::replay::render(&r));
                }
                Ok(ExitCode::from(if r.identical { 0 } else { 4 }))
            })
        }
        Command::Solve { config } => json_lines(Tool::Solve, &config),
        Command::Fk { config } => json_lines(Tool::Fk, &config),
        Command::CheckConfig { files } => {
            let mut bad = 0;
            for f in &files {
                match Config::load(f) {
                    Ok(c) => println!(
                        "{}: ok ({}, {} arm)",
                        f.display(),
                        c.name(),
                        c.manipulator().arm().kind().as_str()
                    ),
                    Err(e) => {
                        bad += 1;
                        eprintln!("error: {e}");
                    }
                }
            }
            Ok(if bad == 0 { ExitCode::SUCCESS } else { ExitCode::from(2) })
        }
        Command::MakeTrajectory { config, kind, duration, step, output } => load(&config)
            .and_then(|c| dujd::tools::make_trajectory::run(&c, kind, duration, step, output.as_deref()))
            .map(|()| ExitCode::SUCCESS),
        Command::StallProbe { cpu, priority, duration, period_us, busy_us, threshold_us, json } => {
            let options = dujd::tools::stall_probe::ProbeOptions {
                cpu,
                priority,
                duration_s: duration,
                period_us,
                busy_us,
                threshold_us,
            };
            match options.validate() {
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
                Ok(()) => dujd::tools::stall_probe::probe(&options).and_then(|s| {
                    if json {
                        println!("{}", serde_json::to_string(&s)?);
                    } else {
                        print!("{}", dujd::tools::stall_probe::report(&options, &s));
                    }
                    Ok(ExitCode::SUCCESS)
                }),
            }
        }
        Command::Review(args) => {
            dujd_review::run(&args).map_err(|e| anyhow::Error::new(e).context("dujd review"))
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(failure_code(&e))
        }
    }
}

/// The exit code of a failure (the README's table): 2 for what the command line gave wrong (a
/// config that does not load or validate, a service or iceoryx2 prefix that is no name), 1 for
/// the rest (the daemon cannot start, or a run-time error ends it).
fn failure_code(e: &anyhow::Error) -> u8 {
    let bad_input = e.chain().any(|cause| {
        cause.is::<dujd_settings::ConfigError>()
            || cause.is::<messages::ServiceNameError>()
            || matches!(cause.downcast_ref(), Some(messages::ports::OpenError::InvalidPrefix { .. }))
    });
    if bad_input {
        2
    } else {
        1
    }
}

/// `solve` / `fk`: JSON lines from stdin to stdout.
fn json_lines(tool: Tool, config: &Path) -> anyhow::Result<ExitCode> {
    let config = load(config)?;
    let stdin = std::io::stdin().lock();
    let stdout = std::io::stdout().lock();
    dujd::tools::solve::run(tool, &config.solver(), config.frames(), stdin, stdout)
        .context("reading stdin / writing stdout")?;
    Ok(ExitCode::SUCCESS)
}

/// `--start-from`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum StartFromArg {
    /// The drive's measured joint state.
    State,
    /// `loop.home`.
    Home,
}
