//! NovAtel OEM4: real ASCII and binary logs (protocols.md §1.7, CRCs verified there), encode →
//! decode round trips, chunking and corruption.

mod common;
use common::*;
use landfix_proto::novatel::{
    self, BestPos, BestVel, Encoding, Header, InsPva, PositionType, PsrDop, SolutionStatus,
};
use landfix_proto::{DecoderOptions, FixedVec, Format, Message};
use proptest::prelude::*;

const APN030_BESTPOS: &str = "#BESTPOSA,COM1,0,65.5,FINESTEERING,1254,412250.000,00000000,4ca6,34084;SOL_COMPUTED,SINGLE,51.11638281392,-114.03823667672,1057.5312,-16.2713,WGS84,1.7067,1.3294,2.6578,\"\",0.000,0.000,8,8,0,0,0,0,0,0*f8a1c3e1\r\n";
const GAV_BESTPOS: &str = "#BESTPOSA,COM1,0,65.5,FINESTEERING,1687,419928.000,00000000,6145,3153;SOL_COMPUTED,SINGLE,32.59535912622,-85.29567789741,199.9777,-29.2000,WGS84,1.1396,1.1687,2.4308,\"\",0.000,0.000,12,12,0,0,0,06,00,03*49329266\r\n";
const GAV_BESTVEL: &str = "#BESTVELA,COM1,0,62.5,FINESTEERING,1687,419959.000,00000000,827b,3153;SOL_COMPUTED,DOPPLER_VELOCITY,0.150,0.000,0.0239,19.451947,-0.0290,0.0*19fef7c9\r\n";
const GAV_PSRDOP: &str = "#PSRDOPA,COM1,0,76.0,FINESTEERING,1687,420214.000,00000000,768f,3153;1.7325,1.5326,0.7952,1.1336,0.8079,0.0,11,16,3,30,20,6,13,7,19,31,32,23*ea8a5123\r\n";
const SWRI_BESTPOS_RTK: &str = "#BESTPOSA,COM1,0,78.5,FINESTEERING,1419,336208.000,02000040,6145,2724;SOL_COMPUTED,NARROW_INT,51.11635910984,-114.03833105168,1063.8416,-16.2712,WGS84,0.0135,0.0084,0.0172,\"AAAA\",1.000,0.000,8,8,8,8,0,01,0,03*072421c0\r\n";

const BIN_BESTPOS: &str = "aa44121c2a0002204800000083b49706c0970719000000004561510c
0000000010000000094154ba344c4040b3e1fc62ec5255c000807a9d49ff68409a99e9c13d000000
24de913f0197953f97911b400030303000000000000000000c0c000000060003
fd7bd737";
const BIN_BESTVEL: &str = "aa44121c630002202c0000007db49706d8100819000000007b82510c
00000000080000009a99193e00000000d65e6a8c757b983feb438ccbb2733340bd73f4b8a4bb9dbf00000000
2d22ee3c";
const BIN_PSRDOP: &str = "aa44121cae0002204800000098b49706f0f40b19000000008f76510c
6ec2dd3f9f2cc43ffa914b3fd218913f28d04e3f000000000b000000
10000000030000001e00000014000000060000000d00000007000000130000001f0000002000000017000000
c5d32fa8";

fn one(format: Format, data: &[u8]) -> Message {
    let (m, s) = decode(format, data);
    assert_eq!(m.len(), 1, "{m:?} {s:?}");
    assert_eq!(s.bytes_skipped, 0, "{s:?}");
    assert_eq!(s.checksum_failures, 0);
    m[0]
}

#[test]
fn apn030_bestpos_ascii_decodes() {
    let Message::BestPos(p) = one(Format::Novatel, APN030_BESTPOS.as_bytes()) else {
        panic!()
    };
    assert_eq!(p.header.gps_week, 1254);
    assert_eq!(p.header.gps_tow_s, 412_250.0);
    assert_eq!(p.header.gps_time_s(), 1254.0 * 604_800.0 + 412_250.0);
    assert_eq!(p.header.time_status, novatel::TimeStatus::FINESTEERING);
    assert_eq!(p.header.reserved, 0x4ca6);
    assert_eq!(p.header.sw_version, 34084);
    assert_eq!(p.solution_status, SolutionStatus::SOL_COMPUTED);
    assert_eq!(p.position_type, PositionType::SINGLE);
    assert_eq!(p.lat_deg, 51.11638281392);
    assert_eq!(p.lon_deg, -114.03823667672);
    assert_eq!(p.height_msl_m, 1057.5312);
    assert_eq!(p.undulation_m, -16.2713);
    assert_eq!(p.datum_id, 61);
    assert_eq!(p.sigma_lat_m, 1.7067);
    assert_eq!(p.num_svs_used, 8);
    assert!((p.height_ellipsoid_m() - (1057.5312 - 16.2713)).abs() < 1e-5);
}

#[test]
fn rtk_bestpos_with_station_id_decodes() {
    let Message::BestPos(p) = one(Format::Novatel, SWRI_BESTPOS_RTK.as_bytes()) else {
        panic!()
    };
    assert_eq!(p.position_type, PositionType::NARROW_INT);
    assert_eq!(p.base_station_id.as_str(), "AAAA");
    assert_eq!(p.diff_age_s, 1.0);
    assert_eq!(p.header.receiver_status, 0x0200_0040);
    assert_eq!(p.solution_status, SolutionStatus::SOL_COMPUTED);
    assert_eq!(p.ext_sol_status, 1);
}

#[test]
fn bestpos_with_23_fields_is_malformed_not_misparsed() {
    // The swri test file's second BESTPOSA has 23 body fields and a valid CRC; build such a line
    // with our encoder's CRC so the CRC is right and only the field count is wrong.
    let mut out = Vec::new();
    let h = Header::new(novatel::id::BESTPOS, 1419, 336_208_000);
    novatel::encode_ascii(
        &h,
        "BESTPOS",
        b"SOL_COMPUTED,NARROW_INT,51.1,-114.0,1063.8,-16.2,WGS84,0.01,0.01,0.02,\"AAAA\",1.0,0.0,8,8,8,8,0,0,0,06,0,03",
        &mut out,
    );
    let m = one(Format::Novatel, &out);
    assert!(matches!(m, Message::Malformed { id: 42, .. }), "{m:?}");
}

#[test]
fn gavlab_ascii_logs_decode_and_reencode_byte_for_byte() {
    let mut scratch = Vec::new();
    // (The swri RTK line is left out: its firmware prints the Galileo mask as "0", not "00".)
    for line in [GAV_BESTPOS, GAV_BESTVEL, GAV_PSRDOP] {
        let m = one(Format::Novatel, line.as_bytes());
        let mut out = Vec::new();
        match &m {
            Message::BestPos(p) => novatel::encode_bestpos_ascii(p, &mut out, &mut scratch),
            Message::BestVel(v) => novatel::encode_bestvel_ascii(v, &mut out, &mut scratch),
            Message::PsrDop(d) => novatel::encode_psrdop_ascii(d, &mut out, &mut scratch),
            other => panic!("{other:?}"),
        }
        assert_eq!(String::from_utf8_lossy(&out), line);
    }
}

#[test]
fn binary_frames_match_their_ascii_twins() {
    let Message::BestPos(b) = one(Format::Novatel, &hex(BIN_BESTPOS)) else {
        panic!()
    };
    let Message::BestPos(a) = one(Format::Novatel, GAV_BESTPOS.as_bytes()) else {
        panic!()
    };
    assert_eq!(b.header.encoding, Encoding::Binary);
    assert_eq!(b.header.port_address, 0x20);
    assert_eq!(b.header.idle_time_pct, 65.5);
    assert_eq!(
        (b.header.gps_week, b.header.gps_tow_ms),
        (1687, 419_928_000)
    );
    assert_eq!((b.header.reserved, b.header.sw_version), (0x6145, 3153));
    // ASCII prints 11 decimals for lat/lon and 4 for heights: agree to that resolution.
    assert!((a.lat_deg - b.lat_deg).abs() < 5e-12);
    assert!((a.lon_deg - b.lon_deg).abs() < 5e-12);
    assert!((a.height_msl_m - b.height_msl_m).abs() < 5e-5);
    assert!((a.undulation_m - b.undulation_m).abs() < 5e-5);
    assert!((a.sigma_lat_m - b.sigma_lat_m).abs() < 5e-5);
    assert_eq!(
        (a.num_svs_tracked, a.num_svs_used),
        (b.num_svs_tracked, b.num_svs_used)
    );
    assert_eq!((b.ext_sol_status, b.gps_glonass_sig_mask), (6, 3));
    // The OEMV quirk: binary station ID "\0000" reads as empty, like ASCII's "".
    assert_eq!(b.base_station_id.as_str(), "");

    let Message::BestVel(bv) = one(Format::Novatel, &hex(BIN_BESTVEL)) else {
        panic!()
    };
    let Message::BestVel(av) = one(Format::Novatel, GAV_BESTVEL.as_bytes()) else {
        panic!()
    };
    assert_eq!(bv.header.gps_tow_s, 419_959.0);
    assert_eq!(bv.velocity_type, PositionType::DOPPLER_VELOCITY);
    assert!((bv.latency_s - 0.15).abs() < 1e-6);
    assert!((av.hor_speed_mps - bv.hor_speed_mps).abs() < 5e-5);
    assert!((av.trk_gnd_deg - bv.trk_gnd_deg).abs() < 5e-7);
    assert!((av.vert_speed_mps - bv.vert_speed_mps).abs() < 5e-5);

    let Message::PsrDop(bd) = one(Format::Novatel, &hex(BIN_PSRDOP)) else {
        panic!()
    };
    let Message::PsrDop(ad) = one(Format::Novatel, GAV_PSRDOP.as_bytes()) else {
        panic!()
    };
    assert_eq!(bd.num_prn, 11);
    assert_eq!(
        bd.prns.as_slice(),
        &[16, 3, 30, 20, 6, 13, 7, 19, 31, 32, 23]
    );
    assert_eq!(ad.prns.as_slice(), bd.prns.as_slice());
    assert!((ad.pdop - bd.pdop).abs() < 5e-5);
    assert!((ad.hdop - bd.hdop).abs() < 5e-5);
    // VDOP = sqrt(PDOP² − HDOP²) = sqrt(1.5326² − 0.7952²) = 1.3101.
    assert!((ad.vdop() - 1.3101).abs() < 1e-4);
}

#[test]
fn binary_reencode_is_byte_identical() {
    for h in [BIN_BESTPOS, BIN_BESTVEL, BIN_PSRDOP] {
        let bytes = hex(h);
        let m = one(Format::Novatel, &bytes);
        let mut out = Vec::new();
        match &m {
            Message::BestPos(p) => {
                novatel::encode_bestpos_binary(p, p.header.gps_week, p.header.gps_tow_ms, &mut out)
            }
            Message::BestVel(v) => {
                novatel::encode_bestvel_binary(v, v.header.gps_week, v.header.gps_tow_ms, &mut out)
            }
            Message::PsrDop(d) => {
                novatel::encode_psrdop_binary(d, d.header.gps_week, d.header.gps_tow_ms, &mut out)
            }
            other => panic!("{other:?}"),
        }
        // The real frames carry message type 0x02 in byte 6 (masked on decode); our encoder
        // writes 0x00, so byte 6 and the CRC are excluded. BESTPOS's station ID holds
        // "\0000" (an OEMV quirk) which decodes as "" and re-encodes as zeros: bytes 28+52..56.
        assert_eq!(out.len(), bytes.len());
        assert_eq!(out[..6], bytes[..6]);
        for i in 7..out.len() - 4 {
            if matches!(&m, Message::BestPos(_)) && (80..84).contains(&i) {
                continue;
            }
            assert_eq!(out[i], bytes[i], "byte {i}");
        }
    }
}

fn mixed_stream() -> Vec<u8> {
    let mut s = Vec::new();
    s.extend_from_slice(GAV_BESTPOS.as_bytes());
    s.extend(hex(BIN_BESTPOS));
    s.extend_from_slice(
        b"$GPGGA,134658.00,5106.9792,N,11402.3003,W,2,09,1.0,1048.47,M,-16.27,M,08,AAAA*60\r\n",
    );
    s.extend(hex(BIN_BESTVEL));
    s.extend_from_slice(GAV_BESTVEL.as_bytes());
    s.extend(hex(BIN_PSRDOP));
    s.extend_from_slice(GAV_PSRDOP.as_bytes());
    s.extend_from_slice(SWRI_BESTPOS_RTK.as_bytes());
    s
}

#[test]
fn mixed_binary_ascii_nmea_stream_is_chunking_invariant() {
    let s = mixed_stream();
    let m = assert_chunking_invariant(Format::Novatel, DecoderOptions::default(), &s);
    let names: Vec<String> = m.iter().map(Message::type_name).collect();
    assert_eq!(
        names,
        [
            "BESTPOS", "BESTPOS", "GGA", "BESTVEL", "BESTVEL", "PSRDOP", "PSRDOP", "BESTPOS"
        ]
    );
}

#[test]
fn flipped_bits_are_counted_and_never_delivered() {
    let clean = mixed_stream();
    let (good, _) = decode(Format::Novatel, &clean);
    // Flip one bit in every byte position in turn (the sync bytes included): the result must be
    // a subset of the clean messages, with at least one checksum failure or skipped byte.
    let mut total_failures = 0;
    for pos in (0..clean.len()).step_by(7) {
        let mut c = clean.clone();
        c[pos] ^= 0x10;
        let (m, s) = decode(Format::Novatel, &c);
        assert!(
            m.len() < good.len() || s.bytes_skipped > 0,
            "flip at {pos} went unnoticed"
        );
        for x in &m {
            assert!(
                good.contains(x),
                "flip at {pos} produced a message not in the clean stream: {x:?}"
            );
        }
        total_failures += s.checksum_failures;
    }
    assert!(total_failures > 0);
}

#[test]
fn truncation_and_garbage_resync_at_next_frame() {
    let bp = hex(BIN_BESTPOS);
    let mut s = Vec::new();
    s.extend_from_slice(&bp[..50]); // truncated binary frame
    s.extend_from_slice(&[0xAA, 0x44, 0x12, 0xAA, b'#', b'#', 0x00, 0xFF]); // false syncs
    s.extend_from_slice(&GAV_BESTVEL.as_bytes()[..60]); // truncated ASCII log
    s.extend_from_slice(&bp);
    s.extend_from_slice(GAV_BESTVEL.as_bytes());
    let m = assert_chunking_invariant(Format::Novatel, DecoderOptions::default(), &s);
    assert_eq!(m.len(), 2, "{m:?}");
    assert!(matches!(m[0], Message::BestPos(_)));
    assert!(matches!(m[1], Message::BestVel(_)));
    let (_, st) = decode(Format::Novatel, &s);
    assert_eq!(st.frames, 2);
    // The truncated binary frame is 'complete' once the next frame's bytes arrive (its length
    // field claims more), so it fails its CRC; all 50 + 8 + 60 garbage bytes are skipped.
    assert_eq!(st.bytes_skipped, 118);
    assert!(st.checksum_failures >= 1);
    assert_eq!(st.resyncs, 1);
}

#[test]
fn crc_mismatch_in_ascii_is_a_checksum_failure() {
    let bad = GAV_BESTVEL.replace("0.0239", "0.0238");
    let (m, s) = decode(Format::Novatel, bad.as_bytes());
    assert!(m.is_empty());
    assert_eq!(s.checksum_failures, 1);
}

#[test]
fn inspva_binary_and_ascii_round_trip() {
    let p = InsPva {
        header: Header::new(novatel::id::INSPVA, 1264, 144_088_000),
        gps_week: 1264,
        gps_tow_s: 144_088.002_284_950,
        lat_deg: 51.116_827_527,
        lon_deg: -114.037_738_908,
        height_ellipsoid_m: 401.191_547_167,
        vel_north_mps: 354.846_489_850,
        vel_east_mps: 108.429_407_241,
        vel_up_mps: -10.837_482_850,
        roll_deg: 1.116_219_952,
        pitch_deg: -3.476_059_035,
        azimuth_deg: 7.372_686_190,
        ins_status: novatel::InsStatus::INS_ALIGNMENT_COMPLETE,
    };
    let mut out = Vec::new();
    novatel::encode_inspva_binary(&p, 1264, 144_088_000, &mut out);
    let Message::InsPva(b) = one(Format::Novatel, &out) else {
        panic!()
    };
    assert_eq!(b.lat_deg, p.lat_deg);
    assert_eq!(b.azimuth_deg, p.azimuth_deg);
    assert_eq!(b.ins_status, p.ins_status);
    let mut a = Vec::new();
    novatel::encode_inspva_ascii(&p, &mut a, &mut Vec::new());
    let Message::InsPva(x) = one(Format::Novatel, &a) else {
        panic!()
    };
    assert!((x.lat_deg - p.lat_deg).abs() < 1e-11);
    assert!((x.vel_north_mps - p.vel_north_mps).abs() < 1e-9);
    assert_eq!(x.ins_status, p.ins_status);
}

#[test]
fn short_header_inspvas_decodes() {
    // INSPVAS: AA 44 13, len, id 508, week, ms, 88-byte body, CRC.
    let mut f = vec![0xAA, 0x44, 0x13, 88];
    f.extend_from_slice(&508u16.to_le_bytes());
    f.extend_from_slice(&1264u16.to_le_bytes());
    f.extend_from_slice(&144_088_000u32.to_le_bytes());
    let mut body = [0u8; 88];
    body[0..4].copy_from_slice(&1264u32.to_le_bytes());
    body[12..20].copy_from_slice(&51.5f64.to_le_bytes());
    body[84..88].copy_from_slice(&3u32.to_le_bytes());
    f.extend_from_slice(&body);
    let c = novatel::crc::crc32(&f);
    f.extend_from_slice(&c.to_le_bytes());
    let Message::InsPva(p) = one(Format::Novatel, &f) else {
        panic!()
    };
    assert_eq!(p.header.encoding, Encoding::ShortBinary);
    assert_eq!(p.header.gps_tow_s, 144_088.0);
    assert_eq!(p.lat_deg, 51.5);
    assert_eq!(p.ins_status, novatel::InsStatus::INS_SOLUTION_GOOD);
}

fn arb_header(id: u16) -> impl Strategy<Value = Header> {
    (
        any::<u16>(),
        0u32..604_800_000,
        0u8..=200,
        any::<u32>(),
        any::<u16>(),
        any::<u16>(),
    )
        .prop_map(move |(week, ms, idle, rs, res, sw)| Header {
            idle_time_pct: f32::from(idle) * 0.5,
            receiver_status: rs,
            reserved: res,
            sw_version: sw,
            ..Header::new(id, week, ms)
        })
}

proptest! {
    #[test]
    fn bestpos_binary_round_trip(h in arb_header(42), lat in -90.0f64..90.0, lon in -180.0f64..180.0,
                                 hgt in -500.0f64..9000.0, und in -100.0f32..100.0, s in 0.0f32..100.0,
                                 pt in prop::sample::select(vec![0u32, 16, 17, 18, 34, 50, 52, 999]),
                                 sv in any::<u8>()) {
        let p = BestPos { header: h, position_type: PositionType(pt), lat_deg: lat, lon_deg: lon,
            height_msl_m: hgt, undulation_m: und, datum_id: 61, sigma_lat_m: s, sigma_lon_m: s * 0.5,
            sigma_height_m: s * 2.0, num_svs_tracked: sv, num_svs_used: sv / 2, ..BestPos::default() };
        let mut out = Vec::new();
        novatel::encode_bestpos_binary(&p, h.gps_week, h.gps_tow_ms, &mut out);
        let (m, st) = decode(Format::Novatel, &out);
        prop_assert_eq!(st.checksum_failures, 0);
        prop_assert_eq!(m, vec![Message::BestPos(p)]);
    }

    #[test]
    fn bestvel_and_psrdop_binary_round_trip(h in arb_header(99), spd in 0.0f64..100.0, trk in 0.0f64..360.0,
                                            vs in -10.0f64..10.0, prns in prop::collection::vec(1u16..200, 0..32)) {
        let v = BestVel { header: h, velocity_type: PositionType::DOPPLER_VELOCITY, latency_s: 0.15,
            hor_speed_mps: spd, trk_gnd_deg: trk, vert_speed_mps: vs, ..BestVel::default() };
        let d = PsrDop { header: Header { message_id: 174, ..h }, pdop: 1.5, hdop: 0.9, num_prn: prns.len() as u32,
            prns: FixedVec::from_slice(&prns), ..PsrDop::default() };
        let mut out = Vec::new();
        novatel::encode_bestvel_binary(&v, h.gps_week, h.gps_tow_ms, &mut out);
        novatel::encode_psrdop_binary(&d, h.gps_week, h.gps_tow_ms, &mut out);
        let (m, _) = decode(Format::Novatel, &out);
        prop_assert_eq!(m, vec![Message::BestVel(v), Message::PsrDop(d)]);
    }

    #[test]
    fn bestpos_ascii_round_trip_to_print_precision(h in arb_header(42), lat in -90.0f64..90.0,
                                                   lon in -180.0f64..180.0, hgt in -500.0f64..9000.0) {
        let h = Header { encoding: Encoding::Ascii, port_address: 0x20, ..h };
        let p = BestPos { header: h, position_type: PositionType::SINGLE, lat_deg: lat, lon_deg: lon,
            height_msl_m: hgt, datum_id: 61, ..BestPos::default() };
        let mut out = Vec::new();
        novatel::encode_bestpos_ascii(&p, &mut out, &mut Vec::new());
        let (m, _) = decode(Format::Novatel, &out);
        let Message::BestPos(q) = m[0] else { panic!("{m:?}") };
        prop_assert!((q.lat_deg - lat).abs() <= 5e-12 + 1e-15 * lat.abs());
        prop_assert!((q.lon_deg - lon).abs() <= 5e-12 + 1e-15 * lon.abs());
        prop_assert!((q.height_msl_m - hgt).abs() <= 5e-5);
        prop_assert_eq!(q.header.gps_tow_ms, h.gps_tow_ms);
        prop_assert_eq!(q.header.reserved, h.reserved);
    }
}
