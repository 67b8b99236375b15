//! The robot's side of the loop: the measured joint state the drive publishes, checked.
//!
//! With `loop.start-from = "state"` the daemon starts from where the arm is and watches it
//! every tick. A [`DriveMonitor`] keeps the newest valid [`JointState`] and answers three
//! questions, with no allocation and no clock of its own (the caller passes the time):
//!
//! - **May the loop start, and from where?** Only from a fresh state with every position valid,
//!   finite and inside the joint limits: the first setpoint is that state, exactly (a drive
//!   such as Franka rejects a first point that is not its measured position). A state with a
//!   non-finite value, a missing position or a position outside the limits is rejected and
//!   counted; the loop keeps waiting.
//! - **Is the state stale?** When no valid state has been received for `loop.state-timeout-ms`.
//! - **Is the following error too large?** A drive follows its setpoints with some lag (its
//!   servo, the transport), so the measured position is compared with the setpoints of the
//!   last [`FOLLOWING_WINDOW`] ticks: per joint, the distance from the measured value to the
//!   range those setpoints spanned. Beyond `[following-error]`, the arm is not where the daemon
//!   commands it (blocked, collided, or the drive disabled): a fault.

use kinematics::Manipulator;
use messages::JointState;

/// Ticks of published setpoints the following error is measured against: at 1 kHz, 64 ms of
/// drive lag are tolerated before the lag itself counts as error.
pub const FOLLOWING_WINDOW: usize = 64;

/// Why a joint state was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateRejection {
    /// A position or velocity marked valid is NaN or infinite.
    NonFinite,
    /// Not every joint's position is marked valid.
    MissingPosition,
    /// A position lies outside the joint's limits (no start from there).
    OutsideLimits,
    /// A `valid` bit outside positions 0–5 and velocities 8–13 is set (a driver of another
    /// protocol version must not be half understood).
    UnknownValidBits,
    /// `_reserved` is not 0.
    ReservedNotZero,
}

impl StateRejection {
    /// Human text, for the logger.
    pub fn as_str(self) -> &'static str {
        match self {
            StateRejection::NonFinite => "non-finite value in the joint state",
            StateRejection::MissingPosition => "joint state without a valid position for every joint",
            StateRejection::OutsideLimits => "joint state outside the position limits",
            StateRejection::UnknownValidBits => "joint state with unknown valid bits",
            StateRejection::ReservedNotZero => "joint state with a reserved field not 0",
        }
    }
}

/// The newest valid joint state and the recent setpoints, for the checks of the module docs.
#[derive(Debug)]
pub struct DriveMonitor {
    manipulator: Manipulator,
    timeout_ns: u64,
    following_error: [f64; 6],
    /// Newest valid state and the daemon time it arrived.
    latest: Option<(JointState, u64)>,
    /// The last [`FOLLOWING_WINDOW`] published positions (a ring).
    recent: [[f64; 6]; FOLLOWING_WINDOW],
    recent_len: usize,
    recent_next: usize,
}

impl DriveMonitor {
    /// A monitor with nothing received yet.
    pub fn new(manipulator: Manipulator, timeout_ns: u64, following_error: [f64; 6]) -> Self {
        Self {
            manipulator,
            timeout_ns,
            following_error,
            latest: None,
            recent: [[0.0; 6]; FOLLOWING_WINDOW],
            recent_len: 0,
            recent_next: 0,
        }
    }

    /// Takes a state received at daemon time `now_ns`; a bad one is ignored (the caller counts
    /// it: it is a tick event).
    pub fn receive(&mut self, state: &JointState, now_ns: u64) -> Result<(), StateRejection> {
        self.check(state)?;
        self.latest = Some((*state, now_ns));
        Ok(())
    }

    fn check(&self, s: &JointState) -> Result<(), StateRejection> {
        if s.valid & !(JointState::VALID_POSITIONS | JointState::VALID_VELOCITIES) != 0 {
            return Err(StateRejection::UnknownValidBits);
        }
        if s._reserved != 0 {
            return Err(StateRejection::ReservedNotZero);
        }
        for i in 0..6 {
            let bad_position = s.position_valid(i) && !s.positions[i].is_finite();
            let bad_velocity = s.velocity_valid(i) && !s.velocities[i].is_finite();
            if bad_position || bad_velocity {
                return Err(StateRejection::NonFinite);
            }
        }
        if (0..6).any(|i| !s.position_valid(i)) {
            return Err(StateRejection::MissingPosition);
        }
        let limits = self.manipulator.limits();
        if (0..6).any(|i| !(s.positions[i] >= limits.0[i].min && s.positions[i] <= limits.0[i].max)) {
            return Err(StateRejection::OutsideLimits);
        }
        Ok(())
    }

    /// The newest valid state if it is fresh at `now_ns`.
    pub fn fresh(&self, now_ns: u64) -> Option<&JointState> {
        self.latest.as_ref().filter(|(_, at)| now_ns.saturating_sub(*at) <= self.timeout_ns).map(|(s, _)| s)
    }

    /// Whether a state was ever received and the newest is older than the timeout.
    pub fn stale(&self, now_ns: u64) -> bool {
        self.latest.is_some() && self.fresh(now_ns).is_none()
    }

    /// Remembers a published position for the following-error check.
    pub fn published(&mut self, positions: &[f64; 6]) {
        self.recent[self.recent_next] = *positions;
        self.recent_next = (self.recent_next + 1) % FOLLOWING_WINDOW;
        self.recent_len = (self.recent_len + 1).min(FOLLOWING_WINDOW);
    }

    /// The worst joint's following error as a fraction of its bound (> 1 is a fault), with the
    /// joint; `None` before anything was published or received.
    pub fn following_error(&self) -> Option<(usize, f64)> {
        let (state, _) = self.latest.as_ref()?;
        if self.recent_len == 0 {
            return None;
        }
        let mut worst = (0, 0.0);
        for i in 0..6 {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for p in &self.recent[..self.recent_len] {
                lo = lo.min(p[i]);
                hi = hi.max(p[i]);
            }
            let q = state.positions[i];
            let error = (lo - q).max(q - hi).max(0.0);
            let ratio = error / self.following_error[i];
            if ratio > worst.1 {
                worst = (i, ratio);
            }
        }
        Some(worst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinematics::{Arm, JointLimit, JointLimits, Wrist};

    fn monitor() -> DriveMonitor {
        let mut limits = JointLimits::default();
        limits.0[4] = JointLimit::new(-1.5, 1.5);
        let m = Manipulator::new(
            Arm::Articulated { l1: 0.23, l2: 0.56, l3: 0.555, l4: 0.075 },
            Wrist::new(0.041),
            limits,
        )
        .unwrap();
        DriveMonitor::new(m, 10_000_000, [0.1; 6])
    }

    fn state(q: [f64; 6]) -> JointState {
        JointState { positions: q, valid: JointState::VALID_POSITIONS, ..JointState::default() }
    }

    #[test]
    fn a_good_state_is_fresh_until_the_timeout() {
        let mut m = monitor();
        assert!(m.fresh(0).is_none() && !m.stale(0));
        m.receive(&state([0.1; 6]), 1_000).unwrap();
        assert!(m.fresh(1_000 + 10_000_000).is_some());
        assert!(m.stale(1_001 + 10_000_000));
    }

    #[test]
    fn bad_states_are_rejected_with_their_reason_and_not_kept() {
        let mut m = monitor();
        let mut nan = state([0.1; 6]);
        nan.positions[2] = f64::NAN;
        assert_eq!(m.receive(&nan, 0), Err(StateRejection::NonFinite));
        let mut missing = state([0.1; 6]);
        missing.valid &= !1;
        assert_eq!(m.receive(&missing, 0), Err(StateRejection::MissingPosition));
        let mut outside = state([0.1; 6]);
        outside.positions[4] = 2.0;
        assert_eq!(m.receive(&outside, 0), Err(StateRejection::OutsideLimits));
        let mut bad_velocity = state([0.1; 6]);
        bad_velocity.valid |= JointState::VALID_VELOCITIES;
        bad_velocity.velocities[0] = f64::INFINITY;
        assert_eq!(m.receive(&bad_velocity, 0), Err(StateRejection::NonFinite));
        assert!(m.fresh(0).is_none());
    }

    #[test]
    fn the_following_error_is_measured_against_the_recent_setpoint_range() {
        let mut m = monitor();
        for k in 0..10 {
            m.published(&[0.01 * k as f64; 6]);
        }
        // Lagging inside the range the setpoints spanned: no error.
        m.receive(&state([0.03; 6]), 0).unwrap();
        assert_eq!(m.following_error().unwrap().1, 0.0);
        // 0.05 past the newest setpoint on joint 3: half the bound.
        let mut q = [0.03; 6];
        q[3] = 0.09 + 0.05;
        m.receive(&state(q), 0).unwrap();
        let (joint, ratio) = m.following_error().unwrap();
        assert_eq!(joint, 3);
        assert!((ratio - 0.5).abs() < 1e-9, "{ratio}");
    }
}
