//! ASCII logs: `#NAMEA,port,seq,idle,time status,week,seconds,rx status,reserved,build;body*crc`.
//!
//! Body fields are counted before they are read by position: a CRC-valid line with an unexpected
//! field count (seen in a real swri test file) is reported as [`Message::Malformed`], not parsed.

use std::io::Write;

use super::enums::{port_address, port_name};
use super::{
    BestPos, BestVel, Encoding, Header, InsPva, InsStatus, PositionType, PsrDop, SolutionStatus,
    TimeStatus, crc, id, log_id,
};
use crate::Message;
use crate::framing::{parse_hex, push_hex};
use crate::text::{FixedVec, ShortStr, f64_field, u32_field};

const MAX_FIELDS: usize = 64;

fn malformed(id: u16, reason: &'static str) -> Message {
    Message::Malformed {
        format: crate::Format::Novatel,
        id: u32::from(id),
        reason,
    }
}

/// Splits into at most `MAX_FIELDS` fields; returns the count (saturating past the limit).
fn split<'a>(s: &'a [u8], out: &mut [&'a [u8]; MAX_FIELDS]) -> usize {
    let mut n = 0;
    for f in s.split(|&b| b == b',') {
        if n == MAX_FIELDS {
            return MAX_FIELDS + 1;
        }
        out[n] = f;
        n += 1;
    }
    n
}

fn f32f(f: &[u8]) -> Option<f32> {
    f64_field(f).map(|v| v as f32)
}

fn hex_u8(f: &[u8]) -> Option<u8> {
    parse_hex(f).and_then(|v| u8::try_from(v).ok())
}

/// The 10 header fields of an ASCII log.
fn parse_header(hf: &[&[u8]; MAX_FIELDS], message_id: u16) -> Option<Header> {
    let tow_s = f64_field(hf[6])?;
    Some(Header {
        message_id,
        encoding: Encoding::Ascii,
        port_address: port_address(hf[1]),
        sequence: u16::try_from(u32_field(hf[2])?).ok()?,
        idle_time_pct: f32f(hf[3])?,
        time_status: TimeStatus::from_name(hf[4])?,
        gps_week: u16::try_from(u32_field(hf[5])?).ok()?,
        gps_tow_ms: (tow_s * 1000.0).round() as u32,
        gps_tow_s: tow_s,
        receiver_status: parse_hex(hf[7])?,
        reserved: u16::try_from(parse_hex(hf[8])?).ok()?,
        sw_version: u16::try_from(u32_field(hf[9])?).ok()?,
    })
}

/// The 21 BESTPOS body fields.
fn parse_bestpos(h: Header, f: &[&[u8]; MAX_FIELDS]) -> Option<Message> {
    let stn = f[10].strip_prefix(b"\"")?.strip_suffix(b"\"")?;
    Some(Message::BestPos(BestPos {
        header: h,
        solution_status: SolutionStatus::from_name(f[0])?,
        position_type: PositionType::from_name(f[1])?,
        lat_deg: f64_field(f[2])?,
        lon_deg: f64_field(f[3])?,
        height_msl_m: f64_field(f[4])?,
        undulation_m: f32f(f[5])?,
        datum_id: if f[6] == b"WGS84" {
            61
        } else {
            u32_field(f[6])?
        },
        sigma_lat_m: f32f(f[7])?,
        sigma_lon_m: f32f(f[8])?,
        sigma_height_m: f32f(f[9])?,
        base_station_id: ShortStr::new(stn),
        diff_age_s: f32f(f[11])?,
        solution_age_s: f32f(f[12])?,
        num_svs_tracked: u8::try_from(u32_field(f[13])?).ok()?,
        num_svs_used: u8::try_from(u32_field(f[14])?).ok()?,
        num_l1_used: u8::try_from(u32_field(f[15])?).ok()?,
        num_multi_used: u8::try_from(u32_field(f[16])?).ok()?,
        reserved: hex_u8(f[17])?,
        ext_sol_status: hex_u8(f[18])?,
        galileo_beidou_sig_mask: hex_u8(f[19])?,
        gps_glonass_sig_mask: hex_u8(f[20])?,
    }))
}

pub(super) fn decode(frame: &[u8]) -> Message {
    // frame = '#' … '*' + 8 hex
    let inner = &frame[1..frame.len() - 9];
    let Some(semi) = inner.iter().position(|&b| b == b';') else {
        return malformed(0, "no ';' between header and body");
    };
    let (hdr, body) = (&inner[..semi], &inner[semi + 1..]);
    let mut hf: [&[u8]; MAX_FIELDS] = [&[]; MAX_FIELDS];
    if split(hdr, &mut hf) != 10 {
        return malformed(0, "header field count is not 10");
    }
    let name = hf[0];
    let base = name.strip_suffix(b"A").unwrap_or(name);
    let message_id = log_id(base).unwrap_or(0);
    let header = parse_header(&hf, message_id);
    let Some(h) = header else {
        return malformed(message_id, "bad header field");
    };
    let mut f: [&[u8]; MAX_FIELDS] = [&[]; MAX_FIELDS];
    let n = split(body, &mut f);
    let parsed = match message_id {
        id::BESTPOS => {
            if n != 21 {
                return malformed(message_id, "BESTPOS body field count is not 21");
            }
            parse_bestpos(h, &f)
        }
        id::BESTVEL => {
            if n != 8 {
                return malformed(message_id, "BESTVEL body field count is not 8");
            }
            (|| {
                Some(Message::BestVel(BestVel {
                    header: h,
                    solution_status: SolutionStatus::from_name(f[0])?,
                    velocity_type: PositionType::from_name(f[1])?,
                    latency_s: f32f(f[2])?,
                    diff_age_s: f32f(f[3])?,
                    hor_speed_mps: f64_field(f[4])?,
                    trk_gnd_deg: f64_field(f[5])?,
                    vert_speed_mps: f64_field(f[6])?,
                    reserved: f32f(f[7])?,
                }))
            })()
        }
        id::PSRDOP => (|| {
            if n < 7 {
                return None;
            }
            let num = u32_field(f[6])?;
            if n != 7 + num as usize {
                return None;
            }
            let mut prns = FixedVec::default();
            for p in &f[7..n] {
                prns.push(u16::try_from(u32_field(p)?).ok()?);
            }
            Some(Message::PsrDop(PsrDop {
                header: h,
                gdop: f32f(f[0])?,
                pdop: f32f(f[1])?,
                hdop: f32f(f[2])?,
                htdop: f32f(f[3])?,
                tdop: f32f(f[4])?,
                elev_cutoff_deg: f32f(f[5])?,
                num_prn: num,
                prns,
            }))
        })(),
        id::INSPVA => {
            if n != 12 {
                return malformed(message_id, "INSPVA body field count is not 12");
            }
            (|| {
                Some(Message::InsPva(InsPva {
                    header: h,
                    gps_week: u32_field(f[0])?,
                    gps_tow_s: f64_field(f[1])?,
                    lat_deg: f64_field(f[2])?,
                    lon_deg: f64_field(f[3])?,
                    height_ellipsoid_m: f64_field(f[4])?,
                    vel_north_mps: f64_field(f[5])?,
                    vel_east_mps: f64_field(f[6])?,
                    vel_up_mps: f64_field(f[7])?,
                    roll_deg: f64_field(f[8])?,
                    pitch_deg: f64_field(f[9])?,
                    azimuth_deg: f64_field(f[10])?,
                    ins_status: InsStatus::from_name(f[11])?,
                }))
            })()
        }
        _ => {
            return Message::Other {
                format: crate::Format::Novatel,
                id: u32::from(message_id),
                len_bytes: frame.len() as u32,
            };
        }
    };
    parsed.unwrap_or_else(|| malformed(message_id, "bad body field"))
}

fn enum_text<W: Write>(w: &mut W, name: Option<&str>, raw: u32) {
    let _ = match name {
        Some(n) => write!(w, "{n}"),
        None => write!(w, "{raw}"),
    };
}

/// Frames an ASCII log: writes `#NAMEA,<header from h>;<body>*<crc>\r\n` to `out`.
/// `name` is the log name without suffix (e.g. `"BESTPOS"`).
pub fn encode_ascii(h: &Header, name: &str, body: &[u8], out: &mut Vec<u8>) {
    let start = out.len();
    out.push(b'#');
    let _ = write!(
        out,
        "{name}A,{},{},{:.1},",
        port_name(h.port_address),
        h.sequence,
        h.idle_time_pct
    );
    enum_text(out, h.time_status.name(), u32::from(h.time_status.0));
    let _ = write!(
        out,
        ",{},{:.3},{:08x},{:04x},{};",
        h.gps_week,
        f64::from(h.gps_tow_ms) / 1000.0,
        h.receiver_status,
        h.reserved,
        h.sw_version
    );
    out.extend_from_slice(body);
    let c = crc::crc32(&out[start + 1..]);
    out.push(b'*');
    push_hex(out, c, 8, false);
    out.extend_from_slice(b"\r\n");
}

/// Appends BESTPOSA using NovAtel's number formats (11 decimals for lat/lon, 4 for heights and
/// σ, 3 for ages), so a decoded real log re-encodes byte for byte.
pub fn encode_bestpos_ascii(p: &BestPos, out: &mut Vec<u8>, scratch: &mut Vec<u8>) {
    scratch.clear();
    let w = &mut *scratch;
    enum_text(w, p.solution_status.name(), p.solution_status.0);
    w.push(b',');
    enum_text(w, p.position_type.name(), p.position_type.0);
    let _ = write!(
        w,
        ",{:.11},{:.11},{:.4},{:.4},",
        p.lat_deg, p.lon_deg, p.height_msl_m, p.undulation_m
    );
    if p.datum_id == 61 {
        w.extend_from_slice(b"WGS84");
    } else {
        let _ = write!(w, "{}", p.datum_id);
    }
    let _ = write!(
        w,
        ",{:.4},{:.4},{:.4},\"{}\",{:.3},{:.3},{},{},{},{},{:x},{:02x},{:02x},{:02x}",
        p.sigma_lat_m,
        p.sigma_lon_m,
        p.sigma_height_m,
        p.base_station_id.as_str(),
        p.diff_age_s,
        p.solution_age_s,
        p.num_svs_tracked,
        p.num_svs_used,
        p.num_l1_used,
        p.num_multi_used,
        p.reserved,
        p.ext_sol_status,
        p.galileo_beidou_sig_mask,
        p.gps_glonass_sig_mask
    );
    encode_ascii(&p.header, "BESTPOS", scratch, out);
}

/// Appends BESTVELA.
pub fn encode_bestvel_ascii(v: &BestVel, out: &mut Vec<u8>, scratch: &mut Vec<u8>) {
    scratch.clear();
    let w = &mut *scratch;
    enum_text(w, v.solution_status.name(), v.solution_status.0);
    w.push(b',');
    enum_text(w, v.velocity_type.name(), v.velocity_type.0);
    let _ = write!(
        w,
        ",{:.3},{:.3},{:.4},{:.6},{:.4},{:.1}",
        v.latency_s, v.diff_age_s, v.hor_speed_mps, v.trk_gnd_deg, v.vert_speed_mps, v.reserved
    );
    encode_ascii(&v.header, "BESTVEL", scratch, out);
}

/// Appends PSRDOPA.
pub fn encode_psrdop_ascii(d: &PsrDop, out: &mut Vec<u8>, scratch: &mut Vec<u8>) {
    scratch.clear();
    let w = &mut *scratch;
    let _ = write!(
        w,
        "{:.4},{:.4},{:.4},{:.4},{:.4},{:.1},{}",
        d.gdop,
        d.pdop,
        d.hdop,
        d.htdop,
        d.tdop,
        d.elev_cutoff_deg,
        d.prns.len()
    );
    for p in d.prns.as_slice() {
        let _ = write!(w, ",{p}");
    }
    encode_ascii(&d.header, "PSRDOP", scratch, out);
}

/// Appends INSPVAA (9 decimals, as SPAN prints them).
pub fn encode_inspva_ascii(p: &InsPva, out: &mut Vec<u8>, scratch: &mut Vec<u8>) {
    scratch.clear();
    let w = &mut *scratch;
    let _ = write!(
        w,
        "{},{:.9},{:.11},{:.11},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},",
        p.gps_week,
        p.gps_tow_s,
        p.lat_deg,
        p.lon_deg,
        p.height_ellipsoid_m,
        p.vel_north_mps,
        p.vel_east_mps,
        p.vel_up_mps,
        p.roll_deg,
        p.pitch_deg,
        p.azimuth_deg
    );
    enum_text(w, p.ins_status.name(), p.ins_status.0);
    encode_ascii(&p.header, "INSPVA", scratch, out);
}
