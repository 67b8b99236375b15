//! `alternate`: the three command kinds at once, interleaved one command a period (a pose, a
//! twist, a jog, a pose, ...), each kind going silent for one `--phase` in turn, to check the
//! daemon's switch rule from outside (README "Command kinds"): one kind is followed at a time,
//! a command of another kind is refused while the followed one is fresh, and a new kind takes
//! over only once the followed one is stale (no command of it within `loop.stale-timeout-ms`)
//! and the arm is at rest.
//!
//! The three kinds number their commands in disjoint ranges (`kind << 40` plus a count), so the
//! `command_seq` of every setpoint names the kind it answered. The pose holds where the arm is
//! when the pose kind speaks again (the setpoint's own `tool_position_m` and
//! `tool_orientation_xyzw`: what a controller without kinematics has), the twist circles slowly
//! in the world's x-y plane, the jog turns joint 1 back and forth. Every change of the kind the
//! setpoints answer is judged against the rule: the setpoint before it at rest, no command of
//! the kind left within the stale timeout before it was published. The stream itself is judged
//! as `wander`'s ([`Judge`]: the limits, the clearances).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use dujd_settings::Config;
use messages::clock::monotonic_now_ns;
use messages::ports::ControllerPorts;
use messages::{CommandKind, JointJogCommand, JointSetpoint, PoseCommand, TwistCommand};
use serde::Serialize;

use crate::run::{sleep_until, POLL_NS};
use crate::velocity::{Judge, VelocityReport};

/// The kinds, in the order a period's command cycles through them.
const KINDS: [CommandKind; 3] = [CommandKind::Pose, CommandKind::Twist, CommandKind::Jog];

/// The seq of a kind's `n`-th command: the kind's code above bit 40.
fn seq_of(kind: CommandKind, n: u64) -> u64 {
    (u64::from(kind.as_u32()) << 40) | n
}

/// The kind a setpoint's `command_seq` answers (`None` before any command).
fn kind_of(command_seq: u64) -> CommandKind {
    CommandKind::from_u32((command_seq >> 40) as u32).unwrap_or(CommandKind::None)
}

/// One kind's commands.
#[derive(Debug, Clone, Default, Serialize)]
pub struct KindTally {
    /// Commands published.
    pub sent: u64,
    /// Distinct commands of it that setpoints answered.
    pub answered: u64,
    /// Commands published while the setpoints answered another kind (the daemon refuses them
    /// by the rule, unless it is a take-over).
    pub sent_while_other_followed: u64,
}

/// One change of the kind the setpoints answer.
#[derive(Debug, Clone, Serialize)]
pub struct Switch {
    /// Seconds into the run (the first setpoint answering the new kind, by its `published_ns`).
    pub at_s: f64,
    /// The kind followed before, and now.
    pub from: String,
    pub to: String,
    /// The setpoint before it was at rest (every velocity 0).
    pub from_rest: bool,
    /// The last command of the kind left, this long before the switch, ms.
    pub left_stale_for_ms: f64,
    /// Both conditions of the rule held.
    pub kept_the_rule: bool,
}

/// What the run saw.
#[derive(Debug, Clone, Serialize)]
pub struct AlternateReport {
    /// Per kind (`pose`, `twist`, `jog`).
    pub kinds: BTreeMap<String, KindTally>,
    /// Every change of the kind answered.
    pub switches: Vec<Switch>,
    /// Changes that broke the rule.
    pub switch_violations: u64,
    /// The stale timeout the rule was judged with, ms.
    pub stale_timeout_ms: f64,
    /// The stream: statuses, limits, clearances, port errors.
    pub stream: VelocityReport,
}

impl AlternateReport {
    /// The report as text.
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        for (k, t) in &self.kinds {
            out.push_str(&format!(
                "{k}: {} sent, {} answered, {} sent while another kind was followed\n",
                t.sent, t.answered, t.sent_while_other_followed
            ));
        }
        for s in &self.switches {
            out.push_str(&format!(
                "switch at {:.3} s: {} -> {}, from rest {}, {} left {:.1} ms before: {}\n",
                s.at_s,
                s.from,
                s.to,
                s.from_rest,
                s.from,
                s.left_stale_for_ms,
                if s.kept_the_rule { "by the rule" } else { "AGAINST THE RULE" }
            ));
        }
        out.push_str(&self.stream.to_text());
        out
    }
}

/// What to run.
#[derive(Debug, Clone, Copy)]
pub struct AlternatePlan {
    pub rate_hz: f64,
    pub duration_s: f64,
    /// Each kind is silent for one phase in turn (after a first phase with all three).
    pub phase_s: f64,
}

/// The kinds that speak at `t` s: all three in the first phase, then each silent in turn.
fn speaking(t: f64, phase_s: f64) -> impl Iterator<Item = CommandKind> {
    let silent = ((t / phase_s) as usize) % (KINDS.len() + 1);
    KINDS.into_iter().enumerate().filter(move |(i, _)| silent != i + 1).map(|(_, k)| k)
}

/// The three kinds' ports (`[pose, twist, jog]`, opened by the caller); the setpoints are read
/// from the first.
pub fn run(
    ports: &mut [ControllerPorts; 3],
    plan: &AlternatePlan,
    config: &Config,
    stop: &AtomicBool,
) -> AlternateReport {
    let mut judge = Judge::new(config, "alternate", None, None);
    let mut tallies: [KindTally; 3] = Default::default();
    let mut sends: Vec<(CommandKind, u64)> = Vec::new();
    let mut answered: Vec<(u64, CommandKind, bool)> = Vec::new();
    let mut last_seq = 0u64;
    let mut latest: Option<JointSetpoint> = None;
    let mut hold: Option<([f64; 3], [f64; 4])> = None;
    let mut pose_was_silent = true;
    let period_ns = ((1e9 / plan.rate_hz).round() as u64).max(1);
    let start = monotonic_now_ns();
    let end = start + (plan.duration_s * 1e9) as u64;
    let (mut next, mut k) = (start, 0usize);
    let mut counts = [0u64; 3];
    loop {
        if stop.load(Ordering::Relaxed) {
            judge.report.interrupted = true;
            break;
        }
        let received = ports[0].receive_setpoints(|sp| {
            judge.on_setpoint(sp);
            if sp.command_seq != last_seq && sp.command_seq != 0 {
                last_seq = sp.command_seq;
                if let Some(i) = KINDS.iter().position(|k| *k == kind_of(sp.command_seq)) {
                    tallies[i].answered += 1;
                }
            }
            let at_rest = sp.velocities.iter().chain(&sp.accelerations).all(|v| *v == 0.0);
            answered.push((sp.published_ns, kind_of(sp.command_seq), at_rest));
            latest = Some(*sp);
        });
        if received.is_err() {
            judge.report.port_errors += 1;
        }
        let now = monotonic_now_ns();
        if now >= end {
            break;
        }
        if now >= next {
            let t = (next - start) as f64 * 1e-9;
            let kinds: Vec<CommandKind> = speaking(t, plan.phase_s).collect();
            let pose_speaks = kinds.contains(&CommandKind::Pose);
            if pose_speaks && (pose_was_silent || hold.is_none()) {
                // Hold where the arm is now.
                hold = latest.map(|s| (s.tool_position_m, s.tool_orientation_xyzw));
            }
            pose_was_silent = !pose_speaks;
            let kind = kinds[k % kinds.len()];
            k += 1;
            let i = KINDS.iter().position(|x| *x == kind).unwrap_or(0);
            counts[i] += 1;
            let seq = seq_of(kind, counts[i]);
            let sent = match kind {
                CommandKind::Pose => hold.map(|(position_m, orientation_xyzw)| {
                    let pose = PoseCommand {
                        seq,
                        stamp_ns: now,
                        position_m,
                        orientation_xyzw,
                        ..PoseCommand::default()
                    };
                    ports[0].publish_command(&pose)
                }),
                CommandKind::Twist => {
                    let w = std::f64::consts::TAU / 4.0;
                    let twist = TwistCommand {
                        seq,
                        stamp_ns: now,
                        linear_m_s: [0.03 * (w * t).cos(), 0.03 * (w * t).sin(), 0.0],
                        angular_rad_s: [0.0; 3],
                        frame: TwistCommand::FRAME_WORLD,
                        flags: 0,
                    };
                    Some(ports[1].publish_twist(&twist))
                }
                _ => {
                    let sign = if (t as u64) % 2 == 0 { 1.0 } else { -1.0 };
                    let jog = JointJogCommand {
                        seq,
                        stamp_ns: now,
                        velocities: [sign * 5f64.to_radians(), 0.0, 0.0, 0.0, 0.0, 0.0],
                        mask: 1,
                        flags: 0,
                    };
                    Some(ports[2].publish_jog(&jog))
                }
            };
            if let Some(sent) = sent {
                tallies[i].sent += 1;
                judge.report.commands += 1;
                sends.push((kind, now));
                let followed = latest.map_or(CommandKind::None, |s| kind_of(s.command_seq));
                if followed != CommandKind::None && followed != kind {
                    tallies[i].sent_while_other_followed += 1;
                }
                if sent.is_err() {
                    judge.report.port_errors += 1;
                }
            }
            next += period_ns;
            if next <= now {
                next += ((now - next) / period_ns + 1) * period_ns;
            }
            if let Ok(Some(status)) = ports[0].latest_status() {
                judge.report.command_kind = Some(status.command_kind);
            }
        }
        sleep_until(next.min(monotonic_now_ns() + POLL_NS));
    }
    // The stop after the last commands, answered as well.
    let grace_end = monotonic_now_ns() + (config.control_loop().stale_timeout_ns + 1_500_000_000);
    while monotonic_now_ns() < grace_end && !stop.load(Ordering::Relaxed) {
        let _ = ports[0].receive_setpoints(|sp| judge.on_setpoint(sp));
        sleep_until(monotonic_now_ns() + POLL_NS);
    }
    let stale_ns = config.control_loop().stale_timeout_ns;
    let switches = switches(&answered, &sends, stale_ns, start);
    AlternateReport {
        kinds: KINDS.iter().zip(tallies).map(|(k, t)| (k.as_str().to_owned(), t)).collect(),
        switch_violations: switches.iter().filter(|s| !s.kept_the_rule).count() as u64,
        switches,
        stale_timeout_ms: stale_ns as f64 * 1e-6,
        stream: judge.finish(),
    }
}

/// Every change of the kind the setpoints (`(published_ns, kind, at_rest)`, in order) answer,
/// judged against the rule with the commands sent (`(kind, sent_ns)`, in order).
fn switches(
    answered: &[(u64, CommandKind, bool)],
    sends: &[(CommandKind, u64)],
    stale_ns: u64,
    start_ns: u64,
) -> Vec<Switch> {
    let mut out = Vec::new();
    let mut followed = CommandKind::None;
    for (i, &(published, kind, _)) in answered.iter().enumerate() {
        if kind == CommandKind::None || kind == followed {
            continue;
        }
        if followed != CommandKind::None {
            let from_rest = i > 0 && answered[i - 1].2;
            let last_left =
                sends.iter().rev().find(|(k, at)| *k == followed && *at <= published).map(|s| s.1);
            let stale_for = last_left.map_or(u64::MAX, |at| published - at);
            out.push(Switch {
                at_s: published.saturating_sub(start_ns) as f64 * 1e-9,
                from: followed.as_str().to_owned(),
                to: kind.as_str().to_owned(),
                from_rest,
                left_stale_for_ms: stale_for as f64 * 1e-6,
                kept_the_rule: from_rest && stale_for > stale_ns,
            });
        }
        followed = kind;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seqs_name_their_kind() {
        for k in KINDS {
            assert_eq!(kind_of(seq_of(k, 12345)), k);
        }
        assert_eq!(kind_of(0), CommandKind::None);
    }

    #[test]
    fn every_kind_is_silent_for_one_phase_in_turn_after_a_phase_of_all_three() {
        let at = |t| speaking(t, 2.0).collect::<Vec<_>>();
        assert_eq!(at(0.5), KINDS);
        assert_eq!(at(2.5), [CommandKind::Twist, CommandKind::Jog]);
        assert_eq!(at(4.5), [CommandKind::Pose, CommandKind::Jog]);
        assert_eq!(at(6.5), [CommandKind::Pose, CommandKind::Twist]);
        assert_eq!(at(8.5), KINDS);
    }

    #[test]
    fn a_switch_breaks_the_rule_when_the_kind_left_was_fresh_or_the_arm_moving() {
        const MS: u64 = 1_000_000;
        let stale = 100 * MS;
        let sends = [(CommandKind::Pose, 10 * MS), (CommandKind::Twist, 11 * MS)];
        // A pose followed, then a twist answered 150 ms after the last pose, from rest: kept.
        let ok = [(20 * MS, CommandKind::Pose, true), (160 * MS, CommandKind::Twist, false)];
        let s = switches(&ok, &sends, stale, 0);
        assert_eq!(s.len(), 1);
        assert!(s[0].kept_the_rule && s[0].from_rest, "{s:?}");
        // 50 ms after it: the pose was fresh.
        let fresh = [(20 * MS, CommandKind::Pose, true), (60 * MS, CommandKind::Twist, false)];
        assert!(!switches(&fresh, &sends, stale, 0)[0].kept_the_rule);
        // The setpoint before it moving.
        let moving = [(20 * MS, CommandKind::Pose, false), (160 * MS, CommandKind::Twist, false)];
        assert!(!switches(&moving, &sends, stale, 0)[0].kept_the_rule);
    }
}
