//! One command kind at a time: the switch rule.
//!
//! A pose planner, a teleop device and a jog pendant may each hold their own command service;
//! the daemon follows one kind. The rule:
//!
//! - The first command of any kind is followed (within one tick, in the order pose, twist, jog).
//! - A command of the followed kind is always taken.
//! - A command of another kind **takes over** once the followed kind is stale (no command of it,
//!   good or bad, within `loop.stale-timeout-ms`) and the arm has come to rest from the stop that
//!   staleness brought. Until then it is refused (counted, the deadline log's totals; its
//!   controller sees `LoopStatus.command_kind` name the kind followed and no setpoint answer its
//!   seq).
//!
//! So two controllers fighting never alternate the arm between them: kinds alternating every
//! tick leave the first one followed and the other refused, and a hand-over is always from rest.

use messages::CommandKind;

/// What became of a command offered to the switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// It is of the kind followed (or the first command): take it.
    Followed,
    /// It takes over from the kind followed before: reset that kind's state, then take it.
    TakesOver,
    /// Another kind is followed and fresh, or the arm is still stopping: refused.
    Refused,
}

/// The switch (module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct KindSwitch {
    followed: CommandKind,
    /// When the newest command of the followed kind arrived, ns.
    last_ns: u64,
}

impl KindSwitch {
    /// The kind followed.
    pub fn followed(&self) -> CommandKind {
        self.followed
    }

    /// A command of `kind` arriving at `now_ns`, with `at_rest` whether the arm is at rest.
    pub fn admit(
        &mut self,
        kind: CommandKind,
        now_ns: u64,
        stale_timeout_ns: u64,
        at_rest: bool,
    ) -> Admission {
        let stale = now_ns.saturating_sub(self.last_ns) > stale_timeout_ns;
        let admission = if kind == self.followed || self.followed == CommandKind::None {
            Admission::Followed
        } else if stale && at_rest {
            Admission::TakesOver
        } else {
            Admission::Refused
        };
        if admission != Admission::Refused {
            self.followed = kind;
            self.last_ns = now_ns;
        }
        admission
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_first_kind_is_followed_and_another_is_refused_while_it_is_fresh() {
        let mut s = KindSwitch::default();
        assert_eq!(s.followed(), CommandKind::None);
        assert_eq!(s.admit(CommandKind::Twist, MS, 100 * MS, true), Admission::Followed);
        // Alternating every tick: the pose stream never gets in.
        for k in 2..200 {
            let kind = if k % 2 == 0 { CommandKind::Pose } else { CommandKind::Twist };
            let a = s.admit(kind, k * MS, 100 * MS, true);
            assert_eq!(
                a,
                if kind == CommandKind::Twist { Admission::Followed } else { Admission::Refused },
                "{k}"
            );
        }
        assert_eq!(s.followed(), CommandKind::Twist);
    }

    #[test]
    fn another_kind_takes_over_once_the_followed_one_is_stale_and_the_arm_at_rest() {
        let mut s = KindSwitch::default();
        s.admit(CommandKind::Pose, MS, 100 * MS, true);
        assert_eq!(s.admit(CommandKind::Jog, 50 * MS, 100 * MS, true), Admission::Refused, "fresh");
        assert_eq!(
            s.admit(CommandKind::Jog, 150 * MS, 100 * MS, false),
            Admission::Refused,
            "still stopping"
        );
        assert_eq!(s.admit(CommandKind::Jog, 160 * MS, 100 * MS, true), Admission::TakesOver);
        assert_eq!(s.followed(), CommandKind::Jog);
        assert_eq!(s.admit(CommandKind::Pose, 170 * MS, 100 * MS, true), Admission::Refused);
    }
}
