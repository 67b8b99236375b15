//! A plain reporter beside the criterion benchmarks: the same cases on the same poses
//! (`fixture`), timed with `std::time::Instant` in interleaved rounds, printed as markdown.
//!
//! Method: every case is first calibrated to `reps` passes over the N = 256 poses so that one
//! sample lasts at least [`SAMPLE_TARGET`]. Then [`ROUNDS`] rounds (env `TABLE_ROUNDS`
//! overrides) each time every case once — the order rotated by one case per round, so that no
//! case always follows the same neighbour — and a sample is `elapsed / (reps · N)`: nanoseconds
//! per call. The table gives the median over the rounds and the interquartile range. Each
//! timed pass also counts its correct results and the POI cases must be correct on every pose in
//! every round (else the run aborts): the tracked branch converged with CPE < eps, or for the
//! all-branch cases a converged solution near the previous one exists.
//!
//! The ratio column, for the POI rows, is the peer's median divided by this row's median (LMA
//! seeded from the previous pose's solution / LMA cold from the zero-offset guess).
//!
//! After the timing, untimed passes over the same poses print the convergence facts (POI
//! iterations and fallback use, LMA convergence and iteration counts) and check that
//! `damped_step` equals its definition from the public parts bit for bit.
//!
//! Run: `cargo bench -p kinematics --bench table`.

mod fixture;

use std::hint::black_box;
use std::time::{Duration, Instant};

use fixture::{Fixture, EPS, N};
use kinematics::dls::{damped_solve, damped_step};
use kinematics::lma::{self, LmaOptions};
use kinematics::{jacobian, jacobian_det, pose_error, DampingSchedule, Joints, Method, Solutions};

const ROUNDS: usize = 31;
const SAMPLE_TARGET: Duration = Duration::from_millis(2);
const POI: Method = Method::PositionOrientationIteration;
/// The tracking tick's Newton refinement steps (`daemon/src/control.rs`, `REFINE_STEPS`).
const REFINE_STEPS: u32 = 3;

/// The targets for the articulated arm, ns per call, and the least peer / ours ratio.
const TARGET_TICK_NS: f64 = 700.0;
const TARGET_ALL_JDET_NS: f64 = 2000.0;
const TARGET_PEER_RATIO: f64 = 50.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Fk,
    JacobianDet,
    PoiAll,
    PoiTick,
    PoiAllJdet,
    DampedStep,
    NewtonRefine,
    LmaSeeded,
    LmaCold,
}

impl Kind {
    const ALL: [Kind; 9] = [
        Kind::Fk,
        Kind::JacobianDet,
        Kind::PoiAll,
        Kind::PoiTick,
        Kind::PoiAllJdet,
        Kind::DampedStep,
        Kind::NewtonRefine,
        Kind::LmaSeeded,
        Kind::LmaCold,
    ];

    fn label(self) -> &'static str {
        match self {
            Kind::Fk => "FK `Manipulator::forward`",
            Kind::JacobianDet => "Jacobian + det `jacobian_det`",
            Kind::PoiAll => "POI all branches `solve`",
            Kind::PoiTick => "POI tracking tick, 1 branch `solve_branch`",
            Kind::PoiAllJdet => "POI all branches + nearest + `jacobian_det`",
            Kind::DampedStep => "damped step `dls::damped_step`",
            Kind::NewtonRefine => "Newton refinement `newton_refine`, 3 steps (the tick's)",
            Kind::LmaSeeded => "peer `lma::solve` seeded (previous solution)",
            Kind::LmaCold => "peer `lma::solve` cold (zero-offset guess)",
        }
    }

    /// Whether every pose must pass the check in every round.
    fn must_be_exact(self) -> bool {
        matches!(self, Kind::PoiAll | Kind::PoiTick | Kind::PoiAllJdet)
    }
}

#[derive(Debug)]
struct Case {
    kind: Kind,
    arm: usize,
    reps: u32,
    samples: Vec<f64>,
    ok: usize,
}

#[derive(Debug)]
struct Context {
    fixtures: Vec<Fixture>,
    /// Per arm and pose, the tracking tick's POI solution: where the tick's refinement starts.
    tick_solutions: Vec<Vec<Joints>>,
    out: Solutions,
    schedule: DampingSchedule,
    lma: LmaOptions,
}

impl Context {
    /// One pass over the arm's poses; returns how many results passed the check.
    #[inline(never)]
    fn pass(&mut self, kind: Kind, arm: usize) -> usize {
        let f = &self.fixtures[arm];
        let m = &f.manipulator;
        let mut ok = 0;
        match kind {
            Kind::Fk => {
                for q in &f.joints {
                    let p = black_box(m.forward(black_box(q)));
                    ok += usize::from(p.position.x.is_finite());
                }
            }
            Kind::JacobianDet => {
                for q in &f.joints {
                    let d = black_box(jacobian_det(m, black_box(q)));
                    ok += usize::from(d.abs() > fixture::MIN_DET);
                }
            }
            Kind::PoiAll => {
                for (pose, prev) in f.poses.iter().zip(&f.previous) {
                    f.solver.solve(black_box(pose), POI, &mut self.out);
                    let out = black_box(&self.out);
                    ok += usize::from(
                        out.nearest_converged(f.solver.manipulator(), prev).is_some_and(|s| s.cpe_m < EPS),
                    );
                }
            }
            Kind::PoiTick => {
                for (pose, &branch) in f.poses.iter().zip(&f.tracked) {
                    // By reference: moving the 600-byte Solution into black_box would add
                    // a copy that callers do not pay.
                    let s = f.solver.solve_branch(black_box(pose), POI, branch);
                    black_box(&s);
                    ok += usize::from(s.converged() && s.cpe_m < EPS);
                }
            }
            Kind::PoiAllJdet => {
                for (pose, prev) in f.poses.iter().zip(&f.previous) {
                    f.solver.solve(black_box(pose), POI, &mut self.out);
                    if let Some(s) = self.out.nearest_converged(f.solver.manipulator(), prev) {
                        let det = black_box(jacobian_det(m, &s.joints));
                        ok += usize::from(s.cpe_m < EPS && det.is_finite());
                    }
                }
            }
            Kind::DampedStep => {
                for (pose, prev) in f.poses.iter().zip(&f.previous) {
                    let step = black_box(damped_step(m, black_box(prev), black_box(pose), &self.schedule));
                    ok += usize::from(step.delta[0].is_finite());
                }
            }
            Kind::NewtonRefine => {
                for (pose, start) in f.poses.iter().zip(&self.tick_solutions[arm]) {
                    let r =
                        black_box(f.solver.newton_refine(black_box(pose), black_box(start), REFINE_STEPS));
                    ok += usize::from(r.joints[0].is_finite());
                }
            }
            Kind::LmaSeeded | Kind::LmaCold => {
                let seeds = if kind == Kind::LmaCold { &f.cold_seed } else { &f.previous };
                for (pose, seed) in f.poses.iter().zip(seeds) {
                    let r = black_box(lma::solve(m, black_box(pose), black_box(seed), &self.lma));
                    ok += usize::from(r.converged);
                }
            }
        }
        ok
    }
}

/// Prints the poses where the tracked branch fails (called before aborting), and pose `k` if
/// the environment sets `DIAG=k` (a debugging aid).
fn diagnose(f: &Fixture) {
    let mut out = Solutions::default();
    for (k, (pose, &branch)) in f.poses.iter().zip(&f.tracked).enumerate() {
        let s = f.solver.solve_branch(pose, POI, branch);
        if !(s.converged() && s.cpe_m < EPS) || std::env::var("DIAG").is_ok_and(|v| v == k.to_string()) {
            f.solver.solve(pose, POI, &mut out);
            eprintln!(
                "{} pose {k}: tracked {branch:?} -> {:?} cpe {:.2e} iterations {} newton {} joints {:?}; q_k {:?}; all: {:?}",
                f.name,
                s.status,
                s.cpe_m,
                s.iterations,
                s.search_evaluations,
                s.joints.as_slice(),
                f.joints[k].as_slice(),
                out.iter()
                    .map(|s| (s.branch.arm, s.status, s.cpe_m, s.iterations, s.search_evaluations, s.joints.as_slice().to_vec()))
                    .collect::<Vec<_>>()
            );
        }
    }
}

/// A ratio for the table: two significant digits below 10.
fn times(r: f64) -> String {
    if r < 10.0 {
        format!("{r:.2}×")
    } else {
        format!("{r:.0}×")
    }
}

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

fn median_u32(values: &mut [u32]) -> f64 {
    values.sort_unstable();
    let v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    median(&v)
}

/// Per-arm convergence facts (untimed passes over the same poses).
fn convergence_tables(ctx: &Context) {
    println!("| arm | min \\|det J\\| | max joint step | POI tick: converged, CPE < eps | POI tick: iterations median (max) | POI tick: search evaluations used | POI all: branches solved | POI all: branches converged min–max | POI all: branch solves with search evaluations |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut out = Solutions::default();
    for f in &ctx.fixtures {
        let mut tick_ok = 0;
        let mut poi_iters = Vec::with_capacity(N);
        let mut fallback = 0;
        for (pose, &branch) in f.poses.iter().zip(&f.tracked) {
            let s = f.solver.solve_branch(pose, POI, branch);
            tick_ok += usize::from(s.converged() && s.cpe_m < EPS);
            poi_iters.push(s.iterations);
            fallback += usize::from(s.search_evaluations > 0);
        }
        let (mut lo, mut hi, mut all_fallback) = (usize::MAX, 0, 0);
        for pose in &f.poses {
            f.solver.solve(pose, POI, &mut out);
            let converged = out.iter().filter(|s| s.converged()).count();
            lo = lo.min(converged);
            hi = hi.max(converged);
            all_fallback += out.iter().filter(|s| s.search_evaluations > 0).count();
        }
        let max_poi = poi_iters.iter().copied().max().unwrap_or(0);
        println!(
            "| {} | {:.3} | {:.4} | {tick_ok}/{N} | {} ({max_poi}) | {fallback}/{N} | {} | {lo}–{hi} | {all_fallback}/{} |",
            f.name,
            f.min_det,
            f.max_step,
            median_u32(&mut poi_iters),
            f.solver.branches().len(),
            N * f.solver.branches().len(),
        );
    }
    // damped_step (which shares the Jacobian's trigonometry with its FK) must equal its
    // definition from the public parts, bit for bit.
    let schedule = DampingSchedule::default();
    for f in &ctx.fixtures {
        for (pose, prev) in f.poses.iter().zip(&f.previous) {
            let step = damped_step(&f.manipulator, prev, pose, &schedule);
            let j = jacobian(&f.manipulator, prev);
            let det = j.determinant();
            let e = pose_error(&f.manipulator.forward(prev), pose);
            let delta = damped_solve(&j, &e, schedule.lambda_squared(det));
            assert!(
                step.det.to_bits() == det.to_bits()
                    && step.delta.iter().zip(&delta).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{}: damped_step differs from its definition",
                f.name
            );
        }
    }
    println!();
    println!("| arm | LMA seeded: converged | LMA seeded: iterations median (max) | LMA cold: converged | LMA cold: iterations median (max) | LMA: max position error when converged (m) |");
    println!("|---|---:|---:|---:|---:|---:|");
    for f in &ctx.fixtures {
        let mut cells = Vec::new();
        let mut worst: f64 = 0.0;
        for seeds in [&f.previous, &f.cold_seed] {
            let mut converged = 0;
            let mut iters = Vec::with_capacity(N);
            for (pose, seed) in f.poses.iter().zip(seeds) {
                let r = lma::solve(&f.manipulator, pose, seed, &ctx.lma);
                converged += usize::from(r.converged);
                iters.push(r.iterations);
                if r.converged {
                    worst = worst.max(r.position_error);
                }
            }
            let max = iters.iter().copied().max().unwrap_or(0);
            cells.push(format!("{converged}/{N}"));
            cells.push(format!("{} ({max})", median_u32(&mut iters)));
        }
        println!("| {} | {} | {worst:.1e} |", f.name, cells.join(" | "));
    }
}

fn main() {
    let rounds = std::env::var("TABLE_ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(ROUNDS);
    let fixtures = Fixture::all();
    let tick_solutions = fixtures
        .iter()
        .map(|f| {
            f.poses
                .iter()
                .zip(&f.tracked)
                .map(|(pose, &b)| f.solver.solve_branch(pose, POI, b).joints)
                .collect()
        })
        .collect();
    let mut ctx = Context {
        fixtures,
        tick_solutions,
        out: Solutions::default(),
        schedule: DampingSchedule::default(),
        lma: LmaOptions::default(),
    };
    let mut cases: Vec<Case> = Vec::new();
    for kind in Kind::ALL {
        for arm in 0..ctx.fixtures.len() {
            cases.push(Case { kind, arm, reps: 1, samples: Vec::with_capacity(rounds), ok: 0 });
        }
    }

    // Calibration (also the warm-up): passes needed for one sample of SAMPLE_TARGET.
    for case in &mut cases {
        let start = Instant::now();
        let mut passes = 0u32;
        while start.elapsed() < SAMPLE_TARGET / 2 || passes < 2 {
            black_box(ctx.pass(case.kind, case.arm));
            passes += 1;
        }
        let per_pass = start.elapsed().as_secs_f64() / f64::from(passes);
        case.reps = (SAMPLE_TARGET.as_secs_f64() / per_pass).ceil().max(1.0) as u32;
    }

    for round in 0..rounds {
        let count = cases.len();
        for i in 0..count {
            let case = &mut cases[(i + round) % count];
            let start = Instant::now();
            let mut ok = 0;
            for _ in 0..case.reps {
                ok = black_box(ctx.pass(case.kind, case.arm));
            }
            let elapsed = start.elapsed().as_secs_f64() * 1e9;
            case.samples.push(elapsed / (f64::from(case.reps) * N as f64));
            if case.kind.must_be_exact() && ok != N {
                diagnose(&ctx.fixtures[case.arm]);
                panic!(
                    "{} on {}: only {ok}/{N} poses correct in round {round}",
                    case.kind.label(),
                    ctx.fixtures[case.arm].name
                );
            }
            case.ok = ok;
        }
    }

    let arms = ctx.fixtures.len();
    let stats: Vec<(f64, f64, f64)> = cases
        .iter_mut()
        .map(|c| {
            c.samples.sort_by(f64::total_cmp);
            let n = c.samples.len();
            (median(&c.samples), c.samples[n / 4], c.samples[(3 * n) / 4])
        })
        .collect();
    let index = |kind: Kind, arm: usize| Kind::ALL.iter().position(|&k| k == kind).unwrap() * arms + arm;
    let med = |kind: Kind, arm: usize| stats[index(kind, arm)].0;

    println!(
        "N = {N} poses per arm, {rounds} interleaved rounds, one sample >= {:?} (reps passes over the poses); eps = {EPS} m.\n",
        SAMPLE_TARGET
    );
    println!(
        "| case | arm | median ns/call | ratio peer/ours (LMA seeded / LMA cold) | IQR ns/call | reps |"
    );
    println!("|---|---|---:|---:|---:|---:|");
    for (c, &(m, q1, q3)) in cases.iter().zip(&stats) {
        let ratio = match c.kind {
            Kind::PoiAll | Kind::PoiTick | Kind::PoiAllJdet => {
                format!(
                    "{} / {}",
                    times(med(Kind::LmaSeeded, c.arm) / m),
                    times(med(Kind::LmaCold, c.arm) / m)
                )
            }
            Kind::LmaSeeded | Kind::LmaCold => format!("peer ({}/{N} converged)", c.ok),
            // Not solvers: no peer to compare with.
            Kind::Fk | Kind::JacobianDet | Kind::DampedStep | Kind::NewtonRefine => "—".to_string(),
        };
        let name = ctx.fixtures[c.arm].name;
        println!("| {} | {name} | {m:.0} | {ratio} | {q1:.0}–{q3:.0} | {} |", c.kind.label(), c.reps);
    }

    println!();
    convergence_tables(&ctx);

    // The targets, for the articulated arm on both trajectories.
    let verdict = |met: bool| if met { "met" } else { "NOT met" };
    println!();
    for name in ["articulated", "articulated-near", "articulated-l4=0"] {
        let art = ctx.fixtures.iter().position(|f| f.name == name).expect("articulated fixture");
        let tick = med(Kind::PoiTick, art);
        let all = med(Kind::PoiAllJdet, art);
        let seeded = med(Kind::LmaSeeded, art) / tick;
        let cold = med(Kind::LmaCold, art) / tick;
        println!(
            "Targets, {name} (eps = 1 mm): tracking tick {tick:.0} ns <= {TARGET_TICK_NS} ns: {}; all branches + Jacobian + det {all:.0} ns <= {TARGET_ALL_JDET_NS} ns: {}; peer / tick: seeded {seeded:.0}×, cold {cold:.0}× >= {TARGET_PEER_RATIO}×: {}.",
            verdict(tick <= TARGET_TICK_NS),
            verdict(all <= TARGET_ALL_JDET_NS),
            verdict(seeded >= TARGET_PEER_RATIO && cold >= TARGET_PEER_RATIO),
        );
    }
}
