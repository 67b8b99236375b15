//! `dujd make-trajectory`: generates the shipped trajectory files (and more like them).
//!
//! Kinds:
//! * `eq17`: the paper's Eq. 17 reach sweep, S = 0.3 → 1.2 → 0.3 m along (0.667, 0.333, 0.667)
//!   at the Eq. 16 orientation (orthonormalised), for any arm;
//! * `tour`: a smooth pseudo-random tour of the arm's workspace: each joint a sum of sines
//!   (fixed seed), the wrist's θ5, θ6 saturated smoothly into ±40° (`0.7 tanh(θ / 0.7)`, not
//!   clamped: a clamp is a velocity kink, unbounded jerk, in the joint stream of a replay),
//!   poses by FK so every row is reachable, keeping |det J| above twice the configured
//!   threshold;
//! * `singular`: a straight-ish pass of the articulated arm's elbow toward straight and back,
//!   through the region where |det J| falls below the configured threshold (the damped mode).
//!
//! Rows are poses of the tool in the world frame, as pose commands are (the config's `[tool]`
//! and `[base]`: `tour` and `singular` put the tool where FK of their joints puts it). Every
//! row generated is checked with the configured solver; the tool fails if one is not solvable,
//! so a shipped file is known good.

use std::f64::consts::PI;

use anyhow::{bail, Context};
use kinematics::{jacobian_det, Joints, Method, Pose, Solutions};
use nalgebra::UnitQuaternion;

use dujd_settings::trajectory::{Trajectory, Waypoint};
use dujd_settings::Config;

/// The tour's bound on θ5 and θ6, rad (40°: well inside the wrist singularities at ±90°).
const WRIST_BOUND: f64 = 0.7;

/// The most rows one file may have: 2.8 hours at the default 10 ms step, about 80 MB of CSV.
pub const MAX_ROWS: usize = 1_000_000;

/// Which trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    /// The Eq. 17 reach sweep.
    Eq17,
    /// A smooth tour of the workspace.
    Tour,
    /// Through the articulated arm's near-singular region.
    Singular,
}

/// A row from a pose; an error when the pose is not finite (forward kinematics of an arm whose
/// joints overflow), so no NaN row is written.
fn waypoint(t_s: f64, pose: &Pose) -> anyhow::Result<Waypoint> {
    let q = pose.try_quaternion_xyzw();
    let (Some(q), true) = (q, pose.position.iter().all(|v| v.is_finite())) else {
        bail!("the pose at t = {t_s} s is not finite (position {:?})", pose.position.as_slice());
    };
    Ok(Waypoint {
        t_s,
        position: pose.position,
        orientation: UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2])),
    })
}

/// Generates the rows, checks each is solvable, and returns the CSV text.
pub fn make(config: &Config, kind: Kind, duration_s: f64, step_s: f64) -> anyhow::Result<String> {
    if !(duration_s.is_finite() && duration_s > 0.0 && step_s.is_finite() && step_s > 0.0) {
        bail!("--duration and --step must be positive numbers of seconds");
    }
    // Checked before the cast: 1e308 / 1e-300 is infinite, and `as usize` would saturate to a
    // capacity no machine has.
    let rows_wanted = (duration_s / step_s).round();
    if !(rows_wanted.is_finite() && rows_wanted <= MAX_ROWS as f64) {
        bail!(
            "--duration {duration_s} s / --step {step_s} s asks for {rows_wanted:e} rows; at most {MAX_ROWS} are made"
        );
    }
    let m = config.manipulator();
    let frames = config.frames();
    let n = rows_wanted as usize;
    let mut rows = Vec::with_capacity(n + 1);
    let comment;
    match kind {
        Kind::Eq17 => {
            let rotation = Pose::paper_eq16().try_quaternion_xyzw().context("the Eq. 16 rotation")?;
            for k in 0..=n {
                let t = k as f64 * step_s;
                // 0.3 → 1.2 → 0.3 m, smooth at the ends.
                let phase = 0.5 - 0.5 * (2.0 * PI * t / duration_s).cos();
                let s = 0.3 + 0.9 * phase;
                let p = Pose::paper_eq17(s).position;
                rows.push(waypoint(t, &Pose::from_quaternion(p.into(), rotation))?);
            }
            comment = format!(
                "The paper's Eq. 17 reach sweep, S = 0.3 -> 1.2 -> 0.3 m along (0.667, 0.333, 0.667),\nEq. 16 orientation (orthonormalised), for {} ({} s, a row every {} s).",
                config.name(), duration_s, step_s
            );
        }
        Kind::Tour => {
            let threshold = 2.0 * config.damping().det_threshold;
            let mut seed = 1u64;
            loop {
                rows.clear();
                let mut ok = true;
                let phases: Vec<f64> = (0..18)
                    .map(|i| ((seed * 7919 + i * 104_729) % 1000) as f64 / 1000.0 * 2.0 * PI)
                    .collect();
                for k in 0..=n {
                    let t = k as f64 * step_s;
                    let w = |i: usize, f: f64| (2.0 * PI * f * t / duration_s + phases[i]).sin();
                    let home = config.control_loop().home;
                    let mut q = Joints::zeros();
                    for j in 0..6 {
                        let amp = match j {
                            4 | 5 => 0.35,
                            _ if m.is_prismatic(j) => 0.1,
                            _ => 0.5,
                        };
                        q[j] = home[j]
                            + amp * (0.6 * w(3 * j, 1.0) + 0.3 * w(3 * j + 1, 2.0) + 0.1 * w(3 * j + 2, 3.0));
                    }
                    // Into ±WRIST_BOUND, smoothly (every derivative continuous).
                    q[4] = WRIST_BOUND * (q[4] / WRIST_BOUND).tanh();
                    q[5] = WRIST_BOUND * (q[5] / WRIST_BOUND).tanh();
                    if jacobian_det(m, &q).abs() < threshold {
                        ok = false;
                        break;
                    }
                    rows.push(waypoint(t, &frames.tool_in_world(&m.forward(&q)))?);
                }
                if ok {
                    break;
                }
                seed += 1;
                if seed > 500 {
                    bail!("no tour away from singularities found for {}", config.name());
                }
            }
            comment = format!(
                "A smooth tour of the {} workspace: every joint a sum of sines around home (seed {seed}),\ntheta5, theta6 saturated smoothly into +-40 deg (0.7 tanh(theta / 0.7)), |det J| > {threshold}\neverywhere; poses by FK ({duration_s} s).",
                config.name()
            );
        }
        Kind::Singular => {
            let kinematics::Arm::Articulated { l3, l4, .. } = *m.arm() else {
                bail!("the singular pass is defined for the articulated arm");
            };
            let straight = -(l4 / l3).atan();
            for k in 0..=n {
                let t = k as f64 * step_s;
                let phase = 0.5 - 0.5 * (2.0 * PI * t / duration_s).cos();
                // The elbow from 60 deg bent to 0.35 deg short of straight and back (the coupled
                // singularity sits about 0.2 deg short of straight here); the wrist still.
                let theta3 = straight - (60.0f64.to_radians() * (1.0 - phase) + 0.35f64.to_radians() * phase);
                let q = Joints::new(0.4, 1.2 - 0.5 * phase, theta3, 0.3, 0.25, -0.2);
                rows.push(waypoint(t, &frames.tool_in_world(&m.forward(&q)))?);
            }
            comment = format!(
                "A pass of the {} elbow toward straight and back: |det J| falls below the configured\nthreshold {} near the middle, where dujd run uses the damped least-squares step ({duration_s} s).",
                config.name(), config.damping().det_threshold
            );
        }
    }
    let solver = config.solver();
    let mut out = Solutions::default();
    for (i, r) in rows.iter().enumerate() {
        let pose = Pose::from_quaternion(
            r.position.into(),
            [r.orientation.i, r.orientation.j, r.orientation.k, r.orientation.w],
        );
        solver.solve(&frames.hand_from_world_tool(&pose), Method::PositionOrientationIteration, &mut out);
        if !out.reachable() {
            bail!(
                "row {} (t = {:.3} s) is not solvable by {}: closest CPE {:?} m",
                i + 1,
                r.t_s,
                config.name(),
                out.closest().map(|s| s.cpe_m)
            );
        }
    }
    Ok(Trajectory::to_csv(&rows, &comment))
}

/// CLI entry: writes to `output` or stdout.
pub fn run(
    config: &Config,
    kind: Kind,
    duration_s: f64,
    step_s: f64,
    output: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    let text = make(config, kind, duration_s, step_s)?;
    match output {
        Some(p) => std::fs::write(p, text).with_context(|| format!("writing {}", p.display()))?,
        None => print!("{text}"),
    }
    Ok(())
}
