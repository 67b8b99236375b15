//! ROS messages in, dujd's payloads out: every check an incoming message must pass before it
//! reaches the daemon, as pure code over the message and a [`ClockPair`] (no I/O), so each
//! refusal is unit-tested.
//!
//! - [`PoseTargets`]: `geometry_msgs/PoseStamped` → [`PoseCommand`]. The frame must be the
//!   configured base frame; every number finite; the quaternion unit within the daemon's own
//!   tolerance (`loop.quaternion-tolerance`; the bridge then normalises it).
//! - [`Twists`]: `geometry_msgs/TwistStamped` → [`TwistCommand`]. The frame names the axes: the
//!   base frame is the daemon's world {W} ([`TwistCommand::FRAME_WORLD`]), the configured tool
//!   frame the tool's {T} ([`TwistCommand::FRAME_TOOL`]); any other is refused. Every number
//!   finite; m/s and rad/s (never unitless).
//! - [`JointJogs`]: `control_msgs/JointJog` → [`JointJogCommand`], by joint name: the joints
//!   named are jogged (the mask), the others hold; a name not configured or named twice is
//!   refused, as is a jog with `displacements` (dujd jogs by velocity only: a displacement
//!   would be a position target, which is a pose's or a trajectory's job); `velocities` one per
//!   name, finite; `duration` is ignored (a jog holds until the next one or the daemon's stale
//!   timeout).
//! - [`JointStates`]: `sensor_msgs/JointState` → [`JointState`], mapped by joint name (any order;
//!   every configured joint exactly once; other names refused, or ignored with `extra-joints =
//!   "ignore"`); `position` as long as `name`, `velocity` as long or empty (then the velocities
//!   are marked invalid); every used number finite.
//!
//! Every input's stamp must lie within `[stamps]` ([`crate::stamp`]) and after the previous
//! message's of that input ([`Stream`]); the three commands' rate within `[limits]
//! max-command-rate-hz`, beyond a burst of the daemon's command buffer (a token bucket: a bridge
//! that read a backlog at once does not drop it, a flood is cut).
//!
//! Each refusal is a [`Refusal`]: the counted [`Reason`] and a sentence for the log naming what
//! was wrong.

use std::fmt;

use dujd_ros_msgs::{Time, Vector3};
use messages::{JointJogCommand, JointState, PoseCommand, TwistCommand};

use crate::config::ExtraJoints;
use crate::counters::Reason;
use crate::stamp::{self, ClockPair, StampError, StampRules, StampTaken};

/// A refused message: why (counted) and what exactly (logged).
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// The counted reason.
    pub reason: Reason,
    /// What was wrong, for the log.
    pub detail: String,
}

impl Refusal {
    fn new(reason: Reason, detail: impl Into<String>) -> Self {
        Self { reason, detail: detail.into() }
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.reason, self.detail)
    }
}

/// A message that passed: the payload for the daemon and how its stamp was taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accepted<T> {
    /// The payload.
    pub payload: T,
    /// How its stamp was taken.
    pub stamp: StampTaken,
}

/// A ROS stamp as a monotonic one, after `previous_ns` (the last forwarded message's).
pub fn check_stamp(
    t: Time,
    now: ClockPair,
    rules: &StampRules,
    previous_ns: Option<u64>,
) -> Result<(u64, StampTaken), Refusal> {
    let (ns, taken) = stamp::to_monotonic(t, now, rules).map_err(|e| {
        let ros_ns = t.to_ns().unwrap_or(0);
        let off_ms = (ros_ns - now.realtime_ns) as f64 * 1e-6;
        match e {
            StampError::Malformed => Refusal::new(
                Reason::MalformedStamp,
                format!("stamp {}.{:09}: nanosec must be below 1e9", t.sec, t.nanosec),
            ),
            StampError::Unset => {
                Refusal::new(Reason::UnsetStamp, "stamp is zero (unset), and [stamps] zero = \"reject\"")
            }
            StampError::TooOld => Refusal::new(
                Reason::StampTooOld,
                format!(
                    "stamp {}.{:09} is {:.3} ms old, more than [stamps] max-age-ms = {}",
                    t.sec,
                    t.nanosec,
                    -off_ms,
                    rules.max_age_ns as f64 * 1e-6
                ),
            ),
            StampError::InFuture => Refusal::new(
                Reason::StampInFuture,
                format!(
                    "stamp {}.{:09} is {:.3} ms ahead of this host's clock, more than [stamps] max-lead-ms = {}",
                    t.sec,
                    t.nanosec,
                    off_ms,
                    rules.max_lead_ns as f64 * 1e-6
                ),
            ),
        }
    })?;
    // A zero stamp is the arrival time, and a stamp a little ahead of the clock is taken as now
    // (the poll read its clock before draining: a message sent meanwhile is "ahead"). Either is
    // in arrival order: messages drained in one poll share its clock reading, so each is taken a
    // nanosecond after the one before (the order of two stamps both ahead of the clock reading
    // is not judged).
    if let (StampTaken::Arrival | StampTaken::Clamped, Some(prev)) = (taken, previous_ns) {
        return Ok((ns.max(prev + 1), taken));
    }
    if let Some(prev) = previous_ns.filter(|&p| ns <= p) {
        return Err(Refusal::new(
            Reason::StampOutOfOrder,
            format!("stamp is {:.3} ms before or at the previous message's", (prev - ns) as f64 * 1e-6),
        ));
    }
    Ok((ns, taken))
}

/// A token bucket: `burst` messages back to back, then `rate_hz` sustained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimit {
    rate_per_ns: f64,
    burst: f64,
    tokens: f64,
    last_ns: Option<u64>,
}

impl RateLimit {
    /// A full bucket.
    pub fn new(rate_hz: f64, burst: u32) -> Self {
        let burst = f64::from(burst.max(1));
        Self { rate_per_ns: rate_hz * 1e-9, burst, tokens: burst, last_ns: None }
    }

    /// Takes a token at `now_ns` if there is one.
    pub fn admit(&mut self, now_ns: u64) -> bool {
        if let Some(last) = self.last_ns {
            self.tokens =
                (self.tokens + now_ns.saturating_sub(last) as f64 * self.rate_per_ns).min(self.burst);
        }
        self.last_ns = Some(now_ns);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// One input's stream of messages: the stamp rules and order, the rate limit (commands only)
/// and the numbering of what is forwarded.
#[derive(Debug, Clone)]
pub struct Stream {
    stamps: StampRules,
    rate: Option<RateLimit>,
    /// What the flood refusal calls the messages (`"poses"`).
    plural: &'static str,
    last_stamp_ns: Option<u64>,
    last_seq: u64,
}

impl Stream {
    /// A stream of `plural` with `stamps`, limited to `rate` if given.
    pub fn new(stamps: StampRules, rate: Option<RateLimit>, plural: &'static str) -> Self {
        Self { stamps, rate, plural, last_stamp_ns: None, last_seq: 0 }
    }

    /// The checks every message of the stream passes last (its stamp, then the rate), and, if
    /// it passes, its sequence number, monotonic stamp and how that was taken.
    fn admit(&mut self, t: Time, now: ClockPair) -> Result<(u64, u64, StampTaken), Refusal> {
        let (stamp_ns, taken) = check_stamp(t, now, &self.stamps, self.last_stamp_ns)?;
        if let Some(rate) = &mut self.rate {
            if !rate.admit(now.monotonic_ns) {
                return Err(Refusal::new(
                    Reason::Flood,
                    format!("more {} than [limits] max-command-rate-hz allows", self.plural),
                ));
            }
        }
        self.last_stamp_ns = Some(stamp_ns);
        self.last_seq += 1;
        Ok((self.last_seq, stamp_ns, taken))
    }
}

/// The first of `values` that is not finite, refused naming its field.
fn all_finite<const N: usize>(prefix: &str, fields: [&str; N], values: [f64; N]) -> Result<(), Refusal> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Refusal::new(Reason::NonFinite, format!("{prefix}.{} = {}", fields[i], values[i]))),
        None => Ok(()),
    }
}

/// A name that appears twice in `names`, refused.
fn no_name_twice(names: &[String]) -> Result<(), Refusal> {
    match names.iter().enumerate().find(|(i, name)| names[..*i].contains(name)) {
        Some((i, name)) => Err(Refusal::new(Reason::JointNames, format!("name[{i}] {name:?} appears twice"))),
        None => Ok(()),
    }
}

/// A name in `names` that is not one of the configured `joints`, refused.
fn only_configured(names: &[String], joints: &[String; 6]) -> Result<(), Refusal> {
    match names.iter().find(|name| !joints.contains(name)) {
        Some(unknown) => Err(Refusal::new(
            Reason::JointNames,
            format!("joint {unknown:?} is not one of the configured {joints:?}"),
        )),
        None => Ok(()),
    }
}

/// What [`PoseTargets`] checks a pose against.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRules {
    /// `header.frame_id` must be this.
    pub base_frame: String,
    /// `|‖q‖ − 1|` at most this (the daemon's `loop.quaternion-tolerance`).
    pub quaternion_tolerance: f64,
    /// Stamp bounds.
    pub stamps: StampRules,
    /// Set `PoseCommand::FLAG_ALLOW_BRANCH_CHANGE`.
    pub allow_branch_change: bool,
}

/// The PoseStamped input: checks, numbering, the rate limit.
#[derive(Debug, Clone)]
pub struct PoseTargets {
    rules: PoseRules,
    stream: Stream,
}

impl PoseTargets {
    /// An input with `rules`, forwarding at most `rate` (see [`RateLimit`]).
    pub fn new(rules: PoseRules, rate: RateLimit) -> Self {
        let stream = Stream::new(rules.stamps, Some(rate), "poses");
        Self { rules, stream }
    }

    /// The command for `pose`, or why not. `now` is the time of arrival.
    pub fn accept(
        &mut self,
        pose: &dujd_ros_msgs::PoseStamped,
        now: ClockPair,
    ) -> Result<Accepted<PoseCommand>, Refusal> {
        let r = &self.rules;
        if pose.header.frame_id != r.base_frame {
            return Err(Refusal::new(
                Reason::WrongFrame,
                format!("frame_id {:?} is not the base frame {:?}", pose.header.frame_id, r.base_frame),
            ));
        }
        let p = pose.pose.position;
        let q = pose.pose.orientation;
        all_finite(
            "pose",
            [
                "position.x",
                "position.y",
                "position.z",
                "orientation.x",
                "orientation.y",
                "orientation.z",
                "orientation.w",
            ],
            [p.x, p.y, p.z, q.x, q.y, q.z, q.w],
        )?;
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        if (norm - 1.0).abs() > r.quaternion_tolerance {
            return Err(Refusal::new(
                Reason::NonUnitQuaternion,
                format!("|orientation| = {norm:.6}, off 1 by more than {}", r.quaternion_tolerance),
            ));
        }
        let (seq, stamp_ns, taken) = self.stream.admit(pose.header.stamp, now)?;
        let flags = if r.allow_branch_change { PoseCommand::FLAG_ALLOW_BRANCH_CHANGE } else { 0 };
        Ok(Accepted {
            payload: PoseCommand {
                seq,
                stamp_ns,
                position_m: [p.x, p.y, p.z],
                orientation_xyzw: [q.x / norm, q.y / norm, q.z / norm, q.w / norm],
                flags,
                ..PoseCommand::default()
            },
            stamp: taken,
        })
    }
}

/// The frames a twist may be given in.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TwistFrames {
    /// The base frame: the axes of the daemon's world {W} (`arm.base-frame`).
    pub base: String,
    /// The tool frame {T} (`arm.tool-frame`); `None`: twists in the base frame only.
    pub tool: Option<String>,
}

/// The TwistStamped input: the frame, checks, numbering, the rate limit.
#[derive(Debug, Clone)]
pub struct Twists {
    frames: TwistFrames,
    stream: Stream,
}

impl Twists {
    /// An input in `frames` with `stamps`, forwarding at most `rate`.
    pub fn new(frames: TwistFrames, stamps: StampRules, rate: RateLimit) -> Self {
        Self { frames, stream: Stream::new(stamps, Some(rate), "twists") }
    }

    /// The command for `twist`, or why not. `now` is the time of arrival.
    pub fn accept(
        &mut self,
        twist: &dujd_ros_msgs::TwistStamped,
        now: ClockPair,
    ) -> Result<Accepted<TwistCommand>, Refusal> {
        let f = &self.frames;
        let frame_id = &twist.header.frame_id;
        let frame = if *frame_id == f.base {
            TwistCommand::FRAME_WORLD
        } else if f.tool.as_ref() == Some(frame_id) {
            TwistCommand::FRAME_TOOL
        } else {
            let tool = f.tool.as_ref().map_or(String::new(), |t| format!(" nor the tool frame {t:?}"));
            return Err(Refusal::new(
                Reason::WrongFrame,
                format!("frame_id {frame_id:?} is neither the base frame {:?}{tool}", f.base),
            ));
        };
        let (v, w) = (twist.twist.linear, twist.twist.angular);
        let xyz = |v: Vector3| [v.x, v.y, v.z];
        let [vx, vy, vz] = xyz(v);
        let [wx, wy, wz] = xyz(w);
        all_finite(
            "twist",
            ["linear.x", "linear.y", "linear.z", "angular.x", "angular.y", "angular.z"],
            [vx, vy, vz, wx, wy, wz],
        )?;
        let (seq, stamp_ns, taken) = self.stream.admit(twist.header.stamp, now)?;
        Ok(Accepted {
            payload: TwistCommand {
                seq,
                stamp_ns,
                linear_m_s: xyz(v),
                angular_rad_s: xyz(w),
                frame,
                flags: 0,
            },
            stamp: taken,
        })
    }
}

/// The JointJog input: mapping by name, checks, numbering, the rate limit.
#[derive(Debug, Clone)]
pub struct JointJogs {
    joint_names: [String; 6],
    stream: Stream,
}

impl JointJogs {
    /// An input for the six `joint_names` (q1..q6) with `stamps`, forwarding at most `rate`.
    pub fn new(joint_names: [String; 6], stamps: StampRules, rate: RateLimit) -> Self {
        Self { joint_names, stream: Stream::new(stamps, Some(rate), "jogs") }
    }

    /// The command for `jog`, or why not. `now` is the time of arrival.
    pub fn accept(
        &mut self,
        jog: &dujd_ros_msgs::JointJog,
        now: ClockPair,
    ) -> Result<Accepted<JointJogCommand>, Refusal> {
        if !jog.displacements.is_empty() {
            return Err(Refusal::new(
                Reason::Displacements,
                format!(
                    "{} displacements: dujd jogs by velocity only (leave displacements empty, give velocities)",
                    jog.displacements.len()
                ),
            ));
        }
        let names = &jog.joint_names;
        if names.is_empty() || jog.velocities.len() != names.len() {
            return Err(Refusal::new(
                Reason::JointCount,
                format!(
                    "{} names, {} velocities: needs at least one joint and a velocity for each",
                    names.len(),
                    jog.velocities.len()
                ),
            ));
        }
        no_name_twice(names)?;
        only_configured(names, &self.joint_names)?;
        let mut velocities = [0.0; 6];
        let mut mask = 0;
        for (name, &v) in names.iter().zip(&jog.velocities) {
            if !v.is_finite() {
                return Err(Refusal::new(Reason::NonFinite, format!("joint {name:?}: velocity {v}")));
            }
            let i = self.joint_names.iter().position(|j| j == name).unwrap_or_default();
            velocities[i] = v;
            mask |= 1 << i;
        }
        let (seq, stamp_ns, taken) = self.stream.admit(jog.header.stamp, now)?;
        Ok(Accepted { payload: JointJogCommand { seq, stamp_ns, velocities, mask, flags: 0 }, stamp: taken })
    }
}

/// The joint-state input: mapping by name, checks, numbering.
#[derive(Debug, Clone)]
pub struct JointStates {
    joint_names: [String; 6],
    extra: ExtraJoints,
    stream: Stream,
}

impl JointStates {
    /// An input for the six `joint_names` (q1..q6).
    pub fn new(joint_names: [String; 6], extra: ExtraJoints, stamps: StampRules) -> Self {
        Self { joint_names, extra, stream: Stream::new(stamps, None, "joint states") }
    }

    /// The daemon's joint state for `state`, or why not. `now` is the time of arrival.
    pub fn accept(
        &mut self,
        state: &dujd_ros_msgs::JointState,
        now: ClockPair,
    ) -> Result<Accepted<JointState>, Refusal> {
        let n = state.name.len();
        let too_few = n < 6;
        let too_many = n > 6 && self.extra == ExtraJoints::Reject;
        if too_few
            || too_many
            || state.position.len() != n
            || !(state.velocity.is_empty() || state.velocity.len() == n)
        {
            return Err(Refusal::new(
                Reason::JointCount,
                format!(
                    "{n} names, {} positions, {} velocities: needs the 6 configured joints{}, positions for each name, velocities for each or none",
                    state.position.len(),
                    state.velocity.len(),
                    if self.extra == ExtraJoints::Reject { " and no others" } else { "" }
                ),
            ));
        }
        no_name_twice(&state.name)?;
        if self.extra == ExtraJoints::Reject {
            only_configured(&state.name, &self.joint_names)?;
        }
        let mut index = [0usize; 6];
        for (slot, joint) in index.iter_mut().zip(&self.joint_names) {
            *slot = state.name.iter().position(|name| name == joint).ok_or_else(|| {
                Refusal::new(
                    Reason::JointNames,
                    format!("joint {joint:?} is missing from name {:?}", state.name),
                )
            })?;
        }
        let positions: [f64; 6] = std::array::from_fn(|i| state.position[index[i]]);
        let has_velocity = !state.velocity.is_empty();
        let velocities: [f64; 6] =
            std::array::from_fn(|i| if has_velocity { state.velocity[index[i]] } else { 0.0 });
        for (i, (p, v)) in positions.iter().zip(&velocities).enumerate() {
            if !p.is_finite() || !v.is_finite() {
                return Err(Refusal::new(
                    Reason::NonFinite,
                    format!("joint {:?}: position {p}, velocity {v}", self.joint_names[i]),
                ));
            }
        }
        let (seq, stamp_ns, taken) = self.stream.admit(state.header.stamp, now)?;
        let valid = JointState::VALID_POSITIONS | if has_velocity { JointState::VALID_VELOCITIES } else { 0 };
        Ok(Accepted {
            payload: JointState { seq, stamp_ns, positions, velocities, valid, ..JointState::default() },
            stamp: taken,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stamp::ZeroStamp;
    use dujd_ros_msgs::Time;

    const NOW: ClockPair = ClockPair { realtime_ns: 1_766_000_000_000_000_000, monotonic_ns: 9_000_000_000 };
    const STAMPS: StampRules =
        StampRules { max_age_ns: 100_000_000, max_lead_ns: 10_000_000, zero: ZeroStamp::Arrival };

    fn rules() -> PoseRules {
        PoseRules {
            base_frame: "base_link".into(),
            quaternion_tolerance: 1e-3,
            stamps: STAMPS,
            allow_branch_change: false,
        }
    }

    fn poses() -> PoseTargets {
        PoseTargets::new(rules(), RateLimit::new(1000.0, 32))
    }

    fn pose(ago_ns: i64) -> dujd_ros_msgs::PoseStamped {
        dujd_ros_msgs::PoseStamped {
            header: dujd_ros_msgs::Header {
                stamp: Time::from_ns(NOW.realtime_ns - ago_ns),
                frame_id: "base_link".into(),
            },
            pose: dujd_ros_msgs::Pose {
                position: dujd_ros_msgs::Point { x: 0.6, y: 0.3, z: 0.6 },
                orientation: dujd_ros_msgs::Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 },
            },
        }
    }

    fn at(ns_later: u64) -> ClockPair {
        ClockPair {
            realtime_ns: NOW.realtime_ns + ns_later as i64,
            monotonic_ns: NOW.monotonic_ns + ns_later,
        }
    }

    fn reason<T: fmt::Debug>(r: Result<T, Refusal>) -> Reason {
        r.expect_err("refused").reason
    }

    #[test]
    fn a_good_pose_becomes_a_command_stamped_on_the_monotonic_clock() {
        let mut p = poses();
        let c = p.accept(&pose(2_000_000), NOW).unwrap();
        assert_eq!(c.stamp, StampTaken::AsIs);
        let cmd = c.payload;
        assert_eq!((cmd.seq, cmd.stamp_ns), (1, NOW.monotonic_ns - 2_000_000));
        assert_eq!(cmd.position_m, [0.6, 0.3, 0.6]);
        assert_eq!(cmd.orientation_xyzw, [0.0, 0.0, 0.6, 0.8]);
        assert_eq!((cmd.flags, cmd.unknown_flags()), (0, 0));
        assert_eq!(p.accept(&pose(1_000_000), NOW).unwrap().payload.seq, 2);
    }

    #[test]
    fn a_pose_in_another_frame_is_refused_naming_both_frames() {
        let mut bad = pose(0);
        bad.header.frame_id = "map".into();
        let e = poses().accept(&bad, NOW).unwrap_err();
        assert_eq!(e.reason, Reason::WrongFrame);
        assert!(e.detail.contains("\"map\"") && e.detail.contains("\"base_link\""), "{e}");
    }

    #[test]
    fn nan_and_infinity_are_refused_naming_the_field() {
        let mut bad = pose(0);
        bad.pose.position.y = f64::NAN;
        let e = poses().accept(&bad, NOW).unwrap_err();
        assert_eq!(e.reason, Reason::NonFinite);
        assert!(e.detail.contains("position.y"), "{e}");
        let mut bad = pose(0);
        bad.pose.orientation.w = f64::INFINITY;
        assert_eq!(reason(poses().accept(&bad, NOW)), Reason::NonFinite);
    }

    #[test]
    fn a_quaternion_off_unit_beyond_the_daemons_tolerance_is_refused_and_a_near_one_normalised() {
        let mut bad = pose(0);
        bad.pose.orientation = dujd_ros_msgs::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.9 };
        assert_eq!(reason(poses().accept(&bad, NOW)), Reason::NonUnitQuaternion);
        let mut zero = pose(0);
        zero.pose.orientation = dujd_ros_msgs::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 };
        assert_eq!(reason(poses().accept(&zero, NOW)), Reason::NonUnitQuaternion);
        let mut near = pose(0);
        near.pose.orientation = dujd_ros_msgs::Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0005 };
        let q = poses().accept(&near, NOW).unwrap().payload.orientation_xyzw;
        assert!((q[3] - 1.0).abs() < 1e-15, "{q:?}");
    }

    #[test]
    fn stamps_far_off_or_out_of_order_are_refused() {
        assert_eq!(reason(poses().accept(&pose(200_000_000), NOW)), Reason::StampTooOld);
        assert_eq!(reason(poses().accept(&pose(-50_000_000), NOW)), Reason::StampInFuture);
        let mut p = poses();
        p.accept(&pose(1_000_000), NOW).unwrap();
        assert_eq!(reason(p.accept(&pose(1_000_000), NOW)), Reason::StampOutOfOrder, "the same stamp again");
        assert_eq!(reason(p.accept(&pose(3_000_000), NOW)), Reason::StampOutOfOrder, "an older one");
        let mut unset = pose(0);
        unset.header.stamp = dujd_ros_msgs::Time::default();
        assert_eq!(poses().accept(&unset, NOW).unwrap().stamp, StampTaken::Arrival);
    }

    #[test]
    fn stamps_a_little_ahead_read_in_one_poll_are_taken_in_arrival_order() {
        // Two poses sent after the poll read its clock, drained by the same poll: both ahead of
        // the reading, both taken as now, the second a nanosecond later (not "out of order").
        let mut p = poses();
        let first = p.accept(&pose(-1_000_000), NOW).unwrap();
        let second = p.accept(&pose(-1_500_000), NOW).unwrap();
        assert_eq!((first.stamp, second.stamp), (StampTaken::Clamped, StampTaken::Clamped));
        assert_eq!(second.payload.stamp_ns, first.payload.stamp_ns + 1);
    }

    #[test]
    fn unstamped_messages_read_in_one_poll_are_taken_in_arrival_order() {
        let mut s = JointStates::new(names(), ExtraJoints::Reject, STAMPS);
        let mut unset = state(&ALL, &[0.0; 6]);
        unset.header.stamp = Time::default();
        let first = s.accept(&unset, NOW).unwrap().payload.stamp_ns;
        let second = s.accept(&unset, NOW).unwrap().payload.stamp_ns;
        assert_eq!((first, second), (NOW.monotonic_ns, NOW.monotonic_ns + 1));
    }

    #[test]
    fn a_flood_is_cut_after_the_daemons_buffer_and_the_rate_recovers() {
        let mut p = poses();
        let mut accepted = 0;
        let mut flood = 0;
        // 100 poses within 100 µs: 32 fit the burst, the rest is a flood.
        for i in 0..100u64 {
            match p.accept(&pose(-(i as i64) * 1000 + 1_000_000), at(i * 1000)) {
                Ok(_) => accepted += 1,
                Err(Refusal { reason: Reason::Flood, .. }) => flood += 1,
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!((accepted, flood), (32, 68));
        // 10 ms later, 10 more tokens (1 kHz).
        let later: Vec<_> =
            (0..12u64).map(|i| p.accept(&pose(-10_000_000 - i as i64 * 1000), at(10_100_000 + i))).collect();
        assert_eq!(later.iter().filter(|r| r.is_ok()).count(), 10, "{later:?}");
    }

    fn names() -> [String; 6] {
        std::array::from_fn(|i| format!("joint_{}", i + 1))
    }

    fn state(names: &[&str], positions: &[f64]) -> dujd_ros_msgs::JointState {
        dujd_ros_msgs::JointState {
            header: dujd_ros_msgs::Header {
                stamp: Time::from_ns(NOW.realtime_ns - 1_000_000),
                frame_id: String::new(),
            },
            name: names.iter().map(|s| s.to_string()).collect(),
            position: positions.to_vec(),
            velocity: Vec::new(),
            effort: Vec::new(),
        }
    }

    const ALL: [&str; 6] = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"];

    #[test]
    fn joint_states_are_mapped_by_name_in_any_order() {
        let mut s = JointStates::new(names(), ExtraJoints::Reject, STAMPS);
        let shuffled = ["joint_6", "joint_2", "joint_1", "joint_5", "joint_4", "joint_3"];
        let mut msg = state(&shuffled, &[6.0, 2.0, 1.0, 5.0, 4.0, 3.0]);
        msg.velocity = vec![-6.0, -2.0, -1.0, -5.0, -4.0, -3.0];
        let js = s.accept(&msg, NOW).unwrap().payload;
        assert_eq!(js.positions, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(js.velocities, [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0]);
        assert_eq!(js.valid, JointState::VALID_POSITIONS | JointState::VALID_VELOCITIES);
        assert_eq!((js.seq, js.stamp_ns), (1, NOW.monotonic_ns - 1_000_000));
    }

    #[test]
    fn without_velocities_only_the_positions_are_valid() {
        let mut s = JointStates::new(names(), ExtraJoints::Reject, STAMPS);
        let js = s.accept(&state(&ALL, &[0.0; 6]), NOW).unwrap().payload;
        assert_eq!(js.valid, JointState::VALID_POSITIONS);
    }

    #[test]
    fn wrong_joint_names_or_counts_are_refused() {
        let mut s = JointStates::new(names(), ExtraJoints::Reject, STAMPS);
        assert_eq!(reason(s.accept(&state(&ALL[..5], &[0.0; 5]), NOW)), Reason::JointCount);
        assert_eq!(reason(s.accept(&state(&ALL, &[0.0; 5]), NOW)), Reason::JointCount);
        let mut seven = ALL.to_vec();
        seven.push("gripper");
        assert_eq!(reason(s.accept(&state(&seven, &[0.0; 7]), NOW)), Reason::JointCount);
        let renamed = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "wrist_x"];
        let e = s.accept(&state(&renamed, &[0.0; 6]), NOW).unwrap_err();
        assert_eq!(e.reason, Reason::JointNames);
        assert!(e.detail.contains("wrist_x"), "{e}");
        let twice = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_5"];
        assert_eq!(reason(s.accept(&state(&twice, &[0.0; 6]), NOW)), Reason::JointNames);
        let mut bad_velocities = state(&ALL, &[0.0; 6]);
        bad_velocities.velocity = vec![0.0; 3];
        assert_eq!(reason(s.accept(&bad_velocities, NOW)), Reason::JointCount);
    }

    #[test]
    fn extra_joints_may_be_ignored() {
        let mut s = JointStates::new(names(), ExtraJoints::Ignore, STAMPS);
        let mut seven = ALL.to_vec();
        seven.insert(2, "gripper");
        let js = s.accept(&state(&seven, &[1.0, 2.0, 99.0, 3.0, 4.0, 5.0, 6.0]), NOW).unwrap().payload;
        assert_eq!(js.positions, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        // Still: every configured joint must be there.
        let mut missing = ALL[..5].to_vec();
        missing.push("gripper");
        assert_eq!(reason(s.accept(&state(&missing, &[0.0; 6]), NOW)), Reason::JointNames);
    }

    #[test]
    fn a_non_finite_joint_or_a_far_stamp_is_refused() {
        let mut s = JointStates::new(names(), ExtraJoints::Reject, STAMPS);
        assert_eq!(
            reason(s.accept(&state(&ALL, &[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]), NOW)),
            Reason::NonFinite
        );
        let mut old = state(&ALL, &[0.0; 6]);
        old.header.stamp = Time::from_ns(NOW.realtime_ns - 1_000_000_000);
        assert_eq!(reason(s.accept(&old, NOW)), Reason::StampTooOld);
    }

    fn twists() -> Twists {
        let frames = TwistFrames { base: "base_link".into(), tool: Some("tool0".into()) };
        Twists::new(frames, STAMPS, RateLimit::new(1000.0, 32))
    }

    fn twist(frame: &str, linear: [f64; 3], angular: [f64; 3]) -> dujd_ros_msgs::TwistStamped {
        let v = |[x, y, z]: [f64; 3]| Vector3 { x, y, z };
        dujd_ros_msgs::TwistStamped {
            header: dujd_ros_msgs::Header {
                stamp: Time::from_ns(NOW.realtime_ns - 1_000_000),
                frame_id: frame.into(),
            },
            twist: dujd_ros_msgs::Twist { linear: v(linear), angular: v(angular) },
        }
    }

    #[test]
    fn a_twist_in_the_base_or_the_tool_frame_becomes_a_command_in_those_axes() {
        let mut t = twists();
        let c = t.accept(&twist("base_link", [0.1, 0.0, -0.2], [0.0, 0.3, 0.0]), NOW).unwrap().payload;
        assert_eq!((c.seq, c.stamp_ns, c.frame, c.flags), (1, NOW.monotonic_ns - 1_000_000, 0, 0));
        assert_eq!((c.linear_m_s, c.angular_rad_s), ([0.1, 0.0, -0.2], [0.0, 0.3, 0.0]));
        assert_eq!(c.frame, TwistCommand::FRAME_WORLD);
        let mut later = twist("tool0", [0.0; 3], [0.0, 0.0, 1.0]);
        later.header.stamp = Time::from_ns(NOW.realtime_ns);
        let c = t.accept(&later, NOW).unwrap().payload;
        assert_eq!((c.seq, c.frame), (2, TwistCommand::FRAME_TOOL));
        assert_eq!(c.check(NOW.monotonic_ns, 100_000_000, 1_000_000), Ok(()), "the daemon's own check");
    }

    #[test]
    fn a_twist_in_another_frame_or_with_a_nan_is_refused_naming_it() {
        let e = twists().accept(&twist("map", [0.0; 3], [0.0; 3]), NOW).unwrap_err();
        assert_eq!(e.reason, Reason::WrongFrame);
        assert!(e.detail.contains("\"map\"") && e.detail.contains("\"tool0\""), "{e}");
        let base_only = TwistFrames { base: "base_link".into(), tool: None };
        let mut t = Twists::new(base_only, STAMPS, RateLimit::new(1000.0, 32));
        assert_eq!(reason(t.accept(&twist("tool0", [0.0; 3], [0.0; 3]), NOW)), Reason::WrongFrame);
        let e = twists().accept(&twist("base_link", [0.0; 3], [0.0, f64::NAN, 0.0]), NOW).unwrap_err();
        assert_eq!(e.reason, Reason::NonFinite);
        assert!(e.detail.contains("angular.y"), "{e}");
        let mut old = twist("base_link", [0.0; 3], [0.0; 3]);
        old.header.stamp = Time::from_ns(NOW.realtime_ns - 1_000_000_000);
        assert_eq!(reason(twists().accept(&old, NOW)), Reason::StampTooOld);
    }

    fn jogs() -> JointJogs {
        JointJogs::new(names(), STAMPS, RateLimit::new(1000.0, 32))
    }

    fn jog(names: &[&str], velocities: &[f64]) -> dujd_ros_msgs::JointJog {
        dujd_ros_msgs::JointJog {
            header: dujd_ros_msgs::Header { stamp: Time::default(), frame_id: String::new() },
            joint_names: names.iter().map(|s| s.to_string()).collect(),
            velocities: velocities.to_vec(),
            ..dujd_ros_msgs::JointJog::default()
        }
    }

    #[test]
    fn a_jog_of_some_joints_by_name_sets_their_velocities_and_mask_only() {
        let c = jogs().accept(&jog(&["joint_5", "joint_2"], &[-0.5, 0.25]), NOW).unwrap();
        assert_eq!(c.stamp, StampTaken::Arrival, "an unset stamp is the arrival time");
        let c = c.payload;
        assert_eq!(c.velocities, [0.0, 0.25, 0.0, 0.0, -0.5, 0.0]);
        assert_eq!(c.mask, 0b01_0010);
        assert!(c.jogged(1) && c.jogged(4) && !c.jogged(0));
        assert_eq!((c.seq, c.stamp_ns, c.flags), (1, NOW.monotonic_ns, 0));
        assert_eq!(c.check(NOW.monotonic_ns, 100_000_000, 1_000_000), Ok(()));
    }

    #[test]
    fn a_jog_with_unknown_or_repeated_names_displacements_nan_or_a_count_mismatch_is_refused() {
        let e = jogs().accept(&jog(&["wrist_x"], &[0.1]), NOW).unwrap_err();
        assert_eq!(e.reason, Reason::JointNames);
        assert!(e.detail.contains("wrist_x"), "{e}");
        assert_eq!(
            reason(jogs().accept(&jog(&["joint_1", "joint_1"], &[0.1, 0.1]), NOW)),
            Reason::JointNames
        );
        assert_eq!(reason(jogs().accept(&jog(&["joint_1"], &[0.1, 0.2]), NOW)), Reason::JointCount);
        assert_eq!(reason(jogs().accept(&jog(&[], &[]), NOW)), Reason::JointCount);
        assert_eq!(reason(jogs().accept(&jog(&["joint_1"], &[f64::NAN]), NOW)), Reason::NonFinite);
        let mut displaced = jog(&["joint_1"], &[0.1]);
        displaced.displacements = vec![0.05];
        let e = jogs().accept(&displaced, NOW).unwrap_err();
        assert_eq!(e.reason, Reason::Displacements);
        assert!(e.detail.contains("velocity only"), "{e}");
    }
}
