//! CAN: DBC bit extraction (Intel/Motorola, signed, factor/offset), checksums and counters,
//! candump and slcan framing, and the golden test on comma2k19's real RAV4 frames.

mod common;
use common::*;
use landfix_proto::can::dbc::{
    ChecksumKind, LANDFIX_VEHICLE_DBC, Order, SignalDecoder, SignalEncoder, SignalError, SignalSpec,
};
use landfix_proto::can::{CanFrame, candump, slcan};
use landfix_proto::{DecoderOptions, Format, Message};
use proptest::prelude::*;

const TOYOTA_DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: XXX

BO_ 170 WHEEL_SPEEDS: 8 XXX
 SG_ WHEEL_SPEED_FR : 7|16@0+ (0.01,-67.67) [0|250] "km/h" XXX
 SG_ WHEEL_SPEED_FL : 23|16@0+ (0.01,-67.67) [0|250] "km/h" XXX
 SG_ WHEEL_SPEED_RR : 39|16@0+ (0.01,-67.67) [0|250] "km/h" XXX
 SG_ WHEEL_SPEED_RL : 55|16@0+ (0.01,-67.67) [0|250] "km/h" XXX

BO_ 180 SPEED: 8 XXX
 SG_ ENCODER : 39|8@0+ (1,0) [0|255] "" XXX
 SG_ SPEED : 47|16@0+ (0.01,0) [0|250] "km/h" XXX
 SG_ CHECKSUM : 63|8@0+ (1,0) [0|255] "" XXX

BO_ 865 PCM_CRUISE: 8 XXX
 SG_ ACCEL_NET : 48|16@1+ (0.0002,-6.5536) [-3|3] "m/s^2" XXX
 SG_ SIGNED_INTEL : 8|12@1- (0.5,0) [0|0] "" XXX
 SG_ SIGNED_MOTO : 7|6@0- (1,0) [0|0] "" XXX
 SG_ COUNTER : 24|4@1+ (1,0) [0|15] "" XXX
 SG_ CHECKSUM : 39|8@0+ (1,0) [0|255] "" XXX

BA_DEF_ BO_ "LandfixChecksum" STRING ;
BA_ "LandfixChecksum" BO_ 865 "xor8";
"#;

#[test]
fn documented_frames_decode() {
    // (46408.584954) can0 0B4#000000001D0B7A5E → SPEED 29.38 km/h, checksum 0x5E (Toyota).
    let f = CanFrame::new(0xB4, false, &hex("000000001D0B7A5E"));
    let sp = SignalDecoder::from_dbc_str(LANDFIX_VEHICLE_DBC, "VEHICLE_SPEED", "SPEED").unwrap();
    assert_eq!(sp.unit(), "km/h");
    assert!((sp.decode(&f).unwrap() - 29.38).abs() < 1e-9);
    let mut bad = f;
    bad.data[3] = 1;
    assert_eq!(sp.decode(&bad), None, "checksum must reject");
    // 0AA#25B525B525A0258D → FR 28.86, FL 28.86, RR 28.65, RL 28.46 km/h (Motorola with offset).
    let f = CanFrame::new(0xAA, false, &hex("25B525B525A0258D"));
    for (sig, want) in [
        ("WHEEL_SPEED_FR", 28.86),
        ("WHEEL_SPEED_FL", 28.86),
        ("WHEEL_SPEED_RR", 28.65),
        ("WHEEL_SPEED_RL", 28.46),
    ] {
        let d = SignalDecoder::from_dbc_str(TOYOTA_DBC, "WHEEL_SPEEDS", sig).unwrap();
        assert!((d.decode(&f).unwrap() - want).abs() < 1e-9, "{sig}");
    }
    // Intel: data[6..8] = 00 80 → 32768 × 0.0002 − 6.5536 = 0.
    let d = SignalDecoder::from_dbc_str(TOYOTA_DBC, "PCM_CRUISE", "ACCEL_NET").unwrap();
    let mut enc = SignalEncoder::from_dbc_str(TOYOTA_DBC, "PCM_CRUISE", "ACCEL_NET").unwrap();
    let f = enc.encode(0.0);
    assert_eq!(d.decode(&f), Some(0.0));
    assert_eq!(d.spec.raw(&f.data), 32768);
    assert_eq!(f.data[6..8], [0x00, 0x80]);
}

#[test]
fn bit_extraction_edge_cases() {
    // Motorola start 7 size 16 = big-endian u16 of bytes 0-1; Intel start 0 size 16 = LE u16.
    let data = [0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC, 0xDE, 0xF0];
    let m = SignalSpec::new("m", 7, 16, Order::Motorola, false, 1.0, 0.0, "").unwrap();
    let i = SignalSpec::new("i", 0, 16, Order::Intel, false, 1.0, 0.0, "").unwrap();
    assert_eq!((m.raw(&data), i.raw(&data)), (0x1234, 0x3412));
    // Motorola across bytes from the middle of a byte: start 3, size 12 → bits 3..0 of byte 0
    // then all of byte 1: 0x2 then 0x34 → 0x234.
    let m = SignalSpec::new("m", 3, 12, Order::Motorola, false, 1.0, 0.0, "").unwrap();
    assert_eq!(m.raw(&data), 0x234);
    // Intel from bit 4, size 12 → (LE u64 >> 4) & 0xFFF = 0x341.
    let i = SignalSpec::new("i", 4, 12, Order::Intel, false, 1.0, 0.0, "").unwrap();
    assert_eq!(i.raw(&data), 0x341);
    // Signed: 12-bit Intel 0xFFF = -1; factor before offset.
    let s = SignalSpec::new("s", 0, 12, Order::Intel, true, 0.5, 10.0, "").unwrap();
    let mut d = [0u8; 8];
    s.put_raw(&mut d, -1);
    assert_eq!(d[..2], [0xFF, 0x0F]);
    assert_eq!(s.physical(&d), 10.0 - 0.5);
    // Full 64-bit signals both orders.
    let i64s = SignalSpec::new("w", 0, 64, Order::Intel, false, 1.0, 0.0, "").unwrap();
    assert_eq!(i64s.raw(&data) as u64, u64::from_le_bytes(data));
    let m64 = SignalSpec::new("w", 7, 64, Order::Motorola, false, 1.0, 0.0, "").unwrap();
    assert_eq!(m64.raw(&data) as u64, u64::from_be_bytes(data));
    // Layouts that leave the frame are errors, not panics.
    assert!(SignalSpec::new("x", 60, 8, Order::Intel, false, 1.0, 0.0, "").is_err());
    assert!(SignalSpec::new("x", 56, 16, Order::Motorola, false, 1.0, 0.0, "").is_err());
    assert!(SignalSpec::new("x", 0, 0, Order::Intel, false, 1.0, 0.0, "").is_err());
}

#[test]
fn counter_and_xor_checksum_are_checked() {
    let mut enc = SignalEncoder::from_dbc_str(TOYOTA_DBC, "PCM_CRUISE", "SIGNED_INTEL").unwrap();
    let mut dec = SignalDecoder::from_dbc_str(TOYOTA_DBC, "PCM_CRUISE", "SIGNED_INTEL").unwrap();
    let frames: Vec<CanFrame> = (0..20).map(|i| enc.encode(f64::from(i) - 10.0)).collect();
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(dec.decode_checked(f), Ok(i as f64 - 10.0));
    }
    // Skipping a frame is a counter jump; a corrupted byte is a checksum failure.
    let skipped = enc.encode(1.0);
    let next = enc.encode(2.0);
    let _ = skipped;
    assert!(matches!(
        dec.decode_checked(&next),
        Err(SignalError::CounterJump { .. })
    ));
    let mut c = enc.encode(3.0);
    c.data[1] ^= 0x20;
    assert_eq!(dec.decode_checked(&c), Err(SignalError::Checksum));
    assert_eq!(
        dec.decode_checked(&CanFrame::new(0x123, false, &[0; 8])),
        Err(SignalError::WrongId)
    );
    assert_eq!(
        dec.decode_checked(&CanFrame::new(865, false, &[0; 1])),
        Err(SignalError::TooShort)
    );
    // Signed Motorola 6-bit at start 7: bits 7..2 of byte 0.
    let m = SignalDecoder::from_dbc_str(TOYOTA_DBC, "PCM_CRUISE", "SIGNED_MOTO").unwrap();
    assert_eq!(m.spec.raw(&[0b1111_1100, 0, 0, 0, 0, 0, 0, 0]), -1);
    assert_eq!(m.spec.raw(&[0b0111_1100, 0, 0, 0, 0, 0, 0, 0]), 31);
    // A DBC without the attribute can get the checksum by option (opendbc's Toyota files).
    let plain = SignalDecoder::from_dbc_str(TOYOTA_DBC, "SPEED", "SPEED").unwrap();
    let cs = SignalSpec::new("CHECKSUM", 63, 8, Order::Motorola, false, 1.0, 0.0, "").unwrap();
    let checked = plain
        .clone()
        .with_checksum(Some(ChecksumKind::Toyota), Some(cs));
    let mut f = CanFrame::new(0xB4, false, &hex("000000001D0B7A5E"));
    f.data[7] = 0;
    assert!(plain.decode(&f).is_some());
    assert!(checked.decode(&f).is_none());
}

#[test]
fn missing_names_and_bad_dbc_are_errors() {
    assert!(SignalDecoder::from_dbc_str(TOYOTA_DBC, "NOPE", "SPEED").is_err());
    assert!(SignalDecoder::from_dbc_str(TOYOTA_DBC, "SPEED", "NOPE").is_err());
    assert!(SignalDecoder::from_dbc_str("BO_ x", "SPEED", "SPEED").is_err());
}

/// The comma2k19 raw CAN arrays: one frame per row.
struct RawCan {
    t_s: Vec<f64>,
    src: Vec<i64>,
    address: Vec<i64>,
    data: Vec<[u8; 8]>,
}

fn raw_can() -> RawCan {
    let dir = shared_data("comma2k19-rav4-seg40/processed_log/CAN/raw_can");
    let data = Npy::read(&dir.join("data"));
    RawCan {
        t_s: Npy::read(&dir.join("t")).f64s(),
        src: Npy::read(&dir.join("src")).i64s(),
        address: Npy::read(&dir.join("address")).i64s(),
        data: data
            .bytes_n(8)
            .iter()
            .map(|b| <[u8; 8]>::try_from(*b).unwrap())
            .collect(),
    }
}

#[test]
fn comma2k19_speed_frames_decode_to_processed_speed() {
    let raw = raw_can();
    assert_eq!(raw.t_s.len(), 135_468);
    assert_eq!(raw.data.len(), raw.t_s.len());
    let dir = shared_data("comma2k19-rav4-seg40/processed_log/CAN/speed");
    let (sp_t, sp_v) = (
        Npy::read(&dir.join("t")).f64s(),
        Npy::read(&dir.join("value")).f64s(),
    );
    assert_eq!(sp_t.len(), 4974);

    // 1) Every 0xB4 frame passes the Toyota checksum declared in our shipped DBC.
    let speed = SignalDecoder::from_dbc_str(LANDFIX_VEHICLE_DBC, "VEHICLE_SPEED", "SPEED").unwrap();
    let mut b4 = Vec::new();
    for k in 0..raw.t_s.len() {
        if raw.address[k] == 0xB4 && raw.src[k] == 0 {
            let f = CanFrame::new(0xB4, false, &raw.data[k]);
            let v = speed
                .decode(&f)
                .unwrap_or_else(|| panic!("0xB4 frame {k} fails checksum: {:02X?}", raw.data[k]));
            b4.push((raw.t_s[k], v / 3.6));
        }
    }
    assert_eq!(b4.len(), 2487, "0xB4 frames on bus 0 (protocols.md §4.3)");

    // 2) comma's processed speed is the mean of the four 0xAA wheel speeds (km/h → m/s): the
    //    0xAA frame at the same time decodes to it exactly (to float rounding).
    let wheels: Vec<SignalDecoder> = [
        "WHEEL_SPEED_FL",
        "WHEEL_SPEED_FR",
        "WHEEL_SPEED_RL",
        "WHEEL_SPEED_RR",
    ]
    .iter()
    .map(|s| SignalDecoder::from_dbc_str(TOYOTA_DBC, "WHEEL_SPEEDS", s).unwrap())
    .collect();
    let aa: Vec<(f64, f64)> = (0..raw.t_s.len())
        .filter(|&k| raw.address[k] == 0xAA && raw.src[k] == 0)
        .map(|k| {
            let f = CanFrame::new(0xAA, false, &raw.data[k]);
            let mean_kmh = wheels.iter().map(|w| w.decode(&f).unwrap()).sum::<f64>() / 4.0;
            (raw.t_s[k], mean_kmh / 3.6)
        })
        .collect();
    let mut exact = 0;
    let mut max_err = 0.0f64;
    for (t, v) in sp_t.iter().zip(&sp_v) {
        if let Some((_, w)) = aa.iter().find(|(ta, _)| (ta - t).abs() < 1e-9) {
            max_err = max_err.max((w - v).abs());
            exact += 1;
        }
    }
    assert!(
        exact as f64 >= 0.99 * sp_t.len() as f64,
        "only {exact} of {} processed samples have a 0xAA frame at the same t",
        sp_t.len()
    );
    // 0.01 km/h raw steps; comma stores float64 of the same arithmetic: agree to 1e-9 m/s.
    assert!(
        max_err < 1e-9,
        "max |wheel mean − processed| = {max_err} m/s"
    );

    // 3) The 0xB4 speedometer reads 1.9–2.7 % above the wheel mean (protocols.md §4.3, median
    //    1.021): compare each 0xB4 value with the processed speed interpolated at its time.
    let mut ratios: Vec<f64> = b4
        .iter()
        .filter_map(|(t, v)| {
            let i = sp_t.partition_point(|x| x < t);
            if i == 0 || i >= sp_t.len() {
                return None;
            }
            let a = (t - sp_t[i - 1]) / (sp_t[i] - sp_t[i - 1]);
            let p = sp_v[i - 1] + a * (sp_v[i] - sp_v[i - 1]);
            (p > 5.0).then(|| v / p)
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    assert!(
        (1.015..1.03).contains(&median),
        "median speedometer / wheel-mean ratio {median}"
    );
}

#[test]
fn comma2k19_frames_through_candump_and_slcan_round_trip() {
    let raw = raw_can();
    let mut log = b"# candump -L of comma2k19 RAV4 segment 40 (bus 0)\n".to_vec();
    let mut sl = Vec::new();
    let mut frames = Vec::new();
    for k in (0..raw.t_s.len()).filter(|&k| raw.src[k] == 0).take(3000) {
        let mut f = CanFrame::new(raw.address[k] as u32, raw.address[k] > 0x7FF, &raw.data[k]);
        let t_ns = (raw.t_s[k] * 1e6).round() as u64 * 1000;
        candump::write_line(&f, t_ns, "can0", &mut log);
        slcan::encode_frame(&f, Some(((t_ns / 1_000_000) % 60_000) as u16), &mut sl);
        f.timestamp_ns = Some(t_ns);
        frames.push(f);
    }
    let m = assert_chunking_invariant(Format::Candump, DecoderOptions::default(), &log[..20_000]);
    assert!(!m.is_empty());
    let (m, st) = decode(Format::Candump, &log);
    assert_eq!(st.frames as usize, frames.len());
    for (x, f) in m.iter().zip(&frames) {
        let Message::Can(c) = x else { panic!("{x:?}") };
        assert_eq!(
            (c.id, c.len, c.data, c.timestamp_ns),
            (f.id, f.len, f.data, f.timestamp_ns)
        );
        assert_eq!(c.iface.as_str(), "can0");
    }
    let (m, st) = decode(Format::Slcan, &sl);
    assert_eq!((st.frames as usize, st.bytes_skipped), (frames.len(), 0));
    for (x, f) in m.iter().zip(&frames) {
        let Message::Can(c) = x else { panic!("{x:?}") };
        assert_eq!((c.id, c.len, c.data), (f.id, f.len, f.data));
        assert_eq!(
            c.timestamp_ns,
            Some(f.timestamp_ns.unwrap() / 1_000_000 % 60_000 * 1_000_000)
        );
    }
}

#[test]
fn candump_format_lines() {
    let text = b"(1436509052.249713) vcan0 044#2A366C2BBA\n(1469439874.299654) can1 701#7F\n\
(1735279048.349278) can1 110#R4\n(1735270588.936508) can0 120##500112233445566778899AABB\n\
(1533226488.584954321) can0 12345678#11.22.33 T\nnot a frame\n(1.5) can0 7FF#\n";
    let (m, st) = decode(Format::Candump, text);
    assert_eq!(m.len(), 6, "{m:?}");
    let Message::Can(a) = m[0] else { panic!() };
    assert_eq!(
        (a.id, a.len, a.payload(), a.timestamp_ns),
        (
            0x44,
            5,
            &[0x2A, 0x36, 0x6C, 0x2B, 0xBA][..],
            Some(1_436_509_052_249_713_000)
        )
    );
    let Message::Can(r) = m[2] else { panic!() };
    assert!(r.rtr && r.len == 4);
    assert!(
        matches!(
            m[3],
            Message::Other {
                id: 0x120,
                len_bytes: 12,
                ..
            }
        ),
        "CAN FD"
    );
    let Message::Can(e) = m[4] else { panic!() };
    assert!(e.extended && e.id == 0x1234_5678 && e.len == 3);
    assert_eq!(
        e.timestamp_ns,
        Some(1_533_226_488_584_954_321),
        "9-digit fraction"
    );
    let Message::Can(z) = m[5] else { panic!() };
    assert_eq!(
        (z.id, z.len, z.timestamp_ns),
        (0x7FF, 0, Some(1_500_000_000))
    );
    assert_eq!(st.bytes_skipped, 11, "the comment line");
    let mut out = Vec::new();
    candump::write_line(&a, a.timestamp_ns.unwrap(), "vcan0", &mut out);
    assert_eq!(out, b"(1436509052.249713) vcan0 044#2A366C2BBA\n");
}

#[test]
fn slcan_lines_and_replies() {
    let text = b"t0B48000000001D0B7A5E\rT1234567821122EA5F\rr1230\r\x07z\rV1013\r\rtZZZ8\r";
    let m = assert_chunking_invariant(Format::Slcan, DecoderOptions::default(), text);
    let Message::Can(a) = m[0] else {
        panic!("{m:?}")
    };
    assert_eq!(
        (a.id, a.len, a.data[7], a.timestamp_ns),
        (0xB4, 8, 0x5E, None)
    );
    let Message::Can(b) = m[1] else { panic!() };
    assert_eq!(
        (b.id, b.extended, b.payload(), b.timestamp_ns),
        (
            0x1234_5678,
            true,
            &[0x11, 0x22][..],
            Some(0xEA5F * 1_000_000)
        )
    );
    let Message::Can(c) = m[2] else { panic!() };
    assert!(c.rtr && c.len == 0);
    assert!(matches!(m[3], Message::Other { id, .. } if id == u32::from(b'z')));
    assert!(matches!(m[4], Message::Other { id, .. } if id == u32::from(b'V')));
    assert_eq!(m.len(), 5);
    let mut out = Vec::new();
    slcan::encode_frame(&b, Some(0xEA5F), &mut out);
    assert_eq!(out, b"T1234567821122EA5F\r");
    let mut cmds = Vec::new();
    slcan::encode_command(slcan::SlcanCommand::Bitrate(6), &mut cmds);
    slcan::encode_command(slcan::SlcanCommand::Timestamps(true), &mut cmds);
    slcan::encode_command(slcan::SlcanCommand::Open, &mut cmds);
    assert_eq!(cmds, b"S6\rZ1\rO\r");
}

proptest! {
    #[test]
    fn signal_encode_decode_round_trip(start in 0u32..64, size in 1u32..=32, moto in any::<bool>(), signed in any::<bool>(),
                                       raw in any::<i64>(), factor in prop::sample::select(vec![1.0, 0.01, 0.5, 2.0]), offset in -100.0f64..100.0,
                                       noise in any::<[u8; 8]>()) {
        let order = if moto { Order::Motorola } else { Order::Intel };
        let Ok(s) = SignalSpec::new("x", start, size, order, signed, factor, offset, "") else { return Ok(()) };
        let m = 1i64 << size;
        let r = if signed { (raw.rem_euclid(m)) - m / 2 } else { raw.rem_euclid(m) };
        let mut d = noise;
        s.put_raw(&mut d, i128::from(r));
        prop_assert_eq!(s.raw(&d), i128::from(r));
        // Other bits are untouched.
        let mut d2 = noise;
        s.put_raw(&mut d2, i128::from(r));
        s.put_raw(&mut d2, s.raw(&noise));
        prop_assert_eq!(d2, noise);
        let phys = r as f64 * factor + offset;
        let mut d3 = [0u8; 8];
        s.put_physical(&mut d3, phys);
        prop_assert_eq!(s.raw(&d3), i128::from(r));
    }

    #[test]
    fn vehicle_speed_encoder_round_trip(kmh in 0.0f64..250.0) {
        let mut enc = SignalEncoder::from_dbc_str(LANDFIX_VEHICLE_DBC, "VEHICLE_SPEED", "SPEED").unwrap();
        let dec = SignalDecoder::from_dbc_str(LANDFIX_VEHICLE_DBC, "VEHICLE_SPEED", "SPEED").unwrap();
        let f = enc.encode(kmh);
        prop_assert_eq!((f.id, f.len), (0xB4, 8));
        let v = dec.decode(&f).unwrap();
        prop_assert!((v - kmh).abs() <= 0.005 + 1e-9);
    }

    #[test]
    fn candump_and_slcan_frame_round_trip(id in 0u32..0x1FFF_FFFF, ext in any::<bool>(), data in prop::collection::vec(any::<u8>(), 0..=8),
                                         t_us in 0u64..4_000_000_000_000_000, ms in 0u16..60000) {
        let id = if ext { id } else { id & 0x7FF };
        let f = CanFrame::new(id, ext, &data);
        let mut log = Vec::new();
        candump::write_line(&f, t_us * 1000, "can1", &mut log);
        let (m, _) = decode(Format::Candump, &log);
        let Message::Can(c) = m[0] else { panic!("{m:?}") };
        prop_assert_eq!((c.id, c.extended, c.payload(), c.timestamp_ns), (id, ext, &data[..], Some(t_us * 1000)));
        let mut sl = Vec::new();
        slcan::encode_frame(&f, Some(ms), &mut sl);
        let (m, _) = decode(Format::Slcan, &sl);
        let Message::Can(c) = m[0] else { panic!("{m:?}") };
        prop_assert_eq!((c.id, c.extended, c.payload(), c.timestamp_ns), (id, ext, &data[..], Some(u64::from(ms) * 1_000_000)));
    }
}
