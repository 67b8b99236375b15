//! The command line: global options, the three patterns as subcommands, and the fault-injection
//! and pause options the end-to-end tests use.
//!
//! Everything here is parsed and checked before any iceoryx2 port is opened, so a typo fails
//! with clap's usage message (exit code 2) and never touches shared memory.

use std::fmt;
use std::ops::Range;
use std::path::PathBuf;
use std::str::FromStr;

use clap::{Parser, Subcommand};

/// `duj-client`: an example controller for dujd.
#[derive(Debug, Parser)]
#[command(
    name = "duj-client",
    version,
    about = "Example controller for dujd: publishes pose commands at a fixed rate and checks every \
             joint setpoint that comes back (FK error, lost setpoints, latency, joint steps)",
    after_help = "Exit codes: 0 run completed (soak: and every criterion passed); 1 setup failure; \
                  2 usage error; 3 another controller already publishes on the command topic; \
                  4 no setpoints received (is dujd running?); 5 soak: a criterion failed"
)]
pub struct Cli {
    /// The daemon's configuration file: manipulator name, kinematics, motion limits, period
    /// and service prefix are read from it (use the file `dujd run` was given).
    #[arg(long, global = true, default_value = "config/articulated-fts.toml", value_name = "FILE")]
    pub config: PathBuf,
    /// Service prefix (default: `io.service-prefix` of the config).
    #[arg(long, global = true, value_name = "P")]
    pub service_prefix: Option<String>,
    /// iceoryx2 prefix (`global.prefix`): must equal the daemon's `--iceoryx-prefix`.
    #[arg(long, global = true, value_name = "X")]
    pub iceoryx_prefix: Option<String>,
    /// Command publishing rate, Hz.
    #[arg(long, global = true, default_value_t = 1000.0, value_name = "HZ")]
    pub rate_hz: f64,
    /// How long to run the pattern (counted from the first setpoint received): seconds, or with
    /// units, e.g. `90s`, `30m`, `4h`, `1h30m`.
    #[arg(long, global = true, default_value_t = 10.0, value_name = "DURATION", value_parser = parse_duration_s)]
    pub duration: f64,
    /// How long to wait for the daemon's first setpoint before giving up (seconds, or `30s`, ...).
    #[arg(long, global = true, default_value_t = 5.0, value_name = "DURATION", value_parser = parse_duration_s)]
    pub wait: f64,
    /// Print the final report as one JSON object on stdout (live lines still go to stderr).
    #[arg(long, global = true)]
    pub json: bool,
    /// No live lines on stderr.
    #[arg(long, global = true)]
    pub quiet: bool,
    /// Send bad commands: `KIND-at=SEQ` (one command) or `KIND-at=FIRST..END` (END exclusive).
    /// KIND: nan, infinity, zero-quaternion, unnormalised-quaternion, out-of-reach. Repeatable.
    #[arg(long = "inject", global = true, value_name = "FAULT")]
    pub inject: Vec<Injection>,
    /// `twist`, `spin`, `jog`, `push`: send hostile commands, `KIND-at=SEQ` or `KIND-at=FIRST..END`.
    /// KIND: nan, infinity, huge (1e6 m/s or per joint: limited, not refused), frame (an
    /// unknown frame; for a jog, an unknown mask). Repeatable.
    #[arg(long = "spoil", global = true, value_name = "FAULT")]
    pub spoil: Vec<VelocitySpoil>,
    /// Stop publishing this many seconds into the run (see --pause-for).
    #[arg(long, global = true, requires = "pause_for", value_name = "SECONDS", value_parser = parse_duration_s)]
    pub pause_after: Option<f64>,
    /// How long the pause lasts, s; longer than the daemon's stale timeout makes it stop the arm
    /// (`holding-stale`).
    #[arg(long, global = true, requires = "pause_after", value_name = "SECONDS", value_parser = parse_duration_s)]
    pub pause_for: Option<f64>,
    /// Run the client's loop thread with SCHED_FIFO at this priority (1..99; needs root or
    /// CAP_SYS_NICE). Keeps a loaded machine from delaying the client's drains past the
    /// setpoint buffer's 256 ticks. Refused: a warning, and the run goes on at normal priority.
    #[arg(long, global = true, value_name = "PRIO")]
    pub fifo_priority: Option<i32>,
    /// Also play the robot: a simulated drive on its own thread publishes the joint state a
    /// daemon with `loop.start-from = "state"` starts from and watches (see `drive`).
    #[arg(long, global = true)]
    pub simulate_drive: bool,
    /// The simulated drive's lag: a setpoint shows in the joint state this long after it was
    /// published, ms.
    #[arg(long, global = true, default_value_t = 2.0, value_name = "MS")]
    pub drive_lag_ms: f64,
    /// The simulated drive's posture before the first setpoint: six values, degrees for revolute
    /// joints and metres for prismatic ones as in the config (default: the config's `loop.home`).
    #[arg(
        long,
        global = true,
        value_name = "Q1,..,Q6",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub drive_start: Option<Vec<f64>>,
    /// Work on the remote copies (`PREFIX/NAME/remote/*`) instead of the local services: for a
    /// controller or monitor on another host, whose iceoryx2 domain a Zenoh tunnel connects to
    /// the daemon's (the daemon needs `[remote]` enabled, and `accept-commands` to follow).
    #[arg(long, global = true)]
    pub remote: bool,
    /// The motion to command.
    #[command(subcommand)]
    pub pattern: PatternCmd,
}

/// The motion patterns.
#[derive(Debug, Clone, Subcommand)]
pub enum PatternCmd {
    /// Hold the paper's Eq. 16 pose (its rotation orthonormalised to a unit quaternion).
    Hold,
    /// A horizontal circle around the Eq. 16 position at the Eq. 16 orientation.
    Circle {
        /// Radius, m (reached over the first quarter period).
        #[arg(long, default_value_t = 0.1, value_name = "M")]
        radius: f64,
        /// Time for one revolution, s.
        #[arg(long, default_value_t = 4.0, value_name = "SECONDS")]
        period: f64,
    },
    /// A straight line, back and forth, from the Eq. 16 position to a point near the articulated
    /// arm's shoulder singularity ({F} on the θ1 axis), at the Eq. 16 orientation.
    Line {
        /// Start of the line, m, `X,Y,Z`.
        #[arg(long, default_value = "0.6,0.3,0.6", value_name = "X,Y,Z")]
        from: Position,
        /// End of the line, m, `X,Y,Z`.
        #[arg(long, default_value = "-0.003,0.037,0.7", value_name = "X,Y,Z")]
        to: Position,
        /// Time to travel the line one way (cosine speed profile), s.
        #[arg(long, default_value_t = 3.0, value_name = "SECONDS")]
        travel: f64,
        /// Time to rest at each end, s.
        #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
        dwell: f64,
    },
    /// Replay a trajectory file (CSV `t_s,x,y,z,qx,qy,qz,qw`, such as `config/trajectories/*.csv`,
    /// or one from `dujd make-trajectory`), looping past its end.
    Replay {
        /// The trajectory file.
        #[arg(value_name = "FILE")]
        file: PathBuf,
    },
    /// A jump stream: every --every-ms a new random reachable pose (forward kinematics of random
    /// joints inside the config's limits, θ5 and θ6 within ±80°, away from |det J| below the
    /// damping threshold), so the daemon keeps moving toward far targets within its motion limits.
    /// The seed is printed; give it back with --seed to replay the same stream.
    Jump {
        /// Time between two targets, ms.
        #[arg(long, default_value_t = 50.0, value_name = "MS")]
        every_ms: f64,
        /// Seed of the target stream (default: from the clock; printed at the start).
        #[arg(long, value_name = "S")]
        seed: Option<u64>,
    },
    /// A square in the tool frame's x-z plane, as `TwistCommand`s (tool frame): each side at
    /// --speed, a rest at each corner, once (zero twists after it, until --duration). Reports the tool's orientation drift, the drift off the
    /// plane and how far the square is from closing.
    Twist {
        /// Side, m.
        #[arg(long, default_value_t = 0.05, value_name = "M")]
        side: f64,
        /// Speed along a side, m/s.
        #[arg(long, default_value_t = 0.05, value_name = "M_S")]
        speed: f64,
        /// Rest at each corner, s.
        #[arg(long, default_value_t = 0.5, value_name = "SECONDS")]
        rest: f64,
    },
    /// A pure rotation about a tool axis, as `TwistCommand`s (tool frame), reversed every
    /// --reverse seconds. Reports how far the tool point moved (it should not).
    Spin {
        /// The axis in the tool frame, `X,Y,Z` (normalised).
        #[arg(long, default_value = "0,0,1", value_name = "X,Y,Z")]
        axis: Position,
        /// Angular speed, deg/s.
        #[arg(long, default_value_t = 17.0, value_name = "DEG_S")]
        rate: f64,
        /// Reverse the rotation every this many seconds.
        #[arg(long, default_value_t = 2.0, value_name = "SECONDS")]
        reverse: f64,
    },
    /// One joint back and forth, as `JointJogCommand`s. Reports how far the other joints moved
    /// (they should not).
    Jog {
        /// The joint, 1..6.
        #[arg(long, default_value_t = 1, value_name = "N")]
        joint: usize,
        /// Its velocity, deg/s for a revolute joint, m/s for a prismatic one.
        #[arg(long, default_value_t = 10.0, value_name = "V", allow_negative_numbers = true)]
        velocity: f64,
        /// Reverse every this many seconds.
        #[arg(long, default_value_t = 2.0, value_name = "SECONDS")]
        reverse: f64,
    },
    /// One constant twist for the whole run, as `TwistCommand`s (world frame unless --tool): to
    /// drive into the fence, a singularity or a joint limit and watch the guards. Reports the
    /// statuses and each setpoint's smallest clearance less its margin (fence, links).
    Push {
        /// The tool point's velocity, m/s, `X,Y,Z`.
        #[arg(long, default_value = "0,0,0", value_name = "X,Y,Z", allow_hyphen_values = true)]
        linear: Position,
        /// The angular velocity, deg/s, `X,Y,Z`.
        #[arg(long, default_value = "0,0,0", value_name = "X,Y,Z", allow_hyphen_values = true)]
        angular: Position,
        /// In the tool frame's axes (default: the world's).
        #[arg(long)]
        tool: bool,
    },
    /// A random twist for the whole run, as `TwistCommand`s (world frame): on each axis a sum of
    /// random sinusoids (periods 1.5-12 s), so the tool wanders within about ±--reach of its
    /// start, now slow, now faster than the daemon's limits, into the guards and out again.
    /// Reports each setpoint's smallest clearance to the fence and between the links beside
    /// their margins, and the stream against the limits. The seed is printed; give it back with
    /// --seed to replay the same twists.
    Wander {
        /// Seed of the twists (default: from the clock; printed at the start).
        #[arg(long, value_name = "S")]
        seed: Option<u64>,
        /// Half the excursion of the tool point on each axis, m.
        #[arg(long, default_value_t = 0.15, value_name = "M")]
        reach: f64,
        /// Half the turn of the tool about each axis, deg.
        #[arg(long, default_value_t = 25.0, value_name = "DEG")]
        turn: f64,
    },
    /// All three command kinds interleaved at --rate-hz, one command per period in turn (a pose
    /// holding where the arm is, a twist circling slowly, a jog of joint 1), each kind going
    /// silent for one --phase in turn: the daemon must follow one kind at a time by its switch
    /// rule. Reports each kind's commands, how many of them the setpoints answered and how many
    /// were refused (sent while another kind was followed), every change of the kind followed
    /// and whether it kept the rule (the kind left stale, the arm at rest), and the stream
    /// against the limits.
    Alternate {
        /// How long each kind stays silent in turn, s (longer than the stale timeout).
        #[arg(long, default_value_t = 2.0, value_name = "SECONDS")]
        phase: f64,
    },
    /// Soak test: replay a trajectory (looping) for a long time, check every setpoint, the
    /// daemon's loop status and its memory, survive daemon restarts, and exit with 5 if any
    /// criterion given (`--max-lost`, `--max-fk-error`, ...) fails.
    Soak(SoakArgs),
    /// Play the robot only, no commands: publish the joint state (the start posture, then each
    /// setpoint received, --drive-lag-ms later) every period for --duration, across daemon
    /// restarts. For a daemon with `loop.start-from = "state"`.
    Drive,
    /// Watch one or more arms without commanding them: one line per arm per second (setpoint
    /// rate, setpoints lost, deadline misses, status, det J) from their setpoints and
    /// `LoopStatus`, for --duration. Publishes nothing, so it never takes a controller's slot.
    /// With --remote, across a tunnel.
    Monitor {
        /// A manipulator name to watch (repeatable; default: the config's `name`).
        #[arg(long = "arm", value_name = "NAME", conflicts_with = "discover")]
        arms: Vec<String>,
        /// Watch every arm whose status service is under the service prefix (with --remote: whose
        /// remote copies a tunnel brings), found by listing the iceoryx2 services once a second:
        /// arms that appear later join. Exit 1 if none was found within --duration.
        #[arg(long)]
        discover: bool,
    },
}

/// The options of `soak`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct SoakArgs {
    /// The trajectory file, replayed looping past its end: CSV `t_s,x,y,z,qx,qy,qz,qw`, or an
    /// MCAP file with `geometry_msgs/msg/PoseStamped` messages (a rosbag2 recording, dujd's
    /// flight recording), played with their recorded timing (the poses in the arm's base frame).
    #[arg(long, value_name = "FILE")]
    pub trajectory: PathBuf,
    /// The `PoseStamped` topic of an MCAP trajectory (needed only when it has several).
    #[arg(long, value_name = "TOPIC")]
    pub pose_topic: Option<String>,
    /// Fail if more setpoints than this are lost (sequence gaps; restart gaps excluded).
    #[arg(long, value_name = "N")]
    pub max_lost: Option<u64>,
    /// Fail if the largest FK position error of a tracking setpoint exceeds this, m.
    #[arg(long, value_name = "M")]
    pub max_fk_error: Option<f64>,
    /// Fail if more consecutive setpoint pairs than this step a joint past velocity limit × period.
    #[arg(long, value_name = "N")]
    pub max_step_violations: Option<u64>,
    /// Fail if the daemon reports more deadline misses than this (LoopStatus, summed over restarts).
    #[arg(long, value_name = "N")]
    pub max_misses: Option<u64>,
    /// Fail if the daemon's resident memory (VmRSS) grows by more than this many kB from its
    /// baseline (the first sample after --rss-warmup) to the last sample; per daemon process.
    #[arg(long, value_name = "KB")]
    pub max_rss_growth_kb: Option<u64>,
    /// How long after a daemon process is first seen its RSS baseline is taken: a starting
    /// daemon fills its rings and pools over its first seconds.
    #[arg(long, default_value_t = 10.0, value_name = "DURATION", value_parser = parse_duration_s)]
    pub rss_warmup: f64,
    /// Fail if fewer setpoints than this are received.
    #[arg(long, value_name = "N")]
    pub min_setpoints: Option<u64>,
    /// Fail if the daemon restarts more often than this.
    #[arg(long, value_name = "N")]
    pub max_restarts: Option<u64>,
    /// Read the daemon's memory from this pid instead of the setpoint publisher's pid that
    /// iceoryx2 reports (which follows a restarted daemon).
    #[arg(long, value_name = "PID")]
    pub daemon_pid: Option<i32>,
}

impl PatternCmd {
    /// The subcommand's name.
    pub fn name(&self) -> &'static str {
        match self {
            PatternCmd::Hold => "hold",
            PatternCmd::Circle { .. } => "circle",
            PatternCmd::Line { .. } => "line",
            PatternCmd::Replay { .. } => "replay",
            PatternCmd::Jump { .. } => "jump",
            PatternCmd::Soak(_) => "soak",
            PatternCmd::Drive => "drive",
            PatternCmd::Monitor { .. } => "monitor",
            PatternCmd::Twist { .. } => "twist",
            PatternCmd::Spin { .. } => "spin",
            PatternCmd::Jog { .. } => "jog",
            PatternCmd::Push { .. } => "push",
            PatternCmd::Wander { .. } => "wander",
            PatternCmd::Alternate { .. } => "alternate",
        }
    }
}

/// Parses a duration in seconds: a plain number (`2.5`), or a duration in jiff's "friendly"
/// format: numbers with units `ms`, `s`, `m`, `h`, `d`, summed (`90s`, `30m`, `4h`, `1h30m`,
/// `1.5h`, `2 days`), a day being 24 hours. Negative durations are refused. A plain number is
/// passed through unchecked (`nan` included): [`validate`] names the option that is out of
/// range.
pub fn parse_duration_s(s: &str) -> Result<f64, String> {
    let text = s.trim();
    if let Ok(v) = text.parse::<f64>() {
        return Ok(v);
    }
    let expected = "expected seconds or a duration such as 90s, 30m, 4h or 1h30m";
    let span: jiff::Span = text.parse().map_err(|e: jiff::Error| format!("{s:?}: {expected} ({e})"))?;
    let d = span
        .to_duration(jiff::SpanRelativeTo::days_are_24_hours())
        .map_err(|e| format!("{s:?}: {expected} ({e})"))?;
    if d.is_negative() {
        return Err(format!("{s:?}: a duration must not be negative"));
    }
    Ok(d.as_secs_f64())
}

/// A position `X,Y,Z` in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position(pub [f64; 3]);

impl FromStr for Position {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.len() != 3 {
            return Err(format!("{s:?}: expected three numbers X,Y,Z (metres)"));
        }
        let mut p = [0.0; 3];
        for (v, part) in p.iter_mut().zip(&parts) {
            *v = part.parse::<f64>().map_err(|e| format!("{part:?} in {s:?}: {e}"))?;
            if !v.is_finite() {
                return Err(format!("{part:?} in {s:?} is not a finite number"));
            }
        }
        Ok(Position(p))
    }
}

/// What is wrong with an injected command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// `position_m[0]` is NaN.
    Nan,
    /// `position_m[1]` is +∞.
    Infinity,
    /// The quaternion is `[0, 0, 0, 0]`.
    ZeroQuaternion,
    /// The quaternion is scaled to norm 1.5.
    UnnormalisedQuaternion,
    /// The position is 3 m out along every axis: beyond any shipped arm's reach.
    OutOfReach,
}

impl FaultKind {
    /// Every kind, in the order of the docs.
    pub const ALL: [FaultKind; 5] = [
        FaultKind::Nan,
        FaultKind::Infinity,
        FaultKind::ZeroQuaternion,
        FaultKind::UnnormalisedQuaternion,
        FaultKind::OutOfReach,
    ];

    /// The name used on the command line and in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::Nan => "nan",
            FaultKind::Infinity => "infinity",
            FaultKind::ZeroQuaternion => "zero-quaternion",
            FaultKind::UnnormalisedQuaternion => "unnormalised-quaternion",
            FaultKind::OutOfReach => "out-of-reach",
        }
    }

    /// Spoils a good command's pose in this kind's way.
    pub fn apply(self, position: &mut [f64; 3], quaternion: &mut [f64; 4]) {
        match self {
            FaultKind::Nan => position[0] = f64::NAN,
            FaultKind::Infinity => position[1] = f64::INFINITY,
            FaultKind::ZeroQuaternion => *quaternion = [0.0; 4],
            FaultKind::UnnormalisedQuaternion => quaternion.iter_mut().for_each(|q| *q *= 1.5),
            FaultKind::OutOfReach => *position = [3.0, 3.0, 3.0],
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `--inject KIND-at=SEQ` or `KIND-at=FIRST..END`: the commands with these sequence numbers
/// are spoiled.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Injection {
    /// What is wrong with them.
    pub kind: FaultKind,
    /// Their sequence numbers (the first command is 1), end exclusive, never empty.
    pub seqs: Range<u64>,
}

/// Parses `KIND-at=SEQ` or `KIND-at=FIRST..END` (END exclusive, the first command 1), KIND
/// one of `names`: its index and the range.
fn parse_at(s: &str, names: &[&str]) -> Result<(usize, Range<u64>), String> {
    let kinds = || names.join(", ");
    let (name, at) = s.split_once("-at=").ok_or_else(|| {
        format!("{s:?}: expected KIND-at=SEQ or KIND-at=FIRST..END, KIND one of {}", kinds())
    })?;
    let kind = names
        .iter()
        .position(|k| *k == name)
        .ok_or_else(|| format!("{name:?}: unknown fault; one of {}", kinds()))?;
    let seq =
        |v: &str| v.trim().parse::<u64>().map_err(|e| format!("{v:?} in {s:?}: not a sequence number ({e})"));
    let seqs = match at.split_once("..") {
        Some((first, end)) => seq(first)?..seq(end)?,
        None => {
            let n = seq(at)?;
            n..n.saturating_add(1)
        }
    };
    if seqs.start == 0 || seqs.is_empty() {
        return Err(format!("{s:?}: the range is empty or starts at 0 (the first command is 1)"));
    }
    Ok((kind, seqs))
}

impl FromStr for Injection {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (kind, seqs) = parse_at(s, &FaultKind::ALL.map(FaultKind::as_str))?;
        Ok(Injection { kind: FaultKind::ALL[kind], seqs })
    }
}

/// What is wrong with a spoiled twist or jog (`--spoil`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VelocityFault {
    /// A NaN velocity.
    Nan,
    /// An infinite velocity.
    Infinity,
    /// 1e6 m/s (a jog: 1e6 per joint): well-formed, limited by the daemon, not refused.
    Huge,
    /// An unknown frame (a jog: an unknown mask).
    Frame,
}

impl VelocityFault {
    /// Every kind, as named on the command line.
    pub const ALL: [(VelocityFault, &'static str); 4] = [
        (VelocityFault::Nan, "nan"),
        (VelocityFault::Infinity, "infinity"),
        (VelocityFault::Huge, "huge"),
        (VelocityFault::Frame, "frame"),
    ];
}

/// `--spoil KIND-at=SEQ` or `KIND-at=FIRST..END`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VelocitySpoil {
    /// What is wrong with them.
    pub kind: VelocityFault,
    /// Their sequence numbers, end exclusive, never empty.
    pub seqs: Range<u64>,
}

impl FromStr for VelocitySpoil {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (kind, seqs) = parse_at(s, &VelocityFault::ALL.map(|(_, n)| n))?;
        Ok(VelocitySpoil { kind: VelocityFault::ALL[kind].0, seqs })
    }
}

/// Checks the numeric options clap cannot check on its own.
pub fn validate(cli: &Cli) -> Result<(), String> {
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(format!("{name} = {v} must be finite and > 0"))
        }
    };
    positive("--rate-hz", cli.rate_hz)?;
    if cli.rate_hz > 20_000.0 {
        return Err(format!("--rate-hz = {} must be at most 20000", cli.rate_hz));
    }
    positive("--duration", cli.duration)?;
    positive("--wait", cli.wait)?;
    if let (Some(after), Some(len)) = (cli.pause_after, cli.pause_for) {
        if !(after.is_finite() && after >= 0.0) {
            return Err(format!("--pause-after = {after} must be finite and >= 0"));
        }
        positive("--pause-for", len)?;
    }
    if let Some(p) = cli.fifo_priority {
        if !(1..=99).contains(&p) {
            return Err(format!("--fifo-priority = {p} must be a SCHED_FIFO priority between 1 and 99"));
        }
    }
    if !(cli.drive_lag_ms.is_finite() && cli.drive_lag_ms >= 0.0 && cli.drive_lag_ms <= 1000.0) {
        return Err(format!("--drive-lag-ms = {} must be between 0 and 1000", cli.drive_lag_ms));
    }
    if let Some(q) = &cli.drive_start {
        if q.len() != 6 || !q.iter().all(|v| v.is_finite()) {
            return Err("--drive-start takes six finite numbers".into());
        }
    }
    if cli.remote && (cli.simulate_drive || matches!(cli.pattern, PatternCmd::Drive)) {
        return Err(
            "a drive never works through a tunnel: --remote takes neither drive nor --simulate-drive".into(),
        );
    }
    let velocity = matches!(
        cli.pattern,
        PatternCmd::Twist { .. }
            | PatternCmd::Spin { .. }
            | PatternCmd::Jog { .. }
            | PatternCmd::Wander { .. }
            | PatternCmd::Alternate { .. }
    );
    if !cli.spoil.is_empty() && !velocity {
        return Err("--spoil is for twist, spin, jog, push and wander (poses take --inject)".into());
    }
    if velocity && (!cli.inject.is_empty() || cli.pause_after.is_some() || cli.remote || cli.simulate_drive) {
        return Err(
            "twist, spin, jog, push, wander and alternate take neither --inject, --pause-after, --remote nor --simulate-drive"
                .into(),
        );
    }
    match &cli.pattern {
        PatternCmd::Hold | PatternCmd::Replay { .. } | PatternCmd::Monitor { .. } => Ok(()),
        PatternCmd::Twist { side, speed, rest } => {
            positive("twist --side", *side)?;
            positive("twist --speed", *speed)?;
            if !(rest.is_finite() && *rest >= 0.0) {
                return Err(format!("twist --rest = {rest} must be finite and >= 0"));
            }
            Ok(())
        }
        PatternCmd::Spin { axis, rate, reverse } => {
            if axis.0.iter().all(|a| *a == 0.0) {
                return Err("spin --axis is zero".into());
            }
            positive("spin --rate", *rate)?;
            positive("spin --reverse", *reverse)
        }
        PatternCmd::Push { .. } => Ok(()),
        PatternCmd::Wander { reach, turn, .. } => {
            positive("wander --reach", *reach)?;
            positive("wander --turn", *turn)
        }
        PatternCmd::Alternate { phase } => positive("alternate --phase", *phase),
        PatternCmd::Jog { joint, velocity, reverse } => {
            if !(1..=6).contains(joint) {
                return Err(format!("jog --joint = {joint} must be 1..6"));
            }
            if !velocity.is_finite() {
                return Err(format!("jog --velocity = {velocity} must be finite"));
            }
            positive("jog --reverse", *reverse)
        }
        PatternCmd::Drive => {
            if cli.simulate_drive {
                return Err("drive is the simulated drive already; --simulate-drive adds a second".into());
            }
            Ok(())
        }
        PatternCmd::Soak(soak) => {
            if !cli.inject.is_empty() || cli.pause_after.is_some() {
                return Err("soak takes neither --inject nor --pause-after/--pause-for".into());
            }
            if let Some(m) = soak.max_fk_error {
                positive("soak --max-fk-error", m)?;
            }
            if !(soak.rss_warmup.is_finite() && soak.rss_warmup >= 0.0) {
                return Err(format!("soak --rss-warmup = {} must be finite and >= 0", soak.rss_warmup));
            }
            Ok(())
        }
        PatternCmd::Jump { every_ms, .. } => positive("jump --every-ms", *every_ms),
        PatternCmd::Circle { radius, period } => {
            positive("circle --radius", *radius)?;
            positive("circle --period", *period)
        }
        PatternCmd::Line { from, to, travel, dwell } => {
            if from == to {
                return Err("line --from and --to are the same point".into());
            }
            positive("line --travel", *travel)?;
            if !(dwell.is_finite() && *dwell >= 0.0) {
                return Err(format!("line --dwell = {dwell} must be finite and >= 0"));
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_single_injection_covers_one_sequence_number() {
        let i: Injection = "nan-at=42".parse().unwrap();
        assert_eq!(i, Injection { kind: FaultKind::Nan, seqs: 42..43 });
    }

    #[test]
    fn an_injection_range_excludes_its_end() {
        let i: Injection = "zero-quaternion-at=100..150".parse().unwrap();
        assert_eq!(i.kind, FaultKind::ZeroQuaternion);
        assert_eq!(i.seqs, 100..150);
    }

    #[test]
    fn unknown_faults_and_empty_ranges_are_refused_with_the_list_of_kinds() {
        let err = "banana-at=3".parse::<Injection>().unwrap_err();
        assert!(err.contains("out-of-reach"), "{err}");
        assert!("nan-at=5..5".parse::<Injection>().is_err());
        assert!("nan-at=0".parse::<Injection>().is_err());
        assert!("nan=5".parse::<Injection>().is_err());
    }

    #[test]
    fn every_fault_spoils_a_good_pose() {
        for kind in FaultKind::ALL {
            let (mut p, mut q) = ([0.6, 0.3, 0.6], [0.0, 0.0, 0.0, 1.0]);
            kind.apply(&mut p, &mut q);
            let finite = p.iter().chain(&q).all(|v| v.is_finite());
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            let far = p.iter().map(|v| v * v).sum::<f64>().sqrt() > 3.0;
            assert!(!finite || (norm - 1.0).abs() > 0.1 || far, "{kind} left the pose good");
        }
    }

    #[test]
    fn positions_need_three_finite_numbers() {
        assert_eq!("0.1, -0.2,0.3".parse::<Position>().unwrap(), Position([0.1, -0.2, 0.3]));
        assert!("0.1,0.2".parse::<Position>().is_err());
        assert!("0.1,nan,0.2".parse::<Position>().is_err());
    }

    #[test]
    fn global_options_are_accepted_after_the_pattern() {
        let cli = Cli::try_parse_from([
            "duj-client",
            "circle",
            "--radius",
            "0.05",
            "--duration",
            "2",
            "--json",
            "--inject",
            "nan-at=10",
        ])
        .unwrap();
        assert!(cli.json);
        assert_eq!(cli.duration, 2.0);
        assert_eq!(cli.inject.len(), 1);
        assert!(matches!(cli.pattern, PatternCmd::Circle { radius, .. } if radius == 0.05));
        assert!(validate(&cli).is_ok());
    }

    #[test]
    fn a_pause_needs_both_its_options() {
        assert!(Cli::try_parse_from(["duj-client", "hold", "--pause-after", "1"]).is_err());
        let cli =
            Cli::try_parse_from(["duj-client", "hold", "--pause-after", "1", "--pause-for", "0.5"]).unwrap();
        assert!(validate(&cli).is_ok());
    }

    #[test]
    fn durations_take_seconds_or_units() {
        assert_eq!(parse_duration_s("2.5"), Ok(2.5));
        assert_eq!(parse_duration_s("90s"), Ok(90.0));
        assert_eq!(parse_duration_s("30m"), Ok(1800.0));
        assert_eq!(parse_duration_s("4h"), Ok(14_400.0));
        assert_eq!(parse_duration_s("1h30m"), Ok(5400.0));
        assert_eq!(parse_duration_s("1.5h"), Ok(5400.0));
        assert_eq!(parse_duration_s("250ms"), Ok(0.25));
        assert_eq!(parse_duration_s(" 2d "), Ok(172_800.0));
        assert_eq!(parse_duration_s("2 days"), Ok(172_800.0));
        for bad in ["", "h", "4x", "-3m", "1h-2m", "m30", "1h 1h"] {
            assert!(parse_duration_s(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn soak_takes_its_trajectory_criteria_and_a_duration_with_units() {
        let cli = Cli::try_parse_from([
            "duj-client",
            "soak",
            "--trajectory",
            "config/trajectories/tour-articulated-fts.csv",
            "--duration",
            "4h",
            "--max-lost",
            "0",
            "--max-fk-error",
            "1e-4",
            "--max-rss-growth-kb",
            "512",
            "--json",
        ])
        .unwrap();
        assert_eq!(cli.duration, 14_400.0);
        let PatternCmd::Soak(soak) = &cli.pattern else { panic!("not soak: {:?}", cli.pattern) };
        assert_eq!(soak.max_lost, Some(0));
        assert_eq!(soak.max_fk_error, Some(1e-4));
        assert_eq!(soak.max_rss_growth_kb, Some(512));
        assert_eq!(soak.max_misses, None);
        assert!(validate(&cli).is_ok());
        assert!(Cli::try_parse_from(["duj-client", "soak"]).is_err(), "--trajectory is required");
        let cli =
            Cli::try_parse_from(["duj-client", "soak", "--trajectory", "t.csv", "--inject", "nan-at=3"])
                .unwrap();
        assert!(validate(&cli).is_err());
    }

    #[test]
    fn jump_takes_its_period_and_an_optional_seed() {
        let cli = Cli::try_parse_from(["duj-client", "jump", "--every-ms", "20", "--seed", "7"]).unwrap();
        assert!(matches!(cli.pattern, PatternCmd::Jump { every_ms, seed: Some(7) } if every_ms == 20.0));
        assert!(validate(&cli).is_ok());
        let cli = Cli::try_parse_from(["duj-client", "jump"]).unwrap();
        assert!(matches!(cli.pattern, PatternCmd::Jump { every_ms, seed: None } if every_ms == 50.0));
        let cli = Cli::try_parse_from(["duj-client", "jump", "--every-ms", "0"]).unwrap();
        assert!(validate(&cli).unwrap_err().contains("--every-ms"));
    }

    #[test]
    fn non_positive_rates_and_durations_are_refused() {
        let cli = Cli::try_parse_from(["duj-client", "hold", "--rate-hz", "0"]).unwrap();
        assert!(validate(&cli).unwrap_err().contains("--rate-hz"));
        let cli = Cli::try_parse_from(["duj-client", "hold", "--duration", "nan"]).unwrap();
        assert!(validate(&cli).unwrap_err().contains("--duration"));
    }
}
