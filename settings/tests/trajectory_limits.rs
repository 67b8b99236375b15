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
//! 1 kHz). Then the finite differences per joint by the one stream checker of the workspace
//! ([`dujd_otg::StreamCheck`], the one `duj-client` and its drive use): `v`, `a`, `j`, each as a ratio
//! to the limit (1.0 = at it). `cargo test -p dujd-settings --test trajectory_limits --
//! --nocapture` prints the table.
//!
//! The tour and the Eq. 17 sweeps must be within every limit. The singular pass may exceed them
//! near its middle, where `|det J|` falls below the damping threshold and `dujd run` damps
//! instead of following the exact solution; outside that region (and the few ticks whose
//! differences reach into it) it must be within them as well.

use dujd_otg::{StreamCheck, StreamReport};
use dujd_settings::trajectory::Trajectory;
use dujd_settings::Config;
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

#[derive(Debug)]
struct Measurement {
    file: &'static str,
    /// Over every tick.
    all: StreamReport,
    /// Over the ticks outside the near-singular middle (and whose differences reach no tick in
    /// it).
    outside: StreamReport,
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
    let c = Config::load(&dujd_test_support::config_path(config)).unwrap();
    let tr = Trajectory::load(&dujd_test_support::trajectory_path(file)).unwrap();
    let solver = c.solver();
    let m = c.manipulator();
    let ticks = (tr.duration_s() / DT_S).round() as usize + PAST_END_TICKS;
    let mut out = Solutions::default();
    let mut previous = c.control_loop().home;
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
        let polished = polish(m, q, &target);
        det.push(jacobian_det(m, &polished));
        exact.push(polished);
        previous = q;
    }
    let threshold = c.damping().det_threshold;
    let near_singular: Vec<bool> =
        det.iter().map(|d| d.abs() < threshold || d.signum() != det[0].signum()).collect();
    let middle = near_singular
        .iter()
        .position(|&n| n)
        .zip(near_singular.iter().rposition(|&n| n))
        // The differences at a tick reach three ticks back.
        .map(|(first, last)| (first, last + 3));
    let limits = c.generator_limits();
    let (mut all, mut outside, mut unpolished) =
        (StreamCheck::new(&limits), StreamCheck::new(&limits), StreamCheck::new(&limits));
    let mut was_inside = false;
    for k in 0..exact.len() {
        let stamp_ns = k as u64 * (DT_S * 1e9) as u64;
        let in_middle = middle.is_some_and(|(first, last)| (first..=last).contains(&k));
        all.push(stamp_ns, exact[k].into());
        unpolished.push(stamp_ns, raw[k].into());
        if in_middle {
            was_inside = true;
        } else {
            if std::mem::take(&mut was_inside) {
                // The differences start again after the middle.
                outside.reset();
            }
            outside.push(stamp_ns, exact[k].into());
        }
    }
    Measurement {
        file,
        all: all.report(),
        outside: outside.report(),
        middle: middle.map(|(a, b)| (a as f64 * DT_S, b as f64 * DT_S)),
        damped_ticks: det.iter().filter(|d| d.abs() < threshold).count(),
        unpolished_jerk: unpolished.report().jerk_ratio.into_iter().fold(0.0, f64::max),
        ticks: exact.len(),
    }
}

fn table(ms: &[Measurement]) -> String {
    let mut s = String::from(
        "max |v|/V, |a|/A, |j|/J per joint over a 1 kHz replay (polished IK); t = where the jerk ratio peaks\n\
         trajectory                     joint      v/V       a/A       j/J   at t_s\n",
    );
    let rows = |s: &mut String, label: String, r: &StreamReport| {
        for i in 0..6 {
            *s += &format!(
                "{:<31}q{}  {:9.4} {:9.4} {:9.4}  {:7.3}\n",
                if i == 0 { label.as_str() } else { "" },
                i + 1,
                r.velocity_ratio[i],
                r.acceleration_ratio[i],
                r.jerk_ratio[i],
                r.jerk_peak[i].map_or(0.0, |p| p.stamp_ns as f64 * 1e-9)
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

fn max_ratio(r: &StreamReport) -> f64 {
    r.worst.map_or(0.0, |w| w.ratio)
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
