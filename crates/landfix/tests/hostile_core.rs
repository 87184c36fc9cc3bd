//! Issue 11 through the release binary, the estimator's part: extreme sample times end in
//! bounded time and output, implausible samples are counted in the summary line, hostile
//! config values are refused naming the key.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("landfix-hostile-core-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Run the binary, killed after `limit` (today's code fills the grid up to 1e308 s: it would
/// never end).
fn run_bounded(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_landfix"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("landfix {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// 20 s at 8 m/s east: IMU 50 Hz, odometer 10 Hz, GNSS 10 Hz, then `tail`.
fn log(tail: &[String]) -> String {
    let datum = landfix_core::geodesy::Datum::new(52.5, 13.4, 40.0);
    let mut lines = Vec::new();
    for k in 0..1000u32 {
        let t = k as f64 * 0.02;
        let v = (4.0 * t).min(8.0);
        let a = if t < 2.0 { 4.0 } else { 0.0 };
        lines.push(format!(
            r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"imu","accel_fwd_mps2":{a},"accel_up_mps2":9.81,"gyro_up_radps":0.0,"pitch_rad":0.0,"roll_rad":0.0}}"#
        ));
        if k % 5 == 0 && k > 0 {
            lines.push(format!(
                r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"odometer","speed_mps":{v}}}"#
            ));
            let e = if t < 2.0 {
                2.0 * t * t
            } else {
                8.0 + 8.0 * (t - 2.0)
            };
            let (lat, lon, h) = datum.enu_to_geodetic([e, 0.0, 0.0]);
            lines.push(format!(
                r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"gnss","lat_deg":{lat},"lon_deg":{lon},"height_m":{h},"pdop":1.5,"speed_mps":{v},"course_deg":90.0}}"#
            ));
        }
    }
    lines.extend(tail.iter().cloned());
    lines.join("\n") + "\n"
}

fn replay(name: &str, text: &str) -> (Output, String) {
    let input = tmp(&format!("{name}.jsonl"));
    let out = tmp(&format!("{name}.csv"));
    std::fs::write(&input, text).unwrap();
    let o = run_bounded(
        &[
            "replay",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    let csv = std::fs::read_to_string(Path::new(&out)).unwrap_or_default();
    (o, csv)
}

fn odo(t: &str, ta: &str) -> String {
    format!(r#"{{"t_meas_s":{t},"t_arrival_s":{ta},"sensor":"odometer","speed_mps":8.0}}"#)
}

#[test]
fn extreme_and_jumping_times_give_bounded_output() {
    let tail = [
        odo("1e308", "1e308"),
        odo("1e6", "1e6"),
        odo("-1e308", "20.0"),
        odo("3000.0", "3000.0"),
        odo("3000.1", "3000.1"),
    ];
    let (o, csv) = replay("times", &log(&tail));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let rows = csv.lines().count();
    // 20 s at 100 Hz and the gap marker; today: never ends (1e308) / 1e8 rows (1e6).
    assert!(rows < 2100, "{rows} rows");
    assert!(err.contains("3 time jumps"), "{err}");
    assert!(err.contains("1 output gaps restarted"), "{err}");
}

#[test]
fn implausible_samples_are_named_in_the_summary() {
    let gnss = |extra: &str| {
        format!(
            r#"{{"t_meas_s":10.0,"t_arrival_s":10.0,"sensor":"gnss","lat_deg":52.5,"lon_deg":13.4,"height_m":40.0{extra}}}"#
        )
    };
    let tail = [
        gnss(r#","course_deg":720.0,"speed_mps":8.0"#),
        gnss(r#","pdop":0.0"#),
        gnss(r#","pdop":-5.0"#),
        r#"{"t_meas_s":19.9,"t_arrival_s":19.99,"sensor":"gnss","lat_deg":1e308,"lon_deg":13.4,"height_m":40.0}"#.into(),
        r#"{"t_meas_s":19.9,"t_arrival_s":19.99,"sensor":"gnss","lat_deg":52.5,"lon_deg":13.4,"height_m":1e308}"#.into(),
        r#"{"t_meas_s":19.9,"t_arrival_s":19.99,"sensor":"odometer","speed_mps":300.0}"#.into(),
        r#"{"t_meas_s":19.9,"t_arrival_s":19.99,"sensor":"odometer","speed_mps":1e308}"#.into(),
        r#"{"t_meas_s":19.9,"t_arrival_s":19.99,"sensor":"dop","pdop":0.0}"#.into(),
    ];
    let (o, _) = replay("implausible", &log(&tail));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("8 implausible (gnss 6, fog 0, imu 0, odometer 2"),
        "{err}"
    );
}

#[test]
fn hostile_config_values_are_refused_naming_the_key() {
    let input = tmp("cfg.jsonl");
    std::fs::write(&input, log(&[])).unwrap();
    for (table, key, value) in [
        ("odometer", "scale_cruising", "nan"),
        ("odometer", "scale_cruising", "0.0"),
        ("odometer", "scale_cruising", "-1.0"),
        ("odometer", "scale_cruising", "1e308"),
        ("gnss", "sigma_uere_m", "1e308"),
        ("gnss", "sigma_uere_m", "1e-300"),
        ("speed", "max_accel_change_mps2", "1e308"),
        ("engine", "history_s", "0.0"),
        ("heading", "max_consecutive_rejections", "0"),
    ] {
        let cfg = tmp(&format!("{key}.toml"));
        std::fs::write(&cfg, format!("[{table}]\n{key} = {value}\n")).unwrap();
        let out = tmp("cfg.csv");
        let o = run_bounded(
            &[
                "replay",
                input.to_str().unwrap(),
                "--config",
                cfg.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
            Duration::from_secs(30),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{table}.{key} = {value} accepted");
        assert!(err.contains(&format!("{table}.{key}")), "{err}");
    }
}
