//! `dujd solve` and `dujd fk`: JSON lines in, JSON lines out, for checking trajectories
//! offline and for tests and clients that need the kinematics without the daemon.
//!
//! `solve` input: `{"position":[x,y,z], "rotation":[[..],[..],[..]]}` or
//! `{"position":[x,y,z], "quaternion":[qx,qy,qz,qw]}`, optional `"method"`
//! (`"closed-form" | "zero-offset" | "poi"`, default `poi`), `"eps"`, `"max_iterations"`.
//! Output per line: `{"reachable": bool, "solutions": [...]}`; a bad line gets
//! `{"error": "..."}` and the tool goes on.
//!
//! `fk` input: `{"joints":[q1..q6]}` (rad / m); output `{"position":[..], "rotation":[[..]],
//! "quaternion":[x,y,z,w], "det": f}`.

use std::io::{BufRead, Write};

use kinematics::{jacobian_det, Joints, Method, Pose, Solutions, Solver};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use serde_json::{json, Value};

/// A rotation matrix given by the user may deviate from orthonormal by at most this (the
/// paper's printed Eq. 16 deviates by 5.8e-4).
const MAX_ORTHONORMALITY_ERROR: f64 = 0.05;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SolveRequest {
    position: [f64; 3],
    rotation: Option<[[f64; 3]; 3]>,
    quaternion: Option<[f64; 4]>,
    method: Option<String>,
    eps: Option<f64>,
    max_iterations: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FkRequest {
    joints: [f64; 6],
}

fn finite(name: &str, values: &[f64]) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(format!("{name}[{i}] is not a finite number")),
        None => Ok(()),
    }
}

/// Parses a pose from `position` and `rotation` or `quaternion`, checking it.
pub fn parse_pose(
    position: [f64; 3],
    rotation: Option<[[f64; 3]; 3]>,
    quaternion: Option<[f64; 4]>,
) -> Result<Pose, String> {
    finite("position", &position)?;
    match (rotation, quaternion) {
        (Some(r), None) => {
            let flat: Vec<f64> = r.iter().flatten().copied().collect();
            finite("rotation", &flat)?;
            let m = Matrix3::from_row_slice(&flat);
            let pose = Pose::new(m, Vector3::from(position));
            let err = pose.orthonormality_error();
            if err > MAX_ORTHONORMALITY_ERROR {
                return Err(format!(
                    "rotation is not a rotation matrix: max |R^T R - I| = {err:.3} (> {MAX_ORTHONORMALITY_ERROR})"
                ));
            }
            if m.determinant() <= 0.0 {
                return Err("rotation has a non-positive determinant (a reflection)".into());
            }
            Ok(pose)
        }
        (None, Some(q)) => {
            finite("quaternion", &q)?;
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-3 {
                return Err(format!("quaternion norm is {norm} (must be 1 within 1e-3)"));
            }
            Ok(Pose::from_quaternion(position, q))
        }
        (Some(_), Some(_)) => Err("give either \"rotation\" or \"quaternion\", not both".into()),
        (None, None) => Err("missing \"rotation\" or \"quaternion\"".into()),
    }
}

fn solve_line(solver: &Solver, line: &str, out: &mut Solutions) -> Result<Value, String> {
    let req: SolveRequest = serde_json::from_str(line).map_err(|e| format!("bad request: {e}"))?;
    let target = parse_pose(req.position, req.rotation, req.quaternion)?;
    let method = match req.method.as_deref() {
        None => Method::PositionOrientationIteration,
        Some(m) => Method::parse(m)
            .ok_or_else(|| format!("unknown method {m:?} (closed-form, zero-offset or poi)"))?,
    };
    let mut options = *solver.options();
    if let Some(eps) = req.eps {
        options.eps = eps;
    }
    if let Some(n) = req.max_iterations {
        options.max_iterations = n;
    }
    let custom;
    let solver = if options != *solver.options() {
        custom = solver.with_options(options).map_err(|e| e.to_string())?;
        &custom
    } else {
        solver
    };
    if !solver.supports(method) {
        return Err(format!(
            "method {} has no solution for the {} arm (only cartesian and cylindrical-2)",
            method.as_str(),
            solver.manipulator().arm().kind().as_str()
        ));
    }
    solver.solve(&target, method, out);
    let m = solver.manipulator();
    let solutions: Vec<Value> = out
        .iter()
        .map(|s| {
            json!({
                "branch": s.number,
                "arm_branch": s.branch.arm + 1,
                "wrist_solution": s.branch.wrist.index() + 1,
                "joints": s.joints.as_slice(),
                "cpe_m": s.cpe_m,
                "orientation_error": s.orientation_error,
                "iterations": s.iterations,
                "newton_iterations": s.newton_iterations,
                "converged": s.converged(),
                "status": s.status.as_str(),
                "det": jacobian_det(m, &s.joints),
                "cpe_history_m": s.history.as_slice(),
            })
        })
        .collect();
    Ok(json!({"reachable": out.reachable(), "solutions": solutions}))
}

fn fk_line(solver: &Solver, line: &str) -> Result<Value, String> {
    let req: FkRequest = serde_json::from_str(line).map_err(|e| format!("bad request: {e}"))?;
    finite("joints", &req.joints)?;
    let q = Joints::from(req.joints);
    let m = solver.manipulator();
    let pose = m.forward(&q);
    let r = pose.rotation;
    Ok(json!({
        "position": pose.position.as_slice(),
        "rotation": [[r[(0,0)], r[(0,1)], r[(0,2)]], [r[(1,0)], r[(1,1)], r[(1,2)]], [r[(2,0)], r[(2,1)], r[(2,2)]]],
        "quaternion": pose.quaternion_xyzw(),
        "det": jacobian_det(m, &q),
    }))
}

/// Which tool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tool {
    /// Pose → joints.
    Solve,
    /// Joints → pose.
    Fk,
}

/// Runs a tool over every line of `input`; returns (lines, errors).
pub fn run(
    tool: Tool,
    solver: &Solver,
    input: impl BufRead,
    mut output: impl Write,
) -> std::io::Result<(u64, u64)> {
    let mut out = Solutions::default();
    let (mut lines, mut errors) = (0, 0);
    for (n, line) in input.lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        lines += 1;
        let result = match tool {
            Tool::Solve => solve_line(solver, &line, &mut out),
            Tool::Fk => fk_line(solver, &line),
        };
        let value = result.unwrap_or_else(|e| {
            errors += 1;
            json!({"error": format!("line {}: {e}", n + 1)})
        });
        writeln!(output, "{value}")?;
    }
    output.flush()?;
    Ok((lines, errors))
}
