//! Criterion benchmarks of one controller tick (`Controller::tick`, no ports, no clock: the
//! tick's own work), one iteration ONE tick with a new command, on the release profile:
//!
//! * `pose_default`: a pose command on a slow circle (2 cm, 4 s), `config/articulated-fts.toml`
//!   (no tool, no fence, no self-collision: the guards cost nothing here) — today's tick.
//! * `pose_cell`: the same circle on `config/articulated-fts-cell.toml` (a tool, a mount, a
//!   fence of one plane and a box, the self-collision guard): the published-state guard runs.
//! * `twist_cell`: a twist turning on a circle (5 cm/s, its direction one turn in 4 s: the tool
//!   point draws a 3 cm circle) on the cell: the twist filter, the Newton target, the speed
//!   scaling of every guard and the published-state guard.
//! * `twist_default`: the same twist on the default config (the geometric guards off).
//! * `jog_cell`: joint 1 jogged at 0.1 rad/s, reversed every 2 s, on the cell.
//!
//! Run: `taskset -c 0 cargo bench -p dujd --bench tick` (see the README's benchmarks).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use dujd::control::{Controller, TickInput};
use dujd_settings::Config;
use kinematics::Pose;
use messages::{JointJogCommand, PoseCommand, TwistCommand};

const MS: u64 = 1_000_000;

fn config(name: &str) -> Config {
    Config::load(&dujd_test_support::config_path(name)).expect("a shipped config")
}

/// A controller on `config` and a closure giving the inputs of tick k.
fn pose_case(c: &mut Criterion, name: &str, file: &str) {
    let config = config(file);
    let mut controller = Controller::new(&config);
    let home: Pose =
        config.frames().tool_in_world(&config.manipulator().forward(&config.control_loop().home));
    let mut k = 0u64;
    let mut budget = || true;
    c.bench_function(name, |b| {
        b.iter(|| {
            k += 1;
            let a = (k % 4000) as f64 / 4000.0 * std::f64::consts::TAU;
            let p = home.position + nalgebra::Vector3::new(0.02 * (a.cos() - 1.0), 0.02 * a.sin(), 0.0);
            let cmd = PoseCommand {
                seq: k,
                stamp_ns: k * MS,
                position_m: p.into(),
                orientation_xyzw: home.quaternion_xyzw(),
                ..PoseCommand::default()
            };
            let d = controller.tick(&TickInput { commands: &[cmd], ..TickInput::at(k * MS) }, &mut budget);
            black_box(d.setpoint.positions)
        })
    });
}

fn twist_case(c: &mut Criterion, name: &str, file: &str) {
    let config = config(file);
    let mut controller = Controller::new(&config);
    let mut k = 0u64;
    let mut budget = || true;
    c.bench_function(name, |b| {
        b.iter(|| {
            k += 1;
            let a = (k % 4000) as f64 / 4000.0 * std::f64::consts::TAU;
            let t = TwistCommand {
                seq: k,
                stamp_ns: k * MS,
                linear_m_s: [0.05 * a.cos(), 0.05 * a.sin(), 0.0],
                angular_rad_s: [0.0; 3],
                frame: TwistCommand::FRAME_WORLD,
                flags: 0,
            };
            let d = controller.tick(&TickInput { twists: &[t], ..TickInput::at(k * MS) }, &mut budget);
            black_box(d.setpoint.positions)
        })
    });
}

fn jog_case(c: &mut Criterion, name: &str, file: &str) {
    let config = config(file);
    let mut controller = Controller::new(&config);
    let mut k = 0u64;
    let mut budget = || true;
    c.bench_function(name, |b| {
        b.iter(|| {
            k += 1;
            let sign = if (k / 2000) % 2 == 0 { 1.0 } else { -1.0 };
            let j = JointJogCommand {
                seq: k,
                stamp_ns: k * MS,
                velocities: [0.1 * sign, 0.0, 0.0, 0.0, 0.0, 0.0],
                mask: 1,
                flags: 0,
            };
            let d = controller.tick(&TickInput { jogs: &[j], ..TickInput::at(k * MS) }, &mut budget);
            black_box(d.setpoint.positions)
        })
    });
}

fn ticks(c: &mut Criterion) {
    pose_case(c, "pose_default", "articulated-fts.toml");
    pose_case(c, "pose_cell", "articulated-fts-cell.toml");
    twist_case(c, "twist_default", "articulated-fts.toml");
    twist_case(c, "twist_cell", "articulated-fts-cell.toml");
    jog_case(c, "jog_cell", "articulated-fts-cell.toml");
}

criterion_group!(benches, ticks);
criterion_main!(benches);
