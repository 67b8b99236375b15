//! CDR as ROS 2 puts it on the wire and into bags: the 4-byte encapsulation header, then the
//! message in plain CDR (XCDR1, `cdr-encoding`), aligned from the end of the header.

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

/// Little-endian plain CDR (what dujd writes, and ROS 2 on x86 and ARM).
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// Shorter than the header.
    #[error("{len} bytes: shorter than the 4-byte CDR encapsulation header")]
    Short {
        /// Its length.
        len: usize,
    },
    /// An encapsulation other than plain CDR (XCDR2, parameter lists).
    #[error("encapsulation {0:02x} {1:02x} is not plain CDR (00 00 big-endian or 00 01 little-endian)")]
    Encapsulation(u8, u8),
    /// The body does not decode as the type.
    #[error("{0}")]
    Body(String),
}

/// Encodes `value` (header and body) into `buf`, which is cleared first.
pub fn encode<T: Serialize>(buf: &mut Vec<u8>, value: &T) {
    buf.clear();
    buf.extend_from_slice(&CDR_LE);
    // Writing into a Vec cannot fail, and every type written here has a known length.
    let written = cdr_encoding::to_writer::<_, LittleEndian, _>(&mut *buf, value);
    debug_assert!(written.is_ok(), "{written:?}");
}

/// Decodes a message (header and body), either byte order.
pub fn decode<'de, T: Deserialize<'de>>(data: &'de [u8]) -> Result<T, CdrError> {
    let (head, body) = data.split_at_checked(4).ok_or(CdrError::Short { len: data.len() })?;
    let decoded = match (head[0], head[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, BigEndian>(body),
        (a, b) => return Err(CdrError::Encapsulation(a, b)),
    };
    decoded.map(|(v, _)| v).map_err(|e| CdrError::Body(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_u32_then_a_u64_is_padded_to_eight_bytes_after_the_header() {
        let mut buf = Vec::new();
        encode(&mut buf, &(7u32, 9u64));
        assert_eq!(buf, [0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0, 9, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(decode::<(u32, u64)>(&buf), Ok((7, 9)));
        let big = [0, 0, 0, 0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 9];
        assert_eq!(decode::<(u32, u64)>(&big), Ok((7, 9)));
        assert_eq!(decode::<(u32, u64)>(&[0, 7, 0, 0, 1]), Err(CdrError::Encapsulation(0, 7)));
        assert_eq!(decode::<u32>(&[0, 1]), Err(CdrError::Short { len: 2 }));
    }
}
