//! Criterion benchmarks of the kinematics, per arm, on the pose set of `fixture`.
//!
//! Every benchmark iteration is ONE PASS OVER ALL N = 256 POSES of the arm (N calls), and the
//! throughput is declared as `Throughput::Elements(256)`: criterion's `time` line is per pass
//! (divide by 256 for per call), its `thrpt` line is calls per second. `benches/table.rs`
//! prints per-call medians directly.
//!
//! Groups (bench ids are `<group>/<arm>`):
//! * `fk`: `Manipulator::forward`.
//! * `jacobian_det`: `jacobian_det` (the 6×6 of Eq. 23 and its LU determinant).
//! * `poi_all`: `Solver::solve`, POI, every branch the limits admit, eps = 1 mm.
//! * `poi_tick`: `Solver::solve_branch`, POI, the branch of the previous pose's solution.
//! * `poi_all_jdet`: `poi_all`, then the converged solution nearest the previous one, then
//!   `jacobian_det` there (what a tick that picks a branch and checks singularity does).
//! * `damped_step`: `dls::damped_step` from the previous pose's solution toward the pose.
//! * `lma_seeded`: `lma::solve`, KDL defaults, seeded with the previous pose's solution.
//! * `lma_cold`: `lma::solve` from Method::ZeroOffset's joints for branch 1 (precomputed).
//!
//! Run: `cargo bench -p kinematics --bench kinematics` (add a filter such as `poi_tick` to
//! run one group).

mod fixture;

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, Throughput};
use fixture::{Fixture, N};
use kinematics::dls::damped_step;
use kinematics::lma::{self, LmaOptions};
use kinematics::{jacobian_det, DampingSchedule, Method, Solutions};

const POI: Method = Method::PositionOrientationIteration;

fn group<'a>(c: &'a mut Criterion, name: &str) -> BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Elements(N as u64));
    g
}

/// Group `name`: one benchmark per arm, an iteration being `pass(f, out)`, one pass over the
/// arm's poses (`out`: a solutions buffer made before timing).
fn per_arm(
    c: &mut Criterion,
    name: &str,
    fixtures: &[Fixture],
    mut pass: impl FnMut(&Fixture, &mut Solutions),
) {
    let mut g = group(c, name);
    for f in fixtures {
        let mut out = Solutions::default();
        g.bench_function(f.name, |b| b.iter(|| pass(f, &mut out)));
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let fixtures = Fixture::all();

    per_arm(c, "fk", &fixtures, |f, _| {
        for q in &f.joints {
            black_box(f.manipulator.forward(black_box(q)));
        }
    });

    per_arm(c, "jacobian_det", &fixtures, |f, _| {
        for q in &f.joints {
            black_box(jacobian_det(&f.manipulator, black_box(q)));
        }
    });

    per_arm(c, "poi_all", &fixtures, |f, out| {
        for pose in &f.poses {
            f.solver.solve(black_box(pose), POI, out);
            black_box(&*out);
        }
    });

    per_arm(c, "poi_tick", &fixtures, |f, _| {
        for (pose, &branch) in f.poses.iter().zip(&f.tracked) {
            // By reference: moving the 600-byte Solution into black_box would add a copy that
            // callers do not pay.
            let s = f.solver.solve_branch(black_box(pose), POI, branch);
            black_box(&s);
        }
    });

    per_arm(c, "poi_all_jdet", &fixtures, |f, out| {
        for (pose, prev) in f.poses.iter().zip(&f.previous) {
            f.solver.solve(black_box(pose), POI, out);
            if let Some(s) = out.nearest_converged(f.solver.manipulator(), prev) {
                black_box(jacobian_det(&f.manipulator, &s.joints));
            }
        }
    });

    let schedule = DampingSchedule::default();
    per_arm(c, "damped_step", &fixtures, |f, _| {
        for (pose, prev) in f.poses.iter().zip(&f.previous) {
            black_box(damped_step(&f.manipulator, black_box(prev), black_box(pose), &schedule));
        }
    });

    let options = LmaOptions::default();
    for (name, cold) in [("lma_seeded", false), ("lma_cold", true)] {
        let mut g = group(c, name);
        g.sample_size(20);
        g.measurement_time(Duration::from_secs(4));
        for f in &fixtures {
            let seeds = if cold { &f.cold_seed } else { &f.previous };
            g.bench_function(f.name, |b| {
                b.iter(|| {
                    for (pose, seed) in f.poses.iter().zip(seeds) {
                        black_box(lma::solve(&f.manipulator, black_box(pose), black_box(seed), &options));
                    }
                })
            });
        }
        g.finish();
    }
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2))
        .sample_size(50)
}

criterion_group! {
    name = kinematics_benches;
    config = config();
    targets = benches
}
criterion_main!(kinematics_benches);
