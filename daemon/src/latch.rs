//! The newest velocity command of one kind (a twist, a jog), as both followers hold it: the
//! value of the newest good one with its seq, stamp and arrival, or the rejection that replaced
//! it, and the stale rule (none within `loop.stale-timeout-ms`: forgotten, never taken again);
//! and whether the follower's target is attached to the arm (after a stop that left its path,
//! or a take-over, it starts again from the published state).

/// A velocity command's value, seq, stamp and arrival.
#[derive(Debug, Clone, Copy)]
struct Stamped<T> {
    seq: u64,
    stamp_ns: u64,
    received_ns: u64,
    value: T,
}

/// The newest command of a kind (module docs).
#[derive(Debug, Clone, Copy)]
pub struct Latch<T> {
    stale_timeout_ns: u64,
    newest: Option<Stamped<T>>,
    /// The newest command was rejected: its seq and stamp (it stands until a good one arrives).
    rejected: Option<(u64, u64)>,
    /// The follower's target is attached to the arm.
    attached: bool,
}

/// What a follower has to follow this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Held<T> {
    /// The newest good command, fresh.
    Fresh(T),
    /// None to follow: the newest was rejected.
    Rejected,
    /// None to follow: stale, or none yet.
    Stale,
}

impl<T: Copy> Latch<T> {
    /// Empty, with the configuration's stale timeout.
    pub fn new(stale_timeout_ns: u64) -> Self {
        Self { stale_timeout_ns, newest: None, rejected: None, attached: false }
    }

    /// A good command arriving at `now_ns`.
    pub fn take(&mut self, seq: u64, stamp_ns: u64, now_ns: u64, value: T) {
        self.newest = Some(Stamped { seq, stamp_ns, received_ns: now_ns, value });
        self.rejected = None;
    }

    /// A rejected command: it stands (and stops the arm) until a good one arrives.
    pub fn reject(&mut self, seq: u64, stamp_ns: u64) {
        self.rejected = Some((seq, stamp_ns));
    }

    /// The seq and stamp a setpoint answers (the rejected one while it stands).
    pub fn answered(&self) -> Option<(u64, u64)> {
        self.rejected.or(self.newest.map(|n| (n.seq, n.stamp_ns)))
    }

    /// What there is to follow at `now_ns`; a stale command is forgotten here, for good.
    pub fn held(&mut self, now_ns: u64) -> Held<T> {
        if self.newest.is_some_and(|n| now_ns.saturating_sub(n.received_ns) > self.stale_timeout_ns) {
            self.newest = None;
        }
        match (self.rejected, self.newest) {
            (Some(_), _) => Held::Rejected,
            (None, Some(n)) => Held::Fresh(n.value),
            (None, None) => Held::Stale,
        }
    }

    /// Forgets everything and detaches (another kind takes over).
    pub fn clear(&mut self) {
        self.newest = None;
        self.rejected = None;
        self.attached = false;
    }

    /// The follower's target leaves the arm (a stop that left its path): the next tick starts
    /// again from where the arm is.
    pub fn detach(&mut self) {
        self.attached = false;
    }

    /// Attaches the follower's target; `true` if it was detached (start it from the arm).
    pub fn attach(&mut self) -> bool {
        !std::mem::replace(&mut self.attached, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_command_holds_until_stale_and_is_then_forgotten_for_good() {
        let mut l = Latch::new(100 * MS);
        assert_eq!(l.held(0), Held::Stale);
        l.take(1, MS, MS, 7.0);
        assert_eq!((l.held(100 * MS), l.answered()), (Held::Fresh(7.0), Some((1, MS))));
        assert_eq!(l.held(102 * MS), Held::Stale);
        // Forgotten: not back even if the clock were read earlier again.
        assert_eq!(l.held(50 * MS), Held::Stale);
        assert_eq!(l.answered(), None);
    }

    #[test]
    fn a_rejection_stands_until_a_good_command_and_is_answered() {
        let mut l = Latch::new(100 * MS);
        l.take(1, MS, MS, 1.0);
        l.reject(2, 2 * MS);
        assert_eq!((l.held(3 * MS), l.answered()), (Held::Rejected, Some((2, 2 * MS))));
        l.take(3, 4 * MS, 4 * MS, 2.0);
        assert_eq!((l.held(5 * MS), l.answered()), (Held::Fresh(2.0), Some((3, 4 * MS))));
        assert!(l.attach() && !l.attach(), "attached once");
        l.detach();
        assert!(l.attach(), "detached");
        l.clear();
        assert_eq!((l.held(6 * MS), l.answered()), (Held::Stale, None));
        assert!(l.attach(), "a take-over detaches");
    }
}
