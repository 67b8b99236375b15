//! Inverse position kinematics of manipulators carrying a double universal joint wrist.
//!
//! This crate is the mathematics of NASA TM-104212 (Williams, "The Double Universal Joint Wrist
//! on a Manipulator: Solution of Inverse Position Kinematics and Singularity Analysis"), as
//! corrected and checked in `docs/KINEMATICS.md`: the five arms of the paper, the offset
//! wrist, the three solution methods (closed form, Zero Offset, Position/Orientation Iteration),
//! the 6×6 Jacobian of Eq. 23 and a damped least-squares step for motion near coupled
//! singularities.
//!
//! It is pure: no I/O, no clock, no logging, fixed-size `nalgebra` types only, and solving a
//! pose allocates nothing (a test with a counting allocator proves it).
//!
//! Conventions (everywhere): metres and radians; joint order `[q1, q2, q3, θ4, θ5, θ6]` where
//! q1..q3 are the arm's joints (X,Y,Z / h,θ,r / θ,φ,r / θ1,θ2,θ3); the Jacobian's rows are
//! `[v of the {H} origin; ω]`, both in the base frame {B}.
//!
//! ```
//! use kinematics::{Arm, Manipulator, Method, Pose, Solutions, Solver, SolverOptions, Wrist};
//! let manipulator = Manipulator::new(
//!     Arm::Articulated { l1: 0.230, l2: 0.560, l3: 0.555, l4: 0.075 },
//!     Wrist::new(0.041),
//!     Default::default(),
//! ).unwrap();
//! let solver = Solver::new(manipulator, SolverOptions::default()).unwrap();
//! let q = [0.4, 1.2, -1.0, 0.3, 0.2, -0.1];
//! let target: Pose = solver.manipulator().forward(&q.into());
//! let mut solutions = Solutions::default();
//! solver.solve(&target, Method::PositionOrientationIteration, &mut solutions);
//! assert!(solutions.reachable());
//! assert!(solutions.iter().any(|s| s.converged() && s.cpe_m < 1e-3));
//! ```

mod angles;
pub mod arm;
pub mod chain;
pub mod clearance;
pub mod dh;
pub mod dls;
mod error;
pub mod frames;
pub mod geometry;
pub mod jacobian;
pub mod limits;
pub mod lma;
pub mod manipulator;
pub mod paper;
pub mod pose;
pub mod solver;
pub mod wrist;

pub use angles::{angle_distance, unwrap_near, wrap_pi};
pub use arm::{Arm, ArmKind};
pub use dls::{orientation_error, pose_error, DampedStep, DampingSchedule};
pub use error::{KinematicsError, Result};
pub use frames::Frames;
pub use jacobian::{condition_number, jacobian, jacobian_and_pose, jacobian_det, SingularityMeasure};
pub use limits::{JointLimit, JointLimits};
pub use manipulator::Manipulator;
pub use pose::Pose;
pub use solver::{
    Branch, CpeHistory, FullSearch, Isolation, Method, Refined, Solution, SolutionStatus, Solutions,
    SolveJob, Solver, SolverOptions, Unit, MAX_HISTORY, MAX_SOLUTIONS, REFINED,
};
pub use wrist::{Wrist, WristFamily};

/// Six joint values `[q1, q2, q3, θ4, θ5, θ6]`: radians for revolute joints, metres for prismatic.
pub type Joints = nalgebra::Vector6<f64>;
