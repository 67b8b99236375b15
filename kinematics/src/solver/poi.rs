//! The paper's own methods for one branch: the closed forms of Section 4.1, the Zero Offset
//! pass of Section 4.2 and the bounded Position/Orientation Iteration of Section 4.3, plus the
//! check that turns a pass into a [`Solution`] with a verdict.
//!
//! A *pass* is one arm solve → wrist solve (Eq. 7) → forward position; the iteration repeats
//! passes with the Eq. 9 update `{B P_F} = {B P_H} − B_F R {F P_H}` until CPE < eps or N passes.
//! The one addition to the paper is branch tracking across the base axis: where the forearm
//! point passes near the θ1 axis (articulated) or θ axis (spherical), the arm inverse's label
//! "θ1 = atan2(Py, Px)" flips to the other side between two iterations; the iteration then
//! switches to the label on the other side, so the branch keeps its base angle.

use nalgebra::Vector3;

use super::{Branch, CpeHistory, Method, Solution, SolutionStatus, Solver};
use crate::arm::{Arm, ArmSolution};
use crate::dls::orientation_error;
use crate::pose::Pose;
use crate::wrist::{Wrist, WristTrig};
use crate::Joints;

/// One pass of arm solve → wrist solve at a forearm point.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pass {
    pub arm: ArmSolution,
    pub wrist: WristTrig,
    /// `B_F R {F P_H}`: the wrist's offset in {B}.
    pub offset: Vector3<f64>,
    pub cpe: f64,
}

impl Solver {
    /// One branch by one of the paper's methods (no completion).
    pub(super) fn paper_branch(&self, target: &Pose, method: Method, branch: Branch) -> Solution {
        let mut history = CpeHistory::default();
        match method {
            Method::ClosedForm => {
                let pass = self.closed_form(target, branch);
                history.push(pass.cpe);
                self.finish(target, branch, &pass, 1, 0, history)
            }
            Method::ZeroOffset => {
                let pass = self.pass(target, &target.position, branch, self.options.zero_offset_shift);
                history.push(pass.cpe);
                self.finish(target, branch, &pass, 1, 0, history)
            }
            Method::PositionOrientationIteration => self.iterate(target, branch),
        }
    }

    /// The bounded Position/Orientation Iteration for one branch.
    pub(super) fn iterate(&self, target: &Pose, branch: Branch) -> Solution {
        let o = &self.options;
        let mut history = CpeHistory::default();
        let mut last = self.pass(target, &target.position, branch, o.zero_offset_shift);
        let mut iterations = 1;
        history.push(last.cpe);
        let mut label = branch;
        let mut best = last;
        while !self.accepts(&last) && iterations < o.max_iterations {
            // Eq. 9.
            let x = target.position - last.offset;
            let mut pass = self.pass(target, &x, label, 0.0);
            if let (Some(before), Some(now)) = (last.arm.base_direction(), pass.arm.base_direction()) {
                if before.0 * now.0 + before.1 * now.1 < 0.0 {
                    let kind = self.manipulator.arm().kind();
                    label.arm = kind.flip_base(label.arm as usize) as u8;
                    pass = self.pass(target, &x, label, 0.0);
                }
            }
            iterations += 1;
            history.push(pass.cpe);
            if pass.cpe < best.cpe {
                best = pass;
            }
            last = pass;
        }
        // The last pass when it converged, else the best one seen.
        let result = if self.accepts(&last) { last } else { best };
        self.finish(target, branch, &result, iterations, 0, history)
    }

    /// The closed forms of Section 4.1 (only called for supported arms).
    fn closed_form(&self, target: &Pose, branch: Branch) -> Pass {
        let l = self.manipulator.wrist().offset;
        let (r, p) = (&target.rotation, &target.position);
        let x = match self.manipulator.arm() {
            Arm::CylindricalII => {
                // Eq. 12 with the sign of the Table B.1 row, then Eq. 13.
                let c5c6 = branch.wrist.offset_sign() * (0.5 * (r[(2, 1)] + 1.0)).max(0.0).sqrt();
                let (a, b) = if c5c6.abs() > 1e-12 {
                    (p.x - l * r[(0, 1)] / (2.0 * c5c6), p.y - l * r[(1, 1)] / (2.0 * c5c6))
                } else {
                    (p.x, p.y)
                };
                Vector3::new(a, b, p.z - l * c5c6)
            }
            _ => {
                // Cartesian, Eq. 11: B_F R = I, so F_H R = B_H R.
                let w = Wrist::inverse(r).on_family(branch.wrist);
                p - self.manipulator.wrist().position(&w)
            }
        };
        self.pass(target, &x, branch, 0.0)
    }

    /// Arm inverse at `x` (its last link lengthened by `extension`), wrist inverse from Eq. 7,
    /// FK position.
    #[inline]
    pub(super) fn pass(&self, target: &Pose, x: &Vector3<f64>, branch: Branch, extension: f64) -> Pass {
        let arm = self.manipulator.arm().inverse(x, branch.arm as usize, extension);
        self.complete(target, arm, branch)
    }

    /// The wrist from Eq. 7 for an arm solution, and the FK position reached.
    #[inline]
    pub(super) fn complete(&self, target: &Pose, arm: ArmSolution, branch: Branch) -> Pass {
        let r = arm.rotation.transpose() * target.rotation;
        let wrist = Wrist::inverse(&r).on_family(branch.wrist);
        let offset = arm.rotation * self.manipulator.wrist().position(&wrist);
        let reached = arm.position + offset;
        let cpe = (target.position - reached).norm();
        Pass { arm, wrist, offset, cpe }
    }

    #[inline]
    fn accepts(&self, pass: &Pass) -> bool {
        // `reached` is the FK of the joints returned, so a clamped arm that reproduces the pose
        // (a pose on the reach boundary) is a solution.
        pass.cpe < self.options.eps
    }

    /// A branch's 1-based number: arm branch + 1 for Table B.1 row 1, then on for the others.
    pub(super) fn number(&self, branch: Branch) -> u32 {
        let per_family = self.manipulator.arm().kind().branch_count() as u32;
        branch.wrist.index() as u32 * per_family + branch.arm as u32 + 1
    }

    /// The checked [`Solution`] of a pass: CPE, orientation, wrist singularity, joint limits.
    pub(super) fn finish(
        &self,
        target: &Pose,
        branch: Branch,
        pass: &Pass,
        iterations: u32,
        search_evaluations: u32,
        history: CpeHistory,
    ) -> Solution {
        let arm = pass.arm.joints();
        let wrist = pass.wrist.angles();
        let mut joints = Joints::new(arm[0], arm[1], arm[2], wrist[0], wrist[1], wrist[2]);
        let inside = self.manipulator.wrap_into_limits(&mut joints, self.options.limit_tolerance);
        // The rotation check costs a matrix product: done only where it can change the verdict.
        let orientation_error = if pass.cpe < self.options.eps {
            let reached_rotation = pass.arm.rotation * Wrist::rotation(&pass.wrist);
            orientation_error(&reached_rotation, &target.rotation).norm()
        } else {
            f64::NAN
        };
        let orientation_tolerance = self.options.orientation_tolerance + 4.0 * target.orthonormality_error();
        let status = if pass.wrist.singular {
            SolutionStatus::WristSingular
        } else if pass.cpe < self.options.eps && orientation_error < orientation_tolerance {
            if inside {
                SolutionStatus::Converged
            } else {
                SolutionStatus::OutOfLimits
            }
        } else if pass.arm.clamped {
            SolutionStatus::OutOfReach
        } else {
            SolutionStatus::NotConverged
        };
        Solution {
            branch,
            number: self.number(branch),
            joints,
            cpe_m: pass.cpe,
            orientation_error,
            iterations,
            search_evaluations,
            status,
            history,
        }
    }
}
