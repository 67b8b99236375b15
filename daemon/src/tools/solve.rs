//! `dujd solve` and `dujd fk`: JSON lines in, JSON lines out, for checking trajectories
//! offline and for tests and clients that need the kinematics without the daemon.
//!
//! Poses are the tool's in the world frame (`W_T T`), as pose commands are: with the config's
//! `[tool]` and `[base]` (the identity without them: the hand {H} in the base {B}). So `fk` of a
//! setpoint's joints is where the daemon put the commanded point, and `solve` of a command gives
//! the joints the daemon would.
//!
//! `solve` input: `{"position":[x,y,z], "rotation":[[..],[..],[..]]}` or
//! `{"position":[x,y,z], "quaternion":[qx,qy,qz,qw]}`, optional `"method"`
//! (`"closed-form" | "zero-offset" | "poi"`, default `poi`), `"eps"`, `"max_iterations"`.
//! Output per line: `{"reachable": bool, "solutions": [...]}`; a bad line gets
//! `{"error": "..."}` and the tool goes on.
//!
//! `fk` input: `{"joints":[q1..q6]}` (rad / m); output `{"position":[..], "rotation":[[..]],
//! "quaternion":[x,y,z,w], "det": f}`.

use std::io::{BufRead, Read, Write};

use kinematics::{jacobian_det, Frames, Joints, Method, Pose, Solutions, Solver};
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

/// How far from 1 a quaternion's norm may be (the daemon's default `loop.quaternion-tolerance`).
const QUATERNION_TOLERANCE: f64 = 1e-3;

/// Parses a pose from `position` and `rotation` or `quaternion`, checking it: finite, within
/// ±1000 m (as trajectory files), a rotation or a unit quaternion.
pub fn parse_pose(
    position: [f64; 3],
    rotation: Option<[[f64; 3]; 3]>,
    quaternion: Option<[f64; 4]>,
) -> Result<Pose, String> {
    finite("position", &position)?;
    if let Some(i) = position.iter().position(|v| v.abs() > dujd_settings::trajectory::MAX_POSITION_M) {
        return Err(format!(
            "position[{i}] = {:e} m is beyond {} m: no arm reaches it",
            position[i],
            dujd_settings::trajectory::MAX_POSITION_M
        ));
    }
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
            // The daemon's rule for commands (at its default tolerance).
            let unit = messages::unit_quaternion(q, QUATERNION_TOLERANCE).map_err(|_| {
                let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
                format!("quaternion norm is {norm} (must be 1 within {QUATERNION_TOLERANCE})")
            })?;
            Ok(Pose::from_quaternion(position, unit))
        }
        (Some(_), Some(_)) => Err("give either \"rotation\" or \"quaternion\", not both".into()),
        (None, None) => Err("missing \"rotation\" or \"quaternion\"".into()),
    }
}

fn solve_line(solver: &Solver, frames: &Frames, line: &str, out: &mut Solutions) -> Result<Value, String> {
    let req: SolveRequest = serde_json::from_str(line).map_err(|e| format!("bad request: {e}"))?;
    let target = frames.hand_from_world_tool(&parse_pose(req.position, req.rotation, req.quaternion)?);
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
                "search_evaluations": s.search_evaluations,
                "converged": s.converged(),
                "status": s.status.as_str(),
                "det": jacobian_det(m, &s.joints),
                "cpe_history_m": s.history.as_slice(),
            })
        })
        .collect();
    Ok(json!({"reachable": out.reachable(), "solutions": solutions}))
}

fn fk_line(solver: &Solver, frames: &Frames, line: &str) -> Result<Value, String> {
    let req: FkRequest = serde_json::from_str(line).map_err(|e| format!("bad request: {e}"))?;
    finite("joints", &req.joints)?;
    let q = Joints::from(req.joints);
    let m = solver.manipulator();
    let pose = frames.tool_in_world(&m.forward(&q));
    // Finite joints can still overflow (1e308 + 1e308 = inf): every number answered is checked,
    // and the first that is not finite is named.
    let not_finite = |field: &str| format!("{field} is not finite for these joints (too large?)");
    finite("position", pose.position.as_slice()).map_err(|_| not_finite("position"))?;
    let r = pose.rotation;
    finite("rotation", r.as_slice()).map_err(|_| not_finite("rotation"))?;
    let quaternion = pose.try_quaternion_xyzw().ok_or_else(|| not_finite("quaternion"))?;
    let det = jacobian_det(m, &q);
    if !det.is_finite() {
        return Err(not_finite("det"));
    }
    Ok(json!({
        "position": pose.position.as_slice(),
        "rotation": [[r[(0,0)], r[(0,1)], r[(0,2)]], [r[(1,0)], r[(1,1)], r[(1,2)]], [r[(2,0)], r[(2,1)], r[(2,2)]]],
        "quaternion": quaternion,
        "det": det,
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

/// The longest input line answered; a longer one gets an error and is skipped (so one hostile
/// line cannot take all the memory).
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Runs a tool over every line of `input`, poses in `frames`' world (module docs); returns
/// (lines, errors). A line that is not UTF-8, not JSON, too long, or whose answer would not be
/// finite gets `{"error": "line N: ..."}` and the next line is read as usual; a blank line is
/// skipped, unanswered.
pub fn run(
    tool: Tool,
    solver: &Solver,
    frames: &Frames,
    mut input: impl BufRead,
    mut output: impl Write,
) -> std::io::Result<(u64, u64)> {
    let mut out = Solutions::default();
    let (mut lines, mut errors) = (0, 0);
    let mut buf = Vec::new();
    for n in 1u64.. {
        buf.clear();
        let read = (&mut input).take(MAX_LINE_BYTES as u64 + 1).read_until(b'\n', &mut buf)?;
        if read == 0 {
            break;
        }
        let result = if buf.len() > MAX_LINE_BYTES && buf.last() != Some(&b'\n') {
            skip_to_end_of_line(&mut input)?;
            Err(format!("longer than {MAX_LINE_BYTES} bytes; skipped"))
        } else {
            match std::str::from_utf8(&buf) {
                Err(e) => Err(format!(
                    "not UTF-8 (invalid byte 0x{:02x} at byte {}); skipped",
                    buf[e.valid_up_to()],
                    e.valid_up_to() + 1
                )),
                Ok(line) if line.trim().is_empty() => continue,
                Ok(line) => match tool {
                    Tool::Solve => solve_line(solver, frames, line, &mut out),
                    Tool::Fk => fk_line(solver, frames, line),
                },
            }
        };
        lines += 1;
        let value = result.unwrap_or_else(|e| {
            errors += 1;
            json!({"error": format!("line {n}: {e}")})
        });
        writeln!(output, "{value}")?;
    }
    output.flush()?;
    Ok((lines, errors))
}

/// Consumes input up to and including the next newline (or the end).
fn skip_to_end_of_line(input: &mut impl BufRead) -> std::io::Result<()> {
    loop {
        let chunk = input.fill_buf()?;
        if chunk.is_empty() {
            return Ok(());
        }
        match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => {
                input.consume(i + 1);
                return Ok(());
            }
            None => {
                let len = chunk.len();
                input.consume(len);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dujd_settings::Config;
    use dujd_test_support::config_path;
    use nalgebra::Vector3;

    fn answers(tool: Tool, config: &Config, input: &str) -> Vec<Value> {
        let mut out = Vec::new();
        run(tool, &config.solver(), config.frames(), input.as_bytes(), &mut out).unwrap();
        String::from_utf8(out).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
    }

    fn vector(v: &Value) -> Vector3<f64> {
        Vector3::from_iterator(v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
    }

    /// The cell config with its mount moved and turned (the shipped one stands at the origin).
    fn cell_on_a_pedestal() -> Config {
        let path = config_path("articulated-fts-cell.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let block = "[base]\nposition = [0.0, 0.0, 0.0]\nrpy = [0.0, 0.0, 0.0]";
        assert!(text.contains(block), "the cell config changed: adapt this test");
        let moved = text.replace(block, "[base]\nposition = [0.1, -0.2, 0.3]\nrpy = [10.0, -20.0, 90.0]");
        Config::parse(&moved, &path).unwrap()
    }

    #[test]
    fn fk_answers_the_tools_pose_in_the_world_and_solve_takes_one_as_a_command_gives_it() {
        for config in [Config::load(&config_path("articulated-fts-cell.toml")).unwrap(), cell_on_a_pedestal()]
        {
            let home = config.control_loop().home;
            let m = config.manipulator();
            let line = format!("{{\"joints\":{:?}}}\n", home.as_slice());
            let fk = &answers(Tool::Fk, &config, &line)[0];
            let expected = config.frames().tool_in_world(&m.forward(&home));
            let position = vector(&fk["position"]);
            assert!((position - expected.position).norm() < 1e-12, "{fk} vs {expected:?}");
            // Not the hand in the base: the tool is 0.1 m out along the hand's y axis.
            assert!((position - m.forward(&home).position).norm() > 0.05, "{fk}");
            let request =
                format!("{{\"position\":{},\"quaternion\":{}}}\n", fk["position"], fk["quaternion"]);
            let solved = &answers(Tool::Solve, &config, &request)[0];
            assert_eq!(solved["reachable"], true, "{solved}");
            let nearest = solved["solutions"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| {
                    let q = s["joints"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap());
                    q.zip(home.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(nearest < 1e-6, "no solution at home (nearest {nearest} off): {solved}");
        }
    }

    #[test]
    fn a_blank_line_is_skipped_unanswered_and_the_next_is_answered() {
        let config = Config::load(&config_path("articulated-fts.toml")).unwrap();
        let got = answers(Tool::Fk, &config, "\n   \n{\"joints\":[0,0,0,0,0,0]}\n");
        assert_eq!(got.len(), 1, "{got:?}");
        assert!(got[0].get("position").is_some(), "{got:?}");
    }
}
