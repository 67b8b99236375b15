//! The shipped trajectories, sampled at 1 kHz as a controller replays them, solved tick by tick
//! as the daemon solves them, against their configuration's motion limits.
//!
//! Per tick: [`Trajectory::sample`] at `k` ms (past the end, so that the loop back to the
//! start is measured too) → the branch followed last tick (`Solver::solve_branch`), or, when
//! it does not converge near the previous joints, a full solve and the converged solution
//! nearest them (what `dujd run` does) → revolute joints unwrapped to the 2π-equivalent
//! nearest the previous tick's → Newton steps that polish the solution from the solver's
//! ε (1e-5 m) to ~1e-13, so that the differences measure the trajectory and not where the
//! iteration happened to stop (1e-5 m of solver noise is ~1e4 rad/s³ of third difference at
//! 1 kHz). Then backward differences per joint: `v = Δq/dt`, `a = Δ²q/dt²`, `j = Δ³q/dt³`,
//! each as a ratio to the limit (1.0 = at it). `cargo test -p dujd-config --test
//! trajectory_limits -- --nocapture` prints the table.
//!
//! The tour and the Eq. 17 sweeps must be within every limit. The singular pass may exceed them
//! near its middle, where `|det J|` falls below the damping threshold and `dujd run` damps
//! instead of following the exact solution; outside that region (and the few ticks whose
//! differences reach into it) it must be within them as well.

use std::path::Path;

use dujd_config::trajectory::Trajectory;
use dujd_config::Config;
use kinematics::dls::damped_solve;
use kinematics::{jacobian, jacobian_det, pose_error, Joints, Method, Pose, Solutions};

/// The replay rate: the shipped configs' `loop.rate-hz`.
const DT_S: f64 = 1e-3;
/// Ticks measured past the end, across the loop back to the first row.
const PAST_END_TICKS: usize = 200;
/// Newton steps at most per tick.
const POLISH_STEPS: usize = 8;
/// The daemon's bound for staying on the tracked branch (`control::TRACK_DISTANCE`), rad².
const TRACK_DISTANCE: f64 = 0.25;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// The largest ratio of one quantity for one joint, and the time it happened.
#[derive(Debug, Clone, Copy, Default)]
struct Worst {
    ratio: f64,
    at_s: f64,
}

impl Worst {
    fn update(&mut self, ratio: f64, at_s: f64) {
        if ratio > self.ratio {
            *self = Worst { ratio, at_s };
        }
    }
}

/// Per joint: velocity, acceleration and jerk.
type Ratios = [[Worst; 3]; 6];

#[derive(Debug)]
struct Measurement {
    file: &'static str,
    /// Over every tick.
    all: Ratios,
    /// Over the ticks outside the near-singular middle (and whose differences reach no tick in
    /// it).
    outside: Ratios,
    /// The near-singular middle, s: from the first to the last tick where |det J| is below the
    /// damping threshold or the root followed is across the fold (det J of the other sign
    /// than at the start); `None` when there is no such tick.
    middle: Option<(f64, f64)>,
    /// Ticks with |det J| below the threshold.
    damped_ticks: usize,
    /// The same differences of the solver's own (unpolished) joints: the largest jerk ratio.
    unpolished_jerk: f64,
    ticks: usize,
}

/// Newton steps from `q` toward `target` (at most [`POLISH_STEPS`]), kept while they reduce the
/// pose error: quadratic convergence to rounding level, also near the fold where it is slower.
fn polish(m: &kinematics::Manipulator, q: Joints, target: &Pose) -> Joints {
    let mut q = q;
    let mut error = pose_error(&m.forward(&q), target).norm();
    for _ in 0..POLISH_STEPS {
        let step = damped_solve(&jacobian(m, &q), &pose_error(&m.forward(&q), target), 0.0);
        let next = q + step;
        let e = pose_error(&m.forward(&next), target).norm();
        if !e.is_finite() || e >= error {
            break;
        }
        (q, error) = (next, e);
    }
    q
}

fn measure(config: &str, file: &'static str) -> Measurement {
    let c = Config::load(&root().join("config").join(config)).unwrap();
    let tr = Trajectory::load(&root().join("config/trajectories").join(file)).unwrap();
    let solver = c.solver();
    let m = c.manipulator;
    let limits = c.motion_limits;
    let ticks = (tr.duration_s() / DT_S).round() as usize + PAST_END_TICKS;
    let mut out = Solutions::default();
    let mut previous = c.control_loop.home;
    let mut branch = None;
    let (mut exact, mut raw, mut det) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=ticks {
        let (p, q) = tr.sample(k as f64 * DT_S);
        let target = Pose::from_quaternion(p, q);
        let tracked = branch.map(|b| solver.solve_branch(&target, Method::PositionOrientationIteration, b));
        let best = match tracked {
            Some(s)
                if s.converged()
                    && solver.manipulator().joint_distance(&s.joints, &previous) < TRACK_DISTANCE =>
            {
                s
            }
            _ => {
                solver.solve(&target, Method::PositionOrientationIteration, &mut out);
                *out.nearest_converged(solver.manipulator(), &previous)
                    .unwrap_or_else(|| panic!("{file}: tick {k} unsolvable"))
            }
        };
        branch = Some(best.branch);
        let mut q = best.joints;
        for i in 0..6 {
            if !m.is_prismatic(i) {
                q[i] = kinematics::unwrap_near(q[i], previous[i]);
            }
        }
        raw.push(q);
        let polished = polish(&m, q, &target);
        det.push(jacobian_det(&m, &polished));
        exact.push(polished);
        previous = q;
    }
    let threshold = c.damping.det_threshold;
    let near_singular: Vec<bool> =
        det.iter().map(|d| d.abs() < threshold || d.signum() != det[0].signum()).collect();
    let middle = near_singular
        .iter()
        .position(|&n| n)
        .zip(near_singular.iter().rposition(|&n| n))
        // The differences at a tick reach three ticks back.
        .map(|(first, last)| (first, last + 3));
    let differences = |q: &[Joints], k: usize, i: usize| {
        let d = |n: usize| q[k - n][i];
        [
            (d(0) - d(1)) / DT_S,
            (d(0) - 2.0 * d(1) + d(2)) / DT_S.powi(2),
            (d(0) - 3.0 * d(1) + 3.0 * d(2) - d(3)) / DT_S.powi(3),
        ]
    };
    let limit = |i: usize| [limits.velocity[i], limits.acceleration[i], limits.jerk[i]];
    let (mut all, mut outside) = (Ratios::default(), Ratios::default());
    let mut unpolished_jerk = 0.0f64;
    for k in 3..exact.len() {
        let at_s = k as f64 * DT_S;
        let in_middle = middle.is_some_and(|(first, last)| (first..=last).contains(&k));
        for i in 0..6 {
            let (x, l) = (differences(&exact, k, i), limit(i));
            for n in 0..3 {
                let ratio = x[n].abs() / l[n];
                all[i][n].update(ratio, at_s);
                if !in_middle {
                    outside[i][n].update(ratio, at_s);
                }
            }
            unpolished_jerk = unpolished_jerk.max(differences(&raw, k, i)[2].abs() / l[2]);
        }
    }
    Measurement {
        file,
        all,
        outside,
        middle: middle.map(|(a, b)| (a as f64 * DT_S, b as f64 * DT_S)),
        damped_ticks: det.iter().filter(|d| d.abs() < threshold).count(),
        unpolished_jerk,
        ticks: exact.len(),
    }
}

fn table(ms: &[Measurement]) -> String {
    let mut s = String::from(
        "max |v|/V, |a|/A, |j|/J per joint over a 1 kHz replay (polished IK); t = where the jerk ratio peaks\n\
         trajectory                     joint      v/V       a/A       j/J   at t_s\n",
    );
    let rows = |s: &mut String, label: String, r: &Ratios| {
        for (i, r) in r.iter().enumerate() {
            *s += &format!(
                "{:<31}q{}  {:9.4} {:9.4} {:9.4}  {:7.3}\n",
                if i == 0 { label.as_str() } else { "" },
                i + 1,
                r[0].ratio,
                r[1].ratio,
                r[2].ratio,
                r[2].at_s
            );
        }
    };
    for m in ms {
        rows(&mut s, m.file.to_owned(), &m.all);
        if let Some((a, b)) = m.middle {
            rows(&mut s, format!("  outside {a:.3}..{b:.3} s"), &m.outside);
        }
        s += &format!(
            "  {} ticks, {} with |det J| below the damping threshold; the solver's own (unpolished) joints: max j/J {:.1}\n",
            m.ticks, m.damped_ticks, m.unpolished_jerk
        );
    }
    s
}

fn max_ratio(r: &Ratios) -> f64 {
    r.iter().flatten().map(|w| w.ratio).fold(0.0, f64::max)
}

#[test]
fn shipped_trajectories_replayed_at_1_khz_are_within_the_motion_limits() {
    let mut ms = vec![
        measure("articulated-fts.toml", "tour-articulated-fts.csv"),
        measure("articulated-fts.toml", "singular-articulated-fts.csv"),
    ];
    for (c, f) in [
        ("cartesian.toml", "eq17-cartesian.csv"),
        ("cylindrical-1.toml", "eq17-cylindrical-1.csv"),
        ("cylindrical-2.toml", "eq17-cylindrical-2.csv"),
        ("spherical.toml", "eq17-spherical.csv"),
        ("articulated-fts.toml", "eq17-articulated-fts.csv"),
        ("articulated-l4-0.toml", "eq17-articulated-l4-0.csv"),
    ] {
        ms.push(measure(c, f));
    }
    let table = table(&ms);
    println!("{table}");
    for m in &ms {
        assert!(
            max_ratio(&m.outside) <= 1.0,
            "{} exceeds a limit outside its near-singular middle\n{table}",
            m.file
        );
        assert_eq!(
            m.middle.is_some(),
            m.file.starts_with("singular"),
            "{}: near-singular ticks\n{table}",
            m.file
        );
    }
    // The singular pass: the middle is where the limits are exceeded (the daemon damps there).
    let singular = &ms[1];
    assert!(max_ratio(&singular.all) > 1.0 && singular.damped_ticks > 0, "{table}");
}
