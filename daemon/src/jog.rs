//! Following joint jogs: the masked joints move at their commanded velocity, the others hold.
//!
//! The target is a joint vector. It starts at the published setpoint (when jogs take over, or
//! after a stop that left it) and moves by integration of the jog, through the **jog filter**:
//! the generator run on the joint velocities, with [`dujd_settings::cell::JOG_SHARE`] of each
//! joint's acceleration and jerk limits as its own, so the jog's velocity is ramped, never
//! stepped, and the joint generator follows the target in step (a jog that stops, stops: the arm
//! does not run on by a lag). A joint not jogged keeps its position exactly.
//!
//! The guards ([`crate::guard`]) scale each joint's velocity near its position limit (it stops
//! `joint-guard.margin-*` before it) and the whole jog near the fence and self-collision.
//! A stale jog (none within `loop.stale-timeout-ms`) or a rejected one sets the velocities to
//! zero: the filter brings the joints to rest within their limits.
//!
//! Jogs are **placed on the stream by their stamps**, by the twists' rule ([`crate::placed`])
//! and on the pose path's command clock: a jog holds from its `stamp_ns` until the next one's,
//! and the tick follows the jogs' mean over the stream time from where the last tick ended to
//! its path time (the tick's nominal time less the adaptive command delay,
//! [`crate::stream::StreamClock::path_time`]) for one period. A joint then turns by the
//! integral of its jogs over their stamps whatever their arrival jitter (within the delay; a
//! jog later than that takes over from its arrival, nothing integrated twice), as the
//! controller that sent them computed it. While the delay changes the stream time moves up to
//! 10 % faster or slower, and the joints still turn at the jogged speed: the motion then differs
//! from the integral by the speed times the change of delay ([`crate::placed`]); the speed
//! limit applies to each jog's own velocities: a jog asking more of a joint than its velocity
//! limit is scaled down as a whole, every joint by the same factor, so its direction is kept.

use dujd_otg::{Generator, MotionState};
use dujd_settings::Config;
use kinematics::Joints;
use messages::{CommandError, JointJogCommand, SetpointStatus};

use crate::guard::{Guards, StopTimes};
use crate::latch::{Held, Latch};
use crate::placed::Placed;

/// What a tick of the jog follower found.
#[derive(Debug, Clone, Copy)]
pub struct JogStep {
    /// The joints to follow.
    pub joints: Joints,
    /// Tracking, a guard's status, holding-stale or rejected (a stop).
    pub status: SetpointStatus,
    /// A joint was asked to move faster than its jog speed.
    pub speed_limited: bool,
    /// The joints are being brought to rest (no jog to follow).
    pub stopping: bool,
}

/// The jog follower (module docs).
#[derive(Debug, Clone)]
pub struct JogFollower {
    period_s: f64,
    filter: Generator,
    /// Each joint's jog speed (the filter's range) and the stop times' parts.
    speed: [f64; 6],
    acceleration: [f64; 6],
    jerk: [f64; 6],
    target: Joints,
    /// The newest good jog's velocities, in rad/s or m/s (0 for joints not jogged), and whether
    /// the target is attached to the arm.
    pub command: Latch<[f64; 6]>,
    /// The good jogs on the stream's time, by their stamps ([`crate::placed`]).
    placed: Placed<[f64; 6]>,
}

impl JogFollower {
    /// A follower for a validated configuration (which checked the filter's limits).
    pub fn new(config: &Config) -> Self {
        let period_s = config.control_loop().period_ns as f64 * 1e-9;
        let limits = config.jog_filter_limits();
        Self {
            period_s,
            filter: Generator::new(limits, period_s).expect("a validated configuration's jog filter"),
            speed: limits.map(|l| l.max),
            acceleration: limits.map(|l| l.velocity),
            jerk: limits.map(|l| l.acceleration),
            target: Joints::zeros(),
            command: Latch::new(config.control_loop().stale_timeout_ns),
            placed: Placed::new(crate::path::min_spacing_ns(config.control_loop().path_reach_ns())),
        }
    }

    /// Takes a jog that arrived at `now_ns` and passed the protocol's check, or records a
    /// rejection.
    pub fn take(&mut self, c: &JointJogCommand, now_ns: u64, checked: Result<(), CommandError>) {
        if checked.is_err() {
            self.command.reject(c.seq, c.stamp_ns);
            return;
        }
        let unitless = c.flags & JointJogCommand::FLAG_UNITLESS != 0;
        let velocities = std::array::from_fn(|i| match (c.jogged(i), unitless) {
            (false, _) => 0.0,
            // A fraction of the jog speed: 1 is the fastest jog, never `speed-limited`.
            (true, true) => c.velocities[i] * self.speed[i],
            (true, false) => c.velocities[i],
        });
        // After a stop (stale, rejected, another kind) the stream starts afresh.
        if !self.following(now_ns) {
            self.placed.clear();
        }
        self.command.take(c.seq, c.stamp_ns, now_ns, velocities);
        self.placed.place(c.stamp_ns, velocities);
    }

    /// Whether there is a jog to follow at `now_ns` (fresh: neither stale nor rejected).
    pub fn following(&mut self, now_ns: u64) -> bool {
        matches!(self.command.held(now_ns), Held::Fresh(_))
    }

    /// The jogs on the stream (the newest one's place, the lag the ring holds).
    pub fn placed(&self) -> &Placed<[f64; 6]> {
        &self.placed
    }

    /// The jog target.
    pub fn target(&self) -> Joints {
        self.target
    }

    /// One tick: the joints to follow, from the generator `motion` (the published state),
    /// following the jogs over the `window` of stream time (the last tick's path time to this
    /// one's; module docs).
    pub fn step(&mut self, now_ns: u64, window: (u64, u64), guards: &Guards, motion: &Generator) -> JogStep {
        if self.command.attach() {
            self.target = Joints::from(motion.state().position);
            self.filter.reset(MotionState::default());
        }
        let held = self.command.held(now_ns);
        let following = matches!(held, Held::Fresh(_));
        // The jogs' mean over this tick's window, each scaled down to the jog speeds.
        let mut command = [0.0; 6];
        let mut speed_limited = false;
        if following {
            let speed = &self.speed;
            self.placed.window(window.0, window.1, |v, share| {
                let scale = within_speeds(v, speed);
                speed_limited |= scale < 1.0;
                for i in 0..6 {
                    command[i] += v[i] * scale * share;
                }
            });
        } else {
            self.placed.clear();
        }
        for (c, s) in command.iter_mut().zip(&self.speed) {
            *c = c.clamp(-s, *s);
        }
        let output = self.filter.state().position;
        let stop: [StopTimes; 6] = std::array::from_fn(|i| StopTimes {
            t1: command[i].abs() / self.acceleration[i],
            t2: 2.0 * self.acceleration[i] / self.jerk[i] + 2.0 * self.period_s,
            now: output[i].abs() / self.acceleration[i] + 2.0 * self.acceleration[i] / self.jerk[i],
        });
        let (shares, all) = guards.scale_jog(&self.target, &command, &output, &stop, motion);
        let desired: [f64; 6] = std::array::from_fn(|i| command[i] * shares[i] * all.scale);
        let u = self.filter.track(&desired).position;
        for (i, rate) in u.iter().enumerate() {
            self.target[i] += rate * self.period_s;
        }
        // The status names the guard that held back the most, among the joints jogged.
        let mut scaling = all;
        for i in (0..6).filter(|&i| command[i] != 0.0) {
            if shares[i] < scaling.scale {
                scaling =
                    crate::guard::Scaling { scale: shares[i], cause: Some(messages::Guard::JointLimit) };
            }
        }
        let status = match scaling.cause {
            _ if !following => {
                if held == Held::Rejected {
                    SetpointStatus::Rejected
                } else {
                    SetpointStatus::HoldingStale
                }
            }
            Some(g) if scaling.scale == 0.0 => SetpointStatus::halt(g),
            Some(g) => SetpointStatus::decelerate(g),
            None => SetpointStatus::Tracking,
        };
        JogStep { joints: self.target, status, speed_limited, stopping: !following }
    }
}

/// The factor, at most 1, that brings every joint of the jog `v` within its speed: one factor for
/// all joints, so that a jog asking too much keeps its direction (the README's
/// `FLAG_SPEED_LIMITED`). Each ratio is a division, never a product or a norm, so it holds for
/// any finite `v` (a validated jog); a zero speed stops a joint that asks to move, and so the jog.
fn within_speeds(v: &[f64; 6], speed: &[f64; 6]) -> f64 {
    let over = v.iter().zip(speed).map(|(v, s)| v.abs() / s).filter(|r| !r.is_nan()).fold(1.0, f64::max);
    1.0 / over
}
