//! The arm as a chain of points and links, for the fence and the self-collision guard.
//!
//! Six points in {B} for every arm ([`ChainPoint`]): the base origin, the shoulder (or the top of
//! the column), the elbow, the forearm frame {F} where the wrist is mounted, the hand origin {H}
//! and the tool point {T}. Arms without an elbow or a shoulder repeat the point before. The
//! links ([`Link`]) are segments between two of them, taken from the arm's own geometry:
//!
//! | arm | links |
//! |---|---|
//! | articulated | shoulder O→S (L1), upper arm S→E (L2), forearm E→F (L3 with the elbow offset L4), tool H→T |
//! | cylindrical I, II | column O→C (`h`), arm C→F (`r`), tool H→T |
//! | spherical | arm O→F (`r`), tool H→T |
//! | Cartesian | tool H→T (the gantry is not modelled) |
//!
//! The wrist itself (F→H, `L` long) is no link: it is shorter than any sensible radius, and the
//! forearm's end and the tool's start cover it. The self-collision pairs ([`self_collision_pairs`])
//! are the links that are not neighbours and can meet: for the articulated arm the tool against
//! the shoulder and the upper arm, and the forearm against the shoulder; for the cylindrical
//! arms the tool against the column. (The tool against the forearm is not checked: the two meet
//! at the wrist by construction; the wrist's own limits keep the tool off the forearm.)
//!
//! # How far a point can move while the arm stops
//!
//! [`Manipulator::levers`] bounds `|∂P/∂qᵢ|` for every point and joint over *every*
//! configuration the next stop can pass through: for a revolute joint the distance from its axis
//! to the point is at most the sum of the link lengths between them (a prismatic `r` counted at
//! its current length plus what it can still travel), for a prismatic joint it is 1. So a point
//! that the joints carry through total travels `Δᵢ` (each joint's brake, `dujd_otg`) moves at
//! most `Σᵢ leverᵢ · Δᵢ` along its path, whatever the path: a rigorous bound without solving the
//! stop. Every point of a link moves at most as far as the bound with the larger lever of its
//! two ends per joint ([`Levers::link_bound`]): the distance to an axis is convex along a
//! segment.

use nalgebra::Vector3;

use crate::arm::Arm;
use crate::manipulator::Manipulator;
use crate::wrist::WristTrig;
use crate::Joints;

/// The chain's points, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ChainPoint {
    /// The base origin (fixed).
    Base = 0,
    /// The articulated arm's shoulder; a cylindrical arm's column top; else the base.
    Shoulder = 1,
    /// The articulated arm's elbow; else the point before.
    Elbow = 2,
    /// {F}, the wrist mount.
    Forearm = 3,
    /// {H}, the hand origin.
    Hand = 4,
    /// The tool point (the `[tool]` frame's origin; {H} without a tool).
    Tool = 5,
}

/// Points of the chain.
pub const CHAIN_POINTS: usize = 6;

/// A link: the segment between two chain points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Link {
    /// Its name, for messages and reports (`"upper-arm"`).
    pub name: &'static str,
    /// One end.
    pub a: ChainPoint,
    /// The other end.
    pub b: ChainPoint,
}

impl Link {
    /// Whether the link starts at the fixed base origin (it cannot move away from a fixed
    /// obstacle mounted there).
    pub fn touches_base(&self) -> bool {
        self.a == ChainPoint::Base || self.b == ChainPoint::Base
    }
}

use ChainPoint as P;

const SHOULDER: Link = Link { name: "shoulder", a: P::Base, b: P::Shoulder };
const UPPER_ARM: Link = Link { name: "upper-arm", a: P::Shoulder, b: P::Elbow };
const FOREARM: Link = Link { name: "forearm", a: P::Elbow, b: P::Forearm };
const COLUMN: Link = Link { name: "column", a: P::Base, b: P::Shoulder };
const RADIAL_ARM: Link = Link { name: "arm", a: P::Shoulder, b: P::Forearm };
const SPHERICAL_ARM: Link = Link { name: "arm", a: P::Base, b: P::Forearm };
/// The tool, H→T (a point when there is no tool offset).
pub const TOOL: Link = Link { name: "tool", a: P::Hand, b: P::Tool };

/// Most links an arm has.
pub const MAX_LINKS: usize = 4;

/// The links of an arm (module docs), the tool last.
pub fn links(arm: &Arm) -> &'static [Link] {
    match arm {
        Arm::Articulated { .. } => &[SHOULDER, UPPER_ARM, FOREARM, TOOL],
        Arm::CylindricalI | Arm::CylindricalII => &[COLUMN, RADIAL_ARM, TOOL],
        Arm::Spherical => &[SPHERICAL_ARM, TOOL],
        Arm::Cartesian => &[TOOL],
    }
}

/// The pairs of [`links`] (indices into it) that the self-collision guard checks (module docs).
pub fn self_collision_pairs(arm: &Arm) -> &'static [(usize, usize)] {
    match arm {
        // tool–shoulder, tool–upper arm, forearm–shoulder.
        Arm::Articulated { .. } => &[(3, 0), (3, 1), (2, 0)],
        // tool–column.
        Arm::CylindricalI | Arm::CylindricalII => &[(2, 0)],
        Arm::Spherical | Arm::Cartesian => &[],
    }
}

/// The chain's points at some joints, in {B}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainPoints(pub [Vector3<f64>; CHAIN_POINTS]);

impl ChainPoints {
    /// One point.
    #[inline]
    pub fn get(&self, p: ChainPoint) -> Vector3<f64> {
        self.0[p as usize]
    }
}

/// Per point and joint, a bound of how fast the joint moves the point (module docs): m/rad for
/// a revolute joint, 1 for a prismatic one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Levers(pub [[f64; 6]; CHAIN_POINTS]);

impl Levers {
    /// A bound of how far point `p` moves while joint `i` travels `travel[i]` in total (its
    /// path length), for every `i` at once, m.
    #[inline]
    pub fn point_bound(&self, p: ChainPoint, travel: &[f64; 6]) -> f64 {
        self.0[p as usize].iter().zip(travel).map(|(l, t)| l * t).sum()
    }

    /// The same bound for every point of `link`.
    #[inline]
    pub fn link_bound(&self, link: &Link, travel: &[f64; 6]) -> f64 {
        let (a, b) = (&self.0[link.a as usize], &self.0[link.b as usize]);
        (0..6).map(|i| a[i].max(b[i]) * travel[i]).sum()
    }
}

impl Manipulator {
    /// The chain's points at `q` with the tool point `tool` (in {H}), in {B}.
    pub fn chain_points(&self, q: &Joints, tool: &Vector3<f64>) -> ChainPoints {
        let (rf, pf) = self.arm().forward(&[q[0], q[1], q[2]]);
        let w = WristTrig::from_angles([q[3], q[4], q[5]]);
        let hand = self.compose(&rf, &pf, &w);
        let t = hand.transform_point(tool);
        let o = Vector3::zeros();
        let (s, e) = match *self.arm() {
            Arm::Articulated { l1, l2, .. } => {
                let (s1, c1) = q[0].sin_cos();
                let (s2, c2) = q[1].sin_cos();
                let rho = l1 + l2 * c2;
                (Vector3::new(l1 * c1, l1 * s1, 0.0), Vector3::new(rho * c1, rho * s1, l2 * s2))
            }
            Arm::CylindricalI | Arm::CylindricalII => {
                let c = Vector3::new(0.0, 0.0, q[0]);
                (c, c)
            }
            Arm::Spherical => (o, o),
            Arm::Cartesian => (pf, pf),
        };
        let base = if matches!(self.arm(), Arm::Cartesian) { pf } else { o };
        ChainPoints([base, s, e, pf, hand.position, t])
    }

    /// The levers at `q` for a stop in which joint `i` travels at most `travel[i]`, with a tool
    /// point `tool_length` from {H} (module docs).
    pub fn levers(&self, q: &Joints, travel: &[f64; 6], tool_length: f64) -> Levers {
        let wrist = self.wrist().offset;
        let t = tool_length;
        // The wrist joints' levers at H and at T: |z4 × d| ≤ L; θ5 and θ6 turn the hand at up to
        // twice their rate (`jacobian`: the columns z5 + z_H and 2 z6).
        let hand_wrist = [wrist, wrist, wrist];
        let tool_wrist = [wrist + t, wrist + 2.0 * t, wrist + 2.0 * t];
        let mut l = [[0.0; 6]; CHAIN_POINTS];
        let set = |row: &mut [f64; 6], arm: [f64; 3], wrist: [f64; 3]| {
            row[..3].copy_from_slice(&arm);
            row[3..].copy_from_slice(&wrist);
        };
        let downstream = wrist + t;
        match *self.arm() {
            Arm::Articulated { l1, l2, l3, l4 } => {
                let l34 = l3.hypot(l4);
                l[1] = [l1, 0.0, 0.0, 0.0, 0.0, 0.0];
                l[2] = [l1 + l2, l2, 0.0, 0.0, 0.0, 0.0];
                let f = [l1 + l2 + l34, l2 + l34, l34];
                set(&mut l[3], f, [0.0; 3]);
                set(&mut l[4], f.map(|x| x + wrist), hand_wrist);
                set(&mut l[5], f.map(|x| x + downstream), tool_wrist);
            }
            Arm::CylindricalI | Arm::CylindricalII => {
                // h along z (1), θ about z (the radius r, as long as it can get), r radial (1).
                let r = q[2].abs() + travel[2];
                l[1] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
                set(&mut l[3], [1.0, r, 1.0], [0.0; 3]);
                set(&mut l[4], [1.0, r + wrist, 1.0], hand_wrist);
                set(&mut l[5], [1.0, r + downstream, 1.0], tool_wrist);
                l[2] = l[1];
            }
            Arm::Spherical => {
                let r = q[2].abs() + travel[2];
                set(&mut l[3], [r, r, 1.0], [0.0; 3]);
                set(&mut l[4], [r + wrist, r + wrist, 1.0], hand_wrist);
                set(&mut l[5], [r + downstream, r + downstream, 1.0], tool_wrist);
            }
            Arm::Cartesian => {
                for row in l.iter_mut().take(4) {
                    *row = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
                }
                set(&mut l[4], [1.0; 3], hand_wrist);
                set(&mut l[5], [1.0; 3], tool_wrist);
            }
        }
        Levers(l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{paper, ArmKind};

    fn q(k: u64) -> Joints {
        let t = k as f64 * 0.731;
        Joints::new(
            0.4 + t.sin(),
            0.8 + 0.6 * (1.3 * t).cos(),
            0.5 + 0.3 * (0.7 * t).sin(),
            1.2 * (0.5 * t).sin(),
            0.9 * (1.1 * t).cos(),
            0.8 * (0.9 * t).sin(),
        )
    }

    #[test]
    fn the_chain_ends_at_the_forward_kinematics_and_the_links_have_their_lengths() {
        let tool = Vector3::new(0.02, -0.01, 0.15);
        for kind in paper::KINDS {
            let m = paper::manipulator(kind);
            for k in 0..50 {
                let q = q(k);
                let c = m.chain_points(&q, &tool);
                let fk = m.forward(&q);
                assert!((c.get(P::Hand) - fk.position).norm() < 1e-15, "{kind:?}");
                assert!((c.get(P::Tool) - fk.transform_point(&tool)).norm() < 1e-15);
                assert!(((c.get(P::Hand) - c.get(P::Forearm)).norm() - m.wrist().offset).abs() < 1e-12);
                if let Arm::Articulated { l1, l2, l3, l4 } = *m.arm() {
                    let len = |a: P, b: P| (c.get(a) - c.get(b)).norm();
                    assert!((len(P::Base, P::Shoulder) - l1).abs() < 1e-12);
                    assert!((len(P::Shoulder, P::Elbow) - l2).abs() < 1e-12);
                    assert!((len(P::Elbow, P::Forearm) - l3.hypot(l4)).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn every_point_moves_no_faster_than_its_levers_say() {
        // Finite differences of every chain point along every joint, at many configurations:
        // |∂P/∂qᵢ| never exceeds the lever (the bound holds everywhere, not only here).
        let tool = Vector3::new(0.03, 0.0, 0.2);
        for kind in paper::KINDS {
            let m = paper::manipulator(kind);
            for k in 0..200 {
                let mut q = q(k);
                if kind != ArmKind::Articulated {
                    q[2] = 0.3 + 0.5 * (k as f64 * 0.37).sin().abs();
                }
                let levers = m.levers(&q, &[0.0; 6], tool.norm());
                let h = 1e-7;
                for i in 0..6 {
                    let (mut up, mut down) = (q, q);
                    up[i] += h;
                    down[i] -= h;
                    let (a, b) = (m.chain_points(&up, &tool), m.chain_points(&down, &tool));
                    for p in 0..CHAIN_POINTS {
                        let speed = (a.0[p] - b.0[p]).norm() / (2.0 * h);
                        assert!(
                            speed <= levers.0[p][i] * (1.0 + 1e-6) + 1e-9,
                            "{kind:?} config {k}: point {p} joint {i}: {speed} > lever {}",
                            levers.0[p][i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn every_arm_has_a_tool_link_and_its_pairs_name_its_links() {
        for kind in paper::KINDS {
            let m = paper::manipulator(kind);
            let l = links(m.arm());
            assert_eq!(l.last(), Some(&TOOL));
            assert!(l.len() <= MAX_LINKS);
            for &(a, b) in self_collision_pairs(m.arm()) {
                assert!(a < l.len() && b < l.len() && a != b);
                let (la, lb) = (l[a], l[b]);
                let shared = [la.a, la.b].iter().any(|p| *p == lb.a || *p == lb.b);
                assert!(!shared, "{kind:?}: {} and {} are neighbours", la.name, lb.name);
            }
        }
    }
}
