//! Throughput of framer + decoder per format, on ~1 MiB synthetic streams built with the
//! encoders (the real gpsd u-blox capture is benchmarked too). Fed in 4 KiB chunks like serial
//! reads. Targets (issue 4, one core): binary ≥ 300 MB/s, ASCII/NMEA ≥ 100 MB/s.
//!
//! Run: `cargo bench -p landfix-proto --bench throughput`

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use landfix_proto::can::CanFrame;
use landfix_proto::novatel::{self, BestPos, BestVel, Header, PsrDop};
use landfix_proto::{
    FixedVec, Format, Message, ShortStr, StreamDecoder, can, kvh, nmea, ubx, xsens,
};

const TARGET_BYTES: usize = 1 << 20;

fn repeat_until(mut f: impl FnMut(usize, &mut Vec<u8>)) -> Vec<u8> {
    let mut out = Vec::with_capacity(TARGET_BYTES + 4096);
    let mut i = 0;
    while out.len() < TARGET_BYTES {
        f(i, &mut out);
        i += 1;
    }
    out
}

fn bestpos(i: usize) -> BestPos {
    BestPos {
        header: Header::new(novatel::id::BESTPOS, 1687, 419_928_000 + 50 * i as u32),
        position_type: novatel::PositionType::SINGLE,
        lat_deg: 32.59535912622 + 1e-7 * i as f64,
        lon_deg: -85.29567789741,
        height_msl_m: 199.9777,
        undulation_m: -29.2,
        datum_id: 61,
        sigma_lat_m: 1.1396,
        sigma_lon_m: 1.1687,
        sigma_height_m: 2.4308,
        num_svs_tracked: 12,
        num_svs_used: 12,
        ..BestPos::default()
    }
}

fn bestvel(i: usize) -> BestVel {
    BestVel {
        header: Header::new(novatel::id::BESTVEL, 1687, 419_928_000 + 50 * i as u32),
        velocity_type: novatel::PositionType::DOPPLER_VELOCITY,
        latency_s: 0.15,
        hor_speed_mps: 8.0 + 0.001 * i as f64,
        trk_gnd_deg: 19.45,
        vert_speed_mps: -0.029,
        ..BestVel::default()
    }
}

fn streams() -> Vec<(&'static str, Format, Vec<u8>)> {
    let mut v = Vec::new();
    v.push((
        "novatel_binary",
        Format::Novatel,
        repeat_until(|i, o| {
            novatel::encode_bestpos_binary(&bestpos(i), 1687, 419_928_000 + 50 * i as u32, o);
            novatel::encode_bestvel_binary(&bestvel(i), 1687, 419_928_000 + 50 * i as u32, o);
            if i % 20 == 0 {
                let d = PsrDop {
                    header: Header::new(novatel::id::PSRDOP, 1687, 0),
                    pdop: 1.5,
                    hdop: 0.8,
                    prns: FixedVec::from_slice(&[16, 3, 30, 20, 6, 13, 7, 19]),
                    ..PsrDop::default()
                };
                novatel::encode_psrdop_binary(&d, 1687, 419_928_000, o);
            }
        }),
    ));
    let mut scratch = Vec::new();
    v.push((
        "novatel_ascii",
        Format::Novatel,
        repeat_until(|i, o| {
            let mut p = bestpos(i);
            p.header.encoding = novatel::Encoding::Ascii;
            novatel::encode_bestpos_ascii(&p, o, &mut scratch);
            novatel::encode_bestvel_ascii(&bestvel(i), o, &mut scratch);
        }),
    ));
    let talker = ShortStr::new(b"GP");
    v.push((
        "nmea",
        Format::Nmea,
        repeat_until(|i, o| {
            let t = 48_000.0 + 0.05 * i as f64;
            let g = nmea::Gga {
                talker,
                utc_time_s: Some(t),
                lat_deg: Some(51.116 + 1e-7 * i as f64),
                lon_deg: Some(-114.038),
                quality: 1,
                num_sats: Some(9),
                hdop: Some(1.0),
                height_msl_m: Some(1048.47),
                undulation_m: Some(-16.27),
                ..nmea::Gga::default()
            };
            nmea::encode_gga(&g, o, &mut scratch);
            let r = nmea::Rmc {
                talker,
                utc_time_s: Some(t),
                valid: true,
                lat_deg: g.lat_deg,
                lon_deg: g.lon_deg,
                speed_mps: Some(8.3),
                course_deg: Some(225.97),
                utc_date: Some(nmea::UtcDate {
                    year: 2015,
                    month: 4,
                    day: 13,
                }),
                mode: Some('A'),
                ..nmea::Rmc::default()
            };
            nmea::encode_rmc(&r, o, &mut scratch);
            let vt = nmea::Vtg {
                talker,
                course_true_deg: Some(224.592),
                course_mag_deg: Some(224.592),
                speed_mps: Some(8.3),
                mode: Some('D'),
            };
            nmea::encode_vtg(&vt, o, &mut scratch);
            let gs = nmea::Gst {
                talker,
                utc_time_s: Some(t),
                rms_m: Some(1.25),
                sigma_semi_major_m: Some(0.02),
                sigma_semi_minor_m: Some(0.01),
                orientation_deg: Some(-16.7566),
                sigma_lat_m: Some(0.02),
                sigma_lon_m: Some(0.01),
                sigma_alt_m: Some(0.03),
            };
            nmea::encode_gst(&gs, o, &mut scratch);
            if i % 10 == 0 {
                let ga = nmea::Gsa {
                    talker,
                    auto_mode: true,
                    fix_type: 3,
                    prns: FixedVec::from_slice(&[20, 16, 9, 3, 7, 10, 23, 19, 27, 30]),
                    pdop: Some(1.64),
                    hdop: Some(0.98),
                    vdop: Some(1.31),
                };
                nmea::encode_gsa(&ga, o, &mut scratch);
                nmea::encode_hdt(
                    &nmea::Hdt {
                        talker,
                        heading_deg: Some(275.432),
                    },
                    o,
                    &mut scratch,
                );
            }
        }),
    ));
    v.push((
        "ubx",
        Format::Ubx,
        repeat_until(|i, o| {
            let p = ubx::NavPvt {
                gps_tow_ms: 1000 * i as u32,
                year: 2024,
                month: 1,
                day: 30,
                fix_type: 3,
                flags: 1,
                num_sv: 14,
                lat_deg: 48.7409605,
                lon_deg: 9.3117328,
                height_ellipsoid_m: 311.221,
                height_msl_m: 263.61,
                ground_speed_mps: 0.832,
                ..ubx::NavPvt::default()
            };
            ubx::encode_nav_pvt(&p, o);
            for k in 0..10 {
                let mut m = ubx::EsfMeas {
                    time_tag_ms: 1000 * i as u32 + 10 * k,
                    ..ubx::EsfMeas::default()
                };
                for (t, val) in [
                    (14, 0.01),
                    (13, -0.02),
                    (5, 0.03),
                    (16, 0.1),
                    (17, 0.2),
                    (18, 9.8),
                ] {
                    m.items.push(ubx::esf_item(t, val));
                }
                ubx::encode_esf_meas(&m, o);
            }
        }),
    ));
    let gpsd = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/gpsd-ublox-m8l/ublox-neo-m8l.log"
    ))
    .expect("gpsd u-blox capture missing");
    v.push(("ubx_gpsd_capture", Format::Ubx, gpsd));
    v.push((
        "kvh_binary",
        Format::KvhBinary,
        repeat_until(|i, o| {
            let s = kvh::KvhSample {
                mode: kvh::KvhMode::Rate,
                valid: true,
                sync_counter: Some((i & 3) as u8),
                rate_radps: Some(0.001 * (i % 100) as f64),
                ..kvh::KvhSample::default()
            };
            kvh::encode_binary(&s, o);
        }),
    ));
    v.push((
        "kvh_ascii",
        Format::KvhAscii,
        repeat_until(|i, o| kvh::encode_ascii(0.015733 * (i % 50) as f64 - 0.3, true, o)),
    ));
    v.push((
        "xsens_mtdata2",
        Format::Xsens,
        repeat_until(|i, o| {
            let m = xsens::MtData {
                mid: xsens::mid::MTDATA2,
                packet_counter: Some(i as u16),
                sample_time_fine: Some(100 * i as u32),
                euler_deg: Some([0.1, -0.2, 123.4]),
                acceleration_mps2: Some([0.1, 0.2, 9.81]),
                rate_of_turn_radps: Some([0.001, -0.002, 0.05]),
                status_word: Some(3),
                ..xsens::MtData::default()
            };
            xsens::encode_mtdata2(&m, o, &mut scratch);
        }),
    ));
    v.push((
        "candump",
        Format::Candump,
        repeat_until(|i, o| {
            let f = CanFrame::new(
                0xB4,
                false,
                &[0, 0, 0, 0, 0x1D, 0x0B, 0x7A, (i % 256) as u8],
            );
            can::candump::write_line(
                &f,
                1_533_226_488_584_954_000 + 24_000_000 * i as u64,
                "can0",
                o,
            );
        }),
    ));
    v.push((
        "slcan",
        Format::Slcan,
        repeat_until(|i, o| {
            let f = CanFrame::new(
                0xB4,
                false,
                &[0, 0, 0, 0, 0x1D, 0x0B, 0x7A, (i % 256) as u8],
            );
            can::slcan::encode_frame(&f, Some((i % 60_000) as u16), o);
        }),
    ));
    v
}

fn decode_all(format: Format, data: &[u8]) -> u64 {
    let mut dec = StreamDecoder::new(format);
    let mut n = 0u64;
    let mut sink = |m: Message| {
        black_box(&m);
        n += 1;
    };
    for chunk in data.chunks(4096) {
        dec.feed(chunk, &mut sink);
    }
    n
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("framer+decoder");
    for (name, format, data) in streams() {
        let msgs = decode_all(format, &data);
        assert!(msgs > 0, "{name}: stream decodes to nothing");
        g.throughput(Throughput::Bytes(data.len() as u64));
        g.bench_function(name, |b| b.iter(|| decode_all(format, black_box(&data))));
    }
    // The `nmea` crate on the same NMEA lines, for the "why not the crate" note.
    let nmea_stream = streams()
        .into_iter()
        .find(|s| s.0 == "nmea")
        .map(|s| s.2)
        .unwrap_or_default();
    let text = String::from_utf8(nmea_stream).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    g.throughput(Throughput::Bytes(text.len() as u64));
    g.bench_function("nmea_crate_parse_str", |b| {
        b.iter(|| {
            let mut ok = 0u64;
            for l in &lines {
                if ::nmea::parse_str(black_box(l)).is_ok() {
                    ok += 1;
                }
            }
            ok
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
