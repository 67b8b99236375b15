//! The real roots of a polynomial of degree ≤ 12 on an interval, with fixed, allocation-free
//! work: the root finder behind the elimination search ([`super::elimination`]).
//!
//! Three methods, measured side by side by `cargo bench -p kinematics --bench stages`
//! (the numbers are in the solver's module table and `kinematics/BENCHMARKS.md`):
//!
//! * [`Isolation::Bernstein`] (the one the solver uses): the polynomial in the Bernstein basis of
//!   the interval; by Descartes' rule the sign changes of the coefficients bound the number of
//!   roots (0: none, 1: exactly one); subdivide by de Casteljau at the midpoint until each piece
//!   has 0 or 1, then refine each root by the Illinois method on the exact polynomial. The
//!   Bernstein basis is well conditioned on the interval, the count is exact for simple roots,
//!   and the work is bounded: at most [`MAX_SPLITS`] subdivisions, at most [`MAX_DEPTH`] deep;
//!   a piece still ambiguous at that depth (two roots within 2⁻³⁰ of the interval, a double
//!   root of a singular pose, or a complex pair that close to it) is returned as a touching
//!   root at the piece's smallest `|Φ|`, for the check to decide.
//! * [`Isolation::Sturm`]: the Sturm sequence (Φ, Φ′, −rem, …) counts the distinct real roots
//!   in any interval; bisect until each interval holds one, then Illinois. Exact in exact
//!   arithmetic; in f64 the remainders of a degree-12 sequence lose digits, which shows as
//!   wrong counts on a few poses in a thousand (measured in the bench).
//! * [`Isolation::Sampling`]: Φ and Φ′ at [`SAMPLES`] fixed points; each sign change of Φ is
//!   refined, and where Φ′ changes sign without Φ doing so, the extremum between is located
//!   and, if Φ crosses there, both roots are taken. Misses three roots in one cell.
//!
//! Each returns the roots ascending, each with a bracket of Φ (or a touching point).

use super::elimination::{horner, Coefficients, DEGREE};
use super::scan::illinois;

/// Subdivisions of the Bernstein method per interval, at most.
pub(super) const MAX_SPLITS: usize = 64;
/// The deepest subdivision (pieces of width 2⁻³⁰ of the interval).
pub(super) const MAX_DEPTH: u32 = 30;
/// The sampling method's points.
pub(super) const SAMPLES: usize = 48;
/// Roots kept per interval (a degree-12 polynomial has at most 12).
pub(super) const MAX_ROOTS: usize = DEGREE;

/// Which root finder isolates the real roots of the elimination polynomial (see the module
/// docs of `solver::isolate`); selectable so that the stage benchmark can compare them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isolation {
    /// Descartes' rule on Bernstein coefficients, de Casteljau subdivision (the default).
    Bernstein,
    /// Sturm sequence and bisection.
    Sturm,
    /// Fixed samples of Φ and Φ′, Illinois on each sign change.
    Sampling,
}

impl Isolation {
    /// All three, the default first.
    pub const ALL: [Isolation; 3] = [Isolation::Bernstein, Isolation::Sturm, Isolation::Sampling];

    /// Kebab-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Isolation::Bernstein => "bernstein",
            Isolation::Sturm => "sturm",
            Isolation::Sampling => "sampling",
        }
    }
}

/// One real root of Φ: its refined position and what isolated it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct PolyRoot {
    /// The root (or the touching point), refined on Φ.
    pub(super) c: f64,
    /// A bracket of Φ around it (`lo = hi = c` for a touching point).
    pub(super) lo: f64,
    pub(super) hi: f64,
    /// Φ does not change sign here: two roots too close to separate, or a near miss.
    pub(super) touching: bool,
}

/// The roots of one interval, ascending.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PolyRoots {
    pub(super) items: [PolyRoot; MAX_ROOTS],
    pub(super) len: usize,
    /// Polynomial evaluations (or de Casteljau subdivisions) spent: the bench reports them.
    pub(super) work: u32,
    /// The polynomial has too few significant digits where the forearm point passes the base
    /// axis: `g` is sampled there too (set by the caller).
    pub(super) unresolved_turning: bool,
}

impl PolyRoots {
    fn push(&mut self, r: PolyRoot) {
        if self.len < MAX_ROOTS {
            self.items[self.len] = r;
            self.len += 1;
        }
    }

    #[cfg(test)]
    pub(super) fn as_slice(&self) -> &[PolyRoot] {
        &self.items[..self.len]
    }

    fn sort(&mut self) {
        self.items[..self.len].sort_unstable_by(|a, b| a.c.total_cmp(&b.c));
    }
}

/// The real roots of `a` (degree `n`, ascending coefficients) in `[lo, hi]` by `method`.
pub(super) fn roots(method: Isolation, a: &Coefficients, n: usize, lo: f64, hi: f64) -> PolyRoots {
    let mut out = PolyRoots::default();
    match method {
        Isolation::Bernstein => bernstein(a, n, lo, hi, &mut out),
        Isolation::Sturm => sturm(a, n, lo, hi, &mut out),
        Isolation::Sampling => sampling(a, n, lo, hi, &mut out),
    }
    out.sort();
    out
}

/// Refines a bracket `[a, b]` of the polynomial with opposite signs at its ends.
fn refine(p: &[f64], a: f64, fa: f64, b: f64, _fb: f64, out: &mut PolyRoots) {
    let (c, evaluations) = newton_in_bracket(p, a, fa, b);
    out.work += evaluations;
    out.push(PolyRoot { c, lo: a.min(b), hi: a.max(b), touching: false });
}

/// Newton's method kept inside a bracket (`p(a)`, `p(b)` of opposite signs): a step that
/// would leave the bracket, or that does not halve it in two steps, is a bisection instead.
/// Quadratic near a simple root, never worse than bisection; stops when `p` is within the
/// rounding of its own evaluation (the sign no longer means anything) or the step is below
/// 1e-13 relative (the polish on `g` takes it from there), after at most [`REFINE_STEPS`]
/// evaluations of `p` and `p′` (one Horner pass for both). Returns the root and the
/// evaluations.
fn newton_in_bracket(p: &[f64], a: f64, fa: f64, b: f64) -> (f64, u32) {
    let (mut lo, mut hi) = if fa < 0.0 { (a, b) } else { (b, a) }; // p(lo) < 0 < p(hi)
    let mut x = 0.5 * (a + b);
    let mut width = (b - a).abs();
    let mut previous_width = 2.0 * width;
    let noise = 4.0 * p.len() as f64 * f64::EPSILON;
    for evaluations in 1..=REFINE_STEPS {
        let (f, df, size) = horner_with_derivative(p, x);
        if f.abs() <= noise * size {
            return (x, evaluations);
        }
        if f < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - f / df;
        let inside = (newton - lo) * (newton - hi) < 0.0;
        let next = if inside && 2.0 * (newton - x).abs() < previous_width { newton } else { 0.5 * (lo + hi) };
        previous_width = width;
        width = (next - x).abs();
        if width <= 1e-13 * next.abs().max(1e-3) {
            return (next, evaluations);
        }
        x = next;
    }
    (x, REFINE_STEPS)
}

/// Refinement steps per root, at most (bisection alone narrows a unit bracket to 1e-18 in 60).
pub(super) const REFINE_STEPS: u32 = 60;

/// `(p(x), p′(x), Σ|aᵢ| |x|ⁱ)` in one Horner pass (the last bounds the rounding of the first).
#[inline]
fn horner_with_derivative(p: &[f64], x: f64) -> (f64, f64, f64) {
    let mut f = 0.0f64;
    let mut df = 0.0f64;
    let mut size = 0.0f64;
    let ax = x.abs();
    for &a in p.iter().rev() {
        df = df * x + f;
        f = f * x + a;
        size = size * ax + a.abs();
    }
    (f, df, size)
}

/// `(n choose k)` for n ≤ 12.
const fn binomials() -> [[f64; DEGREE + 1]; DEGREE + 1] {
    let mut t = [[0.0; DEGREE + 1]; DEGREE + 1];
    let mut n = 0;
    while n <= DEGREE {
        t[n][0] = 1.0;
        let mut k = 1;
        while k <= n {
            t[n][k] = t[n - 1][k - 1] + if k < n { t[n - 1][k] } else { 0.0 };
            k += 1;
        }
        n += 1;
    }
    t
}
const BINOMIAL: [[f64; DEGREE + 1]; DEGREE + 1] = binomials();

/// `C(k, i) / C(n, i)` for the two degrees in use (12 and 6), `[k][i]`: the power-to-Bernstein
/// conversion without a division.
const fn ratios(n: usize) -> [[f64; DEGREE + 1]; DEGREE + 1] {
    let mut t = [[0.0; DEGREE + 1]; DEGREE + 1];
    let mut k = 0;
    while k <= n {
        let mut i = 0;
        while i <= k {
            t[k][i] = BINOMIAL[k][i] / BINOMIAL[n][i];
            i += 1;
        }
        k += 1;
    }
    t
}
const RATIOS_12: [[f64; DEGREE + 1]; DEGREE + 1] = ratios(12);
const RATIOS_6: [[f64; DEGREE + 1]; DEGREE + 1] = ratios(6);

/// Sign changes of a coefficient list (zeros skipped).
fn variations(b: &[f64]) -> u32 {
    let mut count = 0;
    let mut last = 0.0;
    for &x in b {
        if x != 0.0 {
            if last != 0.0 && (x < 0.0) != (last < 0.0) {
                count += 1;
            }
            last = x;
        }
    }
    count
}

/// A piece of the Bernstein subdivision: `L` coefficients (degree `L − 1`) on `[t0, t1]` (in
/// the interval's unit coordinate) and its depth.
#[derive(Debug, Clone, Copy)]
struct Piece<const L: usize> {
    b: [f64; L],
    t0: f64,
    t1: f64,
    depth: u32,
}

/// See [`Isolation::Bernstein`]: degree 12 or 6, each with its own unrolled subdivision.
fn bernstein(a: &Coefficients, n: usize, lo: f64, hi: f64, out: &mut PolyRoots) {
    match n {
        12 => bernstein_of::<13>(a, lo, hi, &RATIOS_12, out),
        6 => bernstein_of::<7>(a, lo, hi, &RATIOS_6, out),
        _ => {
            // Not used by the solver (its polynomials are of degree 12 or 6): the degree-12
            // path with the leading coefficients zero.
            bernstein_of::<13>(a, lo, hi, &RATIOS_12, out)
        }
    }
}

fn bernstein_of<const L: usize>(
    a: &Coefficients,
    lo: f64,
    hi: f64,
    ratio: &[[f64; DEGREE + 1]; DEGREE + 1],
    out: &mut PolyRoots,
) {
    let n = L - 1;
    let p = &a[..L];
    let width = hi - lo;
    // p(lo + width t) in powers of t: Taylor shift by lo (Horner, O(n²)), then scale.
    let mut s = [0.0; L];
    s.copy_from_slice(p);
    for i in 0..n {
        for j in (i..n).rev() {
            s[j] += s[j + 1] * lo;
        }
    }
    let mut scale = 1.0;
    for x in &mut s {
        *x *= scale;
        scale *= width;
    }
    // Bernstein coefficients: b_k = Σ_{i ≤ k} C(k, i) / C(n, i) s_i.
    let mut b = [0.0; L];
    for (k, bk) in b.iter_mut().enumerate() {
        let mut sum = 0.0;
        for i in 0..=k {
            sum += ratio[k][i] * s[i];
        }
        *bk = sum;
    }
    let at = |t: f64| lo + width * t;
    // Depth-first: the stack holds at most one piece per level.
    let mut stack = [Piece { b, t0: 0.0, t1: 1.0, depth: 0 }; MAX_DEPTH as usize + 2];
    let mut top = 1;
    let mut splits = 0;
    while top > 0 {
        top -= 1;
        let piece = stack[top];
        let bs = &piece.b;
        let v = variations(bs);
        if v == 0 {
            continue;
        }
        let (c0, c1) = (at(piece.t0), at(piece.t1));
        let (f0, f1) = (bs[0], bs[n]);
        if v == 1 && (f0 < 0.0) != (f1 < 0.0) && f0 != 0.0 && f1 != 0.0 {
            refine(p, c0, horner(p, c0), c1, horner(p, c1), out);
            continue;
        }
        if piece.depth >= MAX_DEPTH || splits >= MAX_SPLITS || top + 2 > stack.len() {
            touching_point(p, c0, c1, out);
            continue;
        }
        // de Casteljau at the midpoint: the left piece's coefficients are the first entries of
        // each row, the right's the last.
        splits += 1;
        out.work += 1;
        let mut row = piece.b;
        let mut left = [0.0; L];
        let mut right = [0.0; L];
        left[0] = row[0];
        right[n] = row[n];
        for r in 1..L {
            for j in 0..L - r {
                row[j] = 0.5 * (row[j] + row[j + 1]);
            }
            left[r] = row[0];
            right[n - r] = row[n - r];
        }
        let mid = 0.5 * (piece.t0 + piece.t1);
        let depth = piece.depth + 1;
        // A root exactly at the midpoint is its own root.
        if left[n] == 0.0 {
            out.push(PolyRoot { c: at(mid), lo: at(mid), hi: at(mid), touching: false });
        }
        // Sign changes that vanish on subdivision: a pair of roots closer than Φ resolves (two
        // branches' roots nearly coinciding, or a double root of a singular pose), or a complex
        // pair near the axis. Where |Φ| comes down to its rounding, that is a candidate.
        if variations(&left) == 0 && variations(&right) == 0 {
            near_double_root(p, c0, c1, out);
            continue;
        }
        stack[top] = Piece { b: right, t0: mid, t1: piece.t1, depth };
        stack[top + 1] = Piece { b: left, t0: piece.t0, t1: mid, depth };
        top += 2;
    }
}

/// A piece that could not be resolved: the point of smallest `|Φ|` among a few, as a touch.
fn touching_point(p: &[f64], c0: f64, c1: f64, out: &mut PolyRoots) {
    let mut best = (f64::INFINITY, c0);
    for j in 0..=4 {
        let c = c0 + (c1 - c0) * f64::from(j) / 4.0;
        let f = horner(p, c).abs();
        if f < best.0 {
            best = (f, c);
        }
    }
    out.work += 5;
    out.push(PolyRoot { c: best.1, lo: best.1, hi: best.1, touching: true });
}

/// The extremum of `p` between `c0` and `c1` (where `p′` changes sign), as a touching point if
/// `|p|` there is within [`NEAR_DOUBLE`] times the rounding of its evaluation.
fn near_double_root(p: &[f64], c0: f64, c1: f64, out: &mut PolyRoots) {
    let mut d = [0.0; DEGREE + 1];
    let dn = derivative(p, &mut d);
    let dp = &d[..=dn];
    let (d0, d1) = (horner(dp, c0), horner(dp, c1));
    out.work += 2;
    if (d0 < 0.0) == (d1 < 0.0) {
        return;
    }
    let (x, evaluations) = newton_in_bracket(dp, c0, d0, c1);
    let (f, _, size) = horner_with_derivative(p, x);
    out.work += evaluations + 1;
    if f.abs() <= NEAR_DOUBLE * 4.0 * p.len() as f64 * f64::EPSILON * size {
        out.push(PolyRoot { c: x, lo: x, hi: x, touching: true });
    }
}

/// How far above its rounding `|Φ|` may stay at an extremum that is taken for a pair of roots
/// too close to resolve (measured: two branches' roots 1.5e-6 apart, the dip between them at
/// 5e-18 of terms of 1e-2, below rounding).
const NEAR_DOUBLE: f64 = 1e3;

/// `p′`.
fn derivative(p: &[f64], out: &mut Coefficients) -> usize {
    out.fill(0.0);
    for i in 1..p.len() {
        out[i - 1] = p[i] * i as f64;
    }
    p.len().saturating_sub(2)
}

/// See [`Isolation::Sampling`].
fn sampling(a: &Coefficients, n: usize, lo: f64, hi: f64, out: &mut PolyRoots) {
    let p = &a[..=n];
    let mut d = [0.0; DEGREE + 1];
    let dn = derivative(p, &mut d);
    let dp = &d[..=dn];
    // Points uniform in acos over [lo, hi] (dense at both ends, where roots crowd).
    let point = |i: usize| {
        let t = std::f64::consts::PI * (SAMPLES - 1 - i) as f64 / (SAMPLES - 1) as f64;
        lo + (hi - lo) * 0.5 * (1.0 + t.cos())
    };
    let mut prev = (lo, horner(p, lo), horner(dp, lo));
    out.work += 2 * SAMPLES as u32;
    for i in 1..SAMPLES {
        let c = point(i);
        let now = (c, horner(p, c), horner(dp, c));
        if (prev.1 < 0.0) != (now.1 < 0.0) {
            refine(p, prev.0, prev.1, now.0, now.1, out);
        } else if (prev.2 < 0.0) != (now.2 < 0.0) {
            // An extremum of Φ between: does Φ cross there?
            let mut evaluations = 0;
            let x = illinois(prev.0, prev.2, now.0, now.2, |x| {
                evaluations += 1;
                horner(dp, x)
            });
            out.work += evaluations + 1;
            let fx = horner(p, x);
            if (fx < 0.0) != (prev.1 < 0.0) {
                refine(p, prev.0, prev.1, x, fx, out);
                refine(p, x, fx, now.0, now.1, out);
            } else if fx.abs() <= 1e-9 * prev.1.abs().max(now.1.abs()) {
                out.push(PolyRoot { c: x, lo: x, hi: x, touching: true });
            }
        }
        prev = now;
    }
}

/// The remainder of `u` by `v` (degrees `nu ≥ nv`), negated, into `out`; returns its degree
/// (or `None` when it is zero to rounding).
fn negated_remainder(u: &[f64], v: &[f64], out: &mut Coefficients) -> Option<usize> {
    let (nu, nv) = (u.len() - 1, v.len() - 1);
    let mut r = [0.0; DEGREE + 1];
    r[..=nu].copy_from_slice(u);
    let size = u.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for i in (nv..=nu).rev() {
        let q = r[i] / v[nv];
        for j in 0..=nv {
            r[i - nv + j] -= q * v[j];
        }
    }
    out.fill(0.0);
    let mut degree = None;
    for i in (0..nv).rev() {
        if r[i].abs() > 1e-13 * size {
            degree = Some(i);
            break;
        }
    }
    let d = degree?;
    // Normalised to max |coefficient| 1 (the signs are all that matter).
    let m = r[..=d].iter().map(|x| x.abs()).fold(0.0, f64::max);
    for i in 0..=d {
        out[i] = -r[i] / m;
    }
    Some(d)
}

/// See [`Isolation::Sturm`].
fn sturm(a: &Coefficients, n: usize, lo: f64, hi: f64, out: &mut PolyRoots) {
    let p = &a[..=n];
    let mut chain = [[0.0; DEGREE + 1]; DEGREE + 1];
    let mut degrees = [0usize; DEGREE + 1];
    let size = p.iter().map(|x| x.abs()).fold(0.0, f64::max);
    if size.is_nan() || size <= 0.0 {
        return;
    }
    for i in 0..=n {
        chain[0][i] = p[i] / size;
    }
    degrees[0] = n;
    let mut d = [0.0; DEGREE + 1];
    degrees[1] = derivative(&chain[0][..=n], &mut d);
    chain[1] = d;
    let mut len = 2;
    while len <= DEGREE && degrees[len - 1] > 0 {
        let (head, tail) = chain.split_at_mut(len);
        let u = &head[len - 2][..=degrees[len - 2]];
        let v = &head[len - 1][..=degrees[len - 1]];
        match negated_remainder(u, v, &mut tail[0]) {
            Some(deg) => {
                degrees[len] = deg;
                len += 1;
            }
            None => break,
        }
    }
    let count = |x: f64, work: &mut u32| {
        *work += len as u32;
        let mut signs = [0.0; DEGREE + 1];
        for i in 0..len {
            signs[i] = horner(&chain[i][..=degrees[i]], x);
        }
        variations(&signs[..len])
    };
    // Bisection on the counts, a fixed stack of intervals.
    let mut stack = [(lo, hi, 0u32, 0u32, 0u32); MAX_DEPTH as usize + 2];
    let (vlo, vhi) = (count(lo, &mut out.work), count(hi, &mut out.work));
    stack[0] = (lo, hi, vlo, vhi, 0);
    let mut top = 1;
    let mut splits = 0;
    while top > 0 {
        top -= 1;
        let (x0, x1, v0, v1, depth) = stack[top];
        let inside = v0.saturating_sub(v1);
        if inside == 0 {
            continue;
        }
        let (f0, f1) = (horner(p, x0), horner(p, x1));
        if inside == 1 && (f0 < 0.0) != (f1 < 0.0) {
            refine(p, x0, f0, x1, f1, out);
            continue;
        }
        if depth >= MAX_DEPTH || splits >= MAX_SPLITS || top + 2 > stack.len() {
            touching_point(p, x0, x1, out);
            continue;
        }
        splits += 1;
        let mid = 0.5 * (x0 + x1);
        let vm = count(mid, &mut out.work);
        stack[top] = (mid, x1, vm, v1, depth + 1);
        stack[top + 1] = (x0, mid, v0, vm, depth + 1);
        top += 2;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The polynomial with the given roots (times `scale`), as coefficients.
    fn with_roots(roots: &[f64], scale: f64) -> (Coefficients, usize) {
        let mut a = [0.0; DEGREE + 1];
        a[0] = scale;
        for (k, &r) in roots.iter().enumerate() {
            for i in (0..=k + 1).rev() {
                let lower = if i > 0 { a[i - 1] } else { 0.0 };
                a[i] = lower - r * a[i];
            }
        }
        (a, roots.len())
    }

    #[test]
    fn every_method_finds_twelve_known_roots_and_none_outside() {
        // 8 roots inside [0.1, 1], 4 outside (two of them a complex pair's real parts would
        // be: here real, beyond the interval).
        let inside = [0.12, 0.2, 0.35, 0.351, 0.6, 0.8, 0.95, 0.999];
        let mut all = inside.to_vec();
        all.extend([-0.5, -0.2, 1.3, 2.0]);
        let (a, n) = with_roots(&all, 3e-4);
        for method in [Isolation::Bernstein, Isolation::Sturm, Isolation::Sampling] {
            let r = roots(method, &a, n, 0.1, 1.0);
            let found: Vec<f64> = r.as_slice().iter().map(|x| x.c).collect();
            assert_eq!(found.len(), inside.len(), "{method:?}: {found:?}");
            for (f, e) in found.iter().zip(inside) {
                // To the rounding of Φ's evaluation (its value within 4·13 ulps of its terms'
                // sizes): the solver polishes every root on g after this.
                assert!((f - e).abs() < 1e-8, "{method:?}: {found:?}");
            }
        }
    }

    #[test]
    fn a_double_root_is_reported_near_where_it_is() {
        // Rounded, a double root becomes two close real roots or a close complex pair: either
        // way something is reported within 1e-6 of it, and the simple roots exactly.
        let (a, n) = with_roots(&[0.3, 0.55, 0.55, 0.9], 1.0);
        for method in [Isolation::Bernstein, Isolation::Sturm, Isolation::Sampling] {
            let r = roots(method, &a, n, 0.0, 1.0);
            let s = r.as_slice();
            assert!(s.iter().any(|x| (x.c - 0.3).abs() < 1e-12), "{method:?}: {s:?}");
            assert!(s.iter().any(|x| (x.c - 0.9).abs() < 1e-12), "{method:?}: {s:?}");
            let near: Vec<_> = s.iter().filter(|x| (x.c - 0.55).abs() < 1e-6).collect();
            assert!(!near.is_empty() && near.len() + 2 == s.len(), "{method:?}: {s:?}");
        }
    }
}
