//! FK → IK round trips over random joints within the limits, for every arm.
//!
//! For each sample: every solution marked converged reproduces the pose (FK error below eps),
//! and, where `|det J| > 1e-3`, the generating joints are among the returned solutions (within
//! 1e-6 rad / 1e-6 m at a tight eps). The articulated arm is included.
//!
//! Seeds: every run draws fresh samples. The seed comes from the environment variable
//! `ROUND_TRIP_SEED` (decimal or 0x-hex) if set, else from the clock; each test prints it to
//! stderr when it starts (`-- --nocapture` shows it; libtest shows it for a failed test anyway),
//! and every failure message carries it with the command that replays the run, e.g.
//! `ROUND_TRIP_SEED=123 cargo test -p kinematics --test round_trip NAME -- --exact`.
//! (proptest's own `PROPTEST_RNG_SEED` is ignored, the config sets the seed: with
//! `RngSeed::Random` proptest never reports the seed it drew. Cases proptest persisted in
//! `round_trip.proptest-regressions` still run first, and a failing run appends its shrunk case
//! there, as before.) Samples: `common::sampling`'s domain with θ5, θ6 within ±89°, the one the
//! workspace benchmark and the completeness sweep (`scripts/sweep`) use; those measure rates
//! on many more poses.

mod common;

use common::sampling::{self, arm_domain, joint_error, sample_joints, SplitMix64, THETA4_DOMAIN};
use common::{solve, solver};
use kinematics::{jacobian_det, paper, ArmKind, Joints, Manipulator, Method, SolveJob, Solver};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use std::f64::consts::PI;
use std::sync::OnceLock;

const TIGHT_EPS: f64 = 1e-10;
const WRIST_LIMIT: f64 = 89.0 * PI / 180.0; // θ5, θ6 within ±89°
/// Cases per manipulator.
const CASES: u32 = 512;

/// This process's seed: `ROUND_TRIP_SEED` or the clock, drawn once and shared by every test.
fn run_seed() -> u64 {
    static SEED: OnceLock<u64> = OnceLock::new();
    *SEED
        .get_or_init(|| sampling::seed_from_env_or_clock("ROUND_TRIP_SEED").unwrap_or_else(|e| panic!("{e}")))
}

/// The command that replays test `name` with this run's seed.
fn replay(name: &str) -> String {
    let seed = run_seed();
    format!("seed {seed}; replay: ROUND_TRIP_SEED={seed} cargo test -p kinematics --test round_trip {name} -- --exact")
}

/// Prints the seed at the start of test `name` and returns it.
fn announce(name: &str) -> u64 {
    eprintln!("{name}: ROUND_TRIP_SEED={} ({})", run_seed(), replay(name));
    run_seed()
}

/// The proptest configuration of test `name`: [`CASES`] cases from this run's seed.
fn config(name: &str) -> ProptestConfig {
    ProptestConfig { cases: CASES, rng_seed: RngSeed::Fixed(announce(name)), ..ProptestConfig::default() }
}

/// FK of `q`, then IK: every converged branch reaches the pose; away from singularities
/// (|det J| > 1e-3) the pose is reachable and one branch recovers `q` itself.
fn check_round_trip(m: &Manipulator, s: &Solver, q: &Joints) -> Result<(), TestCaseError> {
    let target = m.forward(q);
    let out = solve(s, &target, Method::PositionOrientationIteration);
    for sol in out.iter().filter(|s| s.converged()) {
        let reached = m.forward(&sol.joints);
        let err = (reached.position - target.position).norm();
        prop_assert!(err < s.options().eps, "converged branch {} misses by {err} m", sol.number);
        let rot = (reached.rotation - target.rotation).amax();
        prop_assert!(rot < 1e-8, "converged branch {} rotation off by {rot}", sol.number);
    }
    if jacobian_det(m, q).abs() > 1e-3 {
        prop_assert!(out.reachable(), "a pose made by FK within limits must be reachable");
    }
    if jacobian_det(m, q).abs() > 1e-3 {
        let found = out
            .iter()
            .filter(|s| s.converged())
            .any(|s| joint_error(m, &s.joints, q).iter().all(|&e| e < 1e-6));
        prop_assert!(
            found,
            "generating joints {q:?} not among {:?}",
            out.iter().map(|s| (s.number, s.status, s.cpe_m, s.joints)).collect::<Vec<_>>()
        );
    }
    Ok(())
}

/// Joints in `common::sampling`'s domain, θ5 and θ6 within ±[`WRIST_LIMIT`].
fn joints(kind: ArmKind) -> impl Strategy<Value = Joints> {
    let [a, b, c] = arm_domain(kind);
    (
        [a.0..a.1, b.0..b.1, c.0..c.1],
        THETA4_DOMAIN.0..THETA4_DOMAIN.1,
        -WRIST_LIMIT..WRIST_LIMIT,
        -WRIST_LIMIT..WRIST_LIMIT,
    )
        .prop_map(|(a, t4, t5, t6)| Joints::new(a[0], a[1], a[2], t4, t5, t6))
}

/// A round-trip property test named `$name` on joints of `$kind`, for the paper's manipulator
/// of that kind unless `$manipulator` is given.
macro_rules! round_trip_test {
    ($name:ident, $kind:expr) => {
        round_trip_test!($name, $kind, paper::manipulator($kind));
    };
    ($name:ident, $kind:expr, $manipulator:expr) => {
        proptest! {
            #![proptest_config(config(stringify!($name)))]
            #[test]
            fn $name(q in joints($kind)) {
                let m = $manipulator;
                let s = solver(m, TIGHT_EPS, 10, true);
                check_round_trip(&m, &s, &q).map_err(|e| match e {
                    TestCaseError::Fail(reason) => {
                        TestCaseError::fail(format!("{reason} [{}]", replay(stringify!($name))))
                    }
                    reject => reject,
                })?;
            }
        }
    };
}

round_trip_test!(cartesian_round_trip_recovers_the_generating_joints, ArmKind::Cartesian);
round_trip_test!(cylindrical_i_round_trip_recovers_the_generating_joints, ArmKind::CylindricalI);
round_trip_test!(cylindrical_ii_round_trip_recovers_the_generating_joints, ArmKind::CylindricalII);
round_trip_test!(spherical_round_trip_recovers_the_generating_joints, ArmKind::Spherical);
// The articulated arm too (the sweep below measures the rate on many more poses).
round_trip_test!(articulated_round_trip_recovers_the_generating_joints, ArmKind::Articulated);
round_trip_test!(
    articulated_l4_zero_round_trip_recovers_the_generating_joints,
    ArmKind::Articulated,
    paper::articulated_l4_zero()
);

/// The full solve spread over ticks ([`Solver::begin`], then [`Solver::resume`] one unit at a
/// time, as a tick with no budget left runs it) returns exactly the solutions of the solve done
/// at once, on every arm.
fn check_units_equal_the_whole(m: &Manipulator, q: &Joints) -> Result<(), TestCaseError> {
    let s = solver(*m, TIGHT_EPS, 10, true);
    let target = m.forward(q);
    let whole = solve(&s, &target, Method::PositionOrientationIteration);
    let mut job = SolveJob::default();
    s.begin(&mut job, &target);
    let mut units = 0;
    loop {
        let mut once = true;
        units += 1;
        if s.resume(&mut job, || std::mem::take(&mut once)) {
            break;
        }
        prop_assert!(units < 10_000, "the job never finishes");
    }
    // Compared as text: an unreachable branch's orientation error is NaN, and NaN != NaN.
    let text = |solutions: &[kinematics::Solution]| format!("{solutions:?}");
    prop_assert_eq!(text(job.solutions().as_slice()), text(whole.as_slice()), "after {} units", units);
    Ok(())
}

proptest! {
    #![proptest_config(config("a_full_solve_unit_by_unit_equals_the_solve_at_once"))]
    #[test]
    fn a_full_solve_unit_by_unit_equals_the_solve_at_once(
        arm in 0..6usize,
        q in prop_oneof![joints(ArmKind::Articulated), joints(ArmKind::Spherical), joints(ArmKind::CylindricalI)],
    ) {
        let m = match arm {
            0 => paper::manipulator(ArmKind::Cartesian),
            1 => paper::manipulator(ArmKind::CylindricalI),
            2 => paper::manipulator(ArmKind::CylindricalII),
            3 => paper::manipulator(ArmKind::Spherical),
            4 => paper::manipulator(ArmKind::Articulated),
            _ => paper::articulated_l4_zero(),
        };
        check_units_equal_the_whole(&m, &q).map_err(|e| match e {
            TestCaseError::Fail(reason) => TestCaseError::fail(format!(
                "{reason} [{}]",
                replay("a_full_solve_unit_by_unit_equals_the_solve_at_once")
            )),
            reject => reject,
        })?;
    }
}

/// A sweep that measures what the fallback buys on the articulated arm: the paper's iteration
/// alone (no Newton) against the full solver, on the same poses (this run's seed, see the
/// module docs; `SWEEP_SAMPLES` sets the number of poses, default 2000).
#[test]
fn articulated_sweep_solver_loses_far_fewer_poses_than_the_paper_iteration() {
    const NAME: &str = "articulated_sweep_solver_loses_far_fewer_poses_than_the_paper_iteration";
    let m = paper::manipulator(ArmKind::Articulated);
    let paper_only = solver(m, TIGHT_EPS, 16, false);
    let full = solver(m, TIGHT_EPS, 16, true);
    let mut rng = SplitMix64::new(announce(NAME));
    let (mut samples, mut paper_lost, mut full_lost) = (0, 0, 0);
    let wanted: usize = std::env::var("SWEEP_SAMPLES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000);
    while samples < wanted {
        let q = sample_joints(&mut rng, ArmKind::Articulated, WRIST_LIMIT);
        if jacobian_det(&m, &q).abs() <= 1e-3 {
            continue;
        }
        samples += 1;
        let target = m.forward(&q);
        let recovered = |s: &Solver| {
            solve(s, &target, Method::PositionOrientationIteration)
                .iter()
                .filter(|s| s.converged())
                .any(|s| joint_error(&m, &s.joints, &q).iter().all(|&e| e < 1e-6))
        };
        paper_lost += usize::from(!recovered(&paper_only));
        let lost = !recovered(&full);
        if lost && std::env::var("SWEEP_DEBUG").is_ok() {
            let out = solve(&full, &target, Method::PositionOrientationIteration);
            let (rf, pf) = m.arm().forward(&[q[0], q[1], q[2]]);
            let _ = rf;
            eprintln!(
                "lost q={:?} det={:.4} |P_F xy|={:.4} sols={:?}",
                q.as_slice(),
                jacobian_det(&m, &q),
                (pf.x * pf.x + pf.y * pf.y).sqrt(),
                out.iter()
                    .map(|s| (
                        s.number,
                        s.status.as_str(),
                        s.joints.as_slice().iter().map(|v| (v * 1000.0).round() / 1000.0).collect::<Vec<_>>()
                    ))
                    .collect::<Vec<_>>()
            );
        }
        full_lost += usize::from(lost);
    }
    eprintln!("articulated sweep: {samples} poses, paper POI loses {paper_lost}, solver loses {full_lost}");
    // Every pose with |det J| > 1e-3 must be recovered by the complete search (any seed);
    // `scripts/sweep` measures the rates on 10⁵–10⁶ poses per arm.
    assert_eq!(full_lost, 0, "solver loses {full_lost} of {samples} [{}]", replay(NAME));
    assert!(
        paper_lost > 50,
        "the paper's iteration was expected to lose poses: {paper_lost} [{}]",
        replay(NAME)
    );
}

/// A case the 10⁶-pose sweep found (`scripts/sweep --manipulator articulated-l4-0 --seed
/// 10077408735423352129`, sample 505222): the elbow 4.8e-8 rad from folded, |det J| = 3.3e-3.
/// The search brackets the root, but the arm's closed form there is only good to 1.6e-10 m
/// (its elbow angle comes from a distance, √-conditioned at the fold); the Newton polish of
/// the root with the 6×6 Jacobian, regular here, brings it below eps.
#[test]
fn an_elbow_folded_to_within_5e_8_rad_is_recovered_at_eps_1e_10() {
    #[allow(clippy::excessive_precision)]
    let q = Joints::new(
        -9.5164984641856254e-1,
        1.4339764970529103e0,
        3.1415926056935524e0,
        -5.4796444633805796e-1,
        -1.1696490548117831e0,
        -1.4511740896777225e-1,
    );
    assert_generating_joints_recovered("articulated-l4-0", &q);
}

/// A case the 10⁶-pose sweep found (`scripts/sweep --manipulator articulated-fts --seed
/// 10904566239513582203`, sample 583645): |det J| = 3.1e-3, the generating root of `Φ` 3.6e-13
/// in `c` from its side's elbow fold, with a second root of the same elbow 1.5e-3 away. The
/// fold polish started at `u = 1e-9` (`c` rounded to the fold itself, so both secant points
/// had the same `g`) and kept nothing; it now starts at least `u = 1e-6` from the fold.
#[test]
fn a_root_within_1e_12_of_its_elbow_fold_is_recovered() {
    #[allow(clippy::excessive_precision)]
    let q = Joints::new(
        -9.1930158212189728e-1,
        -2.4243975137717531e0,
        -1.2683166175130545e-1,
        -2.7061760524003473e0,
        -5.6840448870258964e-2,
        -9.0303877477201033e-1,
    );
    assert_generating_joints_recovered("articulated-fts", &q);
}

/// A case the 10⁶-pose sweep found (`scripts/sweep --manipulator articulated-fts --seed
/// 7067750102194667262`, sample 339): |det J| = 2.5e-2, the generating root 2e-15 in `c` from
/// its elbow fold, where the fold polish reaches |g| = 1.5e-9 only (it kept roots below 1e-9).
#[test]
fn a_root_on_its_elbow_fold_to_rounding_is_recovered() {
    #[allow(clippy::excessive_precision)]
    let q = Joints::new(
        -2.6058926304147776e0,
        2.5336824211025810e-1,
        -1.2725961020372578e-1,
        2.9214347906542057e0,
        8.5116879327047879e-1,
        -6.1361553965554760e-2,
    );
    assert_generating_joints_recovered("articulated-fts", &q);
}

/// A sweep case: the pose of `q` on the shipped manipulator `name` (|det J| > 1e-3) must have
/// its generating joints among the converged solutions at eps 1e-10.
fn assert_generating_joints_recovered(name: &str, q: &Joints) {
    let shipped = sampling::shipped().into_iter().find(|s| s.name == name).unwrap();
    let m = shipped.manipulator;
    let s = sampling::shipped_solver(m, TIGHT_EPS).unwrap();
    assert!(jacobian_det(&m, q).abs() > 1e-3);
    let out = solve(&s, &m.forward(q), Method::PositionOrientationIteration);
    assert!(
        out.iter().any(|x| x.converged() && sampling::within(&m, &x.joints, q, 1e-6)),
        "generating joints not among {:?}",
        out.iter().map(|x| (x.number, x.status, x.cpe_m, x.joints)).collect::<Vec<_>>()
    );
}
