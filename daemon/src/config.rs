//! Configuration: TOML files → validated types.
//!
//! `RawConfig` mirrors the file (`deny_unknown_fields`, kebab-case keys, so a typo is an
//! error); [`RawConfig::validate`] checks every value positively (so NaN fails) and returns a
//! [`Config`] whose values are not checked again downstream. Every error names the key, the
//! value and the rule, and all errors of a file are reported at once.
//!
//! Units in files: metres for lengths, degrees for angles (joint limits, home posture),
//! degrees/s and metres/s for velocity limits. Inside: metres and radians.

use std::fmt;
use std::path::{Path, PathBuf};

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
    /// Joint velocity limits.
    #[serde(default)]
    pub velocity_limits: RawJoints<f64>,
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
    /// Time a tick may spend on a full solve before it holds and resumes next tick (µs);
    /// default 20 % of the period.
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
    /// Allowed |‖q‖ − 1| for command quaternions.
    pub quaternion_tolerance: f64,
    /// LoopStatus rate (Hz).
    pub status_rate_hz: f64,
    /// Initial setpoint, held until the first command (deg / m per joint).
    pub home: Option<[f64; 6]>,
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
            quaternion_tolerance: 1e-3,
            status_rate_hz: 10.0,
            home: None,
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
    /// Quaternion norm tolerance.
    pub quaternion_tolerance: f64,
    /// Ticks between LoopStatus messages.
    pub status_every_ticks: u64,
    /// Initial setpoint (rad / m).
    pub home: Joints,
    /// Deadline log.
    pub deadline_log: PathBuf,
    /// Summary interval, ns.
    pub summary_interval_ns: u64,
    /// Time a tick may spend on a full solve, ns (`solver.tick-budget-us`; ≤ the period).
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
    /// Per joint (rad/s or m/s); infinite = none.
    pub velocity_limits: [f64; 6],
    /// The loop.
    pub control_loop: LoopConfig,
    /// Service prefix.
    pub service_prefix: String,
}

impl Config {
    /// Reads, parses and validates a file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { path: path.to_owned(), message: e.to_string() })?;
        Self::parse(&text, path)
    }

    /// Parses and validates TOML text (`path` is used in messages).
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        let raw: RawConfig = toml::from_str(text)
            .map_err(|e| ConfigError::Parse { path: path.to_owned(), message: e.to_string() })?;
        raw.validate(path)
    }

    /// The solver built from this configuration.
    pub fn solver(&self) -> Solver {
        Solver::new(self.manipulator, self.solver).expect("validated configuration builds a solver")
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
            self.fail(key, v, "must be finite and > 0");
        }
        v
    }

    fn non_negative(&mut self, key: &str, v: f64) -> f64 {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(key, v, "must be finite and >= 0");
        }
        v
    }
}

impl RawConfig {
    /// Checks every value; all problems are reported together.
    pub fn validate(self, path: &Path) -> Result<Config, ConfigError> {
        let mut c = Checker { problems: Vec::new() };
        if self.name.is_empty()
            || !self.name.chars().all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
        {
            c.fail("name", format!("{:?}", self.name), "must be non-empty and use only A-Z a-z 0-9 - _ .");
        }
        let need = |c: &mut Checker, key: &str, v: Option<f64>| match v {
            Some(v) => c.positive(key, v),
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
                l4: c.non_negative("arm.l4", self.arm.l4.unwrap_or(0.0)),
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

        let mut limits = JointLimits::default();
        for (i, l) in self.limits.get().into_iter().enumerate() {
            if let Some([min, max]) = l {
                let key = format!("limits.q{}", i + 1);
                if !(min.is_finite() && max.is_finite() && min < max) {
                    c.fail(&key, format!("[{min}, {max}]"), "must be two finite numbers with min < max");
                } else {
                    limits.0[i] = JointLimit::new(to_internal(i, min), to_internal(i, max));
                }
            }
        }
        let mut velocity_limits = [f64::INFINITY; 6];
        for (i, v) in self.velocity_limits.get().into_iter().enumerate() {
            if let Some(v) = v {
                velocity_limits[i] = to_internal(i, c.positive(&format!("velocity-limits.q{}", i + 1), v));
            }
        }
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
            Some(us) => (c.positive("loop.deadline-us", us) * 1e3) as u64,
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
        let stale_timeout_ns = (c.positive("loop.stale-timeout-ms", l.stale_timeout_ms) * 1e6) as u64;
        let quaternion_tolerance = c.positive("loop.quaternion-tolerance", l.quaternion_tolerance);
        if quaternion_tolerance.is_finite() && quaternion_tolerance >= 0.5 {
            c.fail("loop.quaternion-tolerance", quaternion_tolerance, "must be < 0.5");
        }
        let status_rate = c.positive("loop.status-rate-hz", l.status_rate_hz);
        let status_every_ticks = if status_rate.is_finite() && status_rate > 0.0 && rate_hz.is_finite() {
            ((rate_hz / status_rate).round() as u64).max(1)
        } else {
            100
        };
        let summary_interval_ns = (c.positive("loop.summary-interval-s", l.summary_interval_s) * 1e9) as u64;
        if l.deadline_log.is_empty() {
            c.fail("loop.deadline-log", "\"\"", "must be a file path");
        }
        let mut home = Joints::zeros();
        if let Some(h) = l.home {
            for (i, v) in h.into_iter().enumerate() {
                if !v.is_finite() {
                    c.fail(&format!("loop.home[{i}]"), v, "must be finite");
                }
                home[i] = to_internal(i, v);
            }
        }
        if messages::ServiceNames::new(&self.io.service_prefix, &self.name).is_err() {
            c.fail(
                "io.service-prefix",
                format!("{:?}", self.io.service_prefix),
                "must be non-empty, use only A-Z a-z 0-9 _ . - /, and not start or end with /",
            );
        }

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
                velocity_limits,
                control_loop: LoopConfig {
                    rate_hz,
                    period_ns,
                    deadline_ns,
                    cpu,
                    priority,
                    lock_memory: l.lock_memory,
                    strict: l.strict,
                    stale_timeout_ns,
                    quaternion_tolerance,
                    status_every_ticks,
                    home,
                    deadline_log: PathBuf::from(&l.deadline_log),
                    summary_interval_ns,
                    tick_budget_ns,
                },
                service_prefix: self.io.service_prefix,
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
        let bad = format!("{bad}\n[solver]\neps = 0.0\n");
        let err = Config::parse(&bad, Path::new("b.toml")).unwrap_err().to_string();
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
}
