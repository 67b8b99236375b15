//! How far the arm is from what it must not touch: the fence's faces, its own links, fixed
//! obstacles. One definition, used by the daemon's guards every tick, by configuration checks
//! and by the clients that measure what was published.
//!
//! The arm is the chain of [`crate::chain`]: its links as capsules (a common radius for the
//! links, another for the tool). [`Manipulator::clearances`] visits every measured pair:
//!
//! - every link against every face of the fence (a half-space the arm stays in);
//! - the self-collision pairs of the arm ([`crate::chain::self_collision_pairs`]);
//! - every fixed capsule against every link that does not start at the base (a column at the
//!   base origin would always touch the first link).
//!
//! Closed form throughout ([`crate::geometry`]); no allocation.

use crate::chain::{links, self_collision_pairs, ChainPoint, ChainPoints, Link};
use crate::geometry::{Capsule, HalfSpace};
use crate::manipulator::Manipulator;

/// What a clearance is measured between (indices into the arm's [`links`], the faces, the
/// fixed capsules).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Between {
    /// A link and a face of the fence.
    Fence {
        /// The face.
        face: usize,
        /// The link.
        link: usize,
    },
    /// Two links of the arm.
    Links {
        /// One link.
        a: usize,
        /// The other.
        b: usize,
    },
    /// A fixed capsule and a link.
    Fixed {
        /// The fixed capsule.
        capsule: usize,
        /// The link.
        link: usize,
    },
}

impl Between {
    /// Whether this is a fence clearance (else a collision one).
    pub fn is_fence(&self) -> bool {
        matches!(self, Between::Fence { .. })
    }

    /// The links it involves (`None` for a fixed side).
    pub fn links(&self) -> (Option<usize>, Option<usize>) {
        match *self {
            Between::Fence { link, .. } | Between::Fixed { link, .. } => (Some(link), None),
            Between::Links { a, b } => (Some(a), Some(b)),
        }
    }
}

/// What the arm must keep clear of.
#[derive(Debug, Clone, Copy)]
pub struct Obstacles<'a> {
    /// The fence's faces, in {B}.
    pub faces: &'a [HalfSpace],
    /// Fixed capsules, in {B}.
    pub fixed: &'a [Capsule],
    /// Whether the arm's own links are checked against each other.
    pub self_collision: bool,
    /// The radius of every arm link, m.
    pub link_radius: f64,
    /// The radius of the tool, m.
    pub tool_radius: f64,
}

impl Obstacles<'_> {
    /// The radius of `link`.
    #[inline]
    pub fn radius(&self, link: &Link) -> f64 {
        if link.b == ChainPoint::Tool {
            self.tool_radius
        } else {
            self.link_radius
        }
    }
}

impl Manipulator {
    /// Calls `each` with every clearance of the arm at `chain` (module docs): what it is between
    /// and the distance of the two surfaces, m (negative: they overlap).
    pub fn clearances(
        &self,
        chain: &ChainPoints,
        obstacles: &Obstacles<'_>,
        mut each: impl FnMut(Between, f64),
    ) {
        let links = links(self.arm());
        let capsule =
            |l: &Link| Capsule { a: chain.get(l.a), b: chain.get(l.b), radius: obstacles.radius(l) };
        for (face, h) in obstacles.faces.iter().enumerate() {
            for (link, l) in links.iter().enumerate() {
                each(Between::Fence { face, link }, h.capsule_distance(&capsule(l)));
            }
        }
        if obstacles.self_collision {
            for &(a, b) in self_collision_pairs(self.arm()) {
                each(Between::Links { a, b }, capsule(&links[a]).distance(&capsule(&links[b])));
            }
        }
        for (k, fixed) in obstacles.fixed.iter().enumerate() {
            for (link, l) in links.iter().enumerate().filter(|(_, l)| !l.touches_base()) {
                each(Between::Fixed { capsule: k, link }, capsule(l).distance(fixed));
            }
        }
    }

    /// A readable name of a clearance (`"the tool and fence face 2"`), for messages (allocates).
    pub fn describe(&self, between: &Between) -> String {
        let name = |i: usize| links(self.arm()).get(i).map_or("?", |l| l.name);
        match *between {
            Between::Fence { face, link } => format!("the {} and fence face {face}", name(link)),
            Between::Links { a, b } => format!("the {} and the {}", name(a), name(b)),
            Between::Fixed { capsule, link } => format!("the {} and fixed capsule {capsule}", name(link)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{paper, ArmKind, Joints};
    use nalgebra::Vector3;

    #[test]
    fn every_link_meets_every_face_and_fixed_capsules_skip_the_links_at_the_base() {
        let m = paper::manipulator(ArmKind::Articulated);
        let q = Joints::new(0.4, 1.6, -1.5, 2.0, 0.3, 0.8);
        let tool = Vector3::new(0.0, 0.0, 0.1);
        let chain = m.chain_points(&q, &tool);
        let floor = HalfSpace::through(Vector3::new(0.0, 0.0, -0.3), Vector3::z());
        let column = Capsule { a: Vector3::new(0.0, 0.0, -0.3), b: Vector3::zeros(), radius: 0.08 };
        let obstacles = Obstacles {
            faces: std::slice::from_ref(&floor),
            fixed: std::slice::from_ref(&column),
            self_collision: true,
            link_radius: 0.05,
            tool_radius: 0.02,
        };
        let mut seen = Vec::new();
        m.clearances(&chain, &obstacles, |b, d| seen.push((b, d)));
        let fences = seen.iter().filter(|(b, _)| b.is_fence()).count();
        assert_eq!(fences, 4, "four links, one face: {seen:?}");
        let pairs = seen.iter().filter(|(b, _)| matches!(b, Between::Links { .. })).count();
        assert_eq!(pairs, 3);
        // The column against the upper arm, the forearm and the tool; not the shoulder link.
        let fixed: Vec<_> = seen
            .iter()
            .filter_map(|(b, _)| if let Between::Fixed { link, .. } = b { Some(*link) } else { None })
            .collect();
        assert_eq!(fixed, [1, 2, 3]);
        // The shoulder link lies in z = 0, 0.3 above the floor, less its radius.
        let shoulder = seen.iter().find(|(b, _)| *b == Between::Fence { face: 0, link: 0 }).unwrap().1;
        assert!((shoulder - 0.25).abs() < 1e-12, "{shoulder}");
        assert_eq!(m.describe(&Between::Links { a: 3, b: 1 }), "the tool and the upper-arm");
    }
}
