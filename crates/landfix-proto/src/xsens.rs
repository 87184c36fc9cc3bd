//! Xsens MTi Xbus: `FA BID MID LEN [LENH LENL] data CS`, big-endian, checksum = the 8-bit sum of
//! BID..CS is zero. The framer accepts BID 0xFF (what MTi devices send to the host), which
//! also halves false syncs on 0xFA bytes inside payloads.
//!
//! - **MTData2 (0x36)** is self-describing: packets of `XDI (u16) | size (u8) | data`. Decoded:
//!   PacketCounter, SampleTimeFine (10 kHz ticks), SampleTimeCoarse, UtcTime, Temperature,
//!   Quaternion, RotationMatrix, EulerAngles (deg), Acceleration, FreeAcceleration, RateOfTurn
//!   (rad/s), MagneticField, StatusByte, StatusWord, each at any precision (XDI bits 1–0: f32,
//!   fixed 12.20, fixed 16.32, f64) and with the coordinate frame of XDI bits 3–2 recorded.
//!   Unknown XDIs are skipped by their size and counted.
//! - **Legacy MTData (0x32)** has no field IDs: its layout follows the device's OutputMode and
//!   OutputSettings, which the decoder must be given ([`LegacyConfig`]; read them from the
//!   Configuration message or set them yourself).

use serde::Serialize;

use crate::Message;
use crate::framing::Scan;

mod encode;
pub use encode::{
    encode_message, encode_mtdata_legacy, encode_mtdata2, encode_set_output_configuration,
};

/// Largest payload accepted (extended-length frames).
pub const MAX_PAYLOAD_BYTES: usize = 4096;

/// Message IDs.
pub mod mid {
    /// GoToConfig.
    pub const GO_TO_CONFIG: u8 = 0x30;
    /// GoToMeasurement.
    pub const GO_TO_MEASUREMENT: u8 = 0x10;
    /// SetOutputConfiguration (MTi 1/10/100 series).
    pub const SET_OUTPUT_CONFIGURATION: u8 = 0xC0;
    /// Legacy MTData.
    pub const MTDATA: u8 = 0x32;
    /// MTData2.
    pub const MTDATA2: u8 = 0x36;
    /// Error.
    pub const ERROR: u8 = 0x42;
}

/// MTData2 data identifiers (precision and frame bits cleared).
pub mod xdi {
    /// Temperature, °C.
    pub const TEMPERATURE: u16 = 0x0810;
    /// UTC time.
    pub const UTC_TIME: u16 = 0x1010;
    /// Packet counter (u16).
    pub const PACKET_COUNTER: u16 = 0x1020;
    /// Sample time fine (u32, 10 kHz).
    pub const SAMPLE_TIME_FINE: u16 = 0x1060;
    /// Sample time coarse (u32, s).
    pub const SAMPLE_TIME_COARSE: u16 = 0x1070;
    /// Quaternion (w, x, y, z).
    pub const QUATERNION: u16 = 0x2010;
    /// Rotation matrix (9 values).
    pub const ROTATION_MATRIX: u16 = 0x2020;
    /// Euler angles (roll, pitch, yaw), deg.
    pub const EULER_ANGLES: u16 = 0x2030;
    /// Acceleration (with gravity), m/s².
    pub const ACCELERATION: u16 = 0x4020;
    /// Free acceleration (gravity removed, local frame), m/s².
    pub const FREE_ACCELERATION: u16 = 0x4030;
    /// Rate of turn, rad/s.
    pub const RATE_OF_TURN: u16 = 0x8020;
    /// Magnetic field (normalised units).
    pub const MAGNETIC_FIELD: u16 = 0xC020;
    /// Status byte.
    pub const STATUS_BYTE: u16 = 0xE010;
    /// Status word.
    pub const STATUS_WORD: u16 = 0xE020;
}

/// Coordinate frame of orientation and vector outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CoordFrame {
    /// East-North-Up (default).
    #[default]
    Enu,
    /// North-East-Down.
    Ned,
    /// North-West-Up.
    Nwu,
}

/// Number format of an MTData2 field (XDI bits 1–0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// IEEE f32 (4 bytes).
    #[default]
    Float32,
    /// Fixed point 12.20 (i32 / 2²⁰).
    Fp1220,
    /// Fixed point 16.32 (6 bytes: 4-byte fraction, 2-byte integer).
    Fp1632,
    /// IEEE f64 (8 bytes).
    Float64,
}

impl Precision {
    fn from_bits(b: u16) -> Self {
        match b & 3 {
            0 => Precision::Float32,
            1 => Precision::Fp1220,
            2 => Precision::Fp1632,
            _ => Precision::Float64,
        }
    }
    fn bits(self) -> u16 {
        self as u16
    }
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Precision::Float32 | Precision::Fp1220 => 4,
            Precision::Fp1632 => 6,
            Precision::Float64 => 8,
        }
    }
}

/// UTC time from the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct XsensUtc {
    /// Nanoseconds of the second.
    pub nano_ns: u32,
    /// Year.
    pub year: u16,
    /// Month.
    pub month: u8,
    /// Day.
    pub day: u8,
    /// Hour.
    pub hour: u8,
    /// Minute.
    pub minute: u8,
    /// Second.
    pub second: u8,
    /// Validity flags.
    pub flags: u8,
}

/// One MTData2 (or legacy MTData) sample; every field is optional because the output
/// configuration decides what is sent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct MtData {
    /// 0x36 MTData2 or 0x32 legacy MTData.
    pub mid: u8,
    /// Packet counter (wraps at 65536).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub packet_counter: Option<u16>,
    /// Sample time fine, 10 kHz ticks (wraps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_time_fine: Option<u32>,
    /// Sample time coarse, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_time_coarse_s: Option<u32>,
    /// UTC time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub utc: Option<XsensUtc>,
    /// Temperature, °C.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature_c: Option<f64>,
    /// Orientation quaternion (w, x, y, z), sensor → `frame`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<[f64; 4]>,
    /// Rotation matrix, 9 values in transmission order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotation_matrix: Option<[f64; 9]>,
    /// Euler angles (roll, pitch, yaw), deg, relative to `frame`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub euler_deg: Option<[f64; 3]>,
    /// Calibrated acceleration incl. gravity, sensor frame, m/s².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration_mps2: Option<[f64; 3]>,
    /// Free acceleration (gravity removed), local `frame`, m/s².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_acceleration_mps2: Option<[f64; 3]>,
    /// Rate of turn, sensor frame, rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_of_turn_radps: Option<[f64; 3]>,
    /// Magnetic field, normalised units.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnetic_field: Option<[f64; 3]>,
    /// Status byte (bits 0–7 of the status word).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub status_byte: Option<u8>,
    /// Status word (bit 0 self-test, 1 filter valid, 2 GNSS fix, 8–16 clipping, 23–25 filter mode).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub status_word: Option<u32>,
    /// Coordinate frame of orientation / free acceleration (from the XDI frame bits).
    pub frame: CoordFrame,
    /// Precision used for the float fields (of the last float field seen).
    pub precision: Precision,
    /// MTData2 packets with an XDI this decoder does not know (skipped by size).
    pub unknown_packets: u8,
}

impl MtData {
    /// Filter-valid bit of the status word (trust pitch/roll only when set).
    pub fn filter_valid(&self) -> Option<bool> {
        self.status_word
            .map(|w| w & 2 != 0)
            .or(self.status_byte.map(|b| b & 2 != 0))
    }
}

/// OutputMode / OutputSettings of a legacy MTi, needed to decode MTData 0x32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LegacyConfig {
    /// OutputMode bits: 0x0001 temp, 0x0002 calibrated, 0x0004 orientation, 0x0008 auxiliary,
    /// 0x0010 position, 0x0020 velocity, 0x0800 status, 0x1000 raw GPS, 0x4000 raw.
    pub output_mode: u16,
    /// OutputSettings bits: 1–0 timestamp (bit 0 sample counter, bit 1 UTC), 3–2 orientation
    /// (00 quaternion, 01 Euler, 10 matrix), 4/5/6 disable acc/gyr/mag, 9–8 data format
    /// (00 float, 01 fixed 12.20, 10 fixed 16.32), 10/11 disable AIN1/AIN2, 31 NED.
    pub output_settings: u32,
}

impl LegacyConfig {
    /// The factory default: orientation quaternion + sample counter.
    pub const FACTORY_DEFAULT: LegacyConfig = LegacyConfig {
        output_mode: 0x0004,
        output_settings: 0x0000_0001,
    };
    /// Calibrated data + Euler orientation + sample counter (a common dead-reckoning setup).
    pub const CALIBRATED_EULER: LegacyConfig = LegacyConfig {
        output_mode: 0x0006,
        output_settings: 0x0000_0005,
    };
}

/// Checksum byte for BID..data.
pub fn checksum(bytes: &[u8]) -> u8 {
    0u8.wrapping_sub(bytes.iter().fold(0u8, |a, &b| a.wrapping_add(b)))
}

pub(crate) fn scan(d: &[u8]) -> Scan {
    if d[0] != 0xFA {
        return match d[1..].iter().position(|&b| b == 0xFA) {
            Some(i) => Scan::skip(i + 1),
            None => Scan::skip(d.len()),
        };
    }
    if d.len() < 2 {
        return Scan::Need;
    }
    if d[1] != 0xFF {
        return Scan::skip(1);
    }
    if d.len() < 4 {
        return Scan::Need;
    }
    let (hdr, len) = if d[3] == 0xFF {
        if d.len() < 6 {
            return Scan::Need;
        }
        (6, usize::from(u16::from_be_bytes([d[4], d[5]])))
    } else {
        (4, usize::from(d[3]))
    };
    if len > MAX_PAYLOAD_BYTES {
        return Scan::skip(1);
    }
    let total = hdr + len + 1;
    if d.len() < total {
        return Scan::Need;
    }
    if d[1..total].iter().fold(0u8, |a, &b| a.wrapping_add(b)) == 0 {
        Scan::Frame(total)
    } else {
        Scan::bad_checksum()
    }
}

fn be_f(d: &[u8], p: Precision) -> f64 {
    match p {
        Precision::Float32 => f64::from(f32::from_be_bytes([d[0], d[1], d[2], d[3]])),
        Precision::Fp1220 => f64::from(i32::from_be_bytes([d[0], d[1], d[2], d[3]])) / 1_048_576.0,
        Precision::Fp1632 => {
            let frac = u32::from_be_bytes([d[0], d[1], d[2], d[3]]);
            let int = i16::from_be_bytes([d[4], d[5]]);
            let v = (i64::from(int) << 32) | i64::from(frac);
            v as f64 / 4_294_967_296.0
        }
        Precision::Float64 => f64::from_be_bytes([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]]),
    }
}

fn vec_n<const N: usize>(d: &[u8], p: Precision) -> Option<[f64; N]> {
    let s = p.size();
    if d.len() != N * s {
        return None;
    }
    let mut v = [0.0; N];
    for (i, x) in v.iter_mut().enumerate() {
        *x = be_f(&d[i * s..], p);
    }
    Some(v)
}

fn frame_of(x: u16) -> CoordFrame {
    match (x >> 2) & 3 {
        1 => CoordFrame::Ned,
        2 => CoordFrame::Nwu,
        _ => CoordFrame::Enu,
    }
}

fn malformed(mid: u8, reason: &'static str) -> Message {
    Message::Malformed {
        format: crate::Format::Xsens,
        id: u32::from(mid),
        reason,
    }
}

pub(crate) fn decode(frame: &[u8], legacy: &LegacyConfig) -> Message {
    let mid_b = frame[2];
    let hdr = if frame[3] == 0xFF { 6 } else { 4 };
    let data = &frame[hdr..frame.len() - 1];
    match mid_b {
        mid::MTDATA2 => decode_mtdata2(data),
        mid::MTDATA => decode_legacy(data, legacy),
        _ => Message::Other {
            format: crate::Format::Xsens,
            id: u32::from(mid_b),
            len_bytes: frame.len() as u32,
        },
    }
}

/// Decodes an MTData2 payload.
pub fn decode_mtdata2(data: &[u8]) -> Message {
    let mut m = MtData {
        mid: mid::MTDATA2,
        ..MtData::default()
    };
    let mut i = 0;
    while i < data.len() {
        if i + 3 > data.len() {
            return malformed(mid::MTDATA2, "truncated MTData2 packet header");
        }
        let x = u16::from_be_bytes([data[i], data[i + 1]]);
        let n = usize::from(data[i + 2]);
        let Some(d) = data.get(i + 3..i + 3 + n) else {
            return malformed(mid::MTDATA2, "MTData2 packet longer than the message");
        };
        i += 3 + n;
        let p = Precision::from_bits(x);
        let base = x & 0xFFF0;
        let u32be = |d: &[u8]| u32::from_be_bytes([d[0], d[1], d[2], d[3]]);
        let ok = match base {
            xdi::PACKET_COUNTER if n == 2 => {
                m.packet_counter = Some(u16::from_be_bytes([d[0], d[1]]));
                true
            }
            xdi::SAMPLE_TIME_FINE if n == 4 => {
                m.sample_time_fine = Some(u32be(d));
                true
            }
            xdi::SAMPLE_TIME_COARSE if n == 4 => {
                m.sample_time_coarse_s = Some(u32be(d));
                true
            }
            xdi::UTC_TIME if n == 12 => {
                m.utc = Some(XsensUtc {
                    nano_ns: u32be(d),
                    year: u16::from_be_bytes([d[4], d[5]]),
                    month: d[6],
                    day: d[7],
                    hour: d[8],
                    minute: d[9],
                    second: d[10],
                    flags: d[11],
                });
                true
            }
            xdi::STATUS_BYTE if n == 1 => {
                m.status_byte = Some(d[0]);
                true
            }
            xdi::STATUS_WORD if n == 4 => {
                m.status_word = Some(u32be(d));
                true
            }
            xdi::TEMPERATURE => vec_n::<1>(d, p)
                .map(|v| m.temperature_c = Some(v[0]))
                .is_some(),
            xdi::QUATERNION => {
                m.frame = frame_of(x);
                vec_n::<4>(d, p).map(|v| m.quaternion = Some(v)).is_some()
            }
            xdi::ROTATION_MATRIX => {
                m.frame = frame_of(x);
                vec_n::<9>(d, p)
                    .map(|v| m.rotation_matrix = Some(v))
                    .is_some()
            }
            xdi::EULER_ANGLES => {
                m.frame = frame_of(x);
                vec_n::<3>(d, p).map(|v| m.euler_deg = Some(v)).is_some()
            }
            xdi::ACCELERATION => vec_n::<3>(d, p)
                .map(|v| m.acceleration_mps2 = Some(v))
                .is_some(),
            xdi::FREE_ACCELERATION => {
                m.frame = frame_of(x);
                vec_n::<3>(d, p)
                    .map(|v| m.free_acceleration_mps2 = Some(v))
                    .is_some()
            }
            xdi::RATE_OF_TURN => vec_n::<3>(d, p)
                .map(|v| m.rate_of_turn_radps = Some(v))
                .is_some(),
            xdi::MAGNETIC_FIELD => vec_n::<3>(d, p)
                .map(|v| m.magnetic_field = Some(v))
                .is_some(),
            _ => {
                m.unknown_packets = m.unknown_packets.saturating_add(1);
                true
            }
        };
        if !ok {
            return malformed(mid::MTDATA2, "MTData2 packet size does not match its XDI");
        }
        if matches!(base >> 12, 0x0 | 0x2 | 0x4 | 0x8 | 0xC) && base != xdi::TEMPERATURE {
            m.precision = p;
        }
    }
    Message::XsensData(m)
}

/// Decodes a legacy MTData payload laid out per `cfg`.
pub fn decode_legacy(data: &[u8], cfg: &LegacyConfig) -> Message {
    let mode = cfg.output_mode;
    let set = cfg.output_settings;
    let p = match (set >> 8) & 3 {
        1 => Precision::Fp1220,
        2 => Precision::Fp1632,
        _ => Precision::Float32,
    };
    let s = p.size();
    let mut m = MtData {
        mid: mid::MTDATA,
        precision: p,
        frame: if set & (1 << 31) != 0 {
            CoordFrame::Ned
        } else {
            CoordFrame::Enu
        },
        ..MtData::default()
    };
    let mut i = 0usize;
    let mut take = |n: usize| -> Option<&[u8]> {
        let r = data.get(i..i + n)?;
        i += n;
        Some(r)
    };
    let r = (|| {
        if mode & 0x4000 != 0 {
            take(20)?; // raw ADC values: not decoded
        }
        if mode & 0x1000 != 0 {
            take(44)?; // raw GPS: not decoded
        }
        if mode & 0x0001 != 0 {
            m.temperature_c = Some(vec_n::<1>(take(s)?, p)?[0]);
        }
        if mode & 0x0002 != 0 {
            if set & 0x10 == 0 {
                m.acceleration_mps2 = Some(vec_n::<3>(take(3 * s)?, p)?);
            }
            if set & 0x20 == 0 {
                m.rate_of_turn_radps = Some(vec_n::<3>(take(3 * s)?, p)?);
            }
            if set & 0x40 == 0 {
                m.magnetic_field = Some(vec_n::<3>(take(3 * s)?, p)?);
            }
        }
        if mode & 0x0004 != 0 {
            match (set >> 2) & 3 {
                0 => m.quaternion = Some(vec_n::<4>(take(4 * s)?, p)?),
                1 => m.euler_deg = Some(vec_n::<3>(take(3 * s)?, p)?),
                _ => m.rotation_matrix = Some(vec_n::<9>(take(9 * s)?, p)?),
            }
        }
        if mode & 0x0008 != 0 {
            if set & (1 << 10) == 0 {
                take(2)?;
            }
            if set & (1 << 11) == 0 {
                take(2)?;
            }
        }
        if mode & 0x0010 != 0 {
            take(3 * s)?; // position LLA (MTi-G): not decoded
        }
        if mode & 0x0020 != 0 {
            take(3 * s)?; // velocity (MTi-G): not decoded
        }
        if mode & 0x0800 != 0 {
            m.status_byte = Some(take(1)?[0]);
        }
        if set & 1 != 0 {
            let c = take(2)?;
            m.packet_counter = Some(u16::from_be_bytes([c[0], c[1]]));
        }
        if set & 2 != 0 {
            let d = take(12)?;
            m.utc = Some(XsensUtc {
                nano_ns: u32::from_be_bytes([d[0], d[1], d[2], d[3]]),
                year: u16::from_be_bytes([d[4], d[5]]),
                month: d[6],
                day: d[7],
                hour: d[8],
                minute: d[9],
                second: d[10],
                flags: d[11],
            });
        }
        Some(())
    })();
    if r.is_none() || i != data.len() {
        return malformed(
            mid::MTDATA,
            "MTData length does not match the configured output",
        );
    }
    Message::XsensData(m)
}
