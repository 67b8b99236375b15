//! Shared helpers of the integration tests: limits, an outside checker that recomputes the
//! finite differences from the published f64 positions, and the continuous time-optimal
//! rest-to-rest time.

#![allow(dead_code)]
// Per-joint quantities live in parallel arrays indexed by joint.
#![allow(clippy::needless_range_loop)]

use dujd_otg::{Generator, JointLimits, MotionState, DOF};

/// Relative tolerance of the acceptance test on every finite difference.
pub const REL_TOL: f64 = 1e-6;

pub fn limits(v: f64, a: f64, j: f64, min: f64, max: f64) -> [JointLimits; DOF] {
    [JointLimits { velocity: v, acceleration: a, jerk: j, min, max }; DOF]
}

/// Recomputes v, a, j per joint from the published positions, the way an outside checker
/// does (backward differences of f64 positions at the nominal period), and checks the limits,
/// and that the generator's own velocity and acceleration agree with them. Unlike
/// `dujd_otg::StreamCheck` (a stream as a drive receives it: stamped positions, no state, the first
/// samples unjudged) it starts from the state the generator was reset to, so the first ticks
/// are judged too.
#[derive(Debug, Clone)]
pub struct GeneratorCheck {
    pub limits: [JointLimits; DOF],
    pub dt: f64,
    /// Last four positions per joint (index 3 newest) and how many are known.
    hist: [[f64; 4]; DOF],
    known: usize,
    /// Largest |FD| / limit seen, per order (v, a, j).
    pub worst: [f64; 3],
    /// Largest |state − FD| / limit seen for v and a.
    pub mismatch: [f64; 2],
    pub ticks: usize,
}

impl GeneratorCheck {
    /// Starts from the state given to `reset`: its position, and the previous positions the
    /// model implies (so the first ticks are checked too).
    pub fn new(limits: [JointLimits; DOF], dt: f64, s: &MotionState) -> GeneratorCheck {
        let mut hist = [[0.0; 4]; DOF];
        for i in 0..DOF {
            let p0 = s.position[i];
            let p1 = p0 - s.velocity[i] * dt;
            let p2 = p1 - (s.velocity[i] - s.acceleration[i] * dt) * dt;
            hist[i] = [0.0, p2, p1, p0];
        }
        GeneratorCheck { limits, dt, hist, known: 3, worst: [0.0; 3], mismatch: [0.0; 2], ticks: 0 }
    }

    /// Checks one published state; returns an error naming what broke.
    pub fn push(&mut self, s: &MotionState) -> Result<(), String> {
        self.ticks += 1;
        let dt = self.dt;
        for i in 0..DOF {
            let h = &mut self.hist[i];
            h.rotate_left(1);
            h[3] = s.position[i];
            let l = &self.limits[i];
            let p = s.position[i];
            if !p.is_finite() || !s.velocity[i].is_finite() || !s.acceleration[i].is_finite() {
                return Err(format!("tick {}: joint {i}: non-finite state {s:?}", self.ticks));
            }
            if p < l.min || p > l.max {
                return Err(format!(
                    "tick {}: joint {i}: position {p} outside [{}, {}]",
                    self.ticks, l.min, l.max
                ));
            }
            let v3 = (h[3] - h[2]) / dt;
            let v2 = (h[2] - h[1]) / dt;
            let v1 = (h[1] - h[0]) / dt;
            let a3 = (v3 - v2) / dt;
            let a2 = (v2 - v1) / dt;
            let j3 = (a3 - a2) / dt;
            let mut fd = vec![(0, v3, l.velocity)];
            if self.known >= 2 {
                fd.push((1, a3, l.acceleration));
            }
            if self.known >= 3 && self.ticks >= 2 {
                // The first tick's jerk uses a position before the reset reconstructed by the
                // checker: its rounding is the checker's, not the generator's; skip it.
                fd.push((2, j3, l.jerk));
            }
            for (k, x, lim) in fd {
                let r = x.abs() / lim;
                self.worst[k] = self.worst[k].max(r);
                if r > 1.0 + REL_TOL {
                    return Err(format!(
                        "tick {}: joint {i}: |FD {}| = {} > {} (1 + {REL_TOL}) (ratio {r})",
                        self.ticks,
                        ["v", "a", "j"][k],
                        x.abs(),
                        lim
                    ));
                }
            }
            let mv = (s.velocity[i] - v3).abs() / l.velocity;
            let ma = (s.acceleration[i] - a3).abs() / l.acceleration;
            self.mismatch[0] = self.mismatch[0].max(mv);
            self.mismatch[1] = self.mismatch[1].max(ma);
            if mv > REL_TOL || ma > REL_TOL {
                return Err(format!(
                    "tick {}: joint {i}: state v/a {} {} vs FD {v3} {a3}",
                    self.ticks, s.velocity[i], s.acceleration[i]
                ));
            }
        }
        Ok(())
    }
}

/// Continuous time-optimal rest-to-rest time over distance `d` (> 0) with limits v, a, j.
pub fn optimal_rest_to_rest(d: f64, v: f64, a: f64, j: f64) -> f64 {
    // Time and distance of accelerating from rest to speed vp (and back, by symmetry).
    let acc = |vp: f64| -> (f64, f64) {
        let t = if vp >= a * a / j { vp / a + a / j } else { 2.0 * (vp / j).sqrt() };
        (t, vp * t * 0.5)
    };
    let (tv, dv) = acc(v);
    if 2.0 * dv <= d {
        return 2.0 * tv + (d - 2.0 * dv) / v;
    }
    let (mut lo, mut hi) = (0.0, v);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 2.0 * acc(mid).1 < d {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    2.0 * acc(0.5 * (lo + hi)).0
}

/// Continuous time-optimal stop time from v, a = 0.
pub fn optimal_stop(v: f64, a: f64, j: f64) -> f64 {
    if v >= a * a / j {
        v / a + a / j
    } else {
        2.0 * (v / j).sqrt()
    }
}

pub fn generator(limits: [JointLimits; DOF], dt: f64) -> Generator {
    Generator::new(limits, dt).expect("valid limits")
}

/// This process's seed: environment variable `OTG_SEED` (decimal or 0x-hex) or the clock.
pub fn run_seed() -> u64 {
    static SEED: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *SEED.get_or_init(|| match std::env::var("OTG_SEED") {
        Ok(s) => {
            let s = s.trim();
            let parsed = match s.strip_prefix("0x") {
                Some(h) => u64::from_str_radix(h, 16),
                None => s.parse(),
            };
            parsed.unwrap_or_else(|_| panic!("OTG_SEED={s:?} is not a u64 (decimal or 0x-hex)"))
        }
        Err(_) => {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(0);
            let mut z = nanos ^ u64::from(std::process::id()).rotate_left(32);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
    })
}

/// The command that replays test `name` of test file `file` with this run's seed.
pub fn replay(file: &str, name: &str) -> String {
    let seed = run_seed();
    format!("seed {seed}; replay: OTG_SEED={seed} cargo test -p dujd-otg --test {file} {name} -- --exact")
}
