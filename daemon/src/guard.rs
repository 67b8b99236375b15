//! The guards: how close to a singularity, a joint limit, the fence or itself the arm may move,
//! and how it slows down on the way.
//!
//! Two layers, both every tick, both allocation-free:
//!
//! 1. **Speed scaling of the velocity commands** ([`Guards::scale_twist`],
//!    [`Guards::scale_jog`]). For the command `c` (a twist in {B}, or joint velocities) the
//!    joint rates it asks for (`J⁻¹ c` at the commanded target) and, one tick ahead, what it
//!    does to each guarded quantity: `|det J|` or the condition number, every joint's distance
//!    to its limit, every clearance ([`kinematics::clearance`]). A quantity the command does not
//!    make worse is not guarded: **motion away from an obstacle, a limit or a singularity is
//!    never slowed** (MoveIt Servo's #409 slows it too). For one it makes worse, the room left
//!    `δ` (its value less the margin, less how far the arm would still go if it stopped now:
//!    the generator's brake from the published state, bounded as in [`kinematics::chain`], or
//!    the twist filter's stop, whichever is longer) sets the largest share `s` of the command
//!    whose own stop fits in `δ`, and a slowdown band turns it down smoothly
//!    (`√(δ / band)`: a constant deceleration that arrives in finite time). The command is
//!    scaled by the smallest share (its direction kept); the guard that set it names the
//!    status (`decelerate-*`, or `halt-*` at 0). The singularity's share predicts the measure
//!    one stop ahead (`Guards::singularity_share`: its square extrapolated along the command,
//!    the stop the joints' own at their limits) and is at most Servo's linear ramp from
//!    `slowdown` to `halt`: the twist slows down continuously, as far ahead as its stop needs
//!    (at 0.1 m/s on the cell, from |det J| 0.09), and halts outside the halt threshold with
//!    no hard brake.
//! 2. **The margins on what is published** ([`Guards::admit`]), for every command kind: the
//!    generator's next state (its per-joint profiles leave the commanded path on large moves)
//!    is admitted only if every clearance, less how far its brake can still carry each link
//!    (`Σᵢ leverᵢ · travelᵢ`, a bound of every path the stop can take), keeps its margin, or if
//!    the clearance grows (moving away) and the state its brake ends in keeps the margin (or,
//!    for an arm that started inside it, the clearance published last): a state moving away
//!    whose brake curves back in is not admitted (near a singularity the joints run fast while
//!    a clearance barely grows; such brakes once ended 4.76 mm inside the fence's margin).
//!    Otherwise the arm brakes from the state published last,
//!    which was admitted, so its brake keeps the margin: the published setpoints never come
//!    closer than the margins, whatever the target did. The brake from an admitted state stays
//!    admitted all the way (the bound shrinks at least as fast as the links move), so this
//!    looks ahead the whole stop, not one tick (MoveIt Servo's #2165).
//!
//! With no fence and the self-collision guard off, layer 2 and the clearances of layer 1 are
//! skipped: the pose tick of every shipped configuration but the cell's costs what it did.

use dujd_otg::Generator;
use dujd_settings::cell::{JointGuard, SingularityGuard};
use dujd_settings::Config;
use kinematics::chain::{links, ChainPoints, MAX_LINKS};
use kinematics::clearance::{Between, Obstacles};
use kinematics::geometry::{Capsule, HalfSpace};
use kinematics::{jacobian_and_pose, JointLimits, Joints, Manipulator, SingularityMeasure};
use messages::Guard;
use nalgebra::{Matrix6, Vector3, Vector6};

/// The most fence faces the guard holds (the configuration's limit).
pub const MAX_FACES: usize = dujd_settings::plausible::FENCE_FACES_MAX;
/// The most fixed capsules.
pub const MAX_FIXED: usize = dujd_settings::plausible::FIXED_CAPSULES_MAX;
/// The most clearances: every link against every face and every fixed capsule, and the pairs.
pub const MAX_CLEARANCES: usize = MAX_FACES * MAX_LINKS + 3 + MAX_FIXED * MAX_LINKS;

/// A velocity command arrives this far outside a margin, m (or rad for a joint): below it the
/// approach halts, so that the filter's last ticks of deceleration stay outside.
pub const HALT_TOLERANCE: f64 = 1e-4;

/// The share of a stop's duration that the stop's distance is at its start speed: a linear
/// deceleration covers half, the jerk ramps a little more.
const STOP_SHARE: f64 = 0.6;

/// A share below this is none: the approach has arrived and halts (the last millimetre is not
/// crept at a vanishing speed).
const MIN_SHARE: f64 = 0.01;

/// The share of a joint's velocity limit a twist may ask of it: beyond, the twist is slowed
/// (near a singularity `J⁻¹` asks any speed), so that the generator keeps in step.
pub const JOINT_SPEED_SHARE: f64 = 0.95;

/// The share of the room to a singularity's halt threshold a twist's stop may take
/// ([`Guards::singularity_share`]).
const ROOM_SHARE: f64 = 0.7;

/// The share of the joints' acceleration and jerk limits a stop before a singularity is
/// planned with.
const STOP_CAPACITY: f64 = 0.8;

/// A singularity measure oriented to fall toward the singularity: `|det J|` itself, the
/// condition number's inverse.
fn falling(measure: SingularityMeasure, value: f64) -> f64 {
    match measure {
        SingularityMeasure::DetJ => value,
        SingularityMeasure::ConditionNumber => 1.0 / value,
    }
}

/// How a velocity command is scaled this tick, and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// The share of the command that moves, in [0, 1].
    pub scale: f64,
    /// The guard that set it (`None`: nothing guarded, `scale` 1).
    pub cause: Option<Guard>,
}

impl Scaling {
    /// Unscaled.
    pub const FREE: Scaling = Scaling { scale: 1.0, cause: None };

    /// Takes `scale` for `guard` if it is smaller.
    fn limit(&mut self, scale: f64, guard: Guard) {
        if scale < self.scale {
            self.scale = scale.max(0.0);
            self.cause = Some(guard);
        }
    }
}

/// How long a velocity command's own stop takes at full share: `t1 · s + t2` for a share `s`
/// (the filter's deceleration time at the command's speed, and its jerk ramps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopTimes {
    /// Seconds per unit share.
    pub t1: f64,
    /// Seconds.
    pub t2: f64,
    /// The filter's own stop from where it is now, s (its output's momentum).
    pub now: f64,
}

/// The largest share of an approach at `rate` (per s; < 0 approaches) that can still stop in
/// `delta`, turned down in the `band` before it.
fn approach_scale(delta: f64, rate: f64, band: f64, stop: &StopTimes) -> f64 {
    if rate >= 0.0 {
        return 1.0;
    }
    // NaN as no room.
    if delta.is_nan() || delta <= 0.0 {
        return 0.0;
    }
    let ramp = if band > 0.0 { (delta / band).min(1.0).sqrt() } else { 1.0 };
    // The stop from share s covers about speed · s · (t1 s + t2) · STOP_SHARE.
    let speed = -rate;
    let a = STOP_SHARE * speed * stop.t1;
    let b = STOP_SHARE * speed * stop.t2;
    let brake = if a > 1e-300 {
        (-b + (b * b + 4.0 * a * delta).sqrt()) / (2.0 * a)
    } else if b > 1e-300 {
        delta / b
    } else {
        1.0
    };
    let share = ramp.min(brake).clamp(0.0, 1.0);
    if share < MIN_SHARE {
        0.0
    } else {
        share
    }
}

/// The guards of one arm (module docs).
#[derive(Debug, Clone)]
pub struct Guards {
    manipulator: Manipulator,
    limits: JointLimits,
    tool: Vector3<f64>,
    tool_length: f64,
    faces: [HalfSpace; MAX_FACES],
    n_faces: usize,
    fixed: [Capsule; MAX_FIXED],
    n_fixed: usize,
    self_collision: bool,
    link_radius: f64,
    tool_radius: f64,
    fence: (f64, f64),
    collision: (f64, f64),
    geometric: bool,
    joint: JointGuard,
    singularity: SingularityGuard,
    /// The joints' velocity, acceleration and jerk limits.
    velocity: [f64; 6],
    acceleration: [f64; 6],
    jerk: [f64; 6],
    period_s: f64,
    /// What each clearance is, in the order [`Manipulator::clearances`] visits them.
    between: [Between; MAX_CLEARANCES],
    n_clearances: usize,
    /// The clearances of the state published last (to tell moving away from approaching).
    committed: [f64; MAX_CLEARANCES],
    committed_valid: bool,
    /// The clearances of the candidate [`Guards::admit`] admitted last.
    pending: [f64; MAX_CLEARANCES],
}

impl Guards {
    /// The guards of a validated configuration.
    pub fn new(config: &Config) -> Self {
        let m = *config.manipulator();
        let mut faces = [HalfSpace { normal: Vector3::z(), offset: f64::NEG_INFINITY }; MAX_FACES];
        let o = config.obstacles();
        let n_faces = o.faces.len().min(MAX_FACES);
        faces[..n_faces].copy_from_slice(&o.faces[..n_faces]);
        let mut fixed = [Capsule { a: Vector3::zeros(), b: Vector3::zeros(), radius: 0.0 }; MAX_FIXED];
        let n_fixed = o.fixed.len().min(MAX_FIXED);
        fixed[..n_fixed].copy_from_slice(&o.fixed[..n_fixed]);
        let tool = config.frames().tool_point();
        let mut g = Self {
            manipulator: m,
            limits: *m.limits(),
            tool,
            tool_length: tool.norm(),
            faces,
            n_faces,
            fixed,
            n_fixed,
            self_collision: o.self_collision,
            link_radius: o.link_radius,
            tool_radius: o.tool_radius,
            fence: config.fence().map_or((0.0, 0.0), |f| (f.margin, f.slowdown_distance)),
            collision: (config.collision().margin, config.collision().slowdown_distance),
            geometric: config.has_geometric_guards(),
            joint: *config.joint_guard(),
            singularity: *config.singularity_guard(),
            velocity: config.motion_limits().velocity,
            acceleration: config.motion_limits().acceleration,
            jerk: config.motion_limits().jerk,
            period_s: config.control_loop().period_ns as f64 * 1e-9,
            between: [Between::Links { a: 0, b: 0 }; MAX_CLEARANCES],
            n_clearances: 0,
            committed: [0.0; MAX_CLEARANCES],
            committed_valid: false,
            pending: [0.0; MAX_CLEARANCES],
        };
        // The order of the clearances is fixed by the obstacles: record it once.
        let chain = m.chain_points(&config.control_loop().home, &tool);
        let mut n = 0;
        let mut between = g.between;
        m.clearances(&chain, &g.obstacles(), |b, _| {
            if n < MAX_CLEARANCES {
                between[n] = b;
                n += 1;
            }
        });
        g.between = between;
        g.n_clearances = n;
        g
    }

    /// Whether the fence or the self-collision guard runs.
    pub fn geometric(&self) -> bool {
        self.geometric
    }

    fn obstacles(&self) -> Obstacles<'_> {
        Obstacles {
            faces: &self.faces[..self.n_faces],
            fixed: &self.fixed[..self.n_fixed],
            self_collision: self.self_collision,
            link_radius: self.link_radius,
            tool_radius: self.tool_radius,
        }
    }

    /// The margin, slowdown band and guard of clearance `i`.
    fn kind(&self, i: usize) -> (f64, f64, Guard) {
        if self.between[i].is_fence() {
            (self.fence.0, self.fence.1, Guard::Fence)
        } else {
            (self.collision.0, self.collision.1, Guard::Collision)
        }
    }

    /// Every clearance at `q` into `out`, in the recorded order.
    fn clearances(&self, q: &Joints, out: &mut [f64; MAX_CLEARANCES]) {
        let chain = self.manipulator.chain_points(q, &self.tool);
        self.clearances_of(&chain, out);
    }

    fn clearances_of(&self, chain: &ChainPoints, out: &mut [f64; MAX_CLEARANCES]) {
        let mut n = 0;
        self.manipulator.clearances(chain, &self.obstacles(), |_, d| {
            if n < MAX_CLEARANCES {
                out[n] = d;
                n += 1;
            }
        });
        debug_assert_eq!(n, self.n_clearances, "the clearances' order changed");
    }

    /// Per link, how far the brake from `motion`'s state can still carry any of its points, m.
    fn link_bounds(&self, motion: &Generator) -> [f64; MAX_LINKS] {
        let q = Joints::from(motion.state().position);
        let travel = motion.stop_travel();
        let levers = self.manipulator.levers(&q, &travel, self.tool_length);
        let mut out = [0.0; MAX_LINKS];
        for (o, l) in out.iter_mut().zip(links(self.manipulator.arm())) {
            *o = levers.link_bound(l, &travel);
        }
        out
    }

    /// How far clearance `i` can still shrink while the arm brakes, given the links' bounds.
    fn shrink(&self, i: usize, bounds: &[f64; MAX_LINKS]) -> f64 {
        match self.between[i].links() {
            (Some(a), Some(b)) => bounds[a] + bounds[b],
            (Some(a), None) => bounds[a],
            _ => 0.0,
        }
    }

    /// Layer 2 (module docs): whether the generator's next state `candidate` may be published.
    /// `Err` names the guard whose margin it would break; then brake instead (and call
    /// [`Guards::observe`] with the state published). `Ok` remembers its clearances for
    /// [`Guards::commit`].
    pub fn admit(&mut self, candidate: &Generator) -> Result<(), Guard> {
        if !self.geometric {
            return Ok(());
        }
        let q = Joints::from(candidate.state().position);
        let mut values = [0.0; MAX_CLEARANCES];
        self.clearances(&q, &mut values);
        let bounds = self.link_bounds(candidate);
        // The clearances where the candidate's brake ends, computed when first needed.
        let mut at_brake_end: Option<[f64; MAX_CLEARANCES]> = None;
        let mut brake_end = |g: &Self, i: usize| {
            at_brake_end.get_or_insert_with(|| {
                let mut end = [0.0; MAX_CLEARANCES];
                g.clearances(&Joints::from(candidate.stop_position()), &mut end);
                end
            })[i]
        };
        for (i, value) in values.iter().enumerate().take(self.n_clearances) {
            let (margin, _, guard) = self.kind(i);
            let braked = value - self.shrink(i, &bounds);
            let keeps = braked >= margin;
            // Moving away: the clearance grows, and where the brake ends keeps the margin, or
            // at least the clearance published last (the arm started inside it). A state that
            // moves away while its brake curves back in is not admitted.
            let moving_away = !keeps
                && self.committed_valid
                && *value > self.committed[i]
                && brake_end(self, i) >= self.committed[i].min(margin);
            if !(keeps || moving_away) {
                return Err(guard);
            }
        }
        self.pending = values;
        Ok(())
    }

    /// The admitted candidate was published.
    pub fn commit(&mut self) {
        self.committed = self.pending;
        self.committed_valid = true;
    }

    /// A state was published without [`Guards::admit`] (a stop): its clearances, for the next
    /// tick's "moving away".
    pub fn observe(&mut self, q: &Joints) {
        if self.geometric {
            let mut values = [0.0; MAX_CLEARANCES];
            self.clearances(q, &mut values);
            self.committed = values;
            self.committed_valid = true;
        }
    }

    /// A pose command's target `q` breaks a margin (and does not move away from it): the guard,
    /// so the tick stops instead of aiming there.
    pub fn target_violation(&self, q: &Joints) -> Option<Guard> {
        if !self.geometric {
            return None;
        }
        let mut values = [0.0; MAX_CLEARANCES];
        self.clearances(q, &mut values);
        (0..self.n_clearances).find_map(|i| {
            let (margin, _, guard) = self.kind(i);
            let away = self.committed_valid && values[i] > self.committed[i];
            (values[i] < margin && !away).then_some(guard)
        })
    }

    /// The smallest clearance at `q` less its margin, and its guard (`None` without a geometric
    /// guard): for tests and reports.
    pub fn worst_clearance(&self, q: &Joints) -> Option<(f64, Guard)> {
        if !self.geometric {
            return None;
        }
        let mut values = [0.0; MAX_CLEARANCES];
        self.clearances(q, &mut values);
        (0..self.n_clearances)
            .map(|i| {
                let (margin, _, guard) = self.kind(i);
                (values[i] - margin, guard)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Layer 1 for a twist: the share of the command `command` (a twist of the tool point in
    /// {B}: `[v; ω]`) that may move this tick, the commanded target at joints `q` with the
    /// Jacobian `j` there, the hand origin `hand` and the tool point `tool` of the target; the
    /// filter's output `output` (the twist the target moves with now) and the generator
    /// `motion` (the published state).
    #[allow(clippy::too_many_arguments)]
    pub fn scale_twist(
        &self,
        q: &Joints,
        j: &Matrix6<f64>,
        hand: &Vector3<f64>,
        tool: &Vector3<f64>,
        command: &[f64; 6],
        output: &[f64; 6],
        stop: &StopTimes,
        motion: &Generator,
    ) -> Scaling {
        let mut s = Scaling::FREE;
        if command.iter().all(|v| *v == 0.0) {
            return s;
        }
        // The joint rates of the command and of the filter's output: J q̇ = [v_H; ω], with the
        // hand origin's velocity v_T + ω × (H − T).
        let lever = hand - tool;
        let hand_twist = |t: &[f64; 6]| {
            let (v, w) = (Vector3::new(t[0], t[1], t[2]), Vector3::new(t[3], t[4], t[5]));
            let vh = v + w.cross(&lever);
            Vector6::new(vh.x, vh.y, vh.z, w.x, w.y, w.z)
        };
        let lu = j.lu();
        let (Some(rate_c), Some(rate_u)) = (lu.solve(&hand_twist(command)), lu.solve(&hand_twist(output)))
        else {
            // Singular at the target itself: nothing may move toward it.
            s.limit(0.0, Guard::Singularity);
            return s;
        };
        let dt = self.period_s;
        // The singularity: its measure where the target is and one tick along the command.
        let g = self.singularity;
        let now = g.measure.of(j);
        {
            let ahead = g.measure.of(&jacobian_and_pose(&self.manipulator, &(q + rate_c * dt)).0);
            let (m, m_ahead) = (falling(g.measure, now), falling(g.measure, ahead));
            let (halt, slowdown) = (falling(g.measure, g.halt), falling(g.measure, g.slowdown));
            let rate = (m_ahead - m) / dt;
            if rate < 0.0 {
                let share = self.singularity_share(m, -rate, halt, slowdown, &rate_c, stop);
                s.limit(share, Guard::Singularity);
            }
        }
        // The joints' speed: near a singularity J⁻¹ asks more than they have.
        for i in 0..6 {
            let limit = JOINT_SPEED_SHARE * self.velocity[i];
            if rate_c[i].abs() > limit {
                s.limit(limit / rate_c[i].abs(), Guard::Singularity);
            }
        }
        let travel = motion.stop_travel();
        for i in 0..6 {
            s.limit(self.joint_scale(i, q[i], rate_c[i], rate_u[i], travel[i], stop), Guard::JointLimit);
        }
        if self.geometric {
            s = self.scale_clearances(q, &rate_c, &rate_u, stop, motion, s);
        }
        s
    }

    /// The share of a twist toward a singularity that can still stop before the halt
    /// threshold (module docs): `m` the measure (falling toward the singularity) at the target,
    /// falling at `rate` per s under the whole command, whose joint rates are `rate_c`;
    /// `halt` and `slowdown` the thresholds in the same measure.
    ///
    /// The measure one stop ahead is predicted with its square falling linearly (exact where
    /// it vanishes as the root of the distance, an elbow stretching out; conservative where it
    /// vanishes linearly, a wrist lining up): at share `s` the halt is
    /// `T = (m² − halt²) / (2 m · s · rate)` seconds away. The stop at share `s` is the joints'
    /// own: each brakes from `s · rate_c` within [`STOP_CAPACITY`] of its limits, in about
    /// `s |q̇ᵢ| / (2 Aᵢ) + Aᵢ / (2 Jᵢ)` seconds' worth of its speed, the path with its slowest
    /// joint (the twist filter is fitted to the joints, and the follower keeps the target's
    /// joints within them). The share is the largest whose stop takes at most [`ROOM_SHARE`]
    /// of the time to the halt (the rest is the filter's lag and the prediction's error), and
    /// at most Servo's linear ramp across the band from `slowdown` to `halt`: continuous,
    /// falling with the measure, 0 at the halt threshold.
    fn singularity_share(
        &self,
        m: f64,
        rate: f64,
        halt: f64,
        slowdown: f64,
        rate_c: &Vector6<f64>,
        stop: &StopTimes,
    ) -> f64 {
        // NaN as no room.
        if m.partial_cmp(&halt) != Some(std::cmp::Ordering::Greater) {
            return 0.0;
        }
        let ramp = ((m - halt) / (slowdown - halt)).min(1.0);
        let room = ROOM_SHARE * (m * m - halt * halt) / (2.0 * m * rate);
        let (mut alpha, mut beta) = (0.0f64, 0.0f64);
        for i in 0..6 {
            let (a, jerk) = (STOP_CAPACITY * self.acceleration[i], STOP_CAPACITY * self.jerk[i]);
            alpha = alpha.max(rate_c[i].abs() / (2.0 * a));
            beta = beta.max(a / (2.0 * jerk));
        }
        beta += 2.0 * self.period_s;
        // Or the twist filter's own stop, if longer.
        let (alpha, beta) = (alpha.max(STOP_SHARE * stop.t1), beta.max(STOP_SHARE * stop.t2));
        // s (α s + β) ≤ room.
        let brake = if alpha > 1e-300 {
            (-beta + (beta * beta + 4.0 * alpha * room).sqrt()) / (2.0 * alpha)
        } else {
            room / beta
        };
        let share = ramp.min(brake).clamp(0.0, 1.0);
        if share < MIN_SHARE {
            0.0
        } else {
            share
        }
    }

    /// Layer 1 for a jog: per joint, the share of the commanded velocity `command` that may
    /// move (the joint's own limit), and the share for all (the fence and self-collision), from
    /// the jog target `q`, the filter's output `output`, the stop times per joint and the
    /// generator `motion`.
    pub fn scale_jog(
        &self,
        q: &Joints,
        command: &[f64; 6],
        output: &[f64; 6],
        stop: &[StopTimes; 6],
        motion: &Generator,
    ) -> ([f64; 6], Scaling) {
        let travel = motion.stop_travel();
        let shares =
            std::array::from_fn(|i| self.joint_scale(i, q[i], command[i], output[i], travel[i], &stop[i]));
        let mut s = Scaling::FREE;
        if self.geometric && command.iter().any(|v| *v != 0.0) {
            // The slowest joint's stop bounds the jog's.
            let slowest = stop.iter().fold(StopTimes { t1: 0.0, t2: 0.0, now: 0.0 }, |a, b| StopTimes {
                t1: a.t1.max(b.t1),
                t2: a.t2.max(b.t2),
                now: a.now.max(b.now),
            });
            s = self.scale_clearances(
                q,
                &Joints::from(*command),
                &Joints::from(*output),
                &slowest,
                motion,
                s,
            );
        }
        (shares, s)
    }

    /// Joint `i` at `q` moving at `rate` (commanded) and `rate_now` (the filter's output), with
    /// `travel` left in the generator's brake: the share of the command it may take.
    fn joint_scale(&self, i: usize, q: f64, rate: f64, rate_now: f64, travel: f64, stop: &StopTimes) -> f64 {
        let l = self.limits.0[i];
        let (margin, band) = (self.joint.margin[i], self.joint.slowdown[i]);
        // Toward the upper limit with a positive rate, the lower with a negative one.
        let (room, approach, approach_now) = if rate > 0.0 {
            (l.max - margin - q, -rate, -rate_now)
        } else {
            (q - (l.min + margin), rate, rate_now)
        };
        if !room.is_finite() {
            return 1.0;
        }
        let carried = travel.max(approach_now.min(0.0).abs() * stop.now * STOP_SHARE);
        approach_scale(room - carried - HALT_TOLERANCE, approach, band, stop)
    }

    /// The share the fence and self-collision allow the joint rates `rate` (commanded) and
    /// `rate_now` (the filter's output) at `q`, on top of `s`.
    fn scale_clearances(
        &self,
        q: &Joints,
        rate: &Joints,
        rate_now: &Joints,
        stop: &StopTimes,
        motion: &Generator,
        mut s: Scaling,
    ) -> Scaling {
        let dt = self.period_s;
        let (mut here, mut ahead, mut ahead_now) =
            ([0.0; MAX_CLEARANCES], [0.0; MAX_CLEARANCES], [0.0; MAX_CLEARANCES]);
        self.clearances(q, &mut here);
        self.clearances(&(q + rate * dt), &mut ahead);
        self.clearances(&(q + rate_now * dt), &mut ahead_now);
        let bounds = self.link_bounds(motion);
        for i in 0..self.n_clearances {
            let (margin, band, guard) = self.kind(i);
            let rate_c = (ahead[i] - here[i]) / dt;
            if rate_c >= 0.0 {
                continue;
            }
            let rate_u = ((ahead_now[i] - here[i]) / dt).min(0.0);
            let carried = self.shrink(i, &bounds).max(-rate_u * stop.now * STOP_SHARE);
            let delta = here[i] - margin - carried - HALT_TOLERANCE;
            s.limit(approach_scale(delta, rate_c, band, stop), guard);
        }
        s
    }

    /// The measure the singularity guard uses.
    pub fn singularity_measure(&self) -> SingularityMeasure {
        self.singularity.measure
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stop() -> StopTimes {
        StopTimes { t1: 0.4, t2: 0.2, now: 0.0 }
    }

    #[test]
    fn an_approach_scale_is_1_moving_away_and_0_without_room() {
        assert_eq!(approach_scale(0.0, 0.1, 0.1, &stop()), 1.0, "moving away is never slowed");
        assert_eq!(approach_scale(-1.0, 0.5, 0.1, &stop()), 1.0);
        assert_eq!(approach_scale(0.0, -0.1, 0.1, &stop()), 0.0);
        assert_eq!(approach_scale(-1e-3, -0.1, 0.1, &stop()), 0.0);
        assert_eq!(approach_scale(f64::NAN, -0.1, 0.1, &stop()), 0.0);
        assert_eq!(approach_scale(10.0, -0.1, 0.1, &stop()), 1.0, "far away: free");
    }

    #[test]
    fn an_approach_scale_falls_with_the_room_left_and_its_stop_fits_in_it() {
        let mut last = 1.0;
        for k in (1..=200).rev() {
            let delta = k as f64 * 1e-3;
            let s = approach_scale(delta, -0.4, 0.1, &stop());
            assert!(s <= last + 1e-15 && s > 0.0, "{delta}: {s}");
            // The stop from this share covers at most the room.
            let speed = 0.4 * s;
            let distance = STOP_SHARE * speed * (stop().t1 * s + stop().t2);
            assert!(distance <= delta * (1.0 + 1e-12), "{delta}: share {s} stops in {distance}");
            last = s;
        }
        // Within the band the ramp rules: √(δ/band).
        let s = approach_scale(0.025, -1e-6, 0.1, &stop());
        assert!((s - 0.5).abs() < 1e-9, "{s}");
    }
}
