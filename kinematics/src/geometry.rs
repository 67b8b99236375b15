//! Distances for the guards: capsules (a segment and a radius) and half-spaces, in closed form.
//!
//! A capsule is the set of points within `radius` of a segment: the arm's links, the tool and
//! fixed obstacles are capsules, and the distance between two of them is the distance between
//! their segments less both radii. The segment distance is Ericson's closed form (*Real-Time
//! Collision Detection*, 5.1.9): the closest points of the two infinite lines, clamped to the
//! segments in the right order, with the parallel and degenerate cases handled explicitly. No
//! iteration, a few dozen flops, no allocation.
//!
//! A half-space `n·p ≥ offset` (a fence plane, one face of a box the arm must stay in) is at
//! distance `min(n·a, n·b) − offset − radius` from a capsule: a segment's lowest point along a
//! direction is one of its ends. Negative distances are penetrations.

use nalgebra::Vector3;

/// Below this squared length a segment is a point.
const DEGENERATE: f64 = 1e-24;

/// A segment with a radius: every point within `radius` of the segment from `a` to `b`, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// One end of the segment.
    pub a: Vector3<f64>,
    /// The other end.
    pub b: Vector3<f64>,
    /// The radius, m (≥ 0).
    pub radius: f64,
}

/// The closest points of two segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Their distance, m.
    pub distance: f64,
    /// Where on the first segment, `a + s (b − a)`, `s ∈ [0, 1]`.
    pub s: f64,
    /// Where on the second segment, `t ∈ [0, 1]`.
    pub t: f64,
}

/// The closest points of the segments `p0 p1` and `q0 q1` (module docs).
///
/// The minimum lies either inside both segments (the lines' common perpendicular, when they
/// are not parallel) or at an end of one of them; all five candidates are evaluated and the
/// nearest taken, so nearly parallel and degenerate segments are as exact as crossing ones.
pub fn segment_closest(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    q0: &Vector3<f64>,
    q1: &Vector3<f64>,
) -> Closest {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let b = d1.dot(&d2);
    let c = d1.dot(&r);
    let f = d2.dot(&r);
    let at = |s: f64, t: f64| Closest { distance: ((p0 + d1 * s) - (q0 + d2 * t)).norm(), s, t };
    // An end of one segment against the other: the projection, clamped.
    let on_second =
        |x: &Vector3<f64>| if e > DEGENERATE { ((x - q0).dot(&d2) / e).clamp(0.0, 1.0) } else { 0.0 };
    let on_first =
        |x: &Vector3<f64>| if a > DEGENERATE { ((x - p0).dot(&d1) / a).clamp(0.0, 1.0) } else { 0.0 };
    let mut best = at(0.0, on_second(p0));
    for candidate in [at(1.0, on_second(p1)), at(on_first(q0), 0.0), at(on_first(q1), 1.0)] {
        if candidate.distance < best.distance {
            best = candidate;
        }
    }
    // Both inside: the common perpendicular of the two lines, if they are not parallel.
    let denom = a * e - b * b;
    if a > DEGENERATE && e > DEGENERATE && denom > 1e-12 * a * e {
        let s = (b * f - c * e) / denom;
        let t = (a * f - b * c) / denom;
        if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
            let inside = at(s, t);
            if inside.distance < best.distance {
                best = inside;
            }
        }
    }
    best
}

impl Capsule {
    /// The distance between the surfaces of two capsules, m (negative: they overlap).
    #[inline]
    pub fn distance(&self, other: &Capsule) -> f64 {
        segment_closest(&self.a, &self.b, &other.a, &other.b).distance - self.radius - other.radius
    }
}

/// A half-space `normal · p ≥ offset` (a side of a fence), in some frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    /// Unit normal, pointing into the allowed side.
    pub normal: Vector3<f64>,
    /// `normal · p` on the boundary, m.
    pub offset: f64,
}

impl HalfSpace {
    /// The half-space on the `normal` side of the plane through `point` (`normal` need not be
    /// unit; it must not be zero).
    pub fn through(point: Vector3<f64>, normal: Vector3<f64>) -> Self {
        let n = normal.normalize();
        Self { normal: n, offset: n.dot(&point) }
    }

    /// How far a capsule lies inside the allowed side, m (negative: it crosses the boundary).
    #[inline]
    pub fn capsule_distance(&self, c: &Capsule) -> f64 {
        self.normal.dot(&c.a).min(self.normal.dot(&c.b)) - self.offset - c.radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The distance by dense sampling of both segments plus a local refinement: the reference.
    fn brute(p0: &Vector3<f64>, p1: &Vector3<f64>, q0: &Vector3<f64>, q1: &Vector3<f64>) -> f64 {
        let point = |a: &Vector3<f64>, b: &Vector3<f64>, u: f64| a + (b - a) * u;
        // For each sample of the first segment the exact nearest point of the second.
        let nearest_on = |x: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>| {
            let d = b - a;
            let l = d.norm_squared();
            let u = if l > 0.0 { ((x - a).dot(&d) / l).clamp(0.0, 1.0) } else { 0.0 };
            (x - point(a, b, u)).norm()
        };
        let n = 4000;
        (0..=n).map(|k| nearest_on(&point(p0, p1, k as f64 / n as f64), q0, q1)).fold(f64::INFINITY, f64::min)
    }

    fn v(x: [f64; 3]) -> Vector3<f64> {
        Vector3::from(x)
    }

    #[test]
    fn crossing_parallel_skew_and_degenerate_segments_have_their_textbook_distances() {
        let x = |a: f64, b: f64, c: f64| Vector3::new(a, b, c);
        // Crossing at right angles, 0.3 apart in z.
        let c = segment_closest(&x(-1.0, 0.0, 0.0), &x(1.0, 0.0, 0.0), &x(0.0, -1.0, 0.3), &x(0.0, 1.0, 0.3));
        assert!((c.distance - 0.3).abs() < 1e-15 && (c.s - 0.5).abs() < 1e-15 && (c.t - 0.5).abs() < 1e-15);
        // Parallel, overlapping: 0.2 apart.
        let c = segment_closest(&x(0.0, 0.0, 0.0), &x(1.0, 0.0, 0.0), &x(0.5, 0.2, 0.0), &x(2.0, 0.2, 0.0));
        assert!((c.distance - 0.2).abs() < 1e-15, "{c:?}");
        // Collinear, apart: the gap between the ends.
        let c = segment_closest(&x(0.0, 0.0, 0.0), &x(1.0, 0.0, 0.0), &x(1.5, 0.0, 0.0), &x(3.0, 0.0, 0.0));
        assert!((c.distance - 0.5).abs() < 1e-15 && c.s == 1.0 && c.t == 0.0, "{c:?}");
        // A point and a segment, two points.
        let c = segment_closest(&x(0.3, 1.0, 0.0), &x(0.3, 1.0, 0.0), &x(0.0, 0.0, 0.0), &x(1.0, 0.0, 0.0));
        assert!((c.distance - 1.0).abs() < 1e-15 && (c.t - 0.3).abs() < 1e-15);
        let c = segment_closest(&x(0.0, 0.0, 0.0), &x(0.0, 0.0, 0.0), &x(3.0, 4.0, 0.0), &x(3.0, 4.0, 0.0));
        assert!((c.distance - 5.0).abs() < 1e-15);
    }

    #[test]
    fn capsule_and_half_space_distances_subtract_the_radii() {
        let a = Capsule { a: Vector3::zeros(), b: Vector3::x(), radius: 0.05 };
        let b = Capsule { a: Vector3::new(0.5, 0.3, -1.0), b: Vector3::new(0.5, 0.3, 1.0), radius: 0.1 };
        assert!((a.distance(&b) - 0.15).abs() < 1e-15);
        let floor = HalfSpace::through(Vector3::new(0.0, 0.0, -0.2), Vector3::new(0.0, 0.0, 2.0));
        assert!((floor.capsule_distance(&a) - 0.15).abs() < 1e-15);
        assert!((floor.capsule_distance(&b) - (-0.8 - 0.1)).abs() < 1e-15, "the post goes through the floor");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The closed form against dense sampling, over random segments (short, long, nearly
        /// parallel, degenerate): never farther than the sampled distance, never closer than it
        /// by more than the sampling resolution.
        #[test]
        fn the_closed_form_matches_the_sampled_distance(
            p0 in prop::array::uniform3(-1.0f64..1.0), p1 in prop::array::uniform3(-1.0f64..1.0),
            q0 in prop::array::uniform3(-1.0f64..1.0), q1 in prop::array::uniform3(-1.0f64..1.0),
            squash in 0.0f64..1.0, parallel in prop::bool::ANY,
        ) {
            let (p0, p1, q0) = (v(p0), v(p1), v(q0));
            // Half the cases: the second segment nearly parallel to the first, or shrunk to a point.
            let q1 = if parallel { q0 + (p1 - p0) * (squash * 2.0 - 1.0) + Vector3::new(1e-9, 0.0, 0.0) } else { v(q1) };
            let c = segment_closest(&p0, &p1, &q0, &q1);
            let reference = brute(&p0, &p1, &q0, &q1);
            prop_assert!((0.0..=1.0).contains(&c.s) && (0.0..=1.0).contains(&c.t));
            prop_assert!(c.distance <= reference + 1e-12, "{} > {}", c.distance, reference);
            // Sampling 4000 points of a segment of length ≤ 3.5 is within 1e-3 of the truth.
            prop_assert!(c.distance >= reference - 1e-3, "{} < {}", c.distance, reference);
            // The points it names are that far apart.
            let gap = ((p0 + (p1 - p0) * c.s) - (q0 + (q1 - q0) * c.t)).norm();
            prop_assert!((gap - c.distance).abs() < 1e-12);
        }
    }
}
