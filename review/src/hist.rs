//! The summaries' latency histograms: encode (the daemon's side), decode, merge, and the
//! approximate fallback.
//!
//! Each `summary` carries its window's hdrhistogram (ns, 3 significant digits) as base64 of the
//! V2 deflate serialisation ([`encode_histogram`]), so windows merge exactly. The decoder is fed untrusted bytes: the
//! inflated size and the declared payload length are checked before hdrhistogram sees them (a
//! corrupt length would otherwise ask for gigabytes), and the decode runs under `catch_unwind`
//! so a malformed histogram can never take the review down. When a window has no histogram we
//! rebuild a coarse one from its published percentiles (`approximate`): its quantiles reproduce
//! the published p50/p90/p99/p99.9/max, but merging such windows is only approximate.

use std::io::Read;
use std::panic::{catch_unwind, AssertUnwindSafe};

use base64::engine::general_purpose::{GeneralPurpose, GeneralPurposeConfig};
use base64::engine::DecodePaddingMode;
use base64::Engine as _;
use flate2::read::ZlibDecoder;
use hdrhistogram::serialization::{Deserializer, Serializer as _, V2DeflateSerializer};
use hdrhistogram::Histogram;

use crate::schema::Percentiles;

/// Standard alphabet; padding expected by the spec but not insisted on.
const B64: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::STANDARD,
    GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent),
);

const V2_COOKIE: u32 = 0x1c84_9303 | 0x10;
const V2_COMPRESSED_COOKIE: u32 = 0x1c84_9304 | 0x10;
/// Cookie, payload length, normalising offset, digits, low, high, int/double ratio.
const V2_HEADER_LEN: usize = 40;
/// No sane window histogram inflates beyond this (a 1 ns..1 h, 3-digit histogram is ~0.5 MiB).
const MAX_INFLATED: u64 = 32 << 20;

/// A latency histogram (ns).
pub(crate) type Hist = Histogram<u64>;

/// `h` as the log carries it: base64 (standard alphabet, padded) of its V2 deflate
/// serialisation; empty if serialising failed (the review then uses the percentiles).
pub fn encode_histogram(h: &Histogram<u64>) -> String {
    let mut buf = Vec::new();
    match V2DeflateSerializer::new().serialize(h, &mut buf) {
        Ok(_) => B64.encode(&buf),
        Err(_) => String::new(),
    }
}

/// An empty, auto-resizing histogram with 3 significant digits, to merge into.
pub(crate) fn empty() -> Hist {
    // 3 significant digits is always a valid configuration.
    let mut h = Histogram::new(3).unwrap_or_else(|_| unreachable!("sigfig 3 is valid"));
    h.auto(true);
    h
}

/// Decodes and checks one serialised histogram. `Err` holds a short reason.
pub(crate) struct Decoder {
    inner: Deserializer,
}

impl std::fmt::Debug for Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Decoder").finish_non_exhaustive()
    }
}

impl Decoder {
    pub(crate) fn new() -> Self {
        Self { inner: Deserializer::new() }
    }

    pub(crate) fn decode(&mut self, b64: &str) -> Result<Hist, String> {
        let bytes = B64.decode(b64.trim()).map_err(|e| format!("bad base64: {e}"))?;
        let v2 = match be_u32(&bytes, 0) {
            Some(V2_COMPRESSED_COOKIE) => {
                let len = be_u32(&bytes, 4).ok_or("short header")? as usize;
                let body = bytes.get(8..).ok_or("short header")?;
                let body = body.get(..len).ok_or("compressed length exceeds the data")?;
                let mut inflated = Vec::new();
                ZlibDecoder::new(body)
                    .take(MAX_INFLATED + 1)
                    .read_to_end(&mut inflated)
                    .map_err(|e| format!("bad deflate stream: {e}"))?;
                if inflated.len() as u64 > MAX_INFLATED {
                    return Err("inflates too large".into());
                }
                inflated
            }
            Some(V2_COOKIE) => bytes,
            _ => return Err("not a V2 hdrhistogram".into()),
        };
        if be_u32(&v2, 0) != Some(V2_COOKIE) {
            return Err("not a V2 hdrhistogram".into());
        }
        let payload = be_u32(&v2, 4).ok_or("short header")? as usize;
        if v2.len() < V2_HEADER_LEN || payload > v2.len() - V2_HEADER_LEN {
            return Err("payload length exceeds the data".into());
        }
        let digits = be_u32(&v2, 12).ok_or("short header")?;
        if digits > 5 {
            return Err(format!("{digits} significant digits"));
        }
        let inner = &mut self.inner;
        catch_unwind(AssertUnwindSafe(|| inner.deserialize::<u64, _>(&mut v2.as_slice())))
            .map_err(|_| "histogram decoder failed".to_string())?
            .map_err(|e| format!("bad histogram: {e:?}"))
    }
}

fn be_u32(b: &[u8], at: usize) -> Option<u32> {
    let s: [u8; 4] = b.get(at..at + 4)?.try_into().ok()?;
    Some(u32::from_be_bytes(s))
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
