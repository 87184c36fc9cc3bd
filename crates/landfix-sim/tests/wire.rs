//! The wire streams decode, with `landfix-proto`'s own decoders, back to the samples they encode.

use landfix_core::{SensorData, geodesy::wrap_pi};
use landfix_proto::can::dbc::{LANDFIX_VEHICLE_DBC, SignalDecoder};
use landfix_proto::{Format, Message, StreamDecoder};
use landfix_sim::{Scenario, wire};

fn decode(format: Format, bytes: &[u8]) -> (Vec<Message>, landfix_proto::FramingStats) {
    let mut dec = StreamDecoder::new(format);
    let mut out = Vec::new();
    // Feed in uneven chunks, as a serial port delivers them.
    for chunk in bytes.chunks(777) {
        dec.feed(chunk, &mut |m| out.push(m));
    }
    (out, dec.stats())
}

#[test]
fn every_stream_round_trips() {
    let sim = landfix_sim::simulate(&Scenario::short_scenario(), 3).unwrap();
    let w = wire::encode(&sim.samples).unwrap();
    let of = |f: fn(&SensorData) -> bool| {
        sim.samples
            .iter()
            .filter(|s| f(&s.data))
            .copied()
            .collect::<Vec<_>>()
    };

    // NovAtel: one BESTPOS per GNSS sample, same position bits, usable exactly when the fix was.
    let gnss = of(|d| matches!(d, SensorData::Gnss(_)));
    let (msgs, st) = decode(Format::Novatel, &w.novatel.bytes);
    assert_eq!(st.checksum_failures, 0);
    assert_eq!(st.bytes_skipped, 0);
    let pos: Vec<_> = msgs
        .iter()
        .filter_map(|m| {
            if let Message::BestPos(p) = m {
                Some(*p)
            } else {
                None
            }
        })
        .collect();
    let dops = msgs
        .iter()
        .filter(|m| matches!(m, Message::PsrDop(_)))
        .count();
    assert_eq!(pos.len(), gnss.len());
    assert_eq!(w.novatel.arrivals.len(), gnss.len());
    assert!(
        dops as f64
            >= 0.9 * sim.stats.duration_s * (sim.stats.gnss_fixes as f64 / gnss.len() as f64)
    );
    for (p, s) in pos.iter().zip(&gnss) {
        let SensorData::Gnss(g) = s.data else {
            unreachable!()
        };
        let usable = p.solution_status == landfix_proto::novatel::SolutionStatus::SOL_COMPUTED;
        assert_eq!(usable, g.quality.is_usable());
        assert!((p.header.gps_tow_s - wire::TOW_OFFSET_S - s.t_meas_s).abs() < 5e-4);
        if usable {
            assert_eq!(p.lat_deg, g.lat_deg);
            assert_eq!(p.lon_deg, g.lon_deg);
            assert!((p.height_ellipsoid_m() - g.height_m).abs() < 1e-3);
        }
    }

    // KVH: angle = −FOG angle (clockwise-positive gyro), within the 360°/2²³ LSB.
    let fog = of(|d| matches!(d, SensorData::Fog(_)));
    let (msgs, st) = decode(Format::KvhBinary, &w.kvh.bytes);
    assert_eq!(st.checksum_failures, 0);
    let k: Vec<_> = msgs
        .iter()
        .filter_map(|m| {
            if let Message::Kvh(k) = m {
                Some(*k)
            } else {
                None
            }
        })
        .collect();
    // The decoder needs a few words to lock onto the byte phase (sync counter), then sees all.
    assert!(
        k.len() + 16 >= fog.len() && k.len() <= fog.len(),
        "{} of {}",
        k.len(),
        fog.len()
    );
    let lsb_rad = (360.0f64 / 8_388_608.0).to_radians();
    let off = fog.len() - k.len();
    for (d, s) in k.iter().zip(&fog[off..]) {
        let SensorData::Fog(f) = s.data else {
            unreachable!()
        };
        assert!(d.valid);
        assert!(
            wrap_pi(d.angle_rad.unwrap() + f.angle_rad).abs() <= lsb_rad,
            "{d:?} vs {}",
            f.angle_rad
        );
    }

    // Xsens: specific force and rates to f32 precision; pitch back through the ENU Euler sign.
    let imu = of(|d| matches!(d, SensorData::Imu(_)));
    let (msgs, st) = decode(Format::Xsens, &w.xsens.bytes);
    assert_eq!(st.checksum_failures, 0);
    let x: Vec<_> = msgs
        .iter()
        .filter_map(|m| {
            if let Message::XsensData(x) = m {
                Some(*x)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(x.len(), imu.len());
    for (d, s) in x.iter().zip(&imu) {
        let SensorData::Imu(i) = s.data else {
            unreachable!()
        };
        let a = d.acceleration_mps2.unwrap();
        assert!((a[0] - i.accel_fwd_mps2).abs() < 1e-5 && (a[2] - i.accel_up_mps2).abs() < 1e-5);
        assert!((d.rate_of_turn_radps.unwrap()[2] - i.gyro_up_radps).abs() < 1e-6);
        assert!((-d.euler_deg.unwrap()[1].to_radians() - i.pitch_rad.unwrap()).abs() < 1e-6);
    }

    // CAN: the DBC speed in km/h, to its 0.01 km/h quantum; candump timestamps are arrival times.
    let odo = of(|d| matches!(d, SensorData::Odometer(_)));
    let (msgs, _) = decode(Format::Candump, &w.can.bytes);
    let dec = SignalDecoder::from_dbc_str(LANDFIX_VEHICLE_DBC, "VEHICLE_SPEED", "SPEED").unwrap();
    let frames: Vec<_> = msgs
        .iter()
        .filter_map(|m| {
            if let Message::Can(f) = m {
                Some(*f)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(frames.len(), odo.len());
    for (f, s) in frames.iter().zip(&odo) {
        let SensorData::Odometer(o) = s.data else {
            unreachable!()
        };
        let kmh = dec.decode(f).unwrap();
        assert!(
            (kmh - o.speed_mps * 3.6).abs() < 0.006,
            "{kmh} vs {}",
            o.speed_mps * 3.6
        );
        assert!((f.timestamp_ns.unwrap() as f64 * 1e-9 - s.t_arrival_s).abs() < 1e-6);
    }
}

#[test]
fn sidecars_are_ordered_and_cover_the_bytes() {
    let sim = landfix_sim::simulate(&Scenario::short_scenario(), 3).unwrap();
    let w = wire::encode(&sim.samples).unwrap();
    for st in [&w.novatel, &w.kvh, &w.xsens, &w.can] {
        let mut end = 0;
        for a in &st.arrivals {
            assert_eq!(a.offset_bytes, end, "contiguous");
            assert!(a.len_bytes > 0 && a.t_arrival_s >= a.t_meas_s);
            end += a.len_bytes;
        }
        assert_eq!(end, st.bytes.len());
        assert!(
            st.arrivals
                .windows(2)
                .all(|p| p[0].t_arrival_s <= p[1].t_arrival_s)
        );
        assert!(st.arrivals_csv().lines().count() == st.arrivals.len() + 1);
    }
}
