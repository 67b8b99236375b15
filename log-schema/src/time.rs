//! Wall-clock timestamps, durations and their human forms for `dujd review`.
//!
//! The deadline log stamps every line with an RFC 3339 UTC string and measures everything else
//! in nanoseconds. The review needs to parse both (and the `--since/--until/--burst-gap` flags),
//! order records by time and print durations a person can read at a glance (`12.3 µs`,
//! `1.20 ms`, `5m 03s`). Parsing and the calendar are [`jiff`]'s; this module keeps the
//! review's types (an `i64` of nanoseconds) and its printed forms.

use std::fmt;

use jiff::tz::Offset;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A wall-clock instant: nanoseconds since the Unix epoch, UTC.
///
/// The range is that of an `i64` of nanoseconds (years 1677–2262). It serialises as an RFC 3339
/// string with microseconds, e.g. `"2026-12-13T10:01:02.123456Z"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Timestamp {
    ns: i64,
}

impl Timestamp {
    /// The instant `ns` nanoseconds after the Unix epoch.
    pub const fn from_unix_ns(ns: i64) -> Self {
        Self { ns }
    }

    /// The wall clock now (`CLOCK_REALTIME`, through jiff), saturating at the ends of the range.
    pub fn now() -> Self {
        let ns = jiff::Timestamp::now().as_nanosecond();
        Self { ns: i64::try_from(ns).unwrap_or(if ns < 0 { i64::MIN } else { i64::MAX }) }
    }

    /// Nanoseconds since the Unix epoch.
    pub const fn unix_ns(self) -> i64 {
        self.ns
    }

    /// `self + ns`, saturating at the ends of the range.
    pub fn saturating_add_ns(self, ns: i64) -> Self {
        Self { ns: self.ns.saturating_add(ns) }
    }

    /// `self - earlier` in nanoseconds, saturating.
    pub fn ns_since(self, earlier: Timestamp) -> i64 {
        self.ns.saturating_sub(earlier.ns)
    }

    /// Parses an RFC 3339 timestamp: `YYYY-MM-DDTHH:MM:SS[.fraction](Z|±HH:MM)` (jiff's parser:
    /// `t`/space are accepted for the `T`, `z` for the `Z`, 1 to 9 fraction digits). A time
    /// without an offset is refused, as it names no instant. Returns a short reason on failure.
    pub fn parse_rfc3339(s: &str) -> Result<Self, String> {
        let t = s.trim();
        // RFC 3339 proper: digits where the fixed fields are (jiff also takes ISO 8601's basic
        // and extended-year forms, which no deadline log writes).
        let b = t.as_bytes();
        let digits = |r: std::ops::Range<usize>| b.get(r).is_some_and(|p| p.iter().all(u8::is_ascii_digit));
        if !(digits(0..4) && b.get(4) == Some(&b'-') && digits(5..7) && b.get(7) == Some(&b'-')) {
            return Err(format!("expected YYYY-MM-DD at the start of {s:?}"));
        }
        let ts: jiff::Timestamp = t.parse().map_err(|e: jiff::Error| format!("{s:?}: {e}"))?;
        i64::try_from(ts.as_nanosecond())
            .map(Self::from_unix_ns)
            .map_err(|_| format!("{s:?} is outside the years 1677..2262"))
    }

    /// The calendar date and time (UTC).
    fn civil(self) -> jiff::civil::DateTime {
        let ts = jiff::Timestamp::from_nanosecond(i128::from(self.ns)).unwrap_or(jiff::Timestamp::UNIX_EPOCH); // every i64 of ns is in jiff's range
        Offset::UTC.to_datetime(ts)
    }

    /// `YYYY-MM-DD`, then `sep`, `HH:MM:SS` and the fraction truncated to `digits` (3 or 6).
    fn format(self, sep: char, digits: u32) -> String {
        let t = self.civil();
        let frac = t.subsec_nanosecond() / 10_i32.pow(9 - digits);
        let (d, w) = (t.date(), digits as usize);
        format!(
            "{:04}-{:02}-{:02}{sep}{:02}:{:02}:{:02}.{frac:0w$}",
            d.year(),
            d.month(),
            d.day(),
            t.hour(),
            t.minute(),
            t.second()
        )
    }

    /// `YYYY-MM-DD HH:MM:SS.mmm` (UTC), the compact form used in the text report.
    pub fn short(self) -> String {
        self.format(' ', 3)
    }

    /// `YYYY-MM-DD` (UTC).
    pub fn date(self) -> String {
        let d = self.civil().date();
        format!("{:04}-{:02}-{:02}", d.year(), d.month(), d.day())
    }
}

impl fmt::Display for Timestamp {
    /// RFC 3339 with microseconds and `Z`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}Z", self.format('T', 6))
    }
}

impl Serialize for Timestamp {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Timestamp {
    /// An RFC 3339 string ([`Timestamp::parse_rfc3339`]).
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let s = String::deserialize(deserializer)?;
        Self::parse_rfc3339(&s).map_err(serde::de::Error::custom)
    }
}

/// Parses a duration such as `90s`, `5m`, `1h30m`, `250ms`, `1.5s`, `20us`/`20µs`, `500ns`, `2d`.
///
/// jiff's "friendly" duration format, compact: one or more `<number><unit>` parts without
/// spaces, largest unit first, units `d` (24 h), `h`, `m`/`min`, `s`, `ms`, `us`/`µs`, `ns`; the
/// last part's number may have a decimal fraction. A bare number is refused (the unit is not
/// obvious), and so are signs and spaces.
pub fn parse_duration_ns(s: &str) -> Result<u64, String> {
    let t = s.trim();
    if t.is_empty() {
        return Err("empty duration".into());
    }
    if t.bytes().all(|c| c.is_ascii_digit() || c == b'.') {
        return Err(format!("{t:?} has a number without a unit (use e.g. 90s, 5m, 250ms)"));
    }
    // The compact grammar only: `<number><unit>` parts, no sign, no spaces, no ISO 8601 `PT..`
    // (jiff would take those too; a command line is clearer without them).
    let compact = t.starts_with(|c: char| c.is_ascii_digit() || c == '.')
        && t.chars().all(|c| c.is_ascii_digit() || c == '.' || c.is_alphabetic());
    if !compact {
        return Err(format!("{t:?} is not a duration such as 90s, 5m, 1h30m or 250ms"));
    }
    let span: jiff::Span =
        t.parse().map_err(|e: jiff::Error| format!("{t:?}: {e} (use d, h, m, s, ms, us, ns)"))?;
    let d = span
        .to_duration(jiff::SpanRelativeTo::days_are_24_hours())
        .map_err(|e| format!("{t:?}: {e} (use d, h, m, s, ms, us, ns)"))?;
    if d.is_negative() {
        return Err(format!("{t:?} is negative"));
    }
    u64::try_from(d.as_nanos()).map_err(|_| format!("{t:?} is too long"))
}

/// A duration in nanoseconds as a person reads it: `850 ns`, `12.3 µs`, `1.20 ms`, `3.45 s`,
/// `5m 03s`, `2h 05m 00s`. Three significant digits below a minute.
pub fn human_ns(ns: u64) -> String {
    // Precision loss in the f64 conversion is irrelevant at three significant digits.
    #[allow(clippy::cast_precision_loss)]
    let x = ns as f64;
    let three = |v: f64, unit: &str| {
        if v < 9.995 {
            format!("{v:.2} {unit}")
        } else if v < 99.95 {
            format!("{v:.1} {unit}")
        } else {
            format!("{v:.0} {unit}")
        }
    };
    if ns < 1_000 {
        format!("{ns} ns")
    } else if ns < 999_500 {
        three(x / 1e3, "µs")
    } else if ns < 999_500_000 {
        three(x / 1e6, "ms")
    } else if ns < 59_950_000_000 {
        three(x / 1e9, "s")
    } else {
        let secs = (ns + 500_000_000) / 1_000_000_000;
        let (h, m, s) = (secs / 3600, secs / 60 % 60, secs % 60);
        if h > 0 {
            format!("{h}h {m:02}m {s:02}s")
        } else {
            format!("{m}m {s:02}s")
        }
    }
}

/// [`human_ns`] for signed values (a negative lateness is "early").
pub fn human_ns_signed(ns: i64) -> String {
    if ns < 0 {
        format!("-{}", human_ns(ns.unsigned_abs()))
    } else {
        human_ns(ns.unsigned_abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_round_trips_through_display() {
        let t = Timestamp::parse_rfc3339("2026-12-13T10:01:02.123456Z").unwrap();
        assert_eq!(t.to_string(), "2026-12-13T10:01:02.123456Z");
        assert_eq!(t.short(), "2026-12-13 10:01:02.123");
    }

    #[test]
    fn the_ends_of_the_range_print_and_beyond_them_is_an_error() {
        assert_eq!(Timestamp::from_unix_ns(i64::MAX).to_string(), "2262-04-11T23:47:16.854775Z");
        assert_eq!(Timestamp::from_unix_ns(i64::MIN).date(), "1677-09-21");
        assert!(Timestamp::parse_rfc3339("2300-01-01T00:00:00Z").unwrap_err().contains("1677..2262"));
    }

    #[test]
    fn rfc3339_offsets_are_converted_to_utc() {
        let a = Timestamp::parse_rfc3339("2026-12-13T11:01:02+01:00").unwrap();
        let b = Timestamp::parse_rfc3339("2026-12-13T10:01:02Z").unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn unix_epoch_and_leap_days_are_right() {
        assert_eq!(Timestamp::parse_rfc3339("1970-01-01T00:00:00Z").unwrap().unix_ns(), 0);
        let t = Timestamp::parse_rfc3339("2024-02-29T00:00:00Z").unwrap();
        assert_eq!(t.unix_ns(), 1_709_164_800 * 1_000_000_000);
        assert!(Timestamp::parse_rfc3339("2025-02-29T00:00:00Z").is_err());
    }

    #[test]
    fn malformed_timestamps_are_rejected_without_panicking() {
        for s in [
            "",
            "2026",
            "2026-12-13",
            "2026-12-13T10:01:02",
            "2026-13-01T00:00:00Z",
            "2026-12-13T10:01:02.Z",
            "2026-12-13T10:01:02+1:00",
            "２０２６-12-13T10:01:02Z",
        ] {
            assert!(Timestamp::parse_rfc3339(s).is_err(), "{s}");
        }
    }

    #[test]
    fn durations_accept_compound_and_fractional_forms() {
        assert_eq!(parse_duration_ns("90s"), Ok(90_000_000_000));
        assert_eq!(parse_duration_ns("5m"), Ok(300_000_000_000));
        assert_eq!(parse_duration_ns("1h30m"), Ok(5_400_000_000_000));
        assert_eq!(parse_duration_ns("250ms"), Ok(250_000_000));
        assert_eq!(parse_duration_ns("1.5s"), Ok(1_500_000_000));
        assert_eq!(parse_duration_ns("20µs"), Ok(20_000));
        assert!(parse_duration_ns("90").is_err());
        assert!(parse_duration_ns("5x").is_err());
        assert!(parse_duration_ns("").is_err());
        assert!(parse_duration_ns("99999999999999999h").is_err());
        assert_eq!(parse_duration_ns("2d"), Ok(172_800_000_000_000));
        assert_eq!(parse_duration_ns("1.5h"), Ok(5_400_000_000_000));
        for bad in ["-5m", "4 h", "PT1H", "m30", "1h-2m"] {
            assert!(parse_duration_ns(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn durations_are_humanised_to_three_significant_digits() {
        assert_eq!(human_ns(850), "850 ns");
        assert_eq!(human_ns(12_345), "12.3 µs");
        assert_eq!(human_ns(1_200_000), "1.20 ms");
        assert_eq!(human_ns(999_999), "1.00 ms");
        assert_eq!(human_ns(3_450_000_000), "3.45 s");
        assert_eq!(human_ns(303_000_000_000), "5m 03s");
        assert_eq!(human_ns(7_500_000_000_000), "2h 05m 00s");
        assert_eq!(human_ns_signed(-1_500), "-1.50 µs");
    }
}
