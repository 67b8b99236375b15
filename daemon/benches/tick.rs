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

/// The command of one tick.
enum Command {
    Pose(PoseCommand),
    Twist(TwistCommand),
    Jog(JointJogCommand),
}

/// One case: a controller on `file`, ticked with `command(k, home)` (the home tool pose in the
/// world) as tick k's one command.
fn case(c: &mut Criterion, name: &str, file: &str, command: impl Fn(u64, &Pose) -> Command) {
    let config = config(file);
    let mut controller = Controller::new(&config);
    let home: Pose =
        config.frames().tool_in_world(&config.manipulator().forward(&config.control_loop().home));
    let mut k = 0u64;
    let mut budget = || true;
    c.bench_function(name, |b| {
        b.iter(|| {
            k += 1;
            let at = TickInput::at(k * MS);
            let d = match command(k, &home) {
                Command::Pose(p) => controller.tick(&TickInput { commands: &[p], ..at }, &mut budget),
                Command::Twist(t) => controller.tick(&TickInput { twists: &[t], ..at }, &mut budget),
                Command::Jog(j) => controller.tick(&TickInput { jogs: &[j], ..at }, &mut budget),
            };
            black_box(d.setpoint.positions)
        })
    });
}

/// The angle of tick k on a 4 s turn.
fn turn(k: u64) -> f64 {
    (k % 4000) as f64 / 4000.0 * std::f64::consts::TAU
}

fn circle(k: u64, home: &Pose) -> Command {
    let a = turn(k);
    let p = home.position + nalgebra::Vector3::new(0.02 * (a.cos() - 1.0), 0.02 * a.sin(), 0.0);
    Command::Pose(PoseCommand {
        seq: k,
        stamp_ns: k * MS,
        position_m: p.into(),
        orientation_xyzw: home.quaternion_xyzw(),
        ..PoseCommand::default()
    })
}

fn twist(k: u64, _: &Pose) -> Command {
    let a = turn(k);
    Command::Twist(TwistCommand {
        seq: k,
        stamp_ns: k * MS,
        linear_m_s: [0.05 * a.cos(), 0.05 * a.sin(), 0.0],
        angular_rad_s: [0.0; 3],
        frame: TwistCommand::FRAME_WORLD,
        flags: 0,
    })
}

fn jog(k: u64, _: &Pose) -> Command {
    let sign = if (k / 2000) % 2 == 0 { 1.0 } else { -1.0 };
    Command::Jog(JointJogCommand {
        seq: k,
        stamp_ns: k * MS,
        velocities: [0.1 * sign, 0.0, 0.0, 0.0, 0.0, 0.0],
        mask: 1,
        flags: 0,
    })
}

fn ticks(c: &mut Criterion) {
    case(c, "pose_default", "articulated-fts.toml", circle);
    case(c, "pose_cell", "articulated-fts-cell.toml", circle);
    case(c, "twist_default", "articulated-fts.toml", twist);
    case(c, "twist_cell", "articulated-fts-cell.toml", twist);
    case(c, "jog_cell", "articulated-fts-cell.toml", jog);
}

criterion_group!(benches, ticks);
criterion_main!(benches);
