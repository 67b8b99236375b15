//! Validation: [`RawConfig::validate`] checks every value positively (so NaN fails) and builds a
//! [`Config`]. One function per table, each recording what it finds in [`Problems`] and
//! returning its values in internal units; the rules that span tables (the manipulator, the
//! solver, the generator, home within the limits) run last, each once the tables it reads
//! passed (so a broken rule is reported with every other one, and blamed once). Where a
//! library owns a rule (the solver options' ranges, the service names' length, the generator's
//! acceptance of the limits) it is asked, not repeated here.

use std::path::{Path, PathBuf};

use kinematics::clearance::Obstacles;
use kinematics::{
    Arm, ArmKind, DampingSchedule, Frames, JointLimit, JointLimits, Joints, KinematicsError, Manipulator,
    Solver, SolverOptions, Wrist,
};

use crate::cell::{self, Collision, Fence, JointGuard, TwistLimits};
use crate::config::{generator_limits, LoopConfig, MotionLimits, RemoteConfig, StartFrom};
use crate::error::ConfigError;
use crate::fixed_array::FixedArray;
use crate::plausible;
use crate::problems::{num, show, Problems};
use crate::raw::{
    RawArm, RawConfig, RawJoints, RawLoop, RawRemote, RawSingularity, RawSolver, DEFAULT_COMMAND_DELAY_MAX_MS,
};
use crate::Config;

impl RawConfig {
    /// Checks every value; all problems are reported together: every table's own rules, and
    /// each rule across tables whenever the parts it reads passed theirs (home within the
    /// limits needs only the position limits and the arm's type, not the motion limits).
    pub fn validate(self, path: &Path) -> Result<Config, ConfigError> {
        let mut p = Problems::default();
        let name_ok = check_name(&mut p, &self.name);
        let (arm, arm_ok) = p.passes(|p| arm(p, &self.arm));
        let units = JointUnits { kind: arm.unwrap_or(Arm::Cartesian).kind() };
        let (offset, offset_ok) = p.passes(|p| wrist_offset(p, self.wrist.offset));
        let (limits, limits_ok) = p.passes(|p| position_limits(p, &self.limits, units));
        let (motion, motion_ok) = p.passes(|p| motion_limits(p, &self, units));
        let following_error = following_error(&mut p, &self.following_error, units);
        let (solver, solver_ok) = p.passes(|p| solver_options(p, &self.solver));
        let (damping, det_threshold_ok) = damping(&mut p, &self.singularity);
        let control_loop = control_loop(&mut p, &self.control_loop, &self.solver);
        if name_ok {
            check_service_names(&mut p, &self.io.service_prefix, &self.name, self.remote.enabled);
        }
        let remote = remote(&mut p, &self.remote);
        let (home, home_ok) = p.passes(|p| home(p, &self.control_loop, units));
        let base =
            cell::frame(&mut p, "base", &self.base, plausible::BASE_OFFSET_MAX_M, "m (a plausible mount)");
        let (tool, tool_ok) = p.passes(|p| {
            cell::frame(p, "tool", &self.tool, plausible::TOOL_OFFSET_MAX_M, "m (a plausible tool)")
        });
        let frames = Frames::new(base, tool);
        let (twist, twist_ok) = p.passes(|p| cell::twist(p, &self.twist));
        let (joint_guard, guard_ok) =
            p.passes(|p| cell::joint_guard(p, &self.joint_guard, |i| units.is_prismatic(i)));
        let singularity_guard = cell::singularity_guard(
            &mut p,
            &self.singularity,
            det_threshold_ok.then_some(damping.det_threshold),
        );
        let (fence, fence_ok) = p.passes(|p| cell::fence(p, &self.fence));
        let (collision, collision_ok) = p.passes(|p| cell::collision(p, &self.collision));
        let built = across_tables(
            &mut p,
            Parts {
                arm: arm.filter(|_| arm_ok),
                units: arm.is_some().then_some(units),
                offset: offset_ok.then_some(offset),
                limits: limits_ok.then_some(limits),
                options: solver_ok.then_some(solver),
                motion: motion_ok.then_some(&motion),
                home: home_ok.then_some(home),
                raw_home: self.control_loop.home.unwrap_or_default().0,
                period_ns: valid_rate(self.control_loop.rate_hz).map(|_| control_loop.period_ns),
                frames: tool_ok.then_some(&frames),
                twist: twist_ok.then_some(&twist),
                joint_guard: guard_ok.then_some(&joint_guard),
                fence: fence_ok.then_some(fence.as_ref()),
                collision: collision_ok.then_some(&collision),
            },
        );
        match built {
            Some(solver) if p.is_empty() => Ok(Config {
                path: path.to_owned(),
                text: String::new(),
                name: self.name,
                solver,
                damping,
                motion_limits: motion,
                following_error,
                control_loop: LoopConfig { home, ..control_loop },
                service_prefix: self.io.service_prefix,
                remote,
                frames,
                twist,
                joint_guard,
                singularity_guard,
                fence,
                collision,
            }),
            _ => Err(ConfigError::Invalid { path: path.to_owned(), problems: p.into_vec() }),
        }
    }
}

/// Which joints are prismatic, and so which units a joint's values are written in.
#[derive(Debug, Clone, Copy)]
struct JointUnits {
    kind: ArmKind,
}

impl JointUnits {
    fn is_prismatic(self, i: usize) -> bool {
        i < 3 && self.kind.is_prismatic(i)
    }

    /// A position (limit, home) from file units (m or degrees) to internal ones.
    fn to_internal(self, i: usize, v: f64) -> f64 {
        if self.is_prismatic(i) {
            v
        } else {
            v.to_radians()
        }
    }

    /// The plausible bound of a position in file units, and what it is.
    fn position_bound(self, i: usize) -> (f64, &'static str) {
        if self.is_prismatic(i) {
            (plausible::PRISMATIC_MAX_M, "m (a plausible prismatic joint position)")
        } else {
            (plausible::REVOLUTE_MAX_DEG, "degrees (ten turns)")
        }
    }

    /// A rate's unit (`m/s`, `deg/s²`, ...) and whether it is in degrees.
    fn rate_unit(self, i: usize, per: &str) -> (String, bool) {
        if self.is_prismatic(i) {
            (format!("m{per}"), false)
        } else {
            (format!("deg{per}"), true)
        }
    }
}

/// `name`: non-empty, service-name characters, at most [`plausible::NAME_MAX_BYTES`]. Whether it
/// passed (the service names are checked only then, so the prefix is not blamed for it).
fn check_name(p: &mut Problems, name: &str) -> bool {
    if name.is_empty() || !name.chars().all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch)) {
        p.fail("name", format!("{name:?}"), "must be non-empty and use only A-Z a-z 0-9 - _ .");
        return false;
    }
    if name.len() > plausible::NAME_MAX_BYTES {
        let rule = format!("is {} bytes long; at most {} are allowed", name.len(), plausible::NAME_MAX_BYTES);
        p.fail("name", format!("{name:?}"), &rule);
        return false;
    }
    true
}

/// `[arm]`; `None` when its type is none of the five (its joints' units are then unknown).
fn arm(p: &mut Problems, raw: &RawArm) -> Option<Arm> {
    let link = |p: &mut Problems, key: &str, v: Option<f64>| match v {
        Some(v) => p.length(key, v),
        None => {
            p.fail(key, "(missing)", "is required for the articulated arm");
            1.0
        }
    };
    let links = [("arm.l1", raw.l1), ("arm.l2", raw.l2), ("arm.l3", raw.l3), ("arm.l4", raw.l4)];
    match raw.kind.as_str() {
        "cartesian" | "cylindrical-1" | "cylindrical-2" | "spherical" => {
            for (key, v) in links {
                if let Some(v) = v {
                    p.fail(key, v, &format!("is only used by the articulated arm, not {}", raw.kind));
                }
            }
            Some(match raw.kind.as_str() {
                "cartesian" => Arm::Cartesian,
                "cylindrical-1" => Arm::CylindricalI,
                "cylindrical-2" => Arm::CylindricalII,
                _ => Arm::Spherical,
            })
        }
        "articulated" => Some(Arm::Articulated {
            l1: link(p, "arm.l1", raw.l1),
            l2: link(p, "arm.l2", raw.l2),
            l3: link(p, "arm.l3", raw.l3),
            l4: {
                let l4 = p.non_negative("arm.l4", raw.l4.unwrap_or(0.0));
                if l4.is_finite() {
                    p.within("arm.l4", l4, 0.0, plausible::LINK_MAX_M, "m (a plausible link length)");
                }
                l4
            },
        }),
        other => {
            p.fail(
                "arm.type",
                format!("{other:?}"),
                "must be one of cartesian, cylindrical-1, cylindrical-2, spherical, articulated",
            );
            None
        }
    }
}

/// `wrist.offset`, m.
fn wrist_offset(p: &mut Problems, offset: f64) -> f64 {
    let offset = p.non_negative("wrist.offset", offset);
    if offset.is_finite() {
        p.within("wrist.offset", offset, 0.0, plausible::WRIST_OFFSET_MAX_M, "m (a plausible wrist offset)");
    }
    offset
}

/// `[limits]`: `[min, max]` per joint, in file units.
fn position_limits(p: &mut Problems, raw: &RawJoints<FixedArray<2>>, units: JointUnits) -> JointLimits {
    let mut limits = JointLimits::default();
    for (i, l) in raw.get().into_iter().enumerate() {
        let Some(FixedArray([min, max])) = l else { continue };
        let key = format!("limits.q{}", i + 1);
        let (bound, what) = units.position_bound(i);
        if !(min.is_finite() && max.is_finite() && min < max) {
            p.fail(&key, format!("[{min}, {max}]"), "must be two finite numbers with min < max");
        } else if !(min >= -bound && max <= bound) {
            let rule = format!("must lie between {} and {} {what}", num(-bound), num(bound));
            p.fail(&key, format!("[{min}, {max}]"), &rule);
        } else {
            limits.0[i] = JointLimit::new(units.to_internal(i, min), units.to_internal(i, max));
        }
    }
    limits
}

/// `[velocity-limits]`, `[acceleration-limits]`, `[jerk-limits]`: required for every joint.
fn motion_limits(p: &mut Problems, raw: &RawConfig, units: JointUnits) -> MotionLimits {
    let mut table = |name: &str, values: &RawJoints<f64>, range: (f64, f64), per: &str, what: &str| {
        p.per_joint(name, values, range, |i| units.rate_unit(i, per), what, None)
    };
    MotionLimits {
        velocity: table(
            "velocity-limits",
            &raw.velocity_limits,
            (plausible::VELOCITY_MIN, plausible::VELOCITY_MAX),
            "/s",
            "a plausible joint speed",
        ),
        acceleration: table(
            "acceleration-limits",
            &raw.acceleration_limits,
            (plausible::ACCELERATION_MIN, plausible::ACCELERATION_MAX),
            "/s²",
            "a plausible joint acceleration",
        ),
        jerk: table(
            "jerk-limits",
            &raw.jerk_limits,
            (plausible::JERK_MIN, plausible::JERK_MAX),
            "/s³",
            "a plausible joint jerk",
        ),
    }
}

/// `[following-error]`: per joint, default 5 degrees or 0.01 m.
fn following_error(p: &mut Problems, raw: &RawJoints<f64>, units: JointUnits) -> [f64; 6] {
    let default = |i: usize| {
        if units.is_prismatic(i) {
            (0.01, plausible::FOLLOWING_ERROR_MAX_M)
        } else {
            (5f64.to_radians(), plausible::FOLLOWING_ERROR_MAX_DEG.to_radians())
        }
    };
    p.per_joint(
        "following-error",
        raw,
        (1e-6, 0.0),
        |i| units.rate_unit(i, ""),
        "a plausible following-error bound",
        Some(&default),
    )
}

/// `[solver]`: the solver's own rules ([`SolverOptions::validate`], each option on its own so
/// that every bad one is reported), then the plausible ranges.
fn solver_options(p: &mut Problems, s: &RawSolver) -> SolverOptions {
    let d = SolverOptions::default();
    let complete_search = match (s.complete_search, s.newton_iterations) {
        (Some(on), None) => on,
        (None, None) => d.complete_search,
        (None, Some(n)) if n <= 100 => n > 0,
        (None, Some(n)) => {
            let rule =
                "must be <= 100 (0 = the paper's iteration alone; the old name of solver.complete-search)";
            p.fail("solver.newton-iterations", n, rule);
            d.complete_search
        }
        (Some(on), Some(n)) => {
            let rule = "is the old name of solver.complete-search: give only complete-search";
            p.fail("solver.newton-iterations", n, rule);
            on
        }
    };
    let options = SolverOptions {
        eps: s.eps,
        max_iterations: s.max_iterations,
        complete_search,
        orientation_tolerance: s.orientation_tolerance,
        zero_offset_shift: s.zero_offset_shift,
        ..d
    };
    let each = [
        ("solver.eps", SolverOptions { eps: s.eps, ..d }),
        ("solver.max-iterations", SolverOptions { max_iterations: s.max_iterations, ..d }),
        (
            "solver.orientation-tolerance",
            SolverOptions { orientation_tolerance: s.orientation_tolerance, ..d },
        ),
        ("solver.zero-offset-shift", SolverOptions { zero_offset_shift: s.zero_offset_shift, ..d }),
    ];
    let mut passed = [true; 4];
    for ((key, alone), ok) in each.into_iter().zip(&mut passed) {
        if let Err(KinematicsError::BadOption { value, rule, .. }) = alone.validate() {
            p.fail(key, show(value), rule);
            *ok = false;
        }
    }
    let [eps_ok, _, orientation_ok, shift_ok] = passed;
    if eps_ok {
        p.within(
            "solver.eps",
            s.eps,
            plausible::EPS_MIN_M,
            plausible::EPS_MAX_M,
            "m (a plausible tolerance)",
        );
    }
    if orientation_ok {
        let max = plausible::ORIENTATION_TOLERANCE_MAX;
        p.within("solver.orientation-tolerance", s.orientation_tolerance, 0.0, max, "(the sine of an angle)");
    }
    if shift_ok {
        let max = plausible::SHIFT_MAX_M;
        p.within(
            "solver.zero-offset-shift",
            s.zero_offset_shift,
            -max,
            max,
            "m (of the wrist offset's order)",
        );
    }
    options
}

/// `[singularity]`'s damping, and whether `det-threshold` passed (the twist guard's defaults
/// and rule are relative to it).
fn damping(p: &mut Problems, raw: &RawSingularity) -> (DampingSchedule, bool) {
    let (det_threshold, det_threshold_ok) =
        p.passes(|p| p.positive("singularity.det-threshold", raw.det_threshold));
    let lambda_max = p.positive("singularity.lambda-max", raw.lambda_max);
    (DampingSchedule { det_threshold, lambda_max }, det_threshold_ok)
}

/// The loop's rate when it is valid: a whole number of Hz from 1 to 20000 (the rules that
/// depend on it are checked only then). Whole, as `LoopStatus.rate_hz` (a `u32`) and the
/// deadline log report it: 1000.5 would be published as 1001.
fn valid_rate(rate_hz: f64) -> Option<f64> {
    ((plausible::RATE_MIN_HZ..=plausible::RATE_MAX_HZ).contains(&rate_hz) && rate_hz.fract() == 0.0)
        .then_some(rate_hz)
}

/// The loop's period as far as it is known, ns: both ends the period for a valid rate; for an
/// invalid one, the shortest and the longest a valid rate has, so that a rule relative to the
/// period (a timeout of at least one period, a deadline of at most ten) blames only a value
/// that no rate would make right, and the rate is blamed alone for the rest.
#[derive(Debug, Clone, Copy)]
struct Period {
    shortest_ns: u64,
    longest_ns: u64,
}

impl Period {
    fn of(rate_hz: Option<f64>) -> Self {
        let ns = |rate_hz: f64| (1e9 / rate_hz).round() as u64;
        match rate_hz {
            Some(rate_hz) => Self { shortest_ns: ns(rate_hz), longest_ns: ns(rate_hz) },
            None => Self { shortest_ns: ns(plausible::RATE_MAX_HZ), longest_ns: ns(plausible::RATE_MIN_HZ) },
        }
    }

    fn shortest_ms(self) -> f64 {
        self.shortest_ns as f64 * 1e-6
    }
}

/// `[loop]` and `solver.tick-budget-us` (home is checked and converted with the joints' units:
/// [`home`]).
fn control_loop(p: &mut Problems, l: &RawLoop, s: &RawSolver) -> LoopConfig {
    let rate_hz = l.rate_hz;
    if valid_rate(rate_hz).is_none() {
        let rule = "must be a whole number of Hz between 1 and 20000 (LoopStatus.rate_hz is an integer)";
        p.fail("loop.rate-hz", show(rate_hz), rule);
    }
    let period = Period::of(valid_rate(rate_hz));
    // The period the configuration holds (a valid rate's; the default rate's otherwise).
    let period_ns = valid_rate(rate_hz).map_or(1_000_000, |_| period.shortest_ns);
    let stale_timeout_ms = p.positive("loop.stale-timeout-ms", l.stale_timeout_ms);
    if stale_timeout_ms.is_finite() && stale_timeout_ms > 0.0 {
        let (min, max) = (period.shortest_ms(), plausible::STALE_TIMEOUT_MAX_MS);
        p.within("loop.stale-timeout-ms", stale_timeout_ms, min, max, "ms (one period to a minute)");
    }
    let path = command_path(p, l, period, stale_timeout_ms);
    let status_rate = p.positive("loop.status-rate-hz", l.status_rate_hz);
    let status_every_ticks = match valid_rate(rate_hz) {
        Some(rate_hz) if status_rate.is_finite() && status_rate > 0.0 => {
            let what = "Hz (one a minute to one per tick, loop.rate-hz)";
            p.within("loop.status-rate-hz", status_rate, plausible::STATUS_RATE_MIN_HZ, rate_hz, what);
            ((rate_hz / status_rate).round() as u64).max(1)
        }
        _ => 100,
    };
    let quaternion_tolerance = p.positive("loop.quaternion-tolerance", l.quaternion_tolerance);
    if quaternion_tolerance.is_finite() && quaternion_tolerance >= 0.5 {
        p.fail("loop.quaternion-tolerance", quaternion_tolerance, "must be < 0.5");
    }
    let summary_interval_s = p.positive("loop.summary-interval-s", l.summary_interval_s);
    if summary_interval_s.is_finite() && summary_interval_s > 0.0 {
        let (min, max) = (plausible::SUMMARY_INTERVAL_MIN_S, plausible::SUMMARY_INTERVAL_MAX_S);
        p.within("loop.summary-interval-s", summary_interval_s, min, max, "s (a summary record is ~0.5 kB)");
    }
    if l.deadline_log.is_empty() {
        p.fail("loop.deadline-log", "\"\"", "must be a file path");
    }
    if l.record.as_deref() == Some("") {
        p.fail("loop.record", "\"\"", "must be a file path (leave the key out to record nothing)");
    }
    let start_from = p
        .choice("loop.start-from", &l.start_from, &[("state", StartFrom::State), ("home", StartFrom::Home)])
        .unwrap_or(StartFrom::State);
    let timeout = |p: &mut Problems, key: &str, v: f64, max: f64, what: &str| {
        let v = p.positive(key, v);
        if v.is_finite() && v > 0.0 {
            p.within(key, v, period.shortest_ms(), max, what);
        }
        (v * 1e6) as u64
    };
    let state_timeout_ns = timeout(
        p,
        "loop.state-timeout-ms",
        l.state_timeout_ms,
        plausible::STATE_TIMEOUT_MAX_MS,
        "ms (one period to a second)",
    );
    let stall_timeout_ns = timeout(
        p,
        "loop.stall-timeout-ms",
        l.stall_timeout_ms,
        plausible::STALL_TIMEOUT_MAX_MS,
        "ms (one period to a second)",
    );
    LoopConfig {
        rate_hz,
        period_ns,
        deadline_ns: deadline(p, l.deadline_us, period_ns, period),
        cpu: cpu(p, l.cpu),
        priority: priority(p, l.priority),
        lock_memory: l.lock_memory,
        strict: l.strict,
        stale_timeout_ns: (stale_timeout_ms * 1e6) as u64,
        command_delay_ns: path.delay_ns,
        command_delay_max_ns: path.delay_max_ns,
        command_extrapolation_ns: path.extrapolation_ns,
        quaternion_tolerance,
        status_every_ticks,
        home: Joints::zeros(),
        start_from,
        state_timeout_ns,
        stall_timeout_ns,
        deadline_log: PathBuf::from(&l.deadline_log),
        record: l.record.as_ref().map(PathBuf::from),
        summary_interval_ns: (summary_interval_s * 1e9) as u64,
        tick_budget_ns: tick_budget(p, s.tick_budget_us, period_ns, period),
    }
}

/// `loop.home`: finite and plausible per joint, in internal units (within the joint limits:
/// [`across_tables`]).
fn home(p: &mut Problems, l: &RawLoop, units: JointUnits) -> Joints {
    let mut home = Joints::zeros();
    for (i, v) in l.home.unwrap_or_default().0.into_iter().enumerate() {
        let (bound, what) = units.position_bound(i);
        if !v.is_finite() {
            p.fail(&format!("loop.home[{i}]"), v, "must be finite");
        } else {
            p.within(&format!("loop.home[{i}]"), v, -bound, bound, what);
        }
        home[i] = units.to_internal(i, v);
    }
    home
}

/// `solver.tick-budget-us`: within the period; default a fifth of it (`period_ns`).
fn tick_budget(p: &mut Problems, tick_budget_us: Option<f64>, period_ns: u64, period: Period) -> u64 {
    let Some(us) = tick_budget_us else { return period_ns / 5 };
    let period_us = period.longest_ns as f64 * 1e-3;
    if !(us.is_finite() && us > 0.0 && us <= period_us) {
        let rule = format!("must be finite, > 0 and <= the period ({period_us} µs)");
        p.fail("solver.tick-budget-us", us, &rule);
    }
    (us * 1e3) as u64
}

/// `loop.deadline-us`: 1 µs to 10 periods; default the period (`period_ns`).
fn deadline(p: &mut Problems, deadline_us: Option<f64>, period_ns: u64, period: Period) -> u64 {
    let Some(us) = deadline_us else { return period_ns };
    let us = p.positive("loop.deadline-us", us);
    if us.is_finite() && us > 0.0 {
        let period_us = period.longest_ns as f64 * 1e-3;
        let max = plausible::DEADLINE_MAX_PERIODS * period_us;
        let what = format!("µs (1 µs to {} periods of {period_us} µs)", plausible::DEADLINE_MAX_PERIODS);
        p.within("loop.deadline-us", us, plausible::DEADLINE_MIN_US, max, &what);
    }
    (us * 1e3) as u64
}

/// `loop.cpu`.
fn cpu(p: &mut Problems, cpu: Option<i64>) -> Option<usize> {
    match cpu {
        Some(cpu) if (0..1024).contains(&cpu) => Some(cpu as usize),
        Some(cpu) => {
            p.fail("loop.cpu", cpu, "must be a CPU index between 0 and 1023");
            None
        }
        None => None,
    }
}

/// `loop.priority`.
fn priority(p: &mut Problems, priority: Option<i64>) -> Option<i32> {
    match priority {
        Some(prio) if (1..=99).contains(&prio) => Some(prio as i32),
        Some(prio) => {
            p.fail("loop.priority", prio, "must be a SCHED_FIFO priority between 1 and 99");
            None
        }
        None => None,
    }
}

/// The commanded path's delays and extrapolation, ns.
struct CommandPath {
    delay_ns: u64,
    delay_max_ns: u64,
    extrapolation_ns: u64,
}

/// `loop.command-delay-ms`, `loop.command-delay-max-ms`, `loop.command-extrapolation-ms`: each
/// finite, >= 0, shorter than the stale timeout; the delays within the path's knots.
fn command_path(p: &mut Problems, l: &RawLoop, period: Period, stale_timeout_ms: f64) -> CommandPath {
    let max_delay_ms = plausible::COMMAND_DELAY_MAX_PERIODS as f64 * period.longest_ns as f64 * 1e-6;
    let stale_ok = stale_timeout_ms.is_finite();
    let delay = |p: &mut Problems, key: &str, v: f64| {
        if !(v.is_finite() && v >= 0.0) {
            p.fail(key, show(v), "must be finite and >= 0");
        } else if v > max_delay_ms {
            let rule = format!(
                "must be at most {} periods, {} ms (the daemon keeps that many commands of the path)",
                plausible::COMMAND_DELAY_MAX_PERIODS,
                num(max_delay_ms)
            );
            p.fail(key, show(v), &rule);
        } else if stale_ok && v >= stale_timeout_ms {
            p.fail(key, show(v), "must be shorter than loop.stale-timeout-ms (a command that old is stale)");
        }
        if v.is_finite() {
            (v.clamp(0.0, max_delay_ms) * 1e6) as u64
        } else {
            0
        }
    };
    let delay_ms = l.command_delay_ms;
    let delay_ns = delay(p, "loop.command-delay-ms", delay_ms);
    let default_max_ms = DEFAULT_COMMAND_DELAY_MAX_MS.max(delay_ms).min(max_delay_ms);
    let default_max_ms = if stale_ok { default_max_ms.min(stale_timeout_ms / 2.0) } else { default_max_ms };
    let delay_max_ms = l.command_delay_max_ms.unwrap_or(default_max_ms.max(delay_ms));
    let below_delay =
        delay_max_ms.is_finite() && delay_max_ms >= 0.0 && delay_ms.is_finite() && delay_max_ms < delay_ms;
    let delay_max_ns = if below_delay {
        let rule = "must be at least loop.command-delay-ms (the delay adapts between the two)";
        p.fail("loop.command-delay-max-ms", show(delay_max_ms), rule);
        delay_ns
    } else {
        delay(p, "loop.command-delay-max-ms", delay_max_ms).max(delay_ns)
    };
    let extrapolation_ms = l.command_extrapolation_ms;
    if !(extrapolation_ms.is_finite() && extrapolation_ms >= 0.0) {
        p.fail("loop.command-extrapolation-ms", show(extrapolation_ms), "must be finite and >= 0");
    } else if stale_ok && extrapolation_ms >= stale_timeout_ms {
        let rule = "must be shorter than loop.stale-timeout-ms (past it the command is stale)";
        p.fail("loop.command-extrapolation-ms", show(extrapolation_ms), rule);
    }
    let extrapolation_ns =
        if extrapolation_ms.is_finite() { (extrapolation_ms.max(0.0) * 1e6) as u64 } else { 0 };
    CommandPath { delay_ns, delay_max_ns, extrapolation_ns }
}

/// The service names (`io.service-prefix` with `name`), and their remote copies when enabled,
/// within iceoryx2's length limit ([`messages::ServiceNames`] owns the rule).
fn check_service_names(p: &mut Problems, prefix: &str, name: &str, remote: bool) {
    let names = match messages::ServiceNames::new(prefix, name) {
        Ok(names) => names,
        Err(messages::ServiceNameError::TooLong { len, max, .. }) => {
            let rule = format!("makes a service name {len} bytes long; iceoryx2 accepts at most {max}");
            p.fail("io.service-prefix", format!("{prefix:?}"), &rule);
            return;
        }
        Err(_) => {
            let rule =
                "must be non-empty, use only A-Z a-z 0-9 _ . - /, and not start or end with / nor contain //";
            p.fail("io.service-prefix", format!("{prefix:?}"), rule);
            return;
        }
    };
    if let (true, Err(messages::ServiceNameError::TooLong { len, max, .. })) = (remote, names.remote()) {
        let rule = format!(
            "the remote copies' names (PREFIX/NAME/remote/TOPIC) would be {len} bytes long; iceoryx2 accepts at most {max}: shorten io.service-prefix or name"
        );
        p.fail("remote.enabled", "true", &rule);
    }
}

/// `[remote]`.
fn remote(p: &mut Problems, r: &RawRemote) -> RemoteConfig {
    if r.accept_commands && !r.enabled {
        p.fail("remote.accept-commands", "true", "needs remote.enabled = true");
    }
    let setpoint_every = match r.setpoint_every {
        None => 1,
        Some(n) if (1..=plausible::SETPOINT_EVERY_MAX).contains(&n) => n as u64,
        Some(n) => {
            let rule = format!("must be between 1 and {} setpoints", plausible::SETPOINT_EVERY_MAX);
            p.fail("remote.setpoint-every", n, &rule);
            1
        }
    };
    RemoteConfig { enabled: r.enabled, accept_commands: r.accept_commands, setpoint_every }
}

/// The rules across tables, each run when the parts it reads passed their own rules: the
/// trajectory generator's acceptance of the motion limits (its rounding margin within 1 % of
/// each limit, a stop from full speed within 1e8 ticks: so `dujd run` never refuses a file that
/// `check-config` passed) and of the twist and jog filters built from `[twist]` and the motion
/// limits, the joint guard's margins inside every limited joint's range, home within the
/// limits, the manipulator (its limits admit a wrist solution family), the solver, and home
/// clear of the fence's and the self-collision guard's margins. The solver, when it was built.
fn across_tables(p: &mut Problems, parts: Parts<'_>) -> Option<Solver> {
    let Parts {
        arm,
        units,
        offset,
        limits,
        options,
        motion,
        home,
        raw_home,
        period_ns,
        frames,
        twist,
        joint_guard,
        fence,
        collision,
    } = parts;
    if let Some(period_ns) = period_ns {
        filters(p, period_ns as f64 * 1e-9, limits.as_ref(), motion, twist);
    }
    let joints = limits.zip(units);
    if let (Some(guard), Some((limits, units))) = (joint_guard, joints) {
        guard_margins(p, guard, &limits, units);
    }
    let home_inside = match (home, joints) {
        (Some(home), Some((limits, units))) => {
            let mut wrapped = home;
            let inside = limits.wrap_into(&mut wrapped, 1e-9, |i| units.is_prismatic(i));
            if !inside {
                p.fail("loop.home", format!("{raw_home:?}"), "must lie within the joint limits");
            }
            inside.then_some(wrapped)
        }
        _ => None,
    };
    let manipulator = match (arm, offset, limits) {
        (Some(arm), Some(offset), Some(limits)) => match Manipulator::new(arm, Wrist::new(offset), limits) {
            Ok(m) => Some(m),
            Err(e) => {
                p.fail("arm/wrist/limits", "", &e.to_string());
                None
            }
        },
        _ => None,
    };
    if let (Some(m), Some(home), Some(frames), Some(fence), Some(collision)) =
        (&manipulator, home_inside, frames, fence, collision)
    {
        home_clearance(p, m, &home, &raw_home, frames, fence, collision);
    }
    match (manipulator, options) {
        (Some(m), Some(options)) => {
            Solver::new(m, options).map_err(|e| p.fail("solver/limits", "", &e.to_string())).ok()
        }
        _ => None,
    }
}

/// The trajectory generator on the motion limits (with the position limits, when they passed),
/// the twist filter on `[twist]` and the jog filter on the motion limits, at the loop's period.
fn filters(
    p: &mut Problems,
    period_s: f64,
    limits: Option<&JointLimits>,
    motion: Option<&MotionLimits>,
    twist: Option<&TwistLimits>,
) {
    if let (Some(motion), Some(limits)) = (motion, limits) {
        if let Err(e) = dujd_otg::Generator::new(generator_limits(limits, motion), period_s) {
            let rule = format!("the trajectory generator refuses the motion limits: {e}");
            p.fail("velocity/acceleration/jerk-limits", "", &rule);
        }
    }
    if let Some(twist) = twist {
        if let Err(e) = dujd_otg::Generator::new(twist.filter_limits(), period_s) {
            let rule = format!("the twist filter (the generator run on the twist) refuses these limits: {e}");
            p.fail("twist", "", &rule);
        }
    }
    if let Some(motion) = motion {
        if let Err(e) = dujd_otg::Generator::new(cell::jog_filter_limits(motion), period_s) {
            let rule = format!(
                "the jog filter (the generator run on the joint velocities) refuses the motion limits: {e}"
            );
            p.fail("velocity/acceleration/jerk-limits", "", &rule);
        }
    }
}

/// The joint guard's margin leaves room in every limited joint's range.
fn guard_margins(p: &mut Problems, guard: &JointGuard, limits: &JointLimits, units: JointUnits) {
    for (i, l) in limits.0.iter().enumerate() {
        if l.min.is_finite() && l.max.is_finite() && 2.0 * guard.margin[i] >= l.max - l.min {
            let (key, value) = if units.is_prismatic(i) {
                ("joint-guard.margin-m", guard.margin[i])
            } else {
                ("joint-guard.margin-deg", guard.margin[i].to_degrees())
            };
            let rule =
                format!("leaves no room in joint {}'s range: twice the margin must be less than it", i + 1);
            p.fail(key, num(value), &rule);
        }
    }
}

/// Home (within the limits, `wrapped`) clear of the fence's and the self-collision guard's
/// margins.
fn home_clearance(
    p: &mut Problems,
    manipulator: &Manipulator,
    wrapped: &Joints,
    raw_home: &[f64; 6],
    frames: &Frames,
    fence: Option<&Fence>,
    collision: &Collision,
) {
    if fence.is_none() && !collision.enabled {
        return;
    }
    let obstacles = Obstacles {
        faces: fence.map_or(&[], |f| f.half_spaces.as_slice()),
        fixed: if collision.enabled { &collision.fixed } else { &[] },
        self_collision: collision.enabled,
        link_radius: collision.link_radius,
        tool_radius: collision.tool_radius,
    };
    let chain = manipulator.chain_points(wrapped, &frames.tool_point());
    let mut worst: Option<(f64, kinematics::clearance::Between, f64)> = None;
    manipulator.clearances(&chain, &obstacles, |between, d| {
        let margin = if between.is_fence() { fence.map_or(0.0, |f| f.margin) } else { collision.margin };
        if d < margin && worst.is_none_or(|(w, _, m)| d - margin < w - m) {
            worst = Some((d, between, margin));
        }
    });
    if let Some((d, between, margin)) = worst {
        let rule = format!(
            "puts {} {} m apart, inside the {} m margin: the arm must start clear of the fence and of itself",
            manipulator.describe(&between),
            num(d),
            num(margin)
        );
        p.fail("loop.home", format!("{raw_home:?}"), &rule);
    }
}

/// What [`across_tables`] checks together: each part `Some` only when it passed its own rules.
struct Parts<'a> {
    /// `[arm]`.
    arm: Option<Arm>,
    /// Which joints are prismatic (`arm.type` known).
    units: Option<JointUnits>,
    offset: Option<f64>,
    limits: Option<JointLimits>,
    options: Option<SolverOptions>,
    motion: Option<&'a MotionLimits>,
    /// `loop.home`, internal units.
    home: Option<Joints>,
    /// `loop.home` as written, for messages.
    raw_home: [f64; 6],
    /// The loop's period (`loop.rate-hz` valid).
    period_ns: Option<u64>,
    /// The frames (`[tool]` valid: home's clearance is at the tool point).
    frames: Option<&'a Frames>,
    twist: Option<&'a TwistLimits>,
    joint_guard: Option<&'a JointGuard>,
    fence: Option<Option<&'a Fence>>,
    collision: Option<&'a Collision>,
}
