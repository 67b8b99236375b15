//! Solving allocates nothing: a counting global allocator over thousands of solves, for every
//! arm and method, the resumable full solve, the damped step and the Jacobian included. Only
//! the test's own thread is counted: the test harness's main thread may still be allocating
//! (finishing the spawn of the test thread) when the count starts.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use kinematics::dls::damped_step;
use kinematics::{
    jacobian_det, paper, DampingSchedule, Joints, Method, Solutions, SolveJob, Solver, SolverOptions,
};

struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Whether this thread's allocations are counted (const-initialised: no allocation).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator and only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    let mut checksum = 0.0;
    COUNTED.with(|c| c.set(true));
    let before = ALLOCATIONS.load(Ordering::Relaxed);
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
    }
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    COUNTED.with(|c| c.set(false));
    assert!(checksum.is_finite());
    assert_eq!(allocations, 0, "{allocations} allocations over {} solves", poses.len() * 4);
}
