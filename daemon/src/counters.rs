//! The run's counters: one struct for everything the loop counts, and the one place that maps it
//! to what others read.
//!
//! The controller reports what happened in a tick as [`TickEvent`]s in its
//! [`Decision`]; the run loop folds each tick into [`Counters`]
//! ([`Counters::count`], the same fold the controller's tests use), adds its own (ports, misses,
//! skipped periods, remote copies), and hands the whole struct on:
//!
//! - to the logger thread through [`SharedCounters`], an atomic mirror generated from the same
//!   field list (no field can be forgotten on one side);
//! - to the deadline log as its `totals` ([`Counters::totals`]: the log's schema keeps its field
//!   names: `misses` is [`Counters::deadline_misses`], `rejected` is
//!   [`Counters::rejected_commands`], `solver.*` are the solve counters, `remote.*` the
//!   `remote_*` ones; the `drive`, `path` and `teleop` blocks use the names here). Every counter
//!   reaches the log, the four of the local pose, state, setpoint and status ports summed as
//!   `port_errors`;
//! - to `LoopStatus` ([`Counters::status`]): the run's health and the teleop counters (v5).
//!
//! So a counter has one name in the code, the one it has here.

use std::sync::atomic::{AtomicU64, Ordering};

use dujd_log_schema::schema::{DriveTotals, EventCounts, PathTotals, RemoteTotals, SolverTotals, Totals};
use messages::{JointSetpoint, LoopStatus, SetpointStatus, TeleopCounters};

use crate::control::{Decision, TickEvent};
use crate::path::CommandPlacement;

macro_rules! counters {
    (
        $(#[$teleop_doc:meta])* teleop: TeleopCounters;
        $( $(#[$doc:meta])* $name:ident ),* $(,)?
    ) => {
        /// Everything the run counts (module docs). Totals since the daemon started.
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
        pub struct Counters {
            $( $(#[$doc])* pub $name: u64, )*
            $(#[$teleop_doc])* pub teleop: TeleopCounters,
        }

        /// [`Counters`] as atomics: the loop stores them every tick, the logger thread loads them.
        #[derive(Debug, Default)]
        pub struct SharedCounters {
            $( $name: AtomicU64, )*
            teleop: [AtomicU64; TeleopCounters::NAMES.len()],
        }

        impl SharedCounters {
            /// Stores every counter (the loop's side).
            pub fn store(&self, c: &Counters) {
                $( self.$name.store(c.$name, Ordering::Relaxed); )*
                for (a, v) in self.teleop.iter().zip(c.teleop.values()) {
                    a.store(v, Ordering::Relaxed);
                }
            }

            /// Loads every counter (the logger's side).
            pub fn load(&self) -> Counters {
                Counters {
                    $( $name: self.$name.load(Ordering::Relaxed), )*
                    teleop: TeleopCounters::from_values(std::array::from_fn(|i| {
                        self.teleop[i].load(Ordering::Relaxed)
                    })),
                }
            }
        }
    };
}

counters! {
    /// Twist and jog commands: kind switches, guards, speed limits, receive errors (as
    /// `LoopStatus::teleop` and the log's `teleop` totals carry them).
    teleop: TeleopCounters;
    /// Ticks run.
    ticks,
    /// Ticks that finished after their deadline.
    deadline_misses,
    /// Periods the pacer skipped after overruns (never run late in a burst).
    skipped_periods,
    /// Records the loop could not hand to the logger (a ring was full).
    log_records_lost,
    /// Commands rejected as malformed (each one).
    rejected_commands,
    /// Commands no branch reaches (once per command).
    unreachable_commands,
    /// Ticks stopping or holding because the command was stale.
    stale_ticks,
    /// Ticks whose setpoint was a damped least-squares step.
    damped_ticks,
    /// Failed receives on `pose_command` (the tick went on without a new command).
    command_receive_errors,
    /// Failed receives on `joint_state`.
    state_receive_errors,
    /// Setpoints whose loan or send failed (not published).
    setpoint_send_errors,
    /// Status messages whose loan or send failed.
    status_send_errors,
    /// Full solves begun (the fast path failed, or there was no branch to follow).
    full_solves,
    /// Ticks that ended with a full solve unfinished because the budget ran out.
    solve_overrun_ticks,
    /// Full solves that completed in more than one tick.
    multi_tick_solves,
    /// Full solves abandoned unfinished because a command with another pose arrived.
    superseded_solves,
    /// The most ticks a completed full solve took.
    longest_solve_ticks,
    /// Joint states not used (non-finite, a position missing, outside the limits, unknown bits).
    rejected_states,
    /// Faults begun (stale state, following error, stall).
    faults,
    /// Poses that needed a branch change the command did not allow (once per command).
    branch_changes_refused,
    /// Commands whose stamp could not be placed on the path (taken at the tick that received them).
    unaligned_stamps,
    /// Commands too far from the previous one to interpolate (the path restarted there).
    path_jumps,
    /// Stalls longer than `loop.stall-timeout-ms` (or lags beyond the commands the path keeps).
    stall_faults,
    /// The longest time lost between two ticks, ns.
    longest_stall_ns,
    /// Ticks that handed the controller a new remote command.
    remote_commands_accepted,
    /// Ticks that dropped new remote commands (a local controller present, or not accepted).
    remote_commands_ignored,
    /// Failed receives and sends on the remote copies.
    remote_port_errors,
    /// Ticks the flight recording lost: its ring had no room (also in `log_records_lost`).
    recorded_ticks_lost,
}

impl Counters {
    /// Folds one tick's decision into the counters: its events and its status.
    pub fn count(&mut self, d: &Decision) {
        self.stale_ticks += u64::from(d.status == SetpointStatus::HoldingStale);
        self.damped_ticks += u64::from(d.status == SetpointStatus::Damped);
        match d.status.guard() {
            Some((_, true)) => self.teleop.guard_halt_ticks += 1,
            Some((_, false)) => self.teleop.guard_decelerate_ticks += 1,
            None => {}
        }
        self.teleop.speed_limited_ticks +=
            u64::from(d.setpoint.flags & JointSetpoint::FLAG_SPEED_LIMITED != 0);
        for e in d.events.iter() {
            match *e {
                TickEvent::CommandRejected { .. } => self.rejected_commands += 1,
                TickEvent::PathRestarted { why: CommandPlacement::Jump, .. } => self.path_jumps += 1,
                TickEvent::PathRestarted { .. } => self.unaligned_stamps += 1,
                TickEvent::Unreachable { .. } => self.unreachable_commands += 1,
                TickEvent::StateRejected(_) => self.rejected_states += 1,
                TickEvent::FaultBegan(_) => self.faults += 1,
                TickEvent::BranchChangeRefused { .. } => self.branch_changes_refused += 1,
                TickEvent::Stall { lost_ns, fault } => {
                    self.longest_stall_ns = self.longest_stall_ns.max(lost_ns);
                    self.stall_faults += u64::from(fault);
                }
                TickEvent::FullSolveBegun { .. } => self.full_solves += 1,
                TickEvent::SolveOverrun => self.solve_overrun_ticks += 1,
                TickEvent::SlowSolve(s) if s.superseded => self.superseded_solves += 1,
                TickEvent::SlowSolve(s) => {
                    self.multi_tick_solves += 1;
                    self.longest_solve_ticks = self.longest_solve_ticks.max(u64::from(s.ticks));
                }
                TickEvent::KindRefused { .. } => self.teleop.kind_refused_commands += 1,
                TickEvent::KindTakenOver { .. } => self.teleop.kind_switches += 1,
                TickEvent::GuardStop(_) => self.teleop.guard_stops += 1,
            }
        }
    }

    /// Failed per-tick port operations of the local services.
    pub fn port_errors(&self) -> u64 {
        self.command_receive_errors
            + self.state_receive_errors
            + self.setpoint_send_errors
            + self.status_send_errors
    }

    /// The deadline log's `totals` (the schema's names), with the logger's own counts.
    pub fn totals(&self, log_write_errors: u64, suppressed: EventCounts) -> Totals {
        Totals {
            ticks: self.ticks,
            misses: self.deadline_misses,
            skipped_periods: self.skipped_periods,
            records_lost: self.log_records_lost,
            log_write_errors,
            rejected: self.rejected_commands,
            unreachable: self.unreachable_commands,
            stale_ticks: self.stale_ticks,
            damped_ticks: self.damped_ticks,
            port_errors: self.port_errors(),
            solver: SolverTotals {
                full_solves: self.full_solves,
                overrun_ticks: self.solve_overrun_ticks,
                multi_tick_solves: self.multi_tick_solves,
                superseded_solves: self.superseded_solves,
                longest_ticks: self.longest_solve_ticks,
            },
            suppressed,
            drive: DriveTotals {
                rejected_states: self.rejected_states,
                faults: self.faults,
                branch_changes_refused: self.branch_changes_refused,
                stall_faults: self.stall_faults,
                longest_stall_ns: self.longest_stall_ns,
            },
            path: PathTotals { unaligned_stamps: self.unaligned_stamps, path_jumps: self.path_jumps },
            teleop: self.teleop,
            remote: RemoteTotals {
                commands_accepted: self.remote_commands_accepted,
                commands_ignored: self.remote_commands_ignored,
                port_errors: self.remote_port_errors,
            },
            recorded_ticks_lost: self.recorded_ticks_lost,
        }
    }

    /// The counters' part of `LoopStatus`, on top of `status` (which carries the rest: times,
    /// percentiles, the stream's and the command clock's state).
    pub fn status(&self, status: LoopStatus) -> LoopStatus {
        LoopStatus {
            ticks: self.ticks,
            deadline_misses: self.deadline_misses,
            skipped_periods: self.skipped_periods,
            rejected_commands: self.rejected_commands,
            unreachable_commands: self.unreachable_commands,
            stale_ticks: self.stale_ticks,
            log_records_lost: self.log_records_lost,
            command_receive_errors: self.command_receive_errors,
            setpoint_send_errors: self.setpoint_send_errors,
            status_send_errors: self.status_send_errors,
            stall_faults: self.stall_faults,
            longest_stall_ns: self.longest_stall_ns,
            teleop: self.teleop,
            ..status
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_atomic_mirror_carries_every_counter_both_ways() {
        // Each field a distinct value: a field the macro mapped to another would show.
        let mut c = Counters::default();
        let fields: [&mut u64; 28] = [
            &mut c.ticks,
            &mut c.deadline_misses,
            &mut c.skipped_periods,
            &mut c.log_records_lost,
            &mut c.rejected_commands,
            &mut c.unreachable_commands,
            &mut c.stale_ticks,
            &mut c.damped_ticks,
            &mut c.command_receive_errors,
            &mut c.state_receive_errors,
            &mut c.setpoint_send_errors,
            &mut c.status_send_errors,
            &mut c.full_solves,
            &mut c.solve_overrun_ticks,
            &mut c.multi_tick_solves,
            &mut c.superseded_solves,
            &mut c.longest_solve_ticks,
            &mut c.rejected_states,
            &mut c.faults,
            &mut c.branch_changes_refused,
            &mut c.unaligned_stamps,
            &mut c.path_jumps,
            &mut c.stall_faults,
            &mut c.longest_stall_ns,
            &mut c.remote_commands_accepted,
            &mut c.remote_commands_ignored,
            &mut c.remote_port_errors,
            &mut c.recorded_ticks_lost,
        ];
        for (i, f) in fields.into_iter().enumerate() {
            *f = 1000 + i as u64;
        }
        let teleop: [u64; 7] = std::array::from_fn(|i| 2000 + i as u64);
        c.teleop = TeleopCounters::from_values(teleop);
        let shared = SharedCounters::default();
        shared.store(&c);
        assert_eq!(shared.load(), c);
        let t = c.totals(7, EventCounts::default());
        assert_eq!((t.ticks, t.misses, t.rejected, t.solver.longest_ticks), (1000, 1001, 1004, 1016));
        assert_eq!(t.port_errors, 1008 + 1009 + 1010 + 1011);
        let d = t.drive;
        assert_eq!(
            [d.rejected_states, d.faults, d.branch_changes_refused, d.stall_faults, d.longest_stall_ns],
            [1017, 1018, 1019, 1022, 1023]
        );
        assert_eq!([t.path.unaligned_stamps, t.path.path_jumps], [1020, 1021]);
        let r = t.remote;
        assert_eq!([r.commands_accepted, r.commands_ignored, r.port_errors], [1024, 1025, 1026]);
        assert_eq!(t.teleop.values(), teleop);
        assert_eq!(t.recorded_ticks_lost, 1027);
        let s = c.status(LoopStatus { rate_hz: 1000, ..LoopStatus::default() });
        assert_eq!((s.ticks, s.stall_faults, s.rate_hz), (1000, 1022, 1000));
        assert_eq!(s.teleop.values(), teleop);
    }
}
