//! Completeness sweep: does the full solve find the joints that generated a pose, on random
//! poses of the whole workspace, for the manipulators the daemon ships?
//!
//! Why: a tick that loses the branch it tracks must find it again among the full solve's
//! solutions; if the generating joints are not among them (away from singularities) the daemon
//! jumps or stops. The round-trip proptest checks 512 poses per arm; this checks as many as
//! asked, reports rates per distance from singularity, and prints a one-line reproduction of
//! every miss.
//!
//! Per pose: random joints (`tests/common/sampling.rs`: the domain of the round-trip tests,
//! θ5, θ6 uniform within ±`--wrist-limit`), FK, the full solve
//! `Solver::solve(.., PositionOrientationIteration, ..)` at `--eps` (max-iterations 10,
//! complete-search on, the shipped wrist limits ±90°). Classified by |det J| at the
//! generating joints:
//!
//! * `> 1e-3`: some converged solution must lie within 1e-6 (rad or m; angles modulo 2π) of the
//!   generating joints, and the pose must not be reported unreachable. Hard criterion.
//! * `(1e-5, 1e-3]`: recovered within 1e-3; the rate must be ≥ 99.9 %. Hard criterion.
//! * `≤ 1e-5`: recovered within 1e-3, reported only.
//!
//! Every solution marked converged must reproduce the target: FK of its joints within eps of
//! the position and within 1e-8 (max abs entry) of the rotation; else it is a "wrong converged",
//! a hard failure. Exit status 1 if any hard criterion fails, 2 on a bad command line, else 0.
//!
//! Run: `scripts/sweep [--samples N] [--seed S] [--wrist-limit DEG] [--eps E] [--manipulator NAME]
//! [--search NAME]`
//! (= `cargo run --release -p kinematics --example sweep -- ...`). The seed is printed; each
//! manipulator draws from its own stream of it, so `--manipulator NAME --seed S` replays the
//! samples NAME had in a run of all six.

#[path = "../tests/common/sampling.rs"]
mod sampling;

use std::process::ExitCode;
use std::time::{Duration, Instant};

use kinematics::{jacobian_det, FullSearch, Joints, Method, Solutions};
use sampling::{joint_error, sample_joints, shipped, shipped_solver, stream, Shipped};

const DEFAULT_SAMPLES: usize = 100_000;
const DEFAULT_WRIST_LIMIT_DEG: f64 = 89.0;
const DEFAULT_EPS: f64 = 1e-10;
/// Rotation tolerance of a converged solution (max abs entry of the difference).
const ROTATION_TOLERANCE: f64 = 1e-8;
/// Reproduction lines printed per class (and for wrong converged) per manipulator.
const MAX_REPORTED: usize = 10;
/// Least recovery rate in the middle class.
const MIDDLE_RATE: f64 = 0.999;

const USAGE: &str = "\
usage: scripts/sweep [--samples N] [--seed S] [--wrist-limit DEG] [--eps E] [--manipulator NAME]
                     [--search NAME]

  --samples N         poses per manipulator (default 100000)
  --seed S            u64, decimal or 0x-hex (default: from the clock, printed)
  --wrist-limit DEG   theta5, theta6 uniform within +-DEG, 0 < DEG <= 90 (default 89)
  --eps E             solver eps, metres, > 0 (default 1e-10)
  --manipulator NAME  one of cartesian, cylindrical-1, cylindrical-2, spherical,
                      articulated-fts, articulated-l4-0 (default: all six)
  --search NAME       the full solve's search: elimination-bernstein (default),
                      elimination-sturm, elimination-sampling, grid";

/// The command line.
#[derive(Debug, Clone)]
struct Args {
    samples: usize,
    seed: Option<u64>,
    wrist_limit_deg: f64,
    eps: f64,
    manipulator: Option<String>,
    search: FullSearch,
}

/// Parses the flags (`--flag value` or `--flag=value`); `Ok(None)` for `--help`.
fn parse_args(raw: impl Iterator<Item = String>) -> Result<Option<Args>, String> {
    let mut args = Args {
        samples: DEFAULT_SAMPLES,
        seed: None,
        wrist_limit_deg: DEFAULT_WRIST_LIMIT_DEG,
        eps: DEFAULT_EPS,
        manipulator: None,
        search: FullSearch::default(),
    };
    let mut raw = raw.peekable();
    while let Some(arg) = raw.next() {
        if arg == "--help" || arg == "-h" {
            return Ok(None);
        }
        let (flag, inline) = match arg.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => (arg.clone(), None),
        };
        if !matches!(
            flag.as_str(),
            "--samples" | "--seed" | "--wrist-limit" | "--eps" | "--manipulator" | "--search"
        ) {
            return Err(format!("unknown argument {arg:?}"));
        }
        let value = match inline.or_else(|| raw.next()) {
            Some(v) => v,
            None => return Err(format!("{flag} needs a value")),
        };
        let bad = |rule: &str| format!("{flag} {value:?}: {rule}");
        match flag.as_str() {
            "--samples" => {
                args.samples = match value.replace('_', "").parse::<usize>() {
                    Ok(n) if n > 0 => n,
                    _ => return Err(bad("expected a positive integer")),
                }
            }
            "--seed" => {
                args.seed = Some(
                    sampling::parse_seed(&value).ok_or_else(|| bad("expected a u64, decimal or 0x-hex"))?,
                )
            }
            "--wrist-limit" => {
                args.wrist_limit_deg = match value.parse::<f64>() {
                    Ok(d) if d > 0.0 && d <= 90.0 => d,
                    _ => return Err(bad("expected degrees in (0, 90]")),
                }
            }
            "--eps" => {
                args.eps = match value.parse::<f64>() {
                    Ok(e) if e.is_finite() && e > 0.0 => e,
                    _ => return Err(bad("expected a finite number > 0 (metres)")),
                }
            }
            "--search" => {
                args.search = FullSearch::parse(&value).ok_or_else(|| {
                    let names: Vec<&str> = FullSearch::ALL.iter().map(|f| f.as_str()).collect();
                    bad(&format!("expected one of {}", names.join(", ")))
                })?
            }
            _ => {
                if !shipped().iter().any(|s| s.name == value) {
                    let names: Vec<&str> = shipped().iter().map(|s| s.name).collect();
                    return Err(bad(&format!("expected one of {}", names.join(", "))));
                }
                args.manipulator = Some(value);
            }
        }
    }
    Ok(Some(args))
}

/// The three classes of |det J| at the generating joints.
const CLASSES: [Class; 3] = [
    Class { label: "> 1e-3", tolerance: 1e-6, hard: "every pose recovered" },
    Class { label: "(1e-5, 1e-3]", tolerance: 1e-3, hard: "rate >= 99.9 %" },
    Class { label: "<= 1e-5", tolerance: 1e-3, hard: "report only" },
];

#[derive(Debug)]
struct Class {
    label: &'static str,
    /// Per-joint distance (rad or m) within which a converged solution recovers the joints.
    tolerance: f64,
    hard: &'static str,
}

fn class_of(det: f64) -> usize {
    if det > 1e-3 {
        0
    } else if det > 1e-5 {
        1
    } else {
        2
    }
}

/// Counts of one class.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    count: usize,
    recovered: usize,
    unreachable: usize,
}

impl Tally {
    fn missed(&self) -> usize {
        self.count - self.recovered
    }

    fn rate(&self) -> Option<f64> {
        (self.count > 0).then(|| self.recovered as f64 / self.count as f64)
    }
}

/// One manipulator's results.
#[derive(Debug)]
struct Report {
    name: &'static str,
    samples: usize,
    classes: [Tally; 3],
    /// Poses with at least one wrong converged solution.
    wrong_converged: usize,
    time: Duration,
    /// Reproduction lines.
    lines: Vec<String>,
}

impl Report {
    /// The hard criteria that failed.
    fn failures(&self) -> Vec<String> {
        let mut f = Vec::new();
        if self.classes[0].missed() > 0 {
            f.push(format!("{}: {} misses with |det J| > 1e-3", self.name, self.classes[0].missed()));
        }
        if self.wrong_converged > 0 {
            f.push(format!("{}: {} poses with a wrong converged solution", self.name, self.wrong_converged));
        }
        if let Some(rate) = self.classes[1].rate().filter(|&r| r < MIDDLE_RATE) {
            f.push(format!(
                "{}: rate {:.3} % < 99.9 % with |det J| in (1e-5, 1e-3]",
                self.name,
                100.0 * rate
            ));
        }
        f
    }
}

/// `q` with 17 significant digits.
fn joints_text(q: &Joints) -> String {
    let v: Vec<String> = q.iter().map(|x| format!("{x:.16e}")).collect();
    format!("[{}]", v.join(", "))
}

fn sweep(shipped: &Shipped, args: &Args, seed: u64) -> Result<Report, String> {
    let m = shipped.manipulator;
    let solver =
        shipped_solver(m, args.eps).map_err(|e| format!("--eps {}: {e}", args.eps))?.with_search(args.search);
    let wrist_limit = args.wrist_limit_deg.to_radians();
    let mut rng = stream(seed, shipped.name);
    let mut out = Solutions::default();
    let mut classes = [Tally::default(); 3];
    let mut reported = [0usize; 4];
    let (mut wrong_converged, mut lines) = (0usize, Vec::new());
    let mut extra = String::new();
    if args.wrist_limit_deg != DEFAULT_WRIST_LIMIT_DEG {
        extra += &format!(" --wrist-limit {}", args.wrist_limit_deg);
    }
    if args.eps != DEFAULT_EPS {
        extra += &format!(" --eps {:e}", args.eps);
    }
    if args.search != FullSearch::default() {
        extra += &format!(" --search {}", args.search.as_str());
    }
    let replay = |k: usize| {
        format!("scripts/sweep --manipulator {} --seed {seed} --samples {}{extra}", shipped.name, k + 1)
    };
    let start = Instant::now();
    for k in 0..args.samples {
        let q = sample_joints(&mut rng, shipped.kind, wrist_limit);
        let target = m.forward(&q);
        solver.solve(&target, Method::PositionOrientationIteration, &mut out);

        let mut wrong = None;
        for s in out.iter().filter(|s| s.converged()) {
            let reached = m.forward(&s.joints);
            let position = (reached.position - target.position).norm();
            let rotation = (reached.rotation - target.rotation).amax();
            if !(position < args.eps && rotation < ROTATION_TOLERANCE) {
                wrong = Some((s.number, position, rotation));
            }
        }
        if let Some((number, position, rotation)) = wrong {
            wrong_converged += 1;
            if reported[3] < MAX_REPORTED {
                reported[3] += 1;
                lines.push(format!(
                    "WRONG CONVERGED {} sample {k}: solution {number} misses the target by {position:.3e} m, rotation {rotation:.3e}; q = {}; replay: {}",
                    shipped.name,
                    joints_text(&q),
                    replay(k)
                ));
            }
        }

        let det = jacobian_det(&m, &q).abs();
        let c = class_of(det);
        let tally = &mut classes[c];
        tally.count += 1;
        let nearest = out
            .iter()
            .filter(|s| s.converged())
            .map(|s| joint_error(&m, &s.joints, &q).into_iter().fold(0.0, f64::max))
            .fold(f64::INFINITY, f64::min);
        let unreachable = !out.reachable();
        tally.unreachable += usize::from(unreachable);
        if nearest < CLASSES[c].tolerance {
            tally.recovered += 1;
        } else if reported[c] < MAX_REPORTED {
            reported[c] += 1;
            let what = if unreachable {
                "reported unreachable".to_string()
            } else {
                format!("nearest converged solution {nearest:.3e} away")
            };
            lines.push(format!(
                "miss {} |det J| {} sample {k}: |det J| = {det:.3e}, {what}; q = {}; replay: {}",
                shipped.name,
                CLASSES[c].label,
                joints_text(&q),
                replay(k)
            ));
        }
    }
    Ok(Report {
        name: shipped.name,
        samples: args.samples,
        classes,
        wrong_converged,
        time: start.elapsed(),
        lines,
    })
}

fn print_report(r: &Report) {
    println!("### {}", r.name);
    println!();
    println!(
        "{} samples, {:.1} s ({:.1} µs per pose incl. FK and det J); wrong converged: **{}**",
        r.samples,
        r.time.as_secs_f64(),
        r.time.as_secs_f64() * 1e6 / r.samples as f64,
        r.wrong_converged
    );
    println!();
    println!("| \\|det J\\| | recovered within | criterion | count | recovered | missed | rate | of which unreachable |");
    println!("|---|---:|---|---:|---:|---:|---:|---:|");
    for (class, t) in CLASSES.iter().zip(&r.classes) {
        let rate = t.rate().map_or("—".to_string(), |r| format!("{:.3} %", 100.0 * r));
        println!(
            "| {} | {:e} | {} | {} | {} | {} | {rate} | {} |",
            class.label.replace('|', "\\|"),
            class.tolerance,
            class.hard,
            t.count,
            t.recovered,
            t.missed(),
            t.unreachable
        );
    }
    println!();
    for line in &r.lines {
        println!("    {line}");
    }
    if !r.lines.is_empty() {
        println!();
    }
}

fn main() -> ExitCode {
    let args = match parse_args(std::env::args().skip(1)) {
        Ok(Some(a)) => a,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("sweep: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let seed = args.seed.unwrap_or_else(sampling::clock_seed);
    let selected: Vec<Shipped> =
        shipped().into_iter().filter(|s| args.manipulator.as_deref().is_none_or(|n| n == s.name)).collect();

    println!("## Completeness sweep (`scripts/sweep`)");
    println!();
    println!(
        "seed {seed}; {} samples per manipulator; θ5, θ6 within ±{}°; eps {:e} m, max-iterations 10, complete-search on; search {}",
        args.samples,
        args.wrist_limit_deg,
        args.eps,
        args.search.as_str()
    );
    println!();
    let mut reports = Vec::with_capacity(selected.len());
    for s in &selected {
        match sweep(s, &args, seed) {
            Ok(r) => {
                print_report(&r);
                reports.push(r);
            }
            Err(e) => {
                eprintln!("sweep: {e}");
                return ExitCode::from(2);
            }
        }
    }

    println!("### Summary (seed {seed})");
    println!();
    println!("| manipulator | samples | missed, \\|det J\\| > 1e-3 | rate, (1e-5, 1e-3] | rate, <= 1e-5 | wrong converged | time s |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for r in &reports {
        let rate = |t: &Tally| t.rate().map_or("—".to_string(), |x| format!("{:.3} %", 100.0 * x));
        println!(
            "| {} | {} | {} of {} | {} | {} | {} | {:.1} |",
            r.name,
            r.samples,
            r.classes[0].missed(),
            r.classes[0].count,
            rate(&r.classes[1]),
            rate(&r.classes[2]),
            r.wrong_converged,
            r.time.as_secs_f64()
        );
    }
    println!();
    let failures: Vec<String> = reports.iter().flat_map(Report::failures).collect();
    if failures.is_empty() {
        println!("PASS: every hard criterion met.");
        ExitCode::SUCCESS
    } else {
        println!("FAIL:");
        for f in &failures {
            println!("* {f}");
        }
        ExitCode::from(1)
    }
}
