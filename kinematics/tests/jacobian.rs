//! The Jacobian of Eq. 23 against finite differences of FK, Eq. 24, the spec's corrected
//! determinants, the cylindrical no-singularity sweep, and the closed-form FK against DH chains.

use kinematics::jacobian::{closed_form_det, jacobian, numeric_jacobian};
use kinematics::{dh::DhChain, paper, ArmKind, Joints, Manipulator};

fn sample_joints(kind: ArmKind, k: usize) -> Joints {
    // A deterministic spread of configurations (no RNG needed).
    let t = k as f64;
    let a = |i: f64| ((t * 1.618 + i * 2.414).sin() * 2.9).clamp(-3.0, 3.0);
    let w = |i: f64| (t * 0.7 + i).sin() * 1.2;
    let mut q = Joints::new(a(0.0), a(1.0), a(2.0), a(3.0), w(4.0), w(5.0));
    for i in 0..3 {
        if kind.is_prismatic(i) {
            q[i] = 0.3 + 0.5 * (t * 0.37 + i as f64).sin().abs();
        }
    }
    q
}

fn all() -> Vec<(ArmKind, Manipulator)> {
    let mut v: Vec<_> = paper::KINDS.iter().map(|&k| (k, paper::manipulator(k))).collect();
    v.push((ArmKind::Articulated, paper::articulated_l4_zero()));
    v
}

#[test]
fn closed_form_forward_kinematics_equals_the_dh_chain_for_every_arm() {
    for (kind, m) in all() {
        let chain = DhChain::new(m.arm(), m.wrist().offset);
        for k in 0..200 {
            let q = sample_joints(kind, k);
            let a = m.forward(&q);
            let b = chain.forward(&q);
            assert!((a.position - b.position).norm() < 1e-13, "{kind:?} {q:?}");
            assert!((a.rotation - b.rotation).norm() < 1e-13, "{kind:?} {q:?}");
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_of_forward_kinematics() {
    for (kind, m) in all() {
        for k in 0..200 {
            let q = sample_joints(kind, k);
            let analytic = jacobian(&m, &q);
            let numeric = numeric_jacobian(&m, &q, 1e-6);
            let err = (analytic - numeric).amax();
            assert!(err < 1e-8, "{kind:?} {q:?}: max error {err}");
        }
    }
}

#[test]
fn cartesian_determinant_is_eq_24() {
    let m = paper::manipulator(ArmKind::Cartesian);
    for k in 0..200 {
        let q = sample_joints(ArmKind::Cartesian, k);
        let det = jacobian(&m, &q).determinant();
        let eq24 = 4.0 * q[4].cos() * q[5].cos().powi(2);
        assert!((det - eq24).abs() < 1e-12, "{det} vs {eq24}");
    }
}

#[test]
fn determinants_match_the_corrected_closed_forms_and_the_numeric_jacobian() {
    for kind in [ArmKind::Cartesian, ArmKind::CylindricalI, ArmKind::CylindricalII, ArmKind::Spherical] {
        let m = paper::manipulator(kind);
        for k in 0..200 {
            let q = sample_joints(kind, k);
            let det = jacobian(&m, &q).determinant();
            let numeric = numeric_jacobian(&m, &q, 1e-6).determinant();
            let oracle = closed_form_det(&m, &q).unwrap();
            assert!((det - oracle).abs() < 1e-10 * (1.0 + oracle.abs()), "{kind:?}: {det} vs {oracle}");
            assert!(
                (numeric - oracle).abs() < 1e-6 * (1.0 + oracle.abs()),
                "{kind:?}: {numeric} vs {oracle}"
            );
        }
    }
}

#[test]
fn determinant_with_zero_offset_is_the_arm_determinant_times_4_c5_c6_squared() {
    use kinematics::{JointLimits, Wrist};
    for kind in [ArmKind::CylindricalI, ArmKind::CylindricalII, ArmKind::Spherical] {
        let m = paper::manipulator(kind);
        let m0 = Manipulator::new(*m.arm(), Wrist::new(0.0), JointLimits::paper()).unwrap();
        for k in 0..50 {
            let q = sample_joints(kind, k);
            let wrist = 4.0 * q[4].cos() * q[5].cos().powi(2);
            let arm = match kind {
                ArmKind::Spherical => q[2] * q[2] * q[1].cos(),
                _ => -q[2],
            };
            let det = jacobian(&m0, &q).determinant();
            assert!((det - arm * wrist).abs() < 1e-10, "{kind:?}: {det} vs {}", arm * wrist);
        }
    }
}

/// Section 7.2: θ over a revolution, θ5, θ6 over ±50° in 1° steps, any θ4: no determinant below
/// 0.2; the minimum is about 0.70 (cylindrical I, r = 0.646) and 0.73 (cylindrical II, r = 0.691).
#[test]
fn cylindrical_arms_have_no_coupled_singularity_within_50_degrees() {
    for (kind, r, expected_min) in
        [(ArmKind::CylindricalI, 0.646, 0.70), (ArmKind::CylindricalII, 0.691, 0.73)]
    {
        let m = paper::manipulator(kind);
        let mut min = f64::INFINITY;
        for theta_deg in (0..360).step_by(30) {
            for theta4_deg in (-180..180).step_by(15) {
                for t5 in -50..=50 {
                    for t6 in -50..=50 {
                        let q = Joints::new(
                            0.5,
                            (theta_deg as f64).to_radians(),
                            r,
                            (theta4_deg as f64).to_radians(),
                            (t5 as f64).to_radians(),
                            (t6 as f64).to_radians(),
                        );
                        min = min.min(jacobian(&m, &q).determinant().abs());
                    }
                }
            }
        }
        assert!(min > 0.2, "{kind:?}: min |det| {min}");
        assert!((min - expected_min).abs() < 0.02, "{kind:?}: min |det| {min}, spec about {expected_min}");
    }
}

#[test]
fn articulated_arm_is_singular_within_a_few_degrees_of_the_straight_elbow() {
    let m = paper::manipulator(ArmKind::Articulated);
    // θ3 = −atan(L4 / L3) puts the elbow straight; the wrist offset moves the singularity a little.
    let straight = -(0.075f64 / 0.555).atan();
    let det_at = |t3: f64| jacobian(&m, &Joints::new(0.3, 0.8, t3, 0.2, 0.3, -0.2)).determinant();
    let away = det_at(straight + 0.5).abs();
    let (mut min, mut sign_changes, mut prev) = (f64::INFINITY, 0, det_at(straight - 0.09));
    for k in -900..=900 {
        let d = det_at(straight + (k as f64 * 0.01).to_radians());
        min = min.min(d.abs());
        if d.signum() != prev.signum() {
            sign_changes += 1;
        }
        prev = d;
    }
    assert!(sign_changes >= 1, "det J changes sign near the straight elbow");
    assert!(min < 1e-3 * away, "min |det| {min} vs {away} away from it");
}

#[test]
fn the_condition_number_is_the_ratio_of_the_extreme_singular_values_and_infinite_when_singular() {
    use kinematics::{condition_number, SingularityMeasure};
    for (kind, m) in all() {
        for k in 0..100 {
            let j = jacobian(&m, &sample_joints(kind, k));
            // The singular values are the square roots of the eigenvalues of JᵀJ.
            let e = (j.transpose() * j).symmetric_eigenvalues();
            let reference = (e.max() / e.min()).sqrt();
            let kappa = condition_number(&j);
            if reference.is_finite() && reference < 1e6 {
                assert!(
                    (kappa - reference).abs() <= 1e-6 * reference,
                    "{kind:?} {k}: {kappa} vs {reference}"
                );
            }
            assert!(kappa >= 1.0);
            assert_eq!(SingularityMeasure::DetJ.of(&j), j.determinant().abs());
        }
    }
    // The Cartesian arm at θ5 = 90°: det J = 4 c5 c6² = 0, so κ = ∞ (or astronomically large).
    let m = paper::manipulator(ArmKind::Cartesian);
    let j = jacobian(&m, &Joints::new(0.1, 0.2, 0.3, 0.4, std::f64::consts::FRAC_PI_2, 0.1));
    assert!(condition_number(&j) > 1e12, "{}", condition_number(&j));
    let mut nan = j;
    nan[(2, 3)] = f64::NAN;
    assert_eq!(condition_number(&nan), f64::INFINITY);
}

#[test]
fn the_singularity_margin_runs_from_0_at_the_halt_value_to_1_at_the_slowdown_value_for_both_measures() {
    use kinematics::SingularityMeasure::{ConditionNumber, DetJ};
    assert_eq!(DetJ.margin(0.02, 0.02, 0.004), 1.0);
    assert_eq!(DetJ.margin(0.004, 0.02, 0.004), 0.0);
    assert!((DetJ.margin(0.012, 0.02, 0.004) - 0.5).abs() < 1e-15);
    assert_eq!(DetJ.margin(f64::NAN, 0.02, 0.004), 0.0);
    assert_eq!(ConditionNumber.margin(17.0, 17.0, 30.0), 1.0);
    assert_eq!(ConditionNumber.margin(31.0, 17.0, 30.0), 0.0);
    assert!((ConditionNumber.margin(23.5, 17.0, 30.0) - 0.5).abs() < 1e-15);
    assert_eq!(ConditionNumber.margin(f64::INFINITY, 17.0, 30.0), 0.0);
    assert!(DetJ.worse(0.1, 0.09) && !DetJ.worse(0.1, 0.11));
    assert!(ConditionNumber.worse(20.0, 21.0) && !ConditionNumber.worse(20.0, 19.0));
}
