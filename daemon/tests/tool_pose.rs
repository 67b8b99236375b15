//! The tool pose every setpoint carries (`JointSetpoint::tool_position_m`,
//! `tool_orientation_xyzw`): the forward kinematics of its `positions` at the tool point, in the
//! world frame. Checked tick by tick on the controller alone, against FK composed here by hand
//! from the config's `[base]` and `[tool]` (not through `kinematics::Frames`, which the daemon
//! uses): `W_B T · B_H T(q) · H_T T`. With both transforms the identity it is today's FK, bit for
//! bit.

use std::path::Path;

use dujd::control::{Controller, TickInput};
use dujd_settings::Config;
use kinematics::{Joints, Pose};
use messages::{JointJogCommand, JointSetpoint, TwistCommand};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

const MS: u64 = 1_000_000;

/// The cell's mount and tool, both rotated and offset on every axis (m; rpy in degrees, as the
/// config takes them).
const BASE_POSITION: [f64; 3] = [0.4, -0.3, 0.8];
const BASE_RPY: [f64; 3] = [5.0, -3.0, 70.0];
const TOOL_POSITION: [f64; 3] = [0.02, 0.1, 0.01];
const TOOL_RPY: [f64; 3] = [17.0, -11.0, 29.0];

fn cell_text() -> String {
    let path = dujd_test_support::config_path("articulated-fts-cell.toml");
    std::fs::read_to_string(path).unwrap()
}

/// The cell config with `[tool]` and `[base]` replaced.
fn cell_with_frames(base: ([f64; 3], [f64; 3]), tool: ([f64; 3], [f64; 3])) -> Config {
    let text = cell_text();
    let tool_old = "[tool]\nposition = [0.0, 0.1, 0.0]\nrpy = [0.0, 0.0, 0.0]\n";
    let base_old = "[base]\nposition = [0.0, 0.0, 0.0]\nrpy = [0.0, 0.0, 0.0]\n";
    assert!(text.contains(tool_old) && text.contains(base_old), "the cell file's [tool] and [base] changed");
    let table =
        |name: &str, (p, rpy): ([f64; 3], [f64; 3])| format!("[{name}]\nposition = {p:?}\nrpy = {rpy:?}\n");
    let text = text.replace(tool_old, &table("tool", tool)).replace(base_old, &table("base", base));
    Config::parse(&text, Path::new("tool_pose.toml")).unwrap()
}

/// Ticks the controller through a jog of every joint and then a twist turning and moving the
/// tool, and returns every published setpoint.
fn run(config: &Config) -> Vec<JointSetpoint> {
    let mut c = Controller::new(config);
    let mut out = Vec::new();
    let mut now = 0;
    for k in 0..1500u64 {
        now += MS;
        let jog = JointJogCommand {
            seq: k + 1,
            stamp_ns: now,
            velocities: [0.3, -0.2, 0.25, 0.5, -0.4, 0.35],
            mask: JointJogCommand::MASK_ALL,
            flags: 0,
        };
        let twist = TwistCommand {
            seq: k + 1,
            stamp_ns: now,
            linear_m_s: [0.02, -0.03, 0.01],
            angular_rad_s: [0.2, 0.1, -0.3],
            frame: TwistCommand::FRAME_TOOL,
            flags: 0,
        };
        let (jogs, twists) = if k < 600 { (&[jog][..], &[][..]) } else { (&[][..], &[twist][..]) };
        let d = c.tick(&TickInput { jogs, twists, ..TickInput::at(now) }, &mut || true);
        assert!(d.publish);
        out.push(d.setpoint);
    }
    out
}

/// `W_T T` by hand: the mount, the hand's FK, the tool.
fn tool_in_world(
    config: &Config,
    q: &[f64; 6],
    base: ([f64; 3], [f64; 3]),
    tool: ([f64; 3], [f64; 3]),
) -> Pose {
    let hand = config.manipulator().forward(&Joints::from(*q));
    let rad = |rpy: [f64; 3]| rpy.map(f64::to_radians);
    let (b, t) = (Pose::from_rpy(base.0, rad(base.1)), Pose::from_rpy(tool.0, rad(tool.1)));
    let rotation: Matrix3<f64> = b.rotation * hand.rotation * t.rotation;
    let position: Vector3<f64> = b.position + b.rotation * (hand.position + hand.rotation * t.position);
    Pose::new(rotation, position)
}

fn rotation_of(xyzw: [f64; 4]) -> Matrix3<f64> {
    let [x, y, z, w] = xyzw;
    UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)).to_rotation_matrix().into_inner()
}

#[test]
fn every_setpoint_carries_fk_times_the_tool_in_the_world_within_1e_12() {
    let (base, tool) = ((BASE_POSITION, BASE_RPY), (TOOL_POSITION, TOOL_RPY));
    let config = cell_with_frames(base, tool);
    assert!(!config.frames().is_identity());
    let setpoints = run(&config);
    let (mut worst_p, mut worst_r, mut worst_norm) = (0.0f64, 0.0f64, 0.0f64);
    let mut moved = 0.0f64;
    for s in &setpoints {
        let want = tool_in_world(&config, &s.positions, base, tool);
        let p = (Vector3::from(s.tool_position_m) - want.position).amax();
        let norm = s.tool_orientation_xyzw.iter().map(|v| v * v).sum::<f64>().sqrt();
        let r = (rotation_of(s.tool_orientation_xyzw) - want.rotation).amax();
        worst_p = worst_p.max(p);
        worst_r = worst_r.max(r);
        worst_norm = worst_norm.max((norm - 1.0).abs());
        moved = moved
            .max((Vector3::from(s.tool_position_m) - Vector3::from(setpoints[0].tool_position_m)).norm());
    }
    println!(
        "{} setpoints, tool moved up to {moved:.3} m: position error {worst_p:.1e} m, rotation error \
         {worst_r:.1e}, |q| - 1 {worst_norm:.1e}",
        setpoints.len()
    );
    assert!(moved > 0.05, "the run moved the tool {moved} m only: nothing was checked");
    assert!(worst_p <= 1e-12, "position differs from FK·tool by {worst_p:e} m");
    assert!(worst_r <= 1e-12, "rotation differs from FK·tool by {worst_r:e}");
    assert!(worst_norm <= 1e-12, "quaternion norm off by {worst_norm:e}");
    // And the mount and the tool matter: the hand's own FK in {B} is far from it.
    let hand = config.manipulator().forward(&Joints::from(setpoints[0].positions));
    assert!((Vector3::from(setpoints[0].tool_position_m) - hand.position).norm() > 0.3);
}

#[test]
fn with_identity_frames_the_tool_pose_is_the_hands_fk_bit_for_bit() {
    let zero = ([0.0; 3], [0.0; 3]);
    let config = cell_with_frames(zero, zero);
    assert!(config.frames().is_identity());
    for s in run(&config).iter().step_by(7) {
        let hand = config.manipulator().forward(&Joints::from(s.positions));
        assert_eq!(s.tool_position_m, <[f64; 3]>::from(hand.position));
        assert_eq!(s.tool_orientation_xyzw, hand.quaternion_xyzw());
    }
}

#[test]
fn a_setpoint_not_published_carries_nan_not_a_pose() {
    // start-from = "state" with no state: waiting, nothing published.
    let text = cell_text().replace("start-from = \"home\"", "start-from = \"state\"");
    let config = Config::parse(&text, Path::new("waiting.toml")).unwrap();
    let mut c = Controller::new(&config);
    let d = c.tick(&TickInput::at(MS), &mut || true);
    assert!(!d.publish);
    assert!(d.setpoint.tool_position_m.iter().chain(&d.setpoint.tool_orientation_xyzw).all(|v| v.is_nan()));
}
