//! Random joint samples over the manipulators the daemon ships, shared by the round-trip tests
//! (`tests/round_trip.rs`, through `tests/common/mod.rs`), the workspace benchmark
//! (`benches/workspace.rs`) and the completeness sweep (`examples/sweep.rs`), which include this
//! file with `#[path = ...] mod sampling;`.
//!
//! Why one file: the three must sample the same domain, build the same six manipulators with
//! the same solver options and judge "recovered the generating joints" the same way, or their
//! numbers cannot be compared. It depends on `kinematics` and `std` only (no proptest), so a
//! bench or example can include it.
//!
//! * [`SplitMix64`]: a small deterministic generator (Steele, Lea, Flood 2014); the same seed
//!   gives the same samples on every machine.
//! * [`arm_domain`], [`THETA4_DOMAIN`]: the sampling domain of the arm joints and θ4; θ5 and θ6
//!   are uniform in ±`wrist_limit`, chosen by the caller.
//! * [`shipped`]: the six manipulators of `config/*.toml`, by config name.
//! * [`seed_from_env_or_clock`]: a per-run seed, from an environment variable or the clock.
#![allow(dead_code)] // each includer uses a different subset

use std::f64::consts::PI;

use kinematics::{paper, ArmKind, Joints, Manipulator, Solver, SolverOptions};

/// SplitMix64: 64-bit state, one add and three xor-shift-multiplies per output.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator whose stream is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix(self.0)
    }

    /// Uniform in `[lo, hi)` (53 random bits).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// SplitMix64's output function (a bijection on u64).
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The generator for one manipulator of a run with seed `seed`: the stream depends on the
/// manipulator's name, not on which other manipulators the run includes, so that
/// `--manipulator NAME --seed S` replays exactly the samples NAME had in the full run.
pub fn stream(seed: u64, name: &str) -> SplitMix64 {
    // FNV-1a of the name: stable across Rust versions (unlike `DefaultHasher`).
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    SplitMix64::new(seed ^ mix(h))
}

/// Range of the arm joints q1..q3 (lo, hi; radians or metres), where each arm's inverse is
/// unique per branch (r > 0 for the cylindrical and spherical arms).
pub fn arm_domain(kind: ArmKind) -> [(f64, f64); 3] {
    match kind {
        ArmKind::Cartesian => [(-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0)],
        ArmKind::CylindricalI | ArmKind::CylindricalII => [(-0.5, 1.0), (-PI, PI), (0.2, 1.0)],
        ArmKind::Spherical => [(-PI, PI), (-PI, PI), (0.2, 1.0)],
        ArmKind::Articulated => [(-PI, PI), (-PI, PI), (-PI, PI)],
    }
}

/// Range of θ4.
pub const THETA4_DOMAIN: (f64, f64) = (-PI, PI);

/// Random joints: the arm joints in [`arm_domain`], θ4 in [`THETA4_DOMAIN`], θ5 and θ6
/// uniform in `[-wrist_limit, wrist_limit)` (radians). Draws six numbers, in joint order.
pub fn sample_joints(rng: &mut SplitMix64, kind: ArmKind, wrist_limit: f64) -> Joints {
    let [a, b, c] = arm_domain(kind);
    Joints::new(
        rng.uniform(a.0, a.1),
        rng.uniform(b.0, b.1),
        rng.uniform(c.0, c.1),
        rng.uniform(THETA4_DOMAIN.0, THETA4_DOMAIN.1),
        rng.uniform(-wrist_limit, wrist_limit),
        rng.uniform(-wrist_limit, wrist_limit),
    )
}

/// One manipulator the daemon ships (`config/<name>.toml`).
#[derive(Debug, Clone, Copy)]
pub struct Shipped {
    /// The config's `name`.
    pub name: &'static str,
    /// Its arm kind (selects the sampling domain).
    pub kind: ArmKind,
    /// The manipulator: the paper's dimensions, no arm limits, θ5, θ6 within ±90°.
    pub manipulator: Manipulator,
}

/// The six shipped manipulators, in the order of the paper (then L4 = 0).
pub fn shipped() -> [Shipped; 6] {
    let of = |name, kind| Shipped { name, kind, manipulator: paper::manipulator(kind) };
    [
        of("cartesian", ArmKind::Cartesian),
        of("cylindrical-1", ArmKind::CylindricalI),
        of("cylindrical-2", ArmKind::CylindricalII),
        of("spherical", ArmKind::Spherical),
        of("articulated-fts", ArmKind::Articulated),
        Shipped {
            name: "articulated-l4-0",
            kind: ArmKind::Articulated,
            manipulator: paper::articulated_l4_zero(),
        },
    ]
}

/// The shipped configs' `[solver]` section: eps 1e-5 m, 10 POI iterations, 20 Newton.
pub const SHIPPED_EPS: f64 = 1e-5;
/// See [`SHIPPED_EPS`].
pub const SHIPPED_MAX_ITERATIONS: u32 = 10;
/// See [`SHIPPED_EPS`].
pub const SHIPPED_COMPLETE_SEARCH: bool = true;

/// A POI solver for `m` at `eps` with the shipped iteration bounds, the other options at
/// their defaults.
pub fn shipped_solver(m: Manipulator, eps: f64) -> Result<Solver, String> {
    let options = SolverOptions {
        eps,
        max_iterations: SHIPPED_MAX_ITERATIONS,
        complete_search: SHIPPED_COMPLETE_SEARCH,
        ..SolverOptions::default()
    };
    Solver::new(m, options).map_err(|e| e.to_string())
}

/// Joint differences: angles modulo 2π, in radians; lengths in metres.
pub fn joint_error(m: &Manipulator, a: &Joints, b: &Joints) -> [f64; 6] {
    let mut e = [0.0; 6];
    for (i, e) in e.iter_mut().enumerate() {
        *e = if m.is_prismatic(i) { (a[i] - b[i]).abs() } else { kinematics::angle_distance(a[i], b[i]) };
    }
    e
}

/// Whether every joint of `a` lies within `tolerance` of `b` ([`joint_error`]).
pub fn within(m: &Manipulator, a: &Joints, b: &Joints, tolerance: f64) -> bool {
    joint_error(m, a, b).iter().all(|&e| e < tolerance)
}

/// Parses a seed: decimal, or hexadecimal with `0x`.
pub fn parse_seed(s: &str) -> Option<u64> {
    let s = s.trim().replace('_', "");
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => s.parse().ok(),
    }
}

/// A seed from the clock: the nanoseconds since the epoch, mixed (two runs a nanosecond apart
/// get unrelated seeds).
pub fn clock_seed() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    mix(nanos ^ u64::from(std::process::id()).rotate_left(32))
}

/// The seed in environment variable `var` if set (`Err` names the variable and the value if it
/// does not parse), else [`clock_seed`].
pub fn seed_from_env_or_clock(var: &str) -> Result<u64, String> {
    match std::env::var(var) {
        Ok(v) => parse_seed(&v)
            .ok_or_else(|| format!("{var}={v:?} is not a seed (expected a u64, decimal or 0x-hex)")),
        Err(std::env::VarError::NotPresent) => Ok(clock_seed()),
        Err(std::env::VarError::NotUnicode(v)) => Err(format!("{var}={v:?} is not a seed (not UTF-8)")),
    }
}
