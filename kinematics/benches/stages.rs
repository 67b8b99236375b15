//! Stage benchmark: where a full solve's time goes, by unit of work, for every full search
//! (`FullSearch::ALL`: the elimination with each root finder, and the grid search), on the
//! same random poses in one run, printed as a markdown table. The solver's module table
//! (`kinematics/src/solver/mod.rs`) quotes it.
//!
//! Method, per manipulator that searches (cylindrical I, spherical, both articulated arms): N
//! random poses (env `STAGES_SAMPLES`, default 20 000; the sampling of `benches/workspace.rs`,
//! θ5, θ6 within ±85°, seed from env `STAGES_SEED` or the clock, printed), the shipped solver
//! options. Per pose and search, interleaved: the full solve as a resumable job, one unit per
//! `Solver::resume` call, each unit timed on its own with `Instant` and filed under the kind
//! `SolveJob::next_unit` named before it ran. Per kind: units per pose, the median and mean
//! time of a unit (the median is what the code costs on a loaded machine: a preempted unit
//! carries another task's time slice into the mean) and their product per pose; then the whole
//! job per pose (mean, median, p99; the sum of its units, so it includes one `Instant` pair per
//! unit, printed in the footnote).
//!
//! Run: `taskset -c 0 cargo bench -p kinematics --bench stages`.

#[path = "../tests/common/sampling.rs"]
mod sampling;

use std::hint::black_box;
use std::time::Instant;

use kinematics::{ArmKind, FullSearch, SolveJob, Unit};
use sampling::{sample_joints, shipped, shipped_solver, stream, SHIPPED_EPS};

const DEFAULT_SAMPLES: usize = 20_000;
const WRIST_LIMIT_DEG: f64 = 85.0;
const WARM_UP: usize = 500;

fn main() {
    if let Err(e) = run() {
        eprintln!("stages bench: {e}");
        std::process::exit(2);
    }
}

fn samples_from_env() -> Result<usize, String> {
    match std::env::var("STAGES_SAMPLES") {
        Err(_) => Ok(DEFAULT_SAMPLES),
        Ok(v) => match v.trim().replace('_', "").parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(format!("STAGES_SAMPLES={v:?} is not a positive integer")),
        },
    }
}

/// Per unit kind: every unit's time, ns.
#[derive(Debug, Default, Clone)]
struct Tally {
    ns: Vec<u64>,
}

impl Tally {
    /// (median, mean) of the units, ns.
    fn median_mean(&mut self) -> (f64, f64) {
        self.ns.sort_unstable();
        let n = self.ns.len().max(1);
        (self.ns[self.ns.len() / 2] as f64, self.ns.iter().sum::<u64>() as f64 / n as f64)
    }
}

fn run() -> Result<(), String> {
    let n = samples_from_env()?;
    let seed = sampling::seed_from_env_or_clock("STAGES_SEED")?;
    let wrist_limit = WRIST_LIMIT_DEG.to_radians();
    println!("## Stage benchmark (`cargo bench -p kinematics --bench stages`)");
    println!();
    println!(
        "* seed {seed} (replay: `STAGES_SEED={seed} STAGES_SAMPLES={n} taskset -c 0 cargo bench -p kinematics --bench stages`)"
    );
    println!(
        "* N = {n} random poses per manipulator (θ5, θ6 within ±{WRIST_LIMIT_DEG}°), eps {SHIPPED_EPS} m"
    );
    println!(
        "* load average at start {}",
        std::fs::read_to_string("/proc/loadavg").map(|s| s.trim().to_string()).unwrap_or_else(|_| "?".into())
    );
    println!();
    println!("| manipulator | search | unit | units per pose | µs per unit, median | mean | µs per pose (units × median) |");
    println!("|---|---|---|---:|---:|---:|---:|");
    let mut summary = Vec::new();
    let mut job = SolveJob::default();
    let mut per_pose: Vec<Vec<u64>> = FullSearch::ALL.iter().map(|_| Vec::with_capacity(n)).collect();
    for shipped in shipped() {
        if matches!(shipped.kind, ArmKind::Cartesian | ArmKind::CylindricalII) {
            continue;
        }
        let m = shipped.manipulator;
        let base = shipped_solver(m, SHIPPED_EPS)?;
        let solvers: Vec<_> = FullSearch::ALL.iter().map(|&s| base.with_search(s)).collect();
        let mut rng = stream(seed, shipped.name);
        let poses: Vec<_> =
            (0..n).map(|_| m.forward(&sample_joints(&mut rng, shipped.kind, wrist_limit))).collect();
        let mut tallies: Vec<Vec<Tally>> = (0..solvers.len())
            .map(|_| (0..Unit::ALL.len()).map(|_| Tally { ns: Vec::with_capacity(4 * n) }).collect())
            .collect();
        for v in &mut per_pose {
            v.clear();
        }
        for (i, pose) in poses.iter().enumerate() {
            // The order rotated pose by pose: the first search on a pose finds colder caches.
            for k in (0..solvers.len()).map(|j| (j + i) % solvers.len()) {
                let solver = &solvers[k];
                solver.begin(&mut job, pose);
                let mut total = 0;
                loop {
                    let unit = job.next_unit();
                    let mut once = true;
                    let t = Instant::now();
                    let done = solver.resume(&mut job, || std::mem::take(&mut once));
                    let ns = t.elapsed().as_nanos() as u64;
                    black_box(job.solutions());
                    if i >= WARM_UP {
                        if let Some(slot) = Unit::ALL.iter().position(|&u| u == unit) {
                            tallies[k][slot].ns.push(ns);
                        }
                    }
                    total += ns;
                    if done {
                        break;
                    }
                }
                if i >= WARM_UP {
                    per_pose[k].push(total);
                }
            }
        }
        let timed = (n - WARM_UP.min(n)).max(1) as f64;
        for (k, search) in FullSearch::ALL.iter().enumerate() {
            for (slot, unit) in Unit::ALL.iter().enumerate() {
                let t = &mut tallies[k][slot];
                if t.ns.is_empty() {
                    continue;
                }
                let per_pose = t.ns.len() as f64 / timed;
                let (median, mean) = t.median_mean();
                println!(
                    "| {} | {} | {} | {:.2} | {:.3} | {:.3} | {:.3} |",
                    shipped.name,
                    search.as_str(),
                    unit.as_str(),
                    per_pose,
                    median / 1000.0,
                    mean / 1000.0,
                    per_pose * median / 1000.0
                );
            }
            let v = &mut per_pose[k];
            v.sort_unstable();
            let rank =
                |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1] as f64 / 1000.0;
            let mean = v.iter().sum::<u64>() as f64 / v.len().max(1) as f64 / 1000.0;
            summary.push(format!(
                "| {} | {} | {mean:.2} | {:.2} | {:.2} | {:.2} |",
                shipped.name,
                search.as_str(),
                rank(0.5),
                rank(0.99),
                v.last().copied().unwrap_or(0) as f64 / 1000.0
            ));
        }
        eprintln!("stages bench: {} done", shipped.name);
    }
    println!();
    println!("Whole job per pose (sum of its units), µs:");
    println!();
    println!("| manipulator | search | mean | median | p99 | max |");
    println!("|---|---|---:|---:|---:|---:|");
    for row in &summary {
        println!("{row}");
    }
    println!();
    println!(
        "Each unit's time includes one `Instant::now()` + `elapsed()` pair (≈ 0.03 µs) and the `resume` call around it."
    );
    Ok(())
}
