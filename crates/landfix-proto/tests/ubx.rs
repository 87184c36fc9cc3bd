//! u-blox UBX: the gpsd NEO-M8L capture (golden counts from its SOURCE.md, NAV-PVT and ESF-MEAS
//! values against gpsd's expected output `.chk`), round trips, chunking, corruption.

mod common;
use std::collections::BTreeMap;

use common::*;
use landfix_proto::ubx::{self, EsfValue};
use landfix_proto::{DecoderOptions, FixedVec, Format, Message};
use proptest::prelude::*;

fn capture() -> Vec<u8> {
    std::fs::read(shared_data("gpsd-ublox-m8l/ublox-neo-m8l.log")).expect("read capture")
}

fn counts(m: &[Message]) -> BTreeMap<String, usize> {
    let mut c = BTreeMap::new();
    for x in m {
        *c.entry(x.type_name()).or_insert(0) += 1;
    }
    c
}

#[test]
fn gpsd_capture_decodes_to_the_documented_message_counts() {
    let data = capture();
    let m = assert_chunking_invariant(Format::Ubx, DecoderOptions::default(), &data);
    let c = counts(&m);
    // SOURCE.md (pyubx2): ESF-MEAS 612, HNR-PVT/ATT/INS 189 each, 19 each of the 1 Hz set, 14 GNTXT.
    let want: &[(&str, usize)] = &[
        ("ESF-MEAS", 612),
        ("HNR-PVT", 189),
        ("HNR-ATT", 189),
        ("HNR-INS", 189),
        ("NAV-PVT", 19),
        ("NAV-SAT", 19),
        ("NAV-POSECEF", 19),
        ("NAV-DOP", 19),
        ("NAV-VELECEF", 19),
        ("NAV-TIMEGPS", 19),
        ("NAV-EELL", 19),
        ("NAV-EOE", 19),
        ("ESF-STATUS", 19),
        ("ESF-ALG", 19),
        ("ESF-INS", 19),
        ("TXT", 14),
    ];
    for (name, n) in want {
        assert_eq!(c.get(*name).copied().unwrap_or(0), *n, "{name}: {c:?}");
    }
    assert_eq!(
        c.values().sum::<usize>(),
        want.iter().map(|w| w.1).sum::<usize>(),
        "unexpected extra types: {c:?}"
    );
    let (_, s) = decode(Format::Ubx, &data);
    assert_eq!(s.checksum_failures, 0);
    // Only the 974-byte `#` comment header in front of the binary stream is skipped (its 19 line
    // feeds are consumed as terminators, not counted).
    let header = &data[..974];
    assert_eq!(header[0], b'#');
    let newlines = header.iter().filter(|&&b| b == b'\n' || b == b'\r').count() as u64;
    assert_eq!(s.bytes_skipped, 974 - newlines, "{s:?}");
    assert_eq!(s.resyncs, 1);
}

/// Pulls `"key":value` out of a gpsd JSON line (numbers and strings; no nesting needed).
fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let k = format!("\"{key}\":");
    let i = line.find(&k)? + k.len();
    let rest = &line[i..];
    let rest = rest.strip_prefix('"').unwrap_or(rest);
    let end = rest.find([',', '}', '"']).unwrap_or(rest.len());
    Some(&rest[..end])
}

#[test]
fn nav_pvt_positions_and_times_match_gpsd_chk() {
    let (m, _) = decode(Format::Ubx, &capture());
    let pvts: Vec<ubx::NavPvt> = m
        .iter()
        .filter_map(|x| {
            if let Message::NavPvt(p) = x {
                Some(*p)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(pvts.len(), 19);
    let chk =
        std::fs::read_to_string(shared_data("gpsd-ublox-m8l/ublox-neo-m8l.log.chk")).expect("chk");
    // gpsd reports NAV-PVT epochs as TPV with status 2 (HNR-PVT ones carry status 6) at whole seconds.
    let tpvs: Vec<&str> = chk
        .lines()
        .filter(|l| l.contains("\"class\":\"TPV\"") && l.contains("\"status\":2,"))
        .collect();
    assert!(
        tpvs.len() >= 17,
        "only {} NAV-PVT TPVs in the chk",
        tpvs.len()
    );
    let mut matched = 0;
    for t in &tpvs {
        let time = field(t, "time").expect("time");
        let p = pvts
            .iter()
            .find(|p| {
                // UTC = date + time + nano (nano may be negative: round to ms like gpsd).
                let ms =
                    i64::from(p.second) * 1000 + (i64::from(p.nano_ns) as f64 / 1e6).round() as i64;
                let (sec, msec) = (ms.div_euclid(1000), ms.rem_euclid(1000));
                let s = format!(
                    "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{:03}Z",
                    p.year, p.month, p.day, p.hour, p.minute, sec, msec
                );
                s == time
            })
            .unwrap_or_else(|| panic!("no NAV-PVT for TPV time {time}"));
        let num = |k| {
            field(t, k)
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or_else(|| panic!("{k} in {t}"))
        };
        // gpsd prints lat/lon with 9 decimals from the same 1e-7 deg integers, heights with 4
        // from mm integers: equality to print resolution.
        assert!(
            (p.lat_deg - num("lat")).abs() < 1e-9,
            "{time} lat {} vs {}",
            p.lat_deg,
            num("lat")
        );
        assert!((p.lon_deg - num("lon")).abs() < 1e-9, "{time} lon");
        assert!(
            (p.height_ellipsoid_m - num("altHAE")).abs() < 1e-4,
            "{time} altHAE"
        );
        assert!(
            (p.height_msl_m - num("altMSL")).abs() < 1e-4,
            "{time} altMSL"
        );
        assert!(
            (p.ground_speed_mps - num("speed")).abs() < 1e-3,
            "{time} speed"
        );
        assert!((p.head_mot_deg - num("track")).abs() < 1e-4, "{time} track");
        assert_eq!(p.fix_type, 4, "GNSS+DR throughout (SOURCE.md)");
        matched += 1;
    }
    assert_eq!(matched, tpvs.len());
    // GPS time of week and UTC agree: iTOW − (UTC seconds of week) = 18 leap seconds.
    let p = pvts[5];
    let utc_sow = 2.0 * 86400.0
        + f64::from(p.hour) * 3600.0
        + f64::from(p.minute) * 60.0
        + f64::from(p.second)
        + f64::from(p.nano_ns) * 1e-9; // 2024-01-30 is a Tuesday
    let gps_sow = f64::from(p.gps_tow_ms) / 1000.0;
    assert!(
        (gps_sow - utc_sow - 18.0).abs() < 1e-3,
        "{gps_sow} vs {utc_sow}"
    );
}

#[test]
fn esf_meas_values_match_gpsd_chk() {
    let (m, _) = decode(Format::Ubx, &capture());
    let meas: Vec<ubx::EsfMeas> = m
        .iter()
        .filter_map(|x| {
            if let Message::EsfMeas(e) = x {
                Some(*e)
            } else {
                None
            }
        })
        .collect();
    let chk =
        std::fs::read_to_string(shared_data("gpsd-ublox-m8l/ublox-neo-m8l.log.chk")).expect("chk");
    let lines: Vec<&str> = chk.lines().filter(|l| l.contains("UBX-ESF-MEAS")).collect();
    assert_eq!(meas.len(), 612);
    // gpsd's output is not one line per message (it prints 613 lines, one time tag twice and
    // skips a wheel-tick-only message), so each decoded IMU message is matched to a chk line with
    // the same time tag on which every IMU value agrees.
    let mut compared = 0;
    for e in &meas {
        let mut items = Vec::new();
        for it in e.items.as_slice() {
            match it.value() {
                // gpsd prints deg/s and m/s² with 5 decimals, °C with 2: agree to that.
                EsfValue::GyroRadps(a, v) => {
                    items.push((["gyro_x", "gyro_y", "gyro_z"][a], v.to_degrees()))
                }
                EsfValue::AccelMps2(a, v) => items.push((["acc_x", "acc_y", "acc_z"][a], v)),
                EsfValue::GyroTempC(v) => items.push(("gyro_temp", v)),
                _ => {}
            }
        }
        if items.is_empty() {
            continue;
        }
        let tag = format!("\"timeTag\":{},", e.time_tag_ms);
        let hit = lines.iter().any(|l| {
            l.contains(&tag)
                && items.iter().all(|(k, v)| {
                    field(l, k)
                        .and_then(|w| w.parse::<f64>().ok())
                        .is_some_and(|w| (v - w).abs() < 6e-6)
                })
        });
        assert!(
            hit,
            "no gpsd line agrees with ESF-MEAS at {}: {items:?}",
            e.time_tag_ms
        );
        compared += items.len();
    }
    // 211 samples each of 7 IMU types (SOURCE.md).
    assert_eq!(compared, 7 * 211);
}

#[test]
fn esf_status_lists_six_sensors_in_use() {
    let (m, _) = decode(Format::Ubx, &capture());
    let st: Vec<ubx::EsfStatus> = m
        .iter()
        .filter_map(|x| {
            if let Message::EsfStatus(e) = x {
                Some(*e)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(st.len(), 19);
    for s in &st {
        let used: Vec<u8> = s
            .sensors
            .as_slice()
            .iter()
            .filter(|x| x.used)
            .map(|x| x.sensor_type)
            .collect();
        let mut u = used.clone();
        u.sort_unstable();
        assert_eq!(u, vec![5, 13, 14, 16, 17, 18], "{s:?}");
    }
    let dops: Vec<ubx::NavDop> = m
        .iter()
        .filter_map(|x| {
            if let Message::NavDop(e) = x {
                Some(*e)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(dops.len(), 19);
    assert!(
        dops.iter()
            .all(|d| d.pdop > 0.5 && d.pdop < 10.0 && d.hdop <= d.pdop)
    );
}

#[test]
fn corrupted_capture_never_yields_a_bad_frame() {
    let clean = capture();
    let (good, _) = decode(Format::Ubx, &clean);
    let mut c = clean.clone();
    // Flip a bit every 997 bytes (~66 flips over the capture).
    for i in (1000..c.len()).step_by(997) {
        c[i] ^= 0x04;
    }
    let (m, s) = decode(Format::Ubx, &c);
    let flips = (1000..c.len()).step_by(997).count();
    assert_eq!(flips, 66);
    // Measured: 64 checksum failures (a flip in a sync or length byte is a skip instead) and
    // exactly one message lost per flip — the framer resyncs at the very next frame.
    assert!(
        s.checksum_failures >= 60 && s.checksum_failures <= flips as u64,
        "{s:?}"
    );
    assert_eq!(
        good.len() - m.len(),
        flips,
        "one lost message per flipped bit"
    );
    for x in &m {
        assert!(good.contains(x), "corrupted stream produced {x:?}");
    }
}

proptest! {
    #[test]
    fn nav_pvt_round_trip(tow in any::<u32>(), lat in -900_000_000i32..900_000_000, lon in -1_800_000_000i32..1_800_000_000,
                          h_mm in -1_000_000i32..10_000_000, vn in -100_000i32..100_000, nano in -1_000_000_000i32..1_000_000_000,
                          fix in 0u8..6, flags in any::<u8>(), head in 0i32..36_000_000) {
        let p = ubx::NavPvt { gps_tow_ms: tow, year: 2024, month: 1, day: 30, hour: 15, minute: 31, second: 52, valid: 7,
            nano_ns: nano, fix_type: fix, flags, num_sv: 14, lat_deg: f64::from(lat) * 1e-7, lon_deg: f64::from(lon) * 1e-7,
            height_ellipsoid_m: f64::from(h_mm) * 1e-3, height_msl_m: f64::from(h_mm - 47_000) * 1e-3,
            vel_north_mps: f64::from(vn) * 1e-3, ground_speed_mps: f64::from(vn.abs()) * 1e-3,
            head_mot_deg: f64::from(head) * 1e-5, pdop: 1.23, ..ubx::NavPvt::default() };
        let mut out = Vec::new();
        ubx::encode_nav_pvt(&p, &mut out);
        let (m, _) = decode(Format::Ubx, &out);
        prop_assert_eq!(m, vec![Message::NavPvt(p)]);
    }

    #[test]
    fn esf_meas_round_trip(tt in any::<u32>(), vals in prop::collection::vec((prop::sample::select(vec![5u8, 13, 14, 16, 17, 18, 12, 11, 10]), -1000.0f64..1000.0), 0..31)) {
        let mut e = ubx::EsfMeas { time_tag_ms: tt, provider_id: 0, ..ubx::EsfMeas::default() };
        for (t, v) in &vals { e.items.push(ubx::esf_item(*t, *v)); }
        e.flags = (vals.len() as u16) << 11;
        let mut out = Vec::new();
        ubx::encode_esf_meas(&e, &mut out);
        let (m, _) = decode(Format::Ubx, &out);
        prop_assert_eq!(m, vec![Message::EsfMeas(e)]);
    }

    #[test]
    fn esf_status_and_nav_dop_round_trip(n in 0usize..32, tow in any::<u32>()) {
        let mut s = ubx::EsfStatus { gps_tow_ms: tow, version: 2, fusion_mode: 1, num_sens: n as u8, sensors: FixedVec::default() };
        for i in 0..n { s.sensors.push(ubx::EsfSensorStatus { sensor_type: (i % 20) as u8, used: i % 2 == 0, ready: true,
            calib_status: (i % 4) as u8, time_status: 2, freq_hz: 100, faults: 0 }); }
        let d = ubx::NavDop { gps_tow_ms: tow, gdop: 1.5, pdop: 1.25, tdop: 0.75, vdop: 1.0, hdop: 0.5, ndop: 0.25, edop: 0.37 };
        let mut out = Vec::new();
        ubx::encode_esf_status(&s, &mut out);
        ubx::encode_nav_dop(&d, &mut out);
        let (m, _) = decode(Format::Ubx, &out);
        prop_assert_eq!(m, vec![Message::EsfStatus(s), Message::NavDop(d)]);
    }
}
