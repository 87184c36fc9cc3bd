//! Binary logs: 28-byte little-endian header (or 12-byte short header), body, CRC-32 LE.

use super::{
    BestPos, BestVel, Encoding, Header, InsPva, InsStatus, PositionType, PsrDop, SolutionStatus,
    TimeStatus, crc, id,
};
use crate::Message;
use crate::text::{FixedVec, ShortStr};

/// Little-endian field reader that yields 0 past the end instead of panicking (bodies shorter
/// than the layout are rejected before reading; this is a second line of defence).
struct Le<'a>(&'a [u8]);
impl Le<'_> {
    fn bytes<const N: usize>(&self, off: usize) -> [u8; N] {
        let mut b = [0u8; N];
        if let Some(s) = self.0.get(off..off + N) {
            b.copy_from_slice(s);
        }
        b
    }
    fn u8(&self, off: usize) -> u8 {
        self.0.get(off).copied().unwrap_or(0)
    }
    fn u16(&self, off: usize) -> u16 {
        u16::from_le_bytes(self.bytes(off))
    }
    fn u32(&self, off: usize) -> u32 {
        u32::from_le_bytes(self.bytes(off))
    }
    fn f32(&self, off: usize) -> f32 {
        f32::from_le_bytes(self.bytes(off))
    }
    fn f64(&self, off: usize) -> f64 {
        f64::from_le_bytes(self.bytes(off))
    }
}

fn other(h: &Header, len: usize) -> Message {
    Message::Other {
        format: crate::Format::Novatel,
        id: u32::from(h.message_id),
        len_bytes: len as u32,
    }
}

pub(super) fn decode(frame: &[u8]) -> Message {
    let short = frame[2] == 0x13;
    let (h, body) = if short {
        let r = Le(frame);
        let ms = r.u32(8);
        let h = Header {
            message_id: r.u16(4),
            encoding: Encoding::ShortBinary,
            port_address: 0,
            gps_week: r.u16(6),
            gps_tow_ms: ms,
            gps_tow_s: f64::from(ms) / 1000.0,
            ..Header::default()
        };
        (h, &frame[12..frame.len() - 4])
    } else {
        let r = Le(frame);
        let hlen = usize::from(frame[3]);
        let ms = r.u32(16);
        let h = Header {
            message_id: r.u16(4),
            encoding: Encoding::Binary,
            port_address: r.u8(7),
            sequence: r.u16(10),
            idle_time_pct: f32::from(r.u8(12)) * 0.5,
            time_status: TimeStatus(r.u8(13)),
            gps_week: r.u16(14),
            gps_tow_ms: ms,
            gps_tow_s: f64::from(ms) / 1000.0,
            receiver_status: r.u32(20),
            reserved: r.u16(24),
            sw_version: r.u16(26),
        };
        (h, &frame[hlen..frame.len() - 4])
    };
    let b = Le(body);
    match h.message_id {
        id::BESTPOS if body.len() >= 72 => Message::BestPos(BestPos {
            header: h,
            solution_status: SolutionStatus(b.u32(0)),
            position_type: PositionType(b.u32(4)),
            lat_deg: b.f64(8),
            lon_deg: b.f64(16),
            height_msl_m: b.f64(24),
            undulation_m: b.f32(32),
            datum_id: b.u32(36),
            sigma_lat_m: b.f32(40),
            sigma_lon_m: b.f32(44),
            sigma_height_m: b.f32(48),
            base_station_id: ShortStr::new(&body[52..56]),
            diff_age_s: b.f32(56),
            solution_age_s: b.f32(60),
            num_svs_tracked: b.u8(64),
            num_svs_used: b.u8(65),
            num_l1_used: b.u8(66),
            num_multi_used: b.u8(67),
            reserved: b.u8(68),
            ext_sol_status: b.u8(69),
            galileo_beidou_sig_mask: b.u8(70),
            gps_glonass_sig_mask: b.u8(71),
        }),
        id::BESTVEL if body.len() >= 44 => Message::BestVel(BestVel {
            header: h,
            solution_status: SolutionStatus(b.u32(0)),
            velocity_type: PositionType(b.u32(4)),
            latency_s: b.f32(8),
            diff_age_s: b.f32(12),
            hor_speed_mps: b.f64(16),
            trk_gnd_deg: b.f64(24),
            vert_speed_mps: b.f64(32),
            reserved: b.f32(40),
        }),
        id::PSRDOP if body.len() >= 28 => {
            let n = b.u32(24);
            let mut prns = FixedVec::default();
            for i in 0..(n as usize).min((body.len() - 28) / 4) {
                prns.push(b.u32(28 + 4 * i) as u16);
            }
            Message::PsrDop(PsrDop {
                header: h,
                gdop: b.f32(0),
                pdop: b.f32(4),
                hdop: b.f32(8),
                htdop: b.f32(12),
                tdop: b.f32(16),
                elev_cutoff_deg: b.f32(20),
                num_prn: n,
                prns,
            })
        }
        id::INSPVA | id::INSPVAS if body.len() >= 88 => Message::InsPva(InsPva {
            header: h,
            gps_week: b.u32(0),
            gps_tow_s: b.f64(4),
            lat_deg: b.f64(12),
            lon_deg: b.f64(20),
            height_ellipsoid_m: b.f64(28),
            vel_north_mps: b.f64(36),
            vel_east_mps: b.f64(44),
            vel_up_mps: b.f64(52),
            roll_deg: b.f64(60),
            pitch_deg: b.f64(68),
            azimuth_deg: b.f64(76),
            ins_status: InsStatus(b.u32(84)),
        }),
        _ => other(&h, frame.len()),
    }
}

/// Frames `body` as a binary log with a 28-byte header built from `h` (ID, week, ms, port,
/// status…), appending header + body + CRC to `out`. `h.gps_tow_s` is ignored; `gps_tow_ms` is
/// what goes on the wire.
pub fn encode_binary(h: &Header, body: &[u8], out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(&[0xAA, 0x44, 0x12, 28]);
    out.extend_from_slice(&h.message_id.to_le_bytes());
    out.push(0x00); // message type: binary, original message
    out.push(h.port_address);
    out.extend_from_slice(&(body.len() as u16).to_le_bytes());
    out.extend_from_slice(&h.sequence.to_le_bytes());
    out.push((h.idle_time_pct * 2.0).round().clamp(0.0, 200.0) as u8);
    out.push(h.time_status.0);
    out.extend_from_slice(&h.gps_week.to_le_bytes());
    out.extend_from_slice(&h.gps_tow_ms.to_le_bytes());
    out.extend_from_slice(&h.receiver_status.to_le_bytes());
    out.extend_from_slice(&h.reserved.to_le_bytes());
    out.extend_from_slice(&h.sw_version.to_le_bytes());
    out.extend_from_slice(body);
    let c = crc::crc32(&out[start..]);
    out.extend_from_slice(&c.to_le_bytes());
}

fn header_for(h: &Header, message_id: u16, gps_week: u16, gps_tow_ms: u32) -> Header {
    Header {
        message_id,
        gps_week,
        gps_tow_ms,
        gps_tow_s: f64::from(gps_tow_ms) / 1000.0,
        ..*h
    }
}

/// Appends BESTPOSB to `out`, stamped with GPS `week` and milliseconds of week `ms` (the rest of
/// the header comes from `p.header`: use [`Header::new`] for typical values).
pub fn encode_bestpos_binary(p: &BestPos, week: u16, ms: u32, out: &mut Vec<u8>) {
    let mut b = [0u8; 72];
    b[0..4].copy_from_slice(&p.solution_status.0.to_le_bytes());
    b[4..8].copy_from_slice(&p.position_type.0.to_le_bytes());
    b[8..16].copy_from_slice(&p.lat_deg.to_le_bytes());
    b[16..24].copy_from_slice(&p.lon_deg.to_le_bytes());
    b[24..32].copy_from_slice(&p.height_msl_m.to_le_bytes());
    b[32..36].copy_from_slice(&p.undulation_m.to_le_bytes());
    b[36..40].copy_from_slice(&p.datum_id.to_le_bytes());
    b[40..44].copy_from_slice(&p.sigma_lat_m.to_le_bytes());
    b[44..48].copy_from_slice(&p.sigma_lon_m.to_le_bytes());
    b[48..52].copy_from_slice(&p.sigma_height_m.to_le_bytes());
    let id = p.base_station_id.as_bytes();
    b[52..52 + id.len()].copy_from_slice(id);
    b[56..60].copy_from_slice(&p.diff_age_s.to_le_bytes());
    b[60..64].copy_from_slice(&p.solution_age_s.to_le_bytes());
    b[64] = p.num_svs_tracked;
    b[65] = p.num_svs_used;
    b[66] = p.num_l1_used;
    b[67] = p.num_multi_used;
    b[68] = p.reserved;
    b[69] = p.ext_sol_status;
    b[70] = p.galileo_beidou_sig_mask;
    b[71] = p.gps_glonass_sig_mask;
    encode_binary(&header_for(&p.header, id::BESTPOS, week, ms), &b, out);
}

/// Appends BESTVELB.
pub fn encode_bestvel_binary(v: &BestVel, week: u16, ms: u32, out: &mut Vec<u8>) {
    let mut b = [0u8; 44];
    b[0..4].copy_from_slice(&v.solution_status.0.to_le_bytes());
    b[4..8].copy_from_slice(&v.velocity_type.0.to_le_bytes());
    b[8..12].copy_from_slice(&v.latency_s.to_le_bytes());
    b[12..16].copy_from_slice(&v.diff_age_s.to_le_bytes());
    b[16..24].copy_from_slice(&v.hor_speed_mps.to_le_bytes());
    b[24..32].copy_from_slice(&v.trk_gnd_deg.to_le_bytes());
    b[32..40].copy_from_slice(&v.vert_speed_mps.to_le_bytes());
    b[40..44].copy_from_slice(&v.reserved.to_le_bytes());
    encode_binary(&header_for(&v.header, id::BESTVEL, week, ms), &b, out);
}

/// Appends PSRDOPB (the stored PRNs are written; `num_prn` is taken from them).
pub fn encode_psrdop_binary(d: &PsrDop, week: u16, ms: u32, out: &mut Vec<u8>) {
    let mut b = [0u8; 28 + 4 * super::PSRDOP_MAX_PRNS];
    for (i, v) in [d.gdop, d.pdop, d.hdop, d.htdop, d.tdop, d.elev_cutoff_deg]
        .iter()
        .enumerate()
    {
        b[4 * i..4 * i + 4].copy_from_slice(&v.to_le_bytes());
    }
    let prns = d.prns.as_slice();
    b[24..28].copy_from_slice(&(prns.len() as u32).to_le_bytes());
    for (i, p) in prns.iter().enumerate() {
        b[28 + 4 * i..32 + 4 * i].copy_from_slice(&u32::from(*p).to_le_bytes());
    }
    let len = 28 + 4 * prns.len();
    encode_binary(&header_for(&d.header, id::PSRDOP, week, ms), &b[..len], out);
}

/// Appends INSPVAB (long header).
pub fn encode_inspva_binary(p: &InsPva, week: u16, ms: u32, out: &mut Vec<u8>) {
    let mut b = [0u8; 88];
    b[0..4].copy_from_slice(&p.gps_week.to_le_bytes());
    let f = [
        p.gps_tow_s,
        p.lat_deg,
        p.lon_deg,
        p.height_ellipsoid_m,
        p.vel_north_mps,
        p.vel_east_mps,
        p.vel_up_mps,
        p.roll_deg,
        p.pitch_deg,
        p.azimuth_deg,
    ];
    for (i, v) in f.iter().enumerate() {
        b[4 + 8 * i..12 + 8 * i].copy_from_slice(&v.to_le_bytes());
    }
    b[84..88].copy_from_slice(&p.ins_status.0.to_le_bytes());
    encode_binary(&header_for(&p.header, id::INSPVA, week, ms), &b, out);
}
