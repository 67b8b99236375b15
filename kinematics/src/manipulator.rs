//! A manipulator: one of the five arms with the double universal joint wrist and joint limits.

use nalgebra::Vector3;

use crate::arm::Arm;
use crate::error::Result;
use crate::limits::JointLimits;
use crate::pose::Pose;
use crate::wrist::{Wrist, WristTrig};
use crate::Joints;

/// An arm, the wrist and the limits of all six joints, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Manipulator {
    arm: Arm,
    wrist: Wrist,
    limits: JointLimits,
}

impl Manipulator {
    /// Checks the dimensions and limits.
    pub fn new(arm: Arm, wrist: Wrist, limits: JointLimits) -> Result<Self> {
        arm.validate()?;
        wrist.validate()?;
        limits.validate()?;
        Ok(Self { arm, wrist, limits })
    }

    /// The arm.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The wrist.
    pub fn wrist(&self) -> &Wrist {
        &self.wrist
    }

    /// The joint limits.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// Whether joint `i` (0..6) is prismatic.
    pub fn is_prismatic(&self, i: usize) -> bool {
        i < 3 && self.arm.kind().is_prismatic(i)
    }

    /// The squared joint-space distance between `a` and `b`: revolute joints compared modulo
    /// 2π (the nearest turn), prismatic ones as they are (rad² and m² added: a heuristic
    /// measure for choosing between solutions, not a metric of the arm).
    pub fn joint_distance(&self, a: &Joints, b: &Joints) -> f64 {
        (0..6)
            .map(|i| {
                let d = a[i] - b[i];
                if self.is_prismatic(i) {
                    d * d
                } else {
                    crate::wrap_pi(d).powi(2)
                }
            })
            .sum()
    }

    /// Forward kinematics from the closed forms: `B_H T = B_F T · F_H T` (Eq. 3).
    pub fn forward(&self, q: &Joints) -> Pose {
        let (rf, pf) = self.arm.forward(&[q[0], q[1], q[2]]);
        let w = WristTrig::from_angles([q[3], q[4], q[5]]);
        self.compose(&rf, &pf, &w)
    }

    /// `B_H T` from the forearm frame and the wrist state.
    #[inline]
    pub(crate) fn compose(&self, rf: &nalgebra::Matrix3<f64>, pf: &Vector3<f64>, w: &WristTrig) -> Pose {
        Pose::new(rf * Wrist::rotation(w), pf + rf * self.wrist.position(w))
    }

    /// Puts every revolute joint on its 2π-equivalent inside the limits and reports whether
    /// all joints then lie within them (tolerance `tol`).
    pub fn wrap_into_limits(&self, q: &mut Joints, tol: f64) -> bool {
        self.limits.wrap_into(q, tol, |i| self.is_prismatic(i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Arm, JointLimits, Wrist};

    #[test]
    fn joint_distance_wraps_revolute_joints_only() {
        let cartesian = Manipulator::new(Arm::Cartesian, Wrist::new(0.041), JointLimits::paper()).unwrap();
        let a = Joints::zeros();
        // 4 m along X is 16 m², not (4 − 2π)² as if the prismatic joint were an angle.
        let b = Joints::new(4.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert!((cartesian.joint_distance(&a, &b) - 16.0).abs() < 1e-12);
        // A wrist joint 2π − 0.1 rad away is 0.1 rad away.
        let c = Joints::new(0.0, 0.0, 0.0, 2.0 * std::f64::consts::PI - 0.1, 0.0, 0.0);
        assert!((cartesian.joint_distance(&a, &c) - 0.01).abs() < 1e-12);
    }
}
