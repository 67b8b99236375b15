//! The summaries' latency histograms as the log carries them: base64 (standard alphabet) of
//! hdrhistogram's V2 deflate serialisation, so windows merge exactly. One codec for both sides:
//! the daemon's logger encodes ([`HistEncoder`], allocation-stable; [`encode_histogram`] for
//! tests and tools) and the review decodes ([`Decoder`], checked: it is fed untrusted bytes).

use std::io::Read;
use std::panic::{catch_unwind, AssertUnwindSafe};

use base64::engine::general_purpose::{GeneralPurpose, GeneralPurposeConfig};
use base64::engine::DecodePaddingMode;
use base64::Engine as _;
use flate2::read::ZlibDecoder;
use flate2::{Compress, Compression, FlushCompress, Status};
use hdrhistogram::serialization::{Deserializer, Serializer as _, V2DeflateSerializer, V2Serializer};
use hdrhistogram::Histogram;

/// Standard alphabet; padding expected by the spec but not insisted on.
const B64: GeneralPurpose = GeneralPurpose::new(
    &base64::alphabet::STANDARD,
    GeneralPurposeConfig::new().with_decode_padding_mode(DecodePaddingMode::Indifferent),
);

/// hdrhistogram's cookie of a V2 serialisation.
const V2_COOKIE: u32 = 0x1c84_9303 | 0x10;
/// ... and of one wrapped in zlib (`V2DeflateSerializer`).
const V2_COMPRESSED_COOKIE: u32 = 0x1c84_9304 | 0x10;
/// Cookie, payload length, normalising offset, digits, low, high, int/double ratio.
const V2_HEADER_LEN: usize = 40;
/// No sane window histogram inflates beyond this (a 1 ns..1 h, 3-digit histogram is ~0.5 MiB).
const MAX_INFLATED: u64 = 32 << 20;

/// The daemon's histogram of one window, ns: 1 ns .. 10 s at 3 significant digits, a fixed
/// range so that recording never allocates.
pub fn window_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).unwrap_or_else(|_| unreachable!("valid bounds"))
}

/// `h` as the log carries it: base64 (standard alphabet, padded) of its V2 deflate
/// serialisation; empty if serialising failed (the review then uses the percentiles).
pub fn encode_histogram(h: &Histogram<u64>) -> String {
    let mut buf = Vec::new();
    match V2DeflateSerializer::new().serialize(h, &mut buf) {
        Ok(_) => B64.encode(&buf),
        Err(_) => String::new(),
    }
}

/// Writes histograms as hdrhistogram's `V2DeflateSerializer` does (its cookie, the payload
/// length, the zlib stream of the V2 serialisation), base64-encoded, with buffers and a deflate
/// state that live as long as the logger: after [`HistEncoder::new`] it allocates nothing.
///
/// Why not a `V2DeflateSerializer` per summary: it builds a fresh zlib encoder each call (a
/// ~300 kB deflate state) besides its ~150–230 kB V2 buffer, and the logger encoded two
/// histograms a second. glibc served those blocks from the logger thread's arena and handed
/// them back with `madvise(MADV_DONTNEED)` twice a second: page faults and TLB shoot-downs that
/// reach the loop's CPU, and an arena whose high-water mark crept up.
pub struct HistEncoder {
    v2: V2Serializer,
    raw: Vec<u8>,
    packed: Vec<u8>,
    zlib: Compress,
}

impl HistEncoder {
    /// Allocates everything, by encoding a histogram that spans the whole range once (the V2
    /// buffer is sized, and zero-filled, up to the largest recorded value).
    pub fn new() -> Self {
        let mut encoder = Self {
            v2: V2Serializer::new(),
            raw: Vec::with_capacity(64 * 1024),
            packed: Vec::with_capacity(64 * 1024),
            zlib: Compress::new(Compression::default(), true),
        };
        let mut full = window_histogram();
        let _ = full.record(1);
        let _ = full.record(full.high());
        let mut out = String::with_capacity(4 * 1024);
        encoder.encode_into(&full, &mut out);
        encoder
    }

    /// The base64 of `h`'s V2 deflate serialisation (empty if that fails): one short-lived
    /// string of a few kB, the rest reused.
    pub fn encode(&mut self, h: &Histogram<u64>) -> String {
        let mut out = String::with_capacity(4 * 1024);
        self.encode_into(h, &mut out);
        out
    }

    /// Replaces `out` with the base64 of `h`'s V2 deflate serialisation (empty if that fails).
    pub fn encode_into(&mut self, h: &Histogram<u64>, out: &mut String) {
        out.clear();
        self.raw.clear();
        self.packed.clear();
        if self.v2.serialize(h, &mut self.raw).is_err() {
            return;
        }
        self.packed.extend_from_slice(&V2_COMPRESSED_COOKIE.to_be_bytes());
        self.packed.extend_from_slice(&[0; 4]); // the length, filled in below
        self.zlib.reset();
        // Each round at least doubles the room, so a handful always suffices.
        let mut finished = false;
        for _ in 0..32 {
            if self.packed.capacity() - self.packed.len() < 256 {
                // Grows only for a histogram that compresses worse than any before.
                self.packed.reserve(self.packed.capacity().max(1024));
            }
            let done = self.zlib.total_in() as usize;
            match self.zlib.compress_vec(&self.raw[done..], &mut self.packed, FlushCompress::Finish) {
                Ok(Status::StreamEnd) => {
                    finished = true;
                    break;
                }
                Ok(Status::Ok | Status::BufError) => {}
                Err(_) => break,
            }
        }
        if !finished {
            return;
        }
        let Ok(len) = u32::try_from(self.packed.len() - 8) else { return };
        self.packed[4..8].copy_from_slice(&len.to_be_bytes());
        base64::engine::general_purpose::STANDARD.encode_string(&self.packed, out);
    }
}

impl Default for HistEncoder {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for HistEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HistEncoder").finish_non_exhaustive()
    }
}

/// Decodes and checks one serialised histogram. `Err` holds a short reason.
pub struct Decoder {
    inner: Deserializer,
}

impl std::fmt::Debug for Decoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Decoder").finish_non_exhaustive()
    }
}

impl Decoder {
    pub fn new() -> Self {
        Self { inner: Deserializer::new() }
    }

    /// Decodes and checks one serialised histogram; `Err` holds a short reason.
    pub fn decode(&mut self, b64: &str) -> Result<Histogram<u64>, String> {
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

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A window as a loaded machine gives it: most wake-ups within tens of µs, a tail to
    /// `tail_ns`.
    fn window(seed: u64, tail_ns: u64) -> Histogram<u64> {
        let mut h = window_histogram();
        let mut x = seed | 1;
        for i in 0..1000u64 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = if i % 100 == 0 { 1 + x % tail_ns } else { 20_000 + x % 80_000 };
            h.record(v).unwrap();
        }
        h
    }

    fn decode(text: &str) -> Histogram<u64> {
        let bytes = B64.decode(text).unwrap();
        Deserializer::new().deserialize(&mut bytes.as_slice()).unwrap()
    }

    #[test]
    fn histograms_are_written_as_hdrhistogram_v2_deflate_and_read_back_unchanged() {
        let mut encoder = HistEncoder::new();
        let mut out = String::new();
        for h in [window(1, 5_000_000), window(2, 9_000_000_000), window_histogram()] {
            encoder.encode_into(&h, &mut out);
            let bytes = B64.decode(&out).unwrap();
            assert_eq!(bytes[..4], V2_COMPRESSED_COOKIE.to_be_bytes(), "the V2 deflate cookie");
            let back = decode(&out);
            assert_eq!(back, h);
            // The same bytes as hdrhistogram's own serialiser would decode to.
            let mut theirs = Vec::new();
            V2DeflateSerializer::new().serialize(&h, &mut theirs).unwrap();
            let theirs: Histogram<u64> = Deserializer::new().deserialize(&mut theirs.as_slice()).unwrap();
            assert_eq!(back, theirs);
        }
    }

    #[test]
    fn the_histogram_encoder_reuses_its_buffers_once_created() {
        let mut encoder = HistEncoder::new();
        let mut out = String::with_capacity(16 * 1024);
        encoder.encode_into(&window(3, 1_000_000), &mut out);
        let capacities =
            |e: &HistEncoder, out: &String| (e.raw.capacity(), e.packed.capacity(), out.capacity());
        let before = capacities(&encoder, &out);
        for seed in 4..200 {
            // Tails up to the top of the range: the V2 buffer was sized for it in `new`.
            let tail = [1_000_000, 100_000_000, 9_999_000_000][seed as usize % 3];
            encoder.encode_into(&window(seed, tail), &mut out);
            assert_eq!(decode(&out).len(), 1000);
        }
        assert_eq!(capacities(&encoder, &out), before, "no buffer grew");
    }

    #[test]
    fn the_allocation_stable_encoder_writes_what_hdrhistogram_writes_and_the_decoder_reads_it() {
        let mut h = window_histogram();
        for v in [1, 17, 1_000, 123_456, 9_999_999_999] {
            h.record(v).unwrap();
        }
        let mut encoder = HistEncoder::new();
        let ours = encoder.encode(&h);
        assert_eq!(ours, encode_histogram(&h), "the same bytes as V2DeflateSerializer");
        let back = Decoder::new().decode(&ours).unwrap();
        assert_eq!((back.len(), back.max(), back.min()), (h.len(), h.max(), h.min()));
        assert!(Decoder::new().decode("bm90IGEgaGlzdG9ncmFt").is_err(), "garbage is refused");
    }
}
