//! DBC signals: parse the DBC with `can-dbc`, then extract/insert bits ourselves.
//!
//! Bit numbering (both orders): DBC bit `b` is bit `b % 8` (LSB = 0) of byte `b / 8`.
//! - **Intel** (`@1`): the start bit is the signal's LSB; bits ascend across bytes, i.e. the
//!   signal is `(little-endian u64 of the data >> start) & mask`.
//! - **Motorola** (`@0`): the start bit is the signal's MSB; bits descend within a byte and
//!   continue at bit 7 of the next byte ("sawtooth"). Equivalently, in big-endian bit order
//!   (bit 0 = MSB of byte 0) the MSB sits at `8·(start/8) + 7 − start%8` and the signal is the
//!   next `size` bits of the big-endian u64.
//!
//! `-` signals are two's complement and are sign-extended; physical = raw × factor + offset
//! (factor first). Messages may declare an integrity check through a DBC message attribute
//! `BA_ "LandfixChecksum" BO_ <id> "<kind>";` with kind `toyota` (sum of id bytes, length and data
//! bytes, in the signal named `CHECKSUM`) or `xor8` (XOR of the other bytes); a signal named
//! `COUNTER` is checked for continuity by [`SignalDecoder::decode_checked`] and advanced by
//! [`SignalEncoder`].

use can_dbc::{ByteOrder, Dbc, MessageId, ValueType};
use thiserror::Error;

use super::CanFrame;

/// Errors from DBC loading and checked decoding.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DbcError {
    /// The DBC text did not parse.
    #[error("DBC parse error: {0}")]
    Parse(String),
    /// No message with that name.
    #[error("no message named {0:?} in the DBC")]
    NoMessage(String),
    /// No signal with that name in the message.
    #[error("no signal named {signal:?} in message {message:?}")]
    NoSignal {
        /// Message name.
        message: String,
        /// Signal name.
        signal: String,
    },
    /// The layout does not fit an 8-byte classical CAN frame.
    #[error("signal {0:?} does not fit in 8 bytes (start/size/order)")]
    Layout(String),
    /// A scaling number that is not finite, or makes physical values overflow.
    #[error("signal {signal:?}: {what} {value} {why}")]
    Scaling {
        /// Signal name.
        signal: String,
        /// Which number (`factor`, `offset`, `minimum`, `maximum`).
        what: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong with it.
        why: &'static str,
    },
    /// Unknown `LandfixChecksum` kind.
    #[error("unknown checksum kind {0:?} (known: toyota, xor8)")]
    ChecksumKind(String),
}

/// Why a frame did not yield a value.
#[derive(Debug, Error, Clone, Copy, PartialEq, Eq)]
pub enum SignalError {
    /// Different CAN id (or standard vs extended).
    #[error("frame id does not match")]
    WrongId,
    /// Frame shorter than the signal needs.
    #[error("frame too short")]
    TooShort,
    /// The declared checksum does not match.
    #[error("checksum mismatch")]
    Checksum,
    /// The physical value is not a finite number (the scaling overflowed).
    #[error("physical value is not finite")]
    NonFinite,
    /// The counter did not advance by one.
    #[error("counter jumped from {last} to {got}")]
    CounterJump {
        /// Previous counter value.
        last: u64,
        /// This frame's counter value.
        got: u64,
    },
}

/// Byte order of a signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Little-endian (`@1`).
    Intel,
    /// Big-endian (`@0`).
    Motorola,
}

/// A signal's layout and scaling.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalSpec {
    /// Signal name.
    pub name: String,
    /// DBC start bit.
    pub start_bit: u32,
    /// Size in bits (1–64).
    pub size: u32,
    /// Byte order.
    pub order: Order,
    /// Two's-complement signed.
    pub signed: bool,
    /// Scale factor.
    pub factor: f64,
    /// Offset (added after scaling).
    pub offset: f64,
    /// Unit text from the DBC (`"km/h"`).
    pub unit: String,
    /// Right shift that brings the LSB to bit 0 of the LE (Intel) or BE (Motorola) u64.
    shift: u32,
    bytes_needed: u8,
}

impl SignalSpec {
    /// Builds a spec, checking that it fits in 8 bytes.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        start_bit: u32,
        size: u32,
        order: Order,
        signed: bool,
        factor: f64,
        offset: f64,
        unit: &str,
    ) -> Result<Self, DbcError> {
        let bad = || DbcError::Layout(name.to_string());
        check_scaling(name, size, factor, offset)?;
        if size == 0 || size > 64 || start_bit > 63 {
            return Err(bad());
        }
        let (shift, bytes_needed) = match order {
            Order::Intel => {
                if start_bit + size > 64 {
                    return Err(bad());
                }
                (start_bit, (start_bit + size).div_ceil(8))
            }
            Order::Motorola => {
                let msb_be = 8 * (start_bit / 8) + 7 - start_bit % 8;
                if msb_be + size > 64 {
                    return Err(bad());
                }
                // Shift that brings the LSB to bit 0 of the big-endian u64.
                (64 - msb_be - size, (msb_be + size).div_ceil(8))
            }
        };
        Ok(Self {
            name: name.to_string(),
            start_bit,
            size,
            order,
            signed,
            factor,
            offset,
            unit: unit.to_string(),
            shift,
            bytes_needed: bytes_needed as u8,
        })
    }

    fn mask(&self) -> u64 {
        if self.size == 64 {
            u64::MAX
        } else {
            (1u64 << self.size) - 1
        }
    }

    /// The raw (unscaled, sign-extended when signed) value.
    #[inline]
    pub fn raw(&self, data: &[u8; 8]) -> i128 {
        let word = match self.order {
            Order::Intel => u64::from_le_bytes(*data),
            Order::Motorola => u64::from_be_bytes(*data),
        };
        let u = (word >> self.shift) & self.mask();
        if self.signed && self.size < 64 && (u >> (self.size - 1)) & 1 == 1 {
            i128::from(u) - (1i128 << self.size)
        } else if self.signed {
            i128::from(u as i64)
        } else {
            i128::from(u)
        }
    }

    /// Physical value = raw × factor + offset.
    #[inline]
    pub fn physical(&self, data: &[u8; 8]) -> f64 {
        self.raw(data) as f64 * self.factor + self.offset
    }

    /// Writes a raw value (truncated to `size` bits) into `data`.
    pub fn put_raw(&self, data: &mut [u8; 8], raw: i128) {
        let m = self.mask();
        let u = (raw as u64) & m;
        let (mut word, to) = match self.order {
            Order::Intel => (u64::from_le_bytes(*data), 0),
            Order::Motorola => (u64::from_be_bytes(*data), 1),
        };
        word = (word & !(m << self.shift)) | (u << self.shift);
        *data = if to == 0 {
            word.to_le_bytes()
        } else {
            word.to_be_bytes()
        };
    }

    /// Writes a physical value, rounded to the nearest raw step and saturated to the raw range.
    pub fn put_physical(&self, data: &mut [u8; 8], value: f64) {
        let raw = ((value - self.offset) / self.factor).round();
        let (lo, hi) = if self.signed {
            (
                -(2f64.powi(self.size as i32 - 1)),
                2f64.powi(self.size as i32 - 1) - 1.0,
            )
        } else {
            (0.0, 2f64.powi(self.size as i32) - 1.0)
        };
        self.put_raw(data, raw.clamp(lo, hi) as i128);
    }

    /// Bytes of the frame the signal reaches into.
    pub fn bytes_needed(&self) -> usize {
        usize::from(self.bytes_needed)
    }
}

/// Integrity check declared for a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChecksumKind {
    /// Toyota: (id low byte + id high byte + length + Σ other data bytes) & 0xFF.
    Toyota,
    /// XOR of all other data bytes.
    Xor8,
}

impl ChecksumKind {
    fn compute(self, frame_id: u32, len: u8, data: &[u8; 8], skip_byte: usize) -> u8 {
        let bytes = data[..usize::from(len.min(8))]
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != skip_byte)
            .map(|(_, b)| *b);
        match self {
            ChecksumKind::Toyota => {
                let s = bytes.fold(0u32, |a, b| a + u32::from(b));
                ((frame_id & 0xFF) + ((frame_id >> 8) & 0xFF) + u32::from(len) + s) as u8
            }
            ChecksumKind::Xor8 => bytes.fold(0u8, |a, b| a ^ b),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct MessageInfo {
    id: u32,
    extended: bool,
    len: u8,
    checksum: Option<(ChecksumKind, SignalSpec)>,
    counter: Option<SignalSpec>,
}

/// Factor and offset finite, factor non-zero (the encoder divides by it), and the largest raw
/// value of `size` bits scaled stays finite.
fn check_scaling(name: &str, size: u32, factor: f64, offset: f64) -> Result<(), DbcError> {
    let err = |what, value, why| {
        Err(DbcError::Scaling {
            signal: name.to_string(),
            what,
            value,
            why,
        })
    };
    if !factor.is_finite() {
        return err("factor", factor, "is not finite");
    }
    if factor == 0.0 {
        return err("factor", factor, "is zero");
    }
    if !offset.is_finite() {
        return err("offset", offset, "is not finite");
    }
    let max_raw = 2f64.powi(size.min(64) as i32);
    if !(max_raw * factor.abs() + offset.abs()).is_finite() {
        return err(
            "factor",
            factor,
            "makes the physical value of the largest raw value overflow",
        );
    }
    Ok(())
}

fn numeric(v: &can_dbc::NumericValue) -> f64 {
    match v {
        can_dbc::NumericValue::Uint(u) => *u as f64,
        can_dbc::NumericValue::Int(i) => *i as f64,
        can_dbc::NumericValue::Double(d) => *d,
    }
}

fn convert(s: &can_dbc::Signal) -> Result<SignalSpec, DbcError> {
    for (what, v) in [("minimum", numeric(&s.min)), ("maximum", numeric(&s.max))] {
        if !v.is_finite() {
            return Err(DbcError::Scaling {
                signal: s.name.clone(),
                what,
                value: v,
                why: "is not finite",
            });
        }
    }
    SignalSpec::new(
        &s.name,
        u32::try_from(s.start_bit).map_err(|_| DbcError::Layout(s.name.clone()))?,
        u32::try_from(s.size).map_err(|_| DbcError::Layout(s.name.clone()))?,
        match s.byte_order {
            ByteOrder::LittleEndian => Order::Intel,
            ByteOrder::BigEndian => Order::Motorola,
        },
        matches!(s.value_type, ValueType::Signed),
        s.factor,
        s.offset,
        &s.unit,
    )
}

fn lookup(
    dbc_text: &str,
    message_name: &str,
    signal_name: &str,
) -> Result<(MessageInfo, SignalSpec), DbcError> {
    let dbc = Dbc::try_from(dbc_text).map_err(|e| DbcError::Parse(e.to_string()))?;
    let msg = dbc
        .messages
        .iter()
        .find(|m| m.name == message_name)
        .ok_or_else(|| DbcError::NoMessage(message_name.to_string()))?;
    let sig = msg
        .signals
        .iter()
        .find(|s| s.name == signal_name)
        .ok_or_else(|| DbcError::NoSignal {
            message: message_name.to_string(),
            signal: signal_name.to_string(),
        })?;
    let (id, extended) = match msg.id {
        MessageId::Standard(i) => (u32::from(i), false),
        MessageId::Extended(i) => (i, true),
    };
    let kind = match dbc.message_attribute(msg.id, "LandfixChecksum") {
        Some(can_dbc::AttributeValue::String(k)) => match k.as_str() {
            "toyota" => Some(ChecksumKind::Toyota),
            "xor8" => Some(ChecksumKind::Xor8),
            "none" | "" => None,
            other => return Err(DbcError::ChecksumKind(other.to_string())),
        },
        _ => None,
    };
    let checksum = match kind {
        Some(k) => {
            let s = msg
                .signals
                .iter()
                .find(|s| s.name == "CHECKSUM")
                .ok_or_else(|| DbcError::NoSignal {
                    message: message_name.to_string(),
                    signal: "CHECKSUM".to_string(),
                })?;
            Some((k, convert(s)?))
        }
        None => None,
    };
    let counter = msg
        .signals
        .iter()
        .find(|s| s.name == "COUNTER")
        .map(convert)
        .transpose()?;
    Ok((
        MessageInfo {
            id,
            extended,
            len: u8::try_from(msg.size.min(8)).unwrap_or(8),
            checksum,
            counter,
        },
        convert(sig)?,
    ))
}

/// Decodes one signal of one message from frames.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalDecoder {
    msg: MessageInfo,
    /// The signal's layout and scaling.
    pub spec: SignalSpec,
    last_counter: Option<u64>,
}

impl SignalDecoder {
    /// Loads `signal_name` of `message_name` from DBC text.
    pub fn from_dbc_str(
        dbc_text: &str,
        message_name: &str,
        signal_name: &str,
    ) -> Result<Self, DbcError> {
        let (msg, spec) = lookup(dbc_text, message_name, signal_name)?;
        Ok(Self {
            msg,
            spec,
            last_counter: None,
        })
    }

    /// CAN id this signal lives in.
    pub fn message_id(&self) -> u32 {
        self.msg.id
    }

    /// Unit from the DBC.
    pub fn unit(&self) -> &str {
        &self.spec.unit
    }

    /// Overrides (or sets) the checksum kind, e.g. for a DBC without the `LandfixChecksum`
    /// attribute (opendbc's Toyota files declare the algorithm outside the DBC).
    pub fn with_checksum(
        mut self,
        kind: Option<ChecksumKind>,
        checksum_signal: Option<SignalSpec>,
    ) -> Self {
        self.msg.checksum = match (
            kind,
            checksum_signal.or(self.msg.checksum.as_ref().map(|c| c.1.clone())),
        ) {
            (Some(k), Some(s)) => Some((k, s)),
            _ => None,
        };
        self
    }

    fn check(&self, f: &CanFrame) -> Result<(), SignalError> {
        if f.id != self.msg.id || f.extended != self.msg.extended || f.rtr || f.error {
            return Err(SignalError::WrongId);
        }
        if usize::from(f.len) < self.spec.bytes_needed() {
            return Err(SignalError::TooShort);
        }
        if let Some((kind, cs)) = &self.msg.checksum {
            let byte = (cs.start_bit / 8) as usize;
            if usize::from(f.len) <= byte {
                return Err(SignalError::TooShort);
            }
            let want = kind.compute(f.id, f.len, &f.data, byte);
            if cs.raw(&f.data) != i128::from(want) {
                return Err(SignalError::Checksum);
            }
        }
        Ok(())
    }

    /// Physical value (in the DBC's unit), or `None` for another id, a short frame or a bad
    /// checksum.
    pub fn decode(&self, f: &CanFrame) -> Option<f64> {
        self.check(f).ok()?;
        Some(self.spec.physical(&f.data)).filter(|v| v.is_finite())
    }

    /// Like [`decode`](Self::decode) with the reason for a failure, plus counter continuity when
    /// the message has a `COUNTER` signal (the value is still returned through the error-free
    /// path on the next frame; a jump is reported once).
    pub fn decode_checked(&mut self, f: &CanFrame) -> Result<f64, SignalError> {
        self.check(f)?;
        let v = self.spec.physical(&f.data);
        if !v.is_finite() {
            return Err(SignalError::NonFinite);
        }
        if let Some(c) = &self.msg.counter {
            let got = c.raw(&f.data) as u64;
            let last = self.last_counter.replace(got);
            if let Some(last) = last {
                let modulus = 1u128 << c.size;
                if u128::from(got) != (u128::from(last) + 1) % modulus {
                    return Err(SignalError::CounterJump { last, got });
                }
            }
        }
        Ok(v)
    }
}

/// Builds frames carrying one signal (the other bits zero), filling the declared checksum and
/// advancing the counter.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalEncoder {
    msg: MessageInfo,
    /// The signal's layout and scaling.
    pub spec: SignalSpec,
    counter: u64,
}

impl SignalEncoder {
    /// Loads `signal_name` of `message_name` from DBC text.
    pub fn from_dbc_str(
        dbc_text: &str,
        message_name: &str,
        signal_name: &str,
    ) -> Result<Self, DbcError> {
        let (msg, spec) = lookup(dbc_text, message_name, signal_name)?;
        Ok(Self {
            msg,
            spec,
            counter: 0,
        })
    }

    /// A frame with `value` (in the DBC's unit) encoded.
    pub fn encode(&mut self, value: f64) -> CanFrame {
        let mut f = CanFrame {
            id: self.msg.id,
            extended: self.msg.extended,
            len: self.msg.len,
            ..CanFrame::default()
        };
        self.spec.put_physical(&mut f.data, value);
        if let Some(c) = &self.msg.counter {
            c.put_raw(&mut f.data, i128::from(self.counter));
            self.counter = (self.counter + 1) % (1u64 << c.size.min(63));
        }
        if let Some((kind, cs)) = &self.msg.checksum {
            let byte = (cs.start_bit / 8) as usize;
            let v = kind.compute(f.id, f.len, &f.data, byte);
            cs.put_raw(&mut f.data, i128::from(v));
        }
        f
    }
}

/// The DBC shipped with landfix for a generic vehicle-speed frame (id 0xB4, `SPEED` km/h at
/// `47|16@0+ (0.01,0)`, Toyota-style checksum in byte 7 — the Toyota RAV4 layout).
pub const LANDFIX_VEHICLE_DBC: &str = include_str!("../../data/landfix-vehicle.dbc");
