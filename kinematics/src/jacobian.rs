//! The 6×6 Jacobian of Eq. 23 and its determinant.
//!
//! Rows are `[v of the {H} origin; ω]`, both in {B}; columns are the six joints. The arm
//! columns come from the arms' joint axes, the wrist columns from its DH lines (Table A.5):
//! θ5 and θ6 each drive two lines, so their columns sum two twists. This gives Eq. 24 exactly,
//! `det = 4 c5 c6²` for the Cartesian arm, and agrees with finite differences of FK (tests).

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::arm::Arm;
use crate::manipulator::Manipulator;
use crate::pose::Pose;
use crate::wrist::{Wrist, WristTrig};
use crate::Joints;

/// The 6×6 Jacobian at `q`.
pub fn jacobian(m: &Manipulator, q: &Joints) -> Matrix6<f64> {
    jacobian_and_pose(m, q).0
}

/// The Jacobian and the FK pose at `q` (equal to [`Manipulator::forward`]), from one evaluation
/// of each joint's sine and cosine.
// Always inlined, so that `jacobian` drops the pose's rotation product it does not use.
#[inline(always)]
pub fn jacobian_and_pose(m: &Manipulator, q: &Joints) -> (Matrix6<f64>, Pose) {
    // raw: the arm joints' cosines and sines, laid out as in `Arm::at`.
    let (rf, pf, raw) = m.arm().forward_raw(&[q[0], q[1], q[2]]);
    let w = WristTrig::from_angles([q[3], q[4], q[5]]);
    let d = rf * m.wrist().position(&w); // {F} origin -> {H} origin, in {B}
    let p = pf + d;
    let mut j = Matrix6::zeros();
    let z = Vector3::z();
    let mut set = |col: usize, v: Vector3<f64>, omega: Vector3<f64>| {
        j.fixed_view_mut::<3, 1>(0, col).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, col).copy_from(&omega);
    };
    let revolute = |axis: Vector3<f64>, origin: Vector3<f64>| (axis.cross(&(p - origin)), axis);
    let prismatic = |axis: Vector3<f64>| (axis, Vector3::zeros());
    let o = Vector3::zeros();
    match *m.arm() {
        Arm::Cartesian => {
            for (i, axis) in [Vector3::x(), Vector3::y(), z].into_iter().enumerate() {
                let (v, w) = prismatic(axis);
                set(i, v, w);
            }
        }
        Arm::CylindricalI | Arm::CylindricalII => {
            let (c, s) = (raw[1], raw[2]);
            let (v, w) = prismatic(z);
            set(0, v, w);
            let (v, w) = revolute(z, o);
            set(1, v, w);
            let (v, w) = prismatic(Vector3::new(c, s, 0.0));
            set(2, v, w);
        }
        Arm::Spherical => {
            let (ct, st, cp, sp) = (raw[0], raw[1], raw[2], raw[3]);
            let (v, w) = revolute(z, o);
            set(0, v, w);
            let (v, w) = revolute(Vector3::new(st, -ct, 0.0), o);
            set(1, v, w);
            let (v, w) = prismatic(Vector3::new(ct * cp, st * cp, sp));
            set(2, v, w);
        }
        Arm::Articulated { l1, l2, .. } => {
            let (c1, s1, c2, s2) = (raw[0], raw[1], raw[2], raw[3]);
            let axis = Vector3::new(s1, -c1, 0.0);
            let shoulder = l1 * Vector3::new(c1, s1, 0.0);
            let elbow = shoulder + l2 * Vector3::new(c1 * c2, s1 * c2, s2);
            let (v, w) = revolute(z, o);
            set(0, v, w);
            let (v, w) = revolute(axis, shoulder);
            set(1, v, w);
            let (v, w) = revolute(axis, elbow);
            set(2, v, w);
        }
    }
    // Wrist: axes in {F}, then rotated into {B}.
    let r = Wrist::rotation(&w);
    let z4 = rf * z;
    let z5 = rf * Vector3::new(w.c4, w.s4, 0.0);
    let z6 = rf * Vector3::new(-w.s4 * w.c5, w.c4 * w.c5, w.s5);
    let z_h = rf * r.column(2);
    set(3, z4.cross(&d), z4);
    set(4, z5.cross(&d), z5 + z_h);
    set(5, z6.cross(&d), 2.0 * z6);
    // As `Manipulator::forward` computes it: rf · F_H R, pf + rf · {F P_H}.
    (j, Pose::new(rf * r, p))
}

/// The determinant of [`jacobian`] (LU, no allocation).
pub fn jacobian_det(m: &Manipulator, q: &Joints) -> f64 {
    jacobian(m, q).determinant()
}

/// The condition number of `j`: its largest singular value over its smallest (1 for an
/// isotropic Jacobian, ∞ at a singularity or for a non-finite `j`). The singular values come
/// from nalgebra's SVD of the fixed-size matrix, bounded to [`SVD_ITERATIONS`] sweeps (no
/// allocation, no endless loop on NaN). Mixed units, as MoveIt Servo's: the rows are m/s and
/// rad/s per joint rate.
pub fn condition_number(j: &Matrix6<f64>) -> f64 {
    match nalgebra::linalg::SVD::try_new(*j, false, false, f64::EPSILON, SVD_ITERATIONS) {
        Some(svd) => {
            let (max, min) = (svd.singular_values.max(), svd.singular_values.min());
            if min > 0.0 && max.is_finite() {
                max / min
            } else {
                f64::INFINITY
            }
        }
        None => f64::INFINITY,
    }
}

/// The most SVD sweeps [`condition_number`] allows.
pub const SVD_ITERATIONS: usize = 200;

/// How close to a singularity a Jacobian is, by one of two measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SingularityMeasure {
    /// `|det J|`: falls to 0 at a singularity; one LU (what the daemon computes every tick
    /// anyway).
    DetJ,
    /// The condition number of J: grows to ∞ at a singularity; an SVD (a few µs).
    ConditionNumber,
}

impl SingularityMeasure {
    /// The measure of `j`.
    #[inline]
    pub fn of(self, j: &Matrix6<f64>) -> f64 {
        match self {
            Self::DetJ => j.determinant().abs(),
            Self::ConditionNumber => condition_number(j),
        }
    }

    /// How far `value` lies from the singularity toward safety, 0 at `halt` and 1 at
    /// `slowdown` (clamped; a NaN value is 0): the same orientation for both measures.
    #[inline]
    pub fn margin(self, value: f64, slowdown: f64, halt: f64) -> f64 {
        let x = match self {
            Self::DetJ => (value - halt) / (slowdown - halt),
            Self::ConditionNumber => (halt - value) / (halt - slowdown),
        };
        if x >= 1.0 {
            1.0
        } else if x > 0.0 {
            x
        } else {
            0.0
        }
    }

    /// Whether `next` lies closer to the singularity than `now`.
    #[inline]
    pub fn worse(self, now: f64, next: f64) -> bool {
        match self {
            Self::DetJ => next < now,
            Self::ConditionNumber => next > now,
        }
    }

    /// The configuration file's name (`"det"`, `"condition"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::DetJ => "det",
            Self::ConditionNumber => "condition",
        }
    }
}

/// The spec's corrected closed-form determinants (Eqs. 24–27), for tests; `None` for the
/// articulated arm, which has none.
pub fn closed_form_det(m: &Manipulator, q: &Joints) -> Option<f64> {
    let w = WristTrig::from_angles([q[3], q[4], q[5]]);
    let l = m.wrist().offset;
    let (k1, _) = w.k1_k2();
    let (c5, c6) = (w.c5, w.c6);
    match m.arm() {
        Arm::Cartesian => Some(4.0 * c5 * c6 * c6),
        Arm::CylindricalI => {
            let r = q[2];
            Some(-2.0 * c6 * (2.0 * r * c5 * c6 + l * (1.0 - k1 * k1)))
        }
        Arm::CylindricalII => Some(-4.0 * q[2] * c5 * c6 * c6),
        Arm::Spherical => {
            let (r, cp) = (q[2], q[1].cos());
            Some(c6 * cp * (l + 2.0 * r * c5 * c6) * (2.0 * r + l * c5 * c6))
        }
        Arm::Articulated { .. } => None,
    }
}

/// The Jacobian by central finite differences of FK (for tests): position columns are
/// `∂p/∂q`, rotation columns the vee of `(∂R/∂q) Rᵀ`.
pub fn numeric_jacobian(m: &Manipulator, q: &Joints, h: f64) -> Matrix6<f64> {
    let mut j = Matrix6::zeros();
    let r0 = m.forward(q).rotation;
    for i in 0..6 {
        let mut qp = *q;
        let mut qm = *q;
        qp[i] += h;
        qm[i] -= h;
        let (fp, fm) = (m.forward(&qp), m.forward(&qm));
        let dp = (fp.position - fm.position) / (2.0 * h);
        let dr: Matrix3<f64> = (fp.rotation - fm.rotation) / (2.0 * h);
        let s = dr * r0.transpose();
        let omega = Vector3::new(s[(2, 1)] - s[(1, 2)], s[(0, 2)] - s[(2, 0)], s[(1, 0)] - s[(0, 1)]) * 0.5;
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&dp);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&omega);
    }
    j
}
