//! The double universal joint wrist (Table A.5, Appendix B).
//!
//! Three freedoms θ4, θ5, θ6 and an offset L between the universal joints, so that
//! `{F P_H} = L (K1, K2, c5 c6)` depends on the orientation: position and orientation do not
//! decouple. The inverse orientation uses the spec's well-conditioned forms of B.2a–c:
//! `θ4 = atan2(−F, −E)`, `θ5 = atan(r31 / (r32 + 1))`,
//! `θ6 = ½ atan2((r23 c4 − r13 s4) s5 − r33 c5, r13 c4 + r23 s4)`, computed as sines and
//! cosines (no trigonometric calls inside the iteration), and the four solutions of Table B.1.

use nalgebra::{Matrix3, Vector3};

use crate::arm::planar_norm;
use crate::error::{KinematicsError, Result};

/// Below this, `r32 + 1` (= 2 c5² c6²) or the θ4 vector is degenerate: the wrist is singular.
const SINGULAR: f64 = 1e-12;

/// The wrist's geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrist {
    /// L, the offset between the universal joints, metres (0.041 for the commercial wrist).
    pub offset: f64,
}

/// The rows of Table B.1: the four wrist angle sets that give one rotation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WristFamily {
    /// (θ4, θ5, θ6): θ5, θ6 ∈ (−90°, 90°).
    One,
    /// (θ4, θ5, θ6 + π): offset reversed.
    Two,
    /// (θ4, θ5 + π, −θ6): offset reversed.
    Three,
    /// (θ4, θ5 + π, −θ6 + π): the same pose as row 1.
    Four,
}

impl WristFamily {
    /// All four, in table order.
    pub const ALL: [WristFamily; 4] =
        [WristFamily::One, WristFamily::Two, WristFamily::Three, WristFamily::Four];

    /// 0-based row index.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The sign of `c5 c6` on this row (rows 2 and 3 reverse the offset).
    pub fn offset_sign(self) -> f64 {
        match self {
            WristFamily::One | WristFamily::Four => 1.0,
            WristFamily::Two | WristFamily::Three => -1.0,
        }
    }

    /// The ranges of θ5 and θ6 (as open intervals, radians, possibly wrapping) on this row.
    pub(crate) fn angle_ranges(self) -> [(f64, f64); 2] {
        use std::f64::consts::FRAC_PI_2 as H;
        let low = (-H, H);
        let high = (H, 3.0 * H);
        match self {
            WristFamily::One => [low, low],
            WristFamily::Two => [low, high],
            WristFamily::Three => [high, low],
            WristFamily::Four => [high, high],
        }
    }
}

/// Wrist angles held as cosines and sines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WristTrig {
    /// cos θ4, sin θ4
    pub c4: f64,
    /// sin θ4
    pub s4: f64,
    /// cos θ5
    pub c5: f64,
    /// sin θ5
    pub s5: f64,
    /// cos θ6
    pub c6: f64,
    /// sin θ6
    pub s6: f64,
    /// The rotation was at a wrist singularity (c5 c6 ≈ 0): θ4 is then arbitrary.
    pub singular: bool,
}

impl WristTrig {
    /// From angles.
    pub fn from_angles(q: [f64; 3]) -> Self {
        let (s4, c4) = q[0].sin_cos();
        let (s5, c5) = q[1].sin_cos();
        let (s6, c6) = q[2].sin_cos();
        Self { c4, s4, c5, s5, c6, s6, singular: false }
    }

    /// The angles (θ4, θ5, θ6), each in (−π, π].
    pub fn angles(&self) -> [f64; 3] {
        [self.s4.atan2(self.c4), self.s5.atan2(self.c5), self.s6.atan2(self.c6)]
    }

    /// This solution moved to another row of Table B.1 (from row 1).
    pub fn on_family(mut self, family: WristFamily) -> Self {
        match family {
            WristFamily::One => {}
            WristFamily::Two => {
                self.c6 = -self.c6;
                self.s6 = -self.s6;
            }
            WristFamily::Three => {
                self.c5 = -self.c5;
                self.s5 = -self.s5;
                self.s6 = -self.s6;
            }
            WristFamily::Four => {
                self.c5 = -self.c5;
                self.s5 = -self.s5;
                (self.c6, self.s6) = (-self.c6, self.s6);
            }
        }
        self
    }

    /// K1 and K2 of Eq. B.1.
    #[inline]
    pub fn k1_k2(&self) -> (f64, f64) {
        let k1 = self.c4 * self.s6 + self.s4 * self.s5 * self.c6;
        let k2 = self.s4 * self.s6 - self.c4 * self.s5 * self.c6;
        (k1, k2)
    }
}

impl Wrist {
    /// A wrist with offset `offset` (metres).
    pub fn new(offset: f64) -> Self {
        Self { offset }
    }

    /// Checks the offset: finite and ≥ 0.
    pub fn validate(&self) -> Result<()> {
        if self.offset.is_finite() && self.offset >= 0.0 {
            Ok(())
        } else {
            Err(KinematicsError::BadLength { name: "wrist offset", value: self.offset, rule: ">= 0" })
        }
    }

    /// `{F P_H} = L (K1, K2, c5 c6)`.
    #[inline]
    pub fn position(&self, w: &WristTrig) -> Vector3<f64> {
        let (k1, k2) = w.k1_k2();
        self.offset * Vector3::new(k1, k2, w.c5 * w.c6)
    }

    /// `F_H R` of Eq. B.1 (with the spec's corrected entry (3,2)).
    pub fn rotation(w: &WristTrig) -> Matrix3<f64> {
        let (k1, k2) = w.k1_k2();
        let (s4, c4, s5, c5, s6, c6) = (w.s4, w.c4, w.s5, w.c5, w.s6, w.c6);
        Matrix3::new(
            2.0 * s5 * c6 * k1 - s4,
            2.0 * c5 * c6 * k1,
            -2.0 * s6 * k1 + c4,
            2.0 * s5 * c6 * k2 + c4,
            2.0 * c5 * c6 * k2,
            -2.0 * s6 * k2 + s4,
            2.0 * s5 * c5 * c6 * c6,
            2.0 * c5 * c5 * c6 * c6 - 1.0,
            -2.0 * c5 * s6 * c6,
        )
    }

    /// Inverse orientation, Table B.1 row 1: θ5 ∈ (−90°, 90°), θ6 ∈ (−90°, 90°], from
    /// `r = F_H R` (used as given).
    pub fn inverse(r: &Matrix3<f64>) -> WristTrig {
        let (r11, r13, r21, r23) = (r[(0, 0)], r[(0, 2)], r[(1, 0)], r[(1, 2)]);
        let (r31, r32, r33) = (r[(2, 0)], r[(2, 1)], r[(2, 2)]);
        // θ4 = atan2(−F, −E), E = −(r13 + r21), F = r11 − r23.
        let y4 = r23 - r11;
        let x4 = r13 + r21;
        let h4 = planar_norm(x4, y4);
        let mut singular = false;
        let (c4, s4) = if h4 > SINGULAR {
            (x4 / h4, y4 / h4)
        } else {
            singular = true;
            (1.0, 0.0)
        };
        // θ5 = atan(r31 / (r32 + 1)), a principal value in (−90°, 90°).
        let b = r32 + 1.0;
        let h5 = planar_norm(r31, b);
        let (c5, s5) = if h5 > SINGULAR && b.abs() > SINGULAR {
            (b.abs() / h5, r31 * b.signum() / h5)
        } else {
            singular = true;
            (0.0, r31.signum())
        };
        // θ6 = ½ atan2(y, x), in (−90°, 90°].
        let y6 = (r23 * c4 - r13 * s4) * s5 - r33 * c5;
        let x6 = r13 * c4 + r23 * s4;
        let h6 = planar_norm(x6, y6);
        let (cos2, sin2) = if h6 > SINGULAR { (x6 / h6, y6 / h6) } else { (1.0, 0.0) };
        let (c6, s6) = if cos2 >= 0.0 {
            let c6 = (0.5 * (1.0 + cos2)).sqrt();
            (c6, sin2 / (2.0 * c6))
        } else {
            let s6 = if sin2 < 0.0 { -(0.5 * (1.0 - cos2)).sqrt() } else { (0.5 * (1.0 - cos2)).sqrt() };
            (sin2 / (2.0 * s6), s6)
        };
        WristTrig { c4, s4, c5, s5, c6, s6, singular }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrist_inverse_recovers_the_angles_of_row_one() {
        let wrist = Wrist::new(0.041);
        for &q in &[[0.3, 0.2, -0.4], [-2.9, 1.2, 1.3], [3.0, -1.4, 0.01], [0.0, 0.0, 0.0]] {
            let w = WristTrig::from_angles(q);
            let r = Wrist::rotation(&w);
            let back = Wrist::inverse(&r);
            let a = back.angles();
            for i in 0..3 {
                assert!((a[i] - q[i]).abs() < 1e-9, "{q:?} -> {a:?}");
            }
            assert!((wrist.position(&back) - wrist.position(&w)).norm() < 1e-12);
        }
    }

    #[test]
    fn table_b1_rows_give_the_same_rotation_and_rows_two_three_reverse_the_offset() {
        let wrist = Wrist::new(0.041);
        let w = Wrist::inverse(&Wrist::rotation(&WristTrig::from_angles([0.4, 0.5, 0.6])));
        let r1 = Wrist::rotation(&w);
        let p1 = wrist.position(&w);
        for family in WristFamily::ALL {
            let f = w.on_family(family);
            assert!((Wrist::rotation(&f) - r1).norm() < 1e-12, "{family:?}");
            let p = wrist.position(&f);
            assert!((p - family.offset_sign() * p1).norm() < 1e-12, "{family:?}");
        }
    }

    #[test]
    fn wrist_rotation_is_orthonormal() {
        let w = WristTrig::from_angles([1.0, -0.7, 0.9]);
        let r = Wrist::rotation(&w);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }
}
