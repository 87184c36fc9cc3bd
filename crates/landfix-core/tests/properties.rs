//! Property tests: arbitrary input never panics, and the reported covariance stays symmetric
//! positive semi-definite whatever the input.

use landfix_core::config::{Config, Mode};
use landfix_core::engine::Engine;
use landfix_core::{
    FixQuality, FogAngle, GnssDop, GnssFix, HeadingSample, ImuSample, OdometerSpeed, Sample,
    SensorData,
};
use proptest::prelude::*;

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -1e3f64..1e3,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e300),
        1 => Just(0.0),
    ]
}

fn opt() -> impl Strategy<Value = Option<f64>> {
    prop_oneof![Just(None), any_f64().prop_map(Some)]
}

fn data() -> impl Strategy<Value = SensorData> {
    prop_oneof![
        (
            -91.0f64..91.0,
            -200.0f64..200.0,
            any_f64(),
            opt(),
            opt(),
            opt(),
            opt(),
            0u8..6
        )
            .prop_map(|(lat, lon, h, pdop, se, v, course, q)| {
                let mut f = GnssFix::position(lat, lon, h);
                f.pdop = pdop;
                f.sigma_e_m = se;
                f.sigma_n_m = se;
                f.speed_mps = v;
                f.course_deg = course;
                f.quality = [
                    FixQuality::NoFix,
                    FixQuality::DeadReckoning,
                    FixQuality::Single,
                    FixQuality::Differential,
                    FixQuality::RtkFloat,
                    FixQuality::RtkFixed,
                ][q as usize];
                SensorData::Gnss(f)
            }),
        any_f64().prop_map(|p| SensorData::Dop(GnssDop {
            pdop: p,
            hdop: None
        })),
        any_f64().prop_map(|a| SensorData::Fog(FogAngle { angle_rad: a })),
        (any_f64(), any_f64(), opt()).prop_map(|(a, w, p)| {
            let mut i = ImuSample::planar(a, w);
            i.pitch_rad = p;
            SensorData::Imu(i)
        }),
        any_f64().prop_map(|v| SensorData::Odometer(OdometerSpeed { speed_mps: v })),
        (any_f64(), opt()).prop_map(|(y, s)| SensorData::Heading(HeadingSample {
            yaw_rad: y,
            sigma_rad: s
        })),
    ]
}

fn sample() -> impl Strategy<Value = (f64, f64, SensorData)> {
    (0.0f64..0.05, 0.0f64..0.3, data())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn garbage_never_panics_and_covariance_stays_psd(
        steps in prop::collection::vec(sample(), 1..400),
        paper in any::<bool>(),
        absolute in any::<bool>(),
    ) {
        let mut cfg = Config { mode: if paper { Mode::Paper } else { Mode::Extended }, ..Config::default() };
        cfg.heading.use_absolute_heading = absolute;
        let mut e = Engine::new(&cfg).unwrap();
        let mut out = Vec::new();
        let mut t = 0.0;
        for (dt, lat, d) in steps {
            t += dt;
            e.push(Sample { t_meas_s: t, t_arrival_s: t + lat, data: d }, &mut out);
        }
        e.finish(&mut out);
        for s in &out {
            let (se, sn, c) = (s.sigma_east_m, s.sigma_north_m, s.cov_en_m2);
            prop_assert!(se.is_finite() && sn.is_finite() && c.is_finite(), "{s:?}");
            // PSD 2×2: non-negative diagonal and |c| ≤ σe·σn.
            prop_assert!(se >= 0.0 && sn >= 0.0);
            prop_assert!(c.abs() <= se * sn * (1.0 + 1e-9) + 1e-12, "{se} {sn} {c}");
            prop_assert!(s.sigma_speed_mps.is_finite() && s.sigma_yaw_rad.is_finite());
            prop_assert!(s.t_s.is_finite() && (0.0..360.0).contains(&s.heading_deg), "{s:?}");
        }
    }
}
