//! The damped least-squares step used near coupled singularities (Section 7.3's remedy).
//!
//! `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`, with `e = [p_target − p(q); ω_err]` and the damping schedule
//! `λ² = λ_max² (1 − |det J| / d₀)²` below the threshold d₀ and 0 above it: continuous with a
//! continuous slope at d₀, so the step does not jump when the threshold is crossed, and with
//! λ = 0 the step is the plain Newton step `J⁻¹ e`.
//!
//! Why `|det J|` and not the smallest singular value σ_min: the determinant is what the paper
//! analyses and what the daemon already computes each tick to pick its mode (an LU of a 6×6,
//! tens of nanoseconds), while σ_min needs an SVD of the 6×6 (microseconds). The price is that
//! `det J` mixes units (m³ for arms with revolute joints) and says nothing about the direction
//! that is lost, so d₀ is set per manipulator in its configuration; σ_min would be the better
//! measure for a manipulator whose Jacobian is badly scaled but not singular.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::jacobian::jacobian_and_pose;
use crate::manipulator::Manipulator;
use crate::pose::Pose;
use crate::Joints;

/// When and how hard to damp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingSchedule {
    /// d₀: damping starts when `|det J|` falls below this (> 0).
    pub det_threshold: f64,
    /// λ_max: the damping at `det J = 0` (> 0; units of the task error).
    pub lambda_max: f64,
}

impl Default for DampingSchedule {
    fn default() -> Self {
        Self { det_threshold: 1e-3, lambda_max: 0.05 }
    }
}

impl DampingSchedule {
    /// λ² for a Jacobian with determinant `det`.
    #[inline]
    pub fn lambda_squared(&self, det: f64) -> f64 {
        let x = det.abs() / self.det_threshold;
        if x >= 1.0 {
            0.0
        } else {
            let k = 1.0 - x;
            self.lambda_max * self.lambda_max * k * k
        }
    }
}

/// The rotation error vector from `current` to `target` (both in {B}):
/// `½ Σᵢ cᵢ × tᵢ` over the columns. Its norm is sin(angle) for exact rotations; for a
/// non-orthonormal target it measures only the rotational part of the mismatch.
#[inline]
pub fn orientation_error(current: &Matrix3<f64>, target: &Matrix3<f64>) -> Vector3<f64> {
    let mut e = Vector3::zeros();
    for i in 0..3 {
        e += current.column(i).cross(&target.column(i));
    }
    0.5 * e
}

/// `[p_target − p; ω_err]`.
#[inline]
pub fn pose_error(current: &Pose, target: &Pose) -> Vector6<f64> {
    let dp = target.position - current.position;
    let dw = orientation_error(&current.rotation, &target.rotation);
    Vector6::new(dp.x, dp.y, dp.z, dw.x, dw.y, dw.z)
}

/// One damped least-squares step and what it was computed with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedStep {
    /// Δq.
    pub delta: Joints,
    /// λ² used.
    pub lambda_squared: f64,
    /// det J at the starting joints.
    pub det: f64,
}

/// The damped step from `q` toward `target`.
pub fn damped_step(m: &Manipulator, q: &Joints, target: &Pose, schedule: &DampingSchedule) -> DampedStep {
    let (j, pose) = jacobian_and_pose(m, q);
    let det = j.determinant();
    let e = pose_error(&pose, target);
    let lambda_squared = schedule.lambda_squared(det);
    DampedStep { delta: damped_solve(&j, &e, lambda_squared), lambda_squared, det }
}

/// `Jᵀ (J Jᵀ + λ² I)⁻¹ e`; a tiny floor on λ² keeps an exactly singular J solvable.
pub fn damped_solve(j: &Matrix6<f64>, e: &Vector6<f64>, lambda_squared: f64) -> Vector6<f64> {
    let jjt = j * j.transpose();
    let mut lambda_squared = lambda_squared;
    for _ in 0..4 {
        let a = jjt + Matrix6::identity() * lambda_squared;
        if let Some(chol) = a.cholesky() {
            return j.transpose() * chol.solve(e);
        }
        lambda_squared = (lambda_squared * 100.0).max(1e-12);
    }
    Vector6::zeros()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damping_is_zero_above_threshold_and_continuous_at_it() {
        let s = DampingSchedule { det_threshold: 0.01, lambda_max: 0.1 };
        assert_eq!(s.lambda_squared(0.02), 0.0);
        assert_eq!(s.lambda_squared(-0.01), 0.0);
        assert!(s.lambda_squared(0.01 * (1.0 - 1e-9)) < 1e-18);
        assert!((s.lambda_squared(0.0) - 0.01).abs() < 1e-15);
        // Monotone as |det| falls.
        let mut prev = 0.0;
        for k in (0..100).rev() {
            let l = s.lambda_squared(k as f64 * 1e-4);
            assert!(l >= prev);
            prev = l;
        }
    }
}
