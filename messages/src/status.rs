//! [`SetpointStatus`]: how the daemon obtained a [`JointSetpoint`](crate::JointSetpoint).
//!
//! On the wire it is a plain `u32` (`JointSetpoint::status`, `LoopStatus::mode`) so that a peer
//! built against an older or newer protocol can still read the message; [`SetpointStatus::from_u32`]
//! returns `None` for codes it does not know.

use core::fmt;

/// The status code of a setpoint. The numeric values are part of the protocol.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum SetpointStatus {
    /// No command received yet; at rest at the first setpoint (`loop.home`, or the first
    /// measured joint state).
    #[default]
    Waiting = 0,
    /// Tracking the latest command with a converged solution.
    Tracking = 1,
    /// Near a coupled singularity: the step was a damped least-squares step.
    Damped = 2,
    /// The last command is older than the stale timeout: a controlled stop to rest, then
    /// holding.
    HoldingStale = 3,
    /// The latest command was malformed (non-finite values, quaternion norm off 1, a `flags`
    /// bit outside [`PoseCommand::KNOWN_FLAGS`](crate::PoseCommand::KNOWN_FLAGS)): a controlled
    /// stop to rest, then holding.
    Rejected = 4,
    /// The latest command's pose has no solution within the joint limits: a controlled stop to
    /// rest, then holding.
    Unreachable = 5,
    /// The solver did not converge within its iteration budget: a controlled stop to rest, then
    /// holding.
    NotConverged = 6,
    /// The tracked branch failed and the full solve of the latest command did not finish within
    /// this tick's budget (`solver.tick-budget-us`): it goes on next tick, and meanwhile the arm
    /// makes a controlled stop.
    Solving = 7,
    /// `loop.start-from = "state"`: no fresh, valid joint state from the drive since the daemon
    /// started. No [`JointSetpoint`](crate::JointSetpoint) is published meanwhile, so this code
    /// appears only in [`LoopStatus::mode`](crate::LoopStatus::mode).
    WaitingForState = 8,
    /// SIGINT/SIGTERM received: a controlled stop to rest before the process exits.
    ShuttingDown = 9,
    /// Fault: the measured joint state lies farther outside the range of the recent setpoints
    /// than the configured bound (`[following-error]`); a controlled stop to rest, then holding
    /// until the arm is at rest and the state is within the bound again.
    FollowingError = 10,
    /// Fault: the joint state stopped arriving (no valid one within `loop.state-timeout-ms`); a
    /// controlled stop, then holding until a fresh state arrives and the arm is at rest.
    StateStale = 11,
    /// The pose needs another IK branch (shoulder, elbow, wrist row) and the command does not
    /// allow a change ([`PoseCommand::FLAG_ALLOW_BRANCH_CHANGE`](crate::PoseCommand::FLAG_ALLOW_BRANCH_CHANGE)):
    /// a controlled stop on the current branch.
    BranchChangeNeeded = 12,
    /// Fault: the loop lost the CPU for longer than `loop.stall-timeout-ms` (a host stall, the
    /// process stopped), or its path time fell that far behind: a controlled stop from the last
    /// published setpoint, then holding until the arm is at rest. A drive has probably timed out
    /// meanwhile.
    Stalled = 13,
    /// A twist near a singularity (`[singularity]` `slowdown` to `halt`): the part of the command
    /// that approaches it is slowed down, the rest followed.
    DecelerateSingularity = 14,
    /// A twist at a singularity's halt threshold: the motion toward it is stopped (before the
    /// singularity, never in it); a twist away from it moves again.
    HaltSingularity = 15,
    /// A twist or jog approaching self-collision (two of the arm's capsules, or a fixed
    /// obstacle, within `collision.margin` + `collision.slowdown-distance`): slowed down. Motion
    /// away from the obstacle is not slowed.
    DecelerateCollision = 16,
    /// Self-collision at its margin: the motion toward it is stopped (a pose too, by a
    /// controlled stop), so that no published setpoint comes closer than `collision.margin`.
    HaltCollision = 17,
    /// A twist or jog approaching the fence (`[fence]`): slowed down; motion away is not.
    DecelerateFence = 18,
    /// At the fence's margin: the motion toward it is stopped (a pose too, by a controlled
    /// stop), so that no published setpoint comes closer than `fence.margin`.
    HaltFence = 19,
    /// A twist or jog moving a joint toward its position limit (within
    /// `joint-guard.slowdown-*` of `joint-guard.margin-*`): slowed down.
    DecelerateJointLimit = 20,
    /// A joint at `joint-guard.margin-*` from its limit: the motion toward the limit is stopped.
    HaltJointLimit = 21,
}

/// What a guard protects the arm from: each has a decelerate and a halt status
/// ([`SetpointStatus::decelerate`], [`SetpointStatus::halt`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Guard {
    /// A kinematic singularity (`|det J|` or the condition number).
    Singularity,
    /// Self-collision (and fixed obstacles).
    Collision,
    /// The fence (planes and boxes the arm stays inside).
    Fence,
    /// The joints' position limits.
    JointLimit,
}

impl Guard {
    /// Every guard, in code order.
    pub const ALL: [Guard; 4] = [Guard::Singularity, Guard::Collision, Guard::Fence, Guard::JointLimit];

    /// `"singularity"`, `"collision"`, `"fence"`, `"joint-limit"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Singularity => "singularity",
            Self::Collision => "collision",
            Self::Fence => "fence",
            Self::JointLimit => "joint-limit",
        }
    }
}

impl SetpointStatus {
    /// Every status, in code order.
    pub const ALL: [SetpointStatus; 22] = [
        SetpointStatus::Waiting,
        SetpointStatus::Tracking,
        SetpointStatus::Damped,
        SetpointStatus::HoldingStale,
        SetpointStatus::Rejected,
        SetpointStatus::Unreachable,
        SetpointStatus::NotConverged,
        SetpointStatus::Solving,
        SetpointStatus::WaitingForState,
        SetpointStatus::ShuttingDown,
        SetpointStatus::FollowingError,
        SetpointStatus::StateStale,
        SetpointStatus::BranchChangeNeeded,
        SetpointStatus::Stalled,
        SetpointStatus::DecelerateSingularity,
        SetpointStatus::HaltSingularity,
        SetpointStatus::DecelerateCollision,
        SetpointStatus::HaltCollision,
        SetpointStatus::DecelerateFence,
        SetpointStatus::HaltFence,
        SetpointStatus::DecelerateJointLimit,
        SetpointStatus::HaltJointLimit,
    ];

    /// Decodes a wire code; `None` if this version does not know it.
    pub const fn from_u32(code: u32) -> Option<Self> {
        match code {
            0 => Some(Self::Waiting),
            1 => Some(Self::Tracking),
            2 => Some(Self::Damped),
            3 => Some(Self::HoldingStale),
            4 => Some(Self::Rejected),
            5 => Some(Self::Unreachable),
            6 => Some(Self::NotConverged),
            7 => Some(Self::Solving),
            8 => Some(Self::WaitingForState),
            9 => Some(Self::ShuttingDown),
            10 => Some(Self::FollowingError),
            11 => Some(Self::StateStale),
            12 => Some(Self::BranchChangeNeeded),
            13 => Some(Self::Stalled),
            14 => Some(Self::DecelerateSingularity),
            15 => Some(Self::HaltSingularity),
            16 => Some(Self::DecelerateCollision),
            17 => Some(Self::HaltCollision),
            18 => Some(Self::DecelerateFence),
            19 => Some(Self::HaltFence),
            20 => Some(Self::DecelerateJointLimit),
            21 => Some(Self::HaltJointLimit),
            _ => None,
        }
    }

    /// The wire code.
    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    /// The kebab-case name (`"holding-stale"`), as used in logs and tools.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Waiting => "waiting",
            Self::Tracking => "tracking",
            Self::Damped => "damped",
            Self::HoldingStale => "holding-stale",
            Self::Rejected => "rejected",
            Self::Unreachable => "unreachable",
            Self::NotConverged => "not-converged",
            Self::Solving => "solving",
            Self::WaitingForState => "waiting-for-state",
            Self::ShuttingDown => "shutting-down",
            Self::FollowingError => "following-error",
            Self::StateStale => "state-stale",
            Self::BranchChangeNeeded => "branch-change-needed",
            Self::Stalled => "stalled",
            Self::DecelerateSingularity => "decelerate-singularity",
            Self::HaltSingularity => "halt-singularity",
            Self::DecelerateCollision => "decelerate-collision",
            Self::HaltCollision => "halt-collision",
            Self::DecelerateFence => "decelerate-fence",
            Self::HaltFence => "halt-fence",
            Self::DecelerateJointLimit => "decelerate-joint-limit",
            Self::HaltJointLimit => "halt-joint-limit",
        }
    }

    /// The decelerate status of a guard.
    pub const fn decelerate(guard: Guard) -> Self {
        match guard {
            Guard::Singularity => Self::DecelerateSingularity,
            Guard::Collision => Self::DecelerateCollision,
            Guard::Fence => Self::DecelerateFence,
            Guard::JointLimit => Self::DecelerateJointLimit,
        }
    }

    /// The halt status of a guard.
    pub const fn halt(guard: Guard) -> Self {
        match guard {
            Guard::Singularity => Self::HaltSingularity,
            Guard::Collision => Self::HaltCollision,
            Guard::Fence => Self::HaltFence,
            Guard::JointLimit => Self::HaltJointLimit,
        }
    }

    /// The guard behind a decelerate or halt status, and whether it halts.
    pub const fn guard(self) -> Option<(Guard, bool)> {
        match self {
            Self::DecelerateSingularity => Some((Guard::Singularity, false)),
            Self::HaltSingularity => Some((Guard::Singularity, true)),
            Self::DecelerateCollision => Some((Guard::Collision, false)),
            Self::HaltCollision => Some((Guard::Collision, true)),
            Self::DecelerateFence => Some((Guard::Fence, false)),
            Self::HaltFence => Some((Guard::Fence, true)),
            Self::DecelerateJointLimit => Some((Guard::JointLimit, false)),
            Self::HaltJointLimit => Some((Guard::JointLimit, true)),
            _ => None,
        }
    }

    /// Whether the setpoint follows the latest command (`Tracking`, `Damped`, or a twist or jog
    /// slowed by a guard: `Decelerate*`), as opposed to holding a previous one or stopping.
    pub const fn is_tracking(self) -> bool {
        matches!(
            self,
            Self::Tracking
                | Self::Damped
                | Self::DecelerateSingularity
                | Self::DecelerateCollision
                | Self::DecelerateFence
                | Self::DecelerateJointLimit
        )
    }

    /// Whether the status is a fault (`FollowingError`, `StateStale`, `Stalled`): the measured
    /// state contradicts the setpoints or stopped arriving, or the loop itself stalled.
    pub const fn is_fault(self) -> bool {
        matches!(self, Self::FollowingError | Self::StateStale | Self::Stalled)
    }
}

impl fmt::Display for SetpointStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_guard_has_a_decelerate_and_a_halt_code_from_14_to_21() {
        let mut codes = Vec::new();
        for g in Guard::ALL {
            let (d, h) = (SetpointStatus::decelerate(g), SetpointStatus::halt(g));
            assert_eq!((d.guard(), h.guard()), (Some((g, false)), Some((g, true))));
            assert!(d.is_tracking() && !h.is_tracking() && !h.is_fault());
            assert!(d.as_str().starts_with("decelerate-") && h.as_str().starts_with("halt-"));
            assert!(d.as_str().ends_with(g.as_str()) && h.as_str().ends_with(g.as_str()));
            codes.extend([d.as_u32(), h.as_u32()]);
        }
        assert_eq!(codes, (14..=21).collect::<Vec<_>>());
        assert_eq!(SetpointStatus::Tracking.guard(), None);
    }

    #[test]
    fn every_status_round_trips_through_its_code() {
        for (i, s) in SetpointStatus::ALL.iter().enumerate() {
            assert_eq!(s.as_u32(), i as u32);
            assert_eq!(SetpointStatus::from_u32(s.as_u32()), Some(*s));
        }
    }

    #[test]
    fn unknown_codes_decode_to_none() {
        assert_eq!(SetpointStatus::from_u32(22), None);
        assert_eq!(SetpointStatus::from_u32(u32::MAX), None);
    }

    #[test]
    fn names_are_kebab_case_and_unique() {
        let names: Vec<&str> = SetpointStatus::ALL.iter().map(|s| s.as_str()).collect();
        for n in &names {
            assert!(n.chars().all(|c| c.is_ascii_lowercase() || c == '-'), "{n}");
        }
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len());
        assert_eq!(SetpointStatus::HoldingStale.to_string(), "holding-stale");
        assert_eq!(SetpointStatus::NotConverged.to_string(), "not-converged");
        assert_eq!(SetpointStatus::WaitingForState.to_string(), "waiting-for-state");
        assert_eq!(SetpointStatus::BranchChangeNeeded.to_string(), "branch-change-needed");
    }

    #[test]
    fn the_codes_of_the_drive_and_stall_statuses_are_8_to_13() {
        use SetpointStatus::*;
        let codes = [WaitingForState, ShuttingDown, FollowingError, StateStale, BranchChangeNeeded, Stalled]
            .map(SetpointStatus::as_u32);
        assert_eq!(codes, [8, 9, 10, 11, 12, 13]);
    }

    #[test]
    fn tracking_damped_and_decelerating_follow_and_only_the_drive_and_stall_faults_are_faults() {
        use SetpointStatus::*;
        let following: Vec<_> = SetpointStatus::ALL.into_iter().filter(|s| s.is_tracking()).collect();
        assert_eq!(
            following,
            [
                Tracking,
                Damped,
                DecelerateSingularity,
                DecelerateCollision,
                DecelerateFence,
                DecelerateJointLimit
            ]
        );
        let faults: Vec<_> = SetpointStatus::ALL.into_iter().filter(|s| s.is_fault()).collect();
        assert_eq!(
            faults,
            [SetpointStatus::FollowingError, SetpointStatus::StateStale, SetpointStatus::Stalled]
        );
    }
}
