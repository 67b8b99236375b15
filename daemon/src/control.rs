//! One tick of the controller, pure: given the workspace, the time and the newest command (if
//! one arrived), produce the setpoint to publish. No I/O, no clock, no allocation, no locks:
//! the run loop wraps it, and tests drive it directly.
//!
//! Per tick: validate the command (finite, unit quaternion within tolerance) → solve every
//! branch with the bounded Position/Orientation Iteration → take the converged solution nearest
//! the previous setpoint (revolute joints unwrapped to the 2π-equivalent nearest it) → if
//! `|det J|` there is below the threshold, move by the damped least-squares step from the
//! previous setpoint instead → clamp to the position limits, then scale the whole step by one
//! factor so no joint exceeds its velocity limit (the direction is kept). When the command is
//! stale, rejected or unreachable, the last good setpoint is held and the status says why.

use kinematics::dls::damped_step;
use kinematics::{jacobian_det, DampingSchedule, Joints, Manipulator, Method, Pose, Solutions, Solver};
use messages::{JointSetpoint, PoseCommand, SetpointStatus};

use crate::config::Config;

/// Squared joint-space distance (rad², angles modulo 2π) within which the tracked branch's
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
}

/// The controller's state and preallocated workspace.
#[derive(Debug)]
pub struct Controller {
    solver: Solver,
    solutions: Solutions,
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
    /// Seq of the last command counted as unreachable (count once per command).
    unreachable_seq: Option<u64>,
    counters: Counters,
}

/// What a tick decided, before sequence numbers and stamps are added.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The setpoint (seq and stamp_ns left 0 for the caller).
    pub setpoint: JointSetpoint,
    /// The status.
    pub status: SetpointStatus,
}

impl Controller {
    /// Builds everything once, from a validated configuration.
    pub fn new(config: &Config) -> Self {
        let mut home = config.control_loop.home;
        config.manipulator.wrap_into_limits(&mut home, 1e-9);
        Self {
            solver: config.solver(),
            solutions: Solutions::default(),
            damping: config.damping,
            velocity_limits: config.velocity_limits,
            period_s: config.control_loop.period_ns as f64 * 1e-9,
            stale_timeout_ns: config.control_loop.stale_timeout_ns,
            quaternion_tolerance: config.control_loop.quaternion_tolerance,
            setpoint: home,
            target: None,
            rejected: None,
            tracked: None,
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

    /// One tick at daemon time `now_ns`, with the newest command received since the last tick.
    pub fn tick(&mut self, now_ns: u64, command: Option<&PoseCommand>) -> Decision {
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
        let best = match tracked {
            Some(s) if s.converged() && joint_distance(&s.joints, &previous) < TRACK_DISTANCE => Some(s),
            _ => {
                self.solver.solve(&target, Method::PositionOrientationIteration, &mut self.solutions);
                self.solutions.nearest_converged(&previous).copied()
            }
        };
        self.tracked = best.map(|s| s.branch);
        let Some(best) = best else {
            // Close but out of budget: not converged; far (≥ 100 eps) from any solution:
            // unreachable. (`solutions` holds this tick's full solve: the fast path found none.)
            let cpe = self.solutions.closest().map_or(f64::INFINITY, |s| s.cpe_m);
            let status = if cpe < 100.0 * self.solver.options().eps {
                SetpointStatus::NotConverged
            } else {
                SetpointStatus::Unreachable
            };
            if self.unreachable_seq != Some(seq) {
                self.unreachable_seq = Some(seq);
                self.counters.unreachable += 1;
            }
            return self.hold(status, seq, stamp, cpe);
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
            flags |= JointSetpoint::FLAG_VELOCITY_LIMITED;
        }
        self.setpoint = desired;
        let reached = m.forward(&desired);
        let cpe = (reached.position - target.position).norm();
        Decision {
            setpoint: JointSetpoint {
                command_seq: seq,
                command_stamp_ns: stamp,
                joints: desired.into(),
                cpe_m: cpe,
                det_j: jacobian_det(&m, &desired),
                status: status.as_u32(),
                branch: best.number,
                iterations: best.iterations + best.newton_iterations,
                flags,
                ..JointSetpoint::default()
            },
            status,
        }
    }

    fn hold(&self, status: SetpointStatus, seq: u64, stamp: u64, cpe: f64) -> Decision {
        let m = self.solver.manipulator();
        Decision {
            setpoint: JointSetpoint {
                command_seq: seq,
                command_stamp_ns: stamp,
                joints: self.setpoint.into(),
                cpe_m: cpe,
                det_j: jacobian_det(m, &self.setpoint),
                status: status.as_u32(),
                ..JointSetpoint::default()
            },
            status,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn controller() -> Controller {
        let config =
            Config::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/articulated-fts.toml")))
                .unwrap();
        Controller::new(&config)
    }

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
        let d = c.tick(0, None);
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
            let d = c.tick(now, Some(&cmd));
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
            let d = c.tick(k as u64, Some(&cmd));
            assert_eq!(d.status, SetpointStatus::Rejected);
            assert_eq!(c.joints(), before);
        }
        assert_eq!(c.counters().rejected, 4);
    }

    #[test]
    fn holds_when_the_command_is_stale_or_unreachable() {
        let mut c = controller();
        let far = Pose::from_quaternion([5.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]);
        let d = c.tick(0, Some(&command(1, &far)));
        assert_eq!(d.status, SetpointStatus::Unreachable);
        let near = c.manipulator().forward(&Joints::new(0.4, 1.7, -1.6, 2.2, 0.2, 0.9));
        c.tick(1_000_000, Some(&command(2, &near)));
        let d = c.tick(1_000_000 + 200_000_000, None);
        assert_eq!(d.status, SetpointStatus::HoldingStale);
    }
}
