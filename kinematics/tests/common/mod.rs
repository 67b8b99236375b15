//! Helpers shared by the integration tests.
#![allow(dead_code)]

use kinematics::{Joints, Manipulator, Method, Pose, Solutions, Solver, SolverOptions};

pub fn solver(m: Manipulator, eps: f64, max_iterations: u32, newton_iterations: u32) -> Solver {
    Solver::new(m, SolverOptions { eps, max_iterations, newton_iterations, ..Default::default() }).unwrap()
}

pub fn solve(s: &Solver, target: &Pose, method: Method) -> Solutions {
    let mut out = Solutions::default();
    s.solve(target, method, &mut out);
    out
}

/// Joint differences: angles modulo 360°, in degrees; lengths in metres.
pub fn joint_error(m: &Manipulator, a: &Joints, b: &Joints) -> [f64; 6] {
    let mut e = [0.0; 6];
    for i in 0..6 {
        e[i] = if m.is_prismatic(i) { (a[i] - b[i]).abs() } else { kinematics::angle_distance(a[i], b[i]) };
    }
    e
}
