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
        let mut inside = true;
        for i in 0..6 {
            let limit = &self.limits.0[i];
            if self.is_prismatic(i) {
                inside &= limit.contains(q[i], tol);
            } else {
                match limit.wrap_angle(q[i], tol) {
                    Some(a) => q[i] = a,
                    None => inside = false,
                }
            }
        }
        inside
    }
}
