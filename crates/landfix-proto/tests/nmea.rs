//! NMEA 0183: the real sentences of protocols.md §1.8 (checksums verified there), checked
//! against the `nmea` crate as an oracle, plus round trips, chunking and corruption.

mod common;
use common::*;
use landfix_proto::nmea::{self, Gga, Gsa, Gst, Hdt, Rmc, UtcDate, Vtg};
use landfix_proto::{DecoderOptions, FixedVec, Format, Message, ShortStr};
use proptest::prelude::*;

const VECTORS: &[&str] = &[
    "$GPGGA,134658.00,5106.9792,N,11402.3003,W,2,09,1.0,1048.47,M,-16.27,M,08,AAAA*60",
    "$GPGGA,202640.000,4404.1306,N,12118.8515,W,2,10,0.98,1127.7,M,-19.6,M,0000,0000*6C",
    "$GPGSA,A,3,20,16,09,03,07,10,23,19,27,30,,,1.64,0.98,1.31*05",
    "$GPRMC,202640.000,A,4404.1306,N,12118.8515,W,0.03,225.97,130415,,,D*73",
    "$GPGSA,M,3,18,03,13,25,16,24,12,20,,,,,1.5,0.9,1.2*3F",
    "$GPGST,203017.00,1.25,0.02,0.01,-16.7566,0.02,0.01,0.03*7D",
    "$GPVTG,224.592,T,224.592,M,0.003,N,0.005,K,D*20",
    "$GPHDT,275.432,T*30",
];

fn stream() -> Vec<u8> {
    let mut s = Vec::new();
    for v in VECTORS {
        s.extend_from_slice(v.as_bytes());
        s.extend_from_slice(b"\r\n");
    }
    s
}

#[test]
fn real_sentences_decode_with_units() {
    let (m, st) = decode(Format::Nmea, &stream());
    assert_eq!(m.len(), VECTORS.len());
    assert_eq!((st.bytes_skipped, st.checksum_failures), (0, 0));
    let Message::Gga(g) = m[0] else { panic!() };
    assert_eq!(g.talker.as_str(), "GP");
    assert_eq!(g.utc_time_s, Some(13.0 * 3600.0 + 46.0 * 60.0 + 58.0));
    assert!((g.lat_deg.unwrap() - (51.0 + 6.9792 / 60.0)).abs() < 1e-12);
    assert!((g.lon_deg.unwrap() + (114.0 + 2.3003 / 60.0)).abs() < 1e-12);
    assert_eq!((g.quality, g.num_sats), (2, Some(9)));
    assert_eq!(
        (g.height_msl_m, g.undulation_m, g.diff_age_s),
        (Some(1048.47), Some(-16.27), Some(8.0))
    );
    assert_eq!(g.station_id.unwrap().as_str(), "AAAA");
    let Message::Gsa(a) = m[2] else { panic!() };
    assert_eq!(a.prns.as_slice(), &[20, 16, 9, 3, 7, 10, 23, 19, 27, 30]);
    assert_eq!(
        (a.pdop, a.hdop, a.vdop, a.fix_type, a.auto_mode),
        (Some(1.64), Some(0.98), Some(1.31), 3, true)
    );
    let Message::Rmc(r) = m[3] else { panic!() };
    assert!(r.valid);
    assert!((r.speed_mps.unwrap() - 0.03 * 1852.0 / 3600.0).abs() < 1e-12);
    assert_eq!(r.course_deg, Some(225.97));
    assert_eq!(
        r.utc_date,
        Some(UtcDate {
            year: 2015,
            month: 4,
            day: 13
        })
    );
    assert_eq!((r.mag_var_deg, r.mode), (None, Some('D')));
    let Message::Gst(s) = m[5] else { panic!() };
    assert_eq!(
        (
            s.sigma_lat_m,
            s.sigma_lon_m,
            s.sigma_alt_m,
            s.orientation_deg
        ),
        (Some(0.02), Some(0.01), Some(0.03), Some(-16.7566))
    );
    let Message::Vtg(v) = m[6] else { panic!() };
    assert_eq!(v.course_true_deg, Some(224.592));
    assert!((v.speed_mps.unwrap() - 0.003 * 1852.0 / 3600.0).abs() < 1e-12);
    let Message::Hdt(h) = m[7] else { panic!() };
    assert_eq!(h.heading_deg, Some(275.432));
}

#[test]
fn agrees_with_the_nmea_crate() {
    // The oracle returns f32 for altitude/HDOP/σ: compare to f32 resolution.
    for v in VECTORS {
        let (m, _) = decode(Format::Nmea, v.as_bytes());
        let theirs =
            ::nmea::parse_str(v).unwrap_or_else(|e| panic!("nmea crate rejects {v}: {e:?}"));
        match (&m[0], theirs) {
            (Message::Gga(g), ::nmea::ParseResult::GGA(t)) => {
                assert!((g.lat_deg.unwrap() - t.latitude.unwrap()).abs() < 1e-9);
                assert!((g.lon_deg.unwrap() - t.longitude.unwrap()).abs() < 1e-9);
                assert!((g.height_msl_m.unwrap() - f64::from(t.altitude.unwrap())).abs() < 1e-3);
                assert!(
                    (g.undulation_m.unwrap() - f64::from(t.geoid_separation.unwrap())).abs() < 1e-4
                );
                assert_eq!(u32::from(g.num_sats.unwrap()), t.fix_satellites.unwrap());
            }
            (Message::Rmc(r), ::nmea::ParseResult::RMC(t)) => {
                assert!((r.lat_deg.unwrap() - t.lat.unwrap()).abs() < 1e-9);
                assert!(
                    (r.speed_mps.unwrap() / (1852.0 / 3600.0)
                        - f64::from(t.speed_over_ground.unwrap()))
                    .abs()
                        < 1e-5
                );
            }
            (Message::Gsa(a), ::nmea::ParseResult::GSA(t)) => {
                assert!((a.pdop.unwrap() - f64::from(t.pdop.unwrap())).abs() < 1e-6);
                assert_eq!(a.prns.len(), t.fix_sats_prn.len());
            }
            (Message::Gst(g), ::nmea::ParseResult::GST(t)) => {
                assert!((g.sigma_lat_m.unwrap() - f64::from(t.lat_sd.unwrap())).abs() < 1e-6);
                assert!((g.sigma_alt_m.unwrap() - f64::from(t.alt_sd.unwrap())).abs() < 1e-6);
            }
            (Message::Vtg(g), ::nmea::ParseResult::VTG(t)) => {
                assert!(
                    (g.course_true_deg.unwrap() - f64::from(t.true_course.unwrap())).abs() < 1e-4
                );
            }
            (Message::Hdt(g), ::nmea::ParseResult::HDT(t)) => {
                assert!((g.heading_deg.unwrap() - f64::from(t.heading.unwrap())).abs() < 1e-4);
            }
            (ours, theirs) => panic!("type mismatch: {ours:?} vs {theirs:?}"),
        }
    }
}

#[test]
fn millennium_manual_gga_with_bad_checksum_is_rejected() {
    // The manual prints *48; the XOR is 0x1F (protocols.md §1.8): must reject.
    let bad = b"$GPGGA,220147.50,5106.7194489,N,11402.3589020,W,1,08,0.9,1080.406,M,,,,*48\r\n";
    let (m, s) = decode(Format::Nmea, bad);
    assert!(m.is_empty());
    assert_eq!(s.checksum_failures, 1);
    // With the right checksum it parses, and the empty undulation/age fields are None.
    let good = b"$GPGGA,220147.50,5106.7194489,N,11402.3589020,W,1,08,0.9,1080.406,M,,,,*1F\r\n";
    let (m, _) = decode(Format::Nmea, good);
    let Message::Gga(g) = m[0] else {
        panic!("{m:?}")
    };
    assert_eq!(
        (g.undulation_m, g.diff_age_s, g.station_id),
        (None, None, None)
    );
}

#[test]
fn quality_zero_is_delivered_as_no_fix_and_other_talkers_work() {
    let mut s = Vec::new();
    nmea::encode_sentence(b"GNGGA,000001.00,,,,,0,00,,,M,,M,,", &mut s);
    nmea::encode_sentence(b"GLGSA,A,1,,,,,,,,,,,,,,,", &mut s);
    nmea::encode_sentence(b"GATXT,01,01,02,hello", &mut s);
    let (m, st) = decode(Format::Nmea, &s);
    assert_eq!(st.checksum_failures, 0);
    let Message::Gga(g) = m[0] else {
        panic!("{m:?}")
    };
    assert_eq!((g.talker.as_str(), g.quality, g.lat_deg), ("GN", 0, None));
    let Message::Gsa(a) = m[1] else {
        panic!("{m:?}")
    };
    assert_eq!((a.talker.as_str(), a.fix_type, a.pdop), ("GL", 1, None));
    assert_eq!(m[2].type_name(), "TXT");
}

#[test]
fn lowercase_checksum_and_long_novatel_sentences_accepted() {
    let body = "GPGGA,134658.0000,5106.97921234567890,N,11402.30031234567890,W,4,12,0.8,1048.47120000,M,-16.27000000,M,01,0000";
    let mut s = Vec::new();
    nmea::encode_sentence(body.as_bytes(), &mut s);
    let n = s.len();
    s[n - 4..n - 2].make_ascii_lowercase(); // the two checksum digits
    let lower = String::from_utf8(s).unwrap();
    let (m, st) = decode(
        Format::Nmea,
        b"$GPGSA,M,3,18,03,13,25,16,24,12,20,,,,,1.5,0.9,1.2*3f\r\n",
    );
    assert_eq!(
        (m.len(), st.checksum_failures),
        (1, 0),
        "lower-case hex checksum"
    );
    assert!(
        lower.len() > 102,
        "longer than the nmea crate's limit: {}",
        lower.len()
    );
    let (m, st) = decode(Format::Nmea, lower.as_bytes());
    assert_eq!(st.checksum_failures, 0, "{lower}");
    let Message::Gga(g) = m[0] else {
        panic!("{m:?}")
    };
    assert_eq!(g.quality, 4);
}

#[test]
fn chunking_and_corruption() {
    let mut s = b"garbage\xff\x00$GPG".to_vec();
    s.extend(stream());
    s.extend_from_slice(b"$GPGGA,1,2,3*ZZ\r\n$$$**\r\n");
    s.extend(stream());
    let m = assert_chunking_invariant(Format::Nmea, DecoderOptions::default(), &s);
    assert_eq!(m.len(), 2 * VECTORS.len());
    let clean = stream();
    let (good, _) = decode(Format::Nmea, &clean);
    for pos in 0..clean.len() {
        let mut c = clean.clone();
        c[pos] ^= 0x01;
        let (m, st) = decode(Format::Nmea, &c);
        for x in &m {
            assert!(good.contains(x), "flip at {pos} gave {x:?}");
        }
        assert!(
            m.len() < good.len()
                || st.bytes_skipped > 0
                || c[pos] == b'\n'
                || c[pos] == b'\r'
                || clean[pos] == b'\r'
                || clean[pos] == b'\n',
            "flip at {pos} unnoticed"
        );
    }
}

fn opt(v: f64, on: bool) -> Option<f64> {
    on.then_some(v)
}

proptest! {
    #[test]
    fn gga_rmc_round_trip(t_cs in 0u32..8_640_000, lat in -89.9f64..89.9, lon in -179.9f64..179.9, q in 0u8..10,
                          sats in 0u8..40, hdop_d in 0u32..999, alt_mm in -100_000i64..9_000_000, und_mm in -100_000i64..100_000,
                          spd_mk in 0u32..200_000, crs_md in 0u32..360_000, talker in prop::sample::select(vec!["GP", "GN", "GL", "GA", "GB"]),
                          on in any::<bool>()) {
        let talker = ShortStr::new(talker.as_bytes());
        let t = f64::from(t_cs) / 100.0;
        let g = Gga { talker, utc_time_s: Some(t), lat_deg: Some(lat), lon_deg: Some(lon), quality: q,
            num_sats: Some(sats), hdop: Some(f64::from(hdop_d) / 10.0),
            height_msl_m: Some(alt_mm as f64 / 1000.0), undulation_m: opt(und_mm as f64 / 1000.0, on),
            diff_age_s: opt(3.0, on), station_id: on.then(|| ShortStr::new(b"0123")) };
        let r = Rmc { talker, utc_time_s: Some(t), valid: on, lat_deg: Some(lat), lon_deg: Some(lon),
            speed_mps: Some(f64::from(spd_mk) / 1000.0 * 1852.0 / 3600.0), course_deg: Some(f64::from(crs_md) / 1000.0),
            utc_date: Some(UtcDate { year: 2026, month: 12, day: 13 }), mag_var_deg: opt(-2.8, on), mode: Some('A') };
        let mut out = Vec::new();
        let mut scratch = Vec::new();
        nmea::encode_gga(&g, &mut out, &mut scratch);
        nmea::encode_rmc(&r, &mut out, &mut scratch);
        let (m, st) = decode(Format::Nmea, &out);
        prop_assert_eq!(st.checksum_failures, 0);
        prop_assert_eq!(m.len(), 2);
        let (Message::Gga(g2), Message::Rmc(r2)) = (m[0], m[1]) else { panic!("{m:?}") };
        // 7 decimal minutes = 1.7e-9 deg; times to 0.01 s; heights printed to mm.
        prop_assert!((g2.lat_deg.unwrap() - lat).abs() < 2e-9);
        prop_assert!((g2.lon_deg.unwrap() - lon).abs() < 2e-9);
        prop_assert!((g2.utc_time_s.unwrap() - t).abs() < 1e-6);
        prop_assert_eq!(g2.height_msl_m, g.height_msl_m);
        prop_assert_eq!(g2.undulation_m, g.undulation_m);
        prop_assert_eq!((g2.quality, g2.num_sats, g2.hdop, g2.station_id), (g.quality, g.num_sats, g.hdop, g.station_id));
        prop_assert!((r2.speed_mps.unwrap() - r.speed_mps.unwrap()).abs() < 1e-6);
        prop_assert_eq!(r2.course_deg, r.course_deg);
        prop_assert_eq!((r2.valid, r2.utc_date, r2.mag_var_deg, r2.mode), (r.valid, r.utc_date, r.mag_var_deg, r.mode));
    }

    #[test]
    fn vtg_gsa_gst_hdt_round_trip(c in 0u32..360_000, s in 0u32..100_000, n in 0usize..12, p in 50u32..9999) {
        let talker = ShortStr::new(b"GN");
        let v = Vtg { talker, course_true_deg: Some(f64::from(c) / 1000.0), course_mag_deg: None,
            speed_mps: Some(f64::from(s) / 1000.0 * 1852.0 / 3600.0), mode: Some('D') };
        let prns: Vec<u16> = (1..=n as u16).collect();
        let a = Gsa { talker, auto_mode: true, fix_type: 3, prns: FixedVec::from_slice(&prns), pdop: Some(f64::from(p) / 100.0),
            hdop: Some(1.0), vdop: None };
        let g = Gst { talker, utc_time_s: Some(100.5), rms_m: Some(1.25), sigma_semi_major_m: Some(0.02), sigma_semi_minor_m: None,
            orientation_deg: Some(f64::from(c % 90_000) / 1000.0), sigma_lat_m: Some(0.02), sigma_lon_m: Some(0.01), sigma_alt_m: Some(0.03) };
        let h = Hdt { talker, heading_deg: Some(f64::from(c) / 1000.0) };
        let mut out = Vec::new();
        let mut sc = Vec::new();
        nmea::encode_vtg(&v, &mut out, &mut sc);
        nmea::encode_gsa(&a, &mut out, &mut sc);
        nmea::encode_gst(&g, &mut out, &mut sc);
        nmea::encode_hdt(&h, &mut out, &mut sc);
        let (m, _) = decode(Format::Nmea, &out);
        prop_assert_eq!(m.len(), 4);
        let Message::Vtg(v2) = m[0] else { panic!() };
        prop_assert_eq!(v2.course_true_deg, v.course_true_deg);
        prop_assert!((v2.speed_mps.unwrap() - v.speed_mps.unwrap()).abs() < 1e-6);
        prop_assert_eq!(m[1], Message::Gsa(a));
        prop_assert_eq!(m[2], Message::Gst(g));
        prop_assert_eq!(m[3], Message::Hdt(h));
    }
}
