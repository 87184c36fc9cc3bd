//! Allocation-free helpers for the ASCII protocols (NovAtel ASCII, NMEA, KVH ASCII, candump).

use serde::{Serialize, Serializer};

/// Parses an ASCII decimal float (`-12.5`, `1e-3`); `None` when empty, malformed or not finite
/// (Rust's parser would accept `NaN` / `inf`, which no device prints).
#[inline]
pub(crate) fn f64_field(f: &[u8]) -> Option<f64> {
    if f.is_empty() {
        return None;
    }
    std::str::from_utf8(f)
        .ok()?
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
}

/// Parses an ASCII unsigned integer.
#[inline]
pub(crate) fn u32_field(f: &[u8]) -> Option<u32> {
    if f.is_empty() || f.len() > 10 {
        return None;
    }
    let mut v: u64 = 0;
    for &d in f {
        if !d.is_ascii_digit() {
            return None;
        }
        v = v * 10 + u64::from(d - b'0');
    }
    u32::try_from(v).ok()
}

/// A fixed-capacity list (no heap), serialised as a JSON array of its used elements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedVec<T: Copy + Default, const N: usize> {
    len: u8,
    items: [T; N],
}

impl<T: Copy + Default, const N: usize> Default for FixedVec<T, N> {
    fn default() -> Self {
        Self {
            len: 0,
            items: [T::default(); N],
        }
    }
}

impl<T: Copy + Default, const N: usize> FixedVec<T, N> {
    /// Capacity.
    pub const CAPACITY: usize = N;

    /// Copies up to `N` items from `s` (the rest is dropped).
    pub fn from_slice(s: &[T]) -> Self {
        let mut v = Self::default();
        for &x in s.iter().take(N) {
            v.push(x);
        }
        v
    }
    /// Appends; returns false (and drops the item) when full.
    pub fn push(&mut self, x: T) -> bool {
        let i = usize::from(self.len);
        if i >= N {
            return false;
        }
        self.items[i] = x;
        self.len += 1;
        true
    }
    /// Used elements.
    pub fn as_slice(&self) -> &[T] {
        &self.items[..usize::from(self.len)]
    }
    /// Number of used elements.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl<T: Copy + Default + Serialize, const N: usize> Serialize for FixedVec<T, N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.as_slice())
    }
}

/// A short fixed-size ASCII string (station IDs, talkers, interface names), serialised as text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ShortStr<const N: usize> {
    len: u8,
    bytes: [u8; N],
}

impl<const N: usize> Default for ShortStr<N> {
    fn default() -> Self {
        Self {
            len: 0,
            bytes: [0; N],
        }
    }
}

impl<const N: usize> ShortStr<N> {
    /// Copies up to `N` bytes; NUL bytes end the string.
    pub fn new(s: &[u8]) -> Self {
        let mut out = Self::default();
        for &b in s.iter().take(N) {
            if b == 0 {
                break;
            }
            out.bytes[usize::from(out.len)] = b;
            out.len += 1;
        }
        out
    }
    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }
    /// As text (non-UTF-8 bytes become `?`).
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(self.as_bytes()).unwrap_or("?")
    }
}

impl<const N: usize> Serialize for ShortStr<N> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&String::from_utf8_lossy(self.as_bytes()))
    }
}

/// Writes a float with Rust's shortest round-trip formatting (deterministic).
pub(crate) fn push_f64(out: &mut Vec<u8>, v: f64, decimals: usize) {
    use std::io::Write;
    let _ = write!(out, "{v:.decimals$}");
}
