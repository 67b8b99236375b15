//! The discrete brake: the time-optimal stop of one joint's (v, a) to exactly (0, 0) in the
//! tick model, as a feedback law ([`Brake::step`]) and in closed form ([`Brake::run`]: where it
//! ends, the lowest and highest position on the way, how many ticks it takes).
//!
//! Everything else rests on it: the safety layer keeps every state from which this brake stays
//! within the limits (so the brake is always an admissible action, see the crate docs), the
//! tracking law lands on the target by "push, then brake onto it", and `stop` is this law.
//!
//! # Notation
//! One tick: `a' = a + u·dt`, `v' = v + a'·dt`. With `δ = J·dt` (the largest change of `a` in a
//! tick) the acceleration reached after ramping `a > 0` down to zero at full jerk adds
//! `dt·S(a)` to the velocity, where `S(x) = Σ_{i≥1} (x − iδ)⁺` (the last, partial tick lands on
//! zero exactly). `w(v, a) = v + dt·S_odd(a)` is the velocity at which the acceleration is back
//! to zero ("the velocity after zeroing"). For the next tick, `w(v', a') = v + dt·g(a')` with
//! `g(x) = x + S_odd(x)`, odd, continuous, piecewise linear and strictly increasing, so its
//! inverse is closed form ([`Brake::g_odd_inv`]).
//!
//! The brake picks `a' = clamp(g⁻¹(−v/dt), [a − δ, a + δ] ∩ [−A, A])`: the next acceleration
//! that makes `w' = 0` if the jerk and acceleration limits allow it, else the one closest to
//! it. Once `w = 0` the law is a plain full-jerk ramp of `a` to zero that ends at `v = 0`
//! exactly (`g(x − δ) = S(x)`). Before that it pushes: the acceleration ramps toward `∓A`,
//! holds there, and one "transition" tick puts the state onto `w = 0`. `|w|` never grows and
//! never changes sign, which is what keeps the velocity limit (see [`crate::safety`]).

use crate::num::{ceil, floor, fmax, fmin};

/// One joint's brake parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Brake {
    /// Acceleration limit A, rad/s² (> 0).
    pub a_max: f64,
    /// Largest change of acceleration in one tick, δ = J·dt, rad/s² (> 0).
    pub d: f64,
    /// Tick, s (> 0).
    pub dt: f64,
    /// 1/δ, 1/dt, 1/A (the tick has few divisions), and S(A).
    inv_d: f64,
    inv_dt: f64,
    inv_a: f64,
    s_a: f64,
}

/// The brake from a state, in closed form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Run {
    /// Displacement from the start to rest, rad.
    pub disp: f64,
    /// Lowest position on the way relative to the start (≤ 0), rad.
    pub lo: f64,
    /// Highest position on the way relative to the start (≥ 0), rad.
    pub hi: f64,
    /// Ticks until v and a are zero (the last one may already be a tick at rest).
    pub ticks: f64,
}

impl Run {
    /// At rest already.
    pub const REST: Run = Run { disp: 0.0, lo: 0.0, hi: 0.0, ticks: 0.0 };

    fn mirrored(self) -> Run {
        Run { disp: -self.disp, lo: -self.hi, hi: -self.lo, ticks: self.ticks }
    }
}

#[cfg(debug_assertions)]
thread_local! {
    /// Closed-form runs evaluated on this thread (debug builds: the tests report the cost).
    pub(crate) static RUNS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Bounded corrections of an integer estimate obtained from a square root (rounding moves it
/// by at most one; the bound is a guard, never reached in the tests).
const FIX_STEPS: usize = 4;

impl Brake {
    /// A brake with acceleration limit `a_max` and jerk `d/dt`, given `1/dt`.
    #[inline]
    pub fn new(a_max: f64, d: f64, dt: f64, inv_dt: f64) -> Brake {
        let mut b = Brake { a_max, d, dt, inv_d: 1.0 / d, inv_dt, inv_a: 1.0 / a_max, s_a: 0.0 };
        b.s_a = b.s(a_max);
        b
    }

    /// `S(x) = Σ_{i≥1} (x − iδ)⁺` for `x ≥ 0`: the velocity gained, divided by dt, while a
    /// positive acceleration `x` ramps down to zero at full jerk (after the current tick).
    #[inline]
    pub fn s(&self, x: f64) -> f64 {
        let m = fmax(ceil(x * self.inv_d) - 1.0, 0.0);
        m * (x - 0.5 * self.d * (m + 1.0))
    }

    /// `S` extended as an odd function.
    #[inline]
    pub fn s_odd(&self, a: f64) -> f64 {
        odd(a, |a| self.s(a))
    }

    /// `Q(x) = Σ_{i≥1} S((x − iδ)⁺) = Σ_{n≥2} (n−1)(x − nδ)⁺` for `x ≥ 0`: the distance,
    /// divided by dt², covered after the current tick by a state on the ramp `w = 0` with
    /// acceleration `−x`.
    #[inline]
    fn q(&self, x: f64) -> f64 {
        let m = fmax(ceil(x * self.inv_d) - 1.0, 0.0);
        m * (m - 1.0) * (0.5 * x - self.d * (m + 1.0) * (1.0 / 3.0))
    }

    /// The velocity after zeroing the acceleration at full jerk, rad/s.
    #[inline]
    pub fn w(&self, v: f64, a: f64) -> f64 {
        v + self.dt * self.s_odd(a)
    }

    /// `g(x) = x + S_odd(x)`: `w(v + x·dt, x) = v + dt·g(x)`.
    #[inline]
    pub fn g_odd(&self, x: f64) -> f64 {
        x + self.s_odd(x)
    }

    /// The inverse of `g` on `c ≥ 0`. On `((k−1)δ, kδ]`, `g(x) = k·x − δ·k(k−1)/2` and
    /// `g(kδ) = δ·k(k+1)/2`, so `k` is the smallest integer with `δ·k(k+1)/2 ≥ c`; `g` is
    /// continuous, so a `k` off by one at a breakpoint gives the same `x`.
    #[inline]
    fn g_inv(&self, c: f64) -> f64 {
        let t = c * self.inv_d;
        if t <= 1.0 {
            return c;
        }
        let mut k = fmax(ceil((1.0 + 8.0 * t).sqrt() * 0.5 - 0.5), 1.0);
        if k > 1.0 && 0.5 * (k - 1.0) * k >= t {
            k -= 1.0;
        } else if 0.5 * k * (k + 1.0) < t {
            k += 1.0;
        }
        (c + self.d * 0.5 * k * (k - 1.0)) / k
    }

    /// The inverse of `g_odd`.
    #[inline]
    pub fn g_odd_inv(&self, c: f64) -> f64 {
        odd(c, |c| self.g_inv(c))
    }

    /// One tick of the brake: the next acceleration (needs `|a| ≤ A + δ`).
    #[inline]
    pub fn step(&self, v: f64, a: f64) -> f64 {
        let lo = fmax(a - self.d, -self.a_max);
        let hi = fmin(a + self.d, self.a_max);
        fmin(fmax(self.g_odd_inv(-v * self.inv_dt), lo), hi)
    }

    /// A cheap bound of `max(|lo|, |hi|)` of [`Brake::run`]: the speed never exceeds
    /// `max(|v|, |w|)` on the way, and the brake takes at most
    /// `(|a| + A)/δ + 1` ramp and clip ticks, `|w|/(A·dt)` hold ticks, one transition and
    /// `A/δ + 1` ramp-out ticks.
    #[inline]
    pub fn excursion_bound(&self, v: f64, a: f64) -> f64 {
        self.excursion_bound_with(v, a, self.w(v, a).abs())
    }

    /// [`Brake::excursion_bound`] given a bound `w_max ≥ |w(v, a)|`.
    #[inline]
    pub fn excursion_bound_with(&self, v: f64, a: f64, w_max: f64) -> f64 {
        let ticks = (a.abs() + 2.0 * self.a_max) * self.inv_d + w_max * self.inv_dt * self.inv_a + 4.0;
        fmax(v.abs(), w_max) * ticks * self.dt * (1.0 + 1e-9)
    }

    /// The whole brake from (v, a) (`|a| ≤ A + δ`), in closed form.
    #[inline]
    pub fn run(&self, v: f64, a: f64) -> Run {
        self.run_with(v, a, true)
    }

    /// The path length of the whole brake from (v, a): how far the joint moves in total,
    /// counting a reversal (the brake turns at most once, at its lowest point when it starts
    /// moving against its final direction).
    #[inline]
    pub fn travel(&self, v: f64, a: f64) -> f64 {
        if v == 0.0 && a == 0.0 {
            return 0.0;
        }
        // In the frame where the brake pushes its acceleration down (w ≥ 0), the path runs down
        // to `lo` (≤ 0) first, then up to where it ends, `disp` (≥ lo): |lo| + (disp − lo).
        let r = if self.w(v, a) >= 0.0 { self.run(v, a) } else { self.run(-v, -a) };
        r.disp - 2.0 * r.lo
    }

    /// The brake's displacement only (`lo`, `hi`, `ticks` not computed).
    #[inline]
    pub fn displacement(&self, v: f64, a: f64) -> f64 {
        self.run_with(v, a, false).disp
    }

    #[inline]
    fn run_with(&self, v: f64, a: f64, extremes: bool) -> Run {
        #[cfg(debug_assertions)]
        RUNS.with(|c| c.set(c.get() + 1));
        if v == 0.0 && a == 0.0 {
            return Run::REST;
        }
        let w = self.w(v, a);
        if w >= 0.0 {
            self.run_down(v, a, w, extremes)
        } else {
            self.run_down(-v, -a, -w, extremes).mirrored()
        }
    }

    /// The brake from a state with `w ≥ 0`: it pushes the acceleration down.
    ///
    /// Pushes: `a_k = max(a0 − kδ, −A)`. Over the ramp part (`a0 − kδ ≥ −A`, `k ≤ kr`) the
    /// velocity after zeroing is `W_k = w0 − dt·[(−a0)⁺ + P(k−1) + P(k)]` with
    /// `P(k) = Σ_{n≤k} (nδ − a0)⁺`: constant while the ramp starts from `a ≥ δ`
    /// (`k ≤ n0 = ⌊a0/δ⌋`), a decreasing quadratic in k after. The step onto `−A` and the holds
    /// there lower it by `A·dt` per tick. The brake pushes while the push leaves `W > 0`; the
    /// number of pushes `N` comes from the quadratic's root, corrected by direct evaluation.
    /// Then one transition tick onto `w = 0` and the ramp-out, whose distance is `−dt²·Q`.
    fn run_down(&self, v0: f64, a0: f64, w0: f64, extremes: bool) -> Run {
        let Brake { a_max: am, d, dt, inv_d, inv_dt, inv_a, s_a } = *self;
        let kr = fmax(floor((a0 + am) * inv_d), 0.0);
        let n0 = if a0 > 0.0 { fmin(floor(a0 * inv_d), kr) } else { 0.0 };
        let neg = fmax(-a0, 0.0);
        let w_ramp = |k: f64| {
            if k <= n0 {
                w0
            } else {
                w0 - dt * (neg + d * (k * k - n0 * (n0 + 1.0)) - a0 * (2.0 * k - 1.0 - 2.0 * n0))
            }
        };
        let v_at = |k: f64| v0 + dt * (k * a0 - d * k * (k + 1.0) * 0.5);
        let s_ramp = |k: f64| dt * (k * v0 + dt * k * (k + 1.0) * (0.5 * a0 - d * (k + 2.0) * (1.0 / 6.0)));

        // W_k > 0  ⇔  δk² − 2·a0·k + c < 0 (k > n0); its larger root, computed stably.
        let c = a0 * (1.0 + 2.0 * n0) - d * n0 * (n0 + 1.0) + neg - w0 * inv_dt;
        let root = fmax(a0 * a0 - d * c, 0.0).sqrt();
        let k_plus = if a0 >= 0.0 { (a0 + root) * inv_d } else { c / (a0 - root) };
        let mut k = if k_plus.is_finite() { fmin(fmax(ceil(k_plus) - 1.0, n0), kr) } else { kr };
        for _ in 0..FIX_STEPS {
            if k < kr && w_ramp(k + 1.0) > 0.0 {
                k += 1.0;
            } else {
                break;
            }
        }
        for _ in 0..FIX_STEPS {
            if k > n0 && w_ramp(k) <= 0.0 {
                k -= 1.0;
            } else {
                break;
            }
        }

        let (n, vn, an, mut disp) = if k < kr {
            (k, v_at(k), a0 - k * d, s_ramp(k))
        } else {
            let vk = v_at(kr);
            let hold = am * dt;
            let vc = vk - hold; // the tick onto −A
            let wc = vc - dt * s_a;
            if wc <= 0.0 {
                (kr, vk, a0 - kr * d, s_ramp(kr))
            } else {
                let mut h = fmax(ceil(wc * inv_dt * inv_a) - 1.0, 0.0);
                if wc - (h + 1.0) * hold > 0.0 {
                    h += 1.0;
                }
                if h > 0.0 && wc - h * hold <= 0.0 {
                    h -= 1.0;
                }
                let disp = s_ramp(kr) + dt * ((h + 1.0) * vc - hold * h * (h + 1.0) * 0.5);
                (kr + 1.0 + h, vc - h * hold, -am, disp)
            }
        };

        // The transition tick onto w = 0, then the ramp-out.
        let at = fmin(fmax(self.g_odd_inv(-vn * inv_dt), fmax(an - d, -am)), fmin(an + d, am));
        let vt = vn + at * dt;
        disp += vt * dt;
        disp -= at.signum() * dt * dt * self.q(at.abs());

        // Speeds are ≥ 0 from the first tick with a ≤ 0 on; a negative start speed (then
        // a0 > 0) rises through zero during the first ramp: the lowest point is there.
        if !extremes {
            return Run { disp, lo: 0.0, hi: 0.0, ticks: 0.0 };
        }
        let ticks = n + 1.0 + ceil(at.abs() * inv_d);
        let lo = if v0 < 0.0 {
            let b = a0 - 0.5 * d;
            let disc = b * b + 2.0 * d * v0 * inv_dt;
            let lim = fmin(n, kr);
            let mut m = if disc >= 0.0 && b > 0.0 {
                let k_minus = -2.0 * v0 * inv_dt / (b + disc.sqrt());
                fmin(fmax(ceil(k_minus) - 1.0, 0.0), lim)
            } else {
                lim
            };
            for _ in 0..FIX_STEPS {
                if m < lim && v_at(m + 1.0) < 0.0 {
                    m += 1.0;
                } else {
                    break;
                }
            }
            for _ in 0..FIX_STEPS {
                if m > 0.0 && v_at(m) >= 0.0 {
                    m -= 1.0;
                } else {
                    break;
                }
            }
            fmin(s_ramp(m), 0.0)
        } else {
            0.0
        };
        Run { disp, lo, hi: fmax(disp, 0.0), ticks }
    }
}

/// `f`, defined for `x ≥ 0`, extended as an odd function.
#[inline(always)]
fn odd(x: f64, f: impl Fn(f64) -> f64) -> f64 {
    if x >= 0.0 {
        f(x)
    } else {
        -f(-x)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small deterministic generator for the unit tests (the proptests use proptest's).
    pub(crate) struct Mix(pub u64);
    impl Mix {
        pub fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
        pub fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
            (lo.ln() + (hi.ln() - lo.ln()) * self.next()).exp()
        }
    }

    /// Steps the feedback law until rest, the way the generator does.
    pub(crate) fn simulate(b: &Brake, mut v: f64, mut a: f64) -> Run {
        let (mut p, mut lo, mut hi, mut ticks) = (0.0f64, 0.0f64, 0.0f64, 0.0);
        for _ in 0..10_000_000 {
            if v.abs() <= 1e-9 * b.d * b.dt && a.abs() <= 1e-9 * b.d {
                break;
            }
            let an = b.step(v, a);
            assert!(
                (an - a).abs() <= b.d * (1.0 + 1e-12) + 4.0 * f64::EPSILON * a.abs(),
                "jerk {} > δ {} {b:?} v={v} a={a}",
                (an - a).abs(),
                b.d
            );
            assert!(an.abs() <= b.a_max.max(a.abs()) * (1.0 + 1e-12));
            a = an;
            v += a * b.dt;
            p += v * b.dt;
            lo = lo.min(p);
            hi = hi.max(p);
            ticks += 1.0;
        }
        Run { disp: p, lo, hi, ticks }
    }

    fn random_brake(r: &mut Mix) -> Brake {
        let dt = if r.next() < 0.5 { 1e-3 } else { 1e-4 };
        Brake::new(r.log_range(1.0, 50.0), r.log_range(10.0, 1000.0) * dt, dt, 1.0 / dt)
    }

    #[test]
    fn g_inverse_inverts_g() {
        let mut r = Mix(1);
        for _ in 0..20_000 {
            let b = random_brake(&mut r);
            let x = r.range(-3.0, 3.0) * b.a_max;
            let y = b.g_odd_inv(b.g_odd(x));
            assert!((y - x).abs() <= 1e-12 * (1.0 + x.abs()), "{x} -> {y}");
        }
    }

    #[test]
    fn closed_form_run_matches_the_stepped_feedback_law() {
        let mut r = Mix(2);
        let mut worst = 0.0f64;
        for i in 0..4000 {
            let b = random_brake(&mut r);
            let a = match i % 4 {
                0 => r.range(-1.0, 1.0) * b.a_max,
                1 => b.a_max * if r.next() < 0.5 { 1.0 } else { -1.0 },
                2 => r.range(-1.0, 1.0) * (5.0 * b.d).min(b.a_max),
                _ => r.range(-1.0, 1.0) * (b.a_max + b.d),
            };
            let v = match i % 3 {
                0 => r.range(-5.0, 5.0),
                1 => r.range(-1.0, 1.0) * 10.0 * b.d * b.dt,
                _ => -b.dt * b.s_odd(a) + r.range(-1.0, 1.0) * 1e-3,
            };
            let c = b.run(v, a);
            let s = simulate(&b, v, a);
            let scale = 1e-9 * (1.0 + s.disp.abs() + s.hi - s.lo);
            worst = worst.max((c.disp - s.disp).abs() / scale);
            assert!((c.disp - s.disp).abs() <= scale, "{b:?} v={v} a={a}: {c:?} vs {s:?}");
            assert!((c.lo - s.lo).abs() <= scale, "{b:?} v={v} a={a}: {c:?} vs {s:?}");
            assert!((c.hi - s.hi).abs() <= scale, "{b:?} v={v} a={a}: {c:?} vs {s:?}");
            assert!((c.ticks - s.ticks).abs() <= 1.0, "{b:?} v={v} a={a}: {c:?} vs {s:?}");
            let e = b.excursion_bound(v, a);
            assert!(e >= -c.lo && e >= c.hi, "bound {e} < {c:?}");
        }
        eprintln!("worst |closed form − stepped| / (1e-9·scale) = {worst:.3e}");
    }

    #[test]
    fn the_brake_keeps_w_of_one_sign_and_shrinking() {
        let mut r = Mix(3);
        for _ in 0..2000 {
            let b = random_brake(&mut r);
            let (mut v, mut a) = (r.range(-5.0, 5.0), r.range(-1.0, 1.0) * b.a_max);
            let w0 = b.w(v, a);
            let mut w = w0;
            for _ in 0..200_000 {
                let an = b.step(v, a);
                v += an * b.dt;
                a = an;
                let wn = b.w(v, a);
                assert!(wn * w0.signum() >= -1e-10 && wn.abs() <= w.abs() + 1e-12, "{w} -> {wn}");
                w = wn;
                if v.abs() < 1e-12 && a.abs() < 1e-9 {
                    break;
                }
            }
        }
    }

    #[test]
    fn the_run_is_monotone_in_velocity_and_acceleration() {
        let mut r = Mix(4);
        for _ in 0..20_000 {
            let b = random_brake(&mut r);
            let (v, a) = (r.range(-5.0, 5.0), r.range(-1.0, 1.0) * b.a_max);
            let s = r.next();
            let (dv, da) = (s * 1e-3, (1.0 - s) * b.d * 0.5);
            let r0 = b.run(v, a);
            let r1 = b.run(v + dv, (a + da).min(b.a_max));
            let tol = 1e-12 * (1.0 + r0.disp.abs());
            assert!(r1.disp >= r0.disp - tol, "{b:?} ({v},{a}) {r0:?} -> {r1:?}");
            assert!(r1.hi >= r0.hi - tol && r1.lo >= r0.lo - tol, "{b:?} ({v},{a}) {r0:?} -> {r1:?}");
        }
    }
}
