//! Root bookkeeping at the end of a full solve: one solution per branch in the paper's order,
//! then the roots no branch took.
//!
//! Each root of the search is checked on every admitted wrist row of its offset sign (CPE,
//! orientation, limits, [`Solver::finish`]); a branch takes the first converged root (in
//! ascending `c5 c6`) on it. A branch with none reports its Zero Offset pass with the verdict
//! (out of reach, not converged, out of limits): what a caller shows for an unreachable pose.
//! Converged roots left over — near the θ1 axis the articulated arm has more roots than
//! branches — follow, numbered past the branch count.

use super::scan::RootSet;
use super::{CpeHistory, Solution, Solutions, Solver, MAX_SOLUTIONS};
use crate::pose::Pose;

impl Solver {
    /// Fills `out` from the search's roots (module docs).
    pub(super) fn merge(&self, target: &Pose, roots: &RootSet, out: &mut Solutions) {
        let roots = roots.as_slice();
        let mut taken = [false; MAX_SOLUTIONS];
        for &branch in self.branches() {
            let mut solution = None;
            for (r, root) in roots.iter().enumerate() {
                if taken[r]
                    || usize::from(root.arm) != usize::from(branch.arm)
                    || root.sign != branch.wrist.offset_sign()
                {
                    continue;
                }
                let candidate = self.root_solution(target, root, branch);
                if candidate.converged() {
                    taken[r] = true;
                    solution = Some(candidate);
                    break;
                }
            }
            let solution = solution.unwrap_or_else(|| {
                let pass = self.pass(target, &target.position, branch, self.options.zero_offset_shift);
                let mut history = CpeHistory::default();
                history.push(pass.cpe);
                self.finish(target, branch, &pass, 1, 0, history)
            });
            out.push(solution);
        }
        let mut number = self.branch_count as u32;
        for (r, root) in roots.iter().enumerate() {
            if taken[r] {
                continue;
            }
            for &branch in self.branches() {
                if usize::from(root.arm) != usize::from(branch.arm) || root.sign != branch.wrist.offset_sign()
                {
                    continue;
                }
                let extra = self.root_solution(target, root, branch);
                if extra.converged() {
                    number += 1;
                    out.push(Solution { number, ..extra });
                }
            }
        }
    }
}
