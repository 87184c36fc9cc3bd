use super::*;
use crate::evaluate::smartloc::{LibrsfMetrics, SmartlocMetrics, SmartlocRun};
use landfix_core::{ImuSample, OdometerSpeed};
use landfix_eval::{EcefPoint, ReferencePoint, evaluate};

fn imu(t: f64, gyro_up: f64) -> Sample {
    Sample {
        t_meas_s: t,
        t_arrival_s: t + 0.01,
        data: SensorData::Imu(ImuSample::planar(0.0, gyro_up)),
    }
}

fn fog_angles(s: &[Sample]) -> Vec<(f64, f64)> {
    s.iter()
        .filter_map(|q| match q.data {
            SensorData::Fog(f) => Some((q.t_meas_s, f.angle_rad)),
            _ => None,
        })
        .collect()
}

#[test]
fn virtual_fog_integrates_a_constant_yaw_rate() {
    // 0.1 rad/s at 100 Hz for 2 s, plus one odometer sample that must be kept.
    let mut s: Vec<Sample> = (0..=200).map(|i| imu(1.0 + 0.01 * i as f64, 0.1)).collect();
    s.push(Sample {
        t_meas_s: 1.5,
        t_arrival_s: 1.5,
        data: SensorData::Odometer(OdometerSpeed { speed_mps: 3.0 }),
    });
    let out = with_virtual_fog(&s);
    assert_eq!(out.len(), s.len() + 201);
    assert!(out.windows(2).all(|w| w[0].t_arrival_s <= w[1].t_arrival_s));
    let fog = fog_angles(&out);
    assert_eq!(fog.len(), 201);
    for (t, a) in fog {
        assert!((a - 0.1 * (t - 1.0)).abs() < 1e-12, "t {t}: {a}");
    }
}

#[test]
fn virtual_fog_trapezoid_and_wrap() {
    // Rate ramps 0 → 2 rad/s over 1 s: trapezoid is exact for a linear rate, angle = t².
    let s: Vec<Sample> = (0..=10)
        .map(|i| imu(0.1 * i as f64, 0.2 * i as f64))
        .collect();
    let fog = fog_angles(&with_virtual_fog(&s));
    assert!((fog[10].1 - 1.0).abs() < 1e-12);
    // 4 rad/s for 1 s = 4 rad, wrapped to 4 − 2π.
    let s: Vec<Sample> = (0..=10).map(|i| imu(0.1 * i as f64, 4.0)).collect();
    let fog = fog_angles(&with_virtual_fog(&s));
    assert!((fog[10].1 - (4.0 - std::f64::consts::TAU)).abs() < 1e-12);
}

#[test]
fn no_virtual_fog_without_imu() {
    let s = vec![Sample {
        t_meas_s: 0.0,
        t_arrival_s: 0.0,
        data: SensorData::Odometer(OdometerSpeed { speed_mps: 1.0 }),
    }];
    assert_eq!(with_virtual_fog(&s), s);
}

#[test]
fn live_at_reference_takes_the_latest_valid_solution() {
    let sol = |t: f64, lat: f64, status| Solution {
        t_s: t,
        lat_deg: lat,
        lon_deg: 13.0,
        height_m: 0.0,
        status,
        ..Default::default()
    };
    let sols = [
        sol(1.0, 52.0, Status::GpsAided),
        sol(2.0, 53.0, Status::GpsAided),
        sol(2.5, 54.0, Status::Invalid),
    ];
    let r = Reference::from_ecef_track(
        "",
        [0.5, 2.0, 3.0]
            .iter()
            .map(|&t| EcefPoint::new(t, [0.0; 3]))
            .collect(),
    );
    let live = live_at_reference(&sols, &r);
    // 0.5 s: before any solution (skipped); 2.0 s: the one at 2.0; 3.0 s: still 2.0 (2.5 invalid).
    assert_eq!(live.len(), 2);
    let want = geodetic_to_ecef(53.0, 13.0, 0.0);
    assert_eq!(live[0], (2.0, want));
    assert_eq!(live[1], (3.0, want));
}

#[test]
fn outage_specs() {
    let w = outage_windows(None, "20:30,25:30", 100.0).unwrap();
    assert_eq!(w.len(), 2, "overlapping windows are kept apart");
    assert_eq!((w[0].start_s, w[0].duration_s), (120.0, 30.0));
    assert_eq!((w[1].start_s, w[1].duration_s), (125.0, 30.0));
    assert!(outage_windows(Some(" "), "20:30", 0.0).unwrap().is_empty());
    assert_eq!(parse_every(" 30 : 60").unwrap(), (30.0, 60.0));
    assert!(parse_every("30").is_err());
    assert!(parse_every("a:60").is_err());
}

#[test]
fn median_odd_even_empty() {
    assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
    assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), Some(2.5));
    assert_eq!(median(&mut []), None);
}

#[test]
fn engine_config_caps_the_output_rate() {
    let mut o = EvalDatasetOptions::default();
    o.config.engine.output_rate_hz = 400.0;
    assert_eq!(o.engine_config().engine.output_rate_hz, 100.0);
    o.config.engine.output_rate_hz = 10.0;
    assert_eq!(o.engine_config().engine.output_rate_hz, 10.0);
}

#[test]
fn tight_solutions_replace_non_finite_values() {
    let e = landfix_gnss::tight::TightEstimate {
        t_s: 5.0,
        ecef_m: geodetic_to_ecef(52.5, 13.4, 40.0),
        sigma_enu_m: [1.0, 2.0, 3.0],
        yaw_rad: f64::NAN,
        sigma_yaw_rad: f64::NAN,
        speed_mps: f64::INFINITY,
        yaw_rate_radps: 0.25,
        yaw_rate_bias_radps: 0.01,
        yaw_rate_scale_error: 0.0,
        speed_scale_error: 0.02,
        used_full: 0,
        downweighted: 0,
        dropped: 0,
        initialising: true,
        nlos_contamination: 0.0,
    };
    let s = &smartloc::tight_solutions(&[e])[0];
    assert!((s.lat_deg - 52.5).abs() < 1e-9 && (s.height_m - 40.0).abs() < 1e-6);
    assert_eq!((s.yaw_rad, s.speed_mps, s.yaw_rate_radps), (0.0, 0.0, 0.25));
    assert_eq!(s.sigma_yaw_rad, std::f64::consts::PI);
    assert_eq!(s.status, Status::Degraded);
    assert!((s.odometer_scale - 1.02).abs() < 1e-15);
    assert_eq!(s.sigma_up_m, 3.0);
}

fn keys(v: &serde_json::Value) -> Vec<&str> {
    v.as_object().unwrap().keys().map(String::as_str).collect()
}

#[test]
fn smartloc_run_entries_serialize_flat() {
    let spp = SmartlocRun {
        metrics: SmartlocMetrics::NameOnly {
            name: "spp_only".into(),
        },
        librsf: LibrsfMetrics::from(None),
    };
    let v = serde_json::to_value(&spp).unwrap();
    let want = [
        "librsf_epochs",
        "mean_up_m",
        "name",
        "p95_3d_m",
        "p95_h_m",
        "rmse_3d_m",
        "rmse_h_m",
    ];
    assert_eq!(keys(&v), want);
    assert!(v["rmse_3d_m"].is_null() && v["librsf_epochs"].is_null());
    // A scored run: the common metrics' keys and the libRSF columns side by side.
    let reference = Reference::new(
        (0..5)
            .map(|i| ReferencePoint {
                t_s: i as f64,
                lat_deg: 52.5,
                lon_deg: 13.4,
                height_m: 0.0,
                yaw_rad: None,
                speed_mps: None,
            })
            .collect(),
    )
    .unwrap();
    let m = evaluate(
        "tight",
        &[],
        &reference,
        &[],
        &[],
        None,
        &Default::default(),
    );
    let st = landfix_eval::NearestErrorStats {
        n: 7,
        rmse_3d_m: 13.0,
        rmse_h_m: 5.0,
        p95_h_m: 9.0,
        p95_3d_m: 20.0,
        mean_up_m: 11.5,
    };
    let run = SmartlocRun {
        metrics: SmartlocMetrics::Scored(Box::new(m)),
        librsf: Some(st).into(),
    };
    assert_eq!(run.name(), "tight");
    let v = serde_json::to_value(&run).unwrap();
    assert_eq!(v["name"], "tight");
    assert_eq!(v["librsf_epochs"], 7);
    assert_eq!(v["rmse_3d_m"], 13.0);
    assert!(v["horizontal_rmse_m"].is_null() && v["outages"].is_array());
    // A run without solutions says why (the one key RunMetrics writes only then).
    assert_eq!(v["no_data_reason"], "needs a GNSS fix (the input has none)");
    assert_eq!(keys(&v).len(), 14 + 6 + 1);
}

#[test]
fn report_json_sorts_keys_and_ends_with_newline() {
    let ev = DatasetEvaluation {
        report: comma2k19::Comma2k19Report {
            cpu_ratio_to_full_ekf: Default::default(),
            median_by_run: [(
                "extended".to_string(),
                comma2k19::MedianEndError {
                    median_end_error_pct: Some(0.7),
                    median_end_error_pct_ref_offset: None,
                },
            )]
            .into(),
            notes: vec!["n".into()],
            outage_summary: vec![],
            reference_time_offset_s: 0.12,
            runs: vec![],
        },
        markdown: String::new(),
        summary: String::new(),
        plots: None,
        exports: Exports {
            stem: "x".into(),
            runs: vec![],
            reference: Reference::from_ecef_track("", vec![]),
            t0_unix_s: None,
        },
    };
    let s = ev.report_json().unwrap();
    assert!(s.ends_with("}\n"));
    let v: serde_json::Value = serde_json::from_str(&s).unwrap();
    assert_eq!(
        keys(&v),
        [
            "cpu_ratio_to_full_ekf",
            "median_by_run",
            "notes",
            "outage_summary",
            "reference_time_offset_s",
            "runs"
        ]
    );
    assert_eq!(v["median_by_run"]["extended"]["median_end_error_pct"], 0.7);
    assert!(v["median_by_run"]["extended"]["median_end_error_pct_ref_offset"].is_null());
    // The declared field order is the written order: direct serialisation agrees.
    assert_eq!(serde_json::to_string_pretty(&ev.report).unwrap() + "\n", s);
}
