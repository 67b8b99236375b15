//! The validated configuration: [`Config`] and the validated parts of its tables. Every value
//! here has passed its rule (the crate docs); nothing downstream checks them again.

use std::path::{Path, PathBuf};

use kinematics::clearance::Obstacles;
use kinematics::{DampingSchedule, Frames, JointLimits, Joints, Manipulator, Solver, SolverOptions};

use crate::cell::{Collision, Fence, JointGuard, SingularityGuard, TwistLimits};

use crate::diagnostics::parse_collecting;
use crate::error::{join, ConfigError};

/// `[remote]`, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RemoteConfig {
    /// The daemon opens the remote copies (`PREFIX/NAME/remote/*`) and publishes copies of its
    /// setpoints, status and the drive's joint state there.
    pub enabled: bool,
    /// Pose commands from `remote/pose_command` are followed, but only while no local
    /// controller holds the local command slot nor sent a command within
    /// `loop.stale-timeout-ms` (the local controller always wins). Implies `enabled`.
    pub accept_commands: bool,
    /// Every how many setpoints one is copied to `remote/joint_setpoint` (1 = every one).
    pub setpoint_every: u64,
}

impl Default for RemoteConfig {
    fn default() -> Self {
        Self { enabled: false, accept_commands: false, setpoint_every: 1 }
    }
}

/// Where the daemon's first setpoint comes from (`loop.start-from`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartFrom {
    /// The measured joint state the drive publishes: nothing moves until a fresh one arrives.
    State,
    /// `loop.home`: for runs without a robot (examples, simulation, tests).
    Home,
}

/// Per-joint motion limits, validated: finite and positive for every joint (rad or m, per s,
/// s², s³).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// Velocity, rad/s or m/s.
    pub velocity: [f64; 6],
    /// Acceleration, rad/s² or m/s².
    pub acceleration: [f64; 6],
    /// Jerk, rad/s³ or m/s³.
    pub jerk: [f64; 6],
}

/// The control loop's settings, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopConfig {
    /// Tick rate.
    pub rate_hz: f64,
    /// Period, ns.
    pub period_ns: u64,
    /// Relative deadline, ns.
    pub deadline_ns: u64,
    /// CPU to pin to.
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority.
    pub priority: Option<i32>,
    /// mlockall.
    pub lock_memory: bool,
    /// Fail on refused RT settings.
    pub strict: bool,
    /// Staleness bound, ns.
    pub stale_timeout_ns: u64,
    /// How far behind the tick the commanded path is sampled, at least, ns (0: the newest
    /// command).
    pub command_delay_ns: u64,
    /// ... and at most, when the controller's commands arrive later, ns.
    pub command_delay_max_ns: u64,
    /// How long past the newest command the path is extrapolated, ns.
    pub command_extrapolation_ns: u64,
    /// Quaternion norm tolerance.
    pub quaternion_tolerance: f64,
    /// Ticks between LoopStatus messages.
    pub status_every_ticks: u64,
    /// Initial setpoint (rad / m).
    pub home: Joints,
    /// Where the first setpoint comes from.
    pub start_from: StartFrom,
    /// Joint-state staleness bound, ns.
    pub state_timeout_ns: u64,
    /// A stall of the loop (periods skipped) or a path lag longer than this is a fault, ns.
    pub stall_timeout_ns: u64,
    /// Deadline log.
    pub deadline_log: PathBuf,
    /// Flight recording (MCAP) written by `dujd run`, if any (`loop.record`; `--record`).
    pub record: Option<PathBuf>,
    /// Summary interval, ns.
    pub summary_interval_ns: u64,
    /// How long after its wake a tick working on a full solve may run, ns
    /// (`solver.tick-budget-us`; ≤ the period; see `run::solve_window_end`).
    pub tick_budget_ns: u64,
}

impl LoopConfig {
    /// How far a path time can lag the newest command without a fault, ns: the longest delay plus
    /// a stall's lag (`command-delay-max-ms + stall-timeout-ms`). The commands the daemon keeps
    /// must reach back that far.
    pub fn path_reach_ns(&self) -> u64 {
        self.command_delay_max_ns.saturating_add(self.stall_timeout_ns)
    }
}

/// A validated configuration: read-only, so every value downstream is the one validation
/// checked (the one override, [`Config::with_start_from`], cannot break a rule).
#[derive(Debug, Clone)]
pub struct Config {
    pub(crate) path: PathBuf,
    /// The TOML text it was parsed from (a recording keeps it: `dujd replay` rebuilds the run).
    pub(crate) text: String,
    pub(crate) name: String,
    /// The manipulator and the solver options, built (and so checked) by validation.
    pub(crate) solver: Solver,
    pub(crate) damping: DampingSchedule,
    pub(crate) motion_limits: MotionLimits,
    pub(crate) following_error: [f64; 6],
    pub(crate) control_loop: LoopConfig,
    pub(crate) service_prefix: String,
    pub(crate) remote: RemoteConfig,
    pub(crate) frames: Frames,
    pub(crate) twist: TwistLimits,
    pub(crate) joint_guard: JointGuard,
    pub(crate) singularity_guard: SingularityGuard,
    pub(crate) fence: Option<Fence>,
    pub(crate) collision: Collision,
}

impl Config {
    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = crate::file::read_bounded(path, crate::file::MAX_CONFIG_BYTES)
            .map_err(|message| ConfigError::Read { path: path.to_owned(), message })?;
        Self::parse(&text, path)
    }

    /// Parses and validates TOML text (`path` is used in messages). Every error found is
    /// reported: all syntax errors; else every unknown key and wrongly typed value (each named
    /// by line and dotted key), together with every rule the remaining values break.
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let (raw, parse_problems) = parse_collecting(text);
        let Some(raw) = raw else {
            return Err(ConfigError::Parse { path: path.to_owned(), message: parse_problems.join("; ") });
        };
        match (raw.validate(path), parse_problems.is_empty()) {
            (result, true) => result.map(|c| Config { text: text.to_owned(), ..c }),
            (Ok(_), false) => {
                Err(ConfigError::Parse { path: path.to_owned(), message: parse_problems.join("; ") })
            }
            (Err(ConfigError::Invalid { problems, .. }), false) => Err(ConfigError::Parse {
                path: path.to_owned(),
                message: format!("{}; {}", parse_problems.join("; "), join(&problems)),
            }),
            (Err(e), false) => Err(e),
        }
    }

    /// The same configuration starting from `start_from` (`dujd run --start-from`). No rule
    /// depends on it.
    #[must_use]
    pub fn with_start_from(mut self, start_from: StartFrom) -> Self {
        self.control_loop.start_from = start_from;
        self
    }

    /// The file it came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The TOML text it was parsed from.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The manipulator's name (`name`): in service names, the node name and logs.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The manipulator (`[arm]`, `[wrist]`, `[limits]`).
    pub fn manipulator(&self) -> &Manipulator {
        self.solver.manipulator()
    }

    /// The solver options (`[solver]`).
    pub fn solver_options(&self) -> &SolverOptions {
        self.solver.options()
    }

    /// A solver for this manipulator and these options.
    pub fn solver(&self) -> Solver {
        self.solver.clone()
    }

    /// Damping near singularities (`[singularity]`).
    pub fn damping(&self) -> &DampingSchedule {
        &self.damping
    }

    /// Velocity, acceleration and jerk limits per joint.
    pub fn motion_limits(&self) -> &MotionLimits {
        &self.motion_limits
    }

    /// Following-error bound per joint (rad or m).
    pub fn following_error(&self) -> &[f64; 6] {
        &self.following_error
    }

    /// The control loop (`[loop]`, and `solver.tick-budget-us`).
    pub fn control_loop(&self) -> &LoopConfig {
        &self.control_loop
    }

    /// The service prefix (`io.service-prefix`).
    pub fn service_prefix(&self) -> &str {
        &self.service_prefix
    }

    /// The remote copies (`[remote]`).
    pub fn remote(&self) -> &RemoteConfig {
        &self.remote
    }

    /// Per joint, the limits the trajectory generator keeps: velocity, acceleration and jerk,
    /// and the position range (validation checked that the generator accepts them).
    pub fn generator_limits(&self) -> [dujd_otg::JointLimits; 6] {
        generator_limits(self.manipulator().limits(), &self.motion_limits)
    }

    /// The mount (`[base]`, `W_B T`) and the tool (`[tool]`, `H_T T`); the identity for both
    /// unless the file says otherwise.
    pub fn frames(&self) -> &Frames {
        &self.frames
    }

    /// The Cartesian limits of twists (`[twist]`).
    pub fn twist_limits(&self) -> &TwistLimits {
        &self.twist
    }

    /// How close to their limits twists and jogs move the joints (`[joint-guard]`).
    pub fn joint_guard(&self) -> &JointGuard {
        &self.joint_guard
    }

    /// Where twists slow down and stop near a singularity (`[singularity]` `measure`,
    /// `slowdown`, `halt`).
    pub fn singularity_guard(&self) -> &SingularityGuard {
        &self.singularity_guard
    }

    /// The fence (`[fence]`), if it has a plane or a box.
    pub fn fence(&self) -> Option<&Fence> {
        self.fence.as_ref()
    }

    /// The self-collision guard's settings (`[collision]`; `enabled` only when the table is
    /// given) and the links' radii, which the fence uses too.
    pub fn collision(&self) -> &Collision {
        &self.collision
    }

    /// Whether any geometric guard (a fence, the self-collision guard) runs.
    pub fn has_geometric_guards(&self) -> bool {
        self.fence.is_some() || self.collision.enabled
    }

    /// What the arm keeps clear of, for [`Manipulator::clearances`].
    pub fn obstacles(&self) -> Obstacles<'_> {
        Obstacles {
            faces: self.fence.as_ref().map_or(&[], |f| f.half_spaces.as_slice()),
            fixed: if self.collision.enabled { &self.collision.fixed } else { &[] },
            self_collision: self.collision.enabled,
            link_radius: self.collision.link_radius,
            tool_radius: self.collision.tool_radius,
        }
    }

    /// The limits of the twist filter (the generator run on the twist, [`TwistLimits::filter_limits`]).
    pub fn twist_filter_limits(&self) -> [dujd_otg::JointLimits; 6] {
        self.twist.filter_limits()
    }

    /// The limits of the jog filter ([`crate::cell::jog_filter_limits`]).
    pub fn jog_filter_limits(&self) -> [dujd_otg::JointLimits; 6] {
        crate::cell::jog_filter_limits(&self.motion_limits)
    }
}

/// See [`Config::generator_limits`].
pub(crate) fn generator_limits(limits: &JointLimits, motion: &MotionLimits) -> [dujd_otg::JointLimits; 6] {
    std::array::from_fn(|i| dujd_otg::JointLimits {
        velocity: motion.velocity[i],
        acceleration: motion.acceleration[i],
        jerk: motion.jerk[i],
        min: limits.0[i].min,
        max: limits.0[i].max,
    })
}
