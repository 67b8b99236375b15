//! The manipulators of the paper's Section 5, for tests, benchmarks and examples.
//!
//! Articulated: L1 = 0.230, L2 = 0.560, L3 = 0.555 and L4 = 0.075 m (the value that reproduces
//! the paper's tables; the text's L4 = 0 is [`articulated_l4_zero`]). Wrist: L = 0.041 m. No arm
//! limits; θ5, θ6 within ±90° (Table B.1 row 1, as the paper).

use crate::arm::{Arm, ArmKind};
use crate::limits::JointLimits;
use crate::manipulator::Manipulator;
use crate::wrist::Wrist;

/// The commercial wrist's offset L, metres.
pub const WRIST_OFFSET: f64 = 0.041;

/// The FTS-based articulated arm with L4 = 0.075 m.
pub const ARTICULATED_FTS: Arm = Arm::Articulated { l1: 0.230, l2: 0.560, l3: 0.555, l4: 0.075 };

/// The paper's manipulator of this kind.
pub fn manipulator(kind: ArmKind) -> Manipulator {
    let arm = match kind {
        ArmKind::Cartesian => Arm::Cartesian,
        ArmKind::CylindricalI => Arm::CylindricalI,
        ArmKind::CylindricalII => Arm::CylindricalII,
        ArmKind::Spherical => Arm::Spherical,
        ArmKind::Articulated => ARTICULATED_FTS,
    };
    Manipulator::new(arm, Wrist::new(WRIST_OFFSET), JointLimits::paper())
        .expect("the paper's dimensions are valid")
}

/// The articulated arm as the text states it, L4 = 0.
pub fn articulated_l4_zero() -> Manipulator {
    let arm = Arm::Articulated { l1: 0.230, l2: 0.560, l3: 0.555, l4: 0.0 };
    Manipulator::new(arm, Wrist::new(WRIST_OFFSET), JointLimits::paper())
        .expect("the paper's dimensions are valid")
}

/// All five kinds, in the paper's order.
pub const KINDS: [ArmKind; 5] = [
    ArmKind::Cartesian,
    ArmKind::CylindricalI,
    ArmKind::CylindricalII,
    ArmKind::Spherical,
    ArmKind::Articulated,
];
