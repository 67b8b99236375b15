//! The commanded path: how the daemon joins the pose commands into a path in time. This is part
//! of the protocol (a setpoint answers the path at its `path_time_ns`), so the rule lives here,
//! once: the daemon samples it every tick and a checker recomputes it to judge a setpoint.
//!
//! Each command is a knot at its time (its stamp, or where the daemon's clock estimate places
//! it), its quaternion on the hemisphere of the knot before. Between two knots the path is the
//! cubic Hermite through their values with the **tangents** of [`tangent`]: at a knot, the slope
//! of the parabola through it and the two knots before it (the chord from the one before when
//! there is only one). A tangent depends on older knots only, so a command that arrives later
//! changes nothing of the path up to the knot before it, and the path is C¹ (velocity
//! continuous) through every knot. On a 1 kHz controller's smooth path it differs from the
//! straight chords by nanometres; its second differences are the path's own, not the chords'
//! corners, and a skipped command costs a sub-micrometre deviation instead of a kink. Past the
//! newest knot the path goes on along its tangent ([`beyond`]).
//!
//! The orientation is the same formula applied to the four quaternion components, normalised by
//! the reader (a normalised blend). Pure arithmetic, no allocation.

/// One command as a knot of the path.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Knot {
    /// Its time on the path, ns.
    pub t_ns: u64,
    /// Position, m.
    pub position: [f64; 3],
    /// Unit quaternion `[x, y, z, w]`, on the hemisphere of the knot before ([`same_hemisphere`]).
    pub xyzw: [f64; 4],
}

impl Knot {
    /// Position and quaternion as one vector.
    pub fn coordinates(&self) -> [f64; 7] {
        let (p, q) = (self.position, self.xyzw);
        [p[0], p[1], p[2], q[0], q[1], q[2], q[3]]
    }
}

/// `q`, or `-q` (the same rotation), whichever lies on the hemisphere of `previous`.
pub fn same_hemisphere(previous: &[f64; 4], q: [f64; 4]) -> [f64; 4] {
    if previous.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
        q.map(|v| -v)
    } else {
        q
    }
}

/// The path's rate of change at the last of `knots` (consecutive, oldest first; the last one to
/// three are used), per s: the slope there of the parabola through it and the two before it,
/// the chord from the one before when there are two, 0 for a lone knot.
pub fn tangent(knots: &[Knot]) -> [f64; 7] {
    let n = knots.len();
    if n < 2 {
        return [0.0; 7];
    }
    let (b, c) = (&knots[n - 2], &knots[n - 1]);
    let h2 = (c.t_ns - b.t_ns) as f64 * 1e-9;
    let (pb, pc) = (b.coordinates(), c.coordinates());
    let chord: [f64; 7] = std::array::from_fn(|k| (pc[k] - pb[k]) / h2);
    if n < 3 {
        return chord;
    }
    let a = &knots[n - 3];
    let h1 = (b.t_ns - a.t_ns) as f64 * 1e-9;
    let pa = a.coordinates();
    std::array::from_fn(|k| chord[k] + h2 * (chord[k] - (pb[k] - pa[k]) / h1) / (h1 + h2))
}

/// The path at time `s` between the last two of `knots` (consecutive, oldest first, two to four
/// of them, the last two around `s`: `t[n-2] ≤ s ≤ t[n-1]`): position and (unnormalised)
/// quaternion. With only two knots the first's tangent is the chord, so the path is the chord.
pub fn between(knots: &[Knot], s: u64) -> ([f64; 3], [f64; 4]) {
    let n = knots.len();
    debug_assert!(n >= 2, "a segment needs two knots");
    let (a, b) = (&knots[n - 2], &knots[n - 1]);
    let h = (b.t_ns - a.t_ns) as f64 * 1e-9;
    let u = (s.clamp(a.t_ns, b.t_ns) - a.t_ns) as f64 * 1e-9 / h;
    let mb = tangent(knots);
    let ma = if n >= 3 { tangent(&knots[..n - 1]) } else { mb };
    let (h00, h10, h01, h11) = (
        (1.0 + 2.0 * u) * (1.0 - u) * (1.0 - u),
        u * (1.0 - u) * (1.0 - u),
        u * u * (3.0 - 2.0 * u),
        u * u * (u - 1.0),
    );
    let (pa, pb) = (a.coordinates(), b.coordinates());
    let v: [f64; 7] = std::array::from_fn(|k| h00 * pa[k] + h10 * h * ma[k] + h01 * pb[k] + h11 * h * mb[k]);
    split(v)
}

/// The path `ahead_ns` past the last of `knots` (consecutive, oldest first): on along its
/// tangent. Position and (unnormalised) quaternion.
pub fn beyond(knots: &[Knot], ahead_ns: u64) -> ([f64; 3], [f64; 4]) {
    let Some(last) = knots.last() else { return ([0.0; 3], [0.0, 0.0, 0.0, 1.0]) };
    let (p, m) = (last.coordinates(), tangent(knots));
    let ahead = ahead_ns as f64 * 1e-9;
    split(std::array::from_fn(|k| p[k] + ahead * m[k]))
}

fn split(v: [f64; 7]) -> ([f64; 3], [f64; 4]) {
    ([v[0], v[1], v[2]], [v[3], v[4], v[5], v[6]])
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn knot(t_ms: f64, x: f64) -> Knot {
        Knot { t_ns: (t_ms * 1e6) as u64, position: [x, 0.0, 0.0], xyzw: [0.0, 0.0, 0.0, 1.0] }
    }

    #[test]
    fn two_knots_make_the_chord_and_a_parabola_is_followed_exactly() {
        let (a, b) = (knot(1.0, 1.0), knot(2.0, 3.0));
        assert!((between(&[a, b], 1_500_000).0[0] - 2.0).abs() < 1e-12);
        // x = t² (t in ms, x in mm): the tangents of a parabola are exact, so is the cubic.
        let k: Vec<Knot> = (0..5).map(|i| knot(i as f64, (i * i) as f64)).collect();
        let mid = between(&k[..4], 2_500_000).0[0];
        assert!((mid - 6.25).abs() < 1e-9, "{mid}");
        // Past the last knot, along its tangent (slope 8 per ms at t = 4).
        assert!((beyond(&k, MS / 2).0[0] - (16.0 + 4.0)).abs() < 1e-9);
    }

    #[test]
    fn the_path_is_c1_through_every_knot() {
        let k: Vec<Knot> = (0..6).map(|i| knot(i as f64 * 1.1, (i as f64 * 0.7).sin())).collect();
        // The segment k[2]..k[3] is made of k[0..=3] only (tangents look back): the knots after
        // it are not even an argument. Velocity continuous through k[3]: both segments' slopes there are its tangent.
        let eps = 1_000;
        let left = (between(&k[..4], k[3].t_ns).0[0] - between(&k[..4], k[3].t_ns - eps).0[0]) / eps as f64;
        let right = (between(&k[..5], k[3].t_ns + eps).0[0] - between(&k[..5], k[3].t_ns).0[0]) / eps as f64;
        // A corner would differ by the chords' difference (tens of %); the one-sided differences
        // over 1 µs differ by the curvature only.
        assert!((left - right).abs() < 1e-2 * left.abs().max(1e-9), "{left} {right}");
    }

    #[test]
    fn quaternions_are_joined_on_the_near_hemisphere() {
        let q = [0.0, 0.0, 0.1f64.sin(), 0.1f64.cos()];
        assert_eq!(same_hemisphere(&q, q.map(|v| -v)), q);
        assert_eq!(same_hemisphere(&q, q), q);
    }
}
