//! Near a singularity: the `line` pattern runs from the Eq. 16 pose to where the articulated
//! arm's forearm point is millimetres from the θ1 axis (see `client-example/src/pattern.rs`);
//! the daemon must damp there and never step a joint faster than its velocity limit.

use std::time::Duration;

use dujd_tests::{assert_daemon_answered_throughout, num, status_count, Scenario};

#[test]
fn a_trajectory_through_a_near_singular_region_keeps_joint_steps_within_the_velocity_limits_and_is_damped() {
    let mut s = Scenario::new("singular");
    s.start_daemon(40.0);
    // Out in 3 s, 1 s at the near-singular end, then on the way back.
    let r = s.client_report(&["line", "--duration", "5"], Duration::from_secs(60));

    assert_daemon_answered_throughout(&r);
    assert!(num(&r, "joint_steps.checked") > 0.0, "{r:#}");
    assert_eq!(num(&r, "joint_steps.violations"), 0.0, "joint steps beyond velocity limit × period: {r:#}");
    assert!(num(&r, "joint_steps.max_ratio") <= 1.0 + 1e-6, "{r:#}");
    assert!(status_count(&r, "damped") > 0, "never damped: {r:#}");
    assert_eq!(num(&r, "setpoints.non_finite_joints"), 0.0, "{r:#}");
}
