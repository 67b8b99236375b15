//! Root bookkeeping at the end of a full solve: one solution per branch in the paper's order,
//! then the roots no branch claimed.
//!
//! * A branch whose POI converged keeps it (the paper's result, with its iteration count and
//!   CPE history); the search's root at the same joints is thereby accounted for. If it
//!   converged onto a root that an earlier branch already holds (two elbow labels meeting near
//!   the fold, or a label flip at the θ1 axis), it takes the search's unclaimed root of its own
//!   branch instead, when there is one.
//! * A branch whose POI did not converge takes the search's unclaimed root of its own branch
//!   nearest to the POI's last iterate (keeping the POI's history, the root's CPE appended).
//! * Roots still unclaimed — near the θ1 axis the articulated arm has more roots than branches —
//!   follow, numbered past the branch count.

use super::scan::RootSet;
use super::{joint_distance, Solution, Solutions, Solver, MAX_SOLUTIONS, SAME_ROOT};

/// A POI result and a search root closer than `(MATCH_PER_EPS · eps)²` (rad², angles modulo
/// 2π, at least [`MATCH_FLOOR`]) are the same root: the POI stops at CPE < eps, the search
/// refines to rounding, and joints move by up to ~100 eps per metre of CPE near singularities.
const MATCH_PER_EPS: f64 = 200.0;
const MATCH_FLOOR: f64 = 1e-10;

impl Solver {
    /// Merges the search's roots into the POI results `out[..branch_count]` (module docs).
    pub(super) fn merge(&self, roots: &RootSet, out: &mut Solutions) {
        let roots = roots.as_slice();
        let mut claimed = [false; MAX_SOLUTIONS];
        let branch_count = out.len.min(self.branch_count);
        let matched = (MATCH_PER_EPS * self.options.eps).powi(2).max(MATCH_FLOOR);
        for i in 0..branch_count {
            let poi = out.items[i];
            let held_before =
                |s: &Solution| s.converged() && joint_distance(&s.joints, &poi.joints) < SAME_ROOT;
            if poi.converged() && !out.items[..i].iter().any(held_before) {
                if let Some(r) = nearest(roots, &claimed, &poi, |_| true) {
                    if joint_distance(&roots[r].joints, &poi.joints) < matched {
                        claimed[r] = true;
                    }
                }
                continue;
            }
            // Not converged, or a duplicate of an earlier branch: the branch's own root.
            if let Some(r) = nearest(roots, &claimed, &poi, |root| root.branch == poi.branch) {
                claimed[r] = true;
                let mut history = poi.history;
                history.push(roots[r].cpe_m);
                out.items[i] =
                    Solution { number: poi.number, iterations: poi.iterations, history, ..roots[r] };
            }
        }
        // Claim roots matched by converged POI results that were duplicates and kept theirs.
        for (r, root) in roots.iter().enumerate() {
            let poi_result = |s: &Solution| s.converged() && s.newton_iterations == 0;
            if !claimed[r]
                && out.items[..branch_count]
                    .iter()
                    .any(|s| poi_result(s) && joint_distance(&s.joints, &root.joints) < matched)
            {
                claimed[r] = true;
            }
        }
        let mut number = self.branch_count as u32;
        for (r, root) in roots.iter().enumerate() {
            if !claimed[r] {
                number += 1;
                out.push(Solution { number, ..*root });
            }
        }
    }
}

/// The unclaimed root accepted by `filter` nearest to `to`'s joints.
fn nearest(
    roots: &[Solution],
    claimed: &[bool; MAX_SOLUTIONS],
    to: &Solution,
    filter: impl Fn(&Solution) -> bool,
) -> Option<usize> {
    roots
        .iter()
        .enumerate()
        .filter(|(r, root)| !claimed[*r] && filter(root))
        .min_by(|(_, a), (_, b)| {
            joint_distance(&a.joints, &to.joints).total_cmp(&joint_distance(&b.joints, &to.joints))
        })
        .map(|(r, _)| r)
}
