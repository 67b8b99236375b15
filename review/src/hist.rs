//! The summaries' latency histograms in the review: merged, and the approximate fallback (the
//! codec is the log schema's, `dujd_log_schema::hist`).
//!
//! Each `summary` carries its window's hdrhistogram (ns, 3 significant digits) as base64 of the
//! V2 deflate serialisation, so windows merge exactly. The decoder is fed untrusted bytes: the
//! inflated size and the declared payload length are checked before hdrhistogram sees them (a
//! corrupt length would otherwise ask for gigabytes), and the decode runs under `catch_unwind`
//! so a malformed histogram can never take the review down. When a window has no histogram we
//! rebuild a coarse one from its published percentiles (`approximate`): its quantiles reproduce
//! the published p50/p90/p99/p99.9/max, but merging such windows is only approximate.

use std::panic::{catch_unwind, AssertUnwindSafe};

use hdrhistogram::Histogram;

pub(crate) use dujd_log_schema::hist::Decoder;

use crate::schema::Percentiles;

/// A latency histogram (ns).
pub(crate) type Hist = Histogram<u64>;

/// An empty, auto-resizing histogram with 3 significant digits, to merge into.
pub(crate) fn empty() -> Hist {
    // 3 significant digits is always a valid configuration.
    let mut h = Histogram::new(3).unwrap_or_else(|_| unreachable!("sigfig 3 is valid"));
    h.auto(true);
    h
}

/// Adds `src` into `dst`; `false` if hdrhistogram refused (or failed).
pub(crate) fn merge(dst: &mut Hist, src: &Hist) -> bool {
    matches!(catch_unwind(AssertUnwindSafe(|| dst.add(src))), Ok(Ok(())))
}

/// p50/p90/p99/p99.9/max of a histogram, `None` if it is empty.
pub(crate) fn percentiles(h: &Hist) -> Option<Percentiles> {
    (!h.is_empty()).then(|| Percentiles::of(h))
}

/// A histogram of `n` samples whose quantiles reproduce `p` (50 % at p50, 40 % at p90, …).
pub(crate) fn approximate(p: &Percentiles, n: u64) -> Hist {
    let mut h = empty();
    let n = n.max(1);
    // Shares of the samples at each published point, in thousandths.
    let parts = [(p.p50, 500), (p.p90, 400), (p.p99, 90), (p.p999, 9)];
    let mut used = 0_u64;
    for (value, per_mille) in parts {
        let k = n.saturating_mul(per_mille) / 1000;
        if k > 0 && h.record_n(value, k).is_ok() {
            used += k;
        }
    }
    // The rest, at least one, is the maximum.
    let _ = h.record_n(p.max, n.saturating_sub(used).max(1));
    h
}
