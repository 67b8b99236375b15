//! Workspace benchmark: the per-pose cost distribution of FK, the tracked-branch path and the
//! full solve over random poses of the whole workspace, for the six manipulators the daemon
//! ships (`config/*.toml`), printed as a markdown table.
//!
//! Why: the daemon's tick has a deadline, so what matters is the time of *one* call on *any*
//! pose — the tail — not a mean over a smooth trajectory (which is what `benches/table.rs`
//! measures). Each call is timed on its own with `std::time::Instant`; nothing is subtracted
//! (the median cost of one `Instant` pair is printed in a footnote).
//!
//! Method, per manipulator: N random joint vectors (default 100 000; env `WORKSPACE_SAMPLES`)
//! from `tests/common/sampling.rs` (the domain of the round-trip tests; θ5, θ6 uniform within
//! ±85°), seed from env `WORKSPACE_SEED` (decimal or 0x-hex) or else from the clock, always
//! printed; each manipulator draws from its own stream of that seed. The solver has the shipped
//! options (eps 1e-5 m, 10 POI iterations, 20 Newton; wrist limits ±90°, no arm limits). After
//! a warm-up over the first poses, every pose runs, interleaved so that load is shared equally:
//!
//! 1. FK `Manipulator::forward` of the joints (its result is the target pose);
//! 2. the full solve `Solver::solve(.., PositionOrientationIteration, ..)` (all branches), by
//!    the elimination search (the default), then by the grid search it replaced
//!    (`FullSearch::Grid`) on the same pose: the side-by-side comparison in one run;
//! 3. untimed: the branch of the converged solution nearest the generating joints (else the
//!    solver's first branch), and whether some converged solution matches the generating
//!    joints within 1e-6 (angles modulo 2π);
//! 4. the tracked-branch path `Solver::solve_branch` of that branch: what a tick calls;
//! 5. the same full solve as a resumable job (`Solver::begin`, then `Solver::resume` one unit
//!    at a time), timing each unit: per pose the longest unit. That is the granularity of the
//!    daemon's tick budget (a tick stops between units), so its tail bounds the overshoot.
//!
//! Per case: median, p99, p99.9 and max (µs) and the share of poses above 10 / 50 / 100 µs;
//! for the full solve the completeness indicator: poses with |det J| > 1e-3 at the generating
//! joints where no converged solution matched them (and, beside it, those not matched even
//! within 1e-3: at eps 1e-5 m a correct solution can lie farther than 1e-6 from the generating
//! joints). All per-pose results go into vectors allocated before the loop; percentiles are
//! nearest-rank on the sorted vectors.
//!
//! On a shared machine a call during which the thread is preempted contains another task's
//! time slice (milliseconds). A second table repeats the statistics without those calls: the
//! thread's run-queue wait (`/proc/thread-self/schedstat`, read outside the timed span) grew
//! across the call. The first table, all calls, is the one that counts for a deadline; the
//! second tells the code's cost from the machine's load. Steal time of the hypervisor is not
//! visible to either.
//!
//! Run (pinning to one core keeps the scheduler from moving the process mid-call; the header
//! says whether the run was pinned):
//!
//! ```sh
//! taskset -c 0 cargo bench -p kinematics --bench workspace
//! WORKSPACE_SAMPLES=20000 WORKSPACE_SEED=42 taskset -c 0 cargo bench -p kinematics --bench workspace
//! ```

#[path = "../tests/common/sampling.rs"]
mod sampling;

use std::hint::black_box;
use std::time::Instant;

use kinematics::{jacobian_det, FullSearch, Joints, Method, Solutions, SolveJob};
use sampling::{sample_joints, shipped, shipped_solver, stream, within, SHIPPED_EPS};

const DEFAULT_SAMPLES: usize = 100_000;
const WRIST_LIMIT_DEG: f64 = 85.0;
/// Poses run through every case untimed before the measurement.
const WARM_UP: usize = 2_000;
/// A converged solution this close (rad or m, per joint) to the generating joints recovers them.
const MATCH: f64 = 1e-6;
/// A looser match, printed beside [`MATCH`]: at eps = 1e-5 m a correct solution may lie more
/// than 1e-6 from the generating joints, so "missed at 1e-6 but found at 1e-3" is precision,
/// "missed at 1e-3" is a lost branch.
const LOOSE_MATCH: f64 = 1e-3;
/// Poses with |det J| above this must be recovered.
const DET_REGULAR: f64 = 1e-3;
/// Thresholds of the "share above" columns, µs.
const THRESHOLDS_US: [u64; 3] = [10, 50, 100];
const POI: Method = Method::PositionOrientationIteration;

fn main() {
    if let Err(e) = run() {
        eprintln!("workspace bench: {e}");
        std::process::exit(2);
    }
}

/// Nearest-rank statistics of one case, in nanoseconds.
#[derive(Debug)]
struct Stats {
    median: u64,
    p99: u64,
    p999: u64,
    max: u64,
    /// Percent of poses above each of [`THRESHOLDS_US`].
    above: [f64; 3],
}

impl Stats {
    /// Sorts `ns` in place.
    fn of(ns: &mut [u64]) -> Self {
        ns.sort_unstable();
        let rank = |p: f64| {
            let k = (p * ns.len() as f64).ceil() as usize;
            ns[k.clamp(1, ns.len()) - 1]
        };
        let share = |us: u64| {
            let first_above = ns.partition_point(|&t| t <= us * 1000);
            100.0 * (ns.len() - first_above) as f64 / ns.len() as f64
        };
        Self {
            median: rank(0.5),
            p99: rank(0.99),
            p999: rank(0.999),
            max: ns[ns.len() - 1],
            above: THRESHOLDS_US.map(share),
        }
    }

    fn row(&self, name: &str, case: &str, check: &str) -> String {
        let us = |ns: u64| format!("{:.2}", ns as f64 / 1000.0);
        format!(
            "| {name} | {case} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {check} |",
            us(self.median),
            us(self.p99),
            us(self.p999),
            us(self.max),
            self.above[0],
            self.above[1],
            self.above[2],
        )
    }
}

fn samples_from_env() -> Result<usize, String> {
    match std::env::var("WORKSPACE_SAMPLES") {
        Err(std::env::VarError::NotPresent) => Ok(DEFAULT_SAMPLES),
        Err(std::env::VarError::NotUnicode(v)) => Err(format!("WORKSPACE_SAMPLES={v:?} is not UTF-8")),
        Ok(v) => match v.trim().replace('_', "").parse::<usize>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(format!("WORKSPACE_SAMPLES={v:?} is not a positive integer")),
        },
    }
}

/// One line of `/proc` or `/sys`, or "?".
fn read_trimmed(path: &str) -> String {
    std::fs::read_to_string(path).map(|s| s.trim().to_string()).unwrap_or_else(|_| "?".into())
}

/// Number of CPUs in a Linux CPU list such as "0-1,4".
fn cpu_list_len(list: &str) -> Option<usize> {
    let mut n = 0;
    for part in list.split(',').filter(|p| !p.is_empty()) {
        n += match part.split_once('-') {
            Some((a, b)) => b.trim().parse::<usize>().ok()?.checked_sub(a.trim().parse::<usize>().ok()?)? + 1,
            None => part.trim().parse::<usize>().map(|_| 1).ok()?,
        };
    }
    Some(n)
}

fn machine_header() -> Vec<String> {
    let nproc =
        std::thread::available_parallelism().map(|n| n.get().to_string()).unwrap_or_else(|_| "?".into());
    let allowed = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:").map(|v| v.trim().to_string()))
        })
        .unwrap_or_else(|| "?".into());
    let online = read_trimmed("/sys/devices/system/cpu/online");
    let pinned = match (cpu_list_len(&allowed), cpu_list_len(&online)) {
        (Some(a), Some(o)) if a < o => format!("yes (CPUs {allowed} of {online})"),
        (Some(_), Some(_)) => "no: run under `taskset -c 0` to pin to one core".to_string(),
        _ => "unknown".to_string(),
    };
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines().find_map(|l| {
                l.split_once(':').filter(|(k, _)| k.trim() == "model name").map(|(_, v)| v.trim().to_string())
            })
        })
        .unwrap_or_else(|| "?".into());
    vec![
        format!(
            "* machine: `nproc` {nproc}, CPUs online {online}, CPU {cpu}, kernel {}",
            read_trimmed("/proc/sys/kernel/osrelease")
        ),
        format!("* pinned: {pinned}; load average at start {}", read_trimmed("/proc/loadavg")),
    ]
}

/// This thread's (involuntary, voluntary) context switches so far, from
/// `/proc/thread-self/status`; (0, 0) where that is not readable.
fn context_switches() -> (u64, u64) {
    let status = std::fs::read_to_string("/proc/thread-self/status").unwrap_or_default();
    let field = |key: &str| {
        status.lines().find_map(|l| l.strip_prefix(key)).and_then(|v| v.trim().parse().ok()).unwrap_or(0)
    };
    (field("nonvoluntary_ctxt_switches:"), field("voluntary_ctxt_switches:"))
}

/// Run-queue wait of this thread, from `/proc/thread-self/schedstat` (its second field, ns):
/// if it grew across a call, the thread was preempted during the call (it was runnable but
/// another task ran). Read with `pread` on a file kept open (≈ 1 µs, outside the timed span).
#[derive(Debug)]
struct RunQueueWait {
    file: Option<std::fs::File>,
    buf: [u8; 128],
}

impl RunQueueWait {
    fn open() -> Self {
        let file = std::fs::File::open("/proc/thread-self/schedstat").ok();
        let mut probe = Self { file, buf: [0; 128] };
        if probe.read().is_none() {
            probe.file = None;
        }
        probe
    }

    fn available(&self) -> bool {
        self.file.is_some()
    }

    /// The wait so far (ns); `None` without schedstat.
    fn read(&mut self) -> Option<u64> {
        use std::os::unix::fs::FileExt;
        let n = self.file.as_ref()?.read_at(&mut self.buf, 0).ok()?;
        let text = std::str::from_utf8(&self.buf[..n]).ok()?;
        text.split_whitespace().nth(1)?.parse().ok()
    }
}

/// Median cost of timing nothing: `Instant::now()` then `elapsed()`, ns.
fn instant_overhead(ns: &mut Vec<u64>, n: usize) -> u64 {
    ns.clear();
    for _ in 0..n {
        let t = Instant::now();
        black_box(());
        ns.push(t.elapsed().as_nanos() as u64);
    }
    Stats::of(ns).median
}

fn run() -> Result<(), String> {
    let n = samples_from_env()?;
    let seed = sampling::seed_from_env_or_clock("WORKSPACE_SEED")?;
    let wrist_limit = WRIST_LIMIT_DEG.to_radians();
    let manipulators = shipped();

    // Everything the loop writes, allocated up front.
    let mut joints: Vec<Joints> = Vec::with_capacity(n);
    let mut fk_ns: Vec<u64> = Vec::with_capacity(n);
    let mut branch_ns: Vec<u64> = Vec::with_capacity(n);
    let mut full_ns: Vec<u64> = Vec::with_capacity(n);
    let mut grid_ns: Vec<u64> = Vec::with_capacity(n);
    let mut grid_clean: Vec<u64> = Vec::with_capacity(n);
    let mut grid_out = Solutions::default();
    let mut unit_ns: Vec<u64> = Vec::with_capacity(n);
    let mut job = SolveJob::default();
    // The same, only the calls during which the thread was not preempted.
    let mut fk_clean: Vec<u64> = Vec::with_capacity(n);
    let mut branch_clean: Vec<u64> = Vec::with_capacity(n);
    let mut full_clean: Vec<u64> = Vec::with_capacity(n);
    let mut wait = RunQueueWait::open();
    let mut clean_rows: Vec<String> = Vec::with_capacity(3 * manipulators.len());
    let mut out = Solutions::default();
    let mut rows: Vec<String> = Vec::with_capacity(3 * manipulators.len());
    let mut notes: Vec<String> = Vec::with_capacity(manipulators.len());
    let overhead = instant_overhead(&mut fk_ns, n.min(100_000));

    println!("## Workspace benchmark (`cargo bench -p kinematics --bench workspace`)");
    println!();
    println!(
        "* seed {seed} (replay: `WORKSPACE_SEED={seed} WORKSPACE_SAMPLES={n} taskset -c 0 cargo bench -p kinematics --bench workspace`)"
    );
    println!(
        "* N = {n} random poses per manipulator (FK of random joints, θ5, θ6 within ±{WRIST_LIMIT_DEG}°), warm-up {} poses",
        WARM_UP.min(n)
    );
    println!("* solver: eps {SHIPPED_EPS} m, max-iterations 10, complete-search on (the shipped configs)");
    for line in machine_header() {
        println!("{line}");
    }
    let started = Instant::now();

    for shipped in &manipulators {
        let m = shipped.manipulator;
        let solver = shipped_solver(m, SHIPPED_EPS)?;
        let grid = solver.with_search(FullSearch::Grid);
        let first_branch = solver.branches()[0];
        let mut rng = stream(seed, shipped.name);
        joints.clear();
        joints.extend((0..n).map(|_| sample_joints(&mut rng, shipped.kind, wrist_limit)));

        for q in joints.iter().take(WARM_UP) {
            let pose = m.forward(q);
            solver.solve(&pose, POI, &mut out);
            grid.solve(&pose, POI, &mut grid_out);
            let branch = out.nearest_converged(solver.manipulator(), q).map_or(first_branch, |s| s.branch);
            black_box(solver.solve_branch(&pose, POI, branch));
        }

        for v in [
            &mut fk_ns,
            &mut branch_ns,
            &mut full_ns,
            &mut grid_ns,
            &mut grid_clean,
            &mut unit_ns,
            &mut fk_clean,
            &mut branch_clean,
            &mut full_clean,
        ] {
            v.clear();
        }
        let (mut missed, mut missed_loose, mut branch_failed) = (0usize, 0usize, 0usize);
        let (mut grid_missed, mut grid_missed_loose) = (0usize, 0usize);
        let switches_before = context_switches();
        let start = Instant::now();
        for (index, q) in joints.iter().enumerate() {
            let w = wait.read();
            let t = Instant::now();
            let pose = black_box(m.forward(black_box(q)));
            let ns = t.elapsed().as_nanos() as u64;
            let w2 = wait.read();
            fk_ns.push(ns);
            if w == w2 {
                fk_clean.push(ns);
            }

            // The elimination and the grid search on the same pose, timed the same way, in
            // alternating order (the call right after FK finds other caches than the next).
            for turn in 0..2 {
                let elimination = (turn == 0) == (index % 2 == 0);
                let (s, o) = if elimination { (&solver, &mut out) } else { (&grid, &mut grid_out) };
                let wa = wait.read();
                let t = Instant::now();
                s.solve(black_box(&pose), POI, o);
                black_box(&*o);
                let ns = t.elapsed().as_nanos() as u64;
                let wb = wait.read();
                let (all, clean) = if elimination {
                    (&mut full_ns, &mut full_clean)
                } else {
                    (&mut grid_ns, &mut grid_clean)
                };
                all.push(ns);
                if wa == wb {
                    clean.push(ns);
                }
            }

            let nearest = out.nearest_converged(solver.manipulator(), q);
            let branch = nearest.map_or(first_branch, |s| s.branch);
            let regular = jacobian_det(&m, q).abs() > DET_REGULAR;
            let found = |o: &Solutions, tolerance| {
                o.iter().any(|s| s.converged() && within(&m, &s.joints, q, tolerance))
            };
            if regular && !found(&out, MATCH) {
                missed += 1;
                missed_loose += usize::from(!found(&out, LOOSE_MATCH));
            }
            if regular && !found(&grid_out, MATCH) {
                grid_missed += 1;
                grid_missed_loose += usize::from(!found(&grid_out, LOOSE_MATCH));
            }

            let w4 = wait.read();
            let t = Instant::now();
            let tracked = black_box(solver.solve_branch(black_box(&pose), POI, branch));
            let ns = t.elapsed().as_nanos() as u64;
            let w5 = wait.read();
            branch_ns.push(ns);
            if w4 == w5 {
                branch_clean.push(ns);
            }
            branch_failed += usize::from(!tracked.converged());

            solver.begin(&mut job, &pose);
            let mut longest = 0;
            loop {
                let mut once = true;
                let t = Instant::now();
                let done = solver.resume(&mut job, || std::mem::take(&mut once));
                longest = longest.max(t.elapsed().as_nanos() as u64);
                if done {
                    break;
                }
            }
            unit_ns.push(longest);
        }
        let elapsed = start.elapsed();
        let switches_after = context_switches();
        notes.push(format!(
            "* {}: timed loop {:.1} s, {} involuntary and {} voluntary context switches in it",
            shipped.name,
            elapsed.as_secs_f64(),
            switches_after.0 - switches_before.0,
            switches_after.1 - switches_before.1
        ));
        // Counted after the loop, not in it.
        let regular = joints.iter().filter(|q| jacobian_det(&m, q).abs() > DET_REGULAR).count();

        let name = shipped.name;
        let fk_case = "FK `forward`";
        let branch_case = "tracked branch `solve_branch`";
        let full_case = "full solve `solve`";
        let grid_case = "full solve, grid search (before)";
        rows.push(Stats::of(&mut fk_ns).row(name, fk_case, "—"));
        rows.push(Stats::of(&mut branch_ns).row(
            name,
            branch_case,
            &format!("not converged: {branch_failed}"),
        ));
        rows.push(Stats::of(&mut full_ns).row(
            name,
            full_case,
            &format!(
                "**{missed}** of {regular} not recovered within {MATCH:e} ({missed_loose} not within {LOOSE_MATCH:e})"
            ),
        ));
        let (full_median, grid_median) = (Stats::of(&mut full_ns).median, Stats::of(&mut grid_ns).median);
        rows.push(Stats::of(&mut grid_ns).row(
            name,
            grid_case,
            &format!(
                "**{grid_missed}** of {regular} not recovered within {MATCH:e} ({grid_missed_loose} not within {LOOSE_MATCH:e}); median {:.1}× the elimination's",
                grid_median as f64 / full_median.max(1) as f64
            ),
        ));
        rows.push(Stats::of(&mut unit_ns).row(name, "longest unit of `resume`", "—"));
        if wait.available() {
            for (case, clean) in [
                (fk_case, &mut fk_clean),
                (branch_case, &mut branch_clean),
                (full_case, &mut full_clean),
                (grid_case, &mut grid_clean),
            ] {
                let preempted = n - clean.len();
                let check = format!("{preempted} of {n} preempted, left out");
                clean_rows.push(if clean.is_empty() {
                    format!("| {name} | {case} | — | — | — | — | — | — | — | {check} |")
                } else {
                    Stats::of(clean).row(name, case, &check)
                });
            }
        }
        eprintln!("workspace bench: {name} done in {:.1} s", elapsed.as_secs_f64());
    }

    println!("* run time {:.1} s (timed loops, warm-up and checks)", started.elapsed().as_secs_f64());
    println!();
    println!(
        "| manipulator | case | median µs | p99 µs | p99.9 µs | max µs | % > 10 µs | % > 50 µs | % > 100 µs | check |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---|");
    for row in &rows {
        println!("{row}");
    }
    println!();
    if wait.available() {
        println!("The same calls without those during which the thread was preempted (its run-queue wait in `/proc/thread-self/schedstat` grew across the call): what the code costs when it has the core.");
        println!();
        println!("| manipulator | case | median µs | p99 µs | p99.9 µs | max µs | % > 10 µs | % > 50 µs | % > 100 µs | check |");
        println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---|");
        for row in &clean_rows {
            println!("{row}");
        }
    } else {
        println!("(`/proc/thread-self/schedstat` is not readable: preempted calls cannot be told apart.)");
    }
    println!();
    println!(
        "Timer: one `Instant::now()` + `elapsed()` pair with nothing between costs {:.2} µs (median of {} pairs); it is included in every time above, not subtracted.",
        overhead as f64 / 1000.0,
        n.min(100_000)
    );
    println!(
        "Load during the timed loops (each involuntary context switch can put another task's time slice into one call):"
    );
    println!();
    for note in &notes {
        println!("{note}");
    }
    println!();
    println!(
        "Check, full solve: poses with |det J| > {DET_REGULAR:e} at the generating joints where no converged solution matched them within {MATCH:e} (rad or m per joint; completeness, 0 expected), of the poses with |det J| > {DET_REGULAR:e}. At the shipped eps = {SHIPPED_EPS:e} m a correct solution may lie farther than {MATCH:e} from the generating joints, so that count mixes precision with loss; the count not within {LOOSE_MATCH:e} (in parentheses) is lost branches. `scripts/sweep` checks completeness at eps 1e-10. Tracked branch: calls that did not converge (the branch is the full solve's converged solution nearest the generating joints, else branch 0)."
    );
    Ok(())
}
