//! One deadline-log line -> one typed record, or the precise reason it is unusable.
//!
//! The daemon writes the log through tracing-subscriber's JSON formatter, so every line carries
//! keys we do not care about (`level`, `target`, `message`, …); they are ignored. The keys we do
//! need are checked one by one so that a corrupt line is reported as "missing `tick`" or
//! "`lateness_ns` is not an i64" rather than an opaque serde message. Event fields are looked up
//! at the top level first and then inside a `fields` object, so a formatter configured without
//! `flatten_event` is read too.

use std::fmt;

use serde::Serialize;
use serde_json::{Map, Value};

use super::time::Timestamp;

/// p50/p90/p99/p99.9/max of a latency distribution, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Percentiles {
    /// Median, ns.
    pub p50: u64,
    /// 90th percentile, ns.
    pub p90: u64,
    /// 99th percentile, ns.
    pub p99: u64,
    /// 99.9th percentile, ns.
    pub p999: u64,
    /// Largest value, ns.
    pub max: u64,
}

/// The `start` record: what ran, and where its monotonic clock stood.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct StartRecord {
    /// Manipulator name from the config.
    pub manipulator: String,
    /// Path of the config file.
    pub config: String,
    /// Control rate, Hz.
    pub rate_hz: u64,
    /// Period, ns.
    pub period_ns: u64,
    /// Relative deadline, ns.
    pub deadline_ns: u64,
    /// Pinned CPU, -1 if unpinned.
    pub cpu: i64,
    /// SCHED_FIFO priority, 0 if not FIFO.
    pub priority: i64,
    /// Process id.
    pub pid: u64,
    /// CLOCK_MONOTONIC at start, ns.
    pub t_ns: u64,
}

/// A `miss` record: one tick that finished after its deadline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MissRecord {
    pub tick: u64,
    pub scheduled_ns: u64,
    pub woke_ns: u64,
    pub finished_ns: u64,
    pub deadline_ns: u64,
    pub lateness_ns: i64,
    pub wake_lateness_ns: u64,
    pub compute_ns: u64,
    pub publish_ns: u64,
    pub skipped_periods: u64,
    pub status: String,
    pub iterations: u64,
    pub branch: u64,
}

/// One latency distribution of a window: the exact histogram if present, the percentiles if
/// present (at least one of the two is).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Dist {
    /// Base64 V2-deflate hdrhistogram, decoded lazily (keeping thousands decoded would cost GiBs).
    pub hist: Option<String>,
    pub pct: Option<Percentiles>,
    /// The histogram key was present but not a string.
    pub hist_wrong_type: bool,
}

/// A `summary` or `final` record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct SummaryRecord {
    pub t_ns: u64,
    pub ticks: u64,
    pub misses: u64,
    pub skipped_periods: u64,
    pub records_lost: u64,
    pub rejected: u64,
    pub window_ticks: u64,
    pub window_misses: u64,
    pub wake: Dist,
    pub tick: Dist,
    /// The full-solve counters; `None` in logs written before the daemon counted them.
    pub solver: Option<SolverTotals>,
}

/// The full-solve running totals of a summary (each key optional on its own).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct SolverTotals {
    pub full_solves: u64,
    pub overrun_ticks: u64,
    pub multi_tick_solves: u64,
    pub superseded_solves: u64,
    pub longest_ticks: u64,
    pub events_suppressed: u64,
}

/// A `slow-solve` record: a full solve spread over several ticks, or abandoned for a newer pose.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct SlowSolveRecord {
    pub tick: u64,
    pub t_ns: u64,
    pub command_seq: u64,
    pub ticks: u64,
    pub outcome: String,
}

/// What a line holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Body {
    Start(StartRecord),
    Miss(MissRecord),
    SlowSolve(SlowSolveRecord),
    Summary(SummaryRecord),
    Final(SummaryRecord),
}

/// A parsed line: its wall-clock stamp and content.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Record {
    pub wall: Timestamp,
    pub body: Body,
}

/// Why a line could not be used.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Corruption {
    /// Not valid UTF-8.
    NotUtf8,
    /// Not valid JSON (serde_json's message).
    BadJson(String),
    /// Valid JSON but not an object.
    NotAnObject,
    /// A required key is absent.
    MissingField(&'static str),
    /// A key has the wrong JSON type.
    WrongType {
        /// The key.
        field: &'static str,
        /// What it should have been.
        expected: &'static str,
    },
    /// `timestamp` is not RFC 3339.
    BadTimestamp(String),
    /// `kind` is not one of start/miss/slow-solve/summary/final.
    UnknownKind(String),
    /// The line parsed but its `wake_hist`/`tick_hist` did not decode; its window's
    /// percentiles are used instead (approximate).
    BadHistogram(String),
}

impl fmt::Display for Corruption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotUtf8 => write!(f, "not UTF-8"),
            Self::BadJson(msg) => write!(f, "bad JSON ({msg})"),
            Self::NotAnObject => write!(f, "not a JSON object"),
            Self::MissingField(k) => write!(f, "missing `{k}`"),
            Self::WrongType { field, expected } => write!(f, "`{field}` is not {expected}"),
            Self::BadTimestamp(why) => write!(f, "bad timestamp ({why})"),
            Self::UnknownKind(k) => write!(f, "unknown kind {k:?}"),
            Self::BadHistogram(why) => write!(f, "undecodable histogram ({why})"),
        }
    }
}

impl Serialize for Corruption {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

type Res<T> = Result<T, Corruption>;

/// Field access with typed errors.
struct Fields<'a> {
    top: &'a Map<String, Value>,
    nested: Option<&'a Map<String, Value>>,
}

impl<'a> Fields<'a> {
    fn new(top: &'a Map<String, Value>) -> Self {
        let nested = top.get("fields").and_then(Value::as_object);
        Self { top, nested }
    }

    fn get(&self, key: &str) -> Option<&'a Value> {
        self.top.get(key).or_else(|| self.nested.and_then(|n| n.get(key)))
    }

    fn req(&self, key: &'static str) -> Res<&'a Value> {
        self.get(key).ok_or(Corruption::MissingField(key))
    }

    fn u64(&self, key: &'static str) -> Res<u64> {
        self.req(key)?.as_u64().ok_or(Corruption::WrongType { field: key, expected: "a u64" })
    }

    /// A u64 that older logs may lack: `Ok(None)` if absent.
    fn opt_u64(&self, key: &'static str) -> Res<Option<u64>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => v.as_u64().map(Some).ok_or(Corruption::WrongType { field: key, expected: "a u64" }),
        }
    }

    /// The full-solve counters, if the summary has any of them.
    fn solver_totals(&self) -> Res<Option<SolverTotals>> {
        let keys = [
            "full_solves",
            "solve_overrun_ticks",
            "multi_tick_solves",
            "superseded_solves",
            "longest_solve_ticks",
            "solve_events_suppressed",
        ];
        let mut v = [None; 6];
        for (slot, key) in v.iter_mut().zip(keys) {
            *slot = self.opt_u64(key)?;
        }
        if v.iter().all(Option::is_none) {
            return Ok(None);
        }
        let [full_solves, overrun_ticks, multi_tick_solves, superseded_solves, longest_ticks, events_suppressed] =
            v.map(|x| x.unwrap_or(0));
        Ok(Some(SolverTotals {
            full_solves,
            overrun_ticks,
            multi_tick_solves,
            superseded_solves,
            longest_ticks,
            events_suppressed,
        }))
    }

    fn i64(&self, key: &'static str) -> Res<i64> {
        self.req(key)?.as_i64().ok_or(Corruption::WrongType { field: key, expected: "an i64" })
    }

    fn str(&self, key: &'static str) -> Res<&'a str> {
        self.req(key)?.as_str().ok_or(Corruption::WrongType { field: key, expected: "a string" })
    }

    /// A percentile object, also accepted as a string holding that object (what a tracing
    /// `%`-recorded field looks like). `Ok(None)` if absent.
    fn percentiles(&self, key: &'static str) -> Res<Option<Percentiles>> {
        let wrong = Corruption::WrongType { field: key, expected: "a {p50,p90,p99,p999,max} object of u64" };
        let parsed;
        let obj = match self.get(key) {
            None => return Ok(None),
            Some(Value::Object(o)) => o,
            Some(Value::String(s)) => {
                parsed = serde_json::from_str::<Value>(s).map_err(|_| wrong.clone())?;
                parsed.as_object().ok_or_else(|| wrong.clone())?
            }
            Some(_) => return Err(wrong),
        };
        let get = |k: &str| obj.get(k).and_then(Value::as_u64).ok_or_else(|| wrong.clone());
        Ok(Some(Percentiles {
            p50: get("p50")?,
            p90: get("p90")?,
            p99: get("p99")?,
            p999: get("p999")?,
            max: get("max")?,
        }))
    }

    fn dist(&self, pct_key: &'static str, hist_key: &'static str) -> Res<Dist> {
        let pct = self.percentiles(pct_key)?;
        let (hist, hist_wrong_type) = match self.get(hist_key) {
            None | Some(Value::Null) => (None, false),
            // The logger writes "" when serialising failed: no histogram, not a bad one.
            Some(Value::String(s)) if s.trim().is_empty() => (None, false),
            Some(Value::String(s)) => (Some(s.clone()), false),
            Some(_) => (None, true),
        };
        if pct.is_none() && hist.is_none() {
            return Err(Corruption::MissingField(pct_key));
        }
        Ok(Dist { hist, pct, hist_wrong_type })
    }
}

/// Parses one line (without its newline).
pub(crate) fn parse_line(bytes: &[u8]) -> Res<Record> {
    let text = std::str::from_utf8(bytes).map_err(|_| Corruption::NotUtf8)?;
    let value: Value = serde_json::from_str(text).map_err(|e| Corruption::BadJson(e.to_string()))?;
    let obj = value.as_object().ok_or(Corruption::NotAnObject)?;
    let f = Fields::new(obj);
    let wall = Timestamp::parse_rfc3339(f.str("timestamp")?).map_err(Corruption::BadTimestamp)?;
    let body = match f.str("kind")? {
        "start" => Body::Start(StartRecord {
            manipulator: f.str("manipulator")?.to_owned(),
            config: f.str("config")?.to_owned(),
            rate_hz: f.u64("rate_hz")?,
            period_ns: f.u64("period_ns")?,
            deadline_ns: f.u64("deadline_ns")?,
            cpu: f.i64("cpu")?,
            priority: f.i64("priority")?,
            pid: f.u64("pid")?,
            t_ns: f.u64("t_ns")?,
        }),
        "miss" => Body::Miss(MissRecord {
            tick: f.u64("tick")?,
            scheduled_ns: f.u64("scheduled_ns")?,
            woke_ns: f.u64("woke_ns")?,
            finished_ns: f.u64("finished_ns")?,
            deadline_ns: f.u64("deadline_ns")?,
            lateness_ns: f.i64("lateness_ns")?,
            wake_lateness_ns: f.u64("wake_lateness_ns")?,
            compute_ns: f.u64("compute_ns")?,
            publish_ns: f.u64("publish_ns")?,
            skipped_periods: f.u64("skipped_periods")?,
            status: f.str("status")?.to_owned(),
            iterations: f.u64("iterations")?,
            branch: f.u64("branch")?,
        }),
        "slow-solve" => Body::SlowSolve(SlowSolveRecord {
            tick: f.u64("tick")?,
            t_ns: f.u64("t_ns")?,
            command_seq: f.u64("command_seq")?,
            ticks: f.u64("ticks")?,
            outcome: f.str("outcome")?.to_owned(),
        }),
        kind @ ("summary" | "final") => {
            let s = SummaryRecord {
                t_ns: f.u64("t_ns")?,
                ticks: f.u64("ticks")?,
                misses: f.u64("misses")?,
                skipped_periods: f.u64("skipped_periods")?,
                records_lost: f.u64("records_lost")?,
                rejected: f.u64("rejected")?,
                window_ticks: f.u64("window_ticks")?,
                window_misses: f.u64("window_misses")?,
                wake: f.dist("wake_lateness_ns", "wake_hist")?,
                tick: f.dist("tick_ns", "tick_hist")?,
                solver: f.solver_totals()?,
            };
            if kind == "summary" {
                Body::Summary(s)
            } else {
                Body::Final(s)
            }
        }
        other => return Err(Corruption::UnknownKind(other.chars().take(40).collect())),
    };
    Ok(Record { wall, body })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MISS: &str = r#"{"timestamp":"2026-12-13T10:00:01.5Z","level":"WARN","target":"dujd::log","kind":"miss","tick":1500,"scheduled_ns":1,"woke_ns":2,"finished_ns":3,"deadline_ns":2,"lateness_ns":1,"wake_lateness_ns":1,"compute_ns":1,"publish_ns":0,"skipped_periods":0,"status":"tracking","iterations":3,"branch":0}"#;

    #[test]
    fn a_miss_line_with_extra_tracing_keys_parses() {
        let r = parse_line(MISS.as_bytes()).unwrap();
        assert!(matches!(r.body, Body::Miss(MissRecord { tick: 1500, .. })));
    }

    #[test]
    fn a_slow_solve_line_parses_and_summaries_with_or_without_solver_counters_do_too() {
        let line = r#"{"timestamp":"2026-12-13T10:00:01.5Z","level":"WARN","kind":"slow-solve","tick":77,"t_ns":9,"command_seq":5,"ticks":3,"outcome":"done"}"#;
        let r = parse_line(line.as_bytes()).unwrap();
        assert!(matches!(r.body, Body::SlowSolve(SlowSolveRecord { tick: 77, ticks: 3, .. })));
        let old = r#"{"timestamp":"2026-12-13T10:00:01Z","kind":"summary","t_ns":1,"ticks":1000,"misses":0,"skipped_periods":0,"records_lost":0,"rejected":0,"window_ticks":1000,"window_misses":0,"wake_lateness_ns":{"p50":1,"p90":1,"p99":1,"p999":1,"max":1},"tick_ns":{"p50":1,"p90":1,"p99":1,"p999":1,"max":1}}"#;
        let Body::Summary(s) = parse_line(old.as_bytes()).unwrap().body else { panic!("not a summary") };
        assert_eq!(s.solver, None);
        let new = old.replace(
            r#""window_misses":0,"#,
            r#""window_misses":0,"solve_overrun_ticks":4,"multi_tick_solves":2,"#,
        );
        let Body::Summary(s) = parse_line(new.as_bytes()).unwrap().body else { panic!("not a summary") };
        let t = s.solver.unwrap();
        assert_eq!((t.overrun_ticks, t.multi_tick_solves, t.full_solves), (4, 2, 0));
        let wrong = old.replace(r#""window_misses":0,"#, r#""window_misses":0,"multi_tick_solves":"2","#);
        assert!(matches!(
            parse_line(wrong.as_bytes()),
            Err(Corruption::WrongType { field: "multi_tick_solves", .. })
        ));
    }

    #[test]
    fn fields_nested_under_fields_are_found() {
        let line = r#"{"timestamp":"2026-12-13T10:00:00Z","fields":{"kind":"start","manipulator":"m","config":"c","rate_hz":1000,"period_ns":1000000,"deadline_ns":800000,"cpu":-1,"priority":0,"pid":7,"t_ns":5}}"#;
        assert!(matches!(parse_line(line.as_bytes()).unwrap().body, Body::Start(_)));
    }

    #[test]
    fn missing_and_mistyped_keys_are_named() {
        let missing = MISS.replace(r#""tick":1500,"#, "");
        assert_eq!(parse_line(missing.as_bytes()), Err(Corruption::MissingField("tick")));
        let wrong = MISS.replace(r#""lateness_ns":1"#, r#""lateness_ns":"1""#);
        assert!(matches!(
            parse_line(wrong.as_bytes()),
            Err(Corruption::WrongType { field: "lateness_ns", .. })
        ));
        assert!(matches!(parse_line(b"{\"kind\":"), Err(Corruption::BadJson(_))));
        assert_eq!(parse_line(b"[1]"), Err(Corruption::NotAnObject));
        assert_eq!(parse_line(&[0xff, 0xfe]), Err(Corruption::NotUtf8));
    }
}
