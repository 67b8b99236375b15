//! The tool and the mount: where the commanded point is, and where the arm stands.
//!
//! The kinematics of the paper end at the hand frame {H} in the base frame {B}. A cell adds two
//! rigid transforms around them:
//!
//! - the **mount**, `W_B T`: the base frame {B} in the world frame {W} (an arm on a pedestal,
//!   hung from a gantry, tilted);
//! - the **tool**, `H_T T`: the tool frame {T} in {H} (a gripper's tip, a probe, a torch).
//!
//! A command names the tool frame in the world, and the solver needs the hand in the base:
//! `B_H T = (W_B T)⁻¹ · W_T T · (H_T T)⁻¹`; forward kinematics goes the other way,
//! `W_T T = W_B T · B_H T · H_T T`. With both transforms the identity (the default) every
//! function here returns its argument unchanged, bit for bit, so the paper's tables and every
//! earlier result stand.
//!
//! Pure arithmetic on fixed-size types; no allocation.

use nalgebra::{Matrix3, Vector3};

use crate::pose::Pose;

/// The mount and the tool of a cell (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    /// `W_B T`: {B} in {W}.
    base: Pose,
    /// `H_T T`: {T} in {H}.
    tool: Pose,
    /// `H_T T⁻¹`, kept to save the inversion per tick.
    tool_inverse: Pose,
    base_identity: bool,
    tool_identity: bool,
}

impl Default for Frames {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Frames {
    /// No mount, no tool: {W} = {B} and {T} = {H}.
    pub const IDENTITY: Frames = Frames {
        base: Pose {
            rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
            position: Vector3::new(0.0, 0.0, 0.0),
        },
        tool: Pose {
            rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
            position: Vector3::new(0.0, 0.0, 0.0),
        },
        tool_inverse: Pose {
            rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
            position: Vector3::new(0.0, 0.0, 0.0),
        },
        base_identity: true,
        tool_identity: true,
    };

    /// The frames of a cell: `base` is `W_B T`, `tool` is `H_T T` (both with orthonormal
    /// rotations, as [`Pose::from_rpy`] makes them).
    pub fn new(base: Pose, tool: Pose) -> Self {
        Self {
            base,
            tool,
            tool_inverse: tool.inverse(),
            base_identity: base.is_identity(),
            tool_identity: tool.is_identity(),
        }
    }

    /// `W_B T`.
    pub fn base(&self) -> &Pose {
        &self.base
    }

    /// `H_T T`.
    pub fn tool(&self) -> &Pose {
        &self.tool
    }

    /// The tool point in {H}, m.
    pub fn tool_point(&self) -> Vector3<f64> {
        self.tool.position
    }

    /// Whether both transforms are the identity.
    pub fn is_identity(&self) -> bool {
        self.base_identity && self.tool_identity
    }

    /// `B_T T` from `B_H T`: the tool in the base frame.
    #[inline]
    pub fn tool_in_base(&self, hand_in_base: &Pose) -> Pose {
        if self.tool_identity {
            *hand_in_base
        } else {
            hand_in_base.compose(&self.tool)
        }
    }

    /// `B_H T` from `B_T T`: the hand that puts the tool there.
    #[inline]
    pub fn hand_in_base(&self, tool_in_base: &Pose) -> Pose {
        if self.tool_identity {
            *tool_in_base
        } else {
            tool_in_base.compose(&self.tool_inverse)
        }
    }

    /// `W_X T` from `B_X T`: a pose in the base frame, in the world frame.
    #[inline]
    pub fn base_to_world(&self, in_base: &Pose) -> Pose {
        if self.base_identity {
            *in_base
        } else {
            self.base.compose(in_base)
        }
    }

    /// `B_X T` from `W_X T`.
    #[inline]
    pub fn world_to_base(&self, in_world: &Pose) -> Pose {
        if self.base_identity {
            *in_world
        } else {
            Pose::new(
                self.base.rotation.transpose() * in_world.rotation,
                self.base.rotation.transpose() * (in_world.position - self.base.position),
            )
        }
    }

    /// A direction (a velocity, an angular velocity) given in {W}, in {B}.
    #[inline]
    pub fn world_vector_to_base(&self, v: &Vector3<f64>) -> Vector3<f64> {
        if self.base_identity {
            *v
        } else {
            self.base.rotation.transpose() * v
        }
    }

    /// The tool in the world (`W_T T`) from the hand in the base (`B_H T`, forward kinematics).
    #[inline]
    pub fn tool_in_world(&self, hand_in_base: &Pose) -> Pose {
        self.base_to_world(&self.tool_in_base(hand_in_base))
    }

    /// The hand in the base (`B_H T`, what the solver takes) from the tool in the world
    /// (`W_T T`, what a command gives).
    #[inline]
    pub fn hand_from_world_tool(&self, tool_in_world: &Pose) -> Pose {
        self.hand_in_base(&self.world_to_base(tool_in_world))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell() -> Frames {
        Frames::new(
            Pose::from_rpy([0.3, -0.2, 0.8], [0.1, -0.4, 2.0]),
            Pose::from_rpy([0.01, 0.02, 0.15], [0.3, 0.2, -0.1]),
        )
    }

    #[test]
    fn identity_frames_return_the_pose_unchanged_bit_for_bit() {
        let f = Frames::IDENTITY;
        assert!(f.is_identity());
        let p = Pose::paper_eq16();
        assert_eq!(f.tool_in_world(&p), p);
        assert_eq!(f.hand_from_world_tool(&p), p);
        assert_eq!(Frames::new(Pose::default(), Pose::default()), Frames::IDENTITY);
    }

    #[test]
    fn world_tool_and_base_hand_are_inverse_maps() {
        let f = cell();
        assert!(!f.is_identity());
        let hand = Pose::from_rpy([0.6, 0.3, 0.6], [0.5, -0.3, 1.2]);
        let tool = f.tool_in_world(&hand);
        let back = f.hand_from_world_tool(&tool);
        assert!((back.position - hand.position).norm() < 1e-15);
        assert!((back.rotation - hand.rotation).amax() < 1e-15);
        // The tool point is 0.15 m (and a bit) from the hand origin, wherever the hand is.
        let d = (tool.position - f.base_to_world(&hand).position).norm();
        assert!((d - f.tool_point().norm()).abs() < 1e-15, "{d}");
    }

    #[test]
    fn rpy_is_urdf_fixed_axes_roll_pitch_yaw() {
        let yaw = Pose::from_rpy([0.0; 3], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!((yaw.rotation * Vector3::x() - Vector3::y()).norm() < 1e-15);
        let pitch = Pose::from_rpy([0.0; 3], [0.0, std::f64::consts::FRAC_PI_2, 0.0]);
        assert!((pitch.rotation * Vector3::z() - Vector3::x()).norm() < 1e-15);
        // Roll first, then pitch, then yaw, all about the fixed axes.
        let (r, p, y) = (0.2, -0.5, 1.1);
        let all = Pose::from_rpy([0.0; 3], [r, p, y]).rotation;
        let rz = Pose::from_rpy([0.0; 3], [0.0, 0.0, y]).rotation;
        let ry = Pose::from_rpy([0.0; 3], [0.0, p, 0.0]).rotation;
        let rx = Pose::from_rpy([0.0; 3], [r, 0.0, 0.0]).rotation;
        assert!((all - rz * ry * rx).amax() < 1e-15);
    }
}
