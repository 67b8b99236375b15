//! `dujd-config`: the files dujd's processes share. The crate root is the manipulator
//! configuration (TOML files → validated types), which the daemon runs on and a controller
//! reads for the same geometry, limits and names; [`trajectory`] is the trajectory file format
//! (CSV) that `dujd make-trajectory` writes and `duj-client replay`/`soak` read. Neither
//! depends on the daemon: a controller needs this crate, `messages` (the protocol) and
//! `kinematics`, nothing else.
//!
//! `RawConfig` mirrors the file (`deny_unknown_fields`, kebab-case keys, so a typo is an
//! error); [`RawConfig::validate`] checks every value positively (so NaN fails) and returns a
//! [`Config`] whose values are not checked again downstream. Every error names the key, the
//! value and the rule, and all errors of a file are reported at once.
//!
//! Units in files: metres for lengths, degrees for angles (joint limits, home posture,
//! following-error bounds), degrees/s, degrees/s² and degrees/s³ (metres/s, /s², /s³ for a
//! prismatic joint) for the velocity, acceleration and jerk limits. Inside: metres and radians.
//!
//! The motion limits (`[velocity-limits]`, `[acceleration-limits]`, `[jerk-limits]`) are
//! required for every joint: `dujd run` streams setpoints to drives that reject motion beyond
//! them, and its trajectory generator plans within them.

use std::fmt;
use std::path::{Path, PathBuf};

pub mod trajectory;

use kinematics::{
    Arm, DampingSchedule, JointLimit, JointLimits, Joints, Manipulator, Solver, SolverOptions, Wrist,
};
use serde::Deserialize;

/// What went wrong with a configuration file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error's text.
        message: String,
    },
    /// The file is not valid TOML or does not match the schema (unknown key, wrong type).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// Values that break a rule; every one found.
    #[error("{path}: {}", join(.problems))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// One entry per bad value.
        problems: Vec<Problem>,
    },
}

fn join(problems: &[Problem]) -> String {
    problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
}

/// One bad value: which key, what it was, which rule it broke.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Dotted key, e.g. `arm.l2`.
    pub key: String,
    /// The value as written.
    pub value: String,
    /// The rule, e.g. "must be finite and > 0".
    pub rule: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {} {}", self.key, self.value, self.rule)
    }
}

/// The file, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawConfig {
    /// Manipulator name: used in service names and logs.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// The arm.
    pub arm: RawArm,
    /// The wrist.
    pub wrist: RawWrist,
    /// Joint position limits.
    #[serde(default)]
    pub limits: RawJoints<[f64; 2]>,
    /// Joint velocity limits (deg/s or m/s), every joint.
    #[serde(default)]
    pub velocity_limits: RawJoints<f64>,
    /// Joint acceleration limits (deg/s² or m/s²), every joint.
    #[serde(default)]
    pub acceleration_limits: RawJoints<f64>,
    /// Joint jerk limits (deg/s³ or m/s³), every joint.
    #[serde(default)]
    pub jerk_limits: RawJoints<f64>,
    /// Largest distance between the measured joint state and the commanded setpoint before
    /// the daemon faults and stops (deg or m; default 5 deg, 0.01 m).
    #[serde(default)]
    pub following_error: RawJoints<f64>,
    /// Solver tolerances.
    #[serde(default)]
    pub solver: RawSolver,
    /// Singularity handling.
    #[serde(default)]
    pub singularity: RawSingularity,
    /// The control loop.
    #[serde(default, rename = "loop")]
    pub control_loop: RawLoop,
    /// Shared-memory services.
    #[serde(default)]
    pub io: RawIo,
    /// The remote copies a tunnel may bridge to another host (off by default).
    #[serde(default)]
    pub remote: RawRemote,
}

/// `[arm]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawArm {
    /// cartesian | cylindrical-1 | cylindrical-2 | spherical | articulated
    #[serde(rename = "type")]
    pub kind: String,
    /// Articulated: L1, L2, L3, L4 (m).
    pub l1: Option<f64>,
    /// L2 (m).
    pub l2: Option<f64>,
    /// L3 (m).
    pub l3: Option<f64>,
    /// L4 (m), default 0.
    pub l4: Option<f64>,
}

/// `[wrist]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawWrist {
    /// L (m).
    pub offset: f64,
}

/// Per-joint values `q1`..`q6`, each optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawJoints<T> {
    /// Joint 1.
    pub q1: Option<T>,
    /// Joint 2.
    pub q2: Option<T>,
    /// Joint 3.
    pub q3: Option<T>,
    /// Joint 4 (θ4).
    pub q4: Option<T>,
    /// Joint 5 (θ5).
    pub q5: Option<T>,
    /// Joint 6 (θ6).
    pub q6: Option<T>,
}

impl<T> Default for RawJoints<T> {
    fn default() -> Self {
        Self { q1: None, q2: None, q3: None, q4: None, q5: None, q6: None }
    }
}

impl<T: Copy> RawJoints<T> {
    fn get(&self) -> [Option<T>; 6] {
        [self.q1, self.q2, self.q3, self.q4, self.q5, self.q6]
    }
}

/// `[solver]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawSolver {
    /// ε (m).
    pub eps: f64,
    /// N bound.
    pub max_iterations: u32,
    /// Fallback budget (0 = the paper's method only).
    pub newton_iterations: u32,
    /// Rotation error tolerance.
    pub orientation_tolerance: f64,
    /// Section 6 shift (m).
    pub zero_offset_shift: f64,
    /// Time a tick may spend on a full solve before the solve resumes next tick, the arm
    /// stopping under control meanwhile (status `solving`) (µs); default 20 % of the period.
    pub tick_budget_us: Option<f64>,
}

impl Default for RawSolver {
    fn default() -> Self {
        let d = SolverOptions::default();
        Self {
            eps: d.eps,
            max_iterations: d.max_iterations,
            newton_iterations: d.newton_iterations,
            orientation_tolerance: d.orientation_tolerance,
            zero_offset_shift: d.zero_offset_shift,
            tick_budget_us: None,
        }
    }
}

/// `[singularity]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawSingularity {
    /// |det J| below which the damped step is used.
    pub det_threshold: f64,
    /// λ at det J = 0.
    pub lambda_max: f64,
}

impl Default for RawSingularity {
    fn default() -> Self {
        let d = DampingSchedule::default();
        Self { det_threshold: d.det_threshold, lambda_max: d.lambda_max }
    }
}

/// The default of `loop.command-delay-max-ms`, ms (bounded by 512 periods and half the stale
/// timeout).
pub const DEFAULT_COMMAND_DELAY_MAX_MS: f64 = 20.0;

/// `[loop]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawLoop {
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// Relative deadline (µs); default = the period.
    pub deadline_us: Option<f64>,
    /// CPU to pin the loop thread to.
    pub cpu: Option<i64>,
    /// SCHED_FIFO priority 1..99; omitted = normal scheduling.
    pub priority: Option<i64>,
    /// mlockall.
    pub lock_memory: bool,
    /// Fail instead of warning when pinning, priority or mlock is refused.
    pub strict: bool,
    /// A command older than this is stale (ms).
    pub stale_timeout_ms: f64,
    /// The setpoints follow the commanded path at least this far behind the tick, interpolating
    /// between commands by their stamps (ms); 0 = the newest command as it is.
    pub command_delay_ms: f64,
    /// ... and at most this far, when the controller's commands arrive later (ms); default: 20,
    /// or `command-delay-ms` if that is longer. Equal to `command-delay-ms`: a fixed delay.
    pub command_delay_max_ms: Option<f64>,
    /// How long past the newest command the path goes on at its last velocity (ms).
    pub command_extrapolation_ms: f64,
    /// Allowed |‖q‖ − 1| for command quaternions.
    pub quaternion_tolerance: f64,
    /// LoopStatus rate (Hz).
    pub status_rate_hz: f64,
    /// With `start-from = "home"`: the first setpoint, at rest until the first command (deg / m
    /// per joint); with `start-from = "state"` the daemon does not use it (`duj-client drive`
    /// starts there).
    pub home: Option<[f64; 6]>,
    /// Where the first setpoint comes from: `"state"` (the measured joint state from the
    /// drive, the default) or `"home"` (for runs without a robot).
    pub start_from: String,
    /// A joint state older than this is stale: a fault and a controlled stop (ms).
    pub state_timeout_ms: f64,
    /// The loop losing the CPU for longer than this is a fault and a controlled stop (ms).
    pub stall_timeout_ms: f64,
    /// Deadline log path.
    pub deadline_log: String,
    /// Summary interval (s).
    pub summary_interval_s: f64,
}

impl Default for RawLoop {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            deadline_us: None,
            cpu: None,
            priority: None,
            lock_memory: false,
            strict: false,
            stale_timeout_ms: 100.0,
            command_delay_ms: 2.0,
            command_delay_max_ms: None,
            command_extrapolation_ms: 30.0,
            quaternion_tolerance: 1e-3,
            status_rate_hz: 10.0,
            home: None,
            start_from: "state".into(),
            state_timeout_ms: 50.0,
            stall_timeout_ms: 50.0,
            deadline_log: "dujd-deadline.log".into(),
            summary_interval_s: 1.0,
        }
    }
}

/// `[io]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawIo {
    /// Service name prefix: services are `{prefix}/{name}/pose_command` etc.
    pub service_prefix: String,
}

impl Default for RawIo {
    fn default() -> Self {
        Self { service_prefix: "dujd".into() }
    }
}

/// `[remote]`: the copies of the daemon's services that a Zenoh tunnel may bridge to another
/// host (`PREFIX/NAME/remote/TOPIC`; docs/deployment.md, section 9).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawRemote {
    /// Open the remote copies and publish setpoints, status and joint state there.
    pub enabled: bool,
    /// Follow pose commands from `remote/pose_command` while no local controller is present.
    pub accept_commands: bool,
    /// Copy every Nth setpoint (1 = every one).
    pub setpoint_every: Option<i64>,
}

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
    /// Summary interval, ns.
    pub summary_interval_ns: u64,
    /// How long after its wake a tick working on a full solve may run, ns
    /// (`solver.tick-budget-us`; ≤ the period; see `run::solve_window_end`).
    pub tick_budget_ns: u64,
}

/// A validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// Where it came from.
    pub path: PathBuf,
    /// Manipulator name.
    pub name: String,
    /// The manipulator.
    pub manipulator: Manipulator,
    /// Solver options.
    pub solver: SolverOptions,
    /// Damping near singularities.
    pub damping: DampingSchedule,
    /// Velocity, acceleration and jerk limits per joint.
    pub motion_limits: MotionLimits,
    /// Following-error bound per joint (rad or m).
    pub following_error: [f64; 6],
    /// The loop.
    pub control_loop: LoopConfig,
    /// Service prefix.
    pub service_prefix: String,
    /// The remote copies (`[remote]`).
    pub remote: RemoteConfig,
}

impl Config {
    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { path: path.to_owned(), message: e.to_string() })?;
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
            (result, true) => result,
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

    /// The solver built from this configuration.
    pub fn solver(&self) -> Solver {
        Solver::new(self.manipulator, self.solver).expect("validated configuration builds a solver")
    }

    /// Per joint, the limits the trajectory generator keeps: velocity, acceleration and jerk,
    /// and the position range (validation checked that the generator accepts them).
    pub fn generator_limits(&self) -> [otg::JointLimits; 6] {
        generator_limits(&self.manipulator, &self.motion_limits)
    }
}

fn generator_limits(m: &Manipulator, motion: &MotionLimits) -> [otg::JointLimits; 6] {
    let limits = m.limits();
    std::array::from_fn(|i| otg::JointLimits {
        velocity: motion.velocity[i],
        acceleration: motion.acceleration[i],
        jerk: motion.jerk[i],
        min: limits.0[i].min,
        max: limits.0[i].max,
    })
}

/// How many unknown or mistyped keys one file may report before the rest are left unchecked.
const MAX_PARSE_PROBLEMS: usize = 32;

/// `line L, column C` of byte `offset` in `text`.
fn line_col(text: &str, offset: usize) -> String {
    let before = text.get(..offset.min(text.len())).unwrap_or("");
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {column}")
}

/// The dotted key whose name or value is at `span` (an array element counts as its array).
fn key_at(table: &toml::de::DeTable<'_>, span: &std::ops::Range<usize>) -> Option<Vec<String>> {
    for (k, v) in table.iter() {
        let name = k.get_ref().to_string();
        let hit = k.span() == *span
            || v.span() == *span
            || v.get_ref().as_array().is_some_and(|a| a.iter().any(|e| e.span() == *span));
        if hit {
            return Some(vec![name]);
        }
        if let Some(sub) = v.get_ref().as_table() {
            if let Some(mut path) = key_at(sub, span) {
                path.insert(0, name);
                return Some(path);
            }
        }
    }
    None
}

/// Removes the entry at `path` from `table`.
fn remove_key(table: &mut toml::de::DeTable<'_>, path: &[String]) {
    match path {
        [] => {}
        [last] => {
            table.remove(last.as_str());
        }
        [first, rest @ ..] => {
            for (k, v) in table.iter_mut() {
                if k.get_ref().as_ref() == first.as_str() {
                    if let toml::de::DeValue::Table(sub) = v.get_mut() {
                        remove_key(sub, rest);
                    }
                }
            }
        }
    }
}

/// Parses `text` into a [`RawConfig`], collecting every parse-level problem instead of stopping
/// at the first: all syntax errors; then, deserialising again after each one is found and its
/// key removed, every unknown key and every value of the wrong type (a wrongly typed required
/// key stops the collection, as the rest cannot be read without it). Returns the
/// configuration when the remaining keys could be read, and the problems (`line L, column C:
/// key: message`).
fn parse_collecting(text: &str) -> (Option<RawConfig>, Vec<String>) {
    let (root, errors) = toml::de::DeTable::parse_recoverable(text);
    if !errors.is_empty() {
        let problems = errors
            .iter()
            .map(|e| match e.span() {
                Some(span) => format!("{}: {}", line_col(text, span.start), e.message().trim_end()),
                None => e.message().trim_end().to_owned(),
            })
            .collect();
        return (None, problems);
    }
    let mut root = root;
    let mut problems = Vec::new();
    let mut removed: Vec<String> = Vec::new();
    while problems.len() < MAX_PARSE_PROBLEMS {
        let de = toml::de::Deserializer::from(root.clone());
        let e = match RawConfig::deserialize(de) {
            Ok(raw) => return (Some(raw), problems),
            Err(e) => e,
        };
        let message = e.message().trim_end().to_owned();
        let path = e.span().and_then(|span| key_at(root.get_ref(), &span).map(|p| (span, p)));
        match path {
            Some((span, path)) => {
                let key = path.join(".");
                problems.push(format!("{}: {key}: {message}", line_col(text, span.start)));
                remove_key(root.get_mut(), &path);
                removed.push(key);
            }
            None => {
                // A missing required key, or one whose value was removed above because of its
                // type: report the first kind only; either way the rest cannot be read.
                let was_removed = removed.iter().any(|k| {
                    let field = k.rsplit('.').next().unwrap_or(k);
                    message.contains(&format!("missing field `{field}`"))
                });
                if !was_removed {
                    let at = e.span().map(|s| format!("{}: ", line_col(text, s.start))).unwrap_or_default();
                    problems.push(format!("{at}{message}"));
                }
                return (None, problems);
            }
        }
    }
    problems.push(format!("(stopped after {MAX_PARSE_PROBLEMS} problems)"));
    (None, problems)
}

/// A bound for a message: six significant digits, plain for ordinary magnitudes, else in
/// exponent form (`0.0001`, `572958`, `5.72958e-5`, `1e-12`).
fn num(v: f64) -> String {
    let r: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    if r == 0.0 || (1e-4..1e7).contains(&r.abs()) {
        r.to_string()
    } else {
        format!("{r:e}")
    }
}

/// A value for a message: as Rust prints it, except very large or small magnitudes, which are
/// printed in exponent form (`1e308`, not 309 digits).
fn show(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

struct Checker {
    problems: Vec<Problem>,
}

impl Checker {
    fn fail(&mut self, key: &str, value: impl fmt::Display, rule: &str) {
        self.problems.push(Problem { key: key.into(), value: value.to_string(), rule: rule.into() });
    }

    fn positive(&mut self, key: &str, v: f64) -> f64 {
        if !(v.is_finite() && v > 0.0) {
            self.fail(key, show(v), "must be finite and > 0");
        }
        v
    }

    fn non_negative(&mut self, key: &str, v: f64) -> f64 {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(key, show(v), "must be finite and >= 0");
        }
        v
    }

    /// `min <= v <= max` (written positively, so NaN fails); `what` names the unit and the
    /// reason, as in "m (a plausible link length)".
    fn within(&mut self, key: &str, v: f64, min: f64, max: f64, what: &str) -> f64 {
        if !(v >= min && v <= max) {
            self.fail(key, show(v), &format!("must be between {} and {} {what}", num(min), num(max)));
        }
        v
    }

    /// A `[table]` of per-joint values `q1..q6` in file units, converted to internal units (rad
    /// for a revolute joint when `unit(i)` says degrees). Each value must be finite, > 0 and
    /// within `range` (internal units; shown in file units). Without `default`, every joint is
    /// required; with it, a missing joint takes `default(i)`'s value and range.
    fn per_joint(
        &mut self,
        table: &str,
        raw: &RawJoints<f64>,
        range: (f64, f64),
        unit: impl Fn(usize) -> (String, bool),
        what: &str,
        default: Option<&dyn Fn(usize) -> (f64, f64)>,
    ) -> [f64; 6] {
        let mut out = [f64::NAN; 6];
        for (i, v) in raw.get().into_iter().enumerate() {
            let key = format!("{table}.q{}", i + 1);
            let (unit, degrees) = unit(i);
            let (min, max, fallback) = match default {
                Some(d) => {
                    let (value, max) = d(i);
                    (range.0, max, Some(value))
                }
                None => (range.0, range.1, None),
            };
            let Some(v) = v else {
                match fallback {
                    Some(value) => out[i] = value,
                    None => self.fail(
                        &key,
                        "(missing)",
                        &format!("is required ({unit}); dujd run plans within it"),
                    ),
                }
                continue;
            };
            let v = self.positive(&key, v);
            let to_file = |x: f64| if degrees { x.to_degrees() } else { x };
            if v.is_finite() && v > 0.0 {
                let range_text = if degrees {
                    let internal = unit.replacen("deg", "rad", 1);
                    format!("{unit} ({} to {} {internal}, {what})", num(min), num(max))
                } else {
                    format!("{unit} ({what})")
                };
                self.within(&key, v, to_file(min), to_file(max), &range_text);
            }
            out[i] = if degrees { v.to_radians() } else { v };
        }
        out
    }

    /// A length that must be positive: finite and > 0 (the basic rule), then plausible.
    fn length(&mut self, key: &str, v: f64) -> f64 {
        if !(v.is_finite() && v > 0.0) {
            self.fail(key, show(v), "must be finite and > 0");
        } else {
            self.within(key, v, plausible::LINK_MIN_M, plausible::LINK_MAX_M, "m (a plausible link length)");
        }
        v
    }
}

/// Plausible ranges: the values a real manipulator and a real control loop can have. A value
/// outside is a typo or a unit mistake (millimetres for metres, seconds for microseconds), or
/// an attack on the daemon (a 1e308 m link overflows every product it enters and makes the
/// tools compute non-finite poses); each is rejected by `check-config` with the key, the value
/// and the range. The same ranges are listed in README.md's configuration table.
pub mod plausible {
    /// Longest link L1..L4, m. The longest industrial arms reach about 4 m; 10 m leaves room for
    /// gantry-sized builds and still catches a length typed in millimetres.
    pub const LINK_MAX_M: f64 = 10.0;
    /// Shortest link that must be positive (L1..L3), m: 0.1 mm is below any machined link; a
    /// smaller one is a unit mistake, and makes the arm singular nearly everywhere.
    pub const LINK_MIN_M: f64 = 1e-4;
    /// Largest wrist offset L, m. The commercial wrist's is 0.041 m; at 1 m it is no longer a
    /// wrist, and the Position/Orientation Iteration, which relies on L small against the arm,
    /// stops converging.
    pub const WRIST_OFFSET_MAX_M: f64 = 1.0;
    /// Largest |zero-offset-shift|, m: a shift of the wrist offset's order (at most
    /// [`WRIST_OFFSET_MAX_M`]).
    pub const SHIFT_MAX_M: f64 = 1.0;
    /// Largest |limit| or |home| of a revolute joint, degrees: ten turns (cable-wrapped joints
    /// rarely allow two).
    pub const REVOLUTE_MAX_DEG: f64 = 3600.0;
    /// Largest |limit| or |home| of a prismatic joint, m: a 100 m gantry axis.
    pub const PRISMATIC_MAX_M: f64 = 100.0;
    /// Slowest velocity limit, rad/s or m/s: 1e-6 rad/s is 0.2 degrees an hour; a limit below
    /// means a joint that never arrives (1e-300 is a typo, not a limit).
    pub const VELOCITY_MIN: f64 = 1e-6;
    /// Fastest velocity limit, rad/s or m/s: 1e4 rad/s is 95,000 rpm, far past any joint; a
    /// larger one limits nothing (leave the key out for no limit).
    pub const VELOCITY_MAX: f64 = 1e4;
    /// Slowest acceleration limit, rad/s² or m/s²: 1e-3 rad/s² takes half an hour to reach
    /// 2 rad/s.
    pub const ACCELERATION_MIN: f64 = 1e-3;
    /// Fastest acceleration limit, rad/s² or m/s²: 1e5 rad/s² is far past any drive (a
    /// Franka joint allows 15).
    pub const ACCELERATION_MAX: f64 = 1e5;
    /// Smallest jerk limit, rad/s³ or m/s³.
    pub const JERK_MIN: f64 = 1e-2;
    /// Largest jerk limit, rad/s³ or m/s³: 1e7 is past any drive (a Franka joint allows 7,500).
    pub const JERK_MAX: f64 = 1e7;
    /// Largest following-error bound of a revolute joint, degrees.
    pub const FOLLOWING_ERROR_MAX_DEG: f64 = 180.0;
    /// Largest following-error bound of a prismatic joint, m.
    pub const FOLLOWING_ERROR_MAX_M: f64 = 1.0;
    /// Longest `loop.state-timeout-ms`, ms: a drive silent for a second has gone.
    pub const STATE_TIMEOUT_MAX_MS: f64 = 1000.0;
    /// Longest `loop.stall-timeout-ms`, ms: every drive has timed out after a second without a
    /// setpoint.
    pub const STALL_TIMEOUT_MAX_MS: f64 = 1000.0;
    /// Tightest `solver.eps`, m: 1e-12 m is 10,000 times f64 rounding at 1 m; a smaller one
    /// cannot be met and every solve runs out its iteration budget.
    pub const EPS_MIN_M: f64 = 1e-12;
    /// Loosest `solver.eps`, m: a 10 cm position error is no solution.
    pub const EPS_MAX_M: f64 = 0.1;
    /// Largest `solver.orientation-tolerance` (the sine of the rotation error): 1 accepts any
    /// orientation.
    pub const ORIENTATION_TOLERANCE_MAX: f64 = 1.0;
    /// Shortest `loop.deadline-us`, µs: 1 µs is below the wake-up latency of any kernel, so a
    /// shorter deadline makes every tick a miss and adds a deadline-log record per tick.
    pub const DEADLINE_MIN_US: f64 = 1.0;
    /// Longest `loop.deadline-us`, in periods: a tick 10 periods late has already made the
    /// pacer skip 10 periods, which is counted on its own; a later deadline measures nothing.
    pub const DEADLINE_MAX_PERIODS: f64 = 10.0;
    /// Longest `loop.stale-timeout-ms`, ms: a controller silent for a minute has gone; holding
    /// its last pose longer is not "tracking". (The shortest is one period.)
    pub const STALE_TIMEOUT_MAX_MS: f64 = 60_000.0;
    /// Longest `loop.command-delay-ms` and `loop.command-delay-max-ms`, in periods: the daemon
    /// keeps the last 1024 commands as the path's knots (`dujd::path::KNOTS`), half of them for
    /// the delay and half for a stall's lag, for a controller at the loop's rate.
    pub const COMMAND_DELAY_MAX_PERIODS: u64 = 512;
    /// Slowest `loop.status-rate-hz`, Hz: one status a minute. (The fastest is one per tick.)
    pub const STATUS_RATE_MIN_HZ: f64 = 1.0 / 60.0;
    /// Shortest `loop.summary-interval-s`, s: each summary is a ~0.5 kB log record, so 1e-12 s
    /// means one per tick, 0.5 MB/s at 1 kHz; 0.1 s is 5 kB/s.
    pub const SUMMARY_INTERVAL_MIN_S: f64 = 0.1;
    /// Longest `loop.summary-interval-s`, s: a day.
    pub const SUMMARY_INTERVAL_MAX_S: f64 = 86_400.0;
    /// Longest `name`, bytes: it appears in every service name (iceoryx2 limits their length),
    /// the node name and every log line.
    pub const NAME_MAX_BYTES: usize = 64;
    /// `remote.setpoint-every`: at most one copy in 10,000 setpoints.
    pub const SETPOINT_EVERY_MAX: i64 = 10_000;
}

impl RawConfig {
    /// Checks every value; all problems are reported together.
    pub fn validate(self, path: &Path) -> Result<Config, ConfigError> {
        let mut c = Checker { problems: Vec::new() };
        if self.name.is_empty()
            || !self.name.chars().all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
        {
            c.fail("name", format!("{:?}", self.name), "must be non-empty and use only A-Z a-z 0-9 - _ .");
        } else if self.name.len() > plausible::NAME_MAX_BYTES {
            c.fail(
                "name",
                format!("{:?}", self.name),
                &format!(
                    "is {} bytes long; at most {} are allowed",
                    self.name.len(),
                    plausible::NAME_MAX_BYTES
                ),
            );
        }
        let name_ok = c.problems.is_empty();
        let need = |c: &mut Checker, key: &str, v: Option<f64>| match v {
            Some(v) => c.length(key, v),
            None => {
                c.fail(key, "(missing)", "is required for the articulated arm");
                1.0
            }
        };
        let arm = match self.arm.kind.as_str() {
            "cartesian" | "cylindrical-1" | "cylindrical-2" | "spherical" => {
                for (key, v) in [
                    ("arm.l1", self.arm.l1),
                    ("arm.l2", self.arm.l2),
                    ("arm.l3", self.arm.l3),
                    ("arm.l4", self.arm.l4),
                ] {
                    if let Some(v) = v {
                        c.fail(
                            key,
                            v,
                            &format!("is only used by the articulated arm, not {}", self.arm.kind),
                        );
                    }
                }
                match self.arm.kind.as_str() {
                    "cartesian" => Arm::Cartesian,
                    "cylindrical-1" => Arm::CylindricalI,
                    "cylindrical-2" => Arm::CylindricalII,
                    _ => Arm::Spherical,
                }
            }
            "articulated" => Arm::Articulated {
                l1: need(&mut c, "arm.l1", self.arm.l1),
                l2: need(&mut c, "arm.l2", self.arm.l2),
                l3: need(&mut c, "arm.l3", self.arm.l3),
                l4: {
                    let l4 = c.non_negative("arm.l4", self.arm.l4.unwrap_or(0.0));
                    if l4.is_finite() {
                        c.within("arm.l4", l4, 0.0, plausible::LINK_MAX_M, "m (a plausible link length)");
                    }
                    l4
                },
            },
            other => {
                c.fail(
                    "arm.type",
                    format!("{other:?}"),
                    "must be one of cartesian, cylindrical-1, cylindrical-2, spherical, articulated",
                );
                Arm::Cartesian
            }
        };
        let kind = arm.kind();
        let is_prismatic = |i: usize| i < 3 && kind.is_prismatic(i);
        let to_internal = |i: usize, v: f64| if is_prismatic(i) { v } else { v.to_radians() };
        let offset = c.non_negative("wrist.offset", self.wrist.offset);
        if offset.is_finite() {
            c.within(
                "wrist.offset",
                offset,
                0.0,
                plausible::WRIST_OFFSET_MAX_M,
                "m (a plausible wrist offset)",
            );
        }
        // Limits and home in file units: m for prismatic joints, degrees for revolute ones.
        let position_bound = |i: usize| {
            if is_prismatic(i) {
                (plausible::PRISMATIC_MAX_M, "m (a plausible prismatic joint position)")
            } else {
                (plausible::REVOLUTE_MAX_DEG, "degrees (ten turns)")
            }
        };

        let mut limits = JointLimits::default();
        for (i, l) in self.limits.get().into_iter().enumerate() {
            if let Some([min, max]) = l {
                let key = format!("limits.q{}", i + 1);
                let (bound, what) = position_bound(i);
                if !(min.is_finite() && max.is_finite() && min < max) {
                    c.fail(&key, format!("[{min}, {max}]"), "must be two finite numbers with min < max");
                } else if !(min >= -bound && max <= bound) {
                    let rule = format!("must lie between {} and {} {what}", num(-bound), num(bound));
                    c.fail(&key, format!("[{min}, {max}]"), &rule);
                } else {
                    limits.0[i] = JointLimit::new(to_internal(i, min), to_internal(i, max));
                }
            }
        }
        let rate_units = |unit: &'static str| {
            move |i: usize| {
                if is_prismatic(i) {
                    (format!("m{unit}"), false)
                } else {
                    (format!("deg{unit}"), true)
                }
            }
        };
        let velocity = c.per_joint(
            "velocity-limits",
            &self.velocity_limits,
            (plausible::VELOCITY_MIN, plausible::VELOCITY_MAX),
            rate_units("/s"),
            "a plausible joint speed",
            None,
        );
        let acceleration = c.per_joint(
            "acceleration-limits",
            &self.acceleration_limits,
            (plausible::ACCELERATION_MIN, plausible::ACCELERATION_MAX),
            rate_units("/s²"),
            "a plausible joint acceleration",
            None,
        );
        let jerk = c.per_joint(
            "jerk-limits",
            &self.jerk_limits,
            (plausible::JERK_MIN, plausible::JERK_MAX),
            rate_units("/s³"),
            "a plausible joint jerk",
            None,
        );
        let following_error = c.per_joint(
            "following-error",
            &self.following_error,
            (1e-6, 0.0),
            |i| if is_prismatic(i) { ("m".into(), false) } else { ("deg".into(), true) },
            "a plausible following-error bound",
            Some(&|i| {
                if is_prismatic(i) {
                    (0.01, plausible::FOLLOWING_ERROR_MAX_M)
                } else {
                    (5f64.to_radians(), plausible::FOLLOWING_ERROR_MAX_DEG.to_radians())
                }
            }),
        );
        let s = &self.solver;
        let solver = SolverOptions {
            eps: c.positive("solver.eps", s.eps),
            max_iterations: s.max_iterations,
            newton_iterations: s.newton_iterations,
            orientation_tolerance: c.positive("solver.orientation-tolerance", s.orientation_tolerance),
            zero_offset_shift: s.zero_offset_shift,
            ..SolverOptions::default()
        };
        if s.max_iterations < 1 || s.max_iterations > 16 {
            c.fail("solver.max-iterations", s.max_iterations, "must be between 1 and 16");
        }
        if s.newton_iterations > 100 {
            c.fail("solver.newton-iterations", s.newton_iterations, "must be <= 100");
        }
        if !s.zero_offset_shift.is_finite() {
            c.fail("solver.zero-offset-shift", s.zero_offset_shift, "must be finite");
        } else {
            let max = plausible::SHIFT_MAX_M;
            c.within(
                "solver.zero-offset-shift",
                s.zero_offset_shift,
                -max,
                max,
                "m (of the wrist offset's order)",
            );
        }
        if s.eps.is_finite() && s.eps > 0.0 {
            c.within(
                "solver.eps",
                s.eps,
                plausible::EPS_MIN_M,
                plausible::EPS_MAX_M,
                "m (a plausible tolerance)",
            );
        }
        if s.orientation_tolerance.is_finite() && s.orientation_tolerance > 0.0 {
            let max = plausible::ORIENTATION_TOLERANCE_MAX;
            c.within(
                "solver.orientation-tolerance",
                s.orientation_tolerance,
                0.0,
                max,
                "(the sine of an angle)",
            );
        }
        let damping = DampingSchedule {
            det_threshold: c.positive("singularity.det-threshold", self.singularity.det_threshold),
            lambda_max: c.positive("singularity.lambda-max", self.singularity.lambda_max),
        };

        let l = &self.control_loop;
        let rate_hz = c.positive("loop.rate-hz", l.rate_hz);
        if rate_hz.is_finite() && !(1.0..=20_000.0).contains(&rate_hz) {
            c.fail("loop.rate-hz", rate_hz, "must be between 1 and 20000");
        }
        let period_ns =
            if rate_hz.is_finite() && rate_hz > 0.0 { (1e9 / rate_hz).round() as u64 } else { 1_000_000 };
        let tick_budget_ns = match s.tick_budget_us {
            Some(us) => {
                let period_us = period_ns as f64 * 1e-3;
                if !(us.is_finite() && us > 0.0 && us <= period_us) {
                    c.fail(
                        "solver.tick-budget-us",
                        us,
                        &format!("must be finite, > 0 and <= the period ({period_us} µs)"),
                    );
                }
                (us * 1e3) as u64
            }
            None => period_ns / 5,
        };
        let deadline_ns = match l.deadline_us {
            Some(us) => {
                let us = c.positive("loop.deadline-us", us);
                if us.is_finite() && us > 0.0 {
                    let max = plausible::DEADLINE_MAX_PERIODS * period_ns as f64 * 1e-3;
                    let what = format!(
                        "µs (1 µs to {} periods of {} µs)",
                        plausible::DEADLINE_MAX_PERIODS,
                        period_ns as f64 * 1e-3
                    );
                    c.within("loop.deadline-us", us, plausible::DEADLINE_MIN_US, max, &what);
                }
                (us * 1e3) as u64
            }
            None => period_ns,
        };
        let cpu = match l.cpu {
            None => None,
            Some(cpu) if (0..1024).contains(&cpu) => Some(cpu as usize),
            Some(cpu) => {
                c.fail("loop.cpu", cpu, "must be a CPU index between 0 and 1023");
                None
            }
        };
        let priority = match l.priority {
            None => None,
            Some(p) if (1..=99).contains(&p) => Some(p as i32),
            Some(p) => {
                c.fail("loop.priority", p, "must be a SCHED_FIFO priority between 1 and 99");
                None
            }
        };
        let stale_timeout_ms = c.positive("loop.stale-timeout-ms", l.stale_timeout_ms);
        if stale_timeout_ms.is_finite() && stale_timeout_ms > 0.0 {
            let min = period_ns as f64 * 1e-6;
            let what = "ms (one period to a minute)";
            c.within("loop.stale-timeout-ms", stale_timeout_ms, min, plausible::STALE_TIMEOUT_MAX_MS, what);
        }
        let stale_timeout_ns = (stale_timeout_ms * 1e6) as u64;
        let command_delay_ms = l.command_delay_ms;
        let max_delay_ms = plausible::COMMAND_DELAY_MAX_PERIODS as f64 * period_ns as f64 * 1e-6;
        if !(command_delay_ms.is_finite() && command_delay_ms >= 0.0) {
            c.fail("loop.command-delay-ms", show(command_delay_ms), "must be finite and >= 0");
        } else if command_delay_ms > max_delay_ms {
            let rule = format!(
                "must be at most {} periods, {} ms (the daemon keeps that many commands of the path)",
                plausible::COMMAND_DELAY_MAX_PERIODS,
                num(max_delay_ms)
            );
            c.fail("loop.command-delay-ms", show(command_delay_ms), &rule);
        } else if stale_timeout_ms.is_finite() && command_delay_ms >= stale_timeout_ms {
            let rule = "must be shorter than loop.stale-timeout-ms (a command that old is stale)";
            c.fail("loop.command-delay-ms", show(command_delay_ms), rule);
        }
        let command_delay_ns = if command_delay_ms.is_finite() {
            (command_delay_ms.clamp(0.0, max_delay_ms) * 1e6) as u64
        } else {
            0
        };
        let delay_max_default = DEFAULT_COMMAND_DELAY_MAX_MS.max(command_delay_ms).min(max_delay_ms);
        let delay_max_default = if stale_timeout_ms.is_finite() {
            delay_max_default.min(stale_timeout_ms / 2.0)
        } else {
            delay_max_default
        };
        let command_delay_max_ms = l.command_delay_max_ms.unwrap_or(delay_max_default.max(command_delay_ms));
        if !(command_delay_max_ms.is_finite() && command_delay_max_ms >= 0.0) {
            c.fail("loop.command-delay-max-ms", show(command_delay_max_ms), "must be finite and >= 0");
        } else if command_delay_ms.is_finite() && command_delay_max_ms < command_delay_ms {
            let rule = "must be at least loop.command-delay-ms (the delay adapts between the two)";
            c.fail("loop.command-delay-max-ms", show(command_delay_max_ms), rule);
        } else if command_delay_max_ms > max_delay_ms {
            let rule = format!(
                "must be at most {} periods, {} ms (the daemon keeps that many commands of the path)",
                plausible::COMMAND_DELAY_MAX_PERIODS,
                num(max_delay_ms)
            );
            c.fail("loop.command-delay-max-ms", show(command_delay_max_ms), &rule);
        } else if stale_timeout_ms.is_finite() && command_delay_max_ms >= stale_timeout_ms {
            let rule = "must be shorter than loop.stale-timeout-ms (a command that old is stale)";
            c.fail("loop.command-delay-max-ms", show(command_delay_max_ms), rule);
        }
        let command_delay_max_ns = if command_delay_max_ms.is_finite() {
            ((command_delay_max_ms.clamp(0.0, max_delay_ms) * 1e6) as u64).max(command_delay_ns)
        } else {
            command_delay_ns
        };
        let extrapolation_ms = l.command_extrapolation_ms;
        if !(extrapolation_ms.is_finite() && extrapolation_ms >= 0.0) {
            c.fail("loop.command-extrapolation-ms", show(extrapolation_ms), "must be finite and >= 0");
        } else if stale_timeout_ms.is_finite() && extrapolation_ms >= stale_timeout_ms {
            let rule = "must be shorter than loop.stale-timeout-ms (past it the command is stale)";
            c.fail("loop.command-extrapolation-ms", show(extrapolation_ms), rule);
        }
        let command_extrapolation_ns =
            if extrapolation_ms.is_finite() { (extrapolation_ms.max(0.0) * 1e6) as u64 } else { 0 };
        let quaternion_tolerance = c.positive("loop.quaternion-tolerance", l.quaternion_tolerance);
        if quaternion_tolerance.is_finite() && quaternion_tolerance >= 0.5 {
            c.fail("loop.quaternion-tolerance", quaternion_tolerance, "must be < 0.5");
        }
        let status_rate = c.positive("loop.status-rate-hz", l.status_rate_hz);
        if status_rate.is_finite() && status_rate > 0.0 && (1.0..=20_000.0).contains(&rate_hz) {
            let what = "Hz (one a minute to one per tick, loop.rate-hz)";
            c.within("loop.status-rate-hz", status_rate, plausible::STATUS_RATE_MIN_HZ, rate_hz, what);
        }
        let status_every_ticks =
            if status_rate.is_finite() && status_rate > 0.0 && (1.0..=20_000.0).contains(&rate_hz) {
                ((rate_hz / status_rate).round() as u64).max(1)
            } else {
                100
            };
        let summary_interval_s = c.positive("loop.summary-interval-s", l.summary_interval_s);
        if summary_interval_s.is_finite() && summary_interval_s > 0.0 {
            let (min, max) = (plausible::SUMMARY_INTERVAL_MIN_S, plausible::SUMMARY_INTERVAL_MAX_S);
            c.within(
                "loop.summary-interval-s",
                summary_interval_s,
                min,
                max,
                "s (a summary record is ~0.5 kB)",
            );
        }
        let summary_interval_ns = (summary_interval_s * 1e9) as u64;
        if l.deadline_log.is_empty() {
            c.fail("loop.deadline-log", "\"\"", "must be a file path");
        }
        let start_from = match l.start_from.as_str() {
            "state" => StartFrom::State,
            "home" => StartFrom::Home,
            other => {
                c.fail("loop.start-from", format!("{other:?}"), "must be \"state\" or \"home\"");
                StartFrom::State
            }
        };
        let state_timeout_ms = c.positive("loop.state-timeout-ms", l.state_timeout_ms);
        if state_timeout_ms.is_finite() && state_timeout_ms > 0.0 {
            let min = period_ns as f64 * 1e-6;
            let what = "ms (one period to a second)";
            c.within("loop.state-timeout-ms", state_timeout_ms, min, plausible::STATE_TIMEOUT_MAX_MS, what);
        }
        let state_timeout_ns = (state_timeout_ms * 1e6) as u64;
        let stall_timeout_ms = c.positive("loop.stall-timeout-ms", l.stall_timeout_ms);
        if stall_timeout_ms.is_finite() && stall_timeout_ms > 0.0 {
            let min = period_ns as f64 * 1e-6;
            let what = "ms (one period to a second; the commanded path keeps 1024 commands)";
            c.within("loop.stall-timeout-ms", stall_timeout_ms, min, plausible::STALL_TIMEOUT_MAX_MS, what);
        }
        let stall_timeout_ns = (stall_timeout_ms * 1e6) as u64;
        let mut home = Joints::zeros();
        if let Some(h) = l.home {
            for (i, v) in h.into_iter().enumerate() {
                let (bound, what) = position_bound(i);
                if !v.is_finite() {
                    c.fail(&format!("loop.home[{i}]"), v, "must be finite");
                } else {
                    c.within(&format!("loop.home[{i}]"), v, -bound, bound, what);
                }
                home[i] = to_internal(i, v);
            }
        }
        // The name was checked above (and is blamed there); what is left is the prefix's fault.
        if name_ok {
            match messages::ServiceNames::new(&self.io.service_prefix, &self.name) {
                Ok(_) => {}
                Err(messages::ServiceNameError::TooLong { len, max, .. }) => c.fail(
                    "io.service-prefix",
                    format!("{:?}", self.io.service_prefix),
                    &format!("makes a service name {len} bytes long; iceoryx2 accepts at most {max}"),
                ),
                Err(_) => c.fail(
                    "io.service-prefix",
                    format!("{:?}", self.io.service_prefix),
                    "must be non-empty, use only A-Z a-z 0-9 _ . - /, and not start or end with / nor contain //",
                ),
            }
        }

        let r = &self.remote;
        if r.accept_commands && !r.enabled {
            c.fail("remote.accept-commands", "true", "needs remote.enabled = true");
        }
        let setpoint_every = match r.setpoint_every {
            None => 1,
            Some(n) if (1..=plausible::SETPOINT_EVERY_MAX).contains(&n) => n as u64,
            Some(n) => {
                c.fail(
                    "remote.setpoint-every",
                    n,
                    &format!("must be between 1 and {} setpoints", plausible::SETPOINT_EVERY_MAX),
                );
                1
            }
        };
        if r.enabled && name_ok {
            if let Ok(names) = messages::ServiceNames::new(&self.io.service_prefix, &self.name) {
                if let Err(messages::ServiceNameError::TooLong { len, max, .. }) = names.remote() {
                    c.fail(
                        "remote.enabled",
                        "true",
                        &format!(
                            "the remote copies' names (PREFIX/NAME/remote/TOPIC) would be {len} bytes long; iceoryx2 accepts at most {max}: shorten io.service-prefix or name"
                        ),
                    );
                }
            }
        }
        let remote = RemoteConfig { enabled: r.enabled, accept_commands: r.accept_commands, setpoint_every };

        let manipulator = match Manipulator::new(arm, Wrist::new(offset), limits) {
            Ok(m) => Some(m),
            Err(e) => {
                if c.problems.is_empty() {
                    c.fail("arm/wrist/limits", "", &e.to_string());
                }
                None
            }
        };
        if let Some(m) = &manipulator {
            if c.problems.is_empty() {
                if let Err(e) = Solver::new(*m, solver) {
                    c.fail("solver/limits", "", &e.to_string());
                }
                // What the trajectory generator accepts: its rounding margin within 1 % of each
                // limit, a stop from full speed within 1e8 ticks (so `dujd run` never refuses a
                // file that `check-config` passed).
                let motion = MotionLimits { velocity, acceleration, jerk };
                if let Err(e) = otg::Generator::new(generator_limits(m, &motion), period_ns as f64 * 1e-9) {
                    c.fail(
                        "velocity/acceleration/jerk-limits",
                        "",
                        &format!("the trajectory generator refuses the motion limits: {e}"),
                    );
                }
                let mut h = home;
                if !m.wrap_into_limits(&mut h, 1e-9) {
                    c.fail(
                        "loop.home",
                        format!("{:?}", l.home.unwrap_or_default()),
                        "must lie within the joint limits",
                    );
                }
            }
        }
        match (manipulator, c.problems.is_empty()) {
            (Some(manipulator), true) => Ok(Config {
                path: path.to_owned(),
                name: self.name,
                manipulator,
                solver,
                damping,
                motion_limits: MotionLimits { velocity, acceleration, jerk },
                following_error,
                control_loop: LoopConfig {
                    rate_hz,
                    period_ns,
                    deadline_ns,
                    cpu,
                    priority,
                    lock_memory: l.lock_memory,
                    strict: l.strict,
                    stale_timeout_ns,
                    command_delay_ns,
                    command_delay_max_ns,
                    command_extrapolation_ns,
                    quaternion_tolerance,
                    status_every_ticks,
                    home,
                    start_from,
                    state_timeout_ns,
                    stall_timeout_ns,
                    deadline_log: PathBuf::from(&l.deadline_log),
                    summary_interval_ns,
                    tick_budget_ns,
                },
                service_prefix: self.io.service_prefix,
                remote,
            }),
            _ => Err(ConfigError::Invalid { path: path.to_owned(), problems: c.problems }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
[arm]
type = "articulated"
l1 = 0.23
l2 = 0.56
l3 = 0.555
l4 = 0.075
[wrist]
offset = 0.041
[limits]
q5 = [-90.0, 90.0]
q6 = [-90.0, 90.0]
[velocity-limits]
q1 = 180.0
q2 = 180.0
q3 = 180.0
q4 = 360.0
q5 = 360.0
q6 = 360.0
[acceleration-limits]
q1 = 229.0
q2 = 229.0
q3 = 229.0
q4 = 229.0
q5 = 229.0
q6 = 229.0
[jerk-limits]
q1 = 5730.0
q2 = 5730.0
q3 = 5730.0
q4 = 5730.0
q5 = 5730.0
q6 = 5730.0
"#;

    #[test]
    fn a_good_file_validates_with_defaults() {
        let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
        assert_eq!(c.control_loop.period_ns, 1_000_000);
        assert_eq!(c.control_loop.deadline_ns, 1_000_000);
        assert!((c.manipulator.limits().0[4].max - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn every_bad_value_is_named_with_key_value_and_rule() {
        let bad = GOOD.replace("l2 = 0.56", "l2 = -0.56").replace("q5 = [-90.0, 90.0]", "q5 = [90.0, -90.0]");
        let bad = format!("{bad}\n[solver]\neps = 0.0\n\n[loop]\nrate-hz = 0.0\n");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        // A bad rate is blamed once, not again through the rules that depend on it.
        assert!(!err.contains("status-rate-hz"), "{err}");
        assert!(err.contains("arm.l2 = -0.56 must be finite and > 0"), "{err}");
        assert!(err.contains("limits.q5 = [90, -90]"), "{err}");
        assert!(err.contains("solver.eps = 0 must be finite and > 0"), "{err}");
    }

    #[test]
    fn an_unknown_key_is_an_error_naming_it() {
        let bad = GOOD.replace("offset = 0.041", "ofset = 0.041");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("ofset"), "{err}");
    }

    #[test]
    fn the_tick_budget_defaults_to_a_fifth_of_the_period_and_must_fit_in_it() {
        let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
        assert_eq!(c.control_loop.tick_budget_ns, 200_000);
        let ok = Config::parse(&format!("{GOOD}\n[solver]\ntick-budget-us = 50.5\n"), Path::new("t.toml"))
            .unwrap();
        assert_eq!(ok.control_loop.tick_budget_ns, 50_500);
        for (value, shown) in
            [("0.0", "0"), ("-3.0", "-3"), ("nan", "NaN"), ("inf", "inf"), ("1000.5", "1000.5")]
        {
            let bad = format!("{GOOD}\n[solver]\ntick-budget-us = {value}\n");
            let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
            assert!(
                err.contains(&format!(
                    "solver.tick-budget-us = {shown} must be finite, > 0 and <= the period (1000 µs)"
                )),
                "{err}"
            );
        }
    }

    #[test]
    fn nan_fails_positive_checks() {
        let bad = GOOD.replace("l3 = 0.555", "l3 = nan");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("arm.l3 = NaN"), "{err}");
    }

    #[test]
    fn the_command_path_settings_are_checked_against_the_period_and_the_stale_timeout() {
        let ok = Config::parse(GOOD, Path::new("g.toml")).unwrap();
        assert_eq!(ok.control_loop.command_delay_ns, 2_000_000, "default");
        assert_eq!(ok.control_loop.command_extrapolation_ns, 30_000_000, "default");
        assert_eq!(ok.control_loop.command_delay_max_ns, 20_000_000, "default");
        for (loop_table, expected) in [
            ("command-delay-ms = -1", "loop.command-delay-ms = -1 must be finite and >= 0"),
            (
                "rate-hz = 10000\ncommand-delay-ms = 52",
                "loop.command-delay-ms = 52 must be at most 512 periods, 51.2 ms",
            ),
            (
                "command-delay-max-ms = 1",
                "loop.command-delay-max-ms = 1 must be at least loop.command-delay-ms",
            ),
            (
                "command-delay-max-ms = 100",
                "loop.command-delay-max-ms = 100 must be shorter than loop.stale-timeout-ms",
            ),
            ("stall-timeout-ms = 0.01", "loop.stall-timeout-ms = 0.01 must be between 1 and 1000 ms"),
            (
                "stale-timeout-ms = 20\ncommand-delay-ms = 20\ncommand-extrapolation-ms = 5",
                "loop.command-delay-ms = 20 must be shorter than loop.stale-timeout-ms",
            ),
            ("command-extrapolation-ms = 100", "loop.command-extrapolation-ms = 100 must be shorter than"),
            ("command-extrapolation-ms = inf", "loop.command-extrapolation-ms = inf must be finite and >= 0"),
        ] {
            let bad = format!("{GOOD}\n[loop]\n{loop_table}\n");
            let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
            assert!(err.contains(expected), "missing {expected:?} in {err}");
        }
        let zero = format!("{GOOD}\n[loop]\ncommand-delay-ms = 0\ncommand-extrapolation-ms = 0\n");
        assert_eq!(Config::parse(&zero, Path::new("z.toml")).unwrap().control_loop.command_delay_ns, 0);
        let fixed = format!("{GOOD}\n[loop]\ncommand-delay-ms = 5\ncommand-delay-max-ms = 5\n");
        let fixed = Config::parse(&fixed, Path::new("f.toml")).unwrap().control_loop;
        assert_eq!((fixed.command_delay_ns, fixed.command_delay_max_ns), (5_000_000, 5_000_000));
    }

    #[test]
    fn absurd_but_finite_values_fail_with_key_value_and_range() {
        let bad = GOOD
            .replace("l1 = 0.23", "l1 = 1e308")
            .replace("l3 = 0.555", "l3 = 1e-9")
            .replace("offset = 0.041", "offset = 1e6");
        let bad = bad.replace(
            "[velocity-limits]\nq1 = 180.0\nq2 = 180.0",
            "[velocity-limits]\nq1 = 1e-300\nq2 = 1e300",
        );
        let bad = format!(
            "{bad}\n[loop]\ndeadline-us = 1e-6\nsummary-interval-s = 1e-12\nstale-timeout-ms = 1e9\n"
        );
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        for expected in [
            "arm.l1 = 1e308 must be between 0.0001 and 10 m (a plausible link length)",
            "arm.l3 = 1e-9 must be between 0.0001 and 10 m",
            "wrist.offset = 1000000 must be between 0 and 1 m",
            "velocity-limits.q1 = 1e-300 must be between 5.72958e-5 and 572958 deg/s (1e-6 to 10000 rad/s",
            "velocity-limits.q2 = 1e300 must be between",
            "loop.deadline-us = 1e-6 must be between 1 and 10000 µs",
            "loop.summary-interval-s = 1e-12 must be between 0.1 and 86400 s",
            "loop.stale-timeout-ms = 1000000000 must be between 1 and 60000 ms",
        ] {
            assert!(err.contains(expected), "missing {expected:?} in {err}");
        }
    }

    #[test]
    fn plausible_edges_pass() {
        let ok = GOOD.replace("offset = 0.041", "offset = 1.0").replace("l1 = 0.23", "l1 = 10.0");
        let ok = ok.replace("[velocity-limits]\nq1 = 180.0", "[velocity-limits]\nq1 = 0.001");
        let ok = format!("{ok}\n[loop]\ndeadline-us = 1.0\nsummary-interval-s = 0.1\n");
        Config::parse(&ok, Path::new("t.toml")).unwrap();
    }

    #[test]
    fn every_unknown_key_is_reported_with_its_line_and_dotted_key() {
        let bad =
            GOOD.replace("offset = 0.041", "ofset = 0.041").replace("l4 = 0.075", "l4 = 0.075\nl5 = 1.0");
        let bad = format!("{bad}\n[loop]\nrate-hz = \"fast\"\n");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.starts_with("b.toml: "), "{err}");
        assert!(err.contains("line 9, column 1: arm.l5: unknown field `l5`"), "{err}");
        assert!(err.contains("line 11, column 1: wrist.ofset: unknown field `ofset`"), "{err}");
        assert!(err.contains("line 38, column 11: loop.rate-hz: invalid type: string \"fast\""), "{err}");
        // `offset` is required: it is missing now, and said so after the unknown keys.
        assert!(err.contains("missing field `offset`"), "{err}");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_reported_together() {
        let bad = GOOD.replace("l2 = 0.56", "l2 = -0.56\ncolour = \"red\"");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("arm.colour: unknown field `colour`"), "{err}");
        assert!(err.contains("arm.l2 = -0.56 must be finite and > 0"), "{err}");
    }

    #[test]
    fn every_syntax_error_names_its_line() {
        let err =
            Config::parse("name = \"x\"\n[arm\ntype = 1\n", Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.starts_with("b.toml: line 2, column"), "{err}");
    }

    #[test]
    fn motion_limits_are_read_in_file_units_and_required_for_every_joint() {
        let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
        let m = c.motion_limits;
        assert!((m.velocity[0] - std::f64::consts::PI).abs() < 1e-12);
        assert!((m.acceleration[3] - 229f64.to_radians()).abs() < 1e-12);
        assert!((m.jerk[5] - 5730f64.to_radians()).abs() < 1e-12);
        assert!((c.following_error[0] - 5f64.to_radians()).abs() < 1e-12);
        assert_eq!(c.control_loop.start_from, StartFrom::State);
        assert_eq!(c.control_loop.state_timeout_ns, 50_000_000);
        let bad = GOOD
            .replace("q3 = 229.0\n", "")
            .replace("[jerk-limits]\nq1 = 5730.0", "[jerk-limits]\nq1 = -1.0");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("acceleration-limits.q3 = (missing) is required (deg/s²)"), "{err}");
        assert!(err.contains("jerk-limits.q1 = -1 must be finite and > 0"), "{err}");
        let absurd = GOOD.replace("[jerk-limits]\nq1 = 5730.0", "[jerk-limits]\nq1 = 1e300");
        let err = Config::parse(&absurd, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("jerk-limits.q1 = 1e300 must be between"), "{err}");
    }

    #[test]
    fn start_from_and_the_state_timeout_are_checked() {
        let home = format!("{GOOD}\n[loop]\nstart-from = \"home\"\nstate-timeout-ms = 5\n");
        let c = Config::parse(&home, Path::new("t.toml")).unwrap();
        assert_eq!(c.control_loop.start_from, StartFrom::Home);
        assert_eq!(c.control_loop.state_timeout_ns, 5_000_000);
        let bad = format!("{GOOD}\n[loop]\nstart-from = \"robot\"\nstate-timeout-ms = 0.0001\n");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("loop.start-from = \"robot\" must be \"state\" or \"home\""), "{err}");
        assert!(err.contains("loop.state-timeout-ms = 0.0001 must be between 1 and 1000 ms"), "{err}");
        let fe = format!("{GOOD}\n[following-error]\nq2 = 200.0\n");
        let err = Config::parse(&fe, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("following-error.q2 = 200 must be between"), "{err}");
    }

    #[test]
    fn a_long_name_is_blamed_on_name_not_the_prefix() {
        let bad = GOOD.replace("name = \"t\"", &format!("name = \"{}\"", "a".repeat(300)));
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("name = \"aaaa"), "{err}");
        assert!(err.contains("is 300 bytes long; at most 64 are allowed"), "{err}");
        assert!(!err.contains("io.service-prefix"), "{err}");
        let long_prefix = format!("{GOOD}\n[io]\nservice-prefix = \"{}\"\n", "p".repeat(300));
        let err = Config::parse(&long_prefix, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("io.service-prefix = \"pppp"), "{err}");
        assert!(err.contains("iceoryx2 accepts at most"), "{err}");
    }

    #[test]
    fn the_remote_section_is_off_by_default_and_checked() {
        let c = Config::parse(GOOD, Path::new("t.toml")).unwrap();
        assert_eq!(c.remote, RemoteConfig { enabled: false, accept_commands: false, setpoint_every: 1 });
        let on = format!("{GOOD}\n[remote]\nenabled = true\naccept-commands = true\nsetpoint-every = 10\n");
        let c = Config::parse(&on, Path::new("t.toml")).unwrap();
        assert_eq!(c.remote, RemoteConfig { enabled: true, accept_commands: true, setpoint_every: 10 });
        let bad = format!("{GOOD}\n[remote]\naccept-commands = true\nsetpoint-every = 0\n");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("remote.accept-commands = true needs remote.enabled = true"), "{err}");
        assert!(err.contains("remote.setpoint-every = 0 must be between 1 and 10000"), "{err}");
        let typo = format!("{GOOD}\n[remote]\nenable = true\n");
        let err = Config::parse(&typo, Path::new("b.toml")).unwrap_err().to_string();
        assert!(err.contains("remote.enable"), "{err}");
    }

    #[test]
    fn remote_copies_whose_names_would_be_too_long_are_refused() {
        // A prefix that fits the local names (longest: ".../joint_setpoint") but not the
        // remote copies (".../remote/joint_setpoint").
        let max = match messages::ServiceNames::new(&"p".repeat(1000), "t") {
            Err(messages::ServiceNameError::TooLong { max, .. }) => max,
            other => panic!("{other:?}"),
        };
        let prefix = "p".repeat(max - "/t/joint_setpoint".len());
        let fits = format!("{GOOD}\n[io]\nservice-prefix = \"{prefix}\"\n");
        assert!(Config::parse(&fits, Path::new("t.toml")).is_ok());
        let err = Config::parse(&format!("{fits}\n[remote]\nenabled = true\n"), Path::new("b.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("remote.enabled = true") && err.contains("iceoryx2 accepts at most"), "{err}");
    }
}
