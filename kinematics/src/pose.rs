//! The commanded end-effector pose `B_H T` (Eq. 4).
//!
//! The rotation is kept as a plain 3×3 matrix, not a `Rotation3`: the paper's Eq. 16 command is
//! printed to three decimals and is not orthonormal, and the paper's numbers are reproduced only
//! if it is used as given (see the spec). The daemon's commands arrive as unit quaternions and
//! are exact.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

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

    /// The rotation as a unit quaternion `[x, y, z, w]` (orthonormalising it).
    pub fn quaternion_xyzw(&self) -> [f64; 4] {
        let r = nalgebra::Rotation3::from_matrix(&self.rotation);
        let q = UnitQuaternion::from_rotation_matrix(&r);
        [q.i, q.j, q.k, q.w]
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

    /// The largest entry of `|RᵀR − I|`: zero for an exact rotation.
    pub fn orthonormality_error(&self) -> f64 {
        (self.rotation.transpose() * self.rotation - Matrix3::identity()).amax()
    }
}
