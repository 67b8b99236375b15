//! The daemon's resident memory over a soak: `VmRSS` from `/proc/PID/status`, per daemon
//! process (a restarted daemon has its own baseline, taken after a warm-up).

use serde::Serialize;

use super::MAX_PROCESSES;

/// `VmRSS` of `pid`, kB (`None`: no such process, a zombie, or `/proc` unreadable).
pub fn vm_rss_kb(pid: i32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    parse_vm_rss_kb(&status)
}

/// The `VmRSS:` line of a `/proc/PID/status` text, kB.
pub fn parse_vm_rss_kb(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line["VmRSS:".len()..].trim().trim_end_matches("kB").trim().parse().ok()
}

/// The resident memory of one daemon process over the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RssProcess {
    /// The pid.
    pub pid: i32,
    /// First sample, kB.
    pub start_kb: u64,
    /// The first sample at least the warm-up after the first (the first sample if the run
    /// ended before), kB: what growth is measured from.
    pub baseline_kb: u64,
    /// Last sample, kB.
    pub end_kb: u64,
    /// Largest sample, kB.
    pub max_kb: u64,
    /// Samples taken.
    pub samples: u64,
    /// Whether the baseline was taken after the warm-up (else it is the first sample).
    pub warmed_up: bool,
    #[serde(skip)]
    first_ns: u64,
}

impl RssProcess {
    /// Last sample − baseline, kB (negative: it shrank).
    pub fn growth_kb(&self) -> i64 {
        self.end_kb as i64 - self.baseline_kb as i64
    }
}

/// RSS samples, per daemon process in the order they appeared.
#[derive(Debug, Clone, Default)]
pub struct RssTrack {
    warmup_ns: u64,
    processes: Vec<RssProcess>,
    dropped_processes: u64,
    failed_reads: u64,
}

impl RssTrack {
    /// A track whose baselines are taken `warmup_ns` after each process's first sample.
    pub fn new(warmup_ns: u64) -> Self {
        Self { warmup_ns, ..Self::default() }
    }

    /// Records a sample of `pid` taken at `now_ns` (`kb: None`: it could not be read).
    pub fn record(&mut self, pid: i32, kb: Option<u64>, now_ns: u64) {
        let Some(kb) = kb else {
            self.failed_reads += 1;
            return;
        };
        let full = self.processes.len() >= MAX_PROCESSES;
        let warmup_ns = self.warmup_ns;
        match self.processes.last_mut() {
            Some(p) if p.pid == pid => {
                p.end_kb = kb;
                p.max_kb = p.max_kb.max(kb);
                p.samples += 1;
                if !p.warmed_up && now_ns.saturating_sub(p.first_ns) >= warmup_ns {
                    p.baseline_kb = kb;
                    p.warmed_up = true;
                }
            }
            _ if full => self.dropped_processes += 1,
            _ => self.processes.push(RssProcess {
                pid,
                start_kb: kb,
                baseline_kb: kb,
                end_kb: kb,
                max_kb: kb,
                samples: 1,
                first_ns: now_ns,
                warmed_up: warmup_ns == 0,
            }),
        }
    }

    /// The newest sample, kB.
    pub fn latest_kb(&self) -> Option<u64> {
        self.processes.last().map(|p| p.end_kb)
    }

    /// The largest growth of any one process that outlived its warm-up, kB; if none did (a
    /// run shorter than the warm-up), the largest growth from the first samples.
    pub fn max_growth_kb(&self) -> Option<i64> {
        let warm = self.processes.iter().filter(|p| p.warmed_up).map(RssProcess::growth_kb).max();
        warm.or_else(|| self.processes.iter().map(RssProcess::growth_kb).max())
    }

    /// The report section (`None` if no sample was ever read).
    pub fn report(&self) -> Option<RssReport> {
        let first = self.processes.first()?;
        let last = self.processes.last()?;
        Some(RssReport {
            pid_start: first.pid,
            pid_end: last.pid,
            start_kb: first.start_kb,
            warmup_s: self.warmup_ns as f64 * 1e-9,
            end_kb: last.end_kb,
            max_kb: self.processes.iter().map(|p| p.max_kb).max().unwrap_or(0),
            growth_kb: self.max_growth_kb().unwrap_or(0),
            failed_reads: self.failed_reads,
            processes_not_listed: self.dropped_processes,
            processes: self.processes.clone(),
        })
    }
}

/// The daemon's memory in the report.
#[derive(Debug, Clone, Serialize)]
pub struct RssReport {
    /// The pid of the first sample.
    pub pid_start: i32,
    /// The pid of the last sample.
    pub pid_end: i32,
    /// VmRSS at the first sample, kB.
    pub start_kb: u64,
    /// The warm-up before each process's baseline, s.
    pub warmup_s: f64,
    /// VmRSS at the last sample, kB.
    pub end_kb: u64,
    /// The largest VmRSS seen, kB.
    pub max_kb: u64,
    /// The largest growth (last sample − baseline) of any one daemon process that outlived the
    /// warm-up (of any process if none did), kB.
    pub growth_kb: i64,
    /// Samples that could not be read (the daemon was gone).
    pub failed_reads: u64,
    /// Daemon processes after the first [`MAX_PROCESSES`], sampled but not listed.
    pub processes_not_listed: u64,
    /// Per daemon process.
    pub processes: Vec<RssProcess>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vm_rss_is_read_from_a_proc_status_text_and_from_this_process() {
        let text = "Name:\tdujd\nVmPeak:\t  20000 kB\nVmRSS:\t    6144 kB\nThreads:\t3\n";
        assert_eq!(parse_vm_rss_kb(text), Some(6144));
        assert_eq!(parse_vm_rss_kb("Name:\tzombie\nState:\tZ (zombie)\n"), None);
        assert!(vm_rss_kb(std::process::id() as i32).is_some_and(|kb| kb > 0));
    }

    #[test]
    fn rss_growth_is_measured_per_daemon_process_from_a_baseline_after_the_warmup() {
        const S: u64 = 1_000_000_000;
        let mut rss = RssTrack::new(10 * S);
        rss.record(100, Some(4000), 0);
        rss.record(100, Some(5000), 9 * S); // still warming up
        rss.record(100, Some(5100), 10 * S); // the baseline
        rss.record(100, Some(5600), 60 * S);
        rss.record(100, None, 61 * S);
        // A restarted daemon seen for less than its warm-up: its first sample is its baseline,
        // and its growth (warm-up included) does not count while another process's does.
        rss.record(200, Some(4000), 62 * S);
        rss.record(200, Some(4900), 63 * S);
        assert_eq!(rss.max_growth_kb(), Some(500));
        let r = rss.report().unwrap();
        assert_eq!((r.pid_start, r.start_kb, r.pid_end, r.end_kb, r.max_kb), (100, 4000, 200, 4900, 5600));
        assert!(r.processes[0].warmed_up && !r.processes[1].warmed_up);
        assert_eq!((r.failed_reads, r.processes.len()), (1, 2));
        assert_eq!((r.processes[0].baseline_kb, r.processes[1].baseline_kb), (5100, 4000));
        assert!(RssTrack::default().report().is_none());
        let mut short = RssTrack::new(10 * S);
        short.record(7, Some(100), 0);
        short.record(7, Some(180), S);
        assert_eq!(short.max_growth_kb(), Some(80), "a run shorter than the warm-up");
        let mut no_warmup = RssTrack::new(0);
        no_warmup.record(7, Some(100), 0);
        no_warmup.record(7, Some(150), S);
        assert_eq!(no_warmup.max_growth_kb(), Some(50));
    }
}
