//! KVH DSP-3000 fiber-optic gyro: the 100 Hz ASCII variant (02-1222-01, 38400 baud) and the
//! 1000 Hz 4-byte binary variant (02-1222-07, 115200 baud), plus the single-letter commands.
//!
//! **ASCII** records are `(-)xxx.xxxxxx y\r\n`, right-justified, 21 bytes: a value whose meaning
//! depends on the commanded mode (rate deg/s, incremental angle deg, or integrated angle deg
//! modulo 360) and a built-in-test flag (`1` valid). The record does not say which mode is active,
//! so the decoder is told ([`KvhMode`], default rate — the power-up mode).
//!
//! **Binary** words are 32 bits, MSB byte first: bit 31 valid, bits 30–29 a sync counter
//! 0,1,2,3,0,…, bits 28–27 type (0 rate, 1 incremental, 2 integrated), bit 26 parity (odd parity
//! over all 32 bits), bits 25–0 content: rate LSB 60 µ°/s and incremental angle LSB 6 µ°, both
//! 26-bit two's complement; integrated angle = 3-bit turn counter (bits 25–23) + 23-bit unsigned
//! angle, LSB 360°/2²³.
//!
//! Binary framing has no sync byte, so the framer *acquires* byte phase: it locks where
//! [`ACQUIRE_WORDS`] consecutive words all have odd parity and consecutive sync counters, then
//! checks every word (parity and counter) while locked; one failure drops the lock and the
//! search resumes one byte further on (the bad word is counted as a checksum failure when its
//! parity was wrong).
//!
//! **Sign convention:** values are passed through with the gyro's own sign, converted to radians.
//! The only public statement found (Susurrus/Autoboat `Dsp3000.h`) is "clockwise is positive",
//! i.e. looking down on the top face a clockwise turn gives a positive rate — the *opposite* of
//! the body-up / ENU counter-clockwise-positive yaw used by `landfix-core`. This is unconfirmed
//! [protocols.md §2.4 U]: the consumer applies the mapping (negate when the gyro is mounted
//! upright) and the bench test (turn it by hand) settles it.

use serde::Serialize;

use crate::Message;
use crate::framing::Scan;
use crate::text::f64_field;

/// Output mode of the gyro.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum KvhMode {
    /// Angular rate, averaged since the previous record.
    #[default]
    Rate,
    /// Angle increment since the previous record.
    IncrementalAngle,
    /// Angle from the user zero, modulo 360° (binary: plus a 3-bit turn counter).
    IntegratedAngle,
}

/// One gyro record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct KvhSample {
    /// Which quantity this record holds.
    pub mode: KvhMode,
    /// Built-in test OK / contents valid.
    pub valid: bool,
    /// Binary only: the 2-bit sync counter.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sync_counter: Option<u8>,
    /// Rate mode: angular rate, rad/s (gyro sign convention, see module docs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_radps: Option<f64>,
    /// Incremental mode: angle change since the previous record, rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delta_angle_rad: Option<f64>,
    /// Integrated mode: angle from the user zero in [0, 2π), rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_rad: Option<f64>,
    /// Binary integrated mode: turn counter (0–7, wraps), to unwrap `angle_rad`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turn_counter: Option<u8>,
    /// Binary only: the raw 26-bit content (sign-extended for rate / incremental).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub raw: Option<i32>,
}

/// Binary rate LSB, deg/s.
pub const RATE_LSB_DEGPS: f64 = 60e-6;
/// Binary incremental-angle LSB, deg.
pub const INCREMENT_LSB_DEG: f64 = 6e-6;
/// Binary integrated-angle LSB, deg (360 / 2²³).
pub const INTEGRATED_LSB_DEG: f64 = 360.0 / 8_388_608.0;
/// Words that must agree before the binary framer locks.
pub const ACQUIRE_WORDS: usize = 4;
/// Longest ASCII record accepted.
pub const MAX_ASCII_RECORD_BYTES: usize = 64;

// ---------------------------------------------------------------- ASCII

/// Scanner for the ASCII variant: one record per line. The parsed record is left in `cache` for
/// [`decode_ascii_cached`] so each line is parsed once.
pub(crate) fn scan_ascii_cached(d: &[u8], cache: &std::cell::Cell<Option<(f64, bool)>>) -> Scan {
    if d[0] == b'\r' || d[0] == b'\n' {
        return Scan::Ignore(1);
    }
    let limit = d.len().min(MAX_ASCII_RECORD_BYTES);
    match d[..limit].iter().position(|&b| b == b'\n' || b == b'\r') {
        None if d.len() >= MAX_ASCII_RECORD_BYTES => Scan::skip(MAX_ASCII_RECORD_BYTES),
        None => Scan::Need,
        Some(end) => match parse_ascii(&d[..end]) {
            Some(r) => {
                cache.set(Some(r));
                Scan::Frame(end)
            }
            None => Scan::skip(end),
        },
    }
}

pub(crate) fn decode_ascii_cached(
    frame: &[u8],
    mode: KvhMode,
    cache: &std::cell::Cell<Option<(f64, bool)>>,
) -> Message {
    match cache.take() {
        Some((v, valid)) => ascii_sample(v, valid, mode),
        None => decode_ascii(frame, mode),
    }
}

fn parse_ascii(line: &[u8]) -> Option<(f64, bool)> {
    let mut it = line
        .split(|&b| b == b' ' || b == b'\t')
        .filter(|t| !t.is_empty());
    let v = f64_field(it.next()?)?;
    let flag = match it.next()? {
        b"1" => true,
        b"0" => false,
        _ => return None,
    };
    if it.next().is_some() || !v.is_finite() {
        return None;
    }
    Some((v, flag))
}

pub(crate) fn decode_ascii(frame: &[u8], mode: KvhMode) -> Message {
    let (v, valid) = parse_ascii(frame).unwrap_or((0.0, false));
    ascii_sample(v, valid, mode)
}

fn ascii_sample(v: f64, valid: bool, mode: KvhMode) -> Message {
    let mut s = KvhSample {
        mode,
        valid,
        ..KvhSample::default()
    };
    let r = v.to_radians();
    match mode {
        KvhMode::Rate => s.rate_radps = Some(r),
        KvhMode::IncrementalAngle => s.delta_angle_rad = Some(r),
        KvhMode::IntegratedAngle => s.angle_rad = Some(r),
    }
    Message::Kvh(s)
}

/// Appends an ASCII record: `value` in deg/s (rate) or deg (angles), 6 decimals, right-justified
/// to 15 characters, then the flag, CR LF — 21 bytes for |value| < 10⁷.
pub fn encode_ascii(value: f64, valid: bool, out: &mut Vec<u8>) {
    use std::io::Write;
    let _ = write!(out, "{value:>15.6}{:>4}\r\n", u8::from(valid));
}

// ---------------------------------------------------------------- binary

#[inline]
fn parity_ok(w: u32) -> bool {
    w.count_ones() & 1 == 1
}
#[inline]
fn sync_of(w: u32) -> u8 {
    ((w >> 29) & 3) as u8
}

/// Phase-lock state of the binary framer.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BinarySync {
    /// `Some(next expected sync counter)` while locked.
    expect: Option<u8>,
}

impl BinarySync {
    pub(crate) fn scan(&mut self, d: &[u8]) -> Scan {
        let word = |o: usize| u32::from_be_bytes([d[o], d[o + 1], d[o + 2], d[o + 3]]);
        match self.expect {
            Some(e) => {
                if d.len() < 4 {
                    return Scan::Need;
                }
                let w = word(0);
                if parity_ok(w) && sync_of(w) == e {
                    self.expect = Some((e + 1) & 3);
                    Scan::Frame(4)
                } else {
                    self.expect = None;
                    if parity_ok(w) {
                        Scan::skip(1)
                    } else {
                        Scan::bad_checksum()
                    }
                }
            }
            None => {
                if d.len() < 4 * ACQUIRE_WORDS {
                    return Scan::Need;
                }
                let first = word(0);
                let ok = (0..ACQUIRE_WORDS).all(|k| {
                    let w = word(4 * k);
                    parity_ok(w) && sync_of(w) == (sync_of(first) + k as u8) & 3
                });
                if ok {
                    self.expect = Some((sync_of(first) + 1) & 3);
                    Scan::Frame(4)
                } else {
                    Scan::skip(1)
                }
            }
        }
    }
}

/// Decodes one 4-byte word (parity already checked by the framer).
pub fn decode_binary_word(bytes: [u8; 4]) -> KvhSample {
    let w = u32::from_be_bytes(bytes);
    let content = w & 0x03FF_FFFF;
    let signed = ((content << 6) as i32) >> 6;
    let mut s = KvhSample {
        valid: w & 0x8000_0000 != 0,
        sync_counter: Some(sync_of(w)),
        ..KvhSample::default()
    };
    match (w >> 27) & 3 {
        0 => {
            s.mode = KvhMode::Rate;
            s.raw = Some(signed);
            s.rate_radps = Some((f64::from(signed) * RATE_LSB_DEGPS).to_radians());
        }
        1 => {
            s.mode = KvhMode::IncrementalAngle;
            s.raw = Some(signed);
            s.delta_angle_rad = Some((f64::from(signed) * INCREMENT_LSB_DEG).to_radians());
        }
        _ => {
            s.mode = KvhMode::IntegratedAngle;
            let a = content & 0x7F_FFFF;
            s.raw = Some(content as i32);
            s.turn_counter = Some(((content >> 23) & 7) as u8);
            s.angle_rad = Some((f64::from(a) * INTEGRATED_LSB_DEG).to_radians());
        }
    }
    s
}

pub(crate) fn decode_binary(frame: &[u8]) -> Message {
    Message::Kvh(decode_binary_word([frame[0], frame[1], frame[2], frame[3]]))
}

/// Builds a binary word from its parts, setting the parity bit for odd parity.
pub fn binary_word(valid: bool, sync_counter: u8, mode: KvhMode, content: u32) -> [u8; 4] {
    let t = match mode {
        KvhMode::Rate => 0,
        KvhMode::IncrementalAngle => 1,
        KvhMode::IntegratedAngle => 2,
    };
    let mut w = (u32::from(valid) << 31)
        | (u32::from(sync_counter & 3) << 29)
        | (t << 27)
        | (content & 0x03FF_FFFF);
    if !parity_ok(w) {
        w |= 1 << 26;
    }
    w.to_be_bytes()
}

/// Appends the binary word for `s` (its `sync_counter`, default 0, and the value of its mode,
/// rounded to the LSB and saturated to the 26-bit range).
pub fn encode_binary(s: &KvhSample, out: &mut Vec<u8>) {
    let sat = |v: f64| (v.round() as i64).clamp(-(1 << 25), (1 << 25) - 1) as i32 as u32;
    let content = match s.mode {
        KvhMode::Rate => sat(s.rate_radps.unwrap_or(0.0).to_degrees() / RATE_LSB_DEGPS),
        KvhMode::IncrementalAngle => {
            sat(s.delta_angle_rad.unwrap_or(0.0).to_degrees() / INCREMENT_LSB_DEG)
        }
        KvhMode::IntegratedAngle => {
            let deg = s.angle_rad.unwrap_or(0.0).to_degrees().rem_euclid(360.0);
            let a = ((deg / INTEGRATED_LSB_DEG).round() as u32) & 0x7F_FFFF;
            (u32::from(s.turn_counter.unwrap_or(0) & 7) << 23) | a
        }
    };
    out.extend_from_slice(&binary_word(
        s.valid,
        s.sync_counter.unwrap_or(0),
        s.mode,
        content,
    ));
}

/// Commands accepted by the DSP-3000 (single letters).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KvhCommand {
    /// `R`: rate output.
    Rate,
    /// `A`: incremental-angle output.
    IncrementalAngle,
    /// `P`: integrated-angle output.
    IntegratedAngle,
    /// `Z`: zero the integrated angle.
    ZeroIntegratedAngle,
}

/// Appends a command: the letter + LF, `repeats` times (the gyro sends no acknowledgement, so
/// drivers repeat it; 3 is what kvh_drivers uses).
pub fn encode_command(cmd: KvhCommand, repeats: usize, out: &mut Vec<u8>) {
    let c = match cmd {
        KvhCommand::Rate => b'R',
        KvhCommand::IncrementalAngle => b'A',
        KvhCommand::IntegratedAngle => b'P',
        KvhCommand::ZeroIntegratedAngle => b'Z',
    };
    for _ in 0..repeats.max(1) {
        out.extend_from_slice(&[c, b'\n']);
    }
}
