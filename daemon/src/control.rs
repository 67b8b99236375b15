//! One tick of the controller, pure: given the workspace, the time and the newest command (if
//! one arrived), produce the setpoint to publish. No I/O, no clock, no allocation, no locks:
//! the run loop wraps it, and tests drive it directly.
//!
//! Per tick: validate the command (finite, unit quaternion within tolerance) → solve the branch
//! followed last tick with the bounded Position/Orientation Iteration (the fast path) → if that
//! fails or jumps, the full solve of every branch, as a resumable [`SolveJob`] → take the
//! converged solution nearest the previous setpoint (revolute joints unwrapped to the
//! 2π-equivalent nearest it) → if `|det J|` there is below the threshold, move by the damped
//! least-squares step from the previous setpoint instead → clamp to the position limits, then
//! scale the whole step by one factor so no joint exceeds its velocity limit (the direction is
//! kept). When the command is stale, rejected or unreachable, the last good setpoint is held and
//! the status says why.
//!
//! # The tick never waits on a slow solve
//!
//! The full solve's cost depends on the pose. The tick runs units of the job (each a few µs at
//! most) while the caller's budget check says yes (the run loop reads the clock against the
//! wake plus `solver.tick-budget-us` less a reserve, see `run::solve_window_end`; tests pass a
//! mock), always at least one unit so that a job progresses even when the budget is gone
//! before it starts. An unfinished job holds the
//! last setpoint with status [`SetpointStatus::Solving`] and goes on next tick; a command with a
//! different pose restarts it (the same pose re-sent under a newer seq continues it). The
//! controller counts the ticks that ran out of budget and the solves that took more than one
//! tick, and reports each of those in [`Decision::solve`] for the deadline log.

use kinematics::dls::damped_step;
use kinematics::{jacobian_det, DampingSchedule, Joints, Manipulator, Method, Pose, SolveJob, Solver};
use messages::{JointSetpoint, PoseCommand, SetpointStatus};

use crate::config::Config;

/// Squared joint-space distance (rad², angles modulo 2π) from the previous setpoint, or from the
/// previous solution of the branch, within which the tracked branch's
/// solution is taken without solving the others: far more than a tick's motion, far less than
/// the distance between branches.
const TRACK_DISTANCE: f64 = 0.25;

fn joint_distance(a: &Joints, b: &Joints) -> f64 {
    (0..6).map(|i| kinematics::wrap_pi(a[i] - b[i]).powi(2)).sum()
}

/// Why a command was rejected (a `Copy` code, so rejecting never allocates).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Position has a NaN or infinity.
    NonFinitePosition,
    /// Quaternion has a NaN or infinity.
    NonFiniteQuaternion,
    /// Quaternion norm outside 1 ± tolerance (a zero quaternion included).
    QuaternionNorm,
}

impl Rejection {
    /// Human text, for the logger.
    pub fn as_str(self) -> &'static str {
        match self {
            Rejection::NonFinitePosition => "non-finite position",
            Rejection::NonFiniteQuaternion => "non-finite quaternion",
            Rejection::QuaternionNorm => "quaternion norm not 1 within tolerance",
        }
    }
}

/// Counters kept by the controller.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Commands rejected as malformed.
    pub rejected: u64,
    /// Commands no branch could reach.
    pub unreachable: u64,
    /// Ticks spent holding because the command was stale.
    pub stale_ticks: u64,
    /// The last rejection's reason.
    pub last_rejection: Option<Rejection>,
    /// Full solves begun (the fast path failed, or there was no branch to follow).
    pub full_solves: u64,
    /// Ticks that ended with a full solve unfinished because the budget ran out.
    pub solve_overrun_ticks: u64,
    /// Full solves that completed in more than one tick.
    pub multi_tick_solves: u64,
    /// Full solves abandoned unfinished because a command with another pose arrived.
    pub superseded_solves: u64,
    /// The most ticks a completed full solve took.
    pub longest_solve_ticks: u32,
}

/// A full solve that did not fit in one tick, for the deadline log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolveEvent {
    /// Seq of the command whose pose the job solved (the command that began it).
    pub command_seq: u64,
    /// Ticks the job ran (this one included).
    pub ticks: u32,
    /// Abandoned for a newer pose (`true`) or completed (`false`).
    pub superseded: bool,
}

/// The full solve in progress: which command began it, and for how many ticks it has run.
#[derive(Debug, Clone, Copy)]
struct Running {
    command_seq: u64,
    ticks: u32,
}

/// The controller's state and preallocated workspace.
#[derive(Debug)]
pub struct Controller {
    solver: Solver,
    /// The resumable full solve, preallocated once.
    job: SolveJob,
    /// `Some` while `job` is unfinished.
    running: Option<Running>,
    damping: DampingSchedule,
    velocity_limits: [f64; 6],
    period_s: f64,
    stale_timeout_ns: u64,
    quaternion_tolerance: f64,
    /// The last published joints.
    setpoint: Joints,
    /// The command being followed: pose, seq, stamp, when received (daemon clock).
    target: Option<(Pose, u64, u64, u64)>,
    /// The newest command was rejected: its seq and stamp (holding until a good one arrives).
    rejected: Option<(u64, u64)>,
    /// The branch the last setpoint followed: solved first next tick (all only if it fails).
    tracked: Option<kinematics::Branch>,
    /// The IK solution that branch gave last tick (before damping and limits): while the
    /// setpoint is still moving toward a far target under the velocity limit, the tracked
    /// solution stays where it was, far from the setpoint.
    solution: Option<Joints>,
    /// Seq of the last command counted as unreachable (count once per command).
    unreachable_seq: Option<u64>,
    counters: Counters,
}

/// What a tick decided, before sequence numbers and stamps are added.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The setpoint (seq, stamp_ns and published_ns left 0 for the caller; velocities and
    /// accelerations 0).
    pub setpoint: JointSetpoint,
    /// The status.
    pub status: SetpointStatus,
    /// A full solve that completed after more than one tick, or was abandoned, this tick.
    pub solve: Option<SolveEvent>,
}

impl Controller {
    /// Builds everything once, from a validated configuration.
    pub fn new(config: &Config) -> Self {
        let mut home = config.control_loop.home;
        config.manipulator.wrap_into_limits(&mut home, 1e-9);
        Self {
            solver: config.solver(),
            job: SolveJob::default(),
            running: None,
            damping: config.damping,
            velocity_limits: config.motion_limits.velocity,
            period_s: config.control_loop.period_ns as f64 * 1e-9,
            stale_timeout_ns: config.control_loop.stale_timeout_ns,
            quaternion_tolerance: config.control_loop.quaternion_tolerance,
            setpoint: home,
            target: None,
            rejected: None,
            tracked: None,
            solution: None,
            unreachable_seq: None,
            counters: Counters::default(),
        }
    }

    /// The manipulator.
    pub fn manipulator(&self) -> &Manipulator {
        self.solver.manipulator()
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The last setpoint's joints.
    pub fn joints(&self) -> Joints {
        self.setpoint
    }

    /// Checks a command from outside.
    pub fn validate(&self, c: &PoseCommand) -> Result<Pose, Rejection> {
        if !c.position_m.iter().all(|v| v.is_finite()) {
            return Err(Rejection::NonFinitePosition);
        }
        if !c.orientation_xyzw.iter().all(|v| v.is_finite()) {
            return Err(Rejection::NonFiniteQuaternion);
        }
        let norm = c.orientation_xyzw.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > self.quaternion_tolerance || norm.is_nan() {
            return Err(Rejection::QuaternionNorm);
        }
        Ok(Pose::from_quaternion(c.position_m, c.orientation_xyzw))
    }

    /// Whether a full solve is unfinished (it goes on next tick).
    pub fn solving(&self) -> bool {
        self.running.is_some()
    }

    /// One tick at daemon time `now_ns`, with the newest command received since the last tick.
    ///
    /// `within_budget` is asked before each unit of a full solve after the first (see the module
    /// docs); it answers whether this tick may still spend time on it. The run loop's check
    /// reads the clock; the controller itself never does.
    pub fn tick(
        &mut self,
        now_ns: u64,
        command: Option<&PoseCommand>,
        within_budget: &mut impl FnMut() -> bool,
    ) -> Decision {
        if let Some(c) = command {
            match self.validate(c) {
                Ok(pose) => {
                    self.target = Some((pose, c.seq, c.stamp_ns, now_ns));
                    self.rejected = None;
                }
                Err(reason) => {
                    self.counters.rejected += 1;
                    self.counters.last_rejection = Some(reason);
                    self.rejected = Some((c.seq, c.stamp_ns));
                    // Answer the rejected command itself.
                    return self.hold(SetpointStatus::Rejected, c.seq, c.stamp_ns, f64::NAN);
                }
            }
        }
        // Until a good command follows, every tick answers the newest (rejected) command.
        if let Some((seq, stamp)) = self.rejected {
            return self.hold(SetpointStatus::Rejected, seq, stamp, f64::NAN);
        }
        let Some((target, seq, stamp, received_ns)) = self.target else {
            return self.hold(SetpointStatus::Waiting, 0, 0, f64::NAN);
        };
        if now_ns.saturating_sub(received_ns) > self.stale_timeout_ns {
            self.counters.stale_ticks += 1;
            return self.hold(SetpointStatus::HoldingStale, seq, stamp, f64::NAN);
        }
        let previous = self.setpoint;
        // Fast path: the branch followed last tick, if it still converges close to the previous
        // setpoint; otherwise every branch, and the nearest converged one.
        let tracked =
            self.tracked.map(|b| self.solver.solve_branch(&target, Method::PositionOrientationIteration, b));
        let mut solve = None;
        let best = match tracked {
            Some(s)
                if s.converged()
                    && (joint_distance(&s.joints, &previous) < TRACK_DISTANCE
                        || self.solution.is_some_and(|q| joint_distance(&s.joints, &q) < TRACK_DISTANCE)) =>
            {
                Some(s)
            }
            _ => {
                // Only a completed full solve names the branch to follow again.
                self.tracked = None;
                // Go on with the job of this pose; a job of another pose is abandoned.
                let same_pose = self.running.is_some() && *self.job.target() == target;
                if !same_pose {
                    if let Some(r) = self.running {
                        self.counters.superseded_solves += 1;
                        solve =
                            Some(SolveEvent { command_seq: r.command_seq, ticks: r.ticks, superseded: true });
                    }
                    self.solver.begin(&mut self.job, &target);
                    self.counters.full_solves += 1;
                    self.running = Some(Running { command_seq: seq, ticks: 0 });
                }
                // At least one unit per tick, so that a job always progresses.
                let mut first = true;
                let done =
                    self.solver.resume(&mut self.job, || std::mem::take(&mut first) || within_budget());
                let Some(running) = self.running.as_mut() else {
                    debug_assert!(false, "a job is running here");
                    return self.hold(SetpointStatus::Solving, seq, stamp, f64::NAN);
                };
                running.ticks = running.ticks.saturating_add(1);
                let r = *running;
                if !done {
                    self.counters.solve_overrun_ticks += 1;
                    let mut d = self.hold(SetpointStatus::Solving, seq, stamp, f64::NAN);
                    d.solve = solve;
                    return d;
                }
                self.running = None;
                if r.ticks > 1 {
                    self.counters.multi_tick_solves += 1;
                    self.counters.longest_solve_ticks = self.counters.longest_solve_ticks.max(r.ticks);
                    solve =
                        Some(SolveEvent { command_seq: r.command_seq, ticks: r.ticks, superseded: false });
                }
                self.job.solutions().nearest_converged(&previous).copied()
            }
        };
        self.tracked = best.map(|s| s.branch);
        self.solution = best.map(|s| s.joints);
        let Some(best) = best else {
            // Close but out of budget: not converged; far (≥ 100 eps) from any solution:
            // unreachable. (The job holds this command's full solve: the fast path found none.)
            let cpe = self.job.solutions().closest().map_or(f64::INFINITY, |s| s.cpe_m);
            let status = if cpe < 100.0 * self.solver.options().eps {
                SetpointStatus::NotConverged
            } else {
                SetpointStatus::Unreachable
            };
            if self.unreachable_seq != Some(seq) {
                self.unreachable_seq = Some(seq);
                self.counters.unreachable += 1;
            }
            let mut d = self.hold(status, seq, stamp, cpe);
            d.solve = solve;
            return d;
        };
        let m = *self.solver.manipulator();
        let mut desired = best.joints;
        for i in 0..6 {
            if !m.is_prismatic(i) {
                desired[i] = kinematics::unwrap_near(desired[i], previous[i]);
            }
        }
        let mut status = SetpointStatus::Tracking;
        if jacobian_det(&m, &desired).abs() < self.damping.det_threshold {
            let step = damped_step(&m, &previous, &target, &self.damping);
            desired = previous + step.delta;
            status = SetpointStatus::Damped;
        }
        let mut flags = 0;
        // Position limits (revolute joints keep their unwrapped value when unlimited).
        for i in 0..6 {
            let l = m.limits().0[i];
            let clamped = desired[i].clamp(l.min, l.max);
            if clamped != desired[i] {
                desired[i] = clamped;
                flags |= JointSetpoint::FLAG_POSITION_LIMITED;
            }
        }
        // Velocity limits: one factor for all joints, so the direction is kept.
        let step = desired - previous;
        let mut scale: f64 = 1.0;
        for i in 0..6 {
            let max_step = self.velocity_limits[i] * self.period_s;
            if step[i].abs() > max_step {
                scale = scale.min(max_step / step[i].abs());
            }
        }
        if scale < 1.0 {
            desired = previous + step * scale;
            flags |= JointSetpoint::FLAG_MOTION_LIMITED;
        }
        self.setpoint = desired;
        let reached = m.forward(&desired);
        let cpe = (reached.position - target.position).norm();
        Decision {
            setpoint: JointSetpoint {
                command_seq: seq,
                command_stamp_ns: stamp,
                positions: desired.into(),
                cpe_m: cpe,
                det_j: jacobian_det(&m, &desired),
                status: status.as_u32(),
                branch: best.number,
                iterations: best.iterations + best.newton_iterations,
                flags,
                ..JointSetpoint::default()
            },
            status,
            solve,
        }
    }

    fn hold(&self, status: SetpointStatus, seq: u64, stamp: u64, cpe: f64) -> Decision {
        let m = self.solver.manipulator();
        Decision {
            setpoint: JointSetpoint {
                command_seq: seq,
                command_stamp_ns: stamp,
                positions: self.setpoint.into(),
                cpe_m: cpe,
                det_j: jacobian_det(m, &self.setpoint),
                status: status.as_u32(),
                ..JointSetpoint::default()
            },
            status,
            solve: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn config() -> Config {
        Config::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/articulated-fts.toml")))
            .unwrap()
    }

    fn controller() -> Controller {
        Controller::new(&config())
    }

    /// Without velocity limits a completed solve lands on its solution in one tick, so what
    /// follows is the fast path alone.
    fn unlimited_controller() -> Controller {
        let mut config = config();
        config.motion_limits.velocity = [f64::INFINITY; 6];
        Controller::new(&config)
    }

    /// A budget that allows nothing: the tick runs the one unit it always runs.
    fn no_budget() -> impl FnMut() -> bool {
        || false
    }

    const MS: u64 = 1_000_000;

    fn command(seq: u64, pose: &Pose) -> PoseCommand {
        PoseCommand {
            seq,
            stamp_ns: seq,
            position_m: pose.position.into(),
            orientation_xyzw: pose.quaternion_xyzw(),
            ..PoseCommand::default()
        }
    }

    #[test]
    fn waits_at_home_until_the_first_command() {
        let mut c = controller();
        let d = c.tick(0, None, &mut || true);
        assert_eq!(d.status, SetpointStatus::Waiting);
    }

    #[test]
    fn tracks_a_reachable_command_and_converges_to_it_under_the_velocity_limit() {
        let mut c = controller();
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let mut now = 0;
        let mut last = None;
        for k in 0..3000 {
            now += 1_000_000;
            let cmd = command(k, &target);
            let d = c.tick(now, Some(&cmd), &mut || true);
            assert!(matches!(d.status, SetpointStatus::Tracking | SetpointStatus::Damped), "{:?}", d.status);
            last = Some(d);
        }
        let d = last.unwrap();
        assert!(d.setpoint.cpe_m < 1e-5, "cpe {}", d.setpoint.cpe_m);
    }

    #[test]
    fn rejects_bad_commands_and_holds_the_last_setpoint() {
        let mut c = controller();
        let before = c.joints();
        for (k, (p, q)) in [
            ([f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            ([f64::INFINITY, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            ([0.5, 0.2, 0.5], [0.0, 0.0, 0.0, 0.0]),
            ([0.5, 0.2, 0.5], [0.0, 0.0, 0.0, 2.0]),
        ]
        .into_iter()
        .enumerate()
        {
            let cmd =
                PoseCommand { seq: k as u64, position_m: p, orientation_xyzw: q, ..PoseCommand::default() };
            let d = c.tick(k as u64, Some(&cmd), &mut || true);
            assert_eq!(d.status, SetpointStatus::Rejected);
            assert_eq!(c.joints(), before);
        }
        assert_eq!(c.counters().rejected, 4);
    }

    #[test]
    fn holds_when_the_command_is_stale_or_unreachable() {
        let mut c = controller();
        let far = Pose::from_quaternion([5.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]);
        let d = c.tick(0, Some(&command(1, &far)), &mut || true);
        assert_eq!(d.status, SetpointStatus::Unreachable);
        let near = c.manipulator().forward(&Joints::new(0.4, 1.7, -1.6, 2.2, 0.2, 0.9));
        c.tick(1_000_000, Some(&command(2, &near)), &mut || true);
        let d = c.tick(1_000_000 + 200_000_000, None, &mut || true);
        assert_eq!(d.status, SetpointStatus::HoldingStale);
    }

    #[test]
    fn with_a_generous_budget_a_full_solve_finishes_in_the_tick_that_began_it() {
        let mut c = unlimited_controller();
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let d = c.tick(MS, Some(&command(1, &target)), &mut || true);
        assert!(d.status.is_tracking(), "{:?}", d.status);
        assert_eq!(d.solve, None);
        let n = c.counters();
        assert_eq!((n.full_solves, n.solve_overrun_ticks, n.multi_tick_solves), (1, 0, 0));
        assert!(!c.solving());
    }

    #[test]
    fn with_no_budget_the_full_solve_holds_as_solving_then_completes_and_tracks() {
        let mut c = unlimited_controller();
        let home = c.joints();
        let target = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let cmd = command(7, &target);
        let mut budget = no_budget();
        let mut now = 0;
        let mut ticks = 0;
        let done = loop {
            now += MS;
            ticks += 1;
            assert!(ticks < 1000, "the job never completed");
            let d = c.tick(now, Some(&cmd), &mut budget);
            if d.status != SetpointStatus::Solving {
                break d;
            }
            // Holding the last setpoint, answering the command, nothing solved yet.
            assert_eq!(d.setpoint.positions, <[f64; 6]>::from(home));
            assert_eq!((d.setpoint.command_seq, d.setpoint.command_stamp_ns), (7, 7));
            assert_eq!(d.solve, None);
            assert_eq!(c.joints(), home);
            assert!(c.solving());
        };
        assert!(ticks > 1, "one unit a tick cannot finish a full solve at once");
        assert!(done.status.is_tracking(), "{:?}", done.status);
        assert!(done.setpoint.cpe_m < 1e-5, "cpe {}", done.setpoint.cpe_m);
        assert_eq!(done.solve, Some(SolveEvent { command_seq: 7, ticks, superseded: false }));
        let n = c.counters();
        assert_eq!(n.full_solves, 1);
        assert_eq!(n.solve_overrun_ticks, u64::from(ticks - 1));
        assert_eq!(n.multi_tick_solves, 1);
        assert_eq!(n.longest_solve_ticks, ticks);
        assert!(!c.solving());
        // Then the fast path follows the branch found: no more full solves, even on no budget.
        for k in 0..20 {
            now += MS;
            let d = c.tick(now, Some(&command(8 + k, &target)), &mut budget);
            assert!(d.status.is_tracking(), "{:?}", d.status);
            assert_eq!(d.solve, None);
        }
        assert_eq!(c.counters().full_solves, 1);
    }

    #[test]
    fn a_command_with_another_pose_restarts_the_running_solve() {
        let mut c = unlimited_controller();
        let a = c.manipulator().forward(&Joints::new(0.5, 1.6, -1.5, 2.0, 0.3, 0.8));
        let b = c.manipulator().forward(&Joints::new(-0.4, 1.4, -1.3, 1.8, -0.2, 0.4));
        let mut budget = no_budget();
        assert_eq!(c.tick(MS, Some(&command(1, &a)), &mut budget).status, SetpointStatus::Solving);
        // The same pose under a newer seq continues the job.
        let d = c.tick(2 * MS, Some(&command(2, &a)), &mut budget);
        assert_eq!((d.status, d.setpoint.command_seq, d.solve), (SetpointStatus::Solving, 2, None));
        assert_eq!(c.counters().full_solves, 1);
        // Another pose abandons it and begins a new one.
        let d = c.tick(3 * MS, Some(&command(3, &b)), &mut budget);
        assert_eq!((d.status, d.setpoint.command_seq), (SetpointStatus::Solving, 3));
        assert_eq!(d.solve, Some(SolveEvent { command_seq: 1, ticks: 2, superseded: true }));
        let n = c.counters();
        assert_eq!((n.full_solves, n.superseded_solves), (2, 1));
        let mut now = 3 * MS;
        let mut ticks = 1;
        let done = loop {
            now += MS;
            ticks += 1;
            assert!(ticks < 1000, "the job never completed");
            let d = c.tick(now, Some(&command(3, &b)), &mut budget);
            if d.status != SetpointStatus::Solving {
                break d;
            }
        };
        // The result solves the newer pose.
        assert!(done.status.is_tracking(), "{:?}", done.status);
        assert_eq!(done.setpoint.command_seq, 3);
        let reached = c.manipulator().forward(&c.joints());
        assert!((reached.position - b.position).norm() < 1e-5);
        assert_eq!(done.solve, Some(SolveEvent { command_seq: 3, ticks, superseded: false }));
        assert_eq!(c.counters().multi_tick_solves, 1);
    }

    #[test]
    fn an_unreachable_pose_found_after_several_ticks_holds_as_unreachable() {
        let mut c = controller();
        let far = Pose::from_quaternion([5.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]);
        let mut budget = no_budget();
        let mut now = 0;
        let d = loop {
            now += MS;
            assert!(now < 1000 * MS, "the job never completed");
            let d = c.tick(now, Some(&command(1, &far)), &mut budget);
            if d.status != SetpointStatus::Solving {
                break d;
            }
        };
        assert_eq!(d.status, SetpointStatus::Unreachable);
        assert!(d.solve.is_some_and(|e| !e.superseded && e.ticks > 1));
        assert_eq!(c.counters().unreachable, 1);
    }
}
