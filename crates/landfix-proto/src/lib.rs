//! # landfix-proto: the wire formats of the vehicle's sensors
//!
//! Sans-IO streaming decoders and encoders for the devices of the paper's vehicle:
//!
//! | module | device | framing |
//! |---|---|---|
//! | [`novatel`] | NovAtel OEM4 receiver (ProPak-G2) | `AA 44 12` binary / `#…*crc32` ASCII, NovAtel CRC-32 |
//! | [`nmea`] | any NMEA 0183 talker | `$…*hh`, XOR checksum |
//! | [`ubx`] | u-blox receivers | `B5 62`, Fletcher-8 |
//! | [`kvh`] | KVH DSP-3000 fiber-optic gyro | ASCII lines / 4-byte words with sync counter + parity |
//! | [`xsens`] | Xsens MTi (Xbus) | `FA FF MID LEN … CS`, sum-to-zero |
//! | [`can`] | vehicle CAN (candump logs, slcan adapters, DBC signals) | lines |
//! | [`mcap`] | MCAP container (landfix recordings, ROS 2 bags) | records and chunks, CRC-32 |
//!
//! No serial port, no clock, no allocation per message: you feed bytes as they arrive, in any
//! chunks, and get typed messages whose fields carry their units in their names
//! (`lat_deg`, `height_msl_m`, `hor_speed_mps`, `rate_radps`, `gps_tow_s`, …).
//!
//! ```
//! use landfix_proto::{Format, Message, StreamDecoder};
//!
//! let mut dec = StreamDecoder::new(Format::Nmea);
//! let mut fixes = Vec::new();
//! // Two reads that split a sentence in the middle, with line noise in front.
//! dec.feed(b"\xff\x00$GPGGA,134658.00,5106.9792,N,11402.30", &mut |m| fixes.push(m));
//! dec.feed(b"03,W,2,09,1.0,1048.47,M,-16.27,M,08,AAAA*60\r\n", &mut |m| fixes.push(m));
//! match &fixes[0] {
//!     Message::Gga(g) => assert!((g.lat_deg.unwrap() - 51.11632).abs() < 1e-5),
//!     other => panic!("unexpected {other:?}"),
//! }
//! assert_eq!(dec.stats().bytes_skipped, 2);
//! ```
//!
//! Every framer resynchronises after garbage, counts checksum failures and never yields a frame
//! whose checksum failed; the sequence of messages does not depend on how the bytes were chunked.
//! Encoders (`novatel::encode_bestpos_binary`, `kvh::encode_binary`, `xsens::encode_mtdata2`,
//! `can::candump::write_line`, `can::dbc::SignalEncoder`, …) produce real byte streams for the
//! simulator and the tests.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod can;
pub mod detect;
mod framing;
pub mod kvh;
pub mod mcap;
pub mod nmea;
pub mod novatel;
mod text;
pub mod ubx;
pub mod xsens;

use std::fmt;
use std::str::FromStr;

use serde::Serialize;

pub use framing::FramingStats;
pub use text::{FixedVec, ShortStr};

use framing::FrameBuffer;

/// A wire format (what `landfix decode --format` names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// NovAtel OEM4 binary and ASCII logs (with NMEA pass-through).
    Novatel,
    /// NMEA 0183.
    Nmea,
    /// u-blox UBX (with NMEA pass-through).
    Ubx,
    /// KVH DSP-3000, 100 Hz ASCII variant.
    KvhAscii,
    /// KVH DSP-3000, 1000 Hz 4-byte binary variant.
    KvhBinary,
    /// Xsens Xbus (MTData2 and legacy MTData).
    Xsens,
    /// candump `-L` log.
    Candump,
    /// slcan (Lawicel) serial CAN.
    Slcan,
}

impl Format {
    /// All formats.
    pub const ALL: [Format; 8] = [
        Format::Novatel,
        Format::Nmea,
        Format::Ubx,
        Format::KvhAscii,
        Format::KvhBinary,
        Format::Xsens,
        Format::Candump,
        Format::Slcan,
    ];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Format::Novatel => "novatel",
            Format::Nmea => "nmea",
            Format::Ubx => "ubx",
            Format::KvhAscii => "kvh-ascii",
            Format::KvhBinary => "kvh-binary",
            Format::Xsens => "xsens",
            Format::Candump => "candump",
            Format::Slcan => "slcan",
        }
    }

    /// Detects the format from the first bytes of a stream (for `--format auto`) on positive
    /// evidence (see [`detect`](crate::detect)); `None` when no format has enough.
    pub fn detect(prefix: &[u8]) -> Option<Format> {
        detect::detect_among(prefix, &Format::ALL).ok()
    }

    /// Like [`detect`](Self::detect) among the two KVH variants (`--format kvh`).
    pub fn detect_kvh(prefix: &[u8]) -> Option<Format> {
        detect::detect_among(prefix, &[Format::KvhAscii, Format::KvhBinary]).ok()
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error for an unknown format name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown format {0:?} (expected novatel, nmea, ubx, kvh-ascii, kvh-binary, xsens, candump, slcan)"
)]
pub struct UnknownFormat(pub String);

impl FromStr for Format {
    type Err = UnknownFormat;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Format::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownFormat(s.to_string()))
    }
}

/// A format choice as the CLI takes it: a fixed format, `kvh` (detect which KVH variant) or
/// `auto` (detect any).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormatChoice {
    /// This format.
    Fixed(Format),
    /// One of the KVH variants, detected from the data.
    Kvh,
    /// Detected from the data.
    Auto,
}

impl FromStr for FormatChoice {
    type Err = UnknownFormat;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(FormatChoice::Auto),
            "kvh" => Ok(FormatChoice::Kvh),
            _ => s.parse().map(FormatChoice::Fixed),
        }
    }
}

impl FormatChoice {
    /// Resolves to a format using the first bytes of the stream.
    pub fn resolve(self, prefix: &[u8]) -> Option<Format> {
        self.resolve_checked(prefix).ok()
    }

    /// Like [`resolve`](Self::resolve), saying why detection found no format.
    pub fn resolve_checked(self, prefix: &[u8]) -> Result<Format, detect::Undetected> {
        match self {
            FormatChoice::Fixed(f) => Ok(f),
            FormatChoice::Kvh => {
                detect::detect_among(prefix, &[Format::KvhAscii, Format::KvhBinary])
            }
            FormatChoice::Auto => detect::detect_among(prefix, &Format::ALL),
        }
    }
}

/// One decoded message, of any format.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type")]
#[allow(clippy::large_enum_variant)]
pub enum Message {
    /// NovAtel BESTPOS.
    BestPos(novatel::BestPos),
    /// NovAtel BESTVEL.
    BestVel(novatel::BestVel),
    /// NovAtel PSRDOP.
    PsrDop(novatel::PsrDop),
    /// NovAtel INSPVA / INSPVAS.
    InsPva(novatel::InsPva),
    /// NMEA GGA.
    Gga(nmea::Gga),
    /// NMEA RMC.
    Rmc(nmea::Rmc),
    /// NMEA VTG.
    Vtg(nmea::Vtg),
    /// NMEA GSA.
    Gsa(nmea::Gsa),
    /// NMEA GST.
    Gst(nmea::Gst),
    /// NMEA HDT.
    Hdt(nmea::Hdt),
    /// UBX NAV-PVT.
    NavPvt(ubx::NavPvt),
    /// UBX NAV-DOP.
    NavDop(ubx::NavDop),
    /// UBX ESF-MEAS.
    EsfMeas(ubx::EsfMeas),
    /// UBX ESF-STATUS.
    EsfStatus(ubx::EsfStatus),
    /// KVH DSP-3000 record.
    Kvh(kvh::KvhSample),
    /// Xsens MTData2 / MTData.
    XsensData(xsens::MtData),
    /// A CAN frame (candump or slcan).
    Can(can::CanFrame),
    /// A valid frame of a type not decoded here (`id`: NovAtel message ID, UBX class<<8|id,
    /// Xbus MID, NMEA sentence type as 3 ASCII bytes, slcan first byte, CAN FD id).
    Other {
        /// Format it came in.
        format: Format,
        /// Type identifier (see above).
        id: u32,
        /// Frame length, bytes.
        len_bytes: u32,
    },
    /// A frame with a valid checksum whose content did not decode (wrong field count, bad number).
    Malformed {
        /// Format it came in.
        format: Format,
        /// Type identifier as for `Other`.
        id: u32,
        /// What was wrong.
        reason: &'static str,
    },
}

impl Message {
    /// The format this message type belongs to (used by auto-detection). KVH records report
    /// `KvhBinary` (both variants produce them); CAN frames `None` (candump and slcan both do).
    pub fn native_format(&self) -> Option<Format> {
        Some(match self {
            Message::BestPos(_) | Message::BestVel(_) | Message::PsrDop(_) | Message::InsPva(_) => {
                Format::Novatel
            }
            Message::Gga(_)
            | Message::Rmc(_)
            | Message::Vtg(_)
            | Message::Gsa(_)
            | Message::Gst(_)
            | Message::Hdt(_) => Format::Nmea,
            Message::NavPvt(_)
            | Message::NavDop(_)
            | Message::EsfMeas(_)
            | Message::EsfStatus(_) => Format::Ubx,
            Message::Kvh(_) => Format::KvhBinary,
            Message::XsensData(_) => Format::Xsens,
            Message::Can(_) => return None,
            Message::Other { format, .. } | Message::Malformed { format, .. } => *format,
        })
    }

    /// A short type name for summaries (`"BESTPOS"`, `"GGA"`, `"NAV-PVT"`, `"UBX 28-00 HNR-PVT"`).
    pub fn type_name(&self) -> String {
        let s = match self {
            Message::BestPos(_) => "BESTPOS",
            Message::BestVel(_) => "BESTVEL",
            Message::PsrDop(_) => "PSRDOP",
            Message::InsPva(_) => "INSPVA",
            Message::Gga(_) => "GGA",
            Message::Rmc(_) => "RMC",
            Message::Vtg(_) => "VTG",
            Message::Gsa(_) => "GSA",
            Message::Gst(_) => "GST",
            Message::Hdt(_) => "HDT",
            Message::NavPvt(_) => "NAV-PVT",
            Message::NavDop(_) => "NAV-DOP",
            Message::EsfMeas(_) => "ESF-MEAS",
            Message::EsfStatus(_) => "ESF-STATUS",
            Message::Kvh(_) => "KVH",
            Message::XsensData(m) if m.mid == xsens::mid::MTDATA => "MTData",
            Message::XsensData(_) => "MTData2",
            Message::Can(_) => "CAN",
            Message::Other { format, id, .. } => return other_name("", *format, *id),
            Message::Malformed { format, id, .. } => {
                return other_name("malformed ", *format, *id);
            }
        };
        s.to_string()
    }
}

fn other_name(prefix: &str, format: Format, id: u32) -> String {
    match format {
        Format::Novatel => match novatel::log_name(id as u16) {
            Some(n) => format!("{prefix}{n}"),
            None => format!("{prefix}NovAtel id {id}"),
        },
        Format::Ubx => {
            let (c, i) = ((id >> 8) as u8, id as u8);
            match ubx::message_name(c, i) {
                Some(n) => format!("{prefix}{n}"),
                None => format!("{prefix}UBX {c:02X}-{i:02X}"),
            }
        }
        Format::Nmea => {
            let n = nmea::sentence_name(id);
            format!(
                "{prefix}{}",
                String::from_utf8_lossy(&n).trim_start_matches('\0')
            )
        }
        Format::Xsens => format!("{prefix}Xbus MID 0x{id:02X}"),
        Format::Candump => format!("{prefix}CAN FD"),
        Format::Slcan => format!(
            "{prefix}slcan reply '{}'",
            char::from(id as u8).escape_default()
        ),
        Format::KvhAscii | Format::KvhBinary => format!("{prefix}KVH"),
    }
}

/// Per-format decoder settings that the byte stream itself does not carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderOptions {
    /// What the KVH ASCII variant's value means (the gyro's commanded mode; default rate).
    pub kvh_ascii_mode: kvh::KvhMode,
    /// OutputMode/OutputSettings for legacy Xsens MTData (0x32).
    pub xsens_legacy: xsens::LegacyConfig,
}

#[derive(Debug, Clone)]
enum State {
    Plain,
    KvhBinary(kvh::BinarySync),
}

/// The framer + decoder for one stream of one format.
///
/// Holds one reusable buffer for the undecided tail of the stream; `feed` never allocates once
/// the buffer has grown to the longest partial frame seen.
#[derive(Debug, Clone)]
pub struct StreamDecoder {
    format: Format,
    options: DecoderOptions,
    buf: FrameBuffer,
    state: State,
}

impl StreamDecoder {
    /// A decoder with default options.
    pub fn new(format: Format) -> Self {
        Self::with_options(format, DecoderOptions::default())
    }

    /// A decoder with explicit options (KVH ASCII mode, Xsens legacy layout).
    pub fn with_options(format: Format, options: DecoderOptions) -> Self {
        Self {
            format,
            options,
            buf: FrameBuffer::new(),
            state: match format {
                Format::KvhBinary => State::KvhBinary(kvh::BinarySync::default()),
                _ => State::Plain,
            },
        }
    }

    /// The format.
    pub fn format(&self) -> Format {
        self.format
    }

    /// Feeds bytes; calls `out` for every complete message, in stream order.
    pub fn feed(&mut self, bytes: &[u8], out: &mut impl FnMut(Message)) {
        self.run(bytes, false, out);
    }

    /// Signals the end of the stream (end of file, port closed): frames still held back behind a
    /// corrupt length field are recovered and the rest of the tail is counted as skipped. The
    /// decoder can be fed again afterwards (as a new stream).
    pub fn finish(&mut self, out: &mut impl FnMut(Message)) {
        self.run(&[], true, out);
    }

    fn run(&mut self, bytes: &[u8], eof: bool, out: &mut impl FnMut(Message)) {
        let opts = self.options;
        let buf = &mut self.buf;
        macro_rules! go {
            ($scan:expr, $on:expr) => {
                if eof {
                    buf.finish($scan, $on)
                } else {
                    buf.feed(bytes, $scan, $on)
                }
            };
        }
        match (&mut self.state, self.format) {
            (State::KvhBinary(sync), _) => go!(|d: &[u8]| sync.scan(d), |f: &[u8]| out(
                kvh::decode_binary(f)
            )),
            (_, Format::Novatel) => go!(novatel::scan, |f: &[u8]| novatel::decode(f, out)),
            (_, Format::Nmea) => go!(nmea::scan_stream, |f: &[u8]| nmea::decode(f, out)),
            (_, Format::Ubx) => go!(ubx::scan, |f: &[u8]| ubx::decode(f, out)),
            (_, Format::KvhAscii) => {
                let cache = std::cell::Cell::new(None);
                let mode = opts.kvh_ascii_mode;
                go!(
                    |d: &[u8]| kvh::scan_ascii_cached(d, &cache),
                    |f: &[u8]| out(kvh::decode_ascii_cached(f, mode, &cache))
                )
            }
            (_, Format::KvhBinary) => {}
            (_, Format::Xsens) => go!(xsens::scan, |f: &[u8]| out(xsens::decode(
                f,
                &opts.xsens_legacy
            ))),
            (_, Format::Candump) => {
                // Parse each line once: the scanner leaves it in the cell for the decoder.
                let cache = std::cell::Cell::new(None);
                go!(
                    |d: &[u8]| can::candump::scan_cached(d, &cache),
                    |f: &[u8]| out(can::candump::decode_cached(f, &cache))
                )
            }
            (_, Format::Slcan) => go!(can::slcan::scan, |f: &[u8]| out(can::slcan::decode(f))),
        }
    }

    /// Framing statistics so far.
    pub fn stats(&self) -> FramingStats {
        self.buf.stats
    }

    /// The longest run of consecutive valid frames so far (no skipped byte between them).
    pub fn longest_run(&self) -> u64 {
        self.buf.runs.longest
    }

    /// Bytes held back as the possible start of a frame (at the end of a file: an incomplete
    /// last frame).
    pub fn pending_bytes(&self) -> usize {
        self.buf.pending()
    }
}
