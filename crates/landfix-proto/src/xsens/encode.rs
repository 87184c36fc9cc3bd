//! Xbus encoders: framed messages, MTData2, legacy MTData and SetOutputConfiguration, for the
//! simulator and the tests.

use super::{CoordFrame, LegacyConfig, MtData, Precision, checksum, mid, xdi};

/// Frames an Xbus message to the host (BID 0xFF), using the extended length when needed.
pub fn encode_message(mid_byte: u8, data: &[u8], out: &mut Vec<u8>) {
    let start = out.len();
    out.extend_from_slice(&[0xFA, 0xFF, mid_byte]);
    if data.len() >= 0xFF {
        out.push(0xFF);
        out.extend_from_slice(&(data.len() as u16).to_be_bytes());
    } else {
        out.push(data.len() as u8);
    }
    out.extend_from_slice(data);
    let cs = checksum(&out[start + 1..]);
    out.push(cs);
}

fn put_f(out: &mut Vec<u8>, v: f64, p: Precision) {
    match p {
        Precision::Float32 => out.extend_from_slice(&(v as f32).to_be_bytes()),
        Precision::Fp1220 => {
            out.extend_from_slice(&((v * 1_048_576.0).round() as i32).to_be_bytes())
        }
        Precision::Fp1632 => {
            let r = (v * 4_294_967_296.0).round() as i64;
            out.extend_from_slice(&(r as u32).to_be_bytes());
            out.extend_from_slice(&((r >> 32) as i16).to_be_bytes());
        }
        Precision::Float64 => out.extend_from_slice(&v.to_be_bytes()),
    }
}

fn put_packet(out: &mut Vec<u8>, x: u16, vals: &[f64], p: Precision, frame: CoordFrame) {
    let fbits = match frame {
        CoordFrame::Enu => 0,
        CoordFrame::Ned => 4,
        CoordFrame::Nwu => 8,
    };
    out.extend_from_slice(&(x | fbits | p.bits()).to_be_bytes());
    out.push((vals.len() * p.size()) as u8);
    for &v in vals {
        put_f(out, v, p);
    }
}

/// Appends an MTData2 message holding every field present in `m`, floats at `m.precision`
/// (orientation and free acceleration tagged with `m.frame`). `scratch` is reused.
pub fn encode_mtdata2(m: &MtData, out: &mut Vec<u8>, scratch: &mut Vec<u8>) {
    scratch.clear();
    let w = &mut *scratch;
    let p = m.precision;
    if let Some(c) = m.packet_counter {
        w.extend_from_slice(&xdi::PACKET_COUNTER.to_be_bytes());
        w.push(2);
        w.extend_from_slice(&c.to_be_bytes());
    }
    if let Some(t) = m.sample_time_fine {
        w.extend_from_slice(&xdi::SAMPLE_TIME_FINE.to_be_bytes());
        w.push(4);
        w.extend_from_slice(&t.to_be_bytes());
    }
    if let Some(t) = m.sample_time_coarse_s {
        w.extend_from_slice(&xdi::SAMPLE_TIME_COARSE.to_be_bytes());
        w.push(4);
        w.extend_from_slice(&t.to_be_bytes());
    }
    if let Some(u) = m.utc {
        w.extend_from_slice(&xdi::UTC_TIME.to_be_bytes());
        w.push(12);
        w.extend_from_slice(&u.nano_ns.to_be_bytes());
        w.extend_from_slice(&u.year.to_be_bytes());
        w.extend_from_slice(&[u.month, u.day, u.hour, u.minute, u.second, u.flags]);
    }
    if let Some(t) = m.temperature_c {
        put_packet(w, xdi::TEMPERATURE, &[t], p, CoordFrame::Enu);
    }
    if let Some(q) = m.quaternion {
        put_packet(w, xdi::QUATERNION, &q, p, m.frame);
    }
    if let Some(r) = m.rotation_matrix {
        put_packet(w, xdi::ROTATION_MATRIX, &r, p, m.frame);
    }
    if let Some(e) = m.euler_deg {
        put_packet(w, xdi::EULER_ANGLES, &e, p, m.frame);
    }
    if let Some(a) = m.acceleration_mps2 {
        put_packet(w, xdi::ACCELERATION, &a, p, CoordFrame::Enu);
    }
    if let Some(a) = m.free_acceleration_mps2 {
        put_packet(w, xdi::FREE_ACCELERATION, &a, p, m.frame);
    }
    if let Some(g) = m.rate_of_turn_radps {
        put_packet(w, xdi::RATE_OF_TURN, &g, p, CoordFrame::Enu);
    }
    if let Some(b) = m.magnetic_field {
        put_packet(w, xdi::MAGNETIC_FIELD, &b, p, CoordFrame::Enu);
    }
    if let Some(s) = m.status_byte {
        w.extend_from_slice(&xdi::STATUS_BYTE.to_be_bytes());
        w.push(1);
        w.push(s);
    }
    if let Some(s) = m.status_word {
        w.extend_from_slice(&xdi::STATUS_WORD.to_be_bytes());
        w.push(4);
        w.extend_from_slice(&s.to_be_bytes());
    }
    encode_message(mid::MTDATA2, scratch, out);
}

/// Appends a legacy MTData message laid out per `cfg` (fields the config requests but `m` lacks
/// are sent as zeros; raw, GPS, auxiliary, position and velocity blocks as zeros).
pub fn encode_mtdata_legacy(
    m: &MtData,
    cfg: &LegacyConfig,
    out: &mut Vec<u8>,
    scratch: &mut Vec<u8>,
) {
    scratch.clear();
    let w = &mut *scratch;
    let (mode, set) = (cfg.output_mode, cfg.output_settings);
    let p = match (set >> 8) & 3 {
        1 => Precision::Fp1220,
        2 => Precision::Fp1632,
        _ => Precision::Float32,
    };
    let put = |w: &mut Vec<u8>, vals: &[f64]| {
        for &v in vals {
            put_f(w, v, p);
        }
    };
    if mode & 0x4000 != 0 {
        w.extend_from_slice(&[0; 20]);
    }
    if mode & 0x1000 != 0 {
        w.extend_from_slice(&[0; 44]);
    }
    if mode & 0x0001 != 0 {
        put(w, &[m.temperature_c.unwrap_or(0.0)]);
    }
    if mode & 0x0002 != 0 {
        if set & 0x10 == 0 {
            put(w, &m.acceleration_mps2.unwrap_or_default());
        }
        if set & 0x20 == 0 {
            put(w, &m.rate_of_turn_radps.unwrap_or_default());
        }
        if set & 0x40 == 0 {
            put(w, &m.magnetic_field.unwrap_or_default());
        }
    }
    if mode & 0x0004 != 0 {
        match (set >> 2) & 3 {
            0 => put(w, &m.quaternion.unwrap_or([1.0, 0.0, 0.0, 0.0])),
            1 => put(w, &m.euler_deg.unwrap_or_default()),
            _ => put(w, &m.rotation_matrix.unwrap_or_default()),
        }
    }
    if mode & 0x0008 != 0 {
        if set & (1 << 10) == 0 {
            w.extend_from_slice(&[0; 2]);
        }
        if set & (1 << 11) == 0 {
            w.extend_from_slice(&[0; 2]);
        }
    }
    if mode & 0x0010 != 0 {
        put(w, &[0.0; 3]);
    }
    if mode & 0x0020 != 0 {
        put(w, &[0.0; 3]);
    }
    if mode & 0x0800 != 0 {
        w.push(m.status_byte.unwrap_or(0));
    }
    if set & 1 != 0 {
        w.extend_from_slice(&m.packet_counter.unwrap_or(0).to_be_bytes());
    }
    if set & 2 != 0 {
        let u = m.utc.unwrap_or_default();
        w.extend_from_slice(&u.nano_ns.to_be_bytes());
        w.extend_from_slice(&u.year.to_be_bytes());
        w.extend_from_slice(&[u.month, u.day, u.hour, u.minute, u.second, u.flags]);
    }
    encode_message(mid::MTDATA, scratch, out);
}

/// Appends SetOutputConfiguration (0xC0): `(xdi, rate_hz)` pairs; rate 0xFFFF = every packet.
pub fn encode_set_output_configuration(items: &[(u16, u16)], out: &mut Vec<u8>) {
    let mut d = [0u8; 4 * 32];
    let n = items.len().min(32);
    for (i, (x, r)) in items.iter().take(n).enumerate() {
        d[4 * i..4 * i + 2].copy_from_slice(&x.to_be_bytes());
        d[4 * i + 2..4 * i + 4].copy_from_slice(&r.to_be_bytes());
    }
    encode_message(mid::SET_OUTPUT_CONFIGURATION, &d[..4 * n], out);
}
