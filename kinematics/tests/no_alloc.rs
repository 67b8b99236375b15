//! Solving allocates nothing: a counting global allocator (`alloc_counter`) over thousands of
//! solves, for every arm and method, the resumable full solve, the damped step and the Jacobian
//! included, and the guards' geometry (condition number, chain points, levers, capsules). Only the test's own thread is counted: the test harness's main thread may still be
//! allocating (finishing the spawn of the test thread) when the count starts.

use dujd_alloc_counter::{allocs, measured, reset, Counting};
use kinematics::dls::damped_step;
use kinematics::geometry::{Capsule, HalfSpace};
use kinematics::{
    jacobian_det, paper, DampingSchedule, Joints, Method, Solutions, SolveJob, Solver, SolverOptions,
};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The section counting the solves.
const SOLVING: usize = 1;

#[test]
fn solving_thousands_of_poses_allocates_nothing() {
    // Built before counting: the solver, the workspace and the poses.
    let solvers: Vec<Solver> = paper::KINDS
        .iter()
        .map(|&k| {
            Solver::new(paper::manipulator(k), SolverOptions { eps: 1e-9, ..Default::default() }).unwrap()
        })
        .collect();
    let poses: Vec<(usize, Joints)> = (0..4000)
        .map(|k| {
            let t = k as f64 * 0.37;
            (
                k % 5,
                Joints::new(
                    0.5 + 0.2 * t.sin(),
                    0.9 * t.cos(),
                    0.6 + 0.1 * t.sin(),
                    t.sin(),
                    0.5 * t.cos(),
                    0.4 * t.sin(),
                ),
            )
        })
        .collect();
    let mut out = Solutions::default();
    let mut job = SolveJob::default();
    let schedule = DampingSchedule::default();
    let tool = nalgebra::Vector3::new(0.0, 0.01, 0.12);
    let floor = HalfSpace::through(nalgebra::Vector3::new(0.0, 0.0, -0.5), nalgebra::Vector3::z());
    let mut checksum = 0.0;
    reset();
    measured(SOLVING, || {
        for (arm, q) in &poses {
            let s = &solvers[*arm];
            let target = s.manipulator().forward(q);
            for method in [Method::PositionOrientationIteration, Method::ZeroOffset, Method::ClosedForm] {
                s.solve(&target, method, &mut out);
                checksum += out.iter().map(|s| s.cpe_m).sum::<f64>();
            }
            // The resumable full solve, one unit per call, as a tick with a small budget runs it.
            s.begin(&mut job, &target);
            let mut units = 0;
            while !s.resume(&mut job, || {
                units += 1;
                units % 2 == 1
            }) {}
            checksum += job.solutions().iter().map(|s| s.cpe_m).sum::<f64>();
            checksum += jacobian_det(s.manipulator(), q);
            checksum += damped_step(s.manipulator(), q, &target, &schedule).delta.norm();
            // The guards' geometry: the condition number (an SVD), the chain, its levers and
            // the capsule distances.
            let j = kinematics::jacobian(s.manipulator(), q);
            checksum += kinematics::condition_number(&j).min(1e9);
            let chain = s.manipulator().chain_points(q, &tool);
            let levers = s.manipulator().levers(q, &[0.01; 6], tool.norm());
            let links = kinematics::chain::links(s.manipulator().arm());
            for (i, l) in links.iter().enumerate() {
                let capsule = Capsule { a: chain.get(l.a), b: chain.get(l.b), radius: 0.03 };
                checksum += floor.capsule_distance(&capsule) + levers.link_bound(l, &[0.01; 6]);
                for other in &links[i + 1..] {
                    checksum += capsule.distance(&Capsule {
                        a: chain.get(other.a),
                        b: chain.get(other.b),
                        radius: 0.03,
                    });
                }
            }
        }
    });
    let allocations = allocs(SOLVING);
    assert!(checksum.is_finite());
    assert_eq!(allocations, 0, "{allocations} allocations over {} solves", poses.len() * 4);
}
