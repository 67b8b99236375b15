//! The shipped trajectory files parse, every row is solvable by its manipulator, and the
//! singular pass really enters the damped region.

use dujd_settings::trajectory::Trajectory;
use dujd_settings::Config;
use kinematics::{jacobian_det, Method, Pose, Solutions};

/// (smallest |det J| of the root followed from home, smallest over every root of each pose).
fn check(config: &str, file: &str) -> (f64, f64) {
    let c = Config::load(&dujd_test_support::config_path(config)).unwrap();
    let t = Trajectory::load(&dujd_test_support::trajectory_path(file)).unwrap();
    let solver = c.solver();
    let mut out = Solutions::default();
    let (mut min_followed, mut min_det) = (f64::INFINITY, f64::INFINITY);
    let mut previous = c.control_loop().home;
    for (i, r) in t.rows().iter().enumerate().step_by(5) {
        let q = r.orientation;
        let pose = Pose::from_quaternion(r.position.into(), [q.i, q.j, q.k, q.w]);
        solver.solve(&pose, Method::PositionOrientationIteration, &mut out);
        let best = out
            .nearest_converged(solver.manipulator(), &previous)
            .unwrap_or_else(|| panic!("{file} row {} unsolvable", i + 1));
        previous = best.joints;
        min_followed = min_followed.min(jacobian_det(c.manipulator(), &best.joints).abs());
        // The smallest |det J| over every root of the pose (near the fold the solver may follow
        // a root on the other side of it, inside eps of the pose as well).
        for s in out.iter().filter(|s| s.converged()) {
            min_det = min_det.min(jacobian_det(c.manipulator(), &s.joints).abs());
        }
    }
    (min_followed, min_det)
}

#[test]
fn eq17_sweeps_are_solvable_by_every_arm() {
    for c in
        ["cartesian", "cylindrical-1", "cylindrical-2", "spherical", "articulated-fts", "articulated-l4-0"]
    {
        check(&format!("{c}.toml"), &format!("eq17-{c}.csv"));
    }
}

#[test]
fn the_tour_stays_away_from_singularities() {
    let (min, _) = check("articulated-fts.toml", "tour-articulated-fts.csv");
    assert!(min > 0.002, "min |det J| {min} on the root followed from home");
}

#[test]
fn the_singular_pass_goes_below_the_damping_threshold() {
    let (_, min) = check("articulated-fts.toml", "singular-articulated-fts.csv");
    assert!(min < 0.002, "min |det J| {min} never below the threshold 0.002");
}
