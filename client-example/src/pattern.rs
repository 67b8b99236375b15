//! The commanded motions: a pose as a function of time since the start of the run.
//!
//! Every pattern commands the orientation of the paper's Eq. 16, orthonormalised to a unit
//! quaternion (the printed matrix is not a rotation; see `docs/KINEMATICS.md`).
//!
//! - `hold`: the Eq. 16 pose, `(0.6, 0.3, 0.6)` m.
//! - `circle`: a horizontal circle around the Eq. 16 position; the radius grows linearly over
//!   the first quarter period so the command starts where `hold` is, without a jump.
//! - `line`: back and forth along a straight line with a cosine speed profile and a rest at
//!   each end. The default line runs from the Eq. 16 position to `(-0.003, 0.037, 0.700)` m,
//!   above the base, where the articulated arm's forearm point {F} is within a few millimetres
//!   of the θ1 axis: the shoulder singularity, shifted by the wrist offset. Along it |det J| of
//!   the solved joints falls from about 0.3 to below the articulated configs' damping threshold
//!   (0.002) over the last 5 mm, while every point stays reachable; the tests below check this
//!   with the kinematics crate. (The elbow-stretch singularity is no use for this: with a fixed
//!   orientation |det J| < 0.002 lies within about 10 µm of the workspace boundary.)
//! - `replay`: a trajectory file (`dujd_settings::trajectory`), position and orientation
//!   interpolated between its rows by a C2 cubic spline (exact at the rows), looping past its
//!   end.
//! - `jump`: every `every` seconds a new random target, the forward kinematics of random joints
//!   drawn uniformly inside the config's limits (θ5, θ6 within ±80°; an unlimited revolute joint
//!   within ±180°, an unlimited prismatic one within 0..0.5 m), redrawn while |det J| is below
//!   [`JUMP_DET_MARGIN`] × the damping threshold. Target `k` depends only on the seed and `k`
//!   (splitmix64), so a seed replays the same stream at any rate.

use dujd_settings::trajectory::Trajectory;
use dujd_settings::Config;
use kinematics::{jacobian_det, Frames, Joints, Manipulator, Pose};

use crate::cli::PatternCmd;

/// A motion: [`Pattern::pose_at`] gives the commanded pose at a time.
#[derive(Debug, Clone, PartialEq)]
pub enum Pattern {
    /// A fixed pose.
    Hold {
        /// Position, m.
        position: [f64; 3],
    },
    /// A horizontal circle.
    Circle {
        /// Centre, m.
        center: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// One revolution, s.
        period: f64,
    },
    /// A straight line, back and forth.
    Line {
        /// Start, m.
        from: [f64; 3],
        /// End, m.
        to: [f64; 3],
        /// One-way travel time, s.
        travel: f64,
        /// Rest at each end, s.
        dwell: f64,
    },
    /// A trajectory file.
    Replay(Trajectory),
    /// A new random reachable target every `every_s`.
    Jump(Box<JumpStream>),
}

/// Targets are redrawn while |det J| < this × the config's damping threshold.
pub const JUMP_DET_MARGIN: f64 = 5.0;
/// The wrist joints θ5, θ6 of a jump target stay within this, rad (80°).
pub const JUMP_WRIST_LIMIT: f64 = 80.0 * std::f64::consts::PI / 180.0;
/// Draws per target before the last one is taken whatever its |det J|.
const JUMP_MAX_DRAWS: u32 = 64;

/// The `jump` pattern: random reachable targets from forward kinematics of random joints.
#[derive(Debug, Clone, PartialEq)]
pub struct JumpStream {
    manipulator: Manipulator,
    /// The cell's tool and mount: a target is the tool's pose in the world, as commands are.
    frames: Frames,
    /// Per joint `[min, max]`, rad or m, that targets are drawn from.
    ranges: [[f64; 2]; 6],
    det_min: f64,
    /// Time between targets, s.
    pub every_s: f64,
    /// The seed of the stream.
    pub seed: u64,
}

/// splitmix64: one step of a small, good, stateless-seedable generator.
pub(crate) fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl JumpStream {
    /// A stream for `manipulator` (its limits bound the joints) in the cell of `frames`, redrawing targets with
    /// |det J| < `det_min`.
    pub fn new(manipulator: Manipulator, frames: Frames, det_min: f64, every_s: f64, seed: u64) -> Self {
        let ranges = std::array::from_fn(|i| {
            let l = manipulator.limits().0[i];
            let (mut lo, mut hi) = if manipulator.is_prismatic(i) {
                (if l.min.is_finite() { l.min } else { 0.0 }, if l.max.is_finite() { l.max } else { 0.5 })
            } else {
                let pi = std::f64::consts::PI;
                (l.min.max(-pi), l.max.min(pi))
            };
            if i >= 4 {
                lo = lo.max(-JUMP_WRIST_LIMIT);
                hi = hi.min(JUMP_WRIST_LIMIT);
            }
            [lo, hi.max(lo)]
        });
        Self { manipulator, frames, ranges, det_min, every_s, seed }
    }

    /// The joints of target `k` (the same for the same seed and `k`).
    pub fn joints(&self, k: u64) -> Joints {
        let mut state = self.seed ^ k.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut q = Joints::zeros();
        for _ in 0..JUMP_MAX_DRAWS {
            for (i, [lo, hi]) in self.ranges.iter().enumerate() {
                let u = (splitmix64(&mut state) >> 11) as f64 / (1u64 << 53) as f64;
                q[i] = lo + u * (hi - lo);
            }
            if jacobian_det(&self.manipulator, &q).abs() >= self.det_min {
                break;
            }
        }
        q
    }

    /// Target `k`, the tool's pose in the world: position, m, and orientation `[x, y, z, w]`.
    pub fn target(&self, k: u64) -> ([f64; 3], [f64; 4]) {
        let pose = self.frames.tool_in_world(&self.manipulator.forward(&self.joints(k)));
        (pose.position.into(), pose.quaternion_xyzw())
    }

    /// The index of the target commanded at `t` s.
    pub fn index_at(&self, t: f64) -> u64 {
        (t.max(0.0) / self.every_s).floor() as u64
    }
}

/// The Eq. 16 position, m.
pub const EQ16_POSITION: [f64; 3] = [0.600, 0.300, 0.600];

/// The Eq. 16 rotation as a unit quaternion `[x, y, z, w]`.
pub fn eq16_quaternion() -> [f64; 4] {
    Pose::paper_eq16().quaternion_xyzw()
}

impl Pattern {
    /// The pattern a subcommand asks for (`replay` and `soak` read their file here; `jump` takes
    /// the manipulator and the damping threshold from `config`).
    pub fn from_cmd(cmd: &PatternCmd, config: &Config) -> anyhow::Result<Self> {
        Ok(match cmd {
            &PatternCmd::Jump { every_ms, seed } => {
                let seed = seed.unwrap_or_else(|| {
                    let mut s = messages::clock::monotonic_now_ns() ^ (u64::from(std::process::id()) << 32);
                    splitmix64(&mut s)
                });
                Pattern::Jump(Box::new(JumpStream::new(
                    *config.manipulator(),
                    *config.frames(),
                    JUMP_DET_MARGIN * config.damping().det_threshold,
                    every_ms * 1e-3,
                    seed,
                )))
            }
            PatternCmd::Hold => Pattern::Hold { position: EQ16_POSITION },
            &PatternCmd::Circle { radius, period } => {
                Pattern::Circle { center: EQ16_POSITION, radius, period }
            }
            &PatternCmd::Line { from, to, travel, dwell } => {
                Pattern::Line { from: from.0, to: to.0, travel, dwell }
            }
            PatternCmd::Drive
            | PatternCmd::Monitor { .. }
            | PatternCmd::Twist { .. }
            | PatternCmd::Spin { .. }
            | PatternCmd::Jog { .. }
            | PatternCmd::Push { .. }
            | PatternCmd::Wander { .. }
            | PatternCmd::Alternate { .. } => Pattern::Hold { position: EQ16_POSITION },
            PatternCmd::Replay { file } => Pattern::Replay(crate::bag::load_trajectory(file, None)?.0),
            PatternCmd::Soak(crate::cli::SoakArgs { trajectory, pose_topic, .. }) => {
                let (trajectory, bag) = crate::bag::load_trajectory(trajectory, pose_topic.as_deref())?;
                if let Some(b) = bag {
                    eprintln!(
                        "playing {} PoseStamped messages of {} ({:.3} s as recorded; {} dropped at the same time; frames {:?})",
                        b.messages, b.topic, b.duration_s, b.dropped, b.frames
                    );
                    if b.cut_short {
                        eprintln!(
                            "duj-client: warning: the file ends in the middle of a record (cut short, its recorder killed?): playing the {} messages before it",
                            b.messages
                        );
                    }
                }
                Pattern::Replay(trajectory)
            }
        })
    }

    /// The commanded pose at `t` seconds after the start: position, m, and orientation
    /// `[x, y, z, w]`, which is `fixed` except for a replayed trajectory.
    pub fn pose_at(&self, t: f64, fixed: [f64; 4]) -> ([f64; 3], [f64; 4]) {
        match self {
            Pattern::Replay(trajectory) => trajectory.sample(t),
            Pattern::Jump(jump) => jump.target(jump.index_at(t)),
            _ => (self.position_at(t), fixed),
        }
    }

    /// The commanded position at `t` seconds after the start, m.
    pub fn position_at(&self, t: f64) -> [f64; 3] {
        match *self {
            Pattern::Replay(ref trajectory) => trajectory.sample(t).0,
            Pattern::Jump(ref jump) => jump.target(jump.index_at(t)).0,
            Pattern::Hold { position } => position,
            Pattern::Circle { center, radius, period } => {
                let r = radius * (4.0 * t / period).clamp(0.0, 1.0);
                let (s, c) = (std::f64::consts::TAU * t / period).sin_cos();
                [center[0] + r * c, center[1] + r * s, center[2]]
            }
            Pattern::Line { from, to, travel, dwell } => {
                let s = line_progress(t, travel, dwell);
                std::array::from_fn(|i| from[i] + s * (to[i] - from[i]))
            }
        }
    }
}

/// Where on the line (0 = `from`, 1 = `to`) the command is at `t`: a cycle is travel out, rest,
/// travel back, rest; each travel follows `(1 − cos πu) / 2`, so the speed is zero at the ends.
fn line_progress(t: f64, travel: f64, dwell: f64) -> f64 {
    let cycle = 2.0 * (travel + dwell);
    let t = t.rem_euclid(cycle);
    let ease = |u: f64| 0.5 * (1.0 - (std::f64::consts::PI * u.clamp(0.0, 1.0)).cos());
    if t < travel {
        ease(t / travel)
    } else if t < travel + dwell {
        1.0
    } else if t < 2.0 * travel + dwell {
        1.0 - ease((t - travel - dwell) / travel)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use kinematics::{jacobian_det, Joints, Method, Solutions, Solver};

    use super::*;

    fn articulated() -> Config {
        Config::load(&dujd_test_support::default_config_path()).unwrap()
    }

    /// Follows the commanded poses with the solver, each time taking the converged solution
    /// nearest to the previous one (what a tracking daemon does without its velocity clamp);
    /// returns the |det J| of every solution, panicking on an unreachable pose.
    fn solve_along(solver: &Solver, seed: Joints, poses: impl Iterator<Item = [f64; 3]>) -> Vec<f64> {
        let m = *solver.manipulator();
        let q = eq16_quaternion();
        let mut solutions = Solutions::default();
        let mut previous = seed;
        poses
            .enumerate()
            .map(|(i, p)| {
                solver.solve(
                    &Pose::from_quaternion(p, q),
                    Method::PositionOrientationIteration,
                    &mut solutions,
                );
                let s = solutions
                    .nearest_converged(solver.manipulator(), &previous)
                    .unwrap_or_else(|| panic!("pose {i} {p:?} unreachable"));
                previous = s.joints;
                jacobian_det(&m, &s.joints).abs()
            })
            .collect()
    }

    #[test]
    fn a_replayed_trajectory_gives_its_own_orientation() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/trajectories/eq17-articulated-fts.csv");
        let cmd = PatternCmd::Replay { file: path };
        let replay = Pattern::from_cmd(&cmd, &articulated()).unwrap();
        let Pattern::Replay(trajectory) = &replay else { panic!("not a replay") };
        let first = trajectory.rows()[0];
        let (p, q) = replay.pose_at(0.0, [0.0, 0.0, 0.0, 1.0]);
        assert!((nalgebra::Vector3::from(p) - first.position).norm() < 1e-12);
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9);
        assert_eq!(Pattern::Hold { position: EQ16_POSITION }.pose_at(3.0, q), (EQ16_POSITION, q));
    }

    #[test]
    fn a_missing_trajectory_file_is_an_error_naming_it() {
        let cmd = PatternCmd::Replay { file: "no/such.csv".into() };
        let err = format!("{:#}", Pattern::from_cmd(&cmd, &articulated()).unwrap_err());
        assert!(err.contains("no/such.csv"), "{err}");
    }

    #[test]
    fn the_eq16_quaternion_is_a_unit_quaternion() {
        let q = eq16_quaternion();
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_line_rests_at_both_ends_and_moves_smoothly_between() {
        let (travel, dwell) = (3.0, 1.0);
        assert_eq!(line_progress(0.0, travel, dwell), 0.0);
        assert!((line_progress(1.5, travel, dwell) - 0.5).abs() < 1e-12);
        assert_eq!(line_progress(3.5, travel, dwell), 1.0);
        assert!((line_progress(5.5, travel, dwell) - 0.5).abs() < 1e-12);
        assert_eq!(line_progress(7.5, travel, dwell), 0.0);
        assert!((line_progress(9.5, travel, dwell) - 0.5).abs() < 1e-12, "the cycle repeats");
        let steps: Vec<f64> = (0..8000)
            .map(|k| line_progress(k as f64 * 1e-3, travel, dwell))
            .collect::<Vec<_>>()
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .collect();
        let max_step = steps.iter().copied().fold(0.0, f64::max);
        assert!(max_step < std::f64::consts::PI / 2.0 / 3000.0 + 1e-9, "{max_step}");
    }

    #[test]
    fn the_circle_starts_at_the_hold_position_and_reaches_its_radius_after_a_quarter_period() {
        let c = Pattern::Circle { center: EQ16_POSITION, radius: 0.1, period: 4.0 };
        assert_eq!(c.position_at(0.0), EQ16_POSITION);
        for t in [1.0, 1.7, 3.2] {
            let p = c.position_at(t);
            let r = ((p[0] - 0.6).powi(2) + (p[1] - 0.3).powi(2)).sqrt();
            assert!((r - 0.1).abs() < 1e-12, "t = {t}: r = {r}");
            assert_eq!(p[2], 0.6);
        }
    }

    #[test]
    fn the_hold_and_circle_poses_are_reachable_and_far_from_singular() {
        let cfg = articulated();
        let solver = cfg.solver();
        let circle = Pattern::Circle { center: EQ16_POSITION, radius: 0.1, period: 4.0 };
        let dets = solve_along(
            &solver,
            cfg.control_loop().home,
            (0..=400).map(|k| circle.position_at(k as f64 * 0.01)),
        );
        let min = dets.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(min > 50.0 * cfg.damping().det_threshold, "min |det J| = {min}");
    }

    #[test]
    fn the_default_line_dips_below_the_damping_threshold_while_staying_reachable() {
        let cfg = articulated();
        let solver = cfg.solver();
        let threshold = cfg.damping().det_threshold;
        assert_eq!(threshold, 0.002, "the line was chosen for this threshold");
        let cli = <crate::cli::Cli as clap::Parser>::try_parse_from(["duj-client", "line"]).unwrap();
        let line = Pattern::from_cmd(&cli.pattern, &cfg).unwrap();
        let Pattern::Line { travel, dwell, .. } = line else { panic!("not a line: {line:?}") };
        // The commands of one way out and the rest at the end, at 1 kHz as the client sends them.
        let ticks = ((travel + dwell) * 1000.0) as usize;
        let dets = solve_along(
            &solver,
            cfg.control_loop().home,
            (0..ticks).map(|k| line.position_at(k as f64 * 1e-3)),
        );
        assert!(dets[0] > 100.0 * threshold, "the line starts well-conditioned: |det J| = {}", dets[0]);
        let below = dets.iter().filter(|d| **d < threshold).count();
        let min = dets.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(below >= 100, "only {below} of {ticks} commands below {threshold} (min |det J| = {min})");
    }

    #[test]
    fn jump_targets_are_reachable_well_conditioned_and_reproducible_from_the_seed() {
        let cfg = articulated();
        let cmd = PatternCmd::Jump { every_ms: 50.0, seed: Some(42) };
        let jump = Pattern::from_cmd(&cmd, &cfg).unwrap();
        let Pattern::Jump(stream) = &jump else { panic!("not a jump: {jump:?}") };
        assert_eq!(stream.seed, 42);
        assert_eq!(jump, Pattern::from_cmd(&cmd, &cfg).unwrap(), "same seed, same stream");
        // One target per 50 ms: the same for every t inside the slot, another after it.
        assert_eq!(jump.pose_at(0.0, [0.0; 4]), jump.pose_at(0.049, [0.0; 4]));
        assert_ne!(jump.pose_at(0.049, [0.0; 4]), jump.pose_at(0.051, [0.0; 4]));
        let solver = cfg.solver();
        let mut solutions = Solutions::default();
        let limits = cfg.manipulator().limits().0;
        for k in 0..200 {
            let q = stream.joints(k);
            for i in 0..6 {
                assert!(limits[i].contains(q[i], 0.0), "target {k} joint {i} = {} outside the limits", q[i]);
            }
            assert!(q[4].abs() <= JUMP_WRIST_LIMIT && q[5].abs() <= JUMP_WRIST_LIMIT, "target {k}: {q:?}");
            assert!(
                jacobian_det(cfg.manipulator(), &q).abs() >= JUMP_DET_MARGIN * cfg.damping().det_threshold
            );
            let (p, quat) = stream.target(k);
            let norm = quat.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-12);
            solver.solve(
                &Pose::from_quaternion(p, quat),
                Method::PositionOrientationIteration,
                &mut solutions,
            );
            assert!(
                solutions.nearest_converged(cfg.manipulator(), &q).is_some(),
                "target {k} ({p:?}) not solved"
            );
        }
        let other = Pattern::from_cmd(&PatternCmd::Jump { every_ms: 50.0, seed: Some(43) }, &cfg).unwrap();
        assert_ne!(jump.pose_at(0.0, [0.0; 4]), other.pose_at(0.0, [0.0; 4]));
    }
}
