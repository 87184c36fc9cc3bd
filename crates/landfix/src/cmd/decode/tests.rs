//! Tests of `landfix decode`.

use super::*;

fn args(format: &str, file: &str, summary: bool) -> DecodeArgs {
    DecodeArgs {
        format: format.into(),
        file: file.into(),
        summary,
        kvh_mode: KvhModeArg::Rate,
        xsens_output_mode: 4,
        xsens_output_settings: 1,
        dbc: None,
        dbc_message: None,
        dbc_signal: None,
    }
}

const GPSD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/gpsd-ublox-m8l/ublox-neo-m8l.log"
);

#[test]
fn summary_of_the_gpsd_capture_has_the_golden_counts() {
    let mut out = Vec::new();
    decode(args("auto", GPSD, true), &mut out).expect("decode");
    let v: serde_json::Value = serde_json::from_slice(&out).expect("json");
    assert_eq!(v["format"], "ubx");
    assert_eq!(v["messages"], 1402);
    assert_eq!(v["counts"]["ESF-MEAS"], 612);
    assert_eq!(v["counts"]["NAV-PVT"], 19);
    assert_eq!(v["framing"]["checksum_failures"], 0);
}

#[test]
fn message_lines_are_json_with_type_and_name() {
    let mut out = Vec::new();
    decode(args("ubx", GPSD, false), &mut out).expect("decode");
    let text = String::from_utf8(out).expect("utf8");
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(lines.len(), 1402);
    let pvt = lines
        .iter()
        .find(|l| l["type"] == "NavPvt")
        .expect("a NAV-PVT");
    assert_eq!(pvt["name"], "NAV-PVT");
    assert!(
        pvt["lat_deg"]
            .as_f64()
            .is_some_and(|x| (x - 48.741).abs() < 0.001)
    );
    assert!(pvt["height_msl_m"].is_number());
}

#[test]
fn dbc_signal_is_added_to_can_frames() {
    let dir = std::env::temp_dir();
    let log = dir.join("landfix-decode-test.candump");
    // The comma2k19 0xB4 frame (29.38 km/h) and the same frame with a broken checksum.
    std::fs::write(
        &log,
        "(46408.584954) can0 0B4#000000001D0B7A5E\n(46408.609000) can0 0B4#000000001D0B7A00\n",
    )
    .expect("write");
    let dbc = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../landfix-proto/data/landfix-vehicle.dbc"
    );
    let mut a = args("candump", log.to_str().unwrap(), false);
    a.dbc = Some(dbc.into());
    a.dbc_message = Some("VEHICLE_SPEED".into());
    a.dbc_signal = Some("SPEED".into());
    let mut out = Vec::new();
    decode(a, &mut out).expect("decode");
    let lines: Vec<serde_json::Value> = String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(lines[0]["signal"].is_object(), "{lines:?}");
    assert!((lines[0]["signal"]["value"].as_f64().unwrap() - 29.38).abs() < 1e-9);
    assert_eq!(lines[0]["signal"]["unit"], "km/h");
    assert_eq!(lines[1]["signal_error"], "checksum mismatch");
}

#[test]
fn unknown_format_and_undetectable_input_are_errors() {
    assert!(decode(args("bogus", GPSD, true), Vec::new()).is_err());
    let empty = std::env::temp_dir().join("landfix-decode-empty.bin");
    std::fs::write(&empty, [0u8; 64]).expect("write");
    let r = decode(args("auto", empty.to_str().unwrap(), true), Vec::new());
    assert!(r.is_err());
}
