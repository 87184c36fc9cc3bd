//! u-blox UBX: `B5 62 class id len(u16 LE) payload ck_a ck_b` with the 8-bit Fletcher checksum
//! over class..payload.
//!
//! Decoded: NAV-PVT (01 07), NAV-DOP (01 04), ESF-MEAS (10 02), ESF-STATUS (10 10). Every other
//! message is framed and checked and reported as [`Message::Other`] with `id = class << 8 | id`
//! ([`message_name`] knows the common names). u-blox ports also emit NMEA (`$GNTXT` start-up
//! banners, or NMEA output enabled alongside UBX), so `$` sentences are passed to the NMEA decoder.
//!
//! Why not the `ublox` crate (0.10)? Its parser drops skipped bytes without counting them, while
//! `FramingStats` (bytes skipped, resyncs) feed auto-detection and the live health; its NMEA
//! branch hands out unchecked bytes up to CR LF and clears its buffer past 82 characters, where
//! ours frames and checksums NMEA with the shared framer (longer NovAtel-style sentences, the
//! same messages however the bytes are chunked); it can build ESF-MEAS but not NAV-PVT, NAV-DOP or
//! ESF-STATUS, which the simulator and tests encode; and it would add chrono, bitflags,
//! num-traits and a proc-macro crate for four fixed layouts. Re-evaluated in docs/decisions.md,
//! "ublox 0.10 re-evaluated".
//!
//! Time: `gps_tow_ms` (iTOW) is GPS time of week in ms; NAV-PVT's `year..second + nano_ns` is UTC.
//! ESF-MEAS `time_tag_ms` is the receiver's *sensor* time tag (ms, its own epoch), not GPS time.

use serde::{Serialize, Serializer, ser::SerializeMap};

use crate::Message;
use crate::framing::Scan;
use crate::text::FixedVec;

/// Largest payload accepted (a corrupt length beyond this is a false sync, not a 64 KiB wait).
pub const MAX_PAYLOAD_BYTES: usize = 8 * 1024;

/// (class, id) of the decoded messages.
pub mod id {
    /// NAV-PVT.
    pub const NAV_PVT: (u8, u8) = (0x01, 0x07);
    /// NAV-DOP.
    pub const NAV_DOP: (u8, u8) = (0x01, 0x04);
    /// ESF-MEAS.
    pub const ESF_MEAS: (u8, u8) = (0x10, 0x02);
    /// ESF-STATUS.
    pub const ESF_STATUS: (u8, u8) = (0x10, 0x10);
}

/// Name of a UBX message (`"NAV-PVT"`), for the common ones.
pub fn message_name(class: u8, id: u8) -> Option<&'static str> {
    Some(match (class, id) {
        (0x01, 0x01) => "NAV-POSECEF",
        (0x01, 0x02) => "NAV-POSLLH",
        (0x01, 0x03) => "NAV-STATUS",
        (0x01, 0x04) => "NAV-DOP",
        (0x01, 0x07) => "NAV-PVT",
        (0x01, 0x11) => "NAV-VELECEF",
        (0x01, 0x12) => "NAV-VELNED",
        (0x01, 0x20) => "NAV-TIMEGPS",
        (0x01, 0x21) => "NAV-TIMEUTC",
        (0x01, 0x35) => "NAV-SAT",
        (0x01, 0x3D) => "NAV-EELL",
        (0x01, 0x61) => "NAV-EOE",
        (0x05, 0x00) => "ACK-NAK",
        (0x05, 0x01) => "ACK-ACK",
        (0x0A, 0x04) => "MON-VER",
        (0x10, 0x02) => "ESF-MEAS",
        (0x10, 0x03) => "ESF-RAW",
        (0x10, 0x10) => "ESF-STATUS",
        (0x10, 0x14) => "ESF-ALG",
        (0x10, 0x15) => "ESF-INS",
        (0x28, 0x00) => "HNR-PVT",
        (0x28, 0x01) => "HNR-ATT",
        (0x28, 0x02) => "HNR-INS",
        _ => return None,
    })
}

/// 8-bit Fletcher checksum (ck_a, ck_b) over `data`.
#[inline]
pub fn checksum(data: &[u8]) -> (u8, u8) {
    let (mut a, mut b) = (0u8, 0u8);
    for &x in data {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    (a, b)
}

/// NAV-PVT: navigation position velocity time solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct NavPvt {
    /// GPS time of week of the navigation epoch, ms.
    pub gps_tow_ms: u32,
    /// UTC year.
    pub year: u16,
    /// UTC month 1–12.
    pub month: u8,
    /// UTC day 1–31.
    pub day: u8,
    /// UTC hour.
    pub hour: u8,
    /// UTC minute.
    pub minute: u8,
    /// UTC second (0–60).
    pub second: u8,
    /// Validity flags: bit 0 validDate, 1 validTime, 2 fullyResolved, 3 validMag.
    pub valid: u8,
    /// Time accuracy estimate, ns.
    pub time_acc_ns: u32,
    /// Fraction of second, ns (−1e9..1e9), added to `second`.
    pub nano_ns: i32,
    /// 0 no fix, 1 DR only, 2 2D, 3 3D, 4 GNSS + DR, 5 time only.
    pub fix_type: u8,
    /// bit 0 gnssFixOK, 1 diffSoln, 5 headVehValid, 6–7 carrSoln (1 float, 2 fixed).
    pub flags: u8,
    /// flags2 (confirmed date/time bits).
    pub flags2: u8,
    /// Satellites used.
    pub num_sv: u8,
    /// Longitude, deg.
    pub lon_deg: f64,
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Height above the WGS-84 ellipsoid, m.
    pub height_ellipsoid_m: f64,
    /// Height above mean sea level, m.
    pub height_msl_m: f64,
    /// Horizontal accuracy estimate, m.
    pub h_acc_m: f64,
    /// Vertical accuracy estimate, m.
    pub v_acc_m: f64,
    /// NED north velocity, m/s.
    pub vel_north_mps: f64,
    /// NED east velocity, m/s.
    pub vel_east_mps: f64,
    /// NED down velocity, m/s.
    pub vel_down_mps: f64,
    /// Ground speed (2-D), m/s.
    pub ground_speed_mps: f64,
    /// Heading of motion (2-D), deg from true north, clockwise.
    pub head_mot_deg: f64,
    /// Speed accuracy estimate, m/s.
    pub speed_acc_mps: f64,
    /// Heading accuracy estimate, deg.
    pub head_acc_deg: f64,
    /// Position DOP.
    pub pdop: f64,
    /// Heading of vehicle, deg (valid when flags bit 5).
    pub head_veh_deg: f64,
    /// Magnetic declination, deg.
    pub mag_dec_deg: f64,
    /// Magnetic declination accuracy, deg.
    pub mag_acc_deg: f64,
}

/// NAV-DOP: dilution of precision (values × 0.01 on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct NavDop {
    /// GPS time of week, ms.
    pub gps_tow_ms: u32,
    /// Geometric DOP.
    pub gdop: f64,
    /// Position DOP.
    pub pdop: f64,
    /// Time DOP.
    pub tdop: f64,
    /// Vertical DOP.
    pub vdop: f64,
    /// Horizontal DOP.
    pub hdop: f64,
    /// Northing DOP.
    pub ndop: f64,
    /// Easting DOP.
    pub edop: f64,
}

/// One ESF-MEAS data word: a 6-bit data type and a 24-bit field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EsfMeasItem {
    /// u-blox data type (5 gyro z, 13 gyro y, 14 gyro x, 12 gyro temp, 16/17/18 accel x/y/z,
    /// 6–9 wheel ticks FL/FR/RL/RR, 10 single tick, 11 speed).
    pub data_type: u8,
    /// The raw 24-bit data field.
    pub data_field: u32,
}

/// Physical value of an ESF-MEAS item.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EsfValue {
    /// Angular rate about sensor axis 0 = x, 1 = y, 2 = z, rad/s.
    GyroRadps(usize, f64),
    /// Specific force along axis 0/1/2, m/s².
    AccelMps2(usize, f64),
    /// Gyro temperature, °C.
    GyroTempC(f64),
    /// Wheel tick count (wheel 0 FL, 1 FR, 2 RL, 3 RR, 4 single tick), and backward flag.
    WheelTicks(usize, u32, bool),
    /// Speed, m/s.
    SpeedMps(f64),
    /// Any other type: the raw field.
    Raw(u32),
}

fn sext24(v: u32) -> i32 {
    ((v << 8) as i32) >> 8
}

impl EsfMeasItem {
    /// Converts with u-blox's scale factors (gyro 2⁻¹² deg/s, accel 2⁻¹⁰ m/s², temp 0.01 °C,
    /// speed 0.001 m/s).
    pub fn value(&self) -> EsfValue {
        let s = f64::from(sext24(self.data_field));
        match self.data_type {
            14 => EsfValue::GyroRadps(0, (s / 4096.0).to_radians()),
            13 => EsfValue::GyroRadps(1, (s / 4096.0).to_radians()),
            5 => EsfValue::GyroRadps(2, (s / 4096.0).to_radians()),
            16..=18 => EsfValue::AccelMps2(usize::from(self.data_type - 16), s / 1024.0),
            12 => EsfValue::GyroTempC(s * 0.01),
            6..=10 => EsfValue::WheelTicks(
                usize::from(self.data_type - 6),
                self.data_field & 0x7F_FFFF,
                self.data_field & 0x80_0000 != 0,
            ),
            11 => EsfValue::SpeedMps(s * 0.001),
            _ => EsfValue::Raw(self.data_field),
        }
    }
}

impl Serialize for EsfMeasItem {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        const AX: [&str; 3] = ["x", "y", "z"];
        let mut m = s.serialize_map(Some(3))?;
        m.serialize_entry("data_type", &self.data_type)?;
        match self.value() {
            EsfValue::GyroRadps(a, v) => m.serialize_entry(&format!("gyro_{}_radps", AX[a]), &v)?,
            EsfValue::AccelMps2(a, v) => m.serialize_entry(&format!("accel_{}_mps2", AX[a]), &v)?,
            EsfValue::GyroTempC(v) => m.serialize_entry("gyro_temp_c", &v)?,
            EsfValue::WheelTicks(w, t, back) => {
                m.serialize_entry("wheel", &w)?;
                m.serialize_entry("ticks", &t)?;
                m.serialize_entry("backward", &back)?;
            }
            EsfValue::SpeedMps(v) => m.serialize_entry("speed_mps", &v)?,
            EsfValue::Raw(v) => m.serialize_entry("raw", &v)?,
        }
        m.end()
    }
}

/// ESF-MEAS: external sensor (IMU, wheel) measurements.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct EsfMeas {
    /// Sensor time tag, ms (receiver's sensor clock, not GPS time).
    pub time_tag_ms: u32,
    /// Flags (bits 0–1 timeMarkSent, 2 timeMarkEdge, 3 calibTtagValid, 11–15 numMeas).
    pub flags: u16,
    /// Data provider ID.
    pub provider_id: u16,
    /// Measurements (at most 31: numMeas is 5 bits).
    pub items: FixedVec<EsfMeasItem, 31>,
    /// Calibrated time tag, ms, when flags bit 3 is set.
    pub calib_ttag_ms: Option<u32>,
}

/// One sensor entry of ESF-STATUS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct EsfSensorStatus {
    /// Sensor data type (same numbering as ESF-MEAS).
    pub sensor_type: u8,
    /// Used in the fusion.
    pub used: bool,
    /// Ready.
    pub ready: bool,
    /// Calibration status 0 not calibrated, 1 calibrating, 2/3 calibrated.
    pub calib_status: u8,
    /// Time status 0 none, 1 first byte, 2 event input, 3 time tag.
    pub time_status: u8,
    /// Observation frequency, Hz.
    pub freq_hz: u8,
    /// Fault bits (badMeas, badTTag, missingMeas, noisyMeas).
    pub faults: u8,
}

/// ESF-STATUS: sensor fusion status.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct EsfStatus {
    /// GPS time of week, ms.
    pub gps_tow_ms: u32,
    /// Message version.
    pub version: u8,
    /// Fusion mode: 0 initialising, 1 fusion, 2 suspended, 3 disabled.
    pub fusion_mode: u8,
    /// Number of sensors as transmitted.
    pub num_sens: u8,
    /// The sensors (first 32).
    pub sensors: FixedVec<EsfSensorStatus, 32>,
}

/// Scanner for a UBX stream (with NMEA pass-through).
pub(crate) fn scan(d: &[u8]) -> Scan {
    match d[0] {
        0xB5 => scan_ubx(d),
        b'$' => crate::nmea::scan(d),
        b'\r' | b'\n' => Scan::Ignore(1),
        _ => match d[1..]
            .iter()
            .position(|&b| matches!(b, 0xB5 | b'$' | b'\r' | b'\n'))
        {
            Some(i) => Scan::skip(i + 1),
            None => Scan::skip(d.len()),
        },
    }
}

fn scan_ubx(d: &[u8]) -> Scan {
    if d.len() < 2 {
        return Scan::Need;
    }
    if d[1] != 0x62 {
        return Scan::skip(1);
    }
    if d.len() < 6 {
        return Scan::Need;
    }
    let len = usize::from(u16::from_le_bytes([d[4], d[5]]));
    // Known fixed sizes of the decoded messages (and the bound) reject false syncs early, so a
    // corrupt length does not make the framer wait.
    let plausible = match (d[2], d[3]) {
        id::NAV_PVT => len == 92,
        id::NAV_DOP => len == 18,
        id::ESF_MEAS => len >= 8 && len % 4 == 0 && len <= 8 + 4 * 32,
        id::ESF_STATUS => len >= 16 && len % 4 == 0,
        _ => true,
    };
    if len > MAX_PAYLOAD_BYTES || !plausible {
        return Scan::skip(1);
    }
    let total = 8 + len;
    if d.len() < total {
        return Scan::Need;
    }
    let (a, b) = checksum(&d[2..6 + len]);
    if a == d[6 + len] && b == d[7 + len] {
        Scan::Frame(total)
    } else {
        Scan::bad_checksum()
    }
}

struct Le<'a>(&'a [u8]);
impl Le<'_> {
    fn b<const N: usize>(&self, o: usize) -> [u8; N] {
        let mut x = [0u8; N];
        if let Some(s) = self.0.get(o..o + N) {
            x.copy_from_slice(s);
        }
        x
    }
    fn u8(&self, o: usize) -> u8 {
        self.0.get(o).copied().unwrap_or(0)
    }
    fn u16(&self, o: usize) -> u16 {
        u16::from_le_bytes(self.b(o))
    }
    fn i16(&self, o: usize) -> i16 {
        i16::from_le_bytes(self.b(o))
    }
    fn u32(&self, o: usize) -> u32 {
        u32::from_le_bytes(self.b(o))
    }
    fn i32(&self, o: usize) -> i32 {
        i32::from_le_bytes(self.b(o))
    }
}

/// Decodes one frame accepted by [`scan`].
pub(crate) fn decode(frame: &[u8], out: &mut dyn FnMut(Message)) {
    if frame[0] == b'$' {
        return crate::nmea::decode(frame, out);
    }
    out(decode_ubx(frame));
}

/// The 92-byte NAV-PVT payload (length checked by the caller).
fn nav_pvt(r: &Le<'_>) -> NavPvt {
    NavPvt {
        gps_tow_ms: r.u32(0),
        year: r.u16(4),
        month: r.u8(6),
        day: r.u8(7),
        hour: r.u8(8),
        minute: r.u8(9),
        second: r.u8(10),
        valid: r.u8(11),
        time_acc_ns: r.u32(12),
        nano_ns: r.i32(16),
        fix_type: r.u8(20),
        flags: r.u8(21),
        flags2: r.u8(22),
        num_sv: r.u8(23),
        lon_deg: f64::from(r.i32(24)) * 1e-7,
        lat_deg: f64::from(r.i32(28)) * 1e-7,
        height_ellipsoid_m: f64::from(r.i32(32)) * 1e-3,
        height_msl_m: f64::from(r.i32(36)) * 1e-3,
        h_acc_m: f64::from(r.u32(40)) * 1e-3,
        v_acc_m: f64::from(r.u32(44)) * 1e-3,
        vel_north_mps: f64::from(r.i32(48)) * 1e-3,
        vel_east_mps: f64::from(r.i32(52)) * 1e-3,
        vel_down_mps: f64::from(r.i32(56)) * 1e-3,
        ground_speed_mps: f64::from(r.i32(60)) * 1e-3,
        head_mot_deg: f64::from(r.i32(64)) * 1e-5,
        speed_acc_mps: f64::from(r.u32(68)) * 1e-3,
        head_acc_deg: f64::from(r.u32(72)) * 1e-5,
        pdop: f64::from(r.u16(76)) * 0.01,
        head_veh_deg: f64::from(r.i32(84)) * 1e-5,
        mag_dec_deg: f64::from(r.i16(88)) * 1e-2,
        mag_acc_deg: f64::from(r.u16(90)) * 1e-2,
    }
}

fn decode_ubx(frame: &[u8]) -> Message {
    let (class, mid) = (frame[2], frame[3]);
    let p = &frame[6..frame.len() - 2];
    let r = Le(p);
    let full_id = u32::from(class) << 8 | u32::from(mid);
    let malformed = |reason| Message::Malformed {
        format: crate::Format::Ubx,
        id: full_id,
        reason,
    };
    match (class, mid) {
        id::NAV_PVT => {
            if p.len() < 92 {
                return malformed("NAV-PVT shorter than 92 bytes");
            }
            Message::NavPvt(nav_pvt(&r))
        }
        id::NAV_DOP => {
            if p.len() < 18 {
                return malformed("NAV-DOP shorter than 18 bytes");
            }
            let d = |o| f64::from(r.u16(o)) * 0.01;
            Message::NavDop(NavDop {
                gps_tow_ms: r.u32(0),
                gdop: d(4),
                pdop: d(6),
                tdop: d(8),
                vdop: d(10),
                hdop: d(12),
                ndop: d(14),
                edop: d(16),
            })
        }
        id::ESF_MEAS => {
            if p.len() < 8 {
                return malformed("ESF-MEAS shorter than 8 bytes");
            }
            let flags = r.u16(4);
            let n = usize::from(flags >> 11);
            let has_calib = flags & 0x08 != 0;
            if p.len() < 8 + 4 * n + if has_calib { 4 } else { 0 } {
                return malformed("ESF-MEAS shorter than numMeas requires");
            }
            let mut items = FixedVec::default();
            for i in 0..n {
                let w = r.u32(8 + 4 * i);
                items.push(EsfMeasItem {
                    data_type: ((w >> 24) & 0x3F) as u8,
                    data_field: w & 0xFF_FFFF,
                });
            }
            Message::EsfMeas(EsfMeas {
                time_tag_ms: r.u32(0),
                flags,
                provider_id: r.u16(6),
                items,
                calib_ttag_ms: has_calib.then(|| r.u32(8 + 4 * n)),
            })
        }
        id::ESF_STATUS => {
            if p.len() < 16 {
                return malformed("ESF-STATUS shorter than 16 bytes");
            }
            let n = usize::from(r.u8(15));
            if p.len() < 16 + 4 * n {
                return malformed("ESF-STATUS shorter than numSens requires");
            }
            let mut sensors = FixedVec::default();
            for i in 0..n {
                let o = 16 + 4 * i;
                let (s1, s2) = (r.u8(o), r.u8(o + 1));
                sensors.push(EsfSensorStatus {
                    sensor_type: s1 & 0x3F,
                    used: s1 & 0x40 != 0,
                    ready: s1 & 0x80 != 0,
                    calib_status: s2 & 0x03,
                    time_status: (s2 >> 2) & 0x03,
                    freq_hz: r.u8(o + 2),
                    faults: r.u8(o + 3),
                });
            }
            Message::EsfStatus(EsfStatus {
                gps_tow_ms: r.u32(0),
                version: r.u8(4),
                fusion_mode: r.u8(12),
                num_sens: n as u8,
                sensors,
            })
        }
        _ => Message::Other {
            format: crate::Format::Ubx,
            id: full_id,
            len_bytes: frame.len() as u32,
        },
    }
}

// ---------------------------------------------------------------- encoders

/// Frames a UBX message: sync, class, id, length, payload, checksum.
pub fn encode_frame(class: u8, id: u8, payload: &[u8], out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(&[0xB5, 0x62, class, id]);
    out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    out.extend_from_slice(payload);
    let (a, b) = checksum(&out[start + 2..]);
    out.push(a);
    out.push(b);
}

fn r32(v: f64, scale: f64) -> [u8; 4] {
    ((v / scale).round() as i32).to_le_bytes()
}
fn ru32(v: f64, scale: f64) -> [u8; 4] {
    ((v / scale).round() as u32).to_le_bytes()
}

/// Appends a NAV-PVT frame (values are rounded to the wire resolution: 1e-7 deg, 1 mm, 1 mm/s).
pub fn encode_nav_pvt(v: &NavPvt, out: &mut Vec<u8>) {
    let mut p = [0u8; 92];
    p[0..4].copy_from_slice(&v.gps_tow_ms.to_le_bytes());
    p[4..6].copy_from_slice(&v.year.to_le_bytes());
    p[6] = v.month;
    p[7] = v.day;
    p[8] = v.hour;
    p[9] = v.minute;
    p[10] = v.second;
    p[11] = v.valid;
    p[12..16].copy_from_slice(&v.time_acc_ns.to_le_bytes());
    p[16..20].copy_from_slice(&v.nano_ns.to_le_bytes());
    p[20] = v.fix_type;
    p[21] = v.flags;
    p[22] = v.flags2;
    p[23] = v.num_sv;
    p[24..28].copy_from_slice(&r32(v.lon_deg, 1e-7));
    p[28..32].copy_from_slice(&r32(v.lat_deg, 1e-7));
    p[32..36].copy_from_slice(&r32(v.height_ellipsoid_m, 1e-3));
    p[36..40].copy_from_slice(&r32(v.height_msl_m, 1e-3));
    p[40..44].copy_from_slice(&ru32(v.h_acc_m, 1e-3));
    p[44..48].copy_from_slice(&ru32(v.v_acc_m, 1e-3));
    p[48..52].copy_from_slice(&r32(v.vel_north_mps, 1e-3));
    p[52..56].copy_from_slice(&r32(v.vel_east_mps, 1e-3));
    p[56..60].copy_from_slice(&r32(v.vel_down_mps, 1e-3));
    p[60..64].copy_from_slice(&r32(v.ground_speed_mps, 1e-3));
    p[64..68].copy_from_slice(&r32(v.head_mot_deg, 1e-5));
    p[68..72].copy_from_slice(&ru32(v.speed_acc_mps, 1e-3));
    p[72..76].copy_from_slice(&ru32(v.head_acc_deg, 1e-5));
    p[76..78].copy_from_slice(&((v.pdop / 0.01).round() as u16).to_le_bytes());
    p[84..88].copy_from_slice(&r32(v.head_veh_deg, 1e-5));
    p[88..90].copy_from_slice(&((v.mag_dec_deg / 0.01).round() as i16).to_le_bytes());
    p[90..92].copy_from_slice(&((v.mag_acc_deg / 0.01).round() as u16).to_le_bytes());
    encode_frame(id::NAV_PVT.0, id::NAV_PVT.1, &p, out);
}

/// Appends a NAV-DOP frame.
pub fn encode_nav_dop(d: &NavDop, out: &mut Vec<u8>) {
    let mut p = [0u8; 18];
    p[0..4].copy_from_slice(&d.gps_tow_ms.to_le_bytes());
    for (i, v) in [d.gdop, d.pdop, d.tdop, d.vdop, d.hdop, d.ndop, d.edop]
        .iter()
        .enumerate()
    {
        p[4 + 2 * i..6 + 2 * i].copy_from_slice(&((v / 0.01).round() as u16).to_le_bytes());
    }
    encode_frame(id::NAV_DOP.0, id::NAV_DOP.1, &p, out);
}

/// Builds an ESF-MEAS item from a physical value in SI units (gyro rad/s, accel m/s², speed m/s),
/// rounding to the 24-bit field's resolution.
pub fn esf_item(data_type: u8, value_si: f64) -> EsfMeasItem {
    let raw = match data_type {
        5 | 13 | 14 => value_si.to_degrees() * 4096.0,
        16..=18 => value_si * 1024.0,
        12 => value_si / 0.01,
        11 => value_si / 0.001,
        _ => value_si,
    };
    let raw = (raw.round() as i64).clamp(-(1 << 23), (1 << 23) - 1) as i32;
    EsfMeasItem {
        data_type,
        data_field: (raw as u32) & 0xFF_FFFF,
    }
}

/// Appends an ESF-MEAS frame (numMeas is taken from `m.items`).
pub fn encode_esf_meas(m: &EsfMeas, out: &mut Vec<u8>) {
    let n = m.items.len();
    let mut p = [0u8; 8 + 4 * 31 + 4];
    p[0..4].copy_from_slice(&m.time_tag_ms.to_le_bytes());
    let mut flags = (m.flags & 0x07FF & !0x08) | ((n as u16) << 11);
    if m.calib_ttag_ms.is_some() {
        flags |= 0x08;
    }
    p[4..6].copy_from_slice(&flags.to_le_bytes());
    p[6..8].copy_from_slice(&m.provider_id.to_le_bytes());
    for (i, it) in m.items.as_slice().iter().enumerate() {
        let w = (u32::from(it.data_type & 0x3F) << 24) | (it.data_field & 0xFF_FFFF);
        p[8 + 4 * i..12 + 4 * i].copy_from_slice(&w.to_le_bytes());
    }
    let mut len = 8 + 4 * n;
    if let Some(c) = m.calib_ttag_ms {
        p[len..len + 4].copy_from_slice(&c.to_le_bytes());
        len += 4;
    }
    encode_frame(id::ESF_MEAS.0, id::ESF_MEAS.1, &p[..len], out);
}

/// Appends an ESF-STATUS frame.
pub fn encode_esf_status(s: &EsfStatus, out: &mut Vec<u8>) {
    let n = s.sensors.len();
    let mut p = [0u8; 16 + 4 * 32];
    p[0..4].copy_from_slice(&s.gps_tow_ms.to_le_bytes());
    p[4] = s.version;
    p[12] = s.fusion_mode;
    p[15] = n as u8;
    for (i, x) in s.sensors.as_slice().iter().enumerate() {
        let o = 16 + 4 * i;
        p[o] = (x.sensor_type & 0x3F) | (u8::from(x.used) << 6) | (u8::from(x.ready) << 7);
        p[o + 1] = (x.calib_status & 3) | ((x.time_status & 3) << 2);
        p[o + 2] = x.freq_hz;
        p[o + 3] = x.faults;
    }
    encode_frame(id::ESF_STATUS.0, id::ESF_STATUS.1, &p[..16 + 4 * n], out);
}
