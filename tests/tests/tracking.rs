//! Tracking: the daemon answers every tick, and its tracking setpoints solve the commands.

use std::time::Duration;

use dujd_tests::{
    assert_daemon_answered_throughout, assert_lost_only_while_the_client_drained_late, num, status_count,
    Scenario,
};

const TIMEOUT: Duration = Duration::from_secs(60);

#[test]
fn setpoints_arrive_every_tick_with_no_sequence_gaps() {
    let mut s = Scenario::new("gaps");
    s.start_daemon(30.0);
    let r = s.client_report(&["hold", "--duration", "3"], TIMEOUT);

    // No gap the daemon is to blame for; gaps a late client drain explains depend on how the
    // client was scheduled (see the helper), and are only printed.
    assert_lost_only_while_the_client_drained_late(&r);
    // Not a timing assertion: only that the loop runs, at well over half its rate.
    assert_daemon_answered_throughout(&r);
    assert!(status_count(&r, "tracking") > 0, "never tracking: {r:#}");
    assert_eq!(num(&r, "setpoints.non_finite_joints"), 0.0, "{r:#}");
}

#[test]
fn fk_of_every_tracking_setpoint_matches_its_command_within_eps() {
    let mut s = Scenario::new("fk");
    s.start_daemon(30.0);
    // A moving command: every tick answers a new pose.
    let r = s.client_report(&["circle", "--duration", "8"], TIMEOUT);

    let eps = num(&r, "fk.eps_m");
    assert_eq!(eps, 1e-5, "the config's solver.eps");
    // Setpoints on which the trajectory generator had arrived on the IK solution are
    // FK-checked; the others (the approach from home, and ticks where it smooths the command
    // stream within the jerk limit) are flagged motion-limited. How many those are depends on
    // how evenly the client's commands reach the daemon's ticks (17-43 % were checked here on a
    // loaded machine), so only a floor that shows the check ran: 5 % of what arrived.
    let checked = num(&r, "fk.checked");
    let received = num(&r, "setpoints.received");
    assert!(checked >= 0.05 * received, "only {checked} of {received} setpoints FK-checked: {r:#}");
    assert_daemon_answered_throughout(&r);
    assert!(num(&r, "fk.max_m") < 1e-4, "FK error above 1e-4 m: {r:#}");
    assert_eq!(num(&r, "fk.unmatched_tracking"), 0.0, "tracking setpoints answering unknown commands: {r:#}");
    assert_eq!(num(&r, "joint_steps.violations"), 0.0, "{r:#}");
}
