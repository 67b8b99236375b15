//! The `soak` report: the other patterns' report, the soak's own section (trajectory, daemon
//! processes, memory, status extras) and the criteria, as JSON and as text.

use std::fmt::Write as _;

use serde::Serialize;

use super::criteria::{criteria, Criterion};
use super::rss::RssReport;
use super::status_totals::StatusExtras;
use super::{SoakOutcome, SoakPlan};
use crate::report::Report;

/// The soak's own section of the report.
#[derive(Debug, Clone, Serialize)]
pub struct SoakSection {
    /// The trajectory file.
    pub trajectory: String,
    /// Its length, s.
    pub trajectory_duration_s: f64,
    /// Times it was replayed (the run's duration / its length).
    pub loops: f64,
    /// Setpoints a daemon at `rate_hz` sends in `duration_s`.
    pub expected_setpoints: u64,
    /// Where the daemon pid comes from: `iceoryx2` (the setpoint publisher's node) or
    /// `--daemon-pid`.
    pub pid_source: &'static str,
    /// Distinct daemon pids seen on the setpoint publisher, in order.
    pub daemon_pids: Vec<i32>,
    /// The daemon's memory (`null`: never readable).
    pub rss: Option<RssReport>,
    /// `LoopStatus` extras (the totals are in `loop_status`).
    pub loop_status: StatusExtras,
}

/// The `soak` report: the other patterns' report, the soak section and the criteria.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Everything the other patterns report (`loop_status` summed over daemon processes).
    #[serde(flatten)]
    pub run: Report,
    /// Soak-only measurements.
    pub soak: SoakSection,
    /// The criteria given on the command line, in a fixed order.
    pub criteria: Vec<Criterion>,
    /// Every criterion passed (also `true` when none was given).
    pub passed: bool,
}

fn value(name: &str, v: f64) -> String {
    if name == "max-fk-error" {
        format!("{v:.2e} m")
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

impl SoakReport {
    /// Builds the report from the run's pieces.
    pub fn new(mut run: Report, plan: &SoakPlan, outcome: &SoakOutcome) -> Self {
        run.loop_status = outcome.status.loop_status_report();
        let criteria = criteria(&plan.args, &run.check, &outcome.status, &outcome.rss);
        let passed = criteria.iter().all(|c| c.pass);
        let pid_source = if plan.args.daemon_pid.is_some() { "--daemon-pid" } else { "iceoryx2" };
        let soak = SoakSection {
            trajectory: plan.args.trajectory.display().to_string(),
            trajectory_duration_s: plan.trajectory_duration_s,
            loops: if plan.trajectory_duration_s > 0.0 {
                run.duration_s / plan.trajectory_duration_s
            } else {
                0.0
            },
            expected_setpoints: (run.duration_s * run.rate_hz).round() as u64,
            pid_source,
            daemon_pids: outcome.pids.clone(),
            rss: outcome.rss.report(),
            loop_status: outcome.status.report(),
        };
        Self { run, soak, criteria, passed }
    }

    /// The human-readable report.
    pub fn to_text(&self) -> String {
        let mut s = self.run.to_text();
        let k = &self.soak;
        let _ = writeln!(
            s,
            "  soak        trajectory {} ({:.1} s) replayed {:.2} times; expected setpoints={}",
            k.trajectory, k.trajectory_duration_s, k.loops, k.expected_setpoints
        );
        let ls = &k.loop_status;
        let _ = writeln!(
            s,
            "  processes   daemon pids {:?} (from {}); status messages={} from {} process(es); wake max={:.0} µs \
             tick max={:.0} µs log records lost={}",
            k.daemon_pids,
            k.pid_source,
            ls.messages,
            ls.daemons,
            ls.wake_lateness_max_us,
            ls.tick_duration_max_us,
            ls.log_records_lost
        );
        match &k.rss {
            Some(r) => {
                let _ = writeln!(
                    s,
                    "  daemon rss  start={} kB end={} kB max={} kB growth={:+} kB (warm-up {} s)",
                    r.start_kb, r.end_kb, r.max_kb, r.growth_kb, r.warmup_s
                );
                for p in &r.processes {
                    let _ = writeln!(
                        s,
                        "    pid {:<8} start={} kB baseline={} kB ({}) end={} kB max={} kB growth={:+} kB",
                        p.pid,
                        p.start_kb,
                        p.baseline_kb,
                        if p.warmed_up {
                            "after the warm-up"
                        } else {
                            "first sample: seen for less than the warm-up"
                        },
                        p.end_kb,
                        p.max_kb,
                        p.growth_kb()
                    );
                }
            }
            None => {
                let _ = writeln!(s, "  daemon rss  - (no readable daemon pid; give --daemon-pid)");
            }
        }
        if self.criteria.is_empty() {
            let _ = writeln!(s, "  criteria    none given (--max-lost, --max-fk-error, ...)");
        }
        for c in &self.criteria {
            let _ = writeln!(
                s,
                "  {}  {} {} {}: measured {}",
                if c.pass { "PASS" } else { "FAIL" },
                c.name,
                c.relation(),
                value(c.name, c.limit),
                c.measured.map_or_else(|| "nothing".to_owned(), |m| value(c.name, m)),
            );
        }
        let _ = writeln!(s, "  result      {}", if self.passed { "PASS" } else { "FAIL" });
        s
    }
}
