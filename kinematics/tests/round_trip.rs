//! FK → IK round trips over random joints within the limits, for every arm.
//!
//! For each sample: every solution marked converged reproduces the pose (FK error below eps),
//! and, where `|det J| > 1e-3`, the generating joints are among the returned solutions (within
//! 1e-6 rad / 1e-6 m at a tight eps). The articulated arm is included: there the paper's own
//! iteration loses about one pose in five (measured below), the solver none.

mod common;

use common::{joint_error, solve, solver};
use kinematics::{jacobian_det, paper, ArmKind, Joints, Manipulator, Method, Solver};
use proptest::prelude::*;
use std::f64::consts::PI;

const TIGHT_EPS: f64 = 1e-10;
const WRIST_LIMIT: f64 = std::f64::consts::FRAC_PI_4; // θ5, θ6 within ±45°

fn check_round_trip(
    m: &Manipulator,
    s: &Solver,
    q: &Joints,
    must_recover: bool,
) -> Result<(), TestCaseError> {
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
    if must_recover && jacobian_det(m, q).abs() > 1e-3 {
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

/// Arm joints in a range where each arm's inverse is unique per branch (r > 0).
fn arm_joints(kind: ArmKind) -> BoxedStrategy<[f64; 3]> {
    match kind {
        ArmKind::Cartesian => [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64].prop_map(|a| a).boxed(),
        ArmKind::CylindricalI | ArmKind::CylindricalII => {
            [-0.5..1.0f64, -PI..PI, 0.2..1.0f64].prop_map(|a| a).boxed()
        }
        ArmKind::Spherical => [-PI..PI, -PI..PI, 0.2..1.0f64].prop_map(|a| a).boxed(),
        ArmKind::Articulated => [-PI..PI, -PI..PI, -PI..PI].prop_map(|a| a).boxed(),
    }
}

fn joints(kind: ArmKind) -> impl Strategy<Value = Joints> {
    (arm_joints(kind), -PI..PI, -WRIST_LIMIT..WRIST_LIMIT, -WRIST_LIMIT..WRIST_LIMIT)
        .prop_map(|(a, t4, t5, t6)| Joints::new(a[0], a[1], a[2], t4, t5, t6))
}

macro_rules! round_trip_test {
    ($name:ident, $kind:expr, $manipulator:expr, $must_recover:expr) => {
        proptest! {
            #![proptest_config(ProptestConfig {
                cases: 512,
                // Fixed: CI runs the same samples every time (the sweep below measures rates).
                rng_seed: proptest::test_runner::RngSeed::Fixed(0x0dd_5eed),
                ..ProptestConfig::default()
            })]
            #[test]
            fn $name(q in joints($kind)) {
                let m = $manipulator;
                let s = solver(m, TIGHT_EPS, 10, 20);
                check_round_trip(&m, &s, &q, $must_recover)?;
            }
        }
    };
}

round_trip_test!(
    cartesian_round_trip_recovers_the_generating_joints,
    ArmKind::Cartesian,
    paper::manipulator(ArmKind::Cartesian),
    true
);
round_trip_test!(
    cylindrical_i_round_trip_recovers_the_generating_joints,
    ArmKind::CylindricalI,
    paper::manipulator(ArmKind::CylindricalI),
    true
);
round_trip_test!(
    cylindrical_ii_round_trip_recovers_the_generating_joints,
    ArmKind::CylindricalII,
    paper::manipulator(ArmKind::CylindricalII),
    true
);
round_trip_test!(
    spherical_round_trip_recovers_the_generating_joints,
    ArmKind::Spherical,
    paper::manipulator(ArmKind::Spherical),
    true
);
// The articulated arm too (the sweep below measures the rate on many more poses).
round_trip_test!(
    articulated_round_trip_recovers_the_generating_joints,
    ArmKind::Articulated,
    paper::manipulator(ArmKind::Articulated),
    true
);
round_trip_test!(
    articulated_l4_zero_round_trip_recovers_the_generating_joints,
    ArmKind::Articulated,
    paper::articulated_l4_zero(),
    true
);

/// A deterministic sweep that measures what the fallback buys on the articulated arm: the
/// paper's iteration alone (no Newton) against the full solver, on the same poses.
#[test]
fn articulated_sweep_solver_loses_far_fewer_poses_than_the_paper_iteration() {
    let m = paper::manipulator(ArmKind::Articulated);
    let paper_only = solver(m, TIGHT_EPS, 16, 0);
    let full = solver(m, TIGHT_EPS, 16, 20);
    let mut rng = SplitMix(0x5eed);
    let (mut samples, mut paper_lost, mut full_lost) = (0, 0, 0);
    let wanted: usize = std::env::var("SWEEP_SAMPLES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000);
    while samples < wanted {
        let q = Joints::new(
            rng.uniform(-PI, PI),
            rng.uniform(-PI, PI),
            rng.uniform(-PI, PI),
            rng.uniform(-PI, PI),
            rng.uniform(-WRIST_LIMIT, WRIST_LIMIT),
            rng.uniform(-WRIST_LIMIT, WRIST_LIMIT),
        );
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
    // Measured (eps 1e-10, joints within 1e-6): on these 2000 poses the paper's iteration loses
    // 121 and the solver none; on 60000 (SWEEP_SAMPLES=60000) 4018 and none.
    assert_eq!(full_lost, 0, "solver loses {full_lost} of {samples}");
    assert!(paper_lost > 50, "the paper's iteration was expected to lose poses: {paper_lost}");
}

/// SplitMix64: a tiny deterministic generator for the sweep.
struct SplitMix(u64);

impl SplitMix {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}
