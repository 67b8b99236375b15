//! ROS messages in, dujd's payloads out: every check an incoming message must pass before it
//! reaches the daemon, as pure code over the message and a [`ClockPair`] (no I/O), so each
//! refusal is unit-tested.
//!
//! - [`PoseTargets`]: `geometry_msgs/PoseStamped` → [`PoseCommand`]. The frame must be the
//!   configured base frame; every number finite; the quaternion unit within the daemon's own
//!   tolerance (`loop.quaternion-tolerance`; the bridge then normalises it); the stamp within
//!   `[stamps]` ([`crate::stamp`]) and after the previous command's; and the rate within
//!   `[limits] max-command-rate-hz`, beyond a burst of the daemon's command buffer (a token
//!   bucket: a bridge that read a backlog at once does not drop it, a flood is cut).
//! - [`JointStates`]: `sensor_msgs/JointState` → [`JointState`], mapped by joint name (any order;
//!   every configured joint exactly once; other names refused, or ignored with `extra-joints =
//!   "ignore"`); `position` as long as `name`, `velocity` as long or empty (then the velocities
//!   are marked invalid); every used number finite; the stamp as above.
//!
//! Each refusal is a [`Refusal`]: the counted [`Reason`] and a sentence for the log naming what
//! was wrong.
//!
//! Issue 20's inputs (`TwistStamped`, `JointJog`) would be two more types here with their own
//! checks, sharing [`check_stamp`] and the frame rule.

use std::fmt;

use messages::{JointState, PoseCommand};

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
    t: dujd_ros_msgs::Time,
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
    rate: RateLimit,
    last_stamp_ns: Option<u64>,
    last_seq: u64,
}

impl PoseTargets {
    /// An input with `rules`, forwarding at most `rate` (see [`RateLimit`]).
    pub fn new(rules: PoseRules, rate: RateLimit) -> Self {
        Self { rules, rate, last_stamp_ns: None, last_seq: 0 }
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
        let numbers = [p.x, p.y, p.z, q.x, q.y, q.z, q.w];
        if let Some(i) = numbers.iter().position(|v| !v.is_finite()) {
            let field = [
                "position.x",
                "position.y",
                "position.z",
                "orientation.x",
                "orientation.y",
                "orientation.z",
                "orientation.w",
            ][i];
            return Err(Refusal::new(Reason::NonFinite, format!("pose.{field} = {}", numbers[i])));
        }
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        if (norm - 1.0).abs() > r.quaternion_tolerance {
            return Err(Refusal::new(
                Reason::NonUnitQuaternion,
                format!("|orientation| = {norm:.6}, off 1 by more than {}", r.quaternion_tolerance),
            ));
        }
        let (stamp_ns, taken) = check_stamp(pose.header.stamp, now, &r.stamps, self.last_stamp_ns)?;
        if !self.rate.admit(now.monotonic_ns) {
            return Err(Refusal::new(Reason::Flood, "more poses than [limits] max-command-rate-hz allows"));
        }
        self.last_stamp_ns = Some(stamp_ns);
        self.last_seq += 1;
        let flags = if r.allow_branch_change { PoseCommand::FLAG_ALLOW_BRANCH_CHANGE } else { 0 };
        Ok(Accepted {
            payload: PoseCommand {
                seq: self.last_seq,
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

/// The joint-state input: mapping by name, checks, numbering.
#[derive(Debug, Clone)]
pub struct JointStates {
    joint_names: [String; 6],
    extra: ExtraJoints,
    stamps: StampRules,
    last_stamp_ns: Option<u64>,
    last_seq: u64,
}

impl JointStates {
    /// An input for the six `joint_names` (q1..q6).
    pub fn new(joint_names: [String; 6], extra: ExtraJoints, stamps: StampRules) -> Self {
        Self { joint_names, extra, stamps, last_stamp_ns: None, last_seq: 0 }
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
        if let Some((i, name)) =
            state.name.iter().enumerate().find(|(i, name)| state.name[..*i].contains(name))
        {
            return Err(Refusal::new(Reason::JointNames, format!("name[{i}] {name:?} appears twice")));
        }
        if self.extra == ExtraJoints::Reject {
            if let Some(unknown) = state.name.iter().find(|name| !self.joint_names.contains(name)) {
                return Err(Refusal::new(
                    Reason::JointNames,
                    format!("joint {unknown:?} is not one of the configured {:?}", self.joint_names),
                ));
            }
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
        let (stamp_ns, taken) = check_stamp(state.header.stamp, now, &self.stamps, self.last_stamp_ns)?;
        self.last_stamp_ns = Some(stamp_ns);
        self.last_seq += 1;
        let valid = JointState::VALID_POSITIONS | if has_velocity { JointState::VALID_VELOCITIES } else { 0 };
        Ok(Accepted {
            payload: JointState {
                seq: self.last_seq,
                stamp_ns,
                positions,
                velocities,
                valid,
                ..JointState::default()
            },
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
}
