//! Wall-clock timestamps, durations and their human forms for `dujd review`.
//!
//! The deadline log stamps every line with an RFC 3339 UTC string and measures everything else
//! in nanoseconds. The review needs to parse both (and the `--since/--until/--burst-gap` flags),
//! order records by time and print durations a person can read at a glance (`12.3 µs`,
//! `1.20 ms`, `5m 03s`). This is a few dozen lines of calendar arithmetic, so no date crate.

use std::fmt;

use serde::{Serialize, Serializer};

const NS_PER_SEC: i64 = 1_000_000_000;
const SECS_PER_DAY: i64 = 86_400;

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

    /// Parses an RFC 3339 timestamp: `YYYY-MM-DDTHH:MM:SS[.fraction](Z|±HH:MM)`.
    ///
    /// `t`/space are accepted for the `T`, `z` for the `Z`; the fraction may have 1 to 9 digits
    /// (more are truncated to nanoseconds). Returns a short reason on failure.
    pub fn parse_rfc3339(s: &str) -> Result<Self, String> {
        let b = s.trim().as_bytes();
        let num = |range: std::ops::Range<usize>| -> Result<i64, String> {
            let part = b.get(range).ok_or_else(|| "too short".to_string())?;
            if part.is_empty() || !part.iter().all(u8::is_ascii_digit) {
                return Err(format!("expected digits in {s:?}"));
            }
            Ok(part.iter().fold(0_i64, |acc, d| acc * 10 + i64::from(d - b'0')))
        };
        let want = |i: usize, allowed: &[u8]| -> Result<(), String> {
            match b.get(i) {
                Some(c) if allowed.contains(c) => Ok(()),
                _ => Err(format!("expected one of {:?} at byte {i} of {s:?}", allowed_chars(allowed))),
            }
        };
        let year = num(0..4)?;
        want(4, b"-")?;
        let month = num(5..7)?;
        want(7, b"-")?;
        let day = num(8..10)?;
        want(10, b"Tt ")?;
        let hour = num(11..13)?;
        want(13, b":")?;
        let minute = num(14..16)?;
        want(16, b":")?;
        let second = num(17..19)?;
        if !(1..=12).contains(&month)
            || day < 1
            || day > days_in_month(year, month)
            || hour > 23
            || minute > 59
            || second > 60
        {
            return Err(format!("date or time out of range in {s:?}"));
        }
        let mut i = 19;
        let mut frac_ns = 0_i64;
        if b.get(i) == Some(&b'.') {
            i += 1;
            let start = i;
            while b.get(i).is_some_and(u8::is_ascii_digit) {
                i += 1;
            }
            if i == start {
                return Err(format!("empty fraction in {s:?}"));
            }
            let mut scale = 100_000_000_i64;
            for d in &b[start..i] {
                frac_ns += i64::from(d - b'0') * scale;
                scale /= 10;
            }
        }
        let offset_secs = match b.get(i) {
            Some(b'Z' | b'z') if i + 1 == b.len() => 0,
            Some(sign @ (b'+' | b'-')) if i + 6 == b.len() => {
                let oh = num(i + 1..i + 3)?;
                want(i + 3, b":")?;
                let om = num(i + 4..i + 6)?;
                if oh > 23 || om > 59 {
                    return Err(format!("UTC offset out of range in {s:?}"));
                }
                let off = oh * 3600 + om * 60;
                if *sign == b'+' {
                    off
                } else {
                    -off
                }
            }
            _ => return Err(format!("expected `Z` or `±HH:MM` after the time in {s:?}")),
        };
        let days = days_from_civil(year, month, day);
        let secs = days * SECS_PER_DAY + hour * 3600 + minute * 60 + second - offset_secs;
        secs.checked_mul(NS_PER_SEC)
            .and_then(|ns| ns.checked_add(frac_ns))
            .map(Self::from_unix_ns)
            .ok_or_else(|| format!("{s:?} is outside the years 1677..2262"))
    }

    /// The calendar fields (UTC): year, month, day, hour, minute, second, nanosecond.
    fn fields(self) -> (i64, i64, i64, i64, i64, i64, i64) {
        let secs = self.ns.div_euclid(NS_PER_SEC);
        let nanos = self.ns.rem_euclid(NS_PER_SEC);
        let days = secs.div_euclid(SECS_PER_DAY);
        let tod = secs.rem_euclid(SECS_PER_DAY);
        let (y, m, d) = civil_from_days(days);
        (y, m, d, tod / 3600, tod / 60 % 60, tod % 60, nanos)
    }

    /// `YYYY-MM-DD HH:MM:SS.mmm` (UTC), the compact form used in the text report.
    pub fn short(self) -> String {
        let (y, mo, d, h, mi, s, ns) = self.fields();
        format!("{y:04}-{mo:02}-{d:02} {h:02}:{mi:02}:{s:02}.{:03}", ns / 1_000_000)
    }

    /// `YYYY-MM-DD` (UTC).
    pub fn date(self) -> String {
        let (y, mo, d, ..) = self.fields();
        format!("{y:04}-{mo:02}-{d:02}")
    }
}

fn allowed_chars(allowed: &[u8]) -> Vec<char> {
    allowed.iter().map(|&c| char::from(c)).collect()
}

impl fmt::Display for Timestamp {
    /// RFC 3339 with microseconds and `Z`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (y, mo, d, h, mi, s, ns) = self.fields();
        write!(f, "{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{:06}Z", ns / 1000)
    }
}

impl Serialize for Timestamp {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

fn is_leap(y: i64) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

fn days_in_month(y: i64, m: i64) -> i64 {
    match m {
        2 if is_leap(y) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The inverse of [`days_from_civil`].
fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// Parses a duration such as `90s`, `5m`, `1h30m`, `250ms`, `1.5s`, `20us`/`20µs`, `500ns`.
///
/// One or more `<number><unit>` parts, summed; units `h`, `m`, `s`, `ms`, `us`/`µs`, `ns`; a
/// part's number may have a decimal fraction. A bare number is refused (the unit is not obvious).
pub fn parse_duration_ns(s: &str) -> Result<u64, String> {
    let t = s.trim();
    if t.is_empty() {
        return Err("empty duration".into());
    }
    let mut rest = t;
    let mut total: u128 = 0;
    while !rest.is_empty() {
        let digits_end = rest
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .ok_or_else(|| format!("{t:?} has a number without a unit (use e.g. 90s, 5m, 250ms)"))?;
        let (number, after) = rest.split_at(digits_end);
        let unit_end = after.find(|c: char| c.is_ascii_digit() || c == '.').unwrap_or(after.len());
        let (unit, next) = after.split_at(unit_end);
        let unit_ns: u128 = match unit {
            "d" => 86_400_000_000_000,
            "h" => 3_600_000_000_000,
            "m" | "min" => 60_000_000_000,
            "s" => 1_000_000_000,
            "ms" => 1_000_000,
            "us" | "µs" | "μs" => 1_000,
            "ns" => 1,
            _ => return Err(format!("unknown unit {unit:?} in {t:?} (use d, h, m, s, ms, us, ns)")),
        };
        let (int_part, frac_part) = number.split_once('.').unwrap_or((number, ""));
        if int_part.is_empty() && frac_part.is_empty() || frac_part.contains('.') {
            return Err(format!("bad number {number:?} in {t:?}"));
        }
        let int: u128 = if int_part.is_empty() {
            0
        } else {
            int_part.parse().map_err(|_| format!("bad number {number:?} in {t:?}"))?
        };
        let mut part = int.checked_mul(unit_ns).ok_or_else(|| format!("{t:?} is too long"))?;
        let mut scale = unit_ns;
        for d in frac_part.bytes() {
            scale /= 10;
            part += u128::from(d - b'0') * scale;
        }
        total = total.checked_add(part).ok_or_else(|| format!("{t:?} is too long"))?;
        rest = next;
    }
    u64::try_from(total).map_err(|_| format!("{t:?} is too long"))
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
    fn rfc3339_offsets_are_converted_to_utc() {
        let a = Timestamp::parse_rfc3339("2026-12-13T11:01:02+01:00").unwrap();
        let b = Timestamp::parse_rfc3339("2026-12-13T10:01:02Z").unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn unix_epoch_and_leap_days_are_right() {
        assert_eq!(Timestamp::parse_rfc3339("1970-01-01T00:00:00Z").unwrap().unix_ns(), 0);
        let t = Timestamp::parse_rfc3339("2024-02-29T00:00:00Z").unwrap();
        assert_eq!(t.unix_ns(), 1_709_164_800 * NS_PER_SEC);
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
