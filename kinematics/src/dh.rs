//! Denavit–Hartenberg chains (Craig's modified convention) built from the paper's Appendix A.
//!
//! `T(i-1, i) = RotX(α_{i-1}) TransX(a_{i-1}) RotZ(θ_i) TransZ(d_i)`. This is the independent
//! check of the closed forms: tests compare [`crate::Manipulator::forward`] and the Jacobian
//! against these chains. Table A.3 is used with the spec's correction (line 3: θ3 = −90°).

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Matrix3, Matrix4, Vector3};

use crate::arm::Arm;
use crate::pose::Pose;
use crate::Joints;

/// Which parameter of a DH line a joint drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drive {
    /// A fixed line.
    Fixed,
    /// θ_i = joint value + offset.
    Theta(usize),
    /// d_i = joint value + offset (prismatic along z_i).
    D(usize),
    /// a_{i-1} = joint value + offset (prismatic along x_{i-1}, the Cartesian arm's X and Y).
    A(usize),
}

/// One line of a DH table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhLine {
    /// α_{i-1}
    pub alpha: f64,
    /// a_{i-1}
    pub a: f64,
    /// d_i
    pub d: f64,
    /// θ_i
    pub theta: f64,
    /// The joint (0-based index into the six) driving this line, and which parameter.
    pub drive: Drive,
}

impl DhLine {
    const fn new(alpha: f64, a: f64, d: f64, theta: f64, drive: Drive) -> Self {
        Self { alpha, a, d, theta, drive }
    }

    /// The line's transform for joint values `q`.
    pub fn transform(&self, q: &Joints) -> Matrix4<f64> {
        let (mut a, mut d, mut theta) = (self.a, self.d, self.theta);
        match self.drive {
            Drive::Fixed => {}
            Drive::Theta(j) => theta += q[j],
            Drive::D(j) => d += q[j],
            Drive::A(j) => a += q[j],
        }
        let (sa, ca) = self.alpha.sin_cos();
        let (st, ct) = theta.sin_cos();
        #[rustfmt::skip]
        let t = Matrix4::new(
            ct, -st, 0.0, a,
            st * ca, ct * ca, -sa, -sa * d,
            st * sa, ct * sa, ca, ca * d,
            0.0, 0.0, 0.0, 1.0,
        );
        t
    }
}

/// A full chain: the arm's lines then the wrist's five (at most 9 lines).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhChain {
    lines: [DhLine; 9],
    len: usize,
}

impl DhChain {
    /// The chain of `arm` with a wrist of offset `l` (Appendix A).
    pub fn new(arm: &Arm, l: f64) -> Self {
        use Drive::*;
        let h = FRAC_PI_2;
        let fixed = DhLine::new(0.0, 0.0, 0.0, 0.0, Fixed);
        let mut lines = [fixed; 9];
        let arm_lines: &[DhLine] = &match *arm {
            Arm::Cartesian => [
                DhLine::new(0.0, 0.0, 0.0, h, A(0)),
                DhLine::new(0.0, 0.0, 0.0, -h, A(1)),
                DhLine::new(0.0, 0.0, 0.0, 0.0, D(2)),
                fixed,
            ],
            Arm::CylindricalI => [
                DhLine::new(0.0, 0.0, 0.0, 0.0, D(0)),
                DhLine::new(0.0, 0.0, 0.0, h, Theta(1)),
                DhLine::new(h, 0.0, 0.0, 0.0, D(2)),
                fixed,
            ],
            Arm::CylindricalII => [
                DhLine::new(0.0, 0.0, 0.0, 0.0, D(0)),
                DhLine::new(0.0, 0.0, 0.0, 0.0, Theta(1)),
                DhLine::new(0.0, 0.0, 0.0, 0.0, A(2)),
                fixed,
            ],
            Arm::Spherical => [
                DhLine::new(0.0, 0.0, 0.0, 0.0, Theta(0)),
                DhLine::new(h, 0.0, 0.0, h, Theta(1)),
                DhLine::new(h, 0.0, 0.0, -h, D(2)),
                fixed,
            ],
            Arm::Articulated { l1, l2, l3, l4 } => [
                DhLine::new(0.0, 0.0, 0.0, 0.0, Theta(0)),
                DhLine::new(h, l1, 0.0, 0.0, Theta(1)),
                DhLine::new(0.0, l2, 0.0, h, Theta(2)),
                DhLine::new(h, l4, l3, h, Fixed),
            ],
        };
        let wrist_lines = [
            DhLine::new(0.0, 0.0, 0.0, h, Theta(3)),
            DhLine::new(h, 0.0, 0.0, h, Theta(4)),
            DhLine::new(h, 0.0, 0.0, 0.0, Theta(5)),
            DhLine::new(0.0, l, 0.0, 0.0, Theta(5)),
            DhLine::new(-h, 0.0, 0.0, -h, Theta(4)),
        ];
        let mut len = 0;
        for line in arm_lines.iter().filter(|x| **x != fixed).chain(wrist_lines.iter()) {
            lines[len] = *line;
            len += 1;
        }
        Self { lines, len }
    }

    /// The lines in order.
    pub fn lines(&self) -> &[DhLine] {
        &self.lines[..self.len]
    }

    /// Forward kinematics `B_H T` by multiplying the lines.
    pub fn forward(&self, q: &Joints) -> Pose {
        let t = self.lines().iter().fold(Matrix4::identity(), |t, line| t * line.transform(q));
        let r: Matrix3<f64> = t.fixed_view::<3, 3>(0, 0).into_owned();
        let p: Vector3<f64> = t.fixed_view::<3, 1>(0, 3).into_owned();
        Pose::new(r, p)
    }
}
