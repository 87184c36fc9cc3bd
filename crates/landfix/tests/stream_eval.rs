//! Issue 11, streaming evaluation, through the release binary: `eval`'s peak memory does not grow
//! with the log, and a property test feeds random sample sequences (extreme times included) and
//! random bytes to `replay` and `eval`. `hostile_cli.rs` already feeds random *bytes* to `replay`;
//! this adds structured samples, `eval`, the memory bound, finiteness of every non-`invalid`
//! solution (all runs, baselines included) and an untouched input.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A fresh directory per test under the system temp dir.
fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("landfix-stream-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Peak resident memory of a process, kB (`VmHWM`: the kernel's high-water mark).
fn vm_hwm_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let l = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    l.split_whitespace().nth(1)?.parse().ok()
}

/// Run the binary, polling its peak memory every 2 ms (the high-water mark only grows, so the
/// last reading before exit is the peak up to the last 2 ms), killed after `limit`.
fn run_measured(args: &[&std::ffi::OsStr], limit: Duration) -> (Output, u64) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_landfix"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (start, mut peak_kb) = (Instant::now(), 0);
    loop {
        if let Some(kb) = vm_hwm_kb(child.id()) {
            peak_kb = peak_kb.max(kb);
        }
        if child.try_wait().unwrap().is_some() {
            return (child.wait_with_output().unwrap(), peak_kb);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("landfix {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A drive of `minutes` on a 400 m circuit at 8 m/s: FOG 100 Hz, IMU 50 Hz, odometer 10 Hz,
/// GNSS 10 Hz (arriving 50 ms late), and its truth at 100 Hz, in arrival order. (The FOG runs at
/// 100 Hz rather than 1 kHz: memory of a streamed evaluation depends on the output epochs and the
/// reference, not on the sample rate, and the test stays fast.)
fn drive(d: &Path, minutes: u32) -> (PathBuf, PathBuf) {
    let datum = landfix_core::geodesy::Datum::new(52.5, 13.4, 40.0);
    let (v, r) = (8.0f64, 400.0 / std::f64::consts::TAU);
    let w = v / r;
    let pos = |t: f64| [r * (w * t).sin(), r - r * (w * t).cos()];
    let (mut s, mut truth) = (
        String::new(),
        String::from("t_s,lat_deg,lon_deg,height_m,yaw_rad,speed_mps\n"),
    );
    let mut late: Vec<(f64, String)> = Vec::new();
    for k in 0..minutes * 6000 {
        let t = f64::from(k) * 0.01;
        let [e, n] = pos(t);
        let (lat, lon, h) = datum.enu_to_geodetic([e, n, 0.0]);
        let yaw = landfix_core::geodesy::wrap_pi(w * t);
        writeln!(truth, "{t},{lat},{lon},{h},{yaw},{v}").unwrap();
        while late.first().is_some_and(|(ta, _)| *ta <= t) {
            s += &late.remove(0).1;
        }
        writeln!(
            s,
            r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"fog","angle_rad":{yaw}}}"#
        )
        .unwrap();
        if k % 2 == 0 {
            writeln!(s, r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"imu","accel_fwd_mps2":0.0,"accel_left_mps2":{},"accel_up_mps2":9.81,"gyro_up_radps":{w},"pitch_rad":0.0,"roll_rad":0.0}}"#, v * w).unwrap();
        }
        if k % 10 == 0 {
            writeln!(
                s,
                r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"odometer","speed_mps":{v}}}"#
            )
            .unwrap();
            let course = landfix_core::geodesy::yaw_to_heading_deg(yaw);
            late.push((
                t + 0.05,
                format!("{{\"t_meas_s\":{t},\"t_arrival_s\":{},\"sensor\":\"gnss\",\"lat_deg\":{lat},\"lon_deg\":{lon},\"height_m\":{h},\"pdop\":1.5,\"speed_mps\":{v},\"course_deg\":{course}}}\n", t + 0.05),
            ));
        }
    }
    let (sp, tp) = (
        d.join(format!("s{minutes}.jsonl")),
        d.join(format!("t{minutes}.csv")),
    );
    std::fs::write(&sp, s).unwrap();
    std::fs::write(&tp, truth).unwrap();
    (sp, tp)
}

fn eval_peak_kb(d: &Path, minutes: u32) -> u64 {
    let (s, t) = drive(d, minutes);
    let out = d.join(format!("out{minutes}"));
    let (o, kb) = run_measured(
        &[
            "eval".as_ref(),
            "--samples".as_ref(),
            s.as_os_str(),
            "--reference".as_ref(),
            t.as_os_str(),
            "--timing-repetitions".as_ref(),
            "1".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
        Duration::from_secs(300),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_file(s);
    kb
}

/// The bound of issue 11 is 300 MB at 8 hours. Extrapolating linearly from a 10-minute log, the
/// growth between 10 and 40 minutes may then be at most `(300 MB − peak₁₀) · 30 / 470`
/// (≈ 16 MB for a 40 MB start). The in-memory evaluation grew by ~1.2 MB per second of a 1 kHz
/// log (4.5 GB per hour); on this 100 Hz-FOG log by its six runs' solutions alone, 6 × 300 B ×
/// 100 Hz × 1800 s ≈ 320 MB: it fails this test twenty times over.
#[test]
fn eval_peak_memory_does_not_grow_with_the_log() {
    let d = dir("rss");
    let kb10 = eval_peak_kb(&d, 10);
    let kb40 = eval_peak_kb(&d, 40);
    let growth_mb = (kb40 as f64 - kb10 as f64) / 1024.0;
    let bound_mb = (300.0 - kb10 as f64 / 1024.0) * 30.0 / 470.0;
    eprintln!(
        "eval peak: 10 min {:.1} MB, 40 min {:.1} MB, growth {growth_mb:.1} MB (bound {bound_mb:.1} MB)",
        kb10 as f64 / 1024.0,
        kb40 as f64 / 1024.0
    );
    assert!(kb10 > 0 && kb40 > 0, "VmHWM not readable");
    assert!(
        growth_mb <= bound_mb,
        "growth {growth_mb:.1} MB > {bound_mb:.1} MB"
    );
    let _ = std::fs::remove_dir_all(d);
}

mod random_input {
    use super::*;
    use proptest::prelude::*;

    /// Times: ordinary, just past the plausibility limits, huge, tiny, negative.
    fn time() -> impl Strategy<Value = f64> {
        prop_oneof![
            6 => 0.0..30.0f64,
            1 => Just(1e308),
            1 => Just(-1e308),
            1 => Just(1e10 + 1.0),
            1 => Just(-0.0),
            1 => Just(5e-324),
            1 => any::<f64>().prop_filter("finite", |x| x.is_finite()),
        ]
    }

    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => -20.0..20.0f64,
            1 => Just(1e300),
            1 => Just(-1e300),
            1 => any::<f64>().prop_filter("finite", |x| x.is_finite()),
        ]
    }

    /// One JSON line of a random sensor with random (finite: JSON has no NaN) numbers.
    fn line() -> impl Strategy<Value = String> {
        (0..7u8, time(), time(), value(), value(), value(), 0.0..10.0f64).prop_map(
            |(k, t, ta, a, b, c, p)| {
                let h = format!(r#""t_meas_s":{t:e},"t_arrival_s":{ta:e}"#);
                match k {
                    0 => format!(r#"{{{h},"sensor":"gnss","lat_deg":{},"lon_deg":{},"height_m":{c:e},"pdop":{p},"speed_mps":{b:e},"course_deg":{a:e}}}"#, 52.5 + a * 1e-6, 13.4 + b * 1e-6),
                    1 => format!(r#"{{{h},"sensor":"fog","angle_rad":{a:e}}}"#),
                    2 => format!(r#"{{{h},"sensor":"imu","accel_fwd_mps2":{a:e},"accel_up_mps2":{b:e},"gyro_up_radps":{c:e},"pitch_rad":{p}}}"#),
                    3 => format!(r#"{{{h},"sensor":"odometer","speed_mps":{a:e}}}"#),
                    4 => format!(r#"{{{h},"sensor":"dop","pdop":{a:e}}}"#),
                    5 => format!(r#"{{{h},"sensor":"heading","yaw_rad":{a:e}}}"#),
                    _ => format!(r#"{{{h},"sensor":"gnss","lat_deg":{a:e},"lon_deg":{b:e},"height_m":{c:e}}}"#),
                }
            },
        )
    }

    /// A plausible 10 s drive east at 5 m/s (so the estimators get going), then the random tail.
    fn log(tail: &[String], bytes: &[u8]) -> Vec<u8> {
        let datum = landfix_core::geodesy::Datum::new(52.5, 13.4, 40.0);
        let mut s = String::new();
        for k in 0..1000u32 {
            let t = f64::from(k) * 0.01;
            writeln!(
                s,
                r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"fog","angle_rad":0.0}}"#
            )
            .unwrap();
            if k % 10 == 0 {
                let (lat, lon, h) = datum.enu_to_geodetic([5.0 * t, 0.0, 0.0]);
                writeln!(
                    s,
                    r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"odometer","speed_mps":5.0}}"#
                )
                .unwrap();
                writeln!(s, r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"gnss","lat_deg":{lat},"lon_deg":{lon},"height_m":{h},"pdop":1.5,"speed_mps":5.0,"course_deg":90.0}}"#).unwrap();
                writeln!(s, r#"{{"t_meas_s":{t},"t_arrival_s":{t},"sensor":"imu","accel_fwd_mps2":0.0,"accel_up_mps2":9.81,"gyro_up_radps":0.0}}"#).unwrap();
            }
        }
        for l in tail {
            s += l;
            s.push('\n');
        }
        let mut b = s.into_bytes();
        b.extend_from_slice(bytes);
        b
    }

    fn reference(d: &Path) -> PathBuf {
        let datum = landfix_core::geodesy::Datum::new(52.5, 13.4, 40.0);
        let mut s = String::from("t_s,lat_deg,lon_deg,height_m,yaw_rad,speed_mps\n");
        for k in 0..=300u32 {
            let t = f64::from(k) * 0.1;
            let (lat, lon, h) = datum.enu_to_geodetic([5.0 * t, 0.0, 0.0]);
            writeln!(s, "{t},{lat},{lon},{h},0,5").unwrap();
        }
        let p = d.join("truth.csv");
        std::fs::write(&p, s).unwrap();
        p
    }

    /// Every numeric field of every non-`invalid` row of a solutions CSV is finite.
    fn finite_unless_invalid(csv: &str) -> Result<(), String> {
        let mut lines = csv.lines();
        let head: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
        let st = head
            .iter()
            .position(|c| *c == "status")
            .ok_or("no status column")?;
        for (i, l) in lines.enumerate() {
            let f: Vec<&str> = l.split(',').collect();
            if f.get(st) == Some(&"invalid") {
                continue;
            }
            for (j, x) in f.iter().enumerate().filter(|(j, _)| *j != st) {
                match x.parse::<f64>() {
                    Ok(v) if v.is_finite() => {}
                    _ => return Err(format!("row {}: {} = {x}", i + 1, head[j])),
                }
            }
        }
        Ok(())
    }

    /// The 300 MB of issue 11; these inputs are tiny, so reaching it would mean a time axis
    /// filled from a hostile stamp.
    const PEAK_KB: u64 = 300 * 1024;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]
        /// `replay` and `eval` on a plausible start followed by random samples and random bytes:
        /// no panic or signal, bounded peak memory, every non-`invalid` solution finite (replay's
        /// and every run of eval's), the input file byte-identical afterwards.
        #[test]
        fn replay_and_eval_survive_random_samples(
            tail in proptest::collection::vec(line(), 0..40),
            bytes in prop_oneof![Just(Vec::new()), proptest::collection::vec(any::<u8>(), 1..256)],
        ) {
            let d = dir("prop");
            let input = d.join("in.jsonl");
            let data = log(&tail, &bytes);
            std::fs::write(&input, &data).unwrap();
            let truth = reference(&d);
            let out_csv = d.join("replay.csv");
            let limit = Duration::from_secs(60);
            let (o, kb) = run_measured(&["replay".as_ref(), input.as_os_str(), "-o".as_ref(), out_csv.as_os_str()], limit);
            let err = String::from_utf8_lossy(&o.stderr).into_owned();
            prop_assert!(matches!(o.status.code(), Some(c) if c != 101), "replay: {:?} {err}", o.status);
            prop_assert!(kb <= PEAK_KB, "replay peak {kb} kB");
            if o.status.success() {
                let csv = std::fs::read_to_string(&out_csv).unwrap();
                prop_assert!(finite_unless_invalid(&csv).is_ok(), "replay: {:?}", finite_unless_invalid(&csv));
            }
            let out = d.join("eval");
            let (o, kb) = run_measured(&[
                "eval".as_ref(), "--samples".as_ref(), input.as_os_str(), "--reference".as_ref(),
                truth.as_os_str(), "--out".as_ref(), out.as_os_str(), "--no-plots".as_ref(),
                "--write-solutions".as_ref(), "--timing-repetitions".as_ref(), "1".as_ref(),
            ], limit);
            let err = String::from_utf8_lossy(&o.stderr).into_owned();
            prop_assert!(matches!(o.status.code(), Some(c) if c != 101), "eval: {:?} {err}", o.status);
            prop_assert!(kb <= PEAK_KB, "eval peak {kb} kB");
            if o.status.success() {
                for run in ["gps_only", "dead_reckoning", "paper", "extended", "full_ekf", "full_ekf_1khz"] {
                    let csv = std::fs::read_to_string(out.join(format!("solutions_{run}.csv"))).unwrap();
                    let r = finite_unless_invalid(&csv);
                    prop_assert!(r.is_ok(), "eval run {run}: {r:?}");
                }
            }
            prop_assert!(std::fs::read(&input).unwrap() == data, "input changed");
            let _ = std::fs::remove_dir_all(&d);
        }
    }
}
