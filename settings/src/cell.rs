//! The cell around the arm and the limits of the velocity commands, validated: `[tool]`,
//! `[base]`, `[twist]`, `[joint-guard]`, the twist guard of `[singularity]`, `[fence]` and
//! `[collision]`. One function per table, as in `validate`; the rules that need the arm (home
//! inside the fence and clear of self-collision, the twist and jog filters the generator
//! accepts) run in `validate::build` with the others across tables.
//!
//! Units in files: metres and degrees (rpy, angular speeds and accelerations, joint margins),
//! as everywhere; the validated types hold metres and radians.

use kinematics::geometry::{Capsule, HalfSpace};
use kinematics::{Pose, SingularityMeasure};
use nalgebra::Vector3;

use crate::plausible;
use crate::problems::{show, Problems};
use crate::raw::{RawCollision, RawFence, RawFrame, RawJointGuard, RawSingularity, RawTwist};

/// `[twist]`, validated: the largest speed, acceleration and jerk of the tool a twist is kept
/// within (m and rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwistLimits {
    /// m/s.
    pub linear_speed: f64,
    /// rad/s.
    pub angular_speed: f64,
    /// m/s².
    pub linear_acceleration: f64,
    /// rad/s².
    pub angular_acceleration: f64,
    /// m/s³.
    pub linear_jerk: f64,
    /// rad/s³.
    pub angular_jerk: f64,
}

/// How long the jerk of the twist and jog filters takes to rise from zero to its limit, s (the
/// filters' jerk limit is the commanded jerk limit over this: the velocity commands' jerk
/// changes within a few ticks, never in one).
pub const JERK_RISE_S: f64 = 0.01;

/// The share of a joint's acceleration and jerk limits (and of its velocity limit, for its
/// speed) a jog uses: the generator plans a little inside the limits, so a jog planned at them
/// would lag it by its rounding margin.
pub const JOG_SHARE: f64 = 0.98;

impl TwistLimits {
    /// The twist filter's limits, per component `[vx, vy, vz, ωx, ωy, ωz]`: the generator run
    /// on the twist itself, so its "velocity" is the tool's acceleration, its "acceleration" the
    /// tool's jerk, and its range the speed limit.
    pub fn filter_limits(&self) -> [dujd_otg::JointLimits; 6] {
        std::array::from_fn(|i| {
            let (v, a, j) = if i < 3 {
                (self.linear_speed, self.linear_acceleration, self.linear_jerk)
            } else {
                (self.angular_speed, self.angular_acceleration, self.angular_jerk)
            };
            dujd_otg::JointLimits { velocity: a, acceleration: j, jerk: j / JERK_RISE_S, min: -v, max: v }
        })
    }
}

/// The jog filter's limits, per joint: [`JOG_SHARE`] of the joint's acceleration and jerk
/// limits for the jog velocity's rate of change, of its velocity limit for its range.
pub fn jog_filter_limits(motion: &crate::MotionLimits) -> [dujd_otg::JointLimits; 6] {
    std::array::from_fn(|i| {
        let (v, a, j) = (motion.velocity[i], motion.acceleration[i], motion.jerk[i]);
        dujd_otg::JointLimits {
            velocity: JOG_SHARE * a,
            acceleration: JOG_SHARE * j,
            jerk: JOG_SHARE * j / JERK_RISE_S,
            min: -JOG_SHARE * v,
            max: JOG_SHARE * v,
        }
    })
}

/// `[joint-guard]`, validated, per joint (rad or m): twists and jogs slow down within
/// `slowdown` of `margin` from a position limit and stop at `margin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointGuard {
    /// Distance kept from each limit.
    pub margin: [f64; 6],
    /// The band beyond the margin where motion toward the limit slows down.
    pub slowdown: [f64; 6],
}

/// The twist guard of `[singularity]`, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularityGuard {
    /// What is measured.
    pub measure: SingularityMeasure,
    /// Where a twist toward a singularity starts slowing down.
    pub slowdown: f64,
    /// Where it has stopped.
    pub halt: f64,
}

/// `[fence]`, validated: half-spaces in {B} (every box as its six faces).
#[derive(Debug, Clone, PartialEq)]
pub struct Fence {
    /// Published setpoints keep at least this distance from every face, m.
    pub margin: f64,
    /// Approaches within this of the margin slow down, m.
    pub slowdown_distance: f64,
    /// The faces.
    pub half_spaces: Vec<HalfSpace>,
}

/// `[collision]`, validated. Its radii are also the links' thickness for the fence (the
/// table's defaults when it is not given).
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    /// Whether the guard runs (the table was given).
    pub enabled: bool,
    /// Published setpoints keep at least this distance between checked capsules, m.
    pub margin: f64,
    /// Approaches within this of the margin slow down, m.
    pub slowdown_distance: f64,
    /// The arm links' radius, m.
    pub link_radius: f64,
    /// The tool's radius, m.
    pub tool_radius: f64,
    /// Obstacles fixed in {B}.
    pub fixed: Vec<Capsule>,
}

/// `[tool]` or `[base]` (`table`): a transform within `max_m` of the origin.
pub(crate) fn frame(p: &mut Problems, table: &str, raw: &RawFrame, max_m: f64, what: &str) -> Pose {
    let mut ok = true;
    for (i, v) in raw.position.iter().enumerate() {
        let key = format!("{table}.position[{i}]");
        ok &= v.is_finite() && v.abs() <= max_m;
        if !v.is_finite() {
            p.fail(&key, show(*v), "must be finite");
        } else {
            p.within(&key, *v, -max_m, max_m, what);
        }
    }
    for (i, v) in raw.rpy.iter().enumerate() {
        let key = format!("{table}.rpy[{i}]");
        ok &= v.is_finite() && v.abs() <= 360.0;
        if !v.is_finite() {
            p.fail(&key, show(*v), "must be finite");
        } else {
            p.within(&key, *v, -360.0, 360.0, "degrees");
        }
    }
    if ok {
        Pose::from_rpy(raw.position.0, raw.rpy.map(f64::to_radians))
    } else {
        Pose::default()
    }
}

/// `[twist]`.
pub(crate) fn twist(p: &mut Problems, raw: &RawTwist) -> TwistLimits {
    let mut value = |key: &str, v: f64, max: f64, unit: &str| {
        let v = p.positive(key, v);
        if v.is_finite() && v > 0.0 {
            p.within(key, v, 0.0, max, unit);
        }
        v
    };
    let deg = f64::to_radians;
    TwistLimits {
        linear_speed: value(
            "twist.max-linear-speed",
            raw.max_linear_speed,
            plausible::TWIST_SPEED_MAX_M_S,
            "m/s",
        ),
        angular_speed: deg(value(
            "twist.max-angular-speed",
            raw.max_angular_speed,
            plausible::TWIST_ANGULAR_SPEED_MAX_DEG_S,
            "deg/s",
        )),
        linear_acceleration: value(
            "twist.max-linear-acceleration",
            raw.max_linear_acceleration,
            plausible::ACCELERATION_MAX,
            "m/s²",
        ),
        angular_acceleration: deg(value(
            "twist.max-angular-acceleration",
            raw.max_angular_acceleration,
            plausible::ACCELERATION_MAX.to_degrees(),
            "deg/s²",
        )),
        linear_jerk: value("twist.max-linear-jerk", raw.max_linear_jerk, plausible::JERK_MAX, "m/s³"),
        angular_jerk: deg(value(
            "twist.max-angular-jerk",
            raw.max_angular_jerk,
            plausible::JERK_MAX.to_degrees(),
            "deg/s³",
        )),
    }
}

/// `[joint-guard]`, per joint in internal units (`prismatic(i)` says which unit joint `i` takes).
pub(crate) fn joint_guard(
    p: &mut Problems,
    raw: &RawJointGuard,
    prismatic: impl Fn(usize) -> bool,
) -> JointGuard {
    let mut value = |key: &str, v: f64, max: f64, unit: &str| {
        let v = p.non_negative(key, v);
        if v.is_finite() && v >= 0.0 {
            p.within(key, v, 0.0, max, unit);
        }
        v
    };
    let margin_deg = value("joint-guard.margin-deg", raw.margin_deg, 90.0, "degrees");
    let margin_m = value("joint-guard.margin-m", raw.margin_m, 1.0, "m");
    let slowdown_deg = value("joint-guard.slowdown-deg", raw.slowdown_deg, 180.0, "degrees");
    let slowdown_m = value("joint-guard.slowdown-m", raw.slowdown_m, 1.0, "m");
    let pick = |i: usize, m: f64, deg: f64| if prismatic(i) { m } else { deg.to_radians() };
    JointGuard {
        margin: std::array::from_fn(|i| pick(i, margin_m, margin_deg)),
        slowdown: std::array::from_fn(|i| pick(i, slowdown_m, slowdown_deg)),
    }
}

/// The twist guard's keys of `[singularity]` (`det_threshold`: the damping threshold when it
/// passed `validate::damping`'s rule; without it, the `det` defaults derived from it are the
/// default threshold's and the rules relative to it are not checked, so the threshold alone is
/// blamed).
pub(crate) fn singularity_guard(
    p: &mut Problems,
    raw: &RawSingularity,
    det_threshold: Option<f64>,
) -> SingularityGuard {
    let threshold = det_threshold.unwrap_or(kinematics::DampingSchedule::default().det_threshold);
    let det = (SingularityMeasure::DetJ, 10.0 * threshold, 2.0 * threshold);
    let condition = (SingularityMeasure::ConditionNumber, 17.0, 30.0);
    let (measure, slowdown, halt) = p
        .choice("singularity.measure", &raw.measure, &[("det", det), ("condition", condition)])
        .unwrap_or(det);
    let derived_unknown = det_threshold.is_none() && (raw.slowdown.is_none() || raw.halt.is_none());
    let slowdown = raw.slowdown.unwrap_or(slowdown);
    let halt = raw.halt.unwrap_or(halt);
    let slowdown = p.positive("singularity.slowdown", slowdown);
    let halt = p.positive("singularity.halt", halt);
    if slowdown.is_finite() && halt.is_finite() && slowdown > 0.0 && halt > 0.0 {
        match measure {
            SingularityMeasure::DetJ if derived_unknown => {}
            SingularityMeasure::DetJ => {
                if slowdown <= halt {
                    p.fail(
                        "singularity.slowdown",
                        show(slowdown),
                        "must be above singularity.halt (|det J| falls toward a singularity)",
                    );
                }
                if let Some(det_threshold) = det_threshold.filter(|&t| halt < t) {
                    let rule = format!(
                        "must be at least singularity.det-threshold ({}): a twist halts before the daemon would damp",
                        show(det_threshold)
                    );
                    p.fail("singularity.halt", show(halt), &rule);
                }
            }
            SingularityMeasure::ConditionNumber => {
                if !(slowdown > 1.0 && halt > slowdown) {
                    p.fail(
                        "singularity.slowdown",
                        show(slowdown),
                        "must be above 1 and below singularity.halt (the condition number grows toward a singularity)",
                    );
                }
            }
        }
    }
    SingularityGuard { measure, slowdown, halt }
}

/// A margin and a slowdown distance (`table.margin`, `table.slowdown-distance`).
fn distances(p: &mut Problems, table: &str, margin: f64, slowdown: f64) -> (f64, f64) {
    let margin_key = format!("{table}.margin");
    let slowdown_key = format!("{table}.slowdown-distance");
    let margin = p.non_negative(&margin_key, margin);
    if margin.is_finite() && margin >= 0.0 {
        p.within(&margin_key, margin, 0.0, plausible::GUARD_DISTANCE_MAX_M, "m");
    }
    let slowdown = p.non_negative(&slowdown_key, slowdown);
    if slowdown.is_finite() && slowdown >= 0.0 {
        p.within(&slowdown_key, slowdown, 0.0, plausible::GUARD_DISTANCE_MAX_M, "m");
    }
    (margin, slowdown)
}

/// Three finite coordinates within ±`max` (`key[i]`); whether they are.
fn point(p: &mut Problems, key: &str, v: &[f64; 3], max: f64) -> bool {
    let mut ok = true;
    for (i, x) in v.iter().enumerate() {
        if !(x.is_finite() && x.abs() <= max) {
            p.fail(&format!("{key}[{i}]"), show(*x), &format!("must be finite and within ±{max} m"));
            ok = false;
        }
    }
    ok
}

/// `[fence]`; `None` without planes and boxes.
pub(crate) fn fence(p: &mut Problems, raw: &RawFence) -> Option<Fence> {
    let (margin, slowdown_distance) = distances(p, "fence", raw.margin, raw.slowdown_distance);
    let mut half_spaces = Vec::new();
    let max = plausible::CELL_MAX_M;
    for (k, plane) in raw.plane.iter().enumerate() {
        let key = format!("fence.plane[{k}]");
        let ok = point(p, &format!("{key}.point"), &plane.point, max);
        let n = Vector3::from(plane.normal.0);
        if !(n.iter().all(|v| v.is_finite()) && n.norm() > 1e-9) {
            p.fail(
                &format!("{key}.normal"),
                format!("{:?}", plane.normal),
                "must be a finite, non-zero vector",
            );
        } else if ok {
            half_spaces.push(HalfSpace::through(Vector3::from(plane.point.0), n));
        }
    }
    for (k, b) in raw.boxes.iter().enumerate() {
        let key = format!("fence.box[{k}]");
        let ok = point(p, &format!("{key}.min"), &b.min, max) & point(p, &format!("{key}.max"), &b.max, max);
        if ok && !(0..3).all(|i| b.min[i] < b.max[i]) {
            p.fail(&key, format!("min {:?}, max {:?}", b.min, b.max), "must have min < max on every axis");
        } else if ok {
            for i in 0..3 {
                let axis = Vector3::ith(i, 1.0);
                half_spaces.push(HalfSpace { normal: axis, offset: b.min[i] });
                half_spaces.push(HalfSpace { normal: -axis, offset: -b.max[i] });
            }
        }
    }
    if half_spaces.len() > plausible::FENCE_FACES_MAX {
        let rule = format!(
            "has {} faces (a box has six); at most {} are checked every tick",
            half_spaces.len(),
            plausible::FENCE_FACES_MAX
        );
        p.fail("fence", "", &rule);
    }
    (!half_spaces.is_empty()).then_some(Fence { margin, slowdown_distance, half_spaces })
}

/// `[collision]` (without the table: its defaults, not enabled).
pub(crate) fn collision(p: &mut Problems, given: &Option<RawCollision>) -> Collision {
    let default = RawCollision::default();
    let raw = given.as_ref().unwrap_or(&default);
    let (margin, slowdown_distance) = distances(p, "collision", raw.margin, raw.slowdown_distance);
    let radius = |p: &mut Problems, key: &str, v: f64| {
        let v = p.non_negative(key, v);
        if v.is_finite() && v >= 0.0 {
            p.within(key, v, 0.0, plausible::CAPSULE_RADIUS_MAX_M, "m");
        }
        v
    };
    let link_radius = radius(p, "collision.link-radius", raw.link_radius);
    let tool_radius = radius(p, "collision.tool-radius", raw.tool_radius);
    let mut fixed = Vec::new();
    for (k, c) in raw.fixed.iter().enumerate() {
        let key = format!("collision.fixed[{k}]");
        let max = plausible::CELL_MAX_M;
        let ok = point(p, &format!("{key}.from"), &c.from, max) & point(p, &format!("{key}.to"), &c.to, max);
        let r = radius(p, &format!("{key}.radius"), c.radius);
        if ok && r.is_finite() {
            fixed.push(Capsule { a: Vector3::from(c.from.0), b: Vector3::from(c.to.0), radius: r });
        }
    }
    if fixed.len() > plausible::FIXED_CAPSULES_MAX {
        let rule = format!("at most {} fixed capsules are checked every tick", plausible::FIXED_CAPSULES_MAX);
        p.fail("collision.fixed", fixed.len(), &rule);
    }
    Collision { enabled: given.is_some(), margin, slowdown_distance, link_radius, tool_radius, fixed }
}
