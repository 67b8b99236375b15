//! The complete method: every root of a pose, by a bracketed one-dimensional search.
//!
//! Since the elimination search ([`super::polynomial`]) this grid search is the fallback for a
//! pose whose polynomial vanishes identically, and stays selectable
//! ([`FullSearch::Grid`](super::FullSearch::Grid)) so that the benchmarks measure the two side
//! by side; its turning-point samples and its bracket refinement also serve the elimination
//! where the polynomial does not resolve its roots around the turning point. Its reduction
//! below is the one the elimination starts from.
//!
//! **The reduction.** Eq. B.1's offset `{F P_H} = L (K1, K2, c5 c6)` is `L` times the unit
//! bisector of the forearm axis `z_F` and the hand axis `y_H` (both in {F}), signed by the Table
//! B.1 row: `|z_F + y_H| = 2 |c5 c6|`. So a pose `(R, P)` is reached exactly when
//!
//! ```text
//! P = P_F(q) + k (z_F(q) + y),    y = R e_y,    k = s L / (2 c),    c = |z_F + y| / 2,
//! ```
//!
//! with `s = ±1` the row's offset sign. For a given `c` the unknown `k` is fixed, and the first
//! equation says that the arm, *with its last link lengthened by `k` along `z_F`*, puts its
//! lengthened tip at `w = P − k y`: Section 6's modified Zero Offset with an extension that makes
//! it exact, solved by the arm's closed-form inverse ([`crate::Arm::inverse`]). What remains is
//! one scalar equation in one unknown per arm branch,
//!
//! ```text
//! g(c) = (1 + z_F(c) · y) / 2 − c² = 0,     c ∈ [c_min, 1],
//! ```
//!
//! whose roots are all the poses' solutions on that branch; the wrist then follows from Eq. 7
//! (orientation exact). `c_min` is the smallest `c5 c6` the wrist limits allow.
//!
//! **The search.** `g` is sampled on a fixed grid in the half-angle `acos c` (uniform cells),
//! plus samples placed where `z_F` turns fastest — where `w` passes the base axis (articulated,
//! cylindrical I) or the base (spherical), located in closed form — plus, for the articulated
//! arm, the elbow folds (where the branch's elbow discriminant crosses zero: the two elbow
//! branches meet there, so each is bracketed up to the fold), plus the vertex of any sampled
//! local minimum of `|g|` that a parabola predicts to cross zero (two close roots in one cell).
//! Every sign change is then refined by the Illinois method. Each root is checked like any other
//! solution (CPE, orientation, limits) before it counts. All counts are fixed, so the work per
//! pose is bounded; nothing allocates.

use nalgebra::Vector3;

use super::{CpeHistory, Solution, SolutionStatus, Solver};
use crate::dls::{orientation_error, pose_error};
use crate::jacobian::jacobian_and_pose;
use crate::pose::Pose;
use crate::Joints;
use crate::{Arm, Branch};

/// Grid samples uniform in the half-angle `acos c`, from `c = 1` down to [`C_SPLIT`].
const ANGLE_SAMPLES: usize = 14;
/// Grid samples below [`C_SPLIT`], uniform in `k / (k + R)` (R the arm's size): there the
/// forearm point `w = P − k y` moves by metres while `c` changes by hundredths.
const REACH_SAMPLES: usize = 28;
/// Where the grid changes from the one spacing to the other.
const C_SPLIT: f64 = 0.25;
/// All grid samples.
pub(super) const GRID_SAMPLES: usize = ANGLE_SAMPLES + REACH_SAMPLES + 1;
/// Grid samples per step of a resumable solve (≈ 1 µs of work).
const GRID_CHUNK: usize = 15;
/// Samples around the turning point, in multiples of its width (see [`Arm::turning_point`]).
const TURNING_OFFSETS: [f64; 17] =
    [-64.0, -32.0, -16.0, -8.0, -4.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0];
/// Fold boundaries located per sign (each costs a short root search on the discriminant).
const MAX_FOLDS: usize = 4;
/// Samples between a fold and the sample before it, as fractions of the way in `√distance`.
const FOLD_SAMPLES: [f64; 3] = [0.25, 0.5, 0.75];
/// Close-root searches per sign, and samples each may spend.
const MAX_VERTICES: usize = 6;
const VERTEX_ITERATIONS: u32 = 6;
/// All samples of one sign.
const MAX_SAMPLES: usize =
    GRID_SAMPLES + TURNING_OFFSETS.len() + MAX_FOLDS * (2 + FOLD_SAMPLES.len()) + MAX_VERTICES;
/// Sign changes refined per sign.
pub(super) const MAX_BRACKETS: usize = 24;
/// Illinois iterations per root or fold.
const REFINE_ITERATIONS: u32 = 60;
/// A root whose check misses eps by less than this factor is polished by Newton's method.
const POLISH_BELOW: f64 = 100.0;
/// Newton steps of a polish (quadratic: from 100 eps two reach rounding; a third confirms).
const POLISH_STEPS: u32 = 3;
/// The smallest `c5 c6` ever scanned (the wrist singularity is `c5 c6 = 0`).
pub(super) const MIN_C5C6: f64 = 1e-6;

/// `g` of every arm branch at one `c`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Sample {
    pub(super) c: f64,
    pub(super) g: [f64; 4],
    pub(super) valid: [bool; 4],
    /// The articulated elbow discriminant per shoulder side (its zero is the fold).
    pub(super) margin: [f64; 2],
    /// The fold this sample was placed beside (NaN if none): near it `g` is smooth in
    /// `√|c − fold|`, not in `c`.
    fold: f64,
}

/// What a search for a dip of `|g|` below zero found.
#[derive(Debug, Clone, Copy)]
enum Dip {
    /// A sample where `g` has the other sign.
    Crossed(Sample),
    /// No crossing; the lowest point seen (its search coordinate and sample).
    Touched(f64, Sample),
    /// Nothing usable (unreachable on the way).
    Nothing,
}

/// A sign change of branch `arm`'s `g` between `lo` and `hi` (or, both equal, a touch).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Bracket {
    arm: u8,
    lo: (f64, f64),
    hi: (f64, f64),
    /// The coordinate `g` is smooth in between the two (see [`Coordinate`]).
    coordinate: Coordinate,
}

/// The search for one offset sign: its samples and the brackets found in them.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scan {
    /// In the order taken; `order` lists them by ascending `c`.
    taken: [Sample; MAX_SAMPLES],
    order: [u8; MAX_SAMPLES],
    len: usize,
    pub(super) brackets: [Bracket; MAX_BRACKETS],
    pub(super) bracket_count: usize,
    /// How far the sampling is (see [`Solver::scan_step`]).
    phase: ScanPhase,
    /// The next sample pair (folds) or triple (vertices) to look at, by ascending `c`.
    next: usize,
    /// Folds located or vertex samples added so far in this phase.
    found: usize,
}

/// The phases of one sign's sampling; each [`Solver::scan_step`] runs one phase or one part of
/// it, so that a resumable solve stops between parts of a few microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum ScanPhase {
    /// The grid, [`GRID_CHUNK`] samples per step.
    #[default]
    Grid,
    /// The turning-point samples.
    Turning,
    /// The elbow folds: one sample pair with a fold per step.
    Folds,
    /// The local minima of `|g|`: one examined triple per step.
    Vertices,
    /// Listing the sign changes.
    Brackets,
}

impl Default for Scan {
    fn default() -> Self {
        Self {
            taken: [Sample::default(); MAX_SAMPLES],
            order: [0; MAX_SAMPLES],
            len: 0,
            brackets: [Bracket::default(); MAX_BRACKETS],
            bracket_count: 0,
            phase: ScanPhase::Grid,
            next: 0,
            found: 0,
        }
    }
}

impl Scan {
    /// Makes the next [`Solver::scan_step`] start a new sign's sampling.
    pub(super) fn restart(&mut self) {
        self.phase = ScanPhase::Grid;
        self.next = 0;
    }

    /// Inserts `s` keeping [`Scan::at`] sorted by `c` (moves one byte per later sample).
    fn insert(&mut self, s: Sample) {
        if self.len >= MAX_SAMPLES {
            return;
        }
        self.taken[self.len] = s;
        let mut i = self.len;
        while i > 0 && self.taken[usize::from(self.order[i - 1])].c > s.c {
            self.order[i] = self.order[i - 1];
            i -= 1;
        }
        self.order[i] = self.len as u8;
        self.len += 1;
    }

    /// The `i`-th sample by ascending `c`.
    #[inline]
    fn at(&self, i: usize) -> Sample {
        self.taken[usize::from(self.order[i])]
    }

    /// The lowest point of a dip of `|g|` that does not cross zero, as a bracket of width zero:
    /// on a singular pose (a double root) `g` only touches zero, and the point may still
    /// reproduce the pose within eps (the check decides).
    fn push_touch(&mut self, arm: usize, sample: &Sample) {
        let point = (sample.c, sample.g[arm]);
        self.push_bracket(Bracket { arm: arm as u8, lo: point, hi: point, coordinate: Coordinate::plain() });
    }

    /// Lists the sign changes of every branch's `g` between neighbouring samples.
    fn list_brackets(&mut self, branches: usize) {
        for i in 1..self.len {
            let (a, b) = (self.at(i - 1), self.at(i));
            for arm in 0..branches {
                if a.valid[arm] && b.valid[arm] && (a.g[arm] < 0.0) != (b.g[arm] < 0.0) {
                    let coordinate = Coordinate::for_pair(&a, &b);
                    self.push_bracket(Bracket {
                        arm: arm as u8,
                        lo: (a.c, a.g[arm]),
                        hi: (b.c, b.g[arm]),
                        coordinate,
                    });
                }
            }
        }
    }

    fn push_bracket(&mut self, b: Bracket) {
        if self.bracket_count < MAX_BRACKETS {
            self.brackets[self.bracket_count] = b;
            self.bracket_count += 1;
        }
    }
}

/// The search grid in `c`, ascending: [`REACH_SAMPLES`] from `c_min` to [`C_SPLIT`] uniform in
/// `u = k / (k + scale)` with `k = offset / (2 c)`, then [`ANGLE_SAMPLES`] up to 1 uniform in
/// `acos c`.
pub(super) fn grid(c_min: f64, offset: f64, scale: f64) -> [f64; GRID_SAMPLES] {
    let mut grid = [1.0; GRID_SAMPLES];
    let c_split = C_SPLIT.max(c_min);
    let u_of = |c: f64| {
        let k = offset / (2.0 * c);
        k / (k + scale)
    };
    let (u_lo, u_hi) = (u_of(c_split), u_of(c_min));
    for (i, c) in grid.iter_mut().take(REACH_SAMPLES).enumerate() {
        // i = 0 is c_min (u_hi).
        let u = u_hi + (u_lo - u_hi) * i as f64 / REACH_SAMPLES as f64;
        let k = scale * u / (1.0 - u);
        *c = offset / (2.0 * k);
    }
    let t_split = c_split.acos();
    for j in 0..ANGLE_SAMPLES {
        let t = t_split * (ANGLE_SAMPLES - j) as f64 / ANGLE_SAMPLES as f64;
        grid[REACH_SAMPLES + j] = t.cos();
    }
    grid[GRID_SAMPLES - 1] = 1.0;
    grid
}

/// The hand axis `y = R e_y` of the target (the rotation used as given).
#[inline]
pub(super) fn hand_axis(target: &Pose) -> Vector3<f64> {
    let y: Vector3<f64> = target.rotation.column(1).into();
    let n = y.norm();
    if n > 0.0 {
        y / n
    } else {
        y
    }
}

impl Solver {
    /// `k` for `c` and sign `s`.
    #[inline]
    fn extension(&self, s: f64, c: f64) -> f64 {
        s * self.manipulator.wrist().offset / (2.0 * c)
    }

    /// `g` of every branch at `c`.
    #[inline]
    pub(super) fn sample(
        &self,
        target: &Pose,
        y: &Vector3<f64>,
        s: f64,
        c: f64,
        clamp: Option<usize>,
    ) -> Sample {
        let k = self.extension(s, c);
        let w = target.position - k * y;
        let a = self.manipulator.arm().axis_sample(&w, k, y, clamp);
        let mut g = [0.0; 4];
        for (gi, dot) in g.iter_mut().zip(a.dot) {
            *gi = 0.5 * (1.0 + dot) - c * c;
        }
        Sample { c, g, valid: a.valid, margin: a.margin, fold: f64::NAN }
    }

    /// One part of the sampling for sign `s` (a phase of [`ScanPhase`], or one fold or one
    /// examined local minimum of it); returns true when the sampling is complete and
    /// `scan.brackets` lists the sign changes. Begins a new sign after [`Scan::restart`].
    pub(super) fn scan_step(&self, target: &Pose, s: f64, scan: &mut Scan) -> bool {
        let y = hand_axis(target);
        let branches = self.manipulator.arm().kind().branch_count();
        match scan.phase {
            ScanPhase::Grid => {
                if scan.next == 0 {
                    scan.len = 0;
                    scan.bracket_count = 0;
                }
                debug_assert!(self.grid.windows(2).all(|w| w[0] < w[1]));
                let end = (scan.next + GRID_CHUNK).min(GRID_SAMPLES);
                for &c in &self.grid[scan.next..end] {
                    scan.insert(self.sample(target, &y, s, c, None));
                }
                scan.next = end;
                if end == GRID_SAMPLES {
                    scan.phase = ScanPhase::Turning;
                }
            }
            ScanPhase::Turning => {
                self.sample_turning_point(target, &y, s, scan);
                let articulated = matches!(self.manipulator.arm(), Arm::Articulated { .. });
                scan.phase = if articulated { ScanPhase::Folds } else { ScanPhase::Vertices };
                scan.next = 1;
                scan.found = 0;
            }
            ScanPhase::Folds => {
                if !self.locate_next_fold(target, &y, s, scan) {
                    scan.phase = ScanPhase::Vertices;
                    scan.next = 1;
                    scan.found = 0;
                }
            }
            ScanPhase::Vertices => {
                if !self.sample_next_vertex(target, &y, s, scan, branches) {
                    scan.phase = ScanPhase::Brackets;
                }
            }
            ScanPhase::Brackets => {
                scan.list_brackets(branches);
                scan.restart();
                return true;
            }
        }
        false
    }

    /// Samples `g` where `z_F` turns fastest (see [`Arm::turning_point`]), at
    /// [`TURNING_OFFSETS`] widths around it inside `(c_min, 1)`.
    fn sample_turning_point(&self, target: &Pose, y: &Vector3<f64>, s: f64, scan: &mut Scan) {
        let c_min = self.grid[0];
        if let Some((k0, width)) = self.manipulator.arm().turning_point(&target.position, y) {
            let l = self.manipulator.wrist().offset;
            for j in TURNING_OFFSETS {
                let k = k0 + j * width;
                let c = l / (2.0 * k.abs());
                if k * s > 0.0 && c > c_min && c < 1.0 {
                    scan.insert(self.sample(target, y, s, c, None));
                }
            }
        }
    }

    /// For the elimination search, where `Φ`'s coefficients do not resolve its roots around the
    /// turning point (the caller's test, [`super::elimination::Elimination::unresolved_at`]):
    /// `g` itself is sampled there and its sign changes listed in `scan.brackets` (refined like
    /// the grid search's). There the roots of all branches crowd within a fraction of the
    /// turning width (measured: four within 2.5e-3 in `c`, `|Φ|` at 1e-21 of terms of 1e-2)
    /// and a polynomial's clustered roots move by the fourth root of its coefficients'
    /// rounding. Else `scan` is left empty.
    pub(super) fn turning_brackets(&self, target: &Pose, s: f64, unresolved: bool, scan: &mut Scan) {
        scan.len = 0;
        scan.bracket_count = 0;
        scan.restart();
        if !unresolved {
            return;
        }
        let y = hand_axis(target);
        self.sample_turning_point(target, &y, s, scan);
        scan.list_brackets(self.manipulator.arm().kind().branch_count());
    }

    /// Adds a sample on the next elbow fold crossed between two samples (on the reachable
    /// side, the discriminant clamped to zero), so that each elbow branch is bracketed up to
    /// it; returns false when there is none left (or [`MAX_FOLDS`] are located).
    fn locate_next_fold(&self, target: &Pose, y: &Vector3<f64>, s: f64, scan: &mut Scan) -> bool {
        while scan.next < scan.len && scan.found < MAX_FOLDS {
            let mut i = scan.next;
            let (a, b) = (scan.at(i - 1), scan.at(i));
            let mut located = false;
            for side in 0..2 {
                if (a.margin[side] < 0.0) == (b.margin[side] < 0.0) || scan.found >= MAX_FOLDS {
                    continue;
                }
                let fold = illinois(a.c, a.margin[side], b.c, b.margin[side], |c| {
                    self.sample(target, y, s, c, None).margin[side]
                });
                scan.insert(Sample { fold, ..self.sample(target, y, s, fold, Some(side)) });
                // Near the fold each elbow's g goes as ±√(distance): samples spaced evenly in
                // the square root resolve it.
                let reachable = if a.margin[side] >= 0.0 { a.c } else { b.c };
                for j in FOLD_SAMPLES {
                    let c = fold + (reachable - fold) * j * j;
                    scan.insert(Sample { fold, ..self.sample(target, y, s, c, None) });
                }
                match self.across_fold(target, y, s, side, fold, reachable) {
                    Dip::Crossed(split) => {
                        scan.insert(split);
                        i += 1;
                    }
                    Dip::Touched(x, sample) => {
                        scan.push_touch(if x >= 0.0 { 2 * side } else { 2 * side + 1 }, &sample)
                    }
                    Dip::Nothing => {}
                }
                scan.found += 1;
                located = true;
                i += 1 + FOLD_SAMPLES.len(); // the new samples sit between a and b
            }
            scan.next = i + 1;
            if located {
                return true;
            }
        }
        false
    }

    /// The two elbow branches of one shoulder side meet at the fold and form one smooth curve in
    /// `x = ±√|c − fold|` (one elbow for `x > 0`, the other for `x < 0`); two close roots on
    /// either side of the fold show as a minimum of that curve at `x ≈ 0`. Looks for it from
    /// the fold and the nearest fold samples, like [`Solver::sample_vertices`].
    fn across_fold(
        &self,
        target: &Pose,
        y: &Vector3<f64>,
        s: f64,
        side: usize,
        fold: f64,
        reachable: f64,
    ) -> Dip {
        let direction = if reachable >= fold { 1.0 } else { -1.0 };
        let near = FOLD_SAMPLES[0] * (reachable - fold).abs().sqrt();
        let at = |x: f64| fold + direction * x * x;
        let f0 = self.sample(target, y, s, fold, Some(side));
        let n = self.sample(target, y, s, at(near), None);
        let (e0, e1) = (2 * side, 2 * side + 1);
        let sign = if f0.g[e0] < 0.0 { -1.0 } else { 1.0 };
        let points = [(-near, sign * n.g[e1]), (0.0, sign * f0.g[e0]), (near, sign * n.g[e0])];
        if !(n.valid[e0] && points[0].1 > 0.0 && points[2].1 > 0.0) {
            return Dip::Nothing;
        }
        match parabola_vertex(points[0], points[1], points[2]) {
            Some((_, fv)) if fv < 0.3 * points[1].1 => {}
            _ => return Dip::Nothing,
        }
        Self::minimum_below_zero(points, |x| {
            let sample = self.sample(target, y, s, at(x.abs()), Some(side));
            let arm = if x >= 0.0 { e0 } else { e1 };
            Some((sample, sign * sample.g[arm]))
        })
    }

    /// Where a branch's sampled `|g|` has a local minimum without a sign change that is small
    /// against its neighbours, two close roots may hide in the two cells: successive parabolic
    /// interpolation looks for the minimum (at most [`VERTEX_ITERATIONS`] samples) and keeps
    /// the first sample of the other sign, which splits the cells into two brackets. Examines
    /// sample triples from `scan.next` up to the first that has a minimum; returns false when
    /// none is left (or [`MAX_VERTICES`] samples are added).
    fn sample_next_vertex(
        &self,
        target: &Pose,
        y: &Vector3<f64>,
        s: f64,
        scan: &mut Scan,
        branches: usize,
    ) -> bool {
        while scan.next + 1 < scan.len && scan.found < MAX_VERTICES {
            let i = scan.next;
            let (p, q, r) = (scan.at(i - 1), scan.at(i), scan.at(i + 1));
            let mut split = None;
            let mut touch = None;
            let mut examined = false;
            for arm in 0..branches {
                if !(p.valid[arm] && q.valid[arm] && r.valid[arm]) {
                    continue;
                }
                let (gp, gq, gr) = (p.g[arm], q.g[arm], r.g[arm]);
                let sign = if gq < 0.0 { -1.0 } else { 1.0 };
                let (fp, fq, fr) = (sign * gp, sign * gq, sign * gr);
                if !(fp > 0.0 && fr > 0.0 && fq < fp && fq < fr) {
                    continue;
                }
                examined = true;
                let coordinate = Coordinate::for_samples(&[p, q, r]);
                let points = [(coordinate.x(p.c), fp), (coordinate.x(q.c), fq), (coordinate.x(r.c), fr)];
                let points =
                    if points[0].0 < points[2].0 { points } else { [points[2], points[1], points[0]] };
                // Every sampled local minimum of |g| is examined: a parabola through three
                // samples misjudges the depth of a dip whose sides are not symmetric.
                let dip = Self::minimum_below_zero(points, |x| {
                    let sample = self.sample(target, y, s, coordinate.c(x), None);
                    sample.valid[arm].then_some((sample, sign * sample.g[arm]))
                });
                match dip {
                    Dip::Crossed(sample) => {
                        split = Some(sample);
                        break;
                    }
                    Dip::Touched(_, sample) => touch = Some((arm, sample)),
                    Dip::Nothing => {}
                }
            }
            if let Some((arm, sample)) = touch {
                scan.push_touch(arm, &sample);
            }
            scan.next += 1;
            if let Some(sample) = split {
                scan.insert(sample);
                scan.found += 1;
                scan.next += 1;
            }
            if examined {
                return true;
            }
        }
        false
    }

    /// Successive parabolic interpolation on `f` from three points around a minimum (`f > 0`
    /// at all three, ascending `x`); `eval(x)` samples `f` (None: not reachable there).
    fn minimum_below_zero(
        mut points: [(f64, f64); 3],
        mut eval: impl FnMut(f64) -> Option<(Sample, f64)>,
    ) -> Dip {
        let mut lowest: Option<(f64, Sample, f64)> = None;
        for _ in 0..VERTEX_ITERATIONS {
            let [a, b, c] = points;
            let x = match parabola_vertex(a, b, c) {
                Some((x, _)) if x > a.0 && x < c.0 && x != b.0 => x,
                _ if b.0 - a.0 > c.0 - b.0 => 0.5 * (a.0 + b.0),
                _ => 0.5 * (b.0 + c.0),
            };
            let Some((sample, fx)) = eval(x) else {
                break;
            };
            if fx < 0.0 {
                return Dip::Crossed(sample);
            }
            if lowest.is_none_or(|(_, _, f)| fx < f) {
                lowest = Some((x, sample, fx));
            }
            points = if fx < b.1 {
                if x < b.0 {
                    [a, (x, fx), b]
                } else {
                    [b, (x, fx), c]
                }
            } else if x < b.0 {
                [(x, fx), b, c]
            } else {
                [a, b, (x, fx)]
            };
        }
        match lowest {
            Some((x, sample, _)) => Dip::Touched(x, sample),
            None => Dip::Nothing,
        }
    }

    /// Refines one bracket into a root of `g` (checked later, in [`Solver::root_solution`]).
    pub(super) fn refine(&self, target: &Pose, s: f64, bracket: &Bracket, roots: &mut RootSet) {
        let mut evaluations = 0;
        let y = hand_axis(target);
        let arm = bracket.arm as usize;
        // Near a fold, in √|c − fold|: there `g` is smooth and the root well conditioned.
        let x = &bracket.coordinate;
        let root = illinois(x.x(bracket.lo.0), bracket.lo.1, x.x(bracket.hi.0), bracket.hi.1, |u| {
            evaluations += 1;
            self.sample(target, &y, s, x.c(u), Some(arm / 2)).g[arm]
        });
        let c = x.c(root);
        roots.push(Root { c, sign: s, arm: bracket.arm, evaluations });
    }

    /// The checked solution at a root for one wrist row (of the root's sign).
    pub(super) fn root_solution(&self, target: &Pose, root: &Root, branch: Branch) -> Solution {
        let y = hand_axis(target);
        let inverse = |c: f64| {
            let k = self.extension(root.sign, c);
            self.manipulator.arm().inverse(&(target.position - k * y), usize::from(root.arm), k)
        };
        let mut arm = inverse(root.c);
        // A root on an elbow fold (the elbow straight or folded, as the arm, not the pose, is
        // singular) may round to the unreachable side: step back by a few ulps.
        let mut step = 4.0 * f64::EPSILON * root.c.max(1e-3);
        while arm.clamped && step < 1e-9 {
            for c in [root.c - step, root.c + step] {
                let candidate = inverse(c);
                if !candidate.clamped {
                    arm = candidate;
                    break;
                }
            }
            step *= 4.0;
        }
        let pass = self.complete(target, arm, branch);
        let mut history = CpeHistory::default();
        history.push(pass.cpe);
        let solution = self.finish(target, branch, &pass, 0, root.evaluations, history);
        if solution.status == SolutionStatus::NotConverged && solution.cpe_m < POLISH_BELOW * self.options.eps
        {
            self.polish(target, solution)
        } else {
            solution
        }
    }

    /// Newton's method on all six joints with the Eq. 23 Jacobian, for a root whose check
    /// fell just short of eps. Near an elbow fold the arm's closed form loses precision as the
    /// square root of the distance to the fold (its elbow angle comes from a distance), while
    /// the manipulator's Jacobian, the wrist offset taking part, can be regular there: a pose
    /// with the elbow 5e-8 rad from straight and |det J| = 3e-3 came out at CPE 1.6e-10 m.
    /// Returns the polished solution if it passes the check, else `solution` unchanged.
    fn polish(&self, target: &Pose, solution: Solution) -> Solution {
        let m = &self.manipulator;
        let mut q = solution.joints;
        let mut steps = 0;
        for _ in 0..POLISH_STEPS {
            let (j, reached) = jacobian_and_pose(m, &q);
            let Some(dq) = j.lu().solve(&pose_error(&reached, target)) else {
                return solution;
            };
            for i in 0..6 {
                q[i] += dq[i];
            }
            steps += 1;
        }
        let reached = m.forward(&q);
        let cpe = (reached.position - target.position).norm();
        let orientation = orientation_error(&reached.rotation, &target.rotation).norm();
        let tolerance = self.options.orientation_tolerance + 4.0 * target.orthonormality_error();
        if !(cpe < self.options.eps && orientation < tolerance) {
            return solution;
        }
        let inside = m.wrap_into_limits(&mut q, self.options.limit_tolerance);
        let mut history = solution.history;
        history.push(cpe);
        Solution {
            joints: q,
            cpe_m: cpe,
            orientation_error: orientation,
            search_evaluations: solution.search_evaluations + steps,
            status: if inside { SolutionStatus::Converged } else { SolutionStatus::OutOfLimits },
            history,
            ..solution
        }
    }

    /// Newton's method on all six joints with the Eq. 23 Jacobian, from a converged solution
    /// `joints` of `target`, for at most `steps` steps: a solution that checked within eps (up
    /// to 1e-5 m) comes out at the precision of f64 (pose error below [`REFINED`], about 1e-15 m
    /// in practice: two steps from eps). A controller that follows a moving pose tick by tick
    /// needs this: the solution's own scatter within eps, differenced three times at 1 kHz, is a
    /// jerk far beyond any drive's limit. Stops once the error is below [`REFINED`] or a step no
    /// longer shrinks it; returns `joints` unchanged if the Jacobian is singular or a step makes
    /// the pose error worse. Also returns det J at the joints returned, from the Jacobian the
    /// last step evaluated (what [`jacobian_det`](crate::jacobian_det) gives there), so a
    /// caller that needs both pays for one Jacobian fewer. No allocation.
    pub fn newton_refine(&self, target: &Pose, joints: &Joints, steps: u32) -> Refined {
        let m = &self.manipulator;
        let mut q = *joints;
        let (mut j, reached) = jacobian_and_pose(m, &q);
        let mut error = pose_error(&reached, target);
        for _ in 0..steps {
            if error.norm() < REFINED {
                break;
            }
            let Some(dq) = j.lu().solve(&error) else {
                break;
            };
            let candidate = q + dq;
            let (cj, creached) = jacobian_and_pose(m, &candidate);
            let cerror = pose_error(&creached, target);
            // A NaN error is no improvement either.
            if cerror.norm().partial_cmp(&error.norm()) != Some(std::cmp::Ordering::Less) {
                break;
            }
            (q, j, error) = (candidate, cj, cerror);
        }
        Refined { joints: q, det_j: j.determinant(), error: error.norm() }
    }

    /// The offset signs the admitted wrist rows use (+1 for rows 1 and 4, −1 for rows 2 and 3).
    pub(super) fn signs(&self) -> ([f64; 2], usize) {
        let mut signs = [0.0; 2];
        let mut n = 0;
        for s in [1.0, -1.0] {
            if self.branches().iter().any(|b: &Branch| b.wrist.offset_sign() == s) {
                signs[n] = s;
                n += 1;
            }
        }
        (signs, n)
    }
}

/// The pose error (metres and radians, [`pose_error`]) below which [`Solver::newton_refine`]
/// stops: a few ulps of f64 at the scale of a manipulator (1 m). Scatter of this size,
/// differenced three times at 10 kHz, is below 0.1 rad/s³, far inside any jerk limit.
pub const REFINED: f64 = 1e-14;

/// What [`Solver::newton_refine`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// The refined joints.
    pub joints: Joints,
    /// det J (Eq. 23) at `joints`.
    pub det_j: f64,
    /// The norm of the pose error left at `joints` (`[Δp; ω_err]`, m and rad mixed).
    pub error: f64,
}

/// A root of `g`: `c = c5 c6`, the offset sign and the arm branch.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Root {
    pub(super) c: f64,
    pub(super) sign: f64,
    pub(super) arm: u8,
    /// Evaluations spent refining it.
    pub(super) evaluations: u32,
}

/// The roots found by the search, distinct.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct RootSet {
    items: [Root; super::MAX_SOLUTIONS],
    pub(super) len: usize,
    /// Which roots a branch took (the bookkeeping of [`Solver::merge_branch`]).
    pub(super) taken: [bool; super::MAX_SOLUTIONS],
}

impl RootSet {
    pub(super) fn push(&mut self, root: Root) {
        let known = self.items[..self.len]
            .iter()
            .any(|r| r.arm == root.arm && r.sign == root.sign && (r.c - root.c).abs() < 1e-12);
        if !known && self.len < self.items.len() {
            self.items[self.len] = root;
            self.taken[self.len] = false;
            self.len += 1;
        }
    }

    pub(super) fn as_slice(&self) -> &[Root] {
        &self.items[..self.len]
    }
}

/// The coordinate in which `g` is smooth around three samples: `c`, or `√|c − fold|` beside an
/// elbow fold (where each elbow's `g` goes as ± the square root of the distance).
#[derive(Debug, Clone, Copy)]
struct Coordinate {
    fold: f64,
    /// +1 where the samples lie above the fold in `c`, −1 below.
    side: f64,
}

impl Default for Coordinate {
    fn default() -> Self {
        Self::plain()
    }
}

impl Coordinate {
    /// Plain `c`.
    fn plain() -> Self {
        Self { fold: f64::NAN, side: 1.0 }
    }

    fn for_samples(samples: &[Sample; 3]) -> Self {
        match samples.iter().find(|s| s.fold.is_finite()) {
            Some(f) => {
                let other = samples.iter().find(|s| s.c != f.fold).map_or(f.c, |s| s.c);
                Self { fold: f.fold, side: if other >= f.fold { 1.0 } else { -1.0 } }
            }
            None => Self { fold: f64::NAN, side: 1.0 },
        }
    }

    /// For a bracket: the fold beside which both samples lie, if any.
    fn for_pair(a: &Sample, b: &Sample) -> Self {
        let fold = if a.fold.is_finite() { a.fold } else { b.fold };
        if fold.is_finite() && (a.fold == fold || a.c == fold) && (b.fold == fold || b.c == fold) {
            let other = if a.c != fold { a.c } else { b.c };
            Self { fold, side: if other >= fold { 1.0 } else { -1.0 } }
        } else {
            Self { fold: f64::NAN, side: 1.0 }
        }
    }

    fn x(&self, c: f64) -> f64 {
        if self.fold.is_nan() {
            c
        } else {
            (self.side * (c - self.fold)).max(0.0).sqrt()
        }
    }

    fn c(&self, x: f64) -> f64 {
        if self.fold.is_nan() {
            x
        } else {
            self.fold + self.side * x * x
        }
    }
}

/// The Illinois variant of regula falsi on a bracket `f(a) = fa`, `f(b) = fb` of opposite signs:
/// superlinear, never leaves the bracket. Stops when `f` is exactly zero or the bracket is
/// within a few ulps of its ends, after at most [`REFINE_ITERATIONS`] evaluations; returns the
/// end of the final bracket with the smaller `|f|`.
pub(super) fn illinois(
    mut a: f64,
    mut fa: f64,
    mut b: f64,
    mut fb: f64,
    mut f: impl FnMut(f64) -> f64,
) -> f64 {
    let mut side = 0;
    for _ in 0..REFINE_ITERATIONS {
        if (b - a).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs()) {
            break;
        }
        let denominator = fb - fa;
        let next = if denominator != 0.0 { b - fb * (b - a) / denominator } else { 0.5 * (a + b) };
        // Guard against rounding pushing the estimate out of the bracket.
        let c = if next > a.min(b) && next < a.max(b) { next } else { 0.5 * (a + b) };
        let fc = f(c);
        if fc == 0.0 {
            return c;
        }
        if (fc < 0.0) == (fb < 0.0) {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    // fa and fb may have been halved: compare them by evaluating? No: the ends' true values
    // are not kept, so take the end last moved (the newest estimate).
    if side == 1 {
        a
    } else {
        b
    }
}

/// The vertex `(x, y)` of the parabola through three points with distinct `x`, if it opens.
fn parabola_vertex(p: (f64, f64), q: (f64, f64), r: (f64, f64)) -> Option<(f64, f64)> {
    let (d1, d2) = (q.0 - p.0, r.0 - q.0);
    if d1 <= 0.0 || d2 <= 0.0 {
        return None;
    }
    let s1 = (q.1 - p.1) / d1;
    let s2 = (r.1 - q.1) / d2;
    let a = (s2 - s1) / (d1 + d2);
    if a == 0.0 {
        return None;
    }
    // y = q.1 + b (x − q.0) + a (x − q.0)², with b the slope at q.
    let b = s1 + a * d1;
    let dx = -b / (2.0 * a);
    Some((q.0 + dx, q.1 + b * dx + a * dx * dx))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn illinois_finds_a_root_of_a_cubic_to_machine_precision() {
        let f = |x: f64| (x - 0.3) * (x + 2.0) * (x - 5.0);
        let root = illinois(0.0, f(0.0), 1.0, f(1.0), f);
        assert!((root - 0.3).abs() < 1e-14, "{root}");
    }

    /// From a solution within eps, the refinement reaches f64 precision in at most three steps,
    /// stops there, and its det J is the one at the joints it returns.
    #[test]
    fn newton_refine_reaches_f64_precision_and_reports_det_j_there() {
        use crate::{jacobian_det, paper, ArmKind, SolverOptions};
        let m = paper::manipulator(ArmKind::Articulated);
        let solver = Solver::new(m, SolverOptions::default()).unwrap();
        for k in 0..200 {
            let t = f64::from(k) * 0.37;
            let q = Joints::new(
                0.3 + t.sin(),
                0.6 + 0.3 * (1.3 * t).cos(),
                -1.2 + 0.4 * (0.7 * t).sin(),
                0.4 + 0.9 * (0.5 * t).sin(),
                0.6 * (1.1 * t).cos(),
                0.6 * (0.9 * t).sin(),
            );
            let target = m.forward(&q);
            // A start within 1e-5 of the solution, as POI at eps leaves it.
            let start = q + Joints::from_fn(|i, _| 1e-5 * ((i as f64 + t) * 2.1).sin());
            let refined = solver.newton_refine(&target, &start, 3);
            let error = pose_error(&m.forward(&refined.joints), &target).norm();
            assert!(error < 1e-13, "pose {k}: error {error:e}");
            let det = jacobian_det(&m, &refined.joints);
            assert!(
                (refined.det_j - det).abs() <= 1e-12 * det.abs().max(1.0),
                "pose {k}: {} vs {det}",
                refined.det_j
            );
            // Already refined: nothing moves.
            assert_eq!(solver.newton_refine(&target, &refined.joints, 3).joints, refined.joints);
        }
    }

    #[test]
    fn parabola_vertex_of_a_sampled_quadratic() {
        let f = |x: f64| 2.0 * (x - 0.4).powi(2) + 0.1;
        let (x, y) = parabola_vertex((0.0, f(0.0)), (0.5, f(0.5)), (1.1, f(1.1))).unwrap();
        assert!((x - 0.4).abs() < 1e-12 && (y - 0.1).abs() < 1e-12);
    }
}
