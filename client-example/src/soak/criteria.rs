//! The soak's pass/fail criteria (`--max-lost`, `--max-fk-error`, ...): each compares one
//! measured value with its limit; nothing measured fails.

use serde::Serialize;

use super::rss::RssTrack;
use super::status_totals::StatusTotals;
use crate::cli::SoakArgs;

/// One pass/fail criterion from the command line.
#[derive(Debug, Clone, Serialize)]
pub struct Criterion {
    /// The option, without `--` (`max-lost`, ...).
    pub name: &'static str,
    /// The value given.
    pub limit: f64,
    /// What was measured (`null`: nothing to measure, which fails).
    pub measured: Option<f64>,
    /// Whether it holds.
    pub pass: bool,
}

impl Criterion {
    fn at_most(name: &'static str, limit: f64, measured: Option<f64>) -> Self {
        Self { name, limit, measured, pass: measured.is_some_and(|m| m <= limit) }
    }

    fn at_least(name: &'static str, limit: f64, measured: Option<f64>) -> Self {
        Self { name, limit, measured, pass: measured.is_some_and(|m| m >= limit) }
    }

    /// `<=` or `>=`.
    pub(super) fn relation(&self) -> &'static str {
        if self.name.starts_with("min-") {
            ">="
        } else {
            "<="
        }
    }
}

/// Evaluates every criterion given in `args`.
pub fn criteria(
    args: &SoakArgs,
    check: &crate::report::CheckReport,
    status: &StatusTotals,
    rss: &RssTrack,
) -> Vec<Criterion> {
    let count = |v: u64| Some(v as f64);
    let mut out = Vec::new();
    if let Some(n) = args.max_lost {
        out.push(Criterion::at_most("max-lost", n as f64, count(check.setpoints.lost)));
    }
    if let Some(m) = args.max_fk_error {
        out.push(Criterion::at_most("max-fk-error", m, check.fk.max_m));
    }
    if let Some(n) = args.max_step_violations {
        out.push(Criterion::at_most("max-step-violations", n as f64, count(check.joint_steps.violations)));
    }
    if let Some(n) = args.max_misses {
        out.push(Criterion::at_most("max-misses", n as f64, status.deadline_misses().map(|m| m as f64)));
    }
    if let Some(n) = args.max_rss_growth_kb {
        out.push(Criterion::at_most("max-rss-growth-kb", n as f64, rss.max_growth_kb().map(|g| g as f64)));
    }
    if let Some(n) = args.min_setpoints {
        out.push(Criterion::at_least("min-setpoints", n as f64, count(check.setpoints.received)));
    }
    if let Some(n) = args.max_restarts {
        out.push(Criterion::at_most("max-restarts", n as f64, count(check.setpoints.daemon_restarts)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn criteria_compare_the_measured_values_and_fail_when_nothing_was_measured() {
        assert!(Criterion::at_most("max-lost", 0.0, Some(0.0)).pass);
        assert!(!Criterion::at_most("max-lost", 0.0, Some(1.0)).pass);
        assert!(!Criterion::at_most("max-fk-error", 1e-4, None).pass);
        assert!(Criterion::at_least("min-setpoints", 10.0, Some(10.0)).pass);
        assert!(!Criterion::at_least("min-setpoints", 10.0, Some(9.0)).pass);
        assert_eq!(Criterion::at_least("min-setpoints", 1.0, None).relation(), ">=");
    }
}
