//! The three solution methods of Section 4 and the bounded Position/Orientation Iteration.
//!
//! * **Closed form** (Section 4.1): the Cartesian arm (Eq. 11) and cylindrical II (Eqs. 12–13).
//! * **Zero Offset** (Section 4.2): solve the arm as if `{B P_F} = {B P_H}` (Eq. 14), then the
//!   wrist from Eq. 7; optionally the modified start of Section 6 (the last link lengthened).
//! * **Position/Orientation Iteration** (Section 4.3): start from the zero-offset solution and
//!   repeat arm solve → wrist solve → Eq. 9 update `{B P_F} = {B P_H} − B_F R {F P_H}` until
//!   CPE < eps or `max_iterations`.
//!
//! Beyond the paper, first: a branch is followed by continuity from its zero-offset solution.
//! Where the forearm point passes near the base axis (θ1 of the articulated arm, θ of the
//! spherical arm), the arm inverse's label "θ1 = atan2(Py, Px)" flips to the other side between
//! two iterations; the solver then switches to the label on the other side, so the branch keeps
//! its base angle instead of jumping by π.
//!
//! Second: where the iteration does not converge cleanly — the zero-offset start lies beyond
//! the arm's reach (the arm inverse then projects it onto the reach boundary), a label flip was
//! needed, or an iteration shrank the CPE by less than half — the branch is solved again by
//! continuation in the wrist offset: starting from the branch's zero-offset arm joints (exact for
//! an offset of 0), the offset is raised to L in [`CONTINUATION_STEPS`] steps, each corrected by
//! damped Newton (Levenberg–Marquardt) iterations over the three *arm* joints, with the wrist
//! solved analytically from Eq. 7 at every point: the residual is
//! `r(q_arm) = P_F(q_arm) + s · B_F R(q_arm) {F P_H}(wrist(q_arm)) − {B P_H}`, a 3×3 problem
//! with its Jacobian by finite differences, and the orientation stays exact throughout. This
//! follows the branch's root continuously from the decoupled problem, where the paper's
//! iteration can jump to another root (near the θ1 axis the arm has more roots than branches),
//! and separates the two elbow branches that a clamped start merges. It works on joints rather
//! than on the forearm point because the arm inverse is discontinuous where {F} crosses the θ1
//! axis. The work is bounded: `max_iterations` POI passes, then at most
//! `CONTINUATION_STEPS × CONTINUATION_NEWTON + newton_iterations` Newton iterations of four
//! passes each (tens of µs in the worst case, against 0.1–0.5 µs for the fast path).
//!
//! A solution is marked converged only after checking the result: CPE < eps, orientation error
//! below its tolerance, the wrist not singular, and every joint inside its limits.
//!
//! Nothing here allocates: the results go into a caller-owned [`Solutions`].

use nalgebra::{Matrix3, Vector3};

use crate::arm::{ArmKind, ArmSolution};
use crate::dls::orientation_error;
use crate::error::{KinematicsError, Result};
use crate::manipulator::Manipulator;
use crate::pose::Pose;
use crate::wrist::{Wrist, WristFamily, WristTrig};
use crate::{Arm, Joints};

/// At most 4 arm branches × 4 wrist rows.
pub const MAX_SOLUTIONS: usize = 16;
/// The longest CPE history kept per solution (POI iterations, then the fallback's result).
pub const MAX_HISTORY: usize = 17;

/// Finite-difference step for the Newton fallback, metres.
const FD_STEP: f64 = 1e-7;
/// A POI iteration that shrinks the CPE by less than this factor hands over to continuation.
const STALL_RATIO: f64 = 0.5;
/// Two converged solutions closer than this (rad², angles modulo 2π) are one root.
const SAME_ROOT: f64 = 1e-6;
/// Two elbow branches closer than this (rad²) converged to one root near the fold.
const MERGED: f64 = 1e-6;
/// Steps of the continuation in the wrist offset.
pub const CONTINUATION_STEPS: u32 = 20;
/// Newton iterations per continuation step.
pub const CONTINUATION_NEWTON: u32 = 4;

/// Which of the paper's methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// Section 4.1; only the Cartesian and cylindrical II arms have one.
    ClosedForm,
    /// Section 4.2 (one pass, CPE ≈ L).
    ZeroOffset,
    /// Section 4.3, bounded, with the fallback described in the module docs.
    PositionOrientationIteration,
}

impl Method {
    /// The name used on the command line and in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::ClosedForm => "closed-form",
            Method::ZeroOffset => "zero-offset",
            Method::PositionOrientationIteration => "poi",
        }
    }

    /// Parses [`Method::as_str`] names.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "closed-form" => Some(Method::ClosedForm),
            "zero-offset" => Some(Method::ZeroOffset),
            "poi" => Some(Method::PositionOrientationIteration),
            _ => None,
        }
    }
}

/// Tolerances and bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// ε: CPE below which a solution has converged, metres (> 0).
    pub eps: f64,
    /// N: the bound on POI iterations, the first being the zero-offset pass (≥ 1).
    pub max_iterations: u32,
    /// Newton (LM) iterations allowed for the final correction of the continuation fallback;
    /// 0 = the paper's method only (no fallback).
    pub newton_iterations: u32,
    /// Rotation error (sin of the angle) above which a solution is not accepted. A command
    /// whose matrix is not a rotation (such as the paper's printed Eq. 16) cannot be matched
    /// exactly: the solver adds `4 · max|RᵀR − I|` of the command to this tolerance.
    pub orientation_tolerance: f64,
    /// Section 6's modified Zero Offset: solve the first pass as if the last link were longer
    /// by this much (metres; the paper tries L/2 and L). 0 = the paper's Zero Offset.
    pub zero_offset_shift: f64,
    /// Tolerance on joint limits (rad or m).
    pub limit_tolerance: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            eps: 1e-3,
            max_iterations: 10,
            newton_iterations: 20,
            orientation_tolerance: 1e-6,
            zero_offset_shift: 0.0,
            limit_tolerance: 1e-9,
        }
    }
}

impl SolverOptions {
    /// Checks every option's range.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value, rule| Err(KinematicsError::BadOption { name, value, rule });
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return bad("eps", self.eps, "must be finite and > 0");
        }
        if self.max_iterations < 1 {
            return bad("max_iterations", self.max_iterations.into(), "must be >= 1");
        }
        if self.max_iterations as usize >= MAX_HISTORY {
            // one entry is kept for the fallback
            return bad("max_iterations", self.max_iterations.into(), "must be <= 16");
        }
        if self.newton_iterations > 100 {
            return bad("newton_iterations", self.newton_iterations.into(), "must be <= 100");
        }
        if !(self.orientation_tolerance.is_finite() && self.orientation_tolerance > 0.0) {
            return bad("orientation_tolerance", self.orientation_tolerance, "must be finite and > 0");
        }
        if !self.zero_offset_shift.is_finite() {
            return bad("zero_offset_shift", self.zero_offset_shift, "must be finite");
        }
        if !(self.limit_tolerance.is_finite() && self.limit_tolerance >= 0.0) {
            return bad("limit_tolerance", self.limit_tolerance, "must be finite and >= 0");
        }
        Ok(())
    }
}

/// One solution branch: an arm branch (0-based, the paper's row order) and a Table B.1 row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Branch {
    /// Arm branch, 0-based: for the articulated arm [θ1,+√], [θ1,−√], [θ1+π,+√], [θ1+π,−√].
    pub arm: u8,
    /// Wrist row of Table B.1.
    pub wrist: WristFamily,
}

/// What became of one branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SolutionStatus {
    /// Checked: reproduces the pose within eps, inside the joint limits.
    Converged,
    /// The iteration budget ran out.
    NotConverged,
    /// The arm cannot reach the forearm point this branch needs.
    OutOfReach,
    /// It reproduces the pose but a joint lies outside its limits.
    OutOfLimits,
    /// The wrist is at its singularity (c5 c6 = 0).
    WristSingular,
}

impl SolutionStatus {
    /// Kebab-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            SolutionStatus::Converged => "converged",
            SolutionStatus::NotConverged => "not-converged",
            SolutionStatus::OutOfReach => "out-of-reach",
            SolutionStatus::OutOfLimits => "out-of-limits",
            SolutionStatus::WristSingular => "wrist-singular",
        }
    }
}

/// The CPE after each iteration, in a fixed array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CpeHistory {
    len: usize,
    values: [f64; MAX_HISTORY],
}

impl Default for CpeHistory {
    fn default() -> Self {
        Self { len: 0, values: [0.0; MAX_HISTORY] }
    }
}

impl CpeHistory {
    #[inline]
    fn push(&mut self, cpe: f64) {
        if self.len < MAX_HISTORY {
            self.values[self.len] = cpe;
            self.len += 1;
        }
    }

    /// The CPEs, metres, first iteration first.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// The result for one branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// Which branch.
    pub branch: Branch,
    /// 1-based number: arm branch + 1 for Table B.1 row 1, then on for the other rows.
    pub number: u32,
    /// The joints, revolute ones on their equivalent inside the limits (else in (−π, π]).
    pub joints: Joints,
    /// CPE (Eq. 15) of `joints`, metres.
    pub cpe_m: f64,
    /// Rotation error of `joints` (sin of the angle); NaN when not checked (CPE ≥ eps).
    pub orientation_error: f64,
    /// POI iterations done (the paper's N; the zero-offset pass counts as the first).
    pub iterations: u32,
    /// Newton iterations done after the POI.
    pub newton_iterations: u32,
    /// The verdict.
    pub status: SolutionStatus,
    /// CPE after every iteration (POI, then Newton).
    pub history: CpeHistory,
}

impl Solution {
    /// Whether the checked solution reproduces the pose within limits.
    pub fn converged(&self) -> bool {
        self.status == SolutionStatus::Converged
    }

    const EMPTY: Solution = Solution {
        branch: Branch { arm: 0, wrist: WristFamily::One },
        number: 0,
        joints: Joints::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        cpe_m: f64::INFINITY,
        orientation_error: 0.0,
        iterations: 0,
        newton_iterations: 0,
        status: SolutionStatus::NotConverged,
        history: CpeHistory { len: 0, values: [0.0; MAX_HISTORY] },
    };
}

/// A caller-owned, fixed-capacity set of solutions: the per-solve workspace.
#[derive(Debug, Clone)]
pub struct Solutions {
    len: usize,
    items: [Solution; MAX_SOLUTIONS],
}

impl Default for Solutions {
    fn default() -> Self {
        Self { len: 0, items: [Solution::EMPTY; MAX_SOLUTIONS] }
    }
}

impl Solutions {
    /// The solutions, in branch order.
    pub fn as_slice(&self) -> &[Solution] {
        &self.items[..self.len]
    }

    /// Iterates over the solutions.
    pub fn iter(&self) -> std::slice::Iter<'_, Solution> {
        self.as_slice().iter()
    }

    /// Number of branches solved.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no branch was solved (an unsupported method).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether any branch converged.
    pub fn reachable(&self) -> bool {
        self.iter().any(Solution::converged)
    }

    /// The converged solution nearest to `reference` in joint space (angles compared modulo 2π).
    pub fn nearest_converged(&self, reference: &Joints) -> Option<&Solution> {
        self.iter().filter(|s| s.converged()).min_by(|a, b| {
            joint_distance(&a.joints, reference).total_cmp(&joint_distance(&b.joints, reference))
        })
    }

    /// The solution with the smallest CPE, converged or not.
    pub fn closest(&self) -> Option<&Solution> {
        self.iter().min_by(|a, b| a.cpe_m.total_cmp(&b.cpe_m))
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    fn push(&mut self, s: Solution) {
        if self.len < MAX_SOLUTIONS {
            self.items[self.len] = s;
            self.len += 1;
        }
    }
}

/// Sum of squared joint differences, angles modulo 2π.
fn joint_distance(a: &Joints, b: &Joints) -> f64 {
    (0..6).map(|i| crate::wrap_pi(a[i] - b[i]).powi(2)).sum()
}

/// One pass of arm solve → wrist solve at forearm point `x`.
#[derive(Debug, Clone, Copy)]
struct Pass {
    arm: ArmSolution,
    wrist: WristTrig,
    /// `B_F R {F P_H}`: the wrist's offset in {B}.
    offset: Vector3<f64>,
    /// FK position of the {H} origin.
    reached: Vector3<f64>,
    cpe: f64,
}

/// The solver, built once from a manipulator and options; solving allocates nothing.
#[derive(Debug, Clone)]
pub struct Solver {
    manipulator: Manipulator,
    options: SolverOptions,
    branches: [Branch; MAX_SOLUTIONS],
    branch_count: usize,
}

impl Solver {
    /// Validates the options and lists the branches the joint limits admit.
    pub fn new(manipulator: Manipulator, options: SolverOptions) -> Result<Self> {
        options.validate()?;
        let limits = manipulator.limits().0;
        let mut branches = [Branch { arm: 0, wrist: WristFamily::One }; MAX_SOLUTIONS];
        let mut branch_count = 0;
        for family in WristFamily::ALL {
            let [r5, r6] = family.angle_ranges();
            if !(limits[4].meets_angle_range(r5.0, r5.1) && limits[5].meets_angle_range(r6.0, r6.1)) {
                continue;
            }
            for arm in 0..manipulator.arm().kind().branch_count() {
                branches[branch_count] = Branch { arm: arm as u8, wrist: family };
                branch_count += 1;
            }
        }
        if branch_count == 0 {
            return Err(KinematicsError::NoWristFamily);
        }
        Ok(Self { manipulator, options, branches, branch_count })
    }

    /// The manipulator.
    pub fn manipulator(&self) -> &Manipulator {
        &self.manipulator
    }

    /// The options.
    pub fn options(&self) -> &SolverOptions {
        &self.options
    }

    /// The same solver with other options (validated).
    pub fn with_options(&self, options: SolverOptions) -> Result<Self> {
        Self::new(self.manipulator, options)
    }

    /// The branches solved, in output order.
    pub fn branches(&self) -> &[Branch] {
        &self.branches[..self.branch_count]
    }

    /// Whether `method` applies to this arm.
    pub fn supports(&self, method: Method) -> bool {
        method != Method::ClosedForm
            || matches!(self.manipulator.arm().kind(), ArmKind::Cartesian | ArmKind::CylindricalII)
    }

    /// Solves every branch; an unsupported method leaves `out` empty.
    pub fn solve(&self, target: &Pose, method: Method, out: &mut Solutions) {
        out.clear();
        if !self.supports(method) {
            return;
        }
        if method != Method::PositionOrientationIteration {
            for &branch in self.branches() {
                out.push(self.solve_branch(target, method, branch));
            }
            return;
        }
        // Where a branch needed the fallback, both fallback strategies run; a second distinct
        // root they find is kept and listed after the branches (numbers past the branch count):
        // near the θ1 axis the articulated arm has more roots than branches.
        // The alternates wait in the slots past the branches (no copy of a whole array).
        let mut alternates = 0;
        for &branch in self.branches() {
            let (primary, alternate) = self.iterate(target, branch, CpeHistory::default());
            out.push(primary);
            let slot = self.branch_count + alternates;
            if let (Some(a), true) = (alternate, slot < MAX_SOLUTIONS) {
                out.items[slot] = a;
                alternates += 1;
            }
        }
        self.separate_elbows(target, out);
        alternates += self.near_axis_roots(target, out, alternates);
        let mut number = self.branch_count as u32;
        for k in 0..alternates {
            let alternate = out.items[self.branch_count + k];
            let duplicate =
                out.iter().any(|s| s.converged() && joint_distance(&s.joints, &alternate.joints) < SAME_ROOT);
            if !duplicate {
                number += 1;
                // out.len <= branch_count + k here, so this never overwrites one still waiting.
                out.push(Solution { number, ..alternate });
            }
        }
    }

    /// Solves one branch.
    pub fn solve_branch(&self, target: &Pose, method: Method, branch: Branch) -> Solution {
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
            Method::PositionOrientationIteration => self.iterate(target, branch, history).0,
        }
    }

    /// Within 2 L of the articulated arm's θ1 axis the forearm point can sit on any side of
    /// the axis, and the arm has more roots than branches. Newton is then started from the arm
    /// inverse at forearm points spread around the hand (at distance L: 12 directions at ±30°
    /// elevation, and straight up and down), each label; distinct converged roots wait in the
    /// slots past the branches like the alternates. Bounded: 104 Newton runs, only near the
    /// axis. Returns how many roots it added.
    fn near_axis_roots(&self, target: &Pose, out: &mut Solutions, waiting: usize) -> usize {
        if self.manipulator.arm().kind() != ArmKind::Articulated || self.options.newton_iterations == 0 {
            return 0;
        }
        let l = self.manipulator.wrist().offset;
        let p = target.position;
        if (p.x * p.x + p.y * p.y).sqrt() >= 2.0 * l {
            return 0;
        }
        let arm = self.manipulator.arm();
        let mut added = 0;
        for k in 0..26 {
            let offset = match k {
                24 => Vector3::new(0.0, 0.0, l),
                25 => Vector3::new(0.0, 0.0, -l),
                _ => {
                    // 12 directions at two elevations (±30°).
                    let a = f64::from(k % 12) * std::f64::consts::PI / 6.0;
                    let (c, z) = (0.866 * l, if k < 12 { 0.5 * l } else { -0.5 * l });
                    Vector3::new(c * a.cos(), c * a.sin(), z)
                }
            };
            for &branch in self.branches() {
                let slot = self.branch_count + waiting + added;
                if slot >= MAX_SOLUTIONS {
                    return added;
                }
                let seed = arm.inverse(&(p + offset), branch.arm as usize, 0.0).joints();
                let (_, pass, n) =
                    self.newton(target, seed, branch, 1.0, self.options.newton_iterations, true);
                let mut history = CpeHistory::default();
                history.push(pass.cpe);
                let root = self.finish(target, branch, &pass, 0, n, history);
                let known = |s: &Solution| s.converged() && joint_distance(&s.joints, &root.joints) < MERGED;
                if root.converged()
                    && !out.iter().any(known)
                    && !out.items[self.branch_count..slot].iter().any(known)
                {
                    out.items[slot] = root;
                    added += 1;
                }
            }
        }
        added
    }

    /// Near the elbow fold the two elbow branches of the articulated arm can both converge to
    /// one root. Then the second is solved again by Newton from a few seeds: the other elbow
    /// configuration that reaches the same forearm point, and the found root with its elbow
    /// moved by ±0.01, ±0.03, ±0.1, ±0.3, ±0.6 rad (the coupled fold lies near, not at, the
    /// straight elbow). The same repairs an elbow branch that did not converge while its partner
    /// did, and a pair that both stopped at the fold. Bounded: at most twelve Newton runs per
    /// repair, two repairs per pair.
    fn separate_elbows(&self, target: &Pose, out: &mut Solutions) {
        if self.manipulator.arm().kind() != ArmKind::Articulated || self.options.newton_iterations == 0 {
            return;
        }
        for i in 0..out.len {
            for j in 0..out.len {
                let (a, b) = (&out.items[i], &out.items[j]);
                if !(a.branch.wrist == b.branch.wrist && a.branch.arm ^ 1 == b.branch.arm) {
                    continue;
                }
                let (a, b) = (*a, *b);
                // Repair b from a: b merged with a (j > i only), b did not converge while a did,
                // or neither did (both stuck at the fold: then from a's joints, j > i only).
                let merged = j > i && b.converged() && joint_distance(&a.joints, &b.joints) < MERGED;
                let stuck = j > i && !a.converged() && !b.converged() && a.cpe_m.is_finite();
                if !((a.converged() && (merged || !b.converged())) || stuck)
                    || !self.may_reach(target, b.branch)
                {
                    continue;
                }
                if let Some(other) = self.other_elbow(target, &a, &b) {
                    out.items[j] = other;
                }
            }
        }
    }

    /// A root for `b`'s branch distinct from `a`, by Newton from the other elbow for `a`'s
    /// forearm point and from `a` with its elbow nudged (module docs of `separate_elbows`).
    fn other_elbow(&self, target: &Pose, a: &Solution, b: &Solution) -> Option<Solution> {
        let arm = self.manipulator.arm();
        let found = [a.joints[0], a.joints[1], a.joints[2]];
        let (_, forearm) = arm.forward(&found);
        // The root found may carry either elbow label: both elbows for its forearm point.
        let mirrored = arm.inverse(&forearm, b.branch.arm as usize, 0.0).joints();
        let mirrored_other = arm.inverse(&forearm, a.branch.arm as usize, 0.0).joints();
        let nudged = |d: f64| [found[0], found[1], found[2] + d];
        let seeds = [
            mirrored,
            mirrored_other,
            nudged(0.01),
            nudged(-0.01),
            nudged(0.03),
            nudged(-0.03),
            nudged(0.1),
            nudged(-0.1),
            nudged(0.3),
            nudged(-0.3),
            nudged(0.6),
            nudged(-0.6),
        ];
        for seed in seeds {
            let (_, pass, n) = self.newton(target, seed, b.branch, 1.0, self.options.newton_iterations, true);
            let mut history = b.history;
            history.push(pass.cpe);
            let other = self.finish(target, b.branch, &pass, b.iterations, b.newton_iterations + n, history);
            if other.converged() && joint_distance(&other.joints, &a.joints) > MERGED {
                return Some(Solution { number: b.number, ..other });
            }
        }
        None
    }

    /// The POI for one branch; with the fallback's second distinct root, if it found one.
    fn iterate(
        &self,
        target: &Pose,
        branch: Branch,
        mut history: CpeHistory,
    ) -> (Solution, Option<Solution>) {
        let o = &self.options;
        let mut last = self.pass(target, &target.position, branch, o.zero_offset_shift);
        let mut iterations = 1;
        let mut clean = !last.arm.clamped;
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
                    clean = false;
                }
            }
            iterations += 1;
            history.push(pass.cpe);
            clean &= !pass.arm.clamped && pass.cpe <= STALL_RATIO * last.cpe;
            if pass.cpe < best.cpe {
                best = pass;
            }
            last = pass;
            if !clean && o.newton_iterations > 0 {
                break;
            }
        }
        if (clean && self.accepts(&last)) || o.newton_iterations == 0 || !self.may_reach(target, branch) {
            return (self.finish(target, branch, &last, iterations, 0, history), None);
        }
        // Newton from the best iterate, and continuation in the offset from the branch's
        // zero-offset solution; the first that converges is the branch's solution.
        let best_q = best.arm.joints();
        let (_, polished, n1) = self.newton(target, best_q, branch, 1.0, o.newton_iterations, true);
        let polished = if polished.cpe < last.cpe { polished } else { last };
        let mut continued_history = history;
        let (continued, n2) = self.continuation(target, branch, &mut continued_history);
        history.push(polished.cpe);
        let newton = n1 + n2;
        let a = self.finish(target, branch, &polished, iterations, newton, history);
        let b = self.finish(target, branch, &continued, iterations, newton, continued_history);
        match (a.converged(), b.converged()) {
            (true, true) if joint_distance(&a.joints, &b.joints) > SAME_ROOT => (a, Some(b)),
            (true, _) => (a, None),
            (false, true) => (b, None),
            (false, false) if b.cpe_m < a.cpe_m => (b, None),
            (false, false) => (a, None),
        }
    }

    /// A cheap necessary condition for the branch to have a solution (articulated arm): the
    /// forearm point lies within L of the hand, so its distance from the branch's shoulder must
    /// be within L of the hand's, and the arm reaches only `[|L2 − L3'|, L2 + L3']` from the
    /// shoulder (`L3' = √(L3² + L4²)`). A branch that fails it is out of reach without running
    /// the fallback (which would otherwise spend its whole budget on it).
    fn may_reach(&self, target: &Pose, branch: Branch) -> bool {
        let Arm::Articulated { l1, l2, l3, l4 } = *self.manipulator.arm() else {
            return true;
        };
        let l = self.manipulator.wrist().offset;
        let p = &target.position;
        let horizontal = (p.x * p.x + p.y * p.y).sqrt();
        // Front branches (0, 1) have the shoulder on the hand's side of the θ1 axis.
        let shoulder = if branch.arm < 2 { l1 } else { -l1 };
        let d = ((horizontal - shoulder).powi(2) + p.z * p.z).sqrt();
        let forearm = (l3 * l3 + l4 * l4).sqrt();
        let margin = 1e-9 + self.options.eps;
        d - l <= l2 + forearm + margin && d + l >= (l2 - forearm).abs() - margin
    }

    /// Continuation in the wrist offset from the branch's zero-offset arm joints (module docs).
    fn continuation(&self, target: &Pose, branch: Branch, history: &mut CpeHistory) -> (Pass, u32) {
        let mut q = self.continuation_start(target, branch);
        let mut done = 0;
        for k in 1..=CONTINUATION_STEPS {
            let scale = f64::from(k) / f64::from(CONTINUATION_STEPS);
            let (next, _, n) = self.newton(target, q, branch, scale, CONTINUATION_NEWTON, true);
            q = next;
            done += n;
        }
        let (_, pass, n) = self.newton(target, q, branch, 1.0, self.options.newton_iterations, true);
        history.push(pass.cpe);
        (pass, done + n)
    }

    /// The branch's zero-offset arm joints. Where the point is beyond reach, the two elbow
    /// branches would start from the same clamped pose and follow one path; the start is then
    /// taken at the point pulled toward the base until reachable, which keeps each elbow on its
    /// own side.
    fn continuation_start(&self, target: &Pose, branch: Branch) -> [f64; 3] {
        let arm = self.manipulator.arm();
        let mut start = arm.inverse(&target.position, branch.arm as usize, 0.0);
        if let (true, Arm::Articulated { l1, .. }) = (start.clamped, arm) {
            let (c1, s1) = start.base_direction().unwrap_or((1.0, 0.0));
            let shoulder = Vector3::new(l1 * c1, l1 * s1, 0.0);
            for k in [0.995, 0.98, 0.95, 0.9, 0.8] {
                let pulled = shoulder + k * (target.position - shoulder);
                let candidate = arm.inverse(&pulled, branch.arm as usize, 0.0);
                if !candidate.clamped {
                    start = candidate;
                    break;
                }
            }
        }
        start.joints()
    }

    /// Levenberg–Marquardt over the arm joints for the problem with the offset scaled by
    /// `scale`, the wrist solved analytically at each point. Stops when the (scaled) CPE is
    /// below eps/10 for `scale < 1`, or below eps for `scale = 1`. Without `monotone` every
    /// Gauss–Newton step is taken (a continuation corrector: the path may first move uphill);
    /// with it, a step must lower the CPE and the damping adapts.
    fn newton(
        &self,
        target: &Pose,
        mut q: [f64; 3],
        branch: Branch,
        scale: f64,
        max_iterations: u32,
        monotone: bool,
    ) -> ([f64; 3], Pass, u32) {
        let goal = if scale < 1.0 { 0.1 * self.options.eps } else { self.options.eps };
        let mut pass = self.pass_at_joints(target, &q, branch, scale);
        let mut mu = 1e-12;
        let mut done = 0;
        while done < max_iterations && pass.cpe >= goal {
            done += 1;
            let residual = pass.reached - target.position;
            let mut jac = Matrix3::zeros();
            for i in 0..3 {
                let mut qp = q;
                qp[i] += FD_STEP;
                let moved = self.pass_at_joints(target, &qp, branch, scale);
                jac.set_column(i, &((moved.reached - pass.reached) / FD_STEP));
            }
            let jtj = jac.transpose() * jac;
            let g = jac.transpose() * residual;
            let mut improved = false;
            for _ in 0..6 {
                let a = jtj + Matrix3::identity() * mu;
                let Some(step) = a.cholesky().map(|c| c.solve(&g)) else {
                    mu = (mu * 10.0).max(1e-9);
                    continue;
                };
                let qt = [q[0] - step[0], q[1] - step[1], q[2] - step[2]];
                let trial = self.pass_at_joints(target, &qt, branch, scale);
                if trial.cpe < pass.cpe || !monotone {
                    q = qt;
                    pass = trial;
                    mu = (mu * 0.1).max(1e-15);
                    improved = true;
                    break;
                }
                mu = (mu * 10.0).max(1e-9);
            }
            if !improved {
                break;
            }
        }
        (q, pass, done)
    }

    /// The arm at joints `q`, then the wrist from Eq. 7, with the offset scaled by `scale`.
    #[inline]
    fn pass_at_joints(&self, target: &Pose, q: &[f64; 3], branch: Branch, scale: f64) -> Pass {
        self.complete(target, self.manipulator.arm().at(q), branch, scale)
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

    /// Arm inverse at `x`, wrist inverse from Eq. 7, FK position.
    #[inline]
    fn pass(&self, target: &Pose, x: &Vector3<f64>, branch: Branch, extension: f64) -> Pass {
        let arm = self.manipulator.arm().inverse(x, branch.arm as usize, extension);
        self.complete(target, arm, branch, 1.0)
    }

    /// The wrist from Eq. 7 for an arm solution, and the FK position reached.
    #[inline]
    fn complete(&self, target: &Pose, arm: ArmSolution, branch: Branch, scale: f64) -> Pass {
        let r = arm.rotation.transpose() * target.rotation;
        let wrist = Wrist::inverse(&r).on_family(branch.wrist);
        let offset = scale * (arm.rotation * self.manipulator.wrist().position(&wrist));
        let reached = arm.position + offset;
        let cpe = (target.position - reached).norm();
        Pass { arm, wrist, offset, reached, cpe }
    }

    #[inline]
    fn accepts(&self, pass: &Pass) -> bool {
        // `reached` is the FK of the joints returned, so a clamped arm that reproduces the pose
        // (a pose on the reach boundary) is a solution.
        pass.cpe < self.options.eps
    }

    fn finish(
        &self,
        target: &Pose,
        branch: Branch,
        pass: &Pass,
        iterations: u32,
        newton_iterations: u32,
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
        let per_family = self.manipulator.arm().kind().branch_count() as u32;
        Solution {
            branch,
            number: branch.wrist.index() as u32 * per_family + branch.arm as u32 + 1,
            joints,
            cpe_m: pass.cpe,
            orientation_error,
            iterations,
            newton_iterations,
            status,
            history,
        }
    }
}
