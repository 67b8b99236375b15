//! A small, fast, reproducible random number generator for tests and sweeps: xorshift64*
//! (Vigna 2016), enough for arrival times, joint samples and byte flips, not for anything
//! statistical. Seeded from an environment variable when it is set (to replay a failure), else
//! from the clock, and the seed is printed either way.

use std::time::{SystemTime, UNIX_EPOCH};

/// A seed from `$var` when set (decimal), else from the clock, printed as
/// `what: seed N (replay with VAR=N)` on stderr (the test harness shows it on failure).
///
/// # Panics
/// If `$var` is set but not a number (a test's own misuse).
pub fn seed_from_env_or_clock(var: &str, what: &str) -> u64 {
    let seed = match std::env::var(var) {
        Ok(text) => text.trim().parse().unwrap_or_else(|_| panic!("{var}={text:?} is not a u64 seed")),
        Err(_) => SystemTime::now().duration_since(UNIX_EPOCH).map_or(1, |d| d.as_nanos() as u64),
    };
    eprintln!("{what}: seed {seed} (replay with {var}={seed})");
    seed
}

/// xorshift64*. Never zero inside (a zero seed is replaced).
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: if seed == 0 { 0x9e37_79b9_7f4a_7c15 } else { seed } }
    }

    /// A generator seeded from `$var` when set (decimal), else from the clock; prints
    /// `what: seed N (replay with VAR=N)` on stderr, where the test harness shows it on failure.
    ///
    /// # Panics
    /// If `$var` is set but not a number (a test's own misuse).
    pub fn from_env_or_clock(var: &str, what: &str) -> Self {
        Self::new(seed_from_env_or_clock(var, what))
    }

    /// A generator for stream `index` of a run seeded with `seed`: streams of one seed are
    /// independent, so one of them can be replayed alone.
    pub fn stream(seed: u64, index: u64) -> Self {
        Self::new(seed ^ (index + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        self.state.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_replays_and_values_stay_in_range() {
        let (mut a, mut b) = (Rng::new(42), Rng::new(42));
        for _ in 0..1000 {
            let x = a.next_f64();
            assert_eq!(x, b.next_f64());
            assert!((0.0..1.0).contains(&x));
            assert!((-2.0..3.0).contains(&a.range(-2.0, 3.0)));
            assert!(a.below(7) < 7);
            b.range(0.0, 1.0);
            b.below(7);
        }
        assert_ne!(Rng::new(0).next_u64(), 0);
    }
}
