//! [`FixedArray`]: the config's fixed-length lists of numbers (`[min, max]` limits, `loop.home`,
//! positions, angles, fence and capsule points), read from a TOML array of exactly that length.
//! serde's `[f64; N]` takes the first N elements and toml does not refuse the rest, so
//! `q5 = [-90.0, 90.0, nan, "junk"]` would pass as `[-90, 90]`; this one deserializer, shared by
//! every such key, refuses a longer array as it refuses a shorter one ("invalid length 4,
//! expected an array of exactly 2 numbers", with the key's line and dotted key).

use std::fmt;
use std::ops::Deref;

use serde::de::{self, IgnoredAny, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

/// Exactly `N` numbers, as written in the file.
#[derive(Clone, Copy, PartialEq)]
pub struct FixedArray<const N: usize>(pub [f64; N]);

impl<const N: usize> Default for FixedArray<N> {
    /// Zeros.
    fn default() -> Self {
        Self([0.0; N])
    }
}

impl<const N: usize> Deref for FixedArray<N> {
    type Target = [f64; N];

    fn deref(&self) -> &[f64; N] {
        &self.0
    }
}

impl<const N: usize> From<[f64; N]> for FixedArray<N> {
    fn from(values: [f64; N]) -> Self {
        Self(values)
    }
}

impl<const N: usize> fmt::Debug for FixedArray<N> {
    /// As the array (`[0.5, 0.0, 0.5]`), as messages show the value written.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// Reads exactly `N` numbers, counting any element past them (of any type) into the length it
/// reports.
struct ExactLength<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for ExactLength<N> {
    type Value = FixedArray<N>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of exactly {N} numbers")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<FixedArray<N>, A::Error> {
        let mut values = [0.0; N];
        for (i, value) in values.iter_mut().enumerate() {
            *value = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
        }
        let mut len = N;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            len += 1;
        }
        if len > N {
            return Err(de::Error::invalid_length(len, &self));
        }
        Ok(FixedArray(values))
    }
}

impl<'de, const N: usize> Deserialize<'de> for FixedArray<N> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_seq(ExactLength::<N>)
    }
}
