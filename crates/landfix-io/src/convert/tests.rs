//! Unit tests of the conversions.

use super::*;

#[test]
fn native_quality_codes_map_to_fix_quality() {
    use FixQuality::*;
    let ok = SolutionStatus::SOL_COMPUTED;
    for (t, q) in [
        (PositionType::NONE, NoFix),
        (PositionType::SINGLE, Single),
        (PositionType::FIXEDPOS, Single),
        (PositionType::PSRDIFF, Differential),
        (PositionType::WAAS, Differential),
        (PositionType::PPP, Differential),
        (PositionType::NARROW_FLOAT, RtkFloat),
        (PositionType::L1_FLOAT, RtkFloat),
        (PositionType::NARROW_INT, RtkFixed),
        (PositionType::WIDE_INT, RtkFixed),
        (PositionType::PROPAGATED, DeadReckoning),
        (PositionType::INS_RTKFIXED, DeadReckoning),
        (PositionType::DOPPLER_VELOCITY, NoFix),
        (PositionType(99), NoFix),
    ] {
        assert_eq!(novatel_fix_quality(ok, t), q, "{t:?}");
    }
    let bad = SolutionStatus::INSUFFICIENT_OBS;
    assert_eq!(novatel_fix_quality(bad, PositionType::NARROW_INT), NoFix);

    let gga = [
        NoFix,
        Single,
        Differential,
        Single,
        RtkFixed,
        RtkFloat,
        DeadReckoning,
    ];
    for (digit, q) in gga.into_iter().enumerate() {
        assert_eq!(gga_fix_quality(digit as u8), q, "GGA {digit}");
    }
    assert_eq!(
        (gga_fix_quality(7), gga_fix_quality(9)),
        (NoFix, Differential)
    );

    // (fixType, flags): gnssFixOK = bit 0, diffSoln = bit 1, carrSoln = bits 6-7.
    for (fix_type, flags, q) in [
        (3, 0b0000_0000, NoFix),
        (0, 0b0000_0001, NoFix),
        (1, 0b0000_0001, DeadReckoning),
        (2, 0b0000_0001, Single),
        (3, 0b0000_0011, Differential),
        (4, 0b0100_0001, RtkFloat),
        (3, 0b1000_0011, RtkFixed),
        (5, 0b0000_0001, NoFix),
    ] {
        assert_eq!(ubx_fix_quality(fix_type, flags), q, "{fix_type} {flags:#b}");
    }
}

fn spec(format: Format) -> ConverterSpec {
    ConverterSpec {
        format,
        latency_s: 0.01,
        gyro_sign: -1.0,
        gyro_period_s: 0.001,
        can_signal: None,
        use_log_time: false,
        device_time: true,
    }
}

#[test]
fn nmea_date_gives_gps_time_and_rmc_speed_joins_gga() {
    use landfix_proto::nmea::{Gga, Rmc, UtcDate};
    let mut c = SourceConverter::new(spec(Format::Nmea));
    let mut out = Vec::new();
    let gga = Gga {
        utc_time_s: Some(3600.5),
        lat_deg: Some(52.5),
        lon_deg: Some(13.4),
        quality: 1,
        height_msl_m: Some(40.0),
        undulation_m: Some(2.0),
        ..Gga::default()
    };
    // Before any date: arrival − latency, no GPS time.
    c.convert(&Message::Gga(gga), 100.0, &mut out);
    assert!(!c.gives_gps_time);
    assert!((out[0].t_meas_s - 99.99).abs() < 1e-12);
    let rmc = Rmc {
        utc_time_s: Some(3601.0),
        valid: true,
        speed_mps: Some(4.0),
        course_deg: Some(90.0),
        utc_date: Some(UtcDate {
            year: 2026,
            month: 12,
            day: 13,
        }),
        ..Rmc::default()
    };
    c.convert(&Message::Rmc(rmc), 100.4, &mut out);
    c.convert(
        &Message::Gga(Gga {
            utc_time_s: Some(3601.0),
            ..gga
        }),
        100.5,
        &mut out,
    );
    assert!(c.gives_gps_time);
    let SensorData::Gnss(g) = out[1].data else {
        panic!()
    };
    assert_eq!(g.speed_mps, Some(4.0));
    assert_eq!(g.course_deg, Some(90.0));
    assert!((g.height_m - 42.0).abs() < 1e-12);
    // First GPS observation: epoch = arrival − latency, and GPS time maps back. GPS seconds
    // since 1980 are ≈ 1.5e9, where an f64 step is 0.24 µs: that is the mapping's
    // resolution, so compare to 1 µs.
    assert!((out[1].t_meas_s - 100.49).abs() < 1e-6);
    let gps = c.mapper().device_time_of(out[1].t_meas_s).unwrap();
    assert!((gps - gps_of_utc(days_from_civil(2026, 12, 13), 3601.0)).abs() < 1e-6);
}

#[test]
fn kvh_rate_is_integrated_with_sign_and_xsens_ned_is_turned_to_flu() {
    use landfix_proto::kvh::{KvhMode, KvhSample};
    let mut c = SourceConverter::new(spec(Format::KvhBinary));
    let mut out = Vec::new();
    for i in 0..3 {
        let k = KvhSample {
            mode: KvhMode::Rate,
            valid: true,
            rate_radps: Some(0.1),
            ..KvhSample::default()
        };
        c.convert(&Message::Kvh(k), 1.0 + 0.001 * f64::from(i), &mut out);
    }
    // Clockwise-positive 0.1 rad/s for 3 ms = −0.3 mrad counter-clockwise.
    let SensorData::Fog(f) = out[2].data else {
        panic!()
    };
    assert!((f.angle_rad + 0.0003).abs() < 1e-12);
    // An invalid record is not fused.
    c.convert(&Message::Kvh(KvhSample::default()), 1.01, &mut out);
    assert_eq!(out.len(), 3);
    assert_eq!(c.unusable, 1);

    let mut x = SourceConverter::new(spec(Format::Xsens));
    let m = landfix_proto::xsens::MtData {
        acceleration_mps2: Some([1.0, 2.0, -9.8]),
        rate_of_turn_radps: Some([0.1, 0.2, 0.3]),
        euler_deg: Some([10.0, 5.0, 0.0]),
        frame: landfix_proto::xsens::CoordFrame::Ned,
        ..Default::default()
    };
    x.convert(&Message::XsensData(m), 2.0, &mut out);
    let SensorData::Imu(i) = out[3].data else {
        panic!()
    };
    assert_eq!(
        (i.accel_fwd_mps2, i.accel_left_mps2, i.accel_up_mps2),
        (1.0, -2.0, 9.8)
    );
    assert_eq!(
        (i.gyro_fwd_radps, i.gyro_left_radps, i.gyro_up_radps),
        (0.1, -0.2, -0.3)
    );
    // NED pitch is nose-up positive already; roll right-side-down positive in both.
    assert!((i.pitch_rad.unwrap() - 5f64.to_radians()).abs() < 1e-12);
    assert!((i.roll_rad.unwrap() - 10f64.to_radians()).abs() < 1e-12);
}

#[test]
fn units() {
    assert_eq!(speed_to_mps(36.0, "km/h"), Some(10.0));
    assert_eq!(speed_to_mps(1.0, " MPH "), Some(0.447_04));
    assert_eq!(speed_to_mps(1.0, "rpm"), None);
}
