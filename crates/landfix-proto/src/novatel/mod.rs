//! NovAtel OEM4 logs (ProPak-G2): binary (`AA 44 12`, 28-byte header), short binary (`AA 44 13`,
//! 12-byte header) and ASCII (`#NAME,header;body*crc32`).
//!
//! Decoded logs: BESTPOS (42), BESTVEL (99), PSRDOP (174), INSPVA (507) and INSPVAS (508, short
//! header, same body). Every other log is framed, CRC-checked and reported as
//! [`crate::Message::Other`] with its ID.
//!
//! Time: every log carries GPS week + milliseconds of week in its header; [`Header::gps_tow_s`] is
//! that time in seconds. BESTVEL's velocity is valid at `gps_tow_s - latency_s`. PSRDOP is logged
//! *on change* (about once a minute), not at the position rate: the consumer holds the last value.
//!
//! Heights: BESTPOS `height_msl_m` is above mean sea level; the ellipsoidal height is
//! `height_msl_m + undulation_m` ([`BestPos::height_ellipsoid_m`]). INSPVA's height is ellipsoidal.
//!
//! A port configured for NovAtel logs often carries NMEA sentences too (`GPGGA` logs); the framer
//! passes `$` sentences to the NMEA decoder, so one stream decoder sees both.

mod ascii;
mod binary;
pub mod crc;
mod enums;

pub use ascii::{
    encode_ascii, encode_bestpos_ascii, encode_bestvel_ascii, encode_inspva_ascii,
    encode_psrdop_ascii,
};
pub use binary::{
    encode_bestpos_binary, encode_bestvel_binary, encode_binary, encode_inspva_binary,
    encode_psrdop_binary,
};
pub use enums::{InsStatus, PositionType, SolutionStatus, TimeStatus};

use serde::Serialize;

use crate::framing::Scan;
use crate::text::{FixedVec, ShortStr};

/// Message IDs.
pub mod id {
    /// BESTPOS.
    pub const BESTPOS: u16 = 42;
    /// BESTVEL.
    pub const BESTVEL: u16 = 99;
    /// PSRDOP.
    pub const PSRDOP: u16 = 174;
    /// INSPVA.
    pub const INSPVA: u16 = 507;
    /// INSPVAS (short header).
    pub const INSPVAS: u16 = 508;
}

/// Log name for a message ID (the decoded ones plus a few common others), without the A/B suffix.
pub fn log_name(message_id: u16) -> Option<&'static str> {
    Some(match message_id {
        37 => "VERSION",
        42 => "BESTPOS",
        43 => "RANGE",
        47 => "PSRPOS",
        83 => "TRACKSTAT",
        93 => "RXSTATUS",
        99 => "BESTVEL",
        100 => "PSRVEL",
        101 => "TIME",
        174 => "PSRDOP",
        241 => "BESTXYZ",
        507 => "INSPVA",
        508 => "INSPVAS",
        1163 => "PSRDOP2",
        _ => return None,
    })
}

fn log_id(name: &[u8]) -> Option<u16> {
    Some(match name {
        b"VERSION" => 37,
        b"BESTPOS" => 42,
        b"RANGE" => 43,
        b"PSRPOS" => 47,
        b"TRACKSTAT" => 83,
        b"RXSTATUS" => 93,
        b"BESTVEL" => 99,
        b"PSRVEL" => 100,
        b"TIME" => 101,
        b"PSRDOP" => 174,
        b"BESTXYZ" => 241,
        b"INSPVA" => 507,
        b"INSPVAS" => 508,
        b"PSRDOP2" => 1163,
        _ => return None,
    })
}

/// How the log arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Encoding {
    /// `AA 44 12` binary with the 28-byte header.
    #[default]
    Binary,
    /// `AA 44 13` binary with the 12-byte short header (INSPVAS etc.).
    ShortBinary,
    /// `#…*crc` ASCII.
    Ascii,
}

/// The log header (binary and ASCII carry the same fields; the short header only week + ms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Header {
    /// Message ID (42 BESTPOS, …).
    pub message_id: u16,
    /// Binary / short binary / ASCII.
    pub encoding: Encoding,
    /// Port address byte (0x20 = COM1, 0x40 COM2, 0x60 COM3).
    pub port_address: u8,
    /// Sequence number (counts down within multi-part logs).
    pub sequence: u16,
    /// Receiver idle time, percent (binary byte / 2).
    pub idle_time_pct: f32,
    /// Quality of the GPS time in this header.
    pub time_status: TimeStatus,
    /// GPS week number (not rolled over; OEM4 reports the full week).
    pub gps_week: u16,
    /// GPS milliseconds of week, as transmitted.
    pub gps_tow_ms: u32,
    /// GPS time of week, s (= `gps_tow_ms / 1000`).
    pub gps_tow_s: f64,
    /// Receiver status bit field.
    pub receiver_status: u32,
    /// Reserved u16 (printed in hex in ASCII; differs per log type).
    pub reserved: u16,
    /// Receiver software build.
    pub sw_version: u16,
}

/// Seconds in a GPS week.
pub const SECONDS_PER_WEEK: f64 = 604_800.0;

impl Header {
    /// Continuous GPS time of the header, s since the GPS epoch (1980-01-06 00:00:00 UTC, no leap
    /// seconds) = week × 604 800 + ms / 1000.
    pub fn gps_time_s(&self) -> f64 {
        f64::from(self.gps_week) * SECONDS_PER_WEEK + f64::from(self.gps_tow_ms) / 1000.0
    }

    /// A header with the given ID and time; other fields at typical values (COM1, FINESTEERING).
    pub fn new(message_id: u16, gps_week: u16, gps_tow_ms: u32) -> Self {
        Self {
            message_id,
            encoding: Encoding::Binary,
            port_address: 0x20,
            sequence: 0,
            idle_time_pct: 50.0,
            time_status: TimeStatus::FINESTEERING,
            gps_week,
            gps_tow_ms,
            gps_tow_s: f64::from(gps_tow_ms) / 1000.0,
            receiver_status: 0,
            reserved: 0,
            sw_version: 0,
        }
    }
}

/// BESTPOS (42): best available position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct BestPos {
    /// Log header (time, port, …).
    pub header: Header,
    /// Solution status (0 = computed; anything else: do not use).
    pub solution_status: SolutionStatus,
    /// Position type (SINGLE, PSRDIFF, NARROW_INT, …).
    pub position_type: PositionType,
    /// WGS-84 latitude, deg.
    pub lat_deg: f64,
    /// WGS-84 longitude, deg.
    pub lon_deg: f64,
    /// Height above mean sea level (geoid), m.
    pub height_msl_m: f64,
    /// Geoid undulation (ellipsoid − geoid), m.
    pub undulation_m: f32,
    /// Datum ID (61 = WGS84).
    pub datum_id: u32,
    /// 1σ latitude error, m.
    pub sigma_lat_m: f32,
    /// 1σ longitude error, m.
    pub sigma_lon_m: f32,
    /// 1σ height error, m.
    pub sigma_height_m: f32,
    /// Base station ID.
    pub base_station_id: ShortStr<4>,
    /// Differential age, s.
    pub diff_age_s: f32,
    /// Solution age, s.
    pub solution_age_s: f32,
    /// Satellites tracked.
    pub num_svs_tracked: u8,
    /// Satellites used in the solution.
    pub num_svs_used: u8,
    /// L1 satellites used ("#GPSL1").
    pub num_l1_used: u8,
    /// Multi-frequency satellites used ("#L2").
    pub num_multi_used: u8,
    /// Reserved byte.
    pub reserved: u8,
    /// Extended solution status (0 on OEM4).
    pub ext_sol_status: u8,
    /// Galileo/BeiDou signal mask.
    pub galileo_beidou_sig_mask: u8,
    /// GPS/GLONASS signal mask.
    pub gps_glonass_sig_mask: u8,
}

impl BestPos {
    /// Ellipsoidal (WGS-84) height, m = MSL height + undulation.
    pub fn height_ellipsoid_m(&self) -> f64 {
        self.height_msl_m + f64::from(self.undulation_m)
    }
}

/// BESTVEL (99): best available velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct BestVel {
    /// Log header.
    pub header: Header,
    /// Solution status.
    pub solution_status: SolutionStatus,
    /// Velocity type (e.g. DOPPLER_VELOCITY).
    pub velocity_type: PositionType,
    /// Latency, s: the velocity is valid at header time − latency.
    pub latency_s: f32,
    /// Differential age, s.
    pub diff_age_s: f32,
    /// Horizontal speed over ground, m/s.
    pub hor_speed_mps: f64,
    /// Track over ground, deg from true north, clockwise.
    pub trk_gnd_deg: f64,
    /// Vertical speed, m/s, positive up.
    pub vert_speed_mps: f64,
    /// Reserved f32.
    pub reserved: f32,
}

/// Maximum PRNs kept from a PSRDOP log (the rest are counted in `num_prn` but not stored).
pub const PSRDOP_MAX_PRNS: usize = 32;

/// PSRDOP (174): pseudorange DOP, logged on change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct PsrDop {
    /// Log header.
    pub header: Header,
    /// Geometric DOP.
    pub gdop: f32,
    /// Position DOP (9999 until computed).
    pub pdop: f32,
    /// Horizontal DOP.
    pub hdop: f32,
    /// Horizontal + time DOP.
    pub htdop: f32,
    /// Time DOP.
    pub tdop: f32,
    /// Elevation cut-off angle, deg.
    pub elev_cutoff_deg: f32,
    /// Number of PRNs used (as transmitted).
    pub num_prn: u32,
    /// The first [`PSRDOP_MAX_PRNS`] PRNs.
    pub prns: FixedVec<u16, PSRDOP_MAX_PRNS>,
}

impl PsrDop {
    /// Vertical DOP = sqrt(PDOP² − HDOP²) (NovAtel's definition).
    pub fn vdop(&self) -> f64 {
        let p = f64::from(self.pdop);
        let h = f64::from(self.hdop);
        (p * p - h * h).max(0.0).sqrt()
    }
}

/// INSPVA (507) / INSPVAS (508): SPAN INS position, velocity, attitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct InsPva {
    /// Log header (short header for INSPVAS: only week + ms are meaningful).
    pub header: Header,
    /// GPS week of the solution.
    pub gps_week: u32,
    /// GPS seconds of week of the solution, s.
    pub gps_tow_s: f64,
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Longitude, deg.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_ellipsoid_m: f64,
    /// North velocity, m/s.
    pub vel_north_mps: f64,
    /// East velocity, m/s.
    pub vel_east_mps: f64,
    /// Up velocity, m/s.
    pub vel_up_mps: f64,
    /// Roll, deg (right-handed about the vehicle's forward axis).
    pub roll_deg: f64,
    /// Pitch, deg.
    pub pitch_deg: f64,
    /// Azimuth (heading), deg from true north, clockwise.
    pub azimuth_deg: f64,
    /// INS status.
    pub ins_status: InsStatus,
}

/// Scans for a NovAtel binary, short-binary or ASCII log, or (delegated) an NMEA sentence.
pub(crate) fn scan(data: &[u8]) -> Scan {
    match data[0] {
        0xAA => scan_binary(data),
        b'#' => scan_ascii(data),
        b'$' => crate::nmea::scan(data),
        b'\r' | b'\n' => Scan::Ignore(1),
        _ => match data[1..]
            .iter()
            .position(|&b| matches!(b, 0xAA | b'#' | b'$' | b'\r' | b'\n'))
        {
            Some(i) => Scan::skip(i + 1),
            None => Scan::skip(data.len()),
        },
    }
}

/// Largest frame accepted; a corrupt length beyond this is treated as a false sync.
pub const MAX_FRAME_BYTES: usize = 16 * 1024;
const MAX_ASCII_BYTES: usize = 8 * 1024;

fn scan_binary(d: &[u8]) -> Scan {
    if d.len() < 3 {
        return if d.len() < 2 || d[1] == 0x44 {
            Scan::Need
        } else {
            Scan::skip(1)
        };
    }
    if d[1] != 0x44 || (d[2] != 0x12 && d[2] != 0x13) {
        return Scan::skip(1);
    }
    let short = d[2] == 0x13;
    let total = if short {
        if d.len() < 4 {
            return Scan::Need;
        }
        if d.len() >= 6 && !plausible_body_len(u16::from_le_bytes([d[4], d[5]]), usize::from(d[3]))
        {
            return Scan::skip(1);
        }
        12 + usize::from(d[3]) + 4
    } else {
        if d.len() < 10 {
            return Scan::Need;
        }
        let hlen = usize::from(d[3]);
        // OEM4 writes 28; allow a little growth but reject what cannot be a header, so a false
        // sync does not make the framer wait for a bogus length.
        if !(28..=64).contains(&hlen) {
            return Scan::skip(1);
        }
        let id = u16::from_le_bytes([d[4], d[5]]);
        let len = usize::from(u16::from_le_bytes([d[8], d[9]]));
        if !plausible_body_len(id, len) {
            return Scan::skip(1);
        }
        hlen + len + 4
    };
    if total > MAX_FRAME_BYTES {
        return Scan::skip(1);
    }
    if d.len() < total {
        return Scan::Need;
    }
    let body_end = total - 4;
    let want = u32::from_le_bytes([
        d[body_end],
        d[body_end + 1],
        d[body_end + 2],
        d[body_end + 3],
    ]);
    if crc::crc32(&d[..body_end]) == want {
        Scan::Frame(total)
    } else {
        Scan::bad_checksum()
    }
}

/// Body lengths of the decoded logs are fixed (PSRDOP: 28 + 4 per PRN); others only bounded.
fn plausible_body_len(id: u16, len: usize) -> bool {
    match id {
        id::BESTPOS => len == 72,
        id::BESTVEL => len == 44,
        id::INSPVA | id::INSPVAS => len == 88,
        id::PSRDOP => len >= 28 && (len - 28).is_multiple_of(4) && len <= 28 + 4 * 128,
        _ => len <= MAX_FRAME_BYTES,
    }
}

fn scan_ascii(d: &[u8]) -> Scan {
    // `#` … `*` + 8 hex digits. The CR LF after it is consumed by `scan` as ignorable.
    let limit = d.len().min(MAX_ASCII_BYTES);
    let Some(star) = d[1..limit]
        .iter()
        .position(|&b| b == b'*' || b == b'#' || b == b'\n' || b == b'$')
        .map(|i| i + 1)
    else {
        return if d.len() >= MAX_ASCII_BYTES {
            Scan::skip(1)
        } else {
            Scan::Need
        };
    };
    if d[star] != b'*' {
        return Scan::skip(1);
    }
    if d.len() < star + 9 {
        return Scan::Need;
    }
    let Some(want) = crate::framing::parse_hex(&d[star + 1..star + 9]) else {
        return Scan::skip(1);
    };
    if crc::crc32(&d[1..star]) != want {
        return Scan::bad_checksum();
    }
    Scan::Frame(star + 9)
}

/// Decodes one frame that [`scan`] accepted.
pub(crate) fn decode(frame: &[u8], out: &mut dyn FnMut(crate::Message)) {
    match frame[0] {
        0xAA => out(binary::decode(frame)),
        b'#' => out(ascii::decode(frame)),
        b'$' => crate::nmea::decode(frame, out),
        _ => {}
    }
}
