//! The pose as one polynomial in `c = c5 c6`: the elimination behind the full solve.
//!
//! [`scan`](super::scan) reduces a pose `(R, P)` to `g(c) = (1 + z_F(c) · y)/2 − c² = 0` per arm
//! branch, where the arm, its last link lengthened by `k = λ / c` (`λ = L/2`, `L` the wrist
//! offset), puts its tip at `w = P − k y` (`y = R e_y`). Here the square roots and the branch
//! choices inside `z_F(c)` are eliminated, which leaves one polynomial `Φ(c)` whose real roots
//! are the roots of every branch's `g` at once. Offset sign `s = −1` (Table B.1 rows 2 and 3)
//! is the same polynomial at `−c`: `k = −λ/c = λ/(−c)`, and `2c² − 1` does not change.
//!
//! # Articulated arm: degree 12
//!
//! Every solution lies in the arm's vertical plane, which contains `w`; in that plane, with
//! `q = |w_xy|`, `σ = ±1` the shoulder side (front: θ1 toward `w`), `ρ = σq − l1`, `z = w_z`,
//! `l = l3 + k` and `v = (cos θ23, sin θ23)`:
//!
//! ```text
//! elbow (Eq. C.6):        E v₁ + F v₂ + G = 0,  E = 2(lρ + l4 z), F = 2(lz − l4 ρ),
//!                                               G = l2² − l4² − l² − ρ² − z²
//! orientation (g = 0):    a v₁ + b v₂ = r,      a = σ (w_xy · y_xy)/q, b = y_z, r = 2c² − 1
//! ```
//!
//! Two lines meet on the unit circle exactly when, with `e = (a, b)` and `f = (E, F)`,
//!
//! ```text
//! h = (e·f + G r)² − (|e|² − r²)(|f|² − G²) = 0
//! ```
//!
//! (`|f|² − G²` is the elbow discriminant; Cramer's rule gives the one `v`). Since
//! `|y| = 1`, `q²|e|² = q² − X²` with `X = (P × y)_z` (the same for every `k`), so
//!
//! ```text
//! q² h = T² − (q²(1 − r²) − X²) D,   T = σq (e·f + G r),   D = |f|² − G².
//! ```
//!
//! `T` and `D` depend on the side only through `Q̃ = σq`, and `Q̃² = q²` is a polynomial in `k`.
//! Multiplying by powers of `c` (`k = λ/c`) makes every quantity an element `A(c) + Q B(c)` of
//! the ring ℝ[c][Q]/(Q² − Q₂(c)), with `Q = c σ q` and `Q₂(c) = |c P_xy − λ y_xy|²`. The
//! leading powers of `k` cancel in closed form (this is the symbolic cancellation that the
//! prototype did numerically by dividing by `M⁴`, `M = n·y`: here nothing is divided):
//!
//! * `D = 2γ(α+β) − γ² − (α−β)²` with `α = l² + l4²`, `β = ρ² + z²`, `γ = l2²`, and
//!   `α − β = δ₀ + 2k(l3 + P·y) + 2 l1 Q̃` is of degree 1, not 2 (`|y| = 1`), so
//!   `D₂ = c² D` is of degree 2 in `c`;
//! * `T = T_a + 2c² Q̃ G` with `T_a = pE + Q̃bF − Q̃G = τ₀ + τ₁ k + μ Q̃` of degree 1
//!   (`p = w_xy·y_xy`), so `T₂ = c T` is of degree 3;
//! * `1 − r² = 4c²(1 − c²)`, so `K = c²(q²(1 − r²) − X²)/c² = 4 Q₂ (1 − c²) − X²`.
//!
//! The constants, with `π = P_xy · y_xy` and `b = y_z`:
//!
//! ```text
//! τ₀ = −2 [l1 (|P_xy|² + l3 π) + l4 (b |P_xy|² − P_z π)]
//! τ₁ =  2 [l1 (π + l3 (1 − b²)) + l4 (b π − P_z (1 − b²))]
//! μ  = |P + l3 y|² + l1² + l4² − l2² + 2 l1 l4 b
//! δ₀ = l3² + l4² − l1² − |P|²
//! ```
//!
//! and then (`A + Q B` parts; `Q² = Q₂`):
//!
//! ```text
//! T₂ = [c τ₀ + λ τ₁ + 4 l1 c Q₂]  +  Q [μ + 2 Ĝ],     Ĝ = (γ − l4² − l1² − |P|² − l3²) c²
//!                                                          + 2λ (P·y − l3) c − 2λ²
//! D₂ = [2γ S − γ² c² − δ² − 4 l1² Q₂]  +  Q [−4 l1 (γ c + δ)],
//!      S = (l1² + l3² + l4² + |P|²) c² + 2λ (l3 − P·y) c + 2λ²,   δ = δ₀ c + 2λ (l3 + P·y)
//! Ψ  = T₂² − K D₂ = c² q² h          (degree 6: Ψ_A of degree 6, Ψ_B of degree 5)
//! Φ  = Ψ_A² − Q₂ Ψ_B² = Q₂² h₊ h₋     (degree 12)
//! ```
//!
//! `Φ` is the product of the two shoulder sides' residuals (the norm of `Ψ`), so it is a
//! polynomial of degree 12 whose roots are those of all four branches and both offset signs.
//! Every real root is a solution of the elbow and the orientation equation with `|v| = 1`, so
//! it is a root of some branch's `g` (a continuum of solutions makes `Φ ≡ 0`, see
//! [`Elimination::degenerate`]).
//!
//! # Spherical and cylindrical I arms: degree 6
//!
//! There `z_F` is the unit vector toward `w` (spherical) or toward its horizontal part
//! (cylindrical I), so `g = 0` is `w·y = r |w|` (resp. `w_xy·y_xy = r |w_xy|`); squared and
//! multiplied by `c²`:
//!
//! ```text
//! spherical:      Φ = (c P·y − λ)² − r² |c P − λ y|²
//! cylindrical I:  Φ = (c π − λ |y_xy|²)² − r² |c P_xy − λ y_xy|²
//! ```
//!
//! Squaring adds the roots of `w·y = −r|w|`, where `g = 1 − 2c² ≠ 0`: the one `g` evaluation
//! that picks a root's branch rejects them. The Cartesian and cylindrical II arms need none of
//! this (`z_F = e_z`, a closed form).
//!
//! Nothing here allocates; building `Φ` is a few hundred floating-point operations.

use nalgebra::Vector3;

use crate::arm::Arm;

/// The highest degree of any arm's `Φ`.
pub(super) const DEGREE: usize = 12;
/// Coefficients, ascending powers of `c`.
pub(super) type Coefficients = [f64; DEGREE + 1];

/// `Φ` of one pose.
#[derive(Debug, Clone, Copy)]
pub(super) struct Elimination {
    /// Ascending powers of `c`; entries above [`Elimination::degree`] are zero.
    pub(super) coefficients: Coefficients,
    /// The degree by construction (12 or 6; the leading coefficient may still vanish).
    pub(super) degree: usize,
    /// The size of the terms `Φ` is the difference of: a coefficient below `1e-12` of this is
    /// rounding, so `Φ` is zero everywhere when all are.
    pub(super) scale: f64,
}

impl Default for Elimination {
    fn default() -> Self {
        Self { coefficients: [0.0; DEGREE + 1], degree: DEGREE, scale: 0.0 }
    }
}

impl Elimination {
    /// `Φ` for `arm` and the pose `(P, y)` (`y` unit), wrist offset `offset`; `None` for the
    /// arms that need no search (Cartesian, cylindrical II).
    pub(super) fn of(arm: &Arm, p: &Vector3<f64>, y: &Vector3<f64>, offset: f64) -> Option<Self> {
        let lambda = 0.5 * offset;
        match *arm {
            Arm::Articulated { l1, l2, l3, l4 } => Some(articulated([l1, l2, l3, l4], p, y, lambda)),
            Arm::Spherical => {
                let py = p.dot(y);
                // (c P·y − λ)² − r² |c P − λ y|²
                let left = square(&[-lambda, py]);
                let norm = [lambda * lambda, -2.0 * lambda * py, p.norm_squared()];
                Some(radial(left, norm))
            }
            Arm::CylindricalI => {
                let pi = p.x * y.x + p.y * y.y;
                let yxy2 = y.x * y.x + y.y * y.y;
                let left = square(&[-lambda * yxy2, pi]);
                let norm = [lambda * lambda * yxy2, -2.0 * lambda * pi, p.x * p.x + p.y * p.y];
                Some(radial(left, norm))
            }
            Arm::Cartesian | Arm::CylindricalII => None,
        }
    }

    /// `Φ(c)` by Horner's rule.
    #[cfg(test)]
    #[inline]
    pub(super) fn at(&self, c: f64) -> f64 {
        horner(&self.coefficients[..=self.degree], c)
    }

    /// Whether `Φ(c)` from the coefficients keeps fewer than `digits` significant digits:
    /// `|Φ(c)|` against the rounding of Horner's rule there (the sum of the terms' sizes).
    pub(super) fn unresolved_at(&self, c: f64, digits: i32) -> bool {
        let terms: f64 =
            self.coefficients[..=self.degree].iter().rev().fold(0.0, |acc, a| acc * c.abs() + a.abs());
        let value = horner(&self.coefficients[..=self.degree], c).abs();
        value < 10f64.powi(digits) * (self.degree as f64 + 1.0) * f64::EPSILON * terms
    }

    /// Whether `Φ` vanishes identically (to rounding): a pose with a continuum of solutions,
    /// which no finite root list describes (the grid search takes it).
    pub(super) fn degenerate(&self) -> bool {
        let tolerance = 1e-12 * self.scale;
        let positive = self.scale.is_finite() && self.scale > 0.0;
        !positive || self.coefficients.iter().all(|a| a.abs() <= tolerance)
    }

    /// The same polynomial in `−c` (offset sign −1).
    pub(super) fn mirrored(&self) -> Self {
        fn flip_odd(a: &mut [f64]) {
            for (i, x) in a.iter_mut().enumerate() {
                if i % 2 == 1 {
                    *x = -*x;
                }
            }
        }
        let mut m = *self;
        flip_odd(&mut m.coefficients);
        m
    }
}

/// `Σ aᵢ cⁱ`. (Plain multiply-adds: `f64::mul_add` is a library call without the FMA target
/// feature, ten times slower here.)
#[inline]
pub(super) fn horner(a: &[f64], c: f64) -> f64 {
    a.iter().rev().fold(0.0, |acc, &ai| acc * c + ai)
}

/// The product of two polynomials (ascending coefficients) into `out` (`len = a + b − 1`).
#[inline]
fn mul_into(a: &[f64], b: &[f64], out: &mut [f64]) {
    debug_assert_eq!(out.len(), a.len() + b.len() - 1);
    out.fill(0.0);
    for (i, &ai) in a.iter().enumerate() {
        for (j, &bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
}

/// `a · b` for fixed sizes (`N = A + B − 1`, checked in debug builds).
#[inline]
fn mul<const A: usize, const B: usize, const N: usize>(a: &[f64; A], b: &[f64; B]) -> [f64; N] {
    let mut out = [0.0; N];
    mul_into(a, b, &mut out);
    out
}

/// `a²`.
#[inline]
fn square<const A: usize, const N: usize>(a: &[f64; A]) -> [f64; N] {
    mul(a, a)
}

/// `x − y` on the first `N` coefficients, `y` possibly shorter.
#[inline]
fn sub_into<const N: usize>(x: &mut [f64; N], y: &[f64]) {
    for (xi, yi) in x.iter_mut().zip(y) {
        *xi -= yi;
    }
}

/// `x + y`, `y` possibly shorter.
#[inline]
fn add_into<const N: usize>(x: &mut [f64; N], y: &[f64]) {
    for (xi, yi) in x.iter_mut().zip(y) {
        *xi += yi;
    }
}

/// Σ|aᵢ|.
fn size(a: &[f64]) -> f64 {
    a.iter().map(|x| x.abs()).sum()
}

/// `left − r² · norm` with `r = 2c² − 1` (the spherical and cylindrical I forms; degree 6).
fn radial(left: [f64; 3], norm: [f64; 3]) -> Elimination {
    let r2 = square::<3, 5>(&[-1.0, 0.0, 2.0]);
    let right: [f64; 7] = mul(&r2, &norm);
    let mut coefficients = [0.0; DEGREE + 1];
    coefficients[..7].copy_from_slice(&right);
    for a in &mut coefficients[..7] {
        *a = -*a;
    }
    add_into(&mut coefficients, &left);
    let scale = size(&left) + size(&right);
    Elimination { coefficients, degree: 6, scale }
}

/// The articulated arm's `Φ` (see the module docs for every name).
fn articulated([l1, l2, l3, l4]: [f64; 4], p: &Vector3<f64>, y: &Vector3<f64>, lambda: f64) -> Elimination {
    let b = y.z;
    let pi = p.x * y.x + p.y * y.y;
    let pxy2 = p.x * p.x + p.y * p.y;
    let p2 = pxy2 + p.z * p.z;
    let py = pi + p.z * b;
    let yxy2 = 1.0 - b * b;
    let gamma = l2 * l2;
    let x = p.x * y.y - p.y * y.x;

    let tau0 = -2.0 * (l1 * (pxy2 + l3 * pi) + l4 * (b * pxy2 - p.z * pi));
    let tau1 = 2.0 * (l1 * (pi + l3 * yxy2) + l4 * (b * pi - p.z * yxy2));
    let mu = (p + l3 * y).norm_squared() + l1 * l1 + l4 * l4 - gamma + 2.0 * l1 * l4 * b;
    let delta0 = l3 * l3 + l4 * l4 - l1 * l1 - p2;

    // Q₂ = |c P_xy − λ y_xy|².
    let q2 = [lambda * lambda * yxy2, -2.0 * lambda * pi, pxy2];
    // T₂ = T2a + Q T2b.
    let t2a = [lambda * tau1, tau0 + 4.0 * l1 * q2[0], 4.0 * l1 * q2[1], 4.0 * l1 * q2[2]];
    let g_hat = [-2.0 * lambda * lambda, 2.0 * lambda * (py - l3), gamma - l4 * l4 - l1 * l1 - p2 - l3 * l3];
    let t2b = [mu + 2.0 * g_hat[0], 2.0 * g_hat[1], 2.0 * g_hat[2]];
    // D₂ = D2a + Q D2b.
    let delta = [2.0 * lambda * (l3 + py), delta0];
    let s = [2.0 * lambda * lambda, 2.0 * lambda * (l3 - py), l1 * l1 + l3 * l3 + l4 * l4 + p2];
    let delta2: [f64; 3] = square(&delta);
    let mut d2a = [2.0 * gamma * s[0], 2.0 * gamma * s[1], 2.0 * gamma * s[2] - gamma * gamma];
    sub_into(&mut d2a, &delta2);
    sub_into(&mut d2a, &q2.map(|v| 4.0 * l1 * l1 * v));
    let d2b = [-4.0 * l1 * delta[0], -4.0 * l1 * (gamma + delta[1])];
    // K = 4 Q₂ (1 − c²) − X².
    let k = [4.0 * q2[0] - x * x, 4.0 * q2[1], 4.0 * (q2[2] - q2[0]), -4.0 * q2[1], -4.0 * q2[2]];
    // Ψ = T₂² − K D₂: Ψa = T2a² + Q₂ T2b² − K D2a, Ψb = 2 T2a T2b − K D2b.
    let t2a2: [f64; 7] = square(&t2a);
    let t2b2: [f64; 5] = square(&t2b);
    let q2t2b2: [f64; 7] = mul(&q2, &t2b2);
    let kd2a: [f64; 7] = mul(&k, &d2a);
    let mut psi_a = t2a2;
    add_into(&mut psi_a, &q2t2b2);
    sub_into(&mut psi_a, &kd2a);
    let t2at2b: [f64; 6] = mul(&t2a, &t2b);
    let kd2b: [f64; 6] = mul(&k, &d2b);
    let mut psi_b = t2at2b.map(|v| 2.0 * v);
    sub_into(&mut psi_b, &kd2b);
    // Φ = Ψa² − Q₂ Ψb².
    let psi_a2: [f64; 13] = square(&psi_a);
    let psi_b2: [f64; 11] = square(&psi_b);
    let q2psi_b2: [f64; 13] = mul(&q2, &psi_b2);
    let mut coefficients = psi_a2;
    sub_into(&mut coefficients, &q2psi_b2);
    let scale = size(&psi_a2) + size(&q2psi_b2);
    Elimination { coefficients, degree: DEGREE, scale }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_product_matches_a_hand_expansion() {
        // (1 + 2c)(3 − c + c²) = 3 + 5c − c² + 2c³
        let p: [f64; 4] = mul(&[1.0, 2.0], &[3.0, -1.0, 1.0]);
        assert_eq!(p, [3.0, 5.0, -1.0, 2.0]);
        assert_eq!(horner(&p, 2.0), 3.0 + 10.0 - 4.0 + 16.0);
    }

    #[test]
    fn mirrored_polynomial_is_the_polynomial_at_minus_c() {
        let arm = Arm::Articulated { l1: 0.23, l2: 0.56, l3: 0.555, l4: 0.075 };
        let y = Vector3::new(0.3, -0.5, 0.2).normalize();
        let e = Elimination::of(&arm, &Vector3::new(0.4, 0.7, -0.2), &y, 0.041).unwrap();
        let m = e.mirrored();
        for c in [0.1, 0.37, 0.9] {
            assert!((m.at(c) - e.at(-c)).abs() <= 1e-12 * e.scale);
        }
    }
}

/// `Φ` against today's `g(c)` (the search's scalar equation, [`Arm::axis_sample`]) on random
/// poses: every root of a branch's `g` is a root of `Φ`, and every root of `Φ` is a root of
/// some branch's `g`. Seed from `ELIMINATION_SEED` or the clock, printed.
#[cfg(test)]
mod against_g {
    use super::*;
    use crate::{paper, ArmKind, Joints};

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    fn seed() -> u64 {
        std::env::var("ELIMINATION_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
        })
    }

    /// The roots of `f` on the grid's sign changes, by bisection.
    fn roots_of(f: impl Fn(f64) -> Option<f64>, grid: &[f64]) -> Vec<f64> {
        let mut out = Vec::new();
        for w in grid.windows(2) {
            let (Some(fa), Some(fb)) = (f(w[0]), f(w[1])) else { continue };
            if (fa < 0.0) == (fb < 0.0) {
                continue;
            }
            let (mut a, mut b, mut fa) = (w[0], w[1], fa);
            for _ in 0..80 {
                let m = 0.5 * (a + b);
                let Some(fm) = f(m) else { break };
                if (fm < 0.0) == (fa < 0.0) {
                    (a, fa) = (m, fm);
                } else {
                    b = m;
                }
            }
            out.push(0.5 * (a + b));
        }
        out
    }

    #[test]
    fn phi_vanishes_exactly_where_some_branch_of_g_does_on_random_poses() {
        let seed = seed();
        println!("ELIMINATION_SEED={seed}");
        let mut rng = Rng(seed);
        for kind in [ArmKind::Articulated, ArmKind::Spherical, ArmKind::CylindricalI] {
            let m = paper::manipulator(kind);
            let arm = *m.arm();
            let offset = m.wrist().offset;
            let (mut g_roots, mut phi_roots, mut worst, mut loose, mut skipped) =
                (0, 0, 0.0f64, 0usize, 0usize);
            for pose_index in 0..300 {
                let q =
                    match kind {
                        ArmKind::Articulated => Joints::from_fn(|i, _| {
                            if i < 4 {
                                rng.uniform(-3.1, 3.1)
                            } else {
                                rng.uniform(-1.45, 1.45)
                            }
                        }),
                        _ => Joints::from_fn(|i, _| match i {
                            0 | 1 => rng.uniform(-3.1, 3.1),
                            2 => rng.uniform(0.2, 1.0),
                            3 => rng.uniform(-3.1, 3.1),
                            _ => rng.uniform(-1.45, 1.45),
                        }),
                    };
                let pose = m.forward(&q);
                let y: Vector3<f64> = pose.rotation.column(1).into();
                let p = pose.position;
                let e = Elimination::of(&arm, &p, &y, offset).unwrap();
                let grid: Vec<f64> = (0..=4000).map(|i| 0.01 + 0.99 * f64::from(i) / 4000.0).collect();
                let g = |c: f64, b: usize| {
                    let k = 0.5 * offset / c;
                    let a = arm.axis_sample(&(p - k * y), k, &y, None);
                    a.valid[b].then(|| 0.5 * (1.0 + a.dot[b]) - c * c)
                };
                let branches = kind.branch_count();
                let scale = grid.iter().map(|&c| e.at(c).abs()).fold(0.0, f64::max);
                // Every root of g is a root of Φ.
                let mut g_root_list = Vec::new();
                for b in 0..branches {
                    for c in roots_of(|c| g(c, b), &grid) {
                        g_roots += 1;
                        g_root_list.push(c);
                        let near = e.at(c).abs();
                        assert!(
                            near <= 1e-7 * scale,
                            "seed {seed} pose {pose_index} {kind:?} branch {b}: g root c = {c}, |Φ| = {near:e} of {scale:e}"
                        );
                    }
                }
                // Every root of Φ lies near one of some g (Φ's roots are less precise than g's
                // where w passes close to the base axis; the search polishes them on g). For the spherical and cylindrical I arms, squaring added the
                // roots of the mirrored equation (1 − z_F·y)/2 − c² = 0.
                let mirrored = |c: f64, b: usize| {
                    let k = 0.5 * offset / c;
                    let a = arm.axis_sample(&(p - k * y), k, &y, None);
                    a.valid[b].then(|| 0.5 * (1.0 - a.dot[b]) - c * c)
                };
                if kind != ArmKind::Articulated {
                    g_root_list.extend(roots_of(|c| mirrored(c, 0), &grid));
                }
                // A root beside an elbow fold (the elbow straight or folded) is found with the
                // discriminant clamped to zero, where the two elbows join continuously.
                for b in 0..branches {
                    let clamped = |c: f64| {
                        let k = 0.5 * offset / c;
                        let a = arm.axis_sample(&(p - k * y), k, &y, Some(b / 2));
                        Some(0.5 * (1.0 + a.dot[b]) - c * c)
                    };
                    g_root_list.extend(roots_of(clamped, &grid));
                }
                // Where Φ keeps too few digits at the turning point, the search samples g
                // there instead of trusting Φ's roots (`Solver::turning_brackets`).
                let unresolved = arm.turning_point(&p, &y).is_some_and(|(k0, _)| {
                    k0 > 0.0 && e.unresolved_at(0.5 * offset / k0, super::super::polynomial::TURNING_DIGITS)
                });
                if unresolved {
                    skipped += 1;
                    continue;
                }
                for c in roots_of(|c| Some(e.at(c)), &grid) {
                    phi_roots += 1;
                    let mut distance =
                        g_root_list.iter().map(|r| (r - c).abs()).fold(f64::INFINITY, f64::min);
                    // A root on an elbow fold, where a branch's g ends (and the clamped g
                    // crosses zero only beyond it): g itself vanishes there.
                    let k = 0.5 * offset / c;
                    let on_fold = (0..branches).any(|b| {
                        let a = arm.axis_sample(&(p - k * y), k, &y, Some(b / 2));
                        (0.5 * (1.0 + a.dot[b]) - c * c).abs() < 1e-9
                    });
                    if on_fold {
                        distance = distance.min(0.0);
                    }
                    worst = worst.max(distance);
                    loose += usize::from(distance > 1e-8);
                    assert!(
                        distance < 1e-5,
                        "seed {seed} pose {pose_index} {kind:?}: Φ root c = {c}, nearest g root {distance:e} away, q = {q:?}"
                    );
                }
            }
            println!("{kind:?}: {g_roots} roots of g, {phi_roots} sign changes of Φ, farthest {worst:e} from a root of g, {loose} farther than 1e-8; {skipped} poses with Φ unresolved at the turning point");
            // Within 1e-8 nearly always; farther (up to 1e-5 seen) where w passes close to the
            // base axis or the root sits beside an elbow fold: the search polishes every root
            // on g, whose secant converges from there.
            assert!(
                loose * 100 <= phi_roots,
                "seed {seed} {kind:?}: {loose} of {phi_roots} Φ roots farther than 1e-8"
            );
            // Each pose has its generating root at least.
            assert!(g_roots >= 300 && phi_roots >= 300, "seed {seed} {kind:?}");
        }
    }
}
