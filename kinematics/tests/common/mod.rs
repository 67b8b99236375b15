//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod sampling;

use kinematics::{Manipulator, Method, Pose, Solutions, Solver, SolverOptions};

pub fn solver(m: Manipulator, eps: f64, max_iterations: u32, complete_search: bool) -> Solver {
    Solver::new(m, SolverOptions { eps, max_iterations, complete_search, ..Default::default() }).unwrap()
}

pub fn solve(s: &Solver, target: &Pose, method: Method) -> Solutions {
    let mut out = Solutions::default();
    s.solve(target, method, &mut out);
    out
}
