//! Following twists: the tool's velocity, integrated every tick from the pose commanded last.
//!
//! The target is the tool frame in {B}, `B_T T`, held as a position and a unit quaternion. It
//! starts where the arm is (the forward kinematics of the published setpoint, when twists take
//! over or after any stop that left the target) and from then on moves only by integration, never
//! from the measured or the published pose:
//!
//! `p ← p + v dt`, `q ← exp(ω dt / 2) · q` (normalised),
//!
//! with `[v; ω]` the twist in {B} at the tool point (a twist in the tool frame is turned by the
//! target's own orientation each tick, so a constant one screws). A pure rotation (`v = 0`)
//! leaves `p` exactly where it was and a pure translation (`ω = 0`) leaves `q`: no drift on axes
//! not commanded, by construction. The hand target `B_H T = B_T T · (H_T T)⁻¹` is then solved
//! by Newton steps from the last target's joints (a tick's motion is micrometres: two steps
//! reach f64 precision), so the published joints are the target's to ~1e-14 and the tool
//! point's drift over a pure rotation is rounding (MoveIt Servo drifts 5–10 cm there: it
//! integrates joint rates from `J⁺ v`, and the linearisation error accumulates).
//!
//! Between the command and the integration sits the **twist filter**: the generator
//! (`dujd_otg`) run on the twist itself, each of its six components a "joint" whose velocity is
//! the tool's acceleration and whose acceleration is its jerk (`[twist]` limits; its range is
//! the speed limit). A twist that steps is ramped within those limits, so the joints' target
//! moves smoothly and the joint generator follows it in step, on the path. The filter runs in
//! the axes of the command's own frame (the world's or the tool's), so a command along one axis
//! keeps every other axis exactly zero through its ramps; a diagonal one bends a little while
//! they last (the axes ramp independently, each as fast as its limit allows). The guards
//! ([`crate::guard`]) scale the command before the filter.
//!
//! After the filter, the **follow share** (`TwistFollower::follow_share`) keeps what the
//! target integrates within what the joints can follow: near a singularity `J⁻¹` and `dJ/dt`
//! make the joints' rates change fast along a line the tool crosses at a steady speed, and a
//! target whose joints outrun their velocity, acceleration or jerk limits leaves the joint
//! generator behind, catching up per joint, off the line (35 mm off a 0.1 m/s line leaving a
//! near-singular pose, before). So each tick the filter's output is scaled down (its state
//! with it) to the largest share whose joint motion, as the generator sees it (backward
//! differences), stays within a share of the limits: the target slows down along its line and
//! the generator follows it in step (0.001 mm off that line, `daemon/tests/teleop.rs`). The
//! share is reckoned from the published joints, not the target's last ones: in step they are
//! the same, and once the generator fell behind the target waits on its line for it (leaving a
//! near-singular pose from rest: off the line p90 0.3 mm instead of 12-20 mm; the tail remains,
//! README "Twist and jog").
//!
//! Twists are **placed on the stream by their stamps** ([`crate::placed`]), as pose commands
//! are, and followed on the same command clock: the tick at `T` follows the twists over the
//! stream time from where the last tick ended to its path time
//! ([`crate::stream::StreamClock::path_time`], `T` less the adaptive delay of
//! [`crate::stream::DelayEstimate`], which the twists' own stamps feed), each from its stamp
//! until the next one's, so the motion is the integral of the twists over their stamps
//! whatever their arrival jitter (within the delay): a square in the tool frame closes whatever
//! the client's send timing, and a controller switching between poses and twists sees one
//! latency. The tick follows the twists' mean over its window at their own speed: while the
//! path time catches up after a stall or moves to a new delay (up to 10 % faster or slower)
//! the stamps still say which twist holds when, and the tool still moves at the commanded
//! speed; the motion then differs from the integral over the stamps by the speed times the
//! change of delay ([`crate::placed`]: 0.3 mm for a 3 ms stall at 0.1 m/s). The newest twist
//! holds until the next one. None within `loop.stale-timeout-ms` (or a rejected
//! one) sets the command to zero: the filter brings the target to rest along its path, a
//! controlled stop within the Cartesian limits (`holding-stale`, `rejected`), and the stale
//! twist is forgotten, never taken again.

use dujd_otg::{Generator, MotionState};
use dujd_settings::cell::TwistLimits;
use dujd_settings::Config;
use kinematics::{jacobian_and_pose, Frames, Joints, Pose, Solver};
use messages::{CommandError, SetpointStatus, TwistCommand};
use nalgebra::{UnitQuaternion, Vector3};

use crate::guard::{Guards, StopTimes, JOINT_SPEED_SHARE};
use crate::latch::{Held, Latch};
use crate::placed::{weighted_mean, Merge, Placed};

/// Newton steps per tick from the last target (two suffice; the third is a margin).
const NEWTON_STEPS: u32 = 3;

/// A target the Newton steps leave farther than this from the integrated pose is not followed
/// (the twist led where the arm cannot go): m and rad mixed, as `Refined::error`.
const NEWTON_TOLERANCE: f64 = 1e-9;

/// The share of a joint's acceleration and jerk limits the twist filter may ask of it through
/// `J⁻¹` (the rest is the margin for the terms of `dJ/dt`, which the bound leaves out).
const JOINT_CAPACITY_SHARE: f64 = 0.8;

/// The share of a joint's acceleration and jerk limits the target's joints may use
/// ([`TwistFollower::follow_share`]); the rest is the joint generator's planning margin and a
/// tick's curvature.
const FOLLOW_SHARE: f64 = 0.9;

/// A follow share this close to 1 is not a slowdown the status names.
const FOLLOW_TOLERANCE: f64 = 1e-3;

/// The least share of the filter's acceleration and jerk kept near a singularity (its limits
/// stay valid; the guards' stop is planned with the filter's stop at these limits). Not more:
/// a filter braking harder than the joints can follow leaves the generator behind.
const CAPACITY_FLOOR: f64 = 0.01;

/// The filter's limits are set again when the joints' capacity changes by more than this
/// share (or falls below 1 at all): near a singularity every tick, elsewhere never.
const CAPACITY_STEP: f64 = 1e-3;

/// A good twist: `[v; ω]`, m/s and rad/s (unitless ones already scaled), in `frame`'s axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// `[v; ω]`.
    pub twist: [f64; 6],
    /// `TwistCommand::FRAME_*`.
    pub frame: u32,
}

impl Merge for Twist {
    /// Two twists in one frame merge into their mean; in two frames they stay two.
    fn merged(&self, own_ns: u64, next: &Self, next_ns: u64) -> Option<Self> {
        (self.frame == next.frame).then(|| Twist {
            twist: weighted_mean(&self.twist, own_ns, &next.twist, next_ns),
            frame: self.frame,
        })
    }
}

/// What a tick of the twist follower found.
#[derive(Debug, Clone, Copy)]
pub struct TwistStep {
    /// The joints to follow.
    pub joints: Joints,
    /// The status: tracking, a guard's, holding-stale or rejected (a stop along the path).
    pub status: SetpointStatus,
    /// The twist asked for more than the limits.
    pub speed_limited: bool,
    /// The target is being brought to rest (no twist to follow).
    pub stopping: bool,
    /// Newton steps spent.
    pub iterations: u32,
}

/// The twist follower (module docs).
#[derive(Debug, Clone)]
pub struct TwistFollower {
    frames: Frames,
    limits: TwistLimits,
    period_s: f64,
    filter: Generator,
    /// The filter's limits as configured, and the share of its acceleration and jerk in force
    /// (below 1 where the joints cannot follow the configured ones: [`Self::capacity`]).
    filter_limits: [dujd_otg::JointLimits; 6],
    capacity: (f64, f64),
    /// The joints' acceleration and jerk limits.
    joint_acceleration: [f64; 6],
    joint_jerk: [f64; 6],
    joint_velocity_limit: [f64; 6],
    /// The published joints (the joint generator's state) and their backward differences, as
    /// a drive sees them: what the target's next joints must be reachable from.
    published: Joints,
    published_velocity: [f64; 6],
    published_acceleration: [f64; 6],
    /// The frame the filter's state is in (`TwistCommand::FRAME_*`).
    filter_frame: u32,
    position: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    joints: Joints,
    /// The newest command (the followed kind's controller's), and whether the target is
    /// attached to the arm.
    pub command: Latch<Twist>,
    /// The good twists on the stream's time, by their stamps ([`crate::placed`]).
    placed: Placed<Twist>,
    /// The command the filter tracked last tick (after the speed limits), in its axes.
    last_command: [f64; 6],
}

impl TwistFollower {
    /// A follower for a validated configuration (which checked the filter's limits).
    pub fn new(config: &Config) -> Self {
        let period_s = config.control_loop().period_ns as f64 * 1e-9;
        Self {
            frames: *config.frames(),
            limits: *config.twist_limits(),
            period_s,
            filter: Generator::new(config.twist_filter_limits(), period_s)
                .expect("a validated configuration's twist limits are the filter's"),
            filter_limits: config.twist_filter_limits(),
            capacity: (1.0, 1.0),
            joint_acceleration: config.motion_limits().acceleration,
            joint_jerk: config.motion_limits().jerk,
            joint_velocity_limit: config.motion_limits().velocity,
            published: Joints::zeros(),
            published_velocity: [0.0; 6],
            published_acceleration: [0.0; 6],
            filter_frame: TwistCommand::FRAME_WORLD,
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            joints: Joints::zeros(),
            command: Latch::new(config.control_loop().stale_timeout_ns),
            last_command: [0.0; 6],
            placed: Placed::new(crate::path::min_spacing_ns(config.control_loop().path_reach_ns())),
        }
    }

    /// Takes a twist that arrived at `now_ns` and passed the protocol's check, or records a
    /// rejection.
    pub fn take(&mut self, c: &TwistCommand, now_ns: u64, checked: Result<(), CommandError>) {
        if checked.is_err() {
            self.command.reject(c.seq, c.stamp_ns);
            return;
        }
        let mut twist = [
            c.linear_m_s[0],
            c.linear_m_s[1],
            c.linear_m_s[2],
            c.angular_rad_s[0],
            c.angular_rad_s[1],
            c.angular_rad_s[2],
        ];
        if c.flags & TwistCommand::FLAG_UNITLESS != 0 {
            for (i, v) in twist.iter_mut().enumerate() {
                *v *= if i < 3 { self.limits.linear_speed } else { self.limits.angular_speed };
            }
        }
        // After a stop (stale, rejected, another kind) the stream starts afresh.
        if !matches!(self.command.held(now_ns), Held::Fresh(_)) {
            self.placed.clear();
        }
        let t = Twist { twist, frame: c.frame };
        self.command.take(c.seq, c.stamp_ns, now_ns, t);
        self.placed.place(c.stamp_ns, t);
    }

    /// The commanded tool pose in {B}, as integrated.
    pub fn target(&self) -> Pose {
        Pose::new(self.orientation.to_rotation_matrix().into_inner(), self.position)
    }

    /// Whether the target and its filter are at rest.
    pub fn at_rest(&self) -> bool {
        self.filter.at_rest()
    }

    /// Whether there is a twist to follow at `now_ns` (fresh: neither stale nor rejected).
    pub fn following(&mut self, now_ns: u64) -> bool {
        matches!(self.command.held(now_ns), Held::Fresh(_))
    }

    /// The twists on the stream (the newest one's place, the lag the ring holds).
    pub fn placed(&self) -> &Placed<Twist> {
        &self.placed
    }

    /// One tick from the published joints `published` (the generator `motion`), following the
    /// twists over the `window` of stream time (the last tick's path time to this one's; module
    /// docs): the joints to follow.
    pub fn step(
        &mut self,
        now_ns: u64,
        window: (u64, u64),
        solver: &Solver,
        guards: &Guards,
        motion: &Generator,
    ) -> TwistStep {
        let m = solver.manipulator();
        if self.command.attach() {
            let q = Joints::from(motion.state().position);
            let tool = self.frames.tool_in_base(&m.forward(&q));
            self.position = tool.position;
            // Shepperd's closed form (the forward kinematics' rotation is orthonormal to rounding).
            let r = nalgebra::Rotation3::from_matrix_unchecked(tool.rotation);
            self.orientation = UnitQuaternion::from_rotation_matrix(&r);
            self.joints = q;
            self.published = q;
            self.published_velocity = motion.state().velocity;
            self.published_acceleration = motion.state().acceleration;
            self.filter.reset(MotionState::default());
        } else {
            self.observe_published(&Joints::from(motion.state().position));
        }
        // Stale: forgotten, never taken again.
        let held = self.command.held(now_ns);
        let status_without =
            if held == Held::Rejected { SetpointStatus::Rejected } else { SetpointStatus::HoldingStale };
        let (mut command, frame) = match held {
            Held::Fresh(t) => self.placed_twist(window, t.frame),
            _ => {
                self.placed.clear();
                ([0.0; 6], self.filter_frame)
            }
        };
        let following = matches!(held, Held::Fresh(_));
        if frame != self.filter_frame {
            self.change_filter_frame(frame);
        }
        // The speed limits, the direction kept.
        let (v, w) = (
            Vector3::new(command[0], command[1], command[2]),
            Vector3::new(command[3], command[4], command[5]),
        );
        let scale = within_speed(&v, self.limits.linear_speed)
            .min(within_speed(&w, self.limits.angular_speed))
            .min(1.0);
        let speed_limited = scale < 1.0;
        command = command.map(|c| c * scale);
        // The guards, at the target, on the twist in {B}.
        let target_hand = self.frames.hand_in_base(&self.target());
        let (j, _) = jacobian_and_pose(m, &self.joints);
        self.fit_filter_to_joints(&j, &(target_hand.position - self.position), frame, &command);
        let output = self.to_base(&self.filter.state().position, frame);
        let stop = self.stop_times(&command);
        let in_base = self.to_base(&command, frame);
        let scaling = guards.scale_twist(
            &self.joints,
            &j,
            &target_hand.position,
            &self.position,
            &in_base,
            &output,
            &stop,
            motion,
        );
        let desired = command.map(|c| c * scaling.scale);
        let filtered = self.filter.track(&desired).position;
        let u = self.to_base(&filtered, frame);
        let before = (self.position, self.orientation);
        self.integrate(&u);
        let hand = self.frames.hand_in_base(&self.target());
        let mut refined = solver.newton_refine(&hand, &self.joints, NEWTON_STEPS);
        let within = |q: &Joints| (0..6).all(|i| m.limits().0[i].contains(q[i], 0.0));
        let mut status = match scaling.cause {
            _ if !following => status_without,
            Some(g) if scaling.scale == 0.0 => SetpointStatus::halt(g),
            Some(g) => SetpointStatus::decelerate(g),
            None => SetpointStatus::Tracking,
        };
        // The share of this tick's twist the joints can follow (module docs): below 1 the
        // target moves that share along the same line, and the filter's state is scaled with it.
        let share = if refined.error <= NEWTON_TOLERANCE {
            self.follow_share(&refined.joints, &filtered, &command)
        } else {
            1.0
        };
        self.last_command = command;
        if share < 1.0 {
            let s = *self.filter.state();
            self.filter.reset(MotionState {
                position: s.position.map(|x| x * share),
                velocity: s.velocity.map(|x| x * share),
                acceleration: s.acceleration.map(|x| x * share),
            });
            let guess = self.joints + (refined.joints - self.joints) * share;
            (self.position, self.orientation) = before;
            self.integrate(&u.map(|x| x * share));
            let hand = self.frames.hand_in_base(&self.target());
            refined = solver.newton_refine(&hand, &guess, NEWTON_STEPS);
            if following && share < 1.0 - FOLLOW_TOLERANCE && scaling.scale > 0.0 {
                status = SetpointStatus::decelerate(messages::Guard::Singularity);
            }
        }
        if refined.error <= NEWTON_TOLERANCE && within(&refined.joints) {
            self.joints = refined.joints;
        } else {
            // Where the arm cannot follow: the target stays, the filter stops.
            (self.position, self.orientation) = before;
            self.filter.reset(MotionState::default());
            status = SetpointStatus::halt(if within(&refined.joints) {
                messages::Guard::Singularity
            } else {
                messages::Guard::JointLimit
            });
        }
        TwistStep {
            joints: self.joints,
            status,
            speed_limited,
            stopping: !following,
            iterations: NEWTON_STEPS,
        }
    }

    /// The twist of this tick: the mean of the twists placed over its `window` of stream time
    /// ([`crate::placed`]), in the axes of the frame of the one in force at its end (`newest`'s
    /// until one is).
    fn placed_twist(&mut self, window: (u64, u64), newest: u32) -> ([f64; 6], u32) {
        // Summed per frame (world, tool), the other frame's part turned into the last one's.
        let mut sums = [[0.0; 6]; 2];
        let mut last = newest;
        self.placed.window(window.0, window.1, |t, share| {
            let f = usize::from(t.frame == TwistCommand::FRAME_TOOL);
            for (s, v) in sums[f].iter_mut().zip(&t.twist) {
                *s += v * share;
            }
            last = t.frame;
        });
        let (own, other) = if last == TwistCommand::FRAME_TOOL { (1, 0) } else { (0, 1) };
        let mut twist = sums[own];
        if sums[other].iter().any(|v| *v != 0.0) {
            let other_frame = if own == 1 { TwistCommand::FRAME_WORLD } else { TwistCommand::FRAME_TOOL };
            let turned = self.base_to_frame(&self.to_base(&sums[other], other_frame), last);
            for (t, v) in twist.iter_mut().zip(&turned) {
                *t += v;
            }
        }
        (twist, last)
    }

    /// Moves the target by the twist `u` (in {B}) over one period.
    fn integrate(&mut self, u: &[f64; 6]) {
        let dt = self.period_s;
        self.position += Vector3::new(u[0], u[1], u[2]) * dt;
        let turn = Vector3::new(u[3], u[4], u[5]) * dt;
        if turn != Vector3::zeros() {
            let q = UnitQuaternion::from_scaled_axis(turn) * self.orientation;
            self.orientation = UnitQuaternion::new_normalize(q.into_inner());
        }
    }

    /// The published joints moved to `q`: their backward differences are kept.
    fn observe_published(&mut self, q: &Joints) {
        let k = 1.0 / self.period_s;
        for i in 0..6 {
            let v = (q[i] - self.published[i]) * k;
            self.published_acceleration[i] = (v - self.published_velocity[i]) * k;
            self.published_velocity[i] = v;
        }
        self.published = *q;
    }

    /// The largest share `σ ≤ 1` of this tick's motion, the filter's `output` (which takes the
    /// target's joints to `q`; `command` the twist it tracks, both in the command's axes), that
    /// keeps the backward differences of the published joints followed by the target's next
    /// ones within what the joint generator follows in step: per joint, the velocity `σ c` (`c`
    /// the target joints' rate at the whole output) within [`JOINT_SPEED_SHARE`] of the velocity
    /// limit, and the output within the command (hard); then the velocity from the published
    /// joints to the target's changed within [`FOLLOW_SHARE`] of the acceleration limit; then
    /// the change of that acceleration within that share of the jerk limit. Each is an interval of `σ` (the
    /// motion is linear in `σ` to within a tick's curvature); one the others leave no room
    /// for takes the point nearest to it. Near a singularity, where `J⁻¹` and `dJ/dt` make the
    /// joints' rates change fast along the line, this slows the target along its line instead
    /// of letting the generator fall behind it (off the line: its profiles are per joint).
    fn follow_share(&self, q: &Joints, output: &[f64; 6], command: &[f64; 6]) -> f64 {
        let dt = self.period_s;
        let c: [f64; 6] = std::array::from_fn(|i| (q[i] - self.joints[i]) / dt);
        let mut hi = 1.0f64;
        for i in 0..6 {
            if c[i] != 0.0 {
                hi = hi.min(JOINT_SPEED_SHARE * self.joint_velocity_limit[i] / c[i].abs());
            }
            // Never past a steady command (the filter, its limits set anew, may overshoot
            // it), unless it is already coming back (a ramp down is the filter's own).
            let rising = self.filter.state().velocity[i] * output[i] >= 0.0;
            let steady = command[i] == self.last_command[i];
            if steady && rising && output[i] * command[i] > 0.0 && output[i].abs() > command[i].abs() {
                hi = hi.min(command[i].abs() / output[i].abs());
            }
        }
        let mut lo = 0.0f64;
        // From the published joints, not the target's last ones: in step they are the same, and
        // once the generator fell behind (a stop, a start from rest near a singularity) the
        // target waits for it on its line rather than the generator catching up per joint, off
        // the line. The next published velocity is `lag + σ c`.
        let (v, a) = (&self.published_velocity, &self.published_acceleration);
        let lag: [f64; 6] = std::array::from_fn(|i| (self.joints[i] - self.published[i]) / dt);
        for order in 0..2 {
            let (mut l, mut h) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..6 {
                if c[i] == 0.0 {
                    continue;
                }
                // σ c ∈ [center − half, center + half].
                let (center, half) = if order == 0 {
                    (v[i] - lag[i], FOLLOW_SHARE * self.joint_acceleration[i] * dt)
                } else {
                    (v[i] + a[i] * dt - lag[i], FOLLOW_SHARE * self.joint_jerk[i] * dt * dt)
                };
                let (x, y) = ((center - half) / c[i], (center + half) / c[i]);
                l = l.max(x.min(y));
                h = h.min(x.max(y));
            }
            if l <= h && l <= hi && h >= lo {
                lo = lo.max(l);
                hi = hi.min(h);
            } else {
                // No room: the point of [lo, hi] nearest to the constraint's interval (or
                // to its middle, where the joints disagree).
                let nearest = if l <= h { l.min(hi) } else { 0.5 * (l + h) };
                return nearest.clamp(lo, hi);
            }
        }
        hi.max(lo)
    }

    /// A twist `[v; ω]` in `frame`'s axes, in {B}'s (the tool's are the target's).
    fn to_base(&self, t: &[f64; 6], frame: u32) -> [f64; 6] {
        let turn = |v: Vector3<f64>| {
            if frame == TwistCommand::FRAME_TOOL {
                self.orientation * v
            } else {
                self.frames.world_vector_to_base(&v)
            }
        };
        let (v, w) = (turn(Vector3::new(t[0], t[1], t[2])), turn(Vector3::new(t[3], t[4], t[5])));
        [v.x, v.y, v.z, w.x, w.y, w.z]
    }

    /// The inverse of [`to_base`](Self::to_base).
    fn base_to_frame(&self, t: &[f64; 6], frame: u32) -> [f64; 6] {
        let turn = |v: Vector3<f64>| {
            if frame == TwistCommand::FRAME_TOOL {
                self.orientation.inverse() * v
            } else {
                self.frames.base().rotation * v
            }
        };
        let (v, w) = (turn(Vector3::new(t[0], t[1], t[2])), turn(Vector3::new(t[3], t[4], t[5])));
        [v.x, v.y, v.z, w.x, w.y, w.z]
    }

    /// The commands changed frame: the filter's state (twist, its rate, its rate's rate) turned
    /// into the new frame's axes.
    fn change_filter_frame(&mut self, frame: u32) {
        let s = *self.filter.state();
        let turn = |x: &[f64; 6]| self.base_to_frame(&self.to_base(x, self.filter_frame), frame);
        let state = MotionState {
            position: turn(&s.position),
            velocity: turn(&s.velocity),
            acceleration: turn(&s.acceleration),
        };
        self.filter.reset(state);
        self.filter_frame = frame;
    }

    /// The shares of the filter's acceleration and jerk the joints can follow at the Jacobian
    /// `j` (the hand `lever` from the tool point, commands in `frame`'s axes), for the ramps the
    /// filter may take next: toward `command` from its output, and the brake of its output.
    /// Component `k` moves joint `i` at `M_ik` per unit, `M = J⁻¹ · (tool point to hand) ·
    /// (frame to {B})`; a ramp with signs `s_k` at the filter's limits `a_k` asks the joint
    /// `|Σ_k M_ik s_k a_k|`, kept within [`JOINT_CAPACITY_SHARE`] of its limit, and likewise
    /// the jerk. Away from singularities that is the configured filter; near one, where `J⁻¹`
    /// grows, the twist ramps more slowly, so the generator keeps the joints closer in step with
    /// the target.
    fn capacity(
        &self,
        j: &nalgebra::Matrix6<f64>,
        lever: &Vector3<f64>,
        frame: u32,
        command: &[f64; 6],
    ) -> (f64, f64) {
        let Some(inverse) = j.try_inverse() else { return (0.0, 0.0) };
        let output = self.filter.state().position;
        let sign = |x: f64| {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        // [ramp toward the command, brake] × [acceleration, jerk], per joint.
        let mut need = [[0.0f64; 6]; 4];
        for k in 0..6 {
            let mut unit = [0.0; 6];
            unit[k] = 1.0;
            let t = self.to_base(&unit, frame);
            let (v, w) = (Vector3::new(t[0], t[1], t[2]), Vector3::new(t[3], t[4], t[5]));
            let vh = v + w.cross(lever);
            let column = inverse * nalgebra::Vector6::new(vh.x, vh.y, vh.z, w.x, w.y, w.z);
            let l = &self.filter_limits[k];
            let (ramp, brake) = (sign(command[k] - output[k]), -sign(output[k]));
            for i in 0..6 {
                need[0][i] += column[i] * ramp * l.velocity;
                need[1][i] += column[i] * brake * l.velocity;
                need[2][i] += column[i] * ramp * l.acceleration;
                need[3][i] += column[i] * brake * l.acceleration;
            }
        }
        let share = |limit: &[f64; 6], a: &[f64; 6], b: &[f64; 6]| {
            (0..6).map(|i| JOINT_CAPACITY_SHARE * limit[i] / a[i].abs().max(b[i].abs())).fold(1.0, f64::min)
        };
        (share(&self.joint_acceleration, &need[0], &need[1]), share(&self.joint_jerk, &need[2], &need[3]))
    }

    /// Sets the filter's limits to the joints' capacity here ([`Self::capacity`]), when it
    /// changed. The filter's state is kept (clamped into the new limits: a twist already
    /// faster is braked back within them).
    fn fit_filter_to_joints(
        &mut self,
        j: &nalgebra::Matrix6<f64>,
        lever: &Vector3<f64>,
        frame: u32,
        command: &[f64; 6],
    ) {
        // A floor keeps the limits valid (and the filter able to stop) even at a singularity,
        // where the guards halt the twist anyway.
        let (a, jerk) = self.capacity(j, lever, frame, command);
        let (a, jerk) = (a.max(CAPACITY_FLOOR), jerk.max(CAPACITY_FLOOR));
        let changed =
            |new: f64, old: f64| (new - old).abs() > CAPACITY_STEP * old || (new < 1.0) != (old < 1.0);
        if !(changed(a, self.capacity.0) || changed(jerk, self.capacity.1)) {
            return;
        }
        let limits = self.filter_limits.map(|l| dujd_otg::JointLimits {
            velocity: l.velocity * a,
            acceleration: l.acceleration * jerk,
            jerk: l.jerk * jerk,
            ..l
        });
        if self.filter.set_limits(limits).is_ok() {
            self.capacity = (a, jerk);
        }
    }

    /// How long the filter takes to stop the command at full share, and from where it is.
    fn stop_times(&self, command: &[f64; 6]) -> StopTimes {
        let l = &self.limits;
        let (a_lin, a_ang) =
            (l.linear_acceleration * self.capacity.0, l.angular_acceleration * self.capacity.0);
        let t1 = (0..6).map(|i| command[i].abs() / if i < 3 { a_lin } else { a_ang }).fold(0.0, f64::max);
        let ramps =
            (a_lin / (l.linear_jerk * self.capacity.1)).max(a_ang / (l.angular_jerk * self.capacity.1));
        StopTimes { t1, t2: 2.0 * ramps + 2.0 * self.period_s, now: self.filter.stop_time_bound_s() + ramps }
    }
}

/// `limit / |v|`: the factor that brings the speed `v` down to `limit` (infinite for no speed).
/// Divided by its largest component first, so that a finite `v` whose norm would overflow (a
/// component past 1.3e154 squares to infinity) still gets its factor, not 0: the twist keeps its
/// direction at the limit rather than not moving at all. A `v` with an infinite component (a
/// window's mean past `f64::MAX`) gets 0.
fn within_speed(v: &Vector3<f64>, limit: f64) -> f64 {
    let largest = v.amax();
    if largest == 0.0 {
        return f64::INFINITY;
    }
    if !largest.is_finite() {
        return 0.0;
    }
    (limit / largest) / (v / largest).norm()
}
