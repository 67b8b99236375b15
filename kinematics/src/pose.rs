//! The commanded end-effector pose `B_H T` (Eq. 4).
//!
//! The rotation is kept as a plain 3×3 matrix, not a `Rotation3`: the paper's Eq. 16 command is
//! printed to three decimals and is not orthonormal, and the paper's numbers are reproduced only
//! if it is used as given (see the spec). The daemon's commands arrive as unit quaternions and
//! are exact.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// The bound on the polar-decomposition steps of [`Pose::try_quaternion_xyzw`].
pub const POLAR_STEPS: usize = 8;

/// An end-effector pose: the {H} origin and the rotation `B_H R` in the base frame {B}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// `B_H R`, as given (not re-orthonormalised).
    pub rotation: Matrix3<f64>,
    /// `{B P_H}` in metres.
    pub position: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::new(Matrix3::identity(), Vector3::zeros())
    }
}

impl Pose {
    /// A pose from a rotation matrix (used as given) and a position.
    pub fn new(rotation: Matrix3<f64>, position: Vector3<f64>) -> Self {
        Self { rotation, position }
    }

    /// A pose from a position and a quaternion `[x, y, z, w]`, normalised here (the caller has
    /// already checked that its norm is close to one).
    pub fn from_quaternion(position: [f64; 3], xyzw: [f64; 4]) -> Self {
        let q = UnitQuaternion::from_quaternion(Quaternion::new(xyzw[3], xyzw[0], xyzw[1], xyzw[2]));
        Self::new(q.to_rotation_matrix().into_inner(), Vector3::from(position))
    }

    /// The rotation as a unit quaternion `[x, y, z, w]` (orthonormalising it), or `[NaN; 4]`
    /// when the matrix is not a rotation (see [`Pose::try_quaternion_xyzw`]). Never loops: the
    /// cost is a fixed number of 3×3 operations whatever the input.
    pub fn quaternion_xyzw(&self) -> [f64; 4] {
        self.try_quaternion_xyzw().unwrap_or([f64::NAN; 4])
    }

    /// The rotation as a unit quaternion `[x, y, z, w]`, orthonormalised to the nearest rotation
    /// (the polar factor), or `None` when an entry is not finite, or the matrix is singular, a
    /// reflection or too far from a rotation (max `|RᵀR − I|` above 0.5) for the result to mean
    /// anything.
    ///
    /// Closed form with a bounded cost (nalgebra's `Rotation3::from_matrix` iterates until it
    /// converges, which is forever on NaN): finiteness is checked first; at most
    /// [`POLAR_STEPS`] Newton steps `R ← (R + R⁻ᵀ)/2` of the polar decomposition (quadratic
    /// convergence: an error of 0.05 is below 1e-15 after five) give the nearest rotation; then
    /// Shepperd's method (nalgebra's `UnitQuaternion::from_rotation_matrix`) turns it into a
    /// quaternion from its largest diagonal combination, so no square root of a small number is
    /// taken.
    pub fn try_quaternion_xyzw(&self) -> Option<[f64; 4]> {
        let m = &self.rotation;
        if !m.iter().all(|v| v.is_finite()) || self.orthonormality_error() > 0.5 {
            return None;
        }
        let mut r = *m;
        for _ in 0..POLAR_STEPS {
            // Written so that NaN fails too.
            if r.determinant().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
            let next = 0.5 * (r + r.try_inverse()?.transpose());
            let change = (next - r).amax();
            r = next;
            if change < 1e-15 {
                break;
            }
        }
        // nalgebra's conversion is Shepperd's closed form; `r` is orthonormal to rounding here.
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        let q = UnitQuaternion::new_normalize(q.into_inner());
        let out = [q.i, q.j, q.k, q.w];
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    /// The paper's Eq. 16 command, exactly as printed (not orthonormal).
    pub fn paper_eq16() -> Self {
        Self::paper_eq17(1.0).with_position(Vector3::new(0.600, 0.300, 0.600))
    }

    /// The paper's Eq. 17 command: the Eq. 16 rotation at reach `s` along (0.667, 0.333, 0.667).
    pub fn paper_eq17(s: f64) -> Self {
        let rotation = Matrix3::new(
            -0.211, -0.480, -0.852, //
            0.857, 0.328, -0.397, //
            0.470, -0.814, 0.342,
        );
        Self::new(rotation, Vector3::new(0.667 * s, 0.333 * s, 0.667 * s))
    }

    /// The same rotation at another position.
    pub fn with_position(mut self, position: Vector3<f64>) -> Self {
        self.position = position;
        self
    }

    /// A rigid transform from a position, m, and roll, pitch and yaw about the fixed x, y and z
    /// axes, rad (URDF's `rpy`: `R = Rz(yaw) · Ry(pitch) · Rx(roll)`).
    pub fn from_rpy(position: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Self::new(r.into_inner(), Vector3::from(position))
    }

    /// `self · other`: `other` expressed in the frame `self` is given in (`A_B T · B_C T =
    /// A_C T`).
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose::new(self.rotation * other.rotation, self.position + self.rotation * other.position)
    }

    /// The inverse transform (`A_B T → B_A T`), for an orthonormal rotation.
    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose::new(rt, -(rt * self.position))
    }

    /// A point given in this pose's frame, in the frame the pose is given in.
    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.position + self.rotation * p
    }

    /// Whether this is the identity transform, exactly.
    pub fn is_identity(&self) -> bool {
        self.rotation == Matrix3::identity() && self.position == Vector3::zeros()
    }

    /// The largest entry of `|RᵀR − I|`: zero for an exact rotation.
    pub fn orthonormality_error(&self) -> f64 {
        (self.rotation.transpose() * self.rotation - Matrix3::identity()).amax()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotation_of(q: [f64; 4]) -> Matrix3<f64> {
        Pose::from_quaternion([0.0; 3], q).rotation
    }

    #[test]
    fn the_quaternion_of_a_rotation_round_trips_in_every_branch_of_the_conversion() {
        // Large w, x, y, z in turn, and the half-turns where w = 0.
        for q in [
            [0.1, 0.2, 0.3, 0.927_361_849_549_570_3],
            [0.9, 0.3, -0.2, 0.244_948_974_278_317_8],
            [0.2, -0.9, 0.3, 0.244_948_974_278_317_8],
            [-0.3, 0.2, 0.9, 0.244_948_974_278_317_8],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ] {
            let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            let q = q.map(|v| v / n);
            let back = Pose::new(rotation_of(q), Vector3::zeros()).quaternion_xyzw();
            // q and -q are the same rotation.
            let dot: f64 = q.iter().zip(back).map(|(a, b)| a * b).sum();
            assert!((dot.abs() - 1.0).abs() < 1e-12, "{q:?} -> {back:?}");
        }
    }

    #[test]
    fn a_not_quite_orthonormal_matrix_gives_its_nearest_rotation() {
        let eq16 = Pose::paper_eq16();
        let q = eq16.quaternion_xyzw();
        let r = rotation_of(q);
        // The polar factor is orthonormal, within the printed matrix's rounding of it, and
        // symmetric-positive away from it: Rᵀ M is symmetric.
        assert!((r - eq16.rotation).amax() < 2e-3);
        let s = r.transpose() * eq16.rotation;
        assert!((s - s.transpose()).amax() < 1e-12, "{s}");
    }

    #[test]
    fn non_finite_or_degenerate_matrices_give_none_at_once() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308] {
            let mut m = Matrix3::identity();
            m[(1, 2)] = bad;
            assert_eq!(Pose::new(m, Vector3::zeros()).try_quaternion_xyzw(), None, "{bad}");
            assert!(Pose::new(m, Vector3::zeros()).quaternion_xyzw().iter().all(|v| v.is_nan()));
        }
        let reflection = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert_eq!(Pose::new(reflection, Vector3::zeros()).try_quaternion_xyzw(), None);
        assert_eq!(Pose::new(Matrix3::zeros(), Vector3::zeros()).try_quaternion_xyzw(), None);
    }
}
