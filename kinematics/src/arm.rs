//! The five three-joint arms of the paper (Appendix C) and their closed-form kinematics.
//!
//! Forward kinematics gives `B_F T` (the forearm frame {F} where the wrist is mounted); the
//! inverse gives the arm joints that put the {F} origin at a commanded point, one result per
//! branch (1, 2 or 4). The inverse works on sines and cosines and turns them into angles only
//! when asked ([`ArmSolution::joints`]), because the Position/Orientation Iteration needs the
//! frame, not the angles, in every iteration.
//!
//! Corrections from the spec: Eq. C.4b uses `φ = atan2(Pz, Px cθ + Py sθ)`; Eq. C.6 is
//! generalised for the elbow offset L4 (the paper's tables need L4 = 0.075 m).

use nalgebra::{Matrix3, Vector3};

use crate::error::{KinematicsError, Result};

/// Below this, a horizontal distance or a norm is treated as zero (a degenerate direction).
const TINY: f64 = 1e-12;

/// Which of the paper's arms, without dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ArmKind {
    /// Three prismatic joints X, Y, Z (Table A.1).
    Cartesian,
    /// h, θ, r with the wrist mounted radially (Table A.2a).
    CylindricalI,
    /// h, θ, r with the wrist pointing up (Table A.2b).
    CylindricalII,
    /// θ, φ, r (Table A.3, line 3 corrected to θ3 = −90°).
    Spherical,
    /// θ1, θ2, θ3 of the FTS arm (Table A.4).
    Articulated,
}

impl ArmKind {
    /// Whether joint `i` (0..3) is prismatic.
    pub fn is_prismatic(self, i: usize) -> bool {
        match self {
            ArmKind::Cartesian => true,
            ArmKind::CylindricalI | ArmKind::CylindricalII => i != 1,
            ArmKind::Spherical => i == 2,
            ArmKind::Articulated => false,
        }
    }

    /// The joints' names in the paper's notation.
    pub fn joint_names(self) -> [&'static str; 3] {
        match self {
            ArmKind::Cartesian => ["X", "Y", "Z"],
            ArmKind::CylindricalI | ArmKind::CylindricalII => ["h", "theta", "r"],
            ArmKind::Spherical => ["theta", "phi", "r"],
            ArmKind::Articulated => ["theta1", "theta2", "theta3"],
        }
    }

    /// The number of inverse position branches.
    pub fn branch_count(self) -> usize {
        match self {
            ArmKind::Cartesian | ArmKind::CylindricalI | ArmKind::CylindricalII => 1,
            ArmKind::Spherical => 2,
            ArmKind::Articulated => 4,
        }
    }

    /// The branch with the base rotation on its other side (θ ↔ θ + π), for branch tracking.
    pub fn flip_base(self, branch: usize) -> usize {
        match self {
            ArmKind::Spherical => branch ^ 1,
            ArmKind::Articulated => branch ^ 2,
            _ => branch,
        }
    }

    /// The name used in configuration files.
    pub fn as_str(self) -> &'static str {
        match self {
            ArmKind::Cartesian => "cartesian",
            ArmKind::CylindricalI => "cylindrical-1",
            ArmKind::CylindricalII => "cylindrical-2",
            ArmKind::Spherical => "spherical",
            ArmKind::Articulated => "articulated",
        }
    }
}

/// An arm with its dimensions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arm {
    /// See [`ArmKind::Cartesian`].
    Cartesian,
    /// See [`ArmKind::CylindricalI`].
    CylindricalI,
    /// See [`ArmKind::CylindricalII`].
    CylindricalII,
    /// See [`ArmKind::Spherical`].
    Spherical,
    /// See [`ArmKind::Articulated`]; lengths in metres (Table A.4).
    Articulated {
        /// Shoulder offset L1.
        l1: f64,
        /// Upper arm L2.
        l2: f64,
        /// Forearm L3 (along z_F).
        l3: f64,
        /// Elbow offset L4 (along x of line F).
        l4: f64,
    },
}

/// The result of an arm inverse: the forearm frame reached and what is needed for the angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmSolution {
    /// `B_F R`.
    pub rotation: Matrix3<f64>,
    /// `{B P_F}` actually reached (differs from the request when `clamped`).
    pub position: Vector3<f64>,
    /// The request lay outside the arm's reach and was projected onto its boundary.
    pub clamped: bool,
    /// Prismatic values or (cos, sin) pairs, decoded by [`ArmSolution::joints`].
    raw: [f64; 6],
    kind: ArmKind,
}

impl ArmSolution {
    /// The unit direction (cos, sin) of the arm's base rotation (θ, θ1), if it has one.
    #[inline]
    pub fn base_direction(&self) -> Option<(f64, f64)> {
        match self.kind {
            ArmKind::Spherical | ArmKind::Articulated => Some((self.raw[0], self.raw[1])),
            _ => None,
        }
    }

    /// The three arm joint values (angles in (−π, π]).
    pub fn joints(&self) -> [f64; 3] {
        let r = &self.raw;
        match self.kind {
            ArmKind::Cartesian => [r[0], r[1], r[2]],
            ArmKind::CylindricalI | ArmKind::CylindricalII => [r[0], r[2].atan2(r[1]), r[3]],
            ArmKind::Spherical => [r[1].atan2(r[0]), r[3].atan2(r[2]), r[4]],
            ArmKind::Articulated => {
                let t1 = r[1].atan2(r[0]);
                let t2 = r[3].atan2(r[2]);
                let t23 = r[5].atan2(r[4]);
                [t1, t2, crate::wrap_pi(t23 - t2)]
            }
        }
    }
}

impl Arm {
    /// The kind of this arm.
    pub fn kind(&self) -> ArmKind {
        match self {
            Arm::Cartesian => ArmKind::Cartesian,
            Arm::CylindricalI => ArmKind::CylindricalI,
            Arm::CylindricalII => ArmKind::CylindricalII,
            Arm::Spherical => ArmKind::Spherical,
            Arm::Articulated { .. } => ArmKind::Articulated,
        }
    }

    /// Checks the dimensions: finite, L1, L2, L3 > 0, L4 ≥ 0.
    pub fn validate(&self) -> Result<()> {
        if let Arm::Articulated { l1, l2, l3, l4 } = *self {
            for (name, value) in [("l1", l1), ("l2", l2), ("l3", l3)] {
                if !(value.is_finite() && value > 0.0) {
                    return Err(KinematicsError::BadLength { name, value, rule: "> 0" });
                }
            }
            if !(l4.is_finite() && l4 >= 0.0) {
                return Err(KinematicsError::BadLength { name: "l4", value: l4, rule: ">= 0" });
            }
        }
        Ok(())
    }

    /// Forward kinematics of the arm: `(B_F R, {B P_F})` for joints `q`.
    #[inline]
    pub fn forward(&self, q: &[f64; 3]) -> (Matrix3<f64>, Vector3<f64>) {
        let (rotation, position, _) = self.forward_raw(q);
        (rotation, position)
    }

    /// The arm at joints `q`, in the form the inverse returns (never clamped).
    #[inline]
    pub fn at(&self, q: &[f64; 3]) -> ArmSolution {
        let (rotation, position, raw) = self.forward_raw(q);
        ArmSolution { rotation, position, clamped: false, raw, kind: self.kind() }
    }

    /// Forward kinematics and the raw values of [`ArmSolution`] (the joints' cosines and sines,
    /// see [`Arm::at`]) from one evaluation of each sine and cosine: forward kinematics and the
    /// Jacobian of a configuration share them ([`crate::jacobian_and_pose`]).
    #[inline]
    pub(crate) fn forward_raw(&self, q: &[f64; 3]) -> (Matrix3<f64>, Vector3<f64>, [f64; 6]) {
        match *self {
            Arm::Cartesian => {
                (Matrix3::identity(), Vector3::new(q[0], q[1], q[2]), [q[0], q[1], q[2], 0.0, 0.0, 0.0])
            }
            Arm::CylindricalI => {
                let (s, c) = q[1].sin_cos();
                (cyl1_rotation(c, s), Vector3::new(q[2] * c, q[2] * s, q[0]), [q[0], c, s, q[2], 0.0, 0.0])
            }
            Arm::CylindricalII => {
                let (s, c) = q[1].sin_cos();
                (rot_z(c, s), Vector3::new(q[2] * c, q[2] * s, q[0]), [q[0], c, s, q[2], 0.0, 0.0])
            }
            Arm::Spherical => {
                let (st, ct) = q[0].sin_cos();
                let (sp, cp) = q[1].sin_cos();
                let r = q[2];
                (
                    spherical_rotation(ct, st, cp, sp),
                    r * Vector3::new(ct * cp, st * cp, sp),
                    [ct, st, cp, sp, q[2], 0.0],
                )
            }
            Arm::Articulated { l1, l2, l3, l4 } => {
                let (s1, c1) = q[0].sin_cos();
                let (s2, c2) = q[1].sin_cos();
                let (s23, c23) = (q[1] + q[2]).sin_cos();
                let rho = l1 + l2 * c2 + l3 * c23 - l4 * s23;
                let z = l2 * s2 + l3 * s23 + l4 * c23;
                (
                    articulated_rotation(c1, s1, c23, s23),
                    Vector3::new(rho * c1, rho * s1, z),
                    [c1, s1, c2, s2, c23, s23],
                )
            }
        }
    }

    /// Inverse position of the arm: joints on `branch` (0-based, paper's row order) that put
    /// the {F} origin at `p`. `extension` lengthens the last link for the modified Zero Offset
    /// method of Section 6: the arm is solved as if {F} sat `extension` further along z_F.
    pub fn inverse(&self, p: &Vector3<f64>, branch: usize, extension: f64) -> ArmSolution {
        match *self {
            Arm::Cartesian => {
                let q = Vector3::new(p.x, p.y, p.z - extension);
                ArmSolution {
                    rotation: Matrix3::identity(),
                    position: q,
                    clamped: false,
                    raw: [q.x, q.y, q.z, 0.0, 0.0, 0.0],
                    kind: ArmKind::Cartesian,
                }
            }
            Arm::CylindricalI => {
                let (c, s, hxy) = horizontal_direction(p.x, p.y);
                let r = hxy - extension;
                ArmSolution {
                    rotation: cyl1_rotation(c, s),
                    position: Vector3::new(r * c, r * s, p.z),
                    clamped: false,
                    raw: [p.z, c, s, r, 0.0, 0.0],
                    kind: ArmKind::CylindricalI,
                }
            }
            Arm::CylindricalII => {
                let (c, s, r) = horizontal_direction(p.x, p.y);
                let h = p.z - extension;
                ArmSolution {
                    rotation: rot_z(c, s),
                    position: Vector3::new(r * c, r * s, h),
                    clamped: false,
                    raw: [h, c, s, r, 0.0, 0.0],
                    kind: ArmKind::CylindricalII,
                }
            }
            Arm::Spherical => {
                let (mut ct, mut st, hxy) = horizontal_direction(p.x, p.y);
                let norm = p.norm();
                let (mut cp, sp) = if norm > TINY { (hxy / norm, p.z / norm) } else { (1.0, 0.0) };
                if branch == 1 {
                    // (θ + π, π − φ, r)
                    ct = -ct;
                    st = -st;
                    cp = -cp;
                }
                let r = norm - extension;
                ArmSolution {
                    rotation: spherical_rotation(ct, st, cp, sp),
                    position: r * Vector3::new(ct * cp, st * cp, sp),
                    clamped: false,
                    raw: [ct, st, cp, sp, r, 0.0],
                    kind: ArmKind::Spherical,
                }
            }
            Arm::Articulated { l1, l2, l3, l4 } => {
                articulated_inverse(l1, l2, l3 + extension, l3, l4, p, branch)
            }
        }
    }
}

/// The arm's forearm axis `z_F` for the complete solver, at every branch at once: the arm is
/// solved for the point `w` with its last link lengthened by `extension` along `z_F` (the
/// modified Zero Offset of Section 6, made exact by the solver's choice of extension), and each
/// branch's `z_F · y` is reported. See `solver::scan`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AxisSample {
    /// `z_F · y` per branch (meaningful where `valid`).
    pub dot: [f64; 4],
    /// The branch reaches `w` (articulated: the elbow discriminant is ≥ 0).
    pub valid: [bool; 4],
    /// Articulated: the elbow discriminant `E² + F² − G²` of the front (branches 0, 1) and back
    /// (2, 3) shoulder, scaled to metres⁴ by the arm; its zero is the elbow fold. Others: 1.
    pub margin: [f64; 2],
}

impl Arm {
    /// See [`AxisSample`]. `y` is a unit vector; `clamp_side` (articulated: 0 front, 1 back)
    /// evaluates that side as if a negative discriminant were zero (on and across the fold).
    #[inline]
    pub(crate) fn axis_sample(
        &self,
        w: &Vector3<f64>,
        extension: f64,
        y: &Vector3<f64>,
        clamp_side: Option<usize>,
    ) -> AxisSample {
        match *self {
            Arm::Articulated { l1, l2, l3, l4 } => {
                let (c1, s1, hxy) = horizontal_direction(w.x, w.y);
                let along = c1 * y.x + s1 * y.y;
                let l3e = l3 + extension;
                let mut out = AxisSample { dot: [0.0; 4], valid: [false; 4], margin: [0.0; 2] };
                for side in 0..2 {
                    // Front: θ1 toward w; back: θ1 + π (ρ and the in-plane direction reversed).
                    let (horizontal, sign) = if side == 0 { (hxy, 1.0) } else { (-hxy, -1.0) };
                    let (e, f, g, d) = elbow_equation(l2, l3e, l4, horizontal - l1, w.z);
                    out.margin[side] = d;
                    let valid = d >= 0.0 || clamp_side == Some(side);
                    let root = d.max(0.0).sqrt();
                    for elbow in 0..2 {
                        let b = 2 * side + elbow;
                        let (c23, s23) = elbow_angle(e, f, g, root, elbow);
                        // z_F = (c1 c23, s1 c23, s23) with (c1, s1) reversed on the back side.
                        out.dot[b] = sign * c23 * along + s23 * y.z;
                        out.valid[b] = valid;
                    }
                }
                out
            }
            Arm::Spherical => {
                // z_F = w / |w| on both branches (branch 1 is (θ + π, π − φ): the same axis).
                let n = w.norm();
                let dot = if n > TINY { w.dot(y) / n } else { y.x };
                AxisSample { dot: [dot, dot, 0.0, 0.0], valid: [true, true, false, false], margin: [1.0; 2] }
            }
            Arm::CylindricalI => {
                // z_F = (cos θ, sin θ, 0) toward w's horizontal part.
                let (c, s, _) = horizontal_direction(w.x, w.y);
                let dot = c * y.x + s * y.y;
                AxisSample { dot: [dot, 0.0, 0.0, 0.0], valid: [true, false, false, false], margin: [1.0; 2] }
            }
            Arm::Cartesian | Arm::CylindricalII => {
                // z_F = e_z.
                AxisSample { dot: [y.z, 0.0, 0.0, 0.0], valid: [true, false, false, false], margin: [1.0; 2] }
            }
        }
    }

    /// A length on the scale of the arm's workspace, metres (articulated: the mean of the two
    /// links; the others have no fixed size: half a metre, the paper's scale).
    pub(crate) fn scale(&self) -> f64 {
        match *self {
            Arm::Articulated { l2, l3, .. } => 0.5 * (l2 + l3),
            _ => 0.5,
        }
    }

    /// Where the forearm axis turns fastest as the complete solver's forearm point
    /// `w = p − k y` moves with `k`: the `k` of its closest approach to the base axis
    /// (articulated, cylindrical I: the horizontal part) or to the base (spherical), and the
    /// length in `k` over which the base direction turns by about 90°. `None` where `z_F` does
    /// not depend on `w` (Cartesian, cylindrical II) or `y` is parallel to the axis.
    pub(crate) fn turning_point(&self, p: &Vector3<f64>, y: &Vector3<f64>) -> Option<(f64, f64)> {
        let (pp, yy) = match self.kind() {
            ArmKind::Articulated | ArmKind::CylindricalI => {
                (Vector3::new(p.x, p.y, 0.0), Vector3::new(y.x, y.y, 0.0))
            }
            ArmKind::Spherical => (*p, *y),
            ArmKind::Cartesian | ArmKind::CylindricalII => return None,
        };
        let yy2 = yy.norm_squared();
        if yy2 < 1e-18 {
            return None;
        }
        let k = pp.dot(&yy) / yy2;
        let miss = (pp - k * yy).norm();
        Some((k, miss / yy2.sqrt()))
    }
}

/// Eq. C.6 generalised for L4, solved in sines and cosines. `l3_solve` is the forearm length
/// used to solve (L3, or L3 + shift for the modified Zero Offset); `l3` the real one.
fn articulated_inverse(
    l1: f64,
    l2: f64,
    l3_solve: f64,
    l3: f64,
    l4: f64,
    p: &Vector3<f64>,
    branch: usize,
) -> ArmSolution {
    let (mut c1, mut s1, hxy) = horizontal_direction(p.x, p.y);
    let mut horizontal = hxy;
    if branch >= 2 {
        c1 = -c1;
        s1 = -s1;
        horizontal = -hxy;
    }
    let rho = horizontal - l1;
    let z = p.z;
    let (e, f, g, discriminant) = elbow_equation(l2, l3_solve, l4, rho, z);
    let clamped = discriminant < 0.0;
    let root = discriminant.max(0.0).sqrt();
    let (c23, s23) = elbow_angle(e, f, g, root, branch % 2);
    let x2 = rho - l3_solve * c23 + l4 * s23;
    let y2 = z - l3_solve * s23 - l4 * c23;
    let h2 = planar_norm(x2, y2);
    let (c2, s2) = if h2 > TINY { (x2 / h2, y2 / h2) } else { (1.0, 0.0) };
    let rho_f = l1 + l2 * c2 + l3 * c23 - l4 * s23;
    let z_f = l2 * s2 + l3 * s23 + l4 * c23;
    ArmSolution {
        rotation: articulated_rotation(c1, s1, c23, s23),
        position: Vector3::new(rho_f * c1, rho_f * s1, z_f),
        clamped,
        raw: [c1, s1, c2, s2, c23, s23],
        kind: ArmKind::Articulated,
    }
}

/// Eq. C.6's `E cos θ23 + F sin θ23 + G = 0` for the point `(ρ, z)` in the arm's plane
/// (ρ measured from the shoulder) with forearm `l3`: `(E, F, G, E² + F² − G²)`.
#[inline]
fn elbow_equation(l2: f64, l3: f64, l4: f64, rho: f64, z: f64) -> (f64, f64, f64, f64) {
    let e = 2.0 * (l3 * rho + l4 * z);
    let f = 2.0 * (l3 * z - l4 * rho);
    let g = l2 * l2 - l3 * l3 - l4 * l4 - rho * rho - z * z;
    (e, f, g, e * e + f * f - g * g)
}

/// `(cos θ23, sin θ23)` solving `E cos θ23 + F sin θ23 + G = 0` (Eq. C.6) for elbow 0 (the
/// paper's `+√`) or 1 (`−√`), `root = √(E² + F² − G²)`. Eq. C.6's half-angle form
/// `θ23 = 2 atan[(−F ± √)/(G − E)]` loses precision where numerator and denominator both
/// vanish (measured: 1e-10 m of forearm error on well-conditioned poses); this rotation form
/// is exact to rounding wherever `E² + F² > 0`.
#[inline]
fn elbow_angle(e: f64, f: f64, g: f64, root: f64, elbow: usize) -> (f64, f64) {
    let n = e * e + f * f;
    if n <= TINY * TINY {
        return (1.0, 0.0);
    }
    if root == 0.0 {
        // On the fold, or beyond reach (the discriminant clamped to zero): the angle that
        // comes closest, −sign(G) (E, F) / √(E² + F²), a unit vector.
        let scale = -g.signum() / n.sqrt();
        return (e * scale, f * scale);
    }
    let root = if elbow == 0 { root } else { -root };
    ((-e * g + f * root) / n, (-f * g - e * root) / n)
}

/// `√(x² + y²)`: [`f64::hypot`] without its overflow and underflow guards, which cost a
/// library call (a quarter of a tracking tick) and cannot matter here: the arguments are
/// lengths in metres or rotation-matrix entries, and every threshold the result is compared
/// with (1e-12) lies far above the range (~1e-154) where the squares would underflow. Agrees
/// with `hypot` to about one ulp.
#[inline]
pub(crate) fn planar_norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// Unit direction of (x, y) in the plane and its length; (1, 0) when it has none.
#[inline]
fn horizontal_direction(x: f64, y: f64) -> (f64, f64, f64) {
    let h = planar_norm(x, y);
    if h > TINY {
        (x / h, y / h, h)
    } else {
        (1.0, 0.0, h)
    }
}

#[inline]
fn rot_z(c: f64, s: f64) -> Matrix3<f64> {
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Eq. C.1's rotation.
#[inline]
fn cyl1_rotation(c: f64, s: f64) -> Matrix3<f64> {
    Matrix3::new(-s, 0.0, c, c, 0.0, s, 0.0, 1.0, 0.0)
}

/// Eq. C.3's rotation.
#[inline]
fn spherical_rotation(ct: f64, st: f64, cp: f64, sp: f64) -> Matrix3<f64> {
    Matrix3::new(-st, -ct * sp, ct * cp, ct, -st * sp, st * cp, 0.0, cp, sp)
}

/// Eq. C.5's rotation (unchanged by L4).
#[inline]
fn articulated_rotation(c1: f64, s1: f64, c23: f64, s23: f64) -> Matrix3<f64> {
    Matrix3::new(s1, c1 * s23, c1 * c23, -c1, s1 * s23, s1 * c23, 0.0, -c23, s23)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FTS: Arm = Arm::Articulated { l1: 0.230, l2: 0.560, l3: 0.555, l4: 0.075 };

    fn all_arms() -> [Arm; 5] {
        [Arm::Cartesian, Arm::CylindricalI, Arm::CylindricalII, Arm::Spherical, FTS]
    }

    #[test]
    fn arm_inverse_inverts_forward_on_every_branch() {
        let p = Vector3::new(0.5, 0.3, 0.4);
        for arm in all_arms() {
            for branch in 0..arm.kind().branch_count() {
                let sol = arm.inverse(&p, branch, 0.0);
                assert!(!sol.clamped, "{arm:?} branch {branch}");
                let (r, pf) = arm.forward(&sol.joints());
                assert!((pf - p).norm() < 1e-12, "{arm:?} branch {branch}: {pf:?}");
                assert!((r - sol.rotation).norm() < 1e-12, "{arm:?} branch {branch}");
                assert!((sol.position - p).norm() < 1e-12);
                let again = arm.at(&sol.joints());
                assert!((again.position - p).norm() < 1e-12);
                let (a, b) = (again.joints(), sol.joints());
                for i in 0..3 {
                    assert!(crate::angle_distance(a[i], b[i]) < 1e-12);
                }
            }
        }
    }

    #[test]
    fn articulated_out_of_reach_is_clamped_to_the_boundary() {
        let p = Vector3::new(2.0, 0.0, 0.0);
        let sol = FTS.inverse(&p, 0, 0.0);
        assert!(sol.clamped);
        let (_, pf) = FTS.forward(&sol.joints());
        assert!((pf - sol.position).norm() < 1e-12);
        // Fully stretched towards the point.
        assert!(pf.x > 1.3 && pf.x < 2.0);
    }

    #[test]
    fn validate_rejects_non_positive_lengths() {
        let bad = Arm::Articulated { l1: 0.2, l2: f64::NAN, l3: 0.5, l4: 0.0 };
        assert!(bad.validate().is_err());
        let bad = Arm::Articulated { l1: 0.2, l2: 0.5, l3: 0.5, l4: -0.1 };
        assert!(bad.validate().is_err());
        assert!(FTS.validate().is_ok());
    }
}
