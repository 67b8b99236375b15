//! The velocity patterns: `twist` (a square in the tool frame), `spin` (a pure rotation about a
//! tool axis, reversed now and then), `jog` (one joint back and forth), `push` (one constant
//! twist: into the fence, a singularity, a joint limit) and `wander` (a random twist from a
//! seed, for a soak against the guards), published as
//! `TwistCommand` or `JointJogCommand` at `--rate-hz`, with the hostile cases of `--spoil`.
//!
//! What comes back is judged on the setpoints alone, as the tool sees it: the forward kinematics
//! of every setpoint at the tool point in the world (`[tool]` and `[base]` of the config), how far
//! the tool point moved during a spin (it should not), how far the orientation turned during the
//! square (it should not), how far the joints not jogged moved (they should not), the statuses,
//! and the stream against the motion limits as a drive measures it ([`dujd_otg::StreamCheck`]).
//! The pattern starts from where the first setpoint is: the daemon holds the arm until the first
//! command, so that is the start.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use dujd_settings::Config;
use kinematics::Joints;
use messages::clock::monotonic_now_ns;
use messages::ports::ControllerPorts;
use messages::{JointJogCommand, JointSetpoint, SetpointStatus, TwistCommand};
use nalgebra::Vector3;
use serde::Serialize;

use crate::cli::{VelocityFault, VelocitySpoil};
use crate::report::LoopStatusReport;
use crate::run::sleep_until;

/// The longest sleep between two drains, ns (as the pose loop).
const POLL_NS: u64 = crate::run::POLL_NS;

/// A velocity pattern.
#[derive(Debug, Clone, Copy)]
pub enum Motion {
    /// A square of side `side` m at `speed` m/s in the tool frame's x-z plane, with a rest of
    /// `rest` s at each corner; once, then zero twists.
    Square { side: f64, speed: f64, rest: f64 },
    /// A rotation at `rate` rad/s about the unit `axis` of the tool frame, reversed every
    /// `reverse` s.
    Spin { axis: [f64; 3], rate: f64, reverse: f64 },
    /// Joint `joint` (0-based) at `velocity` (rad/s or m/s), reversed every `reverse` s.
    Jog { joint: usize, velocity: f64, reverse: f64 },
    /// One constant twist (m/s, rad/s) in `frame`'s axes for the whole run: into the fence, a
    /// singularity, a joint limit.
    Push { linear: [f64; 3], angular: [f64; 3], frame: u32 },
    /// A random twist from `seed` in the world frame ([`wander_twist`]): the tool point within
    /// about ±`reach` m of its start on each axis, the tool within about ±`turn` rad.
    Wander { seed: u64, reach: f64, turn: f64 },
}

/// Sinusoids per axis of [`Motion::Wander`].
const WANDER_TERMS: usize = 3;
/// The shortest and the longest period of a [`Motion::Wander`] sinusoid, s.
const WANDER_PERIODS_S: [f64; 2] = [1.5, 12.0];

/// The twist of `wander` at `t` s: on each of the six axes (linear x, y, z, then angular) the
/// derivative of a sum of [`WANDER_TERMS`] sinusoids `aᵢ sin(ωᵢ t + φᵢ)` with random periods in
/// [`WANDER_PERIODS_S`], phases and amplitudes summing to `reach` (m) or `turn` (rad), all
/// drawn from `seed`. Its integral is bounded, so the commanded tool point stays within
/// `2 reach` of its start on each axis whatever the seed (while the guards let it follow), and
/// the speeds are random, now slow, now beyond the daemon's `[twist]` limits.
pub fn wander_twist(seed: u64, reach: f64, turn: f64, t: f64) -> ([f64; 3], [f64; 3]) {
    let mut state = seed;
    let mut unit = || (crate::pattern::splitmix64(&mut state) >> 11) as f64 / (1u64 << 53) as f64;
    let mut axis = |size: f64| {
        let weights: [f64; WANDER_TERMS] = std::array::from_fn(|_| 0.2 + unit());
        let total: f64 = weights.iter().sum();
        let mut v = 0.0;
        for w in weights {
            let [lo, hi] = WANDER_PERIODS_S;
            let omega = std::f64::consts::TAU / (lo + unit() * (hi - lo));
            let phase = std::f64::consts::TAU * unit();
            v += size * w / total * omega * (omega * t + phase).cos();
        }
        v
    };
    let linear = std::array::from_fn(|_| axis(reach));
    let angular = std::array::from_fn(|_| axis(turn));
    (linear, angular)
}

/// The command of one tick.
#[derive(Debug, Clone, Copy)]
enum Command {
    Twist(TwistCommand),
    Jog(JointJogCommand),
}

impl Motion {
    /// The command for time `t` (s into the run).
    fn command(&self, seq: u64, stamp_ns: u64, t: f64) -> Command {
        let twist = |linear: [f64; 3], angular: [f64; 3]| {
            Command::Twist(TwistCommand {
                seq,
                stamp_ns,
                linear_m_s: linear,
                angular_rad_s: angular,
                frame: TwistCommand::FRAME_TOOL,
                flags: 0,
            })
        };
        match *self {
            Motion::Square { side, speed, rest } => {
                let leg = side / speed + rest;
                let k = (t / leg) as u64;
                // One square, then zero twists (the arm held at the corner it closed on).
                let moving = k < 4 && t - k as f64 * leg < side / speed;
                let dir =
                    [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]][(k % 4) as usize];
                twist(if moving { dir.map(|d| d * speed) } else { [0.0; 3] }, [0.0; 3])
            }
            Motion::Spin { axis, rate, reverse } => {
                let sign = if (t / reverse) as u64 % 2 == 0 { 1.0 } else { -1.0 };
                twist([0.0; 3], axis.map(|a| a * rate * sign))
            }
            Motion::Push { linear, angular, frame } => {
                let Command::Twist(mut t) = twist(linear, angular) else { unreachable!() };
                t.frame = frame;
                Command::Twist(t)
            }
            Motion::Wander { seed, reach, turn } => {
                let (linear, angular) = wander_twist(seed, reach, turn, t);
                let Command::Twist(mut t) = twist(linear, angular) else { unreachable!() };
                t.frame = TwistCommand::FRAME_WORLD;
                Command::Twist(t)
            }
            Motion::Jog { joint, velocity, reverse } => {
                let sign = if (t / reverse) as u64 % 2 == 0 { 1.0 } else { -1.0 };
                let mut velocities = [0.0; 6];
                velocities[joint] = velocity * sign;
                Command::Jog(JointJogCommand { seq, stamp_ns, velocities, mask: 1 << joint, flags: 0 })
            }
        }
    }

    /// The pattern's name.
    pub fn name(&self) -> &'static str {
        match self {
            Motion::Square { .. } => "twist",
            Motion::Spin { .. } => "spin",
            Motion::Jog { .. } => "jog",
            Motion::Push { .. } => "push",
            Motion::Wander { .. } => "wander",
        }
    }
}

/// Spoils one command as `fault` says.
fn spoil(command: &mut Command, fault: VelocityFault) {
    match (command, fault) {
        (Command::Twist(t), VelocityFault::Nan) => t.linear_m_s[0] = f64::NAN,
        (Command::Twist(t), VelocityFault::Infinity) => t.angular_rad_s[1] = f64::INFINITY,
        (Command::Twist(t), VelocityFault::Huge) => t.linear_m_s = [1e6, 0.0, 0.0],
        (Command::Twist(t), VelocityFault::Frame) => t.frame = 0xdead,
        (Command::Jog(j), VelocityFault::Nan) => j.velocities[0] = f64::NAN,
        (Command::Jog(j), VelocityFault::Infinity) => j.velocities[0] = f64::INFINITY,
        (Command::Jog(j), VelocityFault::Huge) => j.velocities = [1e6; 6],
        (Command::Jog(j), VelocityFault::Frame) => j.mask = 0xdead_beef,
    }
}

/// What the run saw.
#[derive(Debug, Clone, Default, Serialize)]
pub struct VelocityReport {
    /// `twist`, `spin`, `jog`, `push` or `wander`.
    pub pattern: String,
    /// The seed of `wander`'s twists (give it back with `--seed` to replay them).
    pub seed: Option<u64>,
    /// Commands published, and how many were spoiled.
    pub commands: u64,
    pub spoiled: u64,
    /// Publish or receive calls that failed.
    pub port_errors: u64,
    /// Setpoints received.
    pub setpoints: u64,
    /// Setpoints per status name.
    pub statuses: BTreeMap<String, u64>,
    /// Setpoints with `FLAG_SPEED_LIMITED`.
    pub speed_limited: u64,
    /// The largest distance of the tool point from where it started, m (a spin: drift).
    pub tool_point_moved_m: f64,
    /// The largest angle the tool turned from its start orientation, rad (a square: drift).
    pub orientation_moved_rad: f64,
    /// The tool point's largest distance off the tool's x-z plane of the start, m (a square:
    /// drift on the axis not commanded).
    pub off_plane_m: f64,
    /// The tool point's distance from its start at the end, m (a square: its closure).
    pub end_from_start_m: f64,
    /// The largest move of a joint not jogged, rad or m (a jog).
    pub unjogged_moved: f64,
    /// The smallest clearance of a setpoint less its margin, m, to the fence and between the
    /// links (self-collision and fixed capsules); `None` without that guard in the config.
    pub fence_clearance_m: Option<f64>,
    pub collision_clearance_m: Option<f64>,
    /// The margins those clearances are less (`fence.margin`, `collision.margin`), m.
    pub fence_margin_m: Option<f64>,
    pub collision_margin_m: f64,
    /// The largest tool-point speed between two setpoints, m/s.
    pub max_tool_speed_m_s: f64,
    /// The stream as a drive measures it, against the configured limits.
    pub within_limits: bool,
    pub worst_limit_ratio: f64,
    /// Setpoints with a joint outside its position limits (part of `within_limits`).
    pub position_violations: u64,
    /// `LoopStatus.command_kind` last seen (0 none, 1 pose, 2 twist, 3 jog).
    pub command_kind: Option<u32>,
    /// The daemon's counters in the last `LoopStatus` seen (the twist and jog counters among
    /// them), after the stop that followed the last command.
    pub loop_status: Option<LoopStatusReport>,
    /// Stopped by a signal.
    pub interrupted: bool,
}

impl VelocityReport {
    /// The report as text.
    pub fn to_text(&self) -> String {
        let statuses: Vec<String> = self.statuses.iter().map(|(k, v)| format!("{k} {v}")).collect();
        format!(
            "{}: {} commands ({} spoiled), {} setpoints, {} port errors; statuses: {}\n\
             tool point moved at most {:.3e} m, orientation at most {:.3e} rad, off the plane {:.3e} m, \
             {:.3e} m from the start at the end; joints not jogged moved {:.3e}; tool speed up to {:.4} m/s; \
             {} speed-limited\nstream {} (worst ratio {:.4}); command kind followed {:?}; \
             clearance less margin: fence {}, links {} (margin {:.4} m){}\n{}",
            self.pattern,
            self.commands,
            self.spoiled,
            self.setpoints,
            self.port_errors,
            statuses.join(", "),
            self.tool_point_moved_m,
            self.orientation_moved_rad,
            self.off_plane_m,
            self.end_from_start_m,
            self.unjogged_moved,
            self.max_tool_speed_m_s,
            self.speed_limited,
            if self.within_limits { "within the limits" } else { "BEYOND THE LIMITS" },
            self.worst_limit_ratio,
            self.command_kind,
            self.fence_clearance_m.map_or("-".to_owned(), |c| format!("{:.4} m", c)),
            self.collision_clearance_m.map_or("-".to_owned(), |c| format!("{:.4} m", c)),
            self.collision_margin_m,
            self.seed.map_or(String::new(), |s| format!("; seed {s}")),
            self.loop_status
                .as_ref()
                .map_or(String::new(), |l| format!("daemon: {}\n", l.counters.teleop_text())),
        )
    }
}

/// Judges the setpoints (module docs); `alternate` judges its stream with it too.
pub(crate) struct Judge {
    config: Config,
    check: dujd_otg::StreamCheck,
    start: Option<(kinematics::Pose, [f64; 6])>,
    last: Option<(u64, Vector3<f64>)>,
    jogged: Option<usize>,
    pub(crate) report: VelocityReport,
}

impl Judge {
    /// A judge of `pattern`'s setpoints on `config` (`jogged`: the joint a jog moves, whose
    /// neighbours must not).
    pub(crate) fn new(config: &Config, pattern: &str, seed: Option<u64>, jogged: Option<usize>) -> Self {
        Judge {
            check: dujd_otg::StreamCheck::new(&config.generator_limits()),
            config: config.clone(),
            start: None,
            last: None,
            jogged,
            report: VelocityReport {
                pattern: pattern.to_owned(),
                seed,
                fence_margin_m: config.fence().map(|f| f.margin),
                collision_margin_m: config.collision().margin,
                ..VelocityReport::default()
            },
        }
    }

    /// The report, with the stream's verdict.
    pub(crate) fn finish(mut self) -> VelocityReport {
        let stream = self.check.report();
        self.report.within_limits = stream.within_limits();
        self.report.worst_limit_ratio = stream.worst.map_or(0.0, |w| w.ratio);
        self.report.position_violations = stream.position_violations;
        self.report
    }

    pub(crate) fn on_setpoint(&mut self, sp: &JointSetpoint) {
        let r = &mut self.report;
        r.setpoints += 1;
        let name = sp.setpoint_status().map_or("unknown", SetpointStatus::as_str);
        *r.statuses.entry(name.to_owned()).or_default() += 1;
        r.speed_limited += u64::from(sp.flags & JointSetpoint::FLAG_SPEED_LIMITED != 0);
        self.check.push(sp.stamp_ns, sp.positions);
        let m = self.config.manipulator();
        let tool = self.config.frames().tool_in_world(&m.forward(&Joints::from(sp.positions)));
        let (start, q0) = *self.start.get_or_insert((tool, sp.positions));
        let moved = (tool.position - start.position).norm();
        r.tool_point_moved_m = r.tool_point_moved_m.max(moved);
        r.end_from_start_m = moved;
        let turn = start.rotation.transpose() * tool.rotation;
        r.orientation_moved_rad =
            r.orientation_moved_rad.max(((turn.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos());
        let in_start = start.rotation.transpose() * (tool.position - start.position);
        r.off_plane_m = r.off_plane_m.max(in_start.y.abs());
        if let Some(j) = self.jogged {
            for (i, (q, q0)) in sp.positions.iter().zip(q0).enumerate() {
                if i != j {
                    r.unjogged_moved = r.unjogged_moved.max((q - q0).abs());
                }
            }
        }
        if let Some((stamp, p)) = self.last {
            if sp.stamp_ns > stamp {
                let speed = (tool.position - p).norm() / ((sp.stamp_ns - stamp) as f64 * 1e-9);
                r.max_tool_speed_m_s = r.max_tool_speed_m_s.max(speed);
            }
        }
        self.last = Some((sp.stamp_ns, tool.position));
        self.clearances(&sp.positions);
    }

    /// The setpoint's clearances less their margins, the definition the daemon's guards use
    /// (`kinematics::clearance`).
    fn clearances(&mut self, q: &[f64; 6]) {
        let (config, r) = (&self.config, &mut self.report);
        let m = config.manipulator();
        let chain = m.chain_points(&Joints::from(*q), &config.frames().tool_point());
        let fence = config.fence().map(|f| f.margin);
        let collision = config.collision().margin;
        m.clearances(&chain, &config.obstacles(), |b, d| {
            if b.is_fence() {
                if let Some(margin) = fence {
                    let c = d - margin;
                    r.fence_clearance_m = Some(r.fence_clearance_m.map_or(c, |x: f64| x.min(c)));
                }
            } else {
                let c = d - collision;
                r.collision_clearance_m = Some(r.collision_clearance_m.map_or(c, |x: f64| x.min(c)));
            }
        });
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct VelocityPlan {
    pub motion: Motion,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub spoils: Vec<VelocitySpoil>,
}

/// Publishes the pattern for the duration, judging every setpoint; the ports must be opened for
/// the pattern's kind and the daemon must have answered already.
pub fn run(
    ports: &mut ControllerPorts,
    plan: &VelocityPlan,
    config: &Config,
    stop: &AtomicBool,
) -> VelocityReport {
    let (seed, jogged) = match plan.motion {
        Motion::Wander { seed, .. } => (Some(seed), None),
        Motion::Jog { joint, .. } => (None, Some(joint)),
        _ => (None, None),
    };
    let mut judge = Judge::new(config, plan.motion.name(), seed, jogged);
    let period_ns = ((1e9 / plan.rate_hz).round() as u64).max(1);
    let start = monotonic_now_ns();
    let end = start + (plan.duration_s * 1e9) as u64;
    let mut next = start;
    let mut seq = 0u64;
    loop {
        if stop.load(Ordering::Relaxed) {
            judge.report.interrupted = true;
            break;
        }
        if ports.receive_setpoints(|sp| judge.on_setpoint(sp)).is_err() {
            judge.report.port_errors += 1;
        }
        let now = monotonic_now_ns();
        if now >= end {
            break;
        }
        if now >= next {
            seq += 1;
            let t = (next - start) as f64 * 1e-9;
            let mut command = plan.motion.command(seq, now, t);
            if let Some(s) = plan.spoils.iter().find(|s| s.seqs.contains(&seq)) {
                spoil(&mut command, s.kind);
                judge.report.spoiled += 1;
            }
            let sent = match &command {
                Command::Twist(t) => ports.publish_twist(t),
                Command::Jog(j) => ports.publish_jog(j),
            };
            judge.report.commands += 1;
            if sent.is_err() {
                judge.report.port_errors += 1;
            }
            next += period_ns;
            if next <= now {
                next += ((now - next) / period_ns + 1) * period_ns;
            }
            if let Ok(Some(status)) = ports.latest_status() {
                judge.report.command_kind = Some(status.command_kind);
                judge.report.loop_status = Some(LoopStatusReport::from(&status));
            }
        }
        sleep_until(next.min(monotonic_now_ns() + POLL_NS));
    }
    // The stop after the last command (stale, then at rest), answered as well.
    let grace_end = monotonic_now_ns() + (config.control_loop().stale_timeout_ns + 1_500_000_000);
    while monotonic_now_ns() < grace_end && !stop.load(Ordering::Relaxed) {
        let _ = ports.receive_setpoints(|sp| judge.on_setpoint(sp));
        if let Ok(Some(status)) = ports.latest_status() {
            judge.report.loop_status = Some(LoopStatusReport::from(&status));
        }
        sleep_until(monotonic_now_ns() + POLL_NS);
    }
    judge.finish()
}
