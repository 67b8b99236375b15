//! `duj-client`: an example controller for `dujd`.
//!
//! It publishes pose commands at a fixed rate over iceoryx2 (a pattern: `hold`, `circle`, `line`,
//! `replay FILE`), receives every joint setpoint the daemon publishes, and checks each one
//! ([`checker`]): forward kinematics against the command it answers, lost setpoints, status,
//! end-to-end latency and joint steps against the velocity limits. It prints a live line once a
//! second and a final report, as text or as JSON (`--json`). Fault-injection options
//! (`--inject`, `--pause-after`/`--pause-for`) let the end-to-end tests drive the daemon's
//! error paths. `soak` ([`soak`]) replays a trajectory for hours, follows daemon restarts, watches
//! the daemon's memory and judges the run against criteria. `dujd_otg::StreamCheck` measures the
//! setpoint stream's velocity, acceleration and jerk by finite differences at the stamps against
//! the configured limits. [`drive`] plays the robot for a daemon that starts from the measured
//! joint state: `duj-client drive` alone, or `--simulate-drive` beside a pattern. See
//! `client-example/README.md`.
//!
//! Exit codes: 0 run completed (whatever the checks found: read the report; `soak`: and every
//! criterion passed), 1 setup failure, 2 usage error, 3 another controller holds the command
//! topic, 4 no setpoints (no daemon), 5 `soak`: a criterion failed.

mod alternate;
mod bag;
mod checker;
mod cli;
mod drive;
mod monitor;
mod pattern;
mod report;
mod run;
mod soak;
mod velocity;

use std::fmt;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use clap::{CommandFactory as _, Parser as _};
use dujd_settings::Config;
use messages::ports::{ControllerPorts, OpenError, PortConfig};
use messages::ServiceNames;

use crate::checker::{SetpointChecker, SetpointCheckerConfig};
use crate::cli::{Cli, PatternCmd};
use crate::pattern::{eq16_quaternion, Pattern};
use crate::report::{LoopStatusReport, Report};

/// The iceoryx2 node name of the client (shown by `iox2 node list`).
const NODE_NAME: &str = "duj-client";
/// The simulated drive's iceoryx2 node.
const DRIVE_NODE_NAME: &str = "duj-client-drive";
/// The exit code of a soak with a failed criterion.
const EXIT_CRITERION_FAILED: u8 = 5;

/// Set-up failures with an exit code of their own (others exit with 1).
#[derive(Debug)]
enum SetupError {
    /// Another controller holds the command topic's only publisher slot.
    Busy { service: String, holder_pid: Option<i32> },
    /// No setpoint arrived within `--wait`.
    NoSetpoints { service: String, wait_s: f64, iceoryx_prefix: Option<String> },
}

impl SetupError {
    fn exit_code(&self) -> u8 {
        match self {
            SetupError::Busy { .. } => 3,
            SetupError::NoSetpoints { .. } => 4,
        }
    }
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetupError::Busy { service, holder_pid } => {
                write!(f, "another controller already publishes on {service}")?;
                if let Some(pid) = holder_pid {
                    write!(f, " (pid {pid})")?;
                }
                write!(f, ": a daemon takes commands from one controller only; stop it, or use another --service-prefix")
            }
            SetupError::NoSetpoints { service, wait_s, iceoryx_prefix } => write!(
                f,
                "no setpoints received on {service} within {wait_s} s: is dujd running (dujd run --config FILE) \
                 with the same service prefix and iceoryx2 prefix ({})?",
                iceoryx_prefix.as_deref().map_or("default".to_owned(), |p| format!("{p:?}"))
            ),
        }
    }
}

impl std::error::Error for SetupError {}

fn main() -> ExitCode {
    dujd_rt::term::init_process_output();
    let cli = Cli::parse();
    if let Err(message) = cli::validate(&cli) {
        Cli::command().error(clap::error::ErrorKind::InvalidValue, message).exit();
    }
    match run(&cli) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("duj-client: error: {e:#}");
            ExitCode::from(e.downcast_ref::<SetupError>().map_or(1, SetupError::exit_code))
        }
    }
}

/// Runs the pattern; returns the exit code (0, or 5 for a failed soak criterion).
fn run(cli: &Cli) -> anyhow::Result<u8> {
    let config = Config::load(&cli.config).context("reading the daemon's configuration (--config)")?;
    let prefix = cli.service_prefix.as_deref().unwrap_or(config.service_prefix());
    let names = ServiceNames::new(prefix, config.name()).with_context(|| {
        format!("building service names from prefix {prefix:?} and name {:?}", config.name())
    })?;
    let io = PortConfig {
        service_names: names.clone(),
        iceoryx_prefix: cli.iceoryx_prefix.clone(),
        node_name: NODE_NAME.to_owned(),
        remote: cli.remote,
    };
    let drive_config = drive::DriveConfig {
        period_ns: config.control_loop().period_ns,
        lag_ns: (cli.drive_lag_ms * 1e6) as u64,
        start: match &cli.drive_start {
            Some(q) => std::array::from_fn(|i| {
                if config.manipulator().is_prismatic(i) {
                    q[i]
                } else {
                    q[i].to_radians()
                }
            }),
            None => config.control_loop().home.into(),
        },
        limits: config.generator_limits(),
    };
    // Ctrl-C ends the run early with a report. Without the handler it would just kill us.
    static NEVER: AtomicBool = AtomicBool::new(false);
    let stop = dujd_rt::install_stop_flag().unwrap_or_else(|e| {
        eprintln!("duj-client: warning: {e}; Ctrl-C will end the run without a report");
        &NEVER
    });
    if let PatternCmd::Monitor { arms, discover } = &cli.pattern {
        let arms = if *discover {
            monitor::Arms::Discover
        } else if arms.is_empty() {
            monitor::Arms::Named(vec![config.name().to_owned()])
        } else {
            monitor::Arms::Named(arms.clone())
        };
        let stats = monitor::run(&io, prefix, &arms, cli.duration, !cli.quiet, stop)?;
        if stats.is_empty() {
            eprintln!(
                "duj-client: no arm found under {prefix:?}{} within {} s",
                if cli.remote { " (remote copies)" } else { "" },
                cli.duration
            );
            return Ok(1);
        }
        if cli.json {
            println!("{}", serde_json::json!({ "arms": stats }));
        } else {
            for a in &stats {
                println!(
                    "monitor: arm {}: {} setpoints, {} lost, {} status messages, deadline misses {}, last status {}",
                    a.name,
                    a.setpoints,
                    a.lost,
                    a.statuses,
                    a.deadline_misses.map_or_else(|| "-".to_owned(), |m| m.to_string()),
                    a.last_status.as_deref().unwrap_or("none")
                );
            }
        }
        return Ok(0);
    }
    // The names the client works on (the remote copies with --remote), for its messages.
    let names = if cli.remote { names.remote().context("the remote copies' service names")? } else { names };
    if let PatternCmd::Drive = cli.pattern {
        let mut ports = drive::open(&PortConfig { node_name: DRIVE_NODE_NAME.to_owned(), ..io.clone() })?;
        if !cli.quiet {
            eprintln!(
                "duj-client: simulated drive on {} (lag {} ms) for {} s",
                names.state, cli.drive_lag_ms, cli.duration
            );
        }
        let until = messages::clock::monotonic_now_ns() + (cli.duration * 1e9) as u64;
        let stats = drive::run(&mut ports, &drive_config, stop, Some(until));
        if cli.json {
            println!("{}", serde_json::to_string(&stats).context("serialising the report")?);
        } else {
            let verdict = |m: &dujd_otg::StreamReport| {
                if m.within_limits() {
                    "within the limits"
                } else {
                    "BEYOND THE LIMITS"
                }
            };
            println!(
                "drive: {} states published, {} setpoints received from {} daemon start(s), {} port errors; \
                 stream at its stamps {}, one setpoint per cycle {}; last status {}",
                stats.states_published,
                stats.setpoints_received,
                stats.daemon_starts,
                stats.port_errors,
                verdict(&stats.motion),
                verdict(&stats.motion_per_cycle),
                stats.last_status.as_deref().unwrap_or("none")
            );
        }
        return Ok(0);
    }
    if let Some(motion) = velocity_motion(&cli.pattern, &config) {
        return run_velocity(cli, motion, &config, &io, &names, stop);
    }
    if let PatternCmd::Alternate { phase } = cli.pattern {
        return run_alternate(cli, phase, &config, &io, &names, stop);
    }
    // Beside the pattern: the drive must publish before the daemon answers at all.
    static DRIVE_STOP: AtomicBool = AtomicBool::new(false);
    let drive_thread = if cli.simulate_drive {
        let io = PortConfig { node_name: DRIVE_NODE_NAME.to_owned(), ..io.clone() };
        Some(drive::spawn(io, drive_config, &DRIVE_STOP)?)
    } else {
        None
    };
    let plan = run::Plan {
        pattern: Pattern::from_cmd(&cli.pattern, &config)?,
        quaternion: eq16_quaternion(),
        rate_hz: cli.rate_hz,
        duration_s: cli.duration,
        injections: cli.inject.clone(),
        pause: cli.pause_after.zip(cli.pause_for),
        live: !cli.quiet,
    };
    if let Pattern::Jump(jump) = &plan.pattern {
        eprintln!(
            "duj-client: jump stream seed {} (a new target every {} ms)",
            jump.seed,
            jump.every_s * 1e3
        );
    }
    let mut ports = open_kind(&io, messages::CommandKind::Pose)?;
    // Finer sleeps keep the polling gap short; not fatal if refused.
    let _ = dujd_rt::set_timer_slack_ns(1_000);

    let period_s = config.control_loop().period_ns as f64 * 1e-9;
    let mut checker = SetpointChecker::new(SetpointCheckerConfig {
        manipulator: *config.manipulator(),
        frames: *config.frames(),
        step_limit: config.motion_limits().velocity.map(|v| v * period_s),
        eps_m: config.solver_options().eps,
        det_threshold: config.damping().det_threshold,
        period_ns: config.control_loop().period_ns,
        setpoint_buffer: messages::qos::Qos::SETPOINT.subscriber_max_buffer_size as u64,
        motion_limits: config.generator_limits(),
        command_delay_ns: config.control_loop().command_delay_ns,
    });
    if let PatternCmd::Soak(args) = &cli.pattern {
        if (cli.rate_hz - config.control_loop().rate_hz).abs() > 1e-9 {
            eprintln!(
                "duj-client: warning: --rate-hz {} differs from the daemon's loop.rate-hz {}: the daemon answers \
                 each command several times or skips some",
                cli.rate_hz, config.control_loop().rate_hz
            );
        }
        if let Some(pid) = args.daemon_pid {
            if soak::vm_rss_kb(pid).is_none() {
                anyhow::bail!("--daemon-pid {pid}: no such process, or /proc/{pid}/status has no VmRSS");
            }
        }
    }

    match run::wait_for_daemon(&mut ports, &mut checker, cli.wait, stop) {
        run::Waited::Answered => {}
        run::Waited::TimedOut => {
            return Err(SetupError::NoSetpoints {
                service: names.setpoint.clone(),
                wait_s: cli.wait,
                iceoryx_prefix: cli.iceoryx_prefix.clone(),
            }
            .into())
        }
        run::Waited::Interrupted => {
            anyhow::bail!("interrupted while waiting for the daemon's first setpoint")
        }
    }
    if !cli.quiet {
        eprintln!(
            "duj-client: dujd answers on {}; running {} for {} s at {} Hz",
            names.setpoint,
            cli.pattern.name(),
            cli.duration,
            cli.rate_hz
        );
    }
    if let Some(prio) = cli.fifo_priority {
        match dujd_rt::set_fifo_priority(prio) {
            Ok(()) => {
                if !cli.quiet {
                    eprintln!("duj-client: running with SCHED_FIFO priority {prio}");
                }
            }
            Err(e) => eprintln!("duj-client: warning: {e}; running at normal priority"),
        }
    }
    if let PatternCmd::Soak(args) = &cli.pattern {
        let code = run_soak(cli, args, &plan, &names, ports, checker, stop, config.control_loop().period_ns);
        stop_drive(drive_thread, &DRIVE_STOP);
        return code;
    }
    let outcome = run::run(&mut ports, &plan, &mut checker, stop);
    let drive = stop_drive(drive_thread, &DRIVE_STOP);

    let report = Report {
        pattern: cli.pattern.name().to_owned(),
        config: cli.config.display().to_string(),
        command_service: names.command.clone(),
        setpoint_service: names.setpoint.clone(),
        rate_hz: cli.rate_hz,
        duration_s: outcome.duration_s,
        publish_deadlines_skipped: outcome.deadlines_skipped,
        paused_commands: outcome.paused_commands,
        port_errors: outcome.port_errors,
        interrupted: outcome.interrupted,
        check: checker.report(),
        loop_status: outcome.loop_status.as_ref().map(LoopStatusReport::from),
        drive,
    };
    print_report(cli, &report, Report::to_text)?;
    Ok(0)
}

/// The velocity pattern of `twist`, `spin` or `jog` (`None` for the pose patterns).
fn velocity_motion(cmd: &PatternCmd, config: &Config) -> Option<velocity::Motion> {
    Some(match *cmd {
        PatternCmd::Twist { side, speed, rest } => velocity::Motion::Square { side, speed, rest },
        PatternCmd::Spin { axis, rate, reverse } => {
            let a = nalgebra::Vector3::from(axis.0).normalize();
            velocity::Motion::Spin { axis: a.into(), rate: rate.to_radians(), reverse }
        }
        PatternCmd::Jog { joint, velocity, reverse } => {
            let joint = joint - 1;
            let velocity =
                if config.manipulator().is_prismatic(joint) { velocity } else { velocity.to_radians() };
            velocity::Motion::Jog { joint, velocity, reverse }
        }
        PatternCmd::Push { linear, angular, tool } => velocity::Motion::Push {
            linear: linear.0,
            angular: angular.0.map(f64::to_radians),
            frame: if tool {
                messages::TwistCommand::FRAME_TOOL
            } else {
                messages::TwistCommand::FRAME_WORLD
            },
        },
        PatternCmd::Wander { seed, reach, turn } => velocity::Motion::Wander {
            seed: seed.unwrap_or_else(|| messages::clock::monotonic_now_ns() ^ u64::from(std::process::id())),
            reach,
            turn: turn.to_radians(),
        },
        _ => return None,
    })
}

/// A controller's ports for one command kind; a busy command topic is [`SetupError::Busy`].
fn open_kind(io: &PortConfig, kind: messages::CommandKind) -> anyhow::Result<ControllerPorts> {
    match ControllerPorts::open_kind(io, kind) {
        Ok(p) => Ok(p),
        Err(OpenError::CommandTopicBusy { service, holder_pid }) => {
            Err(SetupError::Busy { service, holder_pid }.into())
        }
        Err(e) => Err(e).context("opening the iceoryx2 ports"),
    }
}

/// Waits up to `--wait` for the daemon's first setpoint on the first of `ports` (connecting all
/// of them meanwhile); the setpoints read are dropped.
fn wait_for_answer(
    cli: &Cli,
    ports: &mut [ControllerPorts],
    names: &ServiceNames,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let deadline = messages::clock::monotonic_now_ns() + (cli.wait * 1e9) as u64;
    let mut answered = false;
    while !answered {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            anyhow::bail!("interrupted while waiting for the daemon's first setpoint");
        }
        let _ = ports[0].receive_setpoints(|_| answered = true);
        if !answered && messages::clock::monotonic_now_ns() >= deadline {
            return Err(SetupError::NoSetpoints {
                service: names.setpoint.clone(),
                wait_s: cli.wait,
                iceoryx_prefix: cli.iceoryx_prefix.clone(),
            }
            .into());
        }
        for p in ports.iter() {
            p.update_connections();
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    Ok(())
}

/// `twist`, `spin`, `jog`: open the kind's publisher, wait for the daemon, run, report.
fn run_velocity(
    cli: &Cli,
    motion: velocity::Motion,
    config: &Config,
    io: &PortConfig,
    names: &ServiceNames,
    stop: &AtomicBool,
) -> anyhow::Result<u8> {
    let kind = match motion {
        velocity::Motion::Jog { .. } => messages::CommandKind::Jog,
        _ => messages::CommandKind::Twist,
    };
    let mut ports = [open_kind(io, kind)?];
    wait_for_answer(cli, &mut ports, names, stop)?;
    let [mut ports] = ports;
    if !cli.quiet {
        eprintln!(
            "duj-client: dujd answers on {}; running {} for {} s at {} Hz",
            names.setpoint,
            motion.name(),
            cli.duration,
            cli.rate_hz
        );
    }
    if let velocity::Motion::Wander { seed, .. } = motion {
        // Printed whatever --quiet says: the one thing needed to replay a failure.
        eprintln!("duj-client: wander seed {seed} (replay with --seed {seed})");
    }
    let plan = velocity::VelocityPlan {
        motion,
        rate_hz: cli.rate_hz,
        duration_s: cli.duration,
        spoils: cli.spoil.clone(),
    };
    let report = velocity::run(&mut ports, &plan, config, stop);
    print_report(cli, &report, velocity::VelocityReport::to_text)?;
    Ok(0)
}

/// `alternate`: open the three kinds' publishers, wait for the daemon, run, report.
fn run_alternate(
    cli: &Cli,
    phase_s: f64,
    config: &Config,
    io: &PortConfig,
    names: &ServiceNames,
    stop: &AtomicBool,
) -> anyhow::Result<u8> {
    use messages::CommandKind;
    let open = |kind: CommandKind| {
        open_kind(
            &PortConfig { node_name: format!("{}_{}", io.node_name, kind.as_str()), ..io.clone() },
            kind,
        )
    };
    let mut ports = [open(CommandKind::Pose)?, open(CommandKind::Twist)?, open(CommandKind::Jog)?];
    wait_for_answer(cli, &mut ports, names, stop)?;
    if !cli.quiet {
        eprintln!(
            "duj-client: dujd answers on {}; running alternate for {} s at {} Hz",
            names.setpoint, cli.duration, cli.rate_hz
        );
    }
    let plan = alternate::AlternatePlan { rate_hz: cli.rate_hz, duration_s: cli.duration, phase_s };
    let report = alternate::run(&mut ports, &plan, config, stop);
    print_report(cli, &report, alternate::AlternateReport::to_text)?;
    Ok(0)
}

/// Prints a run's final report on stdout: one JSON object with `--json`, else its `text`.
fn print_report<R: serde::Serialize>(cli: &Cli, report: &R, text: fn(&R) -> String) -> anyhow::Result<()> {
    if cli.json {
        println!("{}", serde_json::to_string(report).context("serialising the report")?);
    } else {
        print!("{}", text(report));
    }
    Ok(())
}

/// Stops the simulated drive's thread, if one runs, and returns what it did.
fn stop_drive(
    thread: Option<std::thread::JoinHandle<drive::DriveStats>>,
    stop: &AtomicBool,
) -> Option<drive::DriveStats> {
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    thread.and_then(|t| t.join().ok())
}

/// `soak`: the replay with restart following, memory and loop-status watching, and criteria.
#[allow(clippy::too_many_arguments)]
fn run_soak(
    cli: &Cli,
    args: &cli::SoakArgs,
    plan: &run::Plan,
    names: &ServiceNames,
    mut ports: ControllerPorts,
    mut checker: SetpointChecker,
    stop: &AtomicBool,
    period_ns: u64,
) -> anyhow::Result<u8> {
    let trajectory_duration_s = match &plan.pattern {
        Pattern::Replay(t) => t.duration_s(),
        _ => 0.0,
    };
    let soak_plan = soak::SoakPlan {
        plan: plan.clone(),
        args: args.clone(),
        trajectory_duration_s,
        progress: soak::Progress::detect(cli.quiet),
    };
    let outcome = soak::run(&mut ports, &soak_plan, &mut checker, stop, period_ns);
    let base = Report {
        pattern: "soak".to_owned(),
        config: cli.config.display().to_string(),
        command_service: names.command.clone(),
        setpoint_service: names.setpoint.clone(),
        rate_hz: cli.rate_hz,
        duration_s: outcome.run.duration_s,
        publish_deadlines_skipped: outcome.run.deadlines_skipped,
        paused_commands: 0,
        port_errors: outcome.run.port_errors,
        interrupted: outcome.run.interrupted,
        check: checker.report(),
        loop_status: None,
        drive: None,
    };
    let report = soak::SoakReport::new(base, &soak_plan, &outcome);
    print_report(cli, &report, soak::SoakReport::to_text)?;
    Ok(if report.passed { 0 } else { EXIT_CRITERION_FAILED })
}
