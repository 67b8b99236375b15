//! Every table of the paper's Section 5, Fig. 5 and Section 6, as the spec states them.
//!
//! Tolerances (spec): ±0.25° on angles, ±0.001 m on lengths, ±0.01 mm on CPE, N exact. The
//! command is the Eq. 16 matrix as printed (not orthonormal), ε = 1 mm.

mod common;

use common::{solve, solver};
use kinematics::{paper, ArmKind, Method, Pose, Solution};

/// A row: three arm values (m or deg as the arm's joints are), three wrist angles (deg), CPE
/// (mm) and N (None where the table has no N).
struct Row([f64; 6], f64, Option<u32>);

fn check(kind: ArmKind, method: Method, rows: &[Row]) {
    let m = paper::manipulator(kind);
    let s = solver(m, 1e-3, 10, false);
    let out = solve(&s, &Pose::paper_eq16(), method);
    assert_eq!(out.len(), rows.len(), "{kind:?} {method:?}: number of solutions");
    for (i, (sol, row)) in out.iter().zip(rows).enumerate() {
        check_row(kind, method, i, sol, row, &m);
    }
}

fn check_row(
    kind: ArmKind,
    method: Method,
    i: usize,
    sol: &Solution,
    row: &Row,
    m: &kinematics::Manipulator,
) {
    let what = format!("{kind:?} {method:?} row {}", i + 1);
    for j in 0..6 {
        if m.is_prismatic(j) {
            let err = (sol.joints[j] - row.0[j]).abs();
            assert!(err <= 0.001, "{what}: joint {} = {:.4} m, paper {:.3}", j + 1, sol.joints[j], row.0[j]);
        } else {
            let err = kinematics::angle_distance(sol.joints[j], row.0[j].to_radians()).to_degrees();
            assert!(
                err <= 0.25,
                "{what}: joint {} = {:.2}°, paper {:.2}°",
                j + 1,
                sol.joints[j].to_degrees(),
                row.0[j]
            );
        }
    }
    let cpe_mm = sol.cpe_m * 1e3;
    assert!((cpe_mm - row.1).abs() <= 0.01, "{what}: CPE {cpe_mm:.4} mm, paper {} mm", row.1);
    if let Some(n) = row.2 {
        assert_eq!(sol.iterations, n, "{what}: N");
        assert!(sol.converged(), "{what}: {:?}", sol.status);
    }
}

#[test]
fn cartesian_closed_form_matches_section_5_1() {
    check(
        ArmKind::Cartesian,
        Method::ClosedForm,
        &[Row([0.632, 0.278, 0.587, -88.5, 68.4, -34.0], 0.0, None)],
    );
}

#[test]
fn cylindrical_ii_closed_form_matches_section_5_1_with_the_printed_matrix_cpe() {
    let m = paper::manipulator(ArmKind::CylindricalII);
    let out = solve(&solver(m, 1e-3, 10, false), &Pose::paper_eq16(), Method::ClosedForm);
    let sol = &out.as_slice()[0];
    // The printed matrix is not a rotation: the closed form's CPE is 0.07–0.1 mm, not 0.
    let cpe_mm = sol.cpe_m * 1e3;
    assert!((0.07..=0.1).contains(&cpe_mm), "CPE {cpe_mm} mm");
    check_row(
        ArmKind::CylindricalII,
        Method::ClosedForm,
        0,
        sol,
        &Row([0.587, 23.7, 0.691, -112.2, 68.4, -34.0], cpe_mm, None),
        &m,
    );
}

#[test]
fn closed_forms_are_exact_for_an_orthonormal_command() {
    for kind in [ArmKind::Cartesian, ArmKind::CylindricalII] {
        let m = paper::manipulator(kind);
        let q = kinematics::Joints::new(0.6, 0.4, 0.7, -1.2, 0.5, -0.3);
        let target = m.forward(&q);
        let out = solve(&solver(m, 1e-9, 10, false), &target, Method::ClosedForm);
        let sol = &out.as_slice()[0];
        assert!(sol.cpe_m < 1e-12, "{kind:?}: {}", sol.cpe_m);
        assert!(sol.converged());
    }
}

#[test]
fn closed_form_is_refused_for_arms_that_have_none() {
    for kind in [ArmKind::CylindricalI, ArmKind::Spherical, ArmKind::Articulated] {
        let s = solver(paper::manipulator(kind), 1e-3, 10, false);
        assert!(!s.supports(Method::ClosedForm));
        assert!(solve(&s, &Pose::paper_eq16(), Method::ClosedForm).is_empty());
    }
}

#[test]
fn cylindrical_i_zero_offset_and_poi_match_sections_5_2_and_5_3() {
    check(
        ArmKind::CylindricalI,
        Method::ZeroOffset,
        &[Row([0.600, 26.6, 0.671, -46.3, 15.2, 51.6], 41.0, None)],
    );
    check(
        ArmKind::CylindricalI,
        Method::PositionOrientationIteration,
        &[Row([0.628, 25.0, 0.646, -48.1, 13.7, 52.4], 0.84, Some(2))],
    );
}

#[test]
fn spherical_zero_offset_and_poi_match_sections_5_2_and_5_3() {
    check(
        ArmKind::Spherical,
        Method::ZeroOffset,
        &[
            Row([26.6, 41.8, 0.900, 4.7, 61.7, 42.2], 41.0, None),
            Row([206.6, 138.2, 0.900, 184.7, 61.7, 42.2], 41.0, None),
        ],
    );
    // θ5: the paper prints 63.2 for 63.26 (spec).
    check(
        ArmKind::Spherical,
        Method::PositionOrientationIteration,
        &[
            Row([23.9, 43.4, 0.886, 6.5, 63.26, 42.6], 0.89, Some(2)),
            Row([203.9, 136.6, 0.886, 186.5, 63.26, 42.6], 0.89, Some(2)),
        ],
    );
}

#[test]
fn articulated_zero_offset_matches_section_5_2() {
    check(
        ArmKind::Articulated,
        Method::ZeroOffset,
        &[
            Row([26.6, 102.0, -104.4, 132.1, 13.2, 51.0], 41.0, None),
            Row([26.6, 5.4, 89.0, -13.8, 65.2, -39.4], 41.0, None),
            Row([206.6, 161.2, -37.5, 41.5, 71.5, 24.2], 41.0, None),
            Row([206.6, 131.4, 22.1, -20.7, 44.9, 51.7], 41.0, None),
        ],
    );
}

#[test]
fn articulated_poi_matches_section_5_3_in_three_iterations() {
    check(
        ArmKind::Articulated,
        Method::PositionOrientationIteration,
        &[
            Row([25.1, 104.2, -103.2, 132.8, 14.7, 52.6], 0.02, Some(3)),
            Row([23.8, 3.7, 88.5, -16.5, 66.8, -36.8], 0.19, Some(3)),
            Row([203.3, 163.8, -43.2, 52.5, 73.5, 20.2], 0.36, Some(3)),
            Row([204.6, 127.3, 27.1, -23.8, 43.0, 53.6], 0.09, Some(3)),
        ],
    );
}

#[test]
fn zero_offset_cpe_equals_the_wrist_offset_for_every_arm() {
    for kind in paper::KINDS {
        let out = solve(
            &solver(paper::manipulator(kind), 1e-3, 10, false),
            &Pose::paper_eq16(),
            Method::ZeroOffset,
        );
        for sol in out.iter() {
            assert!((sol.cpe_m - paper::WRIST_OFFSET).abs() < 1e-9, "{kind:?}: {}", sol.cpe_m);
        }
    }
}

/// Fig. 5: CPE (mm) after each iteration, within 3 % (or 2e-4 mm).
#[test]
fn fig5_convergence_is_about_an_order_of_magnitude_per_iteration() {
    let cases: [(ArmKind, &[f64]); 3] = [
        (ArmKind::CylindricalI, &[41.0, 0.838, 0.0367, 0.0016]),
        (ArmKind::Spherical, &[41.0, 0.889, 0.0066]),
        (ArmKind::Articulated, &[41.0, 1.359, 0.0224, 6e-4]),
    ];
    for (kind, expected) in cases {
        let s = solver(paper::manipulator(kind), 1e-12, expected.len() as u32, false);
        let out = solve(&s, &Pose::paper_eq16(), Method::PositionOrientationIteration);
        let history = out.as_slice()[0].history.as_slice();
        assert!(history.len() >= expected.len(), "{kind:?}: {history:?}");
        for (k, (&got_m, &want_mm)) in history.iter().zip(expected).enumerate() {
            let got = got_m * 1e3;
            assert!(
                (got - want_mm).abs() <= (0.03 * want_mm).max(2e-4),
                "{kind:?} iteration {}: {got:.5} mm, Fig. 5 {want_mm} mm",
                k + 1
            );
        }
    }
}

#[test]
fn fig5_text_claim_fails_for_articulated_branches_two_and_three() {
    // "All below 0.1 mm after three iterations" is false for branches 2 and 3 (spec).
    let s = solver(paper::manipulator(ArmKind::Articulated), 1e-12, 3, false);
    let out = solve(&s, &Pose::paper_eq16(), Method::PositionOrientationIteration);
    let third: Vec<f64> = out.iter().map(|s| s.history.as_slice()[2] * 1e3).collect();
    assert!(third[0] < 0.1 && third[3] < 0.1, "{third:?}");
    assert!(third[1] > 0.1 && third[2] > 0.1, "{third:?}");
}

/// Section 6 / Fig. 4: the modified zero offset with L3 + L/2 and L3 + L along Eq. 17.
#[test]
fn modified_zero_offset_helps_at_short_reach_and_hurts_at_long_reach() {
    let m = paper::manipulator(ArmKind::Articulated);
    let mean_cpe = |shift: f64, s_reach: f64| {
        let solver = kinematics::Solver::new(
            m,
            kinematics::SolverOptions { zero_offset_shift: shift, ..Default::default() },
        )
        .unwrap();
        let out = solve(&solver, &Pose::paper_eq17(s_reach), Method::ZeroOffset);
        let cpes: Vec<f64> = out
            .iter()
            .filter(|s| s.status != kinematics::SolutionStatus::OutOfReach)
            .map(|s| s.cpe_m)
            .collect();
        assert!(!cpes.is_empty());
        cpes.iter().sum::<f64>() / cpes.len() as f64 * 1e3
    };
    let l = paper::WRIST_OFFSET;
    for s_reach in [0.3, 0.6, 0.9, 1.2] {
        assert!((mean_cpe(0.0, s_reach) - 41.0).abs() < 1e-6);
    }
    for s_reach in [0.3, 0.6, 0.9] {
        let half = mean_cpe(l / 2.0, s_reach);
        assert!(half < 41.0, "S = {s_reach}: +L/2 gives {half:.1} mm");
    }
    let full_long = mean_cpe(l, 1.2);
    assert!(full_long > 41.0, "S = 1.2: +L gives {full_long:.1} mm");
}
