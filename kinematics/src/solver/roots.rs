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
use super::{CpeHistory, Solution, Solutions, Solver};
use crate::pose::Pose;
use crate::Branch;

impl Solver {
    /// Gives `branch` (the next in output order, `out.len()` of them done) its solution: the
    /// first converged root on it not taken yet, else its Zero Offset pass with the verdict.
    /// The roots used are marked taken.
    pub(super) fn merge_branch(
        &self,
        target: &Pose,
        roots: &mut RootSet,
        branch: Branch,
        out: &mut Solutions,
    ) {
        for r in 0..roots.len {
            let root = roots.as_slice()[r];
            if roots.taken[r]
                || usize::from(root.arm) != usize::from(branch.arm)
                || root.sign != branch.wrist.offset_sign()
            {
                continue;
            }
            let candidate = self.root_solution(target, &root, branch);
            if candidate.converged() {
                roots.taken[r] = true;
                out.push(candidate);
                return;
            }
        }
        let pass = self.pass(target, &target.position, branch, self.options.zero_offset_shift);
        let mut history = CpeHistory::default();
        history.push(pass.cpe);
        out.push(self.finish(target, branch, &pass, 1, 0, history));
    }

    /// Lists root `r`, if no branch took it, once for each wrist row of its sign where it
    /// converges, numbered past the solutions before it.
    pub(super) fn merge_extra(&self, target: &Pose, roots: &RootSet, r: usize, out: &mut Solutions) {
        let root = &roots.as_slice()[r];
        if roots.taken[r] {
            return;
        }
        for &branch in self.branches() {
            if usize::from(root.arm) != usize::from(branch.arm) || root.sign != branch.wrist.offset_sign() {
                continue;
            }
            let extra = self.root_solution(target, root, branch);
            if extra.converged() {
                let number = out.len() as u32 + 1;
                out.push(Solution { number, ..extra });
            }
        }
    }
}
