//! The solver: the paper's three methods per branch, and a complete, bounded full solve.
//!
//! Which method runs when, and what it costs (articulated FTS arm unless said; this machine,
//! AMD EPYC, 2 shared vCPUs, pinned, load average ≈ 5 from other builds; the unit costs are
//! means of `cargo bench -p kinematics --bench stages` (each `resume` unit timed, every search
//! on the same 2·10⁴ poses), the whole full solve from `cargo bench -p kinematics --bench
//! workspace` (10⁶ poses, the grid search beside it on each), 2026-12-24; figures and method in
//! `kinematics/BENCHMARKS.md`):
//!
//! | method | module | runs when | work, bounded by | cost |
//! |---|---|---|---|---|
//! | closed form (Section 4.1) | `poi` | `Method::ClosedForm` (Cartesian, cylindrical II) | one pass a branch | < 0.1 µs a branch |
//! | Zero Offset (Section 4.2) | `poi` | `Method::ZeroOffset`; a branch the search found no root on reports it | one pass a branch | < 0.1 µs a branch |
//! | Position/Orientation Iteration (Section 4.3) | `poi` | the tracking tick's fast path ([`Solver::solve_branch`]); the whole POI solve when `complete_search = false` (the paper alone) and on the Cartesian and cylindrical II arms | N passes a branch, the first being the Zero Offset pass (so a POI solution reports ≥ 2 when it iterated) | ≈ 0.1 µs a pass, 2–4 passes |
//! | complete search by elimination (the default, [`FullSearch::Elimination`]): the pose's scalar equation as one polynomial `Φ(c)` in closed form (degree 12 articulated, 6 spherical and cylindrical I), its real roots on `[c_min, 1]` by Bernstein subdivision ([`Isolation::Bernstein`]), one `g` per root to pick its branch, a secant polish on `g` (within 1e-3 of an elbow fold both elbows' roots, in `u` with `c = fold ± u²`) | `elimination`, `isolate`, `polynomial` | every other POI full solve ([`Solver::solve`], or [`Solver::begin`] + [`Solver::resume`]) | per offset sign: `Φ` once (≈ 250 multiply-adds); ≤ 64 subdivisions and ≤ 12 roots × ≤ 60 Newton steps on `Φ`; per root 1 `g` to pick the branch (3 beside a fold) and, per branch polished (≤ 4, usually 1), ≤ 9 `g` (beside a fold ≤ 7 to locate it and ≤ 11 an elbow; ≤ 61 `g` a root); where `Φ` keeps < 6 digits at the turning point, 17 `g` samples there and ≤ 24 brackets × ≤ 60 Illinois steps (the grid search's) | `Φ` and its roots ≈ 1.4 µs a sign (≈ 20 subdivisions and ≈ 8 Newton steps), ≈ 0.14 µs a root polished (2–3 `g`, 3.5 roots a pose); the whole full solve below the table |
//! | complete search on a grid (before; [`FullSearch::Grid`]): `g(c5 c6) = 0` per arm branch bracketed on a fixed grid plus samples placed in closed form (base-axis turning points, elbow folds, local minima), each sign change refined by the Illinois method | `scan` | a pose whose `Φ` vanishes identically (a continuum of solutions; none in 4·10⁶ sampled poses), and when chosen; its turning-point samples and refinement also serve the elimination where `Φ` is unresolved | ≤ 86 samples kept, ≤ 24 brackets × ≤ 60 refinements a sign, whatever the pose | sampling ≈ 3.5 µs (8.5 units, ≈ 0.41 µs each), refinement ≈ 1.5 µs (4.1 brackets) |
//! | root bookkeeping: each branch takes its first checked root, leftover roots are listed after the branches | `roots` | end of a full solve | one check a root | ≈ 0.25 µs a check, 4 a pose (a root's arm and wrist, FK position, angles, limits, orientation; a branch without a root reports its Zero Offset pass) |
//! | Newton refinement of the tick's solution ([`Solver::newton_refine`]) | `scan` | every tracking tick, after the POI branch solve (the daemon's generator follows the target's own derivatives, so the solution must be exact to f64, not within eps); it returns det J from its last Jacobian | ≤ 3 steps in the daemon (`REFINE_STEPS`), each a Jacobian and a 6×6 LU; stops at [`REFINED`] | ≈ 0.7 µs articulated for the daemon's 3 steps (`cargo bench -p kinematics --bench table`, row "Newton refinement"; lower quartile on a loaded host) |
//! | damped least-squares step ([`crate::dls::damped_step`]) | `dls` | a tracking tick whose \|det J\| is below `singularity.det-threshold`, instead of the refined solution | one Jacobian with its FK, one 6×6 solve | ≈ 0.28 µs articulated (same bench, row "damped step") |
//!
//! The whole full solve (workspace bench, 10⁶ poses, median / p99): articulated 3.0 / 6.7 µs by
//! elimination against 6.1 / 11.4 µs by the grid on the same poses; spherical 1.05 / 1.4 against
//! 2.4 / 2.9; cylindrical I 0.8 / 1.2 against 1.9 / 2.9. The longest `resume` unit: 1.25 µs
//! median, 2.4 µs p99.
//!
//! The full solve therefore does a fixed, pose-independent amount of work at most, and returns
//! every root the search finds — near the θ1 axis the articulated arm has more roots than
//! branches, and they are all listed. A solution is marked converged only after checking it:
//! CPE < eps, orientation error below its tolerance, the wrist not singular, every joint inside
//! its limits. A real-time caller spreads a full solve over ticks with a [`SolveJob`]: each
//! [`Solver::resume`] unit ([`Unit`]) is one sign's polynomial and its roots, one root's branch
//! and polish, one bracket's refinement, one branch's or one leftover root's check — or, for
//! the grid search, one part of a sign's sampling (a third of the grid, the turning-point
//! samples, one elbow fold, one local minimum of `|g|`, the bracket list).
//!
//! Nothing here allocates: the results go into a caller-owned [`Solutions`] or [`SolveJob`].

mod elimination;
mod isolate;
mod poi;
mod polynomial;
mod roots;
mod scan;

pub use isolate::Isolation;
pub use scan::{Refined, REFINED};

use crate::arm::ArmKind;
use crate::error::{KinematicsError, Result};
use crate::manipulator::Manipulator;
use crate::pose::Pose;
use crate::wrist::WristFamily;
use crate::Joints;

use isolate::PolyRoots;
use scan::{RootSet, Scan, GRID_SAMPLES, MIN_C5C6};

/// At most 4 arm branches × 4 wrist rows.
pub const MAX_SOLUTIONS: usize = 16;
/// The longest CPE history kept per solution (POI iterations, then the search's result).
pub const MAX_HISTORY: usize = 17;

/// Which of the paper's methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// Section 4.1; only the Cartesian and cylindrical II arms have one.
    ClosedForm,
    /// Section 4.2 (one pass, CPE ≈ L).
    ZeroOffset,
    /// Section 4.3, bounded, completed by the search described in the module docs.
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

/// How a full POI solve finds every root of its scalar equation `g(c) = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FullSearch {
    /// The real roots of the elimination polynomial, by the given root finder, each polished
    /// on `g` (`polynomial`); the default. On the Cartesian and cylindrical II arms (no
    /// search needed) and on a pose whose polynomial vanishes identically, as [`FullSearch::Grid`].
    Elimination(Isolation),
    /// The bracketed grid search (`scan`), which the elimination replaced: kept as the
    /// fallback for degenerate poses and for side-by-side measurement.
    Grid,
}

impl Default for FullSearch {
    /// The elimination with Bernstein subdivision.
    fn default() -> Self {
        FullSearch::Elimination(Isolation::Bernstein)
    }
}

impl FullSearch {
    /// The root finder, or `None` for the grid search.
    fn isolation(self) -> Option<Isolation> {
        match self {
            FullSearch::Elimination(method) => Some(method),
            FullSearch::Grid => None,
        }
    }

    /// Every search, the default first.
    pub const ALL: [FullSearch; 4] = [
        FullSearch::Elimination(Isolation::Bernstein),
        FullSearch::Elimination(Isolation::Sturm),
        FullSearch::Elimination(Isolation::Sampling),
        FullSearch::Grid,
    ];

    /// Parses [`FullSearch::as_str`] names.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.as_str() == s)
    }

    /// A name for tables: `elimination-bernstein`, `grid`, ...
    pub fn as_str(self) -> &'static str {
        match self.isolation() {
            Some(Isolation::Bernstein) => "elimination-bernstein",
            Some(Isolation::Sturm) => "elimination-sturm",
            Some(Isolation::Sampling) => "elimination-sampling",
            None => "grid",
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
    /// Whether the full solve completes the paper's iteration with the complete search (the
    /// module docs; `true`, the default) or is the paper's iteration alone for every branch
    /// (`false`). The search's work is fixed by design, so this is a switch, not a budget.
    pub complete_search: bool,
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
            complete_search: true,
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
    pub(crate) fn push(&mut self, cpe: f64) {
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
    /// Evaluations of the scalar equation `g` and Newton refinement steps spent on this root
    /// after the iteration: the complete search's and [`Solver::newton_refine`]'s (0 for a POI
    /// result).
    pub search_evaluations: u32,
    /// The verdict.
    pub status: SolutionStatus,
    /// CPE after every iteration (POI, then the search's root).
    pub history: CpeHistory,
}

impl Solution {
    /// Whether the checked solution reproduces the pose within limits.
    pub fn converged(&self) -> bool {
        self.status == SolutionStatus::Converged
    }

    pub(crate) const EMPTY: Solution = Solution {
        branch: Branch { arm: 0, wrist: WristFamily::One },
        number: 0,
        joints: Joints::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        cpe_m: f64::INFINITY,
        orientation_error: 0.0,
        iterations: 0,
        search_evaluations: 0,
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

    /// The converged solution nearest to `reference` in joint space
    /// ([`Manipulator::joint_distance`]: revolute joints modulo 2π, prismatic ones as they are).
    pub fn nearest_converged(&self, m: &Manipulator, reference: &Joints) -> Option<&Solution> {
        self.iter().filter(|s| s.converged()).min_by(|a, b| {
            m.joint_distance(&a.joints, reference).total_cmp(&m.joint_distance(&b.joints, reference))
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

/// The solver, built once from a manipulator and options; solving allocates nothing.
#[derive(Debug, Clone)]
pub struct Solver {
    manipulator: Manipulator,
    options: SolverOptions,
    branches: [Branch; MAX_SOLUTIONS],
    branch_count: usize,
    /// The search grid in `c = c5 c6`, ascending (uniform in `acos c`); `grid[0]` is `c_min`.
    grid: [f64; GRID_SAMPLES],
    /// How the full solve searches.
    search: FullSearch,
}

/// A full solve in progress: the target, how far the work has got, and the solutions so far.
/// Preallocated once ([`Default`]) and reused; see [`Solver::begin`] and [`Solver::resume`].
#[derive(Debug, Clone, Default)]
pub struct SolveJob {
    target: Pose,
    stage: Stage,
    cursor: Cursor,
    scan: Scan,
    poly: PolyRoots,
    roots: RootSet,
    solutions: Solutions,
}

/// Where a [`SolveJob`] stands. Each stage is one bounded unit of work.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum Stage {
    /// The POI of branch `n`.
    #[default]
    Iterate,
    /// The elimination polynomial of the current offset sign and its real roots.
    Eliminate,
    /// Root `n` of the polynomial: its branch and its polish on `g`.
    Polish,
    /// Sampling for the current offset sign: one part of it (see `scan`).
    Scan,
    /// Refining bracket `n` of the current sign.
    Refine,
    /// Root bookkeeping: the solution of branch `n`.
    Merge,
    /// Root bookkeeping: root `n`, if no branch took it.
    Extra,
    Done,
}

impl SolveJob {
    /// The target being solved.
    pub fn target(&self) -> &Pose {
        &self.target
    }

    /// Whether the job is complete (then [`SolveJob::solutions`] is the full solve's result).
    pub fn is_done(&self) -> bool {
        self.stage == Stage::Done
    }

    /// The solutions: complete once [`SolveJob::is_done`].
    pub fn solutions(&self) -> &Solutions {
        &self.solutions
    }

    /// What the next [`Solver::resume`] unit will do (for timing the stages).
    pub fn next_unit(&self) -> Unit {
        match self.stage {
            Stage::Iterate => Unit::Iterate,
            Stage::Eliminate => Unit::Eliminate,
            Stage::Polish => Unit::Polish,
            Stage::Scan => Unit::Sample,
            Stage::Refine => Unit::Refine,
            Stage::Merge => Unit::Check,
            Stage::Extra => Unit::Leftover,
            Stage::Done => Unit::Done,
        }
    }
}

/// The kinds of unit a [`SolveJob`] is carried out in (see [`SolveJob::next_unit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Unit {
    /// A branch's POI (or, for a searching solve, the step into the search: no work).
    Iterate,
    /// Building the elimination polynomial of one offset sign and isolating its real roots.
    Eliminate,
    /// One root of the polynomial: picking its branch and polishing it on `g`.
    Polish,
    /// One part of the grid search's sampling.
    Sample,
    /// One bracket of the grid search, refined.
    Refine,
    /// One branch's solution checked at its roots.
    Check,
    /// One root no branch took, checked.
    Leftover,
    /// Nothing: the job is done.
    Done,
}

impl Unit {
    /// Every kind that does work, in the order a job runs them.
    pub const ALL: [Unit; 7] = [
        Unit::Iterate,
        Unit::Eliminate,
        Unit::Polish,
        Unit::Sample,
        Unit::Refine,
        Unit::Check,
        Unit::Leftover,
    ];

    /// Kebab-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Unit::Iterate => "iterate",
            Unit::Eliminate => "eliminate",
            Unit::Polish => "polish",
            Unit::Sample => "grid-sample",
            Unit::Refine => "grid-refine",
            Unit::Check => "check",
            Unit::Leftover => "check-leftover",
            Unit::Done => "done",
        }
    }
}

/// Progress counters inside a [`SolveJob`] (which branch, sign, bracket, root).
#[derive(Debug, Clone, Copy, Default)]
struct Cursor {
    branch: usize,
    sign: usize,
    bracket: usize,
    root: usize,
    /// The polynomial root being polished.
    poly: usize,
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
        let c_min = smallest_c5c6(&manipulator, &branches[..branch_count]);
        let grid = scan::grid(c_min, manipulator.wrist().offset, manipulator.arm().scale());
        Ok(Self { manipulator, options, branches, branch_count, grid, search: FullSearch::default() })
    }

    /// The same solver with another full search (the default is
    /// [`FullSearch::Elimination`] with [`Isolation::Bernstein`]).
    pub fn with_search(&self, search: FullSearch) -> Self {
        Self { search, ..self.clone() }
    }

    /// The full search in use.
    pub fn search(&self) -> FullSearch {
        self.search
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
        Ok(Self::new(self.manipulator, options)?.with_search(self.search))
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

    /// Solves every branch; an unsupported method leaves `out` empty. For the POI this is the
    /// full solve of the module docs, done at once.
    pub fn solve(&self, target: &Pose, method: Method, out: &mut Solutions) {
        out.clear();
        if !self.supports(method) {
            return;
        }
        if method != Method::PositionOrientationIteration {
            for &branch in self.branches() {
                out.push(self.paper_branch(target, method, branch));
            }
            return;
        }
        let mut cursor = Cursor::default();
        let mut stage = Stage::Iterate;
        let mut scan = Scan::default();
        let mut poly = PolyRoots::default();
        let mut roots = RootSet::default();
        while stage != Stage::Done {
            stage = self.unit(target, stage, &mut cursor, &mut scan, &mut poly, &mut roots, out);
        }
    }

    /// One branch by `method`: for the POI, the paper's bounded iteration alone (the tracking
    /// tick's fast path; the complete search runs only in a full solve).
    pub fn solve_branch(&self, target: &Pose, method: Method, branch: Branch) -> Solution {
        self.paper_branch(target, method, branch)
    }

    /// Starts a full POI solve of `target` that [`Solver::resume`] carries out in bounded units
    /// of work, so that a real-time caller can spread it over several periods.
    pub fn begin(&self, job: &mut SolveJob, target: &Pose) {
        job.target = *target;
        job.stage = Stage::Iterate;
        job.cursor = Cursor::default();
        job.scan.restart();
        job.roots.len = 0;
        job.solutions.clear();
    }

    /// Runs units of the job begun by [`Solver::begin`] while `more()` answers true (asked before
    /// each unit, so `|| false` does nothing); returns whether the job is complete, its result
    /// then in [`SolveJob::solutions`]. One unit is a branch's POI, one part of a sign's
    /// sampling (a third of the grid, the turning-point samples, one fold, one local minimum, the bracket list), one bracket's
    /// refinement, one branch's or one leftover root's check: a few microseconds at most (the
    /// workspace benchmark prints the distribution of the longest). Allocates nothing.
    pub fn resume(&self, job: &mut SolveJob, mut more: impl FnMut() -> bool) -> bool {
        while job.stage != Stage::Done && more() {
            let target = job.target;
            job.stage = self.unit(
                &target,
                job.stage,
                &mut job.cursor,
                &mut job.scan,
                &mut job.poly,
                &mut job.roots,
                &mut job.solutions,
            );
        }
        job.stage == Stage::Done
    }

    /// One unit of a full solve; returns the next stage.
    #[allow(clippy::too_many_arguments)] // the parts of a SolveJob, borrowed apart
    fn unit(
        &self,
        target: &Pose,
        stage: Stage,
        cursor: &mut Cursor,
        scan: &mut Scan,
        poly: &mut PolyRoots,
        roots: &mut RootSet,
        out: &mut Solutions,
    ) -> Stage {
        let (signs, sign_count) = self.signs();
        match stage {
            Stage::Iterate => {
                if self.searches() {
                    return self.search_stage();
                }
                out.push(self.iterate(target, self.branches[cursor.branch]));
                cursor.branch += 1;
                if cursor.branch < self.branch_count {
                    Stage::Iterate
                } else {
                    Stage::Done
                }
            }
            Stage::Eliminate => {
                let method = self.search.isolation().unwrap_or(Isolation::Bernstein);
                if !self.eliminate(target, signs[cursor.sign], method, poly) {
                    // Φ ≡ 0: the grid search takes this sign.
                    scan.restart();
                    return Stage::Scan;
                }
                self.turning_brackets(target, signs[cursor.sign], poly.unresolved_turning, scan);
                cursor.poly = 0;
                cursor.bracket = 0;
                self.after_polish(cursor, poly, scan, sign_count)
            }
            Stage::Polish => {
                self.polish_root(target, signs[cursor.sign], &poly.items[cursor.poly], roots);
                cursor.poly += 1;
                self.after_polish(cursor, poly, scan, sign_count)
            }
            Stage::Scan => {
                if !self.scan_step(target, signs[cursor.sign], scan) {
                    return Stage::Scan;
                }
                cursor.bracket = 0;
                self.after_refine(cursor, scan, sign_count)
            }
            Stage::Refine => {
                let bracket = scan.brackets[cursor.bracket];
                self.refine(target, signs[cursor.sign], &bracket, roots);
                cursor.bracket += 1;
                self.after_refine(cursor, scan, sign_count)
            }
            Stage::Merge => {
                self.merge_branch(target, roots, self.branches[cursor.branch], out);
                cursor.branch += 1;
                if cursor.branch < self.branch_count {
                    Stage::Merge
                } else {
                    cursor.root = 0;
                    self.next_extra(cursor, roots)
                }
            }
            Stage::Extra => {
                self.merge_extra(target, roots, cursor.root, out);
                cursor.root += 1;
                self.next_extra(cursor, roots)
            }
            Stage::Done => Stage::Done,
        }
    }

    /// Whether the full solve runs the complete search. Not for the paper's method alone
    /// (`complete_search = false`), and not for the Cartesian and cylindrical II arms, whose
    /// forearm axis is fixed (`z_F = e_z`): there `g` has one root, which the iteration reaches
    /// exactly in two passes.
    fn searches(&self) -> bool {
        self.options.complete_search
            && !matches!(self.manipulator.arm().kind(), ArmKind::Cartesian | ArmKind::CylindricalII)
    }

    /// Whether the search is the elimination: chosen, and the arm has a polynomial.
    fn eliminates(&self) -> bool {
        self.search.isolation().is_some()
            && matches!(
                self.manipulator.arm().kind(),
                ArmKind::Articulated | ArmKind::Spherical | ArmKind::CylindricalI
            )
    }

    /// The first stage of a sign's search.
    fn search_stage(&self) -> Stage {
        if self.eliminates() {
            Stage::Eliminate
        } else {
            Stage::Scan
        }
    }

    /// The stage after a sampling or refinement unit: the next bracket, the next sign, or the
    /// bookkeeping.
    fn after_refine(&self, cursor: &mut Cursor, scan: &Scan, sign_count: usize) -> Stage {
        if cursor.bracket < scan.bracket_count {
            return Stage::Refine;
        }
        self.next_sign(cursor, sign_count)
    }

    /// The stage after an elimination or polish unit: the next root, the turning point's
    /// brackets (if any), the next sign, or the bookkeeping.
    fn after_polish(&self, cursor: &mut Cursor, poly: &PolyRoots, scan: &Scan, sign_count: usize) -> Stage {
        if cursor.poly < poly.len {
            return Stage::Polish;
        }
        self.after_refine(cursor, scan, sign_count)
    }

    /// The next offset sign's search, or the bookkeeping after the last.
    fn next_sign(&self, cursor: &mut Cursor, sign_count: usize) -> Stage {
        cursor.sign += 1;
        if cursor.sign < sign_count {
            self.search_stage()
        } else {
            cursor.branch = 0;
            Stage::Merge
        }
    }

    /// The stage after a branch's or a leftover root's check: the next root no branch took,
    /// or done.
    fn next_extra(&self, cursor: &mut Cursor, roots: &RootSet) -> Stage {
        while cursor.root < roots.len && roots.taken[cursor.root] {
            cursor.root += 1;
        }
        if cursor.root < roots.len {
            Stage::Extra
        } else {
            Stage::Done
        }
    }
}

/// The smallest `c5 c6` the admitted wrist rows reach within the θ5, θ6 limits (row 1 only:
/// with other rows admitted the whole range down to [`MIN_C5C6`] is searched).
fn smallest_c5c6(manipulator: &Manipulator, branches: &[Branch]) -> f64 {
    use std::f64::consts::FRAC_PI_2;
    if branches.iter().any(|b| b.wrist != WristFamily::One) {
        return MIN_C5C6;
    }
    let limits = manipulator.limits().0;
    let reach = |i: usize| {
        let (lo, hi) = (limits[i].min.max(-FRAC_PI_2), limits[i].max.min(FRAC_PI_2));
        lo.abs().max(hi.abs()).min(FRAC_PI_2).cos()
    };
    (reach(4) * reach(5)).max(MIN_C5C6)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper;

    fn articulated() -> Solver {
        let m = paper::manipulator(ArmKind::Articulated);
        Solver::new(m, SolverOptions { eps: 1e-9, ..Default::default() }).unwrap()
    }

    #[test]
    fn a_job_resumed_one_unit_at_a_time_gives_the_full_solve() {
        let solver = articulated();
        let target = solver.manipulator().forward(&Joints::new(0.3, 1.1, -0.9, 0.4, 0.6, -0.5));
        let mut at_once = Solutions::default();
        solver.solve(&target, Method::PositionOrientationIteration, &mut at_once);
        let mut job = SolveJob::default();
        solver.begin(&mut job, &target);
        assert!(!solver.resume(&mut job, || false), "no unit may run when the budget says no");
        let mut ticks = 0;
        while !solver.resume(&mut job, {
            let mut first = true;
            move || std::mem::take(&mut first)
        }) {
            ticks += 1;
            assert!(ticks < 100, "a job must finish in a bounded number of units");
        }
        assert!(ticks > 1, "one unit per call: the job spans several calls");
        assert!(job.is_done());
        // Debug text: NaN fields (orientation not checked) compare equal there.
        assert_eq!(format!("{:?}", job.solutions().as_slice()), format!("{:?}", at_once.as_slice()));
        assert!(at_once.reachable());
    }

    #[test]
    fn a_new_begin_discards_the_job_in_progress() {
        let solver = articulated();
        let far = solver.manipulator().forward(&Joints::new(2.0, 0.4, 1.0, -0.4, 0.2, 0.3));
        let near = solver.manipulator().forward(&Joints::new(0.3, 1.1, -0.9, 0.4, 0.6, -0.5));
        let mut job = SolveJob::default();
        solver.begin(&mut job, &far);
        let mut once = true;
        solver.resume(&mut job, || std::mem::take(&mut once));
        solver.begin(&mut job, &near);
        assert!(solver.resume(&mut job, || true));
        let mut fresh = Solutions::default();
        solver.solve(&near, Method::PositionOrientationIteration, &mut fresh);
        assert_eq!(format!("{:?}", job.solutions().as_slice()), format!("{:?}", fresh.as_slice()));
        assert_eq!(job.target(), &near);
    }

    #[test]
    fn a_pose_beyond_the_articulated_arms_reach_is_reported_unreachable() {
        // (The other arms have unlimited prismatic joints in the paper's manipulators.)
        let solver = articulated();
        let mut target = solver.manipulator().forward(&Joints::new(0.3, 1.1, -0.9, 0.4, 0.6, -0.5));
        target.position *= 3.0; // far beyond L1 + L2 + L3 + L
        let mut out = Solutions::default();
        solver.solve(&target, Method::PositionOrientationIteration, &mut out);
        assert!(!out.reachable(), "{:?}", out.as_slice());
        assert!(out.iter().all(|s| s.status == SolutionStatus::OutOfReach), "{:?}", out.as_slice());
    }
}
