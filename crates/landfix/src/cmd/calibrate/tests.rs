//! Tests of `landfix calibrate`.

use super::*;
use landfix_core::Sample;

#[test]
fn fog_drift_snippet_from_a_sample_log() {
    // Two static recordings (gap of 100 s) at 100 Hz drifting −0.005 and −0.0048 °/s, with a
    // deterministic ±0.01° vibration ripple; the snippet must parse as TOML and carry the mean.
    let dir = std::env::temp_dir().join(format!("landfix-calib-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("static.jsonl");
    let mut text = String::new();
    for (k, d) in [(-0.005f64), -0.0048].iter().enumerate() {
        for i in 0..30_000 {
            let t = k as f64 * 400.0 + i as f64 * 0.01;
            let ang = (d * (i as f64 * 0.01) + 0.01 * (i as f64 * 0.37).sin()).to_radians();
            let s = Sample::at(
                t,
                SensorData::Fog(landfix_core::FogAngle { angle_rad: ang }),
            );
            text += &serde_json::to_string(&s).unwrap();
            text.push('\n');
        }
    }
    std::fs::write(&p, text).unwrap();
    let out = snippet(CalibrateCmd::FogDrift(FogArgs {
        samples: p,
        gap_s: 5.0,
        segment_s: None,
    }))
    .unwrap();
    let v: toml::Value = toml::from_str(&out).unwrap();
    let mean = v["fog"]["static_drift_degps"].as_float().unwrap();
    // Ripple of 0.01° over 300 s moves each slope by < 1e-6 °/s; the snippet prints 6 decimals.
    assert!((mean - (-0.0049)).abs() < 2e-6, "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn odometer_snippet_on_comma2k19() {
    let dir = landfix_datasets::shared_data_dir("comma2k19-rav4-seg40");
    let args = OdoArgs {
        inputs: SpeedInputs {
            samples: None,
            reference: None,
            comma2k19: Some(dir),
            reference_lag_s: None,
        },
        straight_max_yaw_rate_radps: 0.02,
        accel_threshold_mps2: 0.1,
    };
    let out = snippet(CalibrateCmd::Odometer(args)).expect("comma2k19 data in ../shared/data");
    let v: toml::Value = toml::from_str(&out).unwrap();
    // Measured: accelerating 1.01221, decelerating 1.00667, all 1.00895 (CAN ~0.9 % low).
    let a = v["odometer"]["scale_accelerating"].as_float().unwrap();
    let d = v["odometer"]["scale_decelerating"].as_float().unwrap();
    assert!(
        (1.0..1.02).contains(&a) && (1.0..1.02).contains(&d),
        "{out}"
    );
}
