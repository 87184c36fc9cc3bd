//! Xsens Xbus: real MTData2 messages (protocols.md §3.5, checksums verified there), legacy MTData
//! per configured settings, precisions, round trips, chunking, corruption.

mod common;
use common::*;
use landfix_proto::xsens::{self, CoordFrame, LegacyConfig, MtData, Precision};
use landfix_proto::{DecoderOptions, Format, Message};
use proptest::prelude::*;

const STF_EULER: &str =
    "FA FF 36 16 10 60 04 09 3A 7C B7 20 30 0C BF 49 1A 52 BE C3 6A 10 C3 2E E2 EF 3E";
const ACC_GYR_STATUS: &str =
    "FA FF 36 31 10 20 02 DF C5 10 60 04 00 45 9D A0 40 20 0C BE DC 9A FA 3F 54 9F 37 41 1C BB 70
80 20 0C BB AA 5C 80 3B 8C 55 01 BB 81 33 00 E0 20 04 00 00 00 81 45";
const MTI_G710: &str =
    "faff3671102002a9871060040314edb710100c07dca26007e301140d2f1837e020040000000520300cc2c6ec7
43e083f53c33330cb40200c3ce7e9cbc11a8e2fbfd04d0c40100c39931323bdc5d49bbc8552c480200c3ab21f42
bb513ab9bb51e94c8030103f80000136e3ff0cb785e822b78657df19";

fn mt(data: &[u8], opts: DecoderOptions) -> MtData {
    let (m, st) = decode_opts(Format::Xsens, opts, data);
    assert_eq!(
        (m.len(), st.checksum_failures, st.bytes_skipped),
        (1, 0, 0),
        "{m:?} {st:?}"
    );
    let Message::XsensData(d) = m[0] else {
        panic!("{m:?}")
    };
    d
}

#[test]
fn real_mtdata2_messages_decode() {
    let d = mt(&hex(STF_EULER), DecoderOptions::default());
    assert_eq!(d.sample_time_fine, Some(154_827_959));
    let e = d.euler_deg.unwrap();
    assert!(
        (e[0] + 0.78556).abs() < 1e-5
            && (e[1] + 0.38167).abs() < 1e-5
            && (e[2] + 174.88646).abs() < 1e-5,
        "{e:?}"
    );
    assert_eq!(
        (d.frame, d.precision),
        (CoordFrame::Enu, Precision::Float32)
    );

    let d = mt(&hex(ACC_GYR_STATUS), DecoderOptions::default());
    assert_eq!(
        (d.packet_counter, d.sample_time_fine, d.status_word),
        (Some(57285), Some(4_562_336), Some(0x81))
    );
    let a = d.acceleration_mps2.unwrap();
    let g = d.rate_of_turn_radps.unwrap();
    for (x, w) in a.iter().zip([-0.43087, 0.83055, 9.79576]) {
        assert!((x - w).abs() < 1e-5, "{a:?}");
    }
    for (x, w) in g.iter().zip([-0.0051990, 0.0042826, -0.0039428]) {
        assert!((x - w).abs() < 1e-7, "{g:?}");
    }
    assert_eq!(d.filter_valid(), Some(false));

    let d = mt(&hex(MTI_G710), DecoderOptions::default());
    assert_eq!(
        (d.packet_counter, d.sample_time_fine, d.status_word),
        (Some(43399), Some(51_703_223), Some(5))
    );
    let u = d.utc.unwrap();
    assert_eq!(
        (u.year, u.month, u.day, u.hour, u.minute, u.second),
        (2019, 1, 20, 13, 47, 24)
    );
    assert_eq!(u.nano_ns / 100_000, 1319);
    let e = d.euler_deg.unwrap();
    assert!(
        (e[0] + 99.4618).abs() < 1e-4
            && (e[1] - 0.13305).abs() < 1e-5
            && (e[2] + 179.1906).abs() < 1e-4,
        "{e:?}"
    );
    assert_eq!(d.filter_valid(), Some(false));
    // This capture also carries XDIs outside our decoded set (skipped by size, counted).
    assert!(d.unknown_packets > 0);
}

#[test]
fn config_messages_and_checksums() {
    for (h, mid) in [
        ("FA FF 30 00 D1", 0x30),
        ("FA FF 10 00 F1", 0x10),
        ("FA FF 31 00 D0", 0x31),
    ] {
        let (m, st) = decode(Format::Xsens, &hex(h));
        assert_eq!(st.checksum_failures, 0);
        assert!(
            matches!(m[0], Message::Other { id, .. } if id == mid),
            "{m:?}"
        );
        let mut out = Vec::new();
        xsens::encode_message(mid as u8, &[], &mut out);
        assert_eq!(out, hex(h));
    }
    let mut out = Vec::new();
    xsens::encode_set_output_configuration(
        &[
            (0x2030, 50),
            (0x4020, 50),
            (0x8020, 50),
            (0xE020, 0xFFFF),
            (0x1060, 0xFFFF),
        ],
        &mut out,
    );
    assert_eq!(out[..4], [0xFA, 0xFF, 0xC0, 20]);
    assert_eq!(out[4..8], [0x20, 0x30, 0x00, 0x32]);
    assert_eq!(out.iter().skip(1).fold(0u8, |a, &b| a.wrapping_add(b)), 0);
}

#[test]
fn legacy_mtdata_follows_configured_layout() {
    let m = MtData {
        mid: xsens::mid::MTDATA,
        temperature_c: Some(25.5),
        acceleration_mps2: Some([0.5, -0.25, 9.75]),
        rate_of_turn_radps: Some([0.125, 0.0, -0.0625]),
        magnetic_field: Some([0.5, 0.25, -1.0]),
        euler_deg: Some([1.5, -2.5, 90.0]),
        status_byte: Some(3),
        packet_counter: Some(4242),
        ..MtData::default()
    };
    let cfgs = [
        LegacyConfig::CALIBRATED_EULER,
        LegacyConfig {
            output_mode: 0x0807,
            output_settings: 0x0000_0005,
        }, // + temp + status
        LegacyConfig {
            output_mode: 0x0006,
            output_settings: 0x0000_0145,
        }, // fixed 12.20, no mag
        LegacyConfig {
            output_mode: 0x0006,
            output_settings: 0x0000_0205,
        }, // fixed 16.32
        LegacyConfig {
            output_mode: 0x0004,
            output_settings: 0x8000_0001,
        }, // quaternion, NED
    ];
    for cfg in cfgs {
        let mut out = Vec::new();
        xsens::encode_mtdata_legacy(&m, &cfg, &mut out, &mut Vec::new());
        let opts = DecoderOptions {
            xsens_legacy: cfg,
            ..DecoderOptions::default()
        };
        let d = mt(&out, opts);
        assert_eq!(d.packet_counter, Some(4242), "{cfg:?}");
        if cfg.output_mode & 2 != 0 {
            assert_eq!(d.acceleration_mps2, m.acceleration_mps2, "{cfg:?}");
            assert_eq!(d.rate_of_turn_radps, m.rate_of_turn_radps);
            assert_eq!(d.magnetic_field.is_some(), cfg.output_settings & 0x40 == 0);
        }
        if (cfg.output_settings >> 2) & 3 == 1 {
            assert_eq!(d.euler_deg, m.euler_deg);
        } else {
            assert_eq!(d.quaternion, Some([1.0, 0.0, 0.0, 0.0]));
            assert_eq!(d.frame, CoordFrame::Ned);
        }
        assert_eq!(d.temperature_c, (cfg.output_mode & 1 != 0).then_some(25.5));
        assert_eq!(d.status_byte, (cfg.output_mode & 0x800 != 0).then_some(3));
        // Decoding with the wrong layout is reported, not misread.
        let wrong = DecoderOptions {
            xsens_legacy: LegacyConfig {
                output_mode: 0x0002,
                output_settings: 0,
            },
            ..DecoderOptions::default()
        };
        let (w, _) = decode_opts(Format::Xsens, wrong, &out);
        assert!(matches!(w[0], Message::Malformed { .. }), "{cfg:?}: {w:?}");
    }
}

#[test]
fn stream_with_0xfa_in_payloads_is_chunking_invariant_and_resyncs() {
    let mut s = vec![0xFA, 0xFA, 0x00, 0xFA, 0xFF, 0x36, 0x05]; // false starts
    s.extend(hex(STF_EULER));
    s.extend(hex(MTI_G710));
    let mut bad = hex(ACC_GYR_STATUS);
    bad[20] ^= 0x40;
    s.extend(bad);
    s.extend(hex(ACC_GYR_STATUS));
    let m = assert_chunking_invariant(Format::Xsens, DecoderOptions::default(), &s);
    assert_eq!(m.len(), 3);
    let (_, st) = decode(Format::Xsens, &s);
    assert!(st.checksum_failures >= 1, "{st:?}");
}

fn arb_precision() -> impl Strategy<Value = Precision> {
    prop::sample::select(vec![
        Precision::Float32,
        Precision::Fp1220,
        Precision::Fp1632,
        Precision::Float64,
    ])
}

proptest! {
    #[test]
    fn mtdata2_round_trip(p in arb_precision(), frame in prop::sample::select(vec![CoordFrame::Enu, CoordFrame::Ned, CoordFrame::Nwu]),
                          pc in any::<u16>(), stf in any::<u32>(), acc in prop::array::uniform3(-100.0f64..100.0),
                          gyr in prop::array::uniform3(-10.0f64..10.0), eul in prop::array::uniform3(-180.0f64..180.0),
                          sw in any::<u32>(), with_q in any::<bool>()) {
        let m = MtData { mid: xsens::mid::MTDATA2, packet_counter: Some(pc), sample_time_fine: Some(stf),
            acceleration_mps2: Some(acc), free_acceleration_mps2: Some([acc[0], acc[1], acc[2] - 9.8]),
            rate_of_turn_radps: Some(gyr), euler_deg: Some(eul), quaternion: with_q.then_some([0.5, 0.5, -0.5, 0.5]),
            status_word: Some(sw), frame, precision: p, ..MtData::default() };
        let mut out = Vec::new();
        xsens::encode_mtdata2(&m, &mut out, &mut Vec::new());
        let d = mt(&out, DecoderOptions::default());
        // Per-precision resolution: f32 ≈ 6e-8 relative; 12.20 = 2^-20 ≈ 9.5e-7; 16.32 = 2^-32; f64 exact.
        let tol = |x: f64| match p { Precision::Float32 => 1e-7 * x.abs().max(1.0), Precision::Fp1220 => 4.8e-7,
            Precision::Fp1632 => 1.2e-10, Precision::Float64 => 0.0 };
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol(y));
        prop_assert!(close(d.acceleration_mps2.unwrap(), acc));
        prop_assert!(close(d.rate_of_turn_radps.unwrap(), gyr));
        prop_assert!(close(d.euler_deg.unwrap(), eul));
        prop_assert_eq!((d.packet_counter, d.sample_time_fine, d.status_word), (Some(pc), Some(stf), Some(sw)));
        prop_assert_eq!((d.frame, d.precision, d.quaternion.is_some()), (frame, p, with_q));
    }
}
