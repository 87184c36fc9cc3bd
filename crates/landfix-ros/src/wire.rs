//! The two serialisations of ROS messages, behind one cursor: ROS 1 (little-endian, packed,
//! `uint32` string lengths, `Header.seq`) and ROS 2 CDR (XCDR1: 4-byte encapsulation header,
//! little- or big-endian, every primitive aligned to its size from the end of that header,
//! strings NUL-terminated, no `seq`). Message layouts in `msgs.rs` are written once against it.
//!
//! Every read is bounds-checked; a sequence length is checked against the bytes left before
//! anything is allocated, so a hostile message costs at most its own size.

use crate::RosError;

/// Which serialisation a message uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// ROS 1 (`.bag`).
    Ros1,
    /// ROS 2 CDR (`cdr` in MCAP and `.db3`).
    Cdr,
}

/// A bounds-checked cursor over one serialised message.
pub struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    /// CDR: alignment origin (after the encapsulation header); ROS 1: no alignment.
    align_origin: Option<usize>,
    big_endian: bool,
    ros1: bool,
}

/// A truncated or malformed message (the caller adds topic and record).
pub(crate) fn bad(what: impl Into<String>) -> RosError {
    RosError::Message(what.into())
}

impl<'a> Cursor<'a> {
    /// Start reading `buf` in `enc` (for CDR, checks the encapsulation header).
    pub fn new(buf: &'a [u8], enc: Encoding) -> Result<Self, RosError> {
        match enc {
            Encoding::Ros1 => Ok(Self {
                buf,
                pos: 0,
                align_origin: None,
                big_endian: false,
                ros1: true,
            }),
            Encoding::Cdr => {
                // Encapsulation: 0x00 0x00 = CDR_BE, 0x00 0x01 = CDR_LE; two option bytes.
                let big_endian = match buf.get(..2) {
                    Some([0, 0]) => true,
                    Some([0, 1]) => false,
                    Some(h) => {
                        return Err(bad(format!("CDR encapsulation {h:02x?} (not plain CDR)")));
                    }
                    None => return Err(bad("CDR message shorter than its header")),
                };
                if buf.len() < 4 {
                    return Err(bad("CDR message shorter than its header"));
                }
                Ok(Self {
                    buf,
                    pos: 4,
                    align_origin: Some(4),
                    big_endian,
                    ros1: false,
                })
            }
        }
    }

    /// ROS 1 (`Header` has `seq`, times are unsigned).
    pub fn is_ros1(&self) -> bool {
        self.ros1
    }

    fn align(&mut self, n: usize) {
        if let Some(o) = self.align_origin {
            let rel = self.pos - o;
            self.pos += (n - rel % n) % n;
        }
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], RosError> {
        self.align(N);
        let end = self.pos.checked_add(N).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            return Err(bad(format!(
                "message ends at byte {} of a field",
                self.buf.len()
            )));
        };
        let mut out = [0u8; N];
        out.copy_from_slice(&self.buf[self.pos..end]);
        self.pos = end;
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    pub fn u8(&mut self) -> Result<u8, RosError> {
        Ok(self.take::<1>()?[0])
    }
    pub fn i8(&mut self) -> Result<i8, RosError> {
        Ok(i8::from_le_bytes(self.take::<1>()?))
    }
    pub fn u16(&mut self) -> Result<u16, RosError> {
        Ok(u16::from_le_bytes(self.take::<2>()?))
    }
    pub fn u32(&mut self) -> Result<u32, RosError> {
        Ok(u32::from_le_bytes(self.take::<4>()?))
    }
    pub fn i32(&mut self) -> Result<i32, RosError> {
        Ok(i32::from_le_bytes(self.take::<4>()?))
    }
    pub fn f64(&mut self) -> Result<f64, RosError> {
        Ok(f64::from_le_bytes(self.take::<8>()?))
    }

    /// `N` consecutive float64 (a fixed-size array or a small struct).
    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], RosError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }

    /// A sequence length, checked against the bytes left (each element takes at least
    /// `min_elem_bytes`).
    pub fn seq_len(&mut self, min_elem_bytes: usize) -> Result<usize, RosError> {
        let n = self.u32()? as usize;
        let left = self.buf.len() - self.pos;
        if n.saturating_mul(min_elem_bytes.max(1)) > left {
            return Err(bad(format!("sequence of {n} elements in {left} bytes")));
        }
        Ok(n)
    }

    /// A string (UTF-8 checked; ROS 2 drops the terminating NUL).
    pub fn string(&mut self) -> Result<String, RosError> {
        let n = self.seq_len(1)?;
        let raw = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        let raw = if self.ros1 {
            raw
        } else {
            raw.strip_suffix(&[0]).unwrap_or(raw)
        };
        String::from_utf8(raw.to_vec()).map_err(|_| bad("string is not UTF-8"))
    }

    /// The message must end here: bytes left over mean it is not of the type it was decoded as
    /// (an `Imu` payload on a `NavSatFix` channel decodes as a fix from its first bytes). CDR
    /// allows up to 3 zero bytes of padding to a 4-byte boundary after the last field (what
    /// some serialisers append); ROS 1 messages are packed: nothing may be left.
    pub fn finish(&self) -> Result<(), RosError> {
        let rest = &self.buf[self.pos.min(self.buf.len())..];
        let padding_ok = !self.ros1 && rest.len() < 4 && rest.iter().all(|&b| b == 0);
        if rest.is_empty() || padding_ok {
            return Ok(());
        }
        Err(bad(format!(
            "{} bytes left after the last field (of {}): not this message type",
            rest.len(),
            self.buf.len()
        )))
    }

    /// A time (`sec`, `nsec`) as integer nanoseconds (ROS 1 `time` is unsigned, ROS 2 `sec` signed).
    pub fn time_ns(&mut self) -> Result<i64, RosError> {
        let sec = if self.ros1 {
            i64::from(self.u32()?)
        } else {
            i64::from(self.i32()?)
        };
        let nsec = self.u32()?;
        if nsec >= 1_000_000_000 {
            return Err(bad(format!("time with {nsec} ns (must be below 1e9)")));
        }
        Ok(sec * 1_000_000_000 + i64::from(nsec))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CDR `TwistStamped`-like prefix: `Time` (i32, u32), a 3-byte string (+NUL) then an f64
    /// that must be aligned to 8 from the end of the encapsulation header.
    fn cdr(big: bool) -> Vec<u8> {
        let put32 = |v: u32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let mut b = vec![0, u8::from(!big), 0, 0];
        b.extend(put32(7)); // sec
        b.extend(put32(5)); // nanosec
        b.extend(put32(4)); // string length with its NUL
        b.extend(b"imu\0"); // offset 16 relative: already 8-aligned
        b.extend(put32(9)); // u32 at relative 16, then f64 needs 4 bytes of padding
        b.extend([0xEE; 4]);
        let f = 1.25f64;
        b.extend(if big {
            f.to_be_bytes()
        } else {
            f.to_le_bytes()
        });
        b
    }

    #[test]
    fn cdr_alignment_and_both_byte_orders() {
        for big in [false, true] {
            let b = cdr(big);
            let mut c = Cursor::new(&b, Encoding::Cdr).unwrap();
            assert_eq!(c.time_ns().unwrap(), 7_000_000_005);
            assert_eq!(c.string().unwrap(), "imu");
            assert_eq!(c.u32().unwrap(), 9);
            assert_eq!(c.f64().unwrap(), 1.25, "big endian: {big}");
            assert!(c.u8().is_err());
        }
    }

    #[test]
    fn lengths_are_checked_before_allocating() {
        let mut b = vec![0, 1, 0, 0];
        b.extend(u32::MAX.to_le_bytes());
        let mut c = Cursor::new(&b, Encoding::Cdr).unwrap();
        assert!(
            c.string()
                .unwrap_err()
                .to_string()
                .contains("4294967295 elements")
        );
        assert!(Cursor::new(&[0, 2, 0, 0], Encoding::Cdr).is_err()); // XCDR2: not plain CDR
    }
}
