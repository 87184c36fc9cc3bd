//! The red-team suite of issue 24 (hardening round 2), through the real binary: one or more
//! cases per class of the issue, each made here (not the hidden inputs), and cases of our
//! own beyond them. Every case asserts the clear error or the bounded behaviour, and that nothing
//! panicked (exit code 101) or was killed.
//!
//! 1. daemon TOML numbers → `daemon_toml_numbers_are_refused_naming_the_key`,
//!    `run_refuses_hostile_numbers_before_any_thread_starts`
//! 2. outputs over inputs → `outputs_inside_a_bag_folder_are_refused`,
//!    `outputs_over_files_a_daemon_toml_names_are_refused`, `two_outputs_on_one_path_are_refused`,
//!    `a_device_node_output_is_written_in_place`, `links_to_inputs_are_refused`
//! 3. failed runs replace nothing → `a_devices_replay_without_samples_replaces_nothing`,
//!    `a_bag_replay_with_a_bad_export_replaces_nothing`, `a_cut_recording_replaces_nothing`
//! 4. bounds → `a_fifo_state_file_does_not_block_run`, `an_outage_every_half_millisecond_is_refused`,
//!    `a_sparse_huge_config_is_not_read` (the Foxglove clients: `landfix-io` `viz::ws` tests)
//! 5. silently wrong output → `dead_reckoning_over_the_pole_stays_on_the_globe`,
//!    `calibrate_refuses_a_spinning_gyro_and_warns_on_garbage`
//! 6. error text → `an_error_quoting_a_huge_value_is_cut`
//!
//! Round 3 (our own): `a_sparse_huge_capture_is_streamed_in_bounded_memory`,
//! `a_json_lines_input_without_newlines_is_read_in_bounded_memory`,
//! `a_recording_that_is_a_device_or_too_big_is_not_read` (under `ulimit -v` 1 GiB),
//! `a_sparse_or_garbage_tailed_recording_replays_in_bounded_memory` (under `ulimit -v` 256 MiB),
//! `a_record_path_on_an_input_or_the_state_file_is_refused`,
//! `hostile_sidecar_rows_are_held_skipped_or_refused`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

mod common;
use common::{bin, samples, stderr};

/// A fresh directory per test under the system temp dir.
fn dir(name: &str) -> PathBuf {
    common::fresh_dir("redteam", name)
}

fn run<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    bin()
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap()
}

/// Failed cleanly: a non-zero exit code other than 101 (a panic), not a signal.
fn failed_cleanly(o: &Output) -> bool {
    matches!(o.status.code(), Some(c) if c != 0 && c != 101)
}

const DBC: &str = "VERSION \"\"\n\nBU_: XXX\n\nBO_ 180 SPEED: 8 XXX\n SG_ SPEED : 47|16@0+ (0.01,0) [0|250] \"km/h\" XXX\n";

/// A daemon TOML in `d` reading a 3 s candump log (CAN odometer), with `extra` appended.
fn can_daemon(d: &Path, extra: &str) -> PathBuf {
    let mut log = String::new();
    for k in 0..3000u32 {
        let t = 1_700_000_000.0 + f64::from(k) * 0.001;
        log += &format!("({t:.6}) can0 0B4#0000000000{:04X}00\n", 3600 + k % 7);
    }
    std::fs::write(d.join("odo.log"), log).unwrap();
    std::fs::write(d.join("speed.dbc"), DBC).unwrap();
    let cfg = format!(
        "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"{}\"\nlog_rate = 1.0\ndbc = \"{}\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\n\n[udp]\ndestinations = [\"127.0.0.1:9\"]\n{extra}",
        d.join("odo.log").display(),
        d.join("speed.dbc").display()
    );
    let p = d.join("cfg.toml");
    std::fs::write(&p, cfg).unwrap();
    p
}

// ---- class 1: daemon TOML numbers ---------------------------------------------------------

#[test]
fn daemon_toml_numbers_are_refused_naming_the_key() {
    let d = dir("numbers");
    std::fs::write(d.join("fog.bin"), b"").unwrap();
    let serial = |k: &str| {
        format!("[[serial]]\nname = \"fog\"\nfile = \"fog.bin\"\nformat = \"kvh-binary\"\n{k}\n")
    };
    let cases = [
        ("[udp]\nheartbeat_s = 1e300\n".to_string(), "heartbeat_s"),
        (
            "[record]\npath = \"r.mcap\"\nflush_s = 1e300\n".into(),
            "flush_s",
        ),
        (
            "[queues]\nrecorder = 1000000000000000000\n".into(),
            "recorder",
        ),
        ("[queues]\nestimator = 0\n".into(), "estimator"),
        (serial("gyro_sign = nan"), "gyro_sign"),
        (serial("sample_period_s = 0.0"), "sample_period_s"),
        (serial("baud = -9600"), "baud"),
        (serial("baud = 50000000"), "baud"),
        (serial("latency_s = 11.0"), "latency_s"),
        (serial("batch_s = inf"), "batch_s"),
        (
            serial("format = \"kvh\"").replace("format = \"kvh-binary\"\n", ""),
            "format",
        ),
        (
            "[nmea]\ndestinations = []\ndecimate = 0\n".into(),
            "decimate",
        ),
        (
            "[state]\nfile = \"s.json\"\nsave_every_s = -inf\n".into(),
            "save_every_s",
        ),
        ("[udp]\nrate_hz = 1e-300\n".into(), "rate_hz"),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let p = d.join(format!("c{i}.toml"));
        std::fs::write(&p, text).unwrap();
        let o = run(&["config".as_ref(), "check".as_ref(), p.as_os_str()]);
        let e = stderr(&o);
        assert!(failed_cleanly(&o), "{text}: {e}");
        assert!(e.contains(key), "{text}: names {key}: {e}");
    }
}

#[test]
fn run_refuses_hostile_numbers_before_any_thread_starts() {
    for (i, extra) in [
        "heartbeat_s = 1e300\n",
        "\n[record]\npath = \"r.mcap\"\nflush_s = 1e300\n",
        "\n[queues]\nestimator = 1000000000000000000\n",
    ]
    .iter()
    .enumerate()
    {
        let d = dir(&format!("runnum{i}"));
        let cfg = can_daemon(&d, extra);
        let t0 = Instant::now();
        let o = run(&[
            "run".as_ref(),
            cfg.as_os_str(),
            "--duration-s".as_ref(),
            "2".as_ref(),
        ]);
        assert!(failed_cleanly(&o), "{extra}: {}", stderr(&o));
        assert!(t0.elapsed() < Duration::from_secs(30));
    }
}

// ---- class 2: outputs over inputs ---------------------------------------------------------

/// A copy of the repository's small ROS 2 sqlite bag folder (`husky_db3`).
fn bag_copy(d: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../landfix-ros/tests/data/husky_db3");
    let bag = d.join("husky_db3");
    std::fs::create_dir_all(&bag).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), bag.join(e.file_name())).unwrap();
    }
    bag
}

#[test]
fn outputs_inside_a_bag_folder_are_refused() {
    let d = dir("bagout");
    let bag = bag_copy(&d);
    for name in ["metadata.yaml", "husky_db3.db3"] {
        let target = bag.join(name);
        let before = std::fs::read(&target).unwrap();
        for flag in ["-o", "--mcap", "--ros2-mcap"] {
            let o = run(&[
                "replay".as_ref(),
                bag.as_os_str(),
                flag.as_ref(),
                target.as_os_str(),
            ]);
            assert!(failed_cleanly(&o), "{flag} {name}: {}", stderr(&o));
            assert!(
                stderr(&o).contains("refusing to overwrite"),
                "{}",
                stderr(&o)
            );
            assert_eq!(std::fs::read(&target).unwrap(), before, "{name} untouched");
        }
    }
    // A new file in the folder is no input.
    let o = run(&[
        "replay".as_ref(),
        bag.as_os_str(),
        "-o".as_ref(),
        bag.join("fused.csv").as_os_str(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn outputs_over_files_a_daemon_toml_names_are_refused() {
    let d = dir("tomlout");
    std::fs::write(d.join("gps.nmea"), "$GPGGA,garbage\r\n").unwrap();
    std::fs::write(
        d.join("gps.side.csv"),
        "t_meas_s,t_arrival_s,offset_bytes,len_bytes\n",
    )
    .unwrap();
    std::fs::write(d.join("odo.log"), "(1.0) can0 0B4#0000000000100000\n").unwrap();
    std::fs::write(d.join("speed.dbc"), DBC).unwrap();
    let cfg = d.join("dev.toml");
    std::fs::write(
        &cfg,
        "[[serial]]\nname = \"gps\"\nfile = \"gps.nmea\"\narrivals = \"gps.side.csv\"\nformat = \"nmea\"\n\
         [[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"odo.log\"\ndbc = \"speed.dbc\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\n",
    )
    .unwrap();
    for (name, flag) in [
        ("gps.side.csv", "-o"),
        ("speed.dbc", "--mcap"),
        ("odo.log", "--ros2-mcap"),
        ("gps.nmea", "-o"),
        // the default sidecar of the CAN log, not there yet: still an input of the next run
        ("odo.arrivals.csv", "-o"),
    ] {
        let target = d.join(name);
        let before = std::fs::read(&target).ok();
        let o = run(&[
            "replay".as_ref(),
            "--devices".as_ref(),
            cfg.as_os_str(),
            flag.as_ref(),
            target.as_os_str(),
        ]);
        assert!(failed_cleanly(&o), "{name}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("refusing to overwrite"),
            "{name}: {}",
            stderr(&o)
        );
        assert_eq!(std::fs::read(&target).ok(), before, "{name} untouched");
    }
}

#[test]
fn two_outputs_on_one_path_are_refused() {
    let d = dir("twoout");
    let input = d.join("s.jsonl");
    std::fs::write(&input, samples(2)).unwrap();
    let out = d.join("both.out");
    for (a, b) in [
        ("-o", "--mcap"),
        ("--mcap", "--ros2-mcap"),
        ("-o", "--ros2-mcap"),
    ] {
        let o = run(&[
            "replay".as_ref(),
            input.as_os_str(),
            a.as_ref(),
            out.as_os_str(),
            b.as_ref(),
            d.join(".").join("both.out").as_os_str(),
        ]);
        assert!(failed_cleanly(&o), "{a} {b}: {}", stderr(&o));
        assert!(stderr(&o).contains("mixed into one file"), "{}", stderr(&o));
        assert!(!out.exists(), "nothing written");
    }
}

/// The first of `/dev/null`, `/dev/zero` that is a character device (on a machine where
/// `/dev/null` was already replaced by a regular file, `/dev/zero` takes its place).
#[cfg(unix)]
fn char_device() -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    ["/dev/null", "/dev/zero"]
        .into_iter()
        .find(|p| std::fs::metadata(p).is_ok_and(|m| m.file_type().is_char_device()))
}

#[cfg(unix)]
#[test]
fn a_device_node_output_is_written_in_place() {
    use std::os::unix::fs::FileTypeExt;
    let Some(dev) = char_device() else {
        eprintln!("no character device to write to: skipped");
        return;
    };
    let d = dir("devnull");
    let input = d.join("s.jsonl");
    std::fs::write(&input, samples(2)).unwrap();
    let o = run(&[
        "replay".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        dev.as_ref(),
        "--mcap".as_ref(),
        dev.as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t = std::fs::metadata(dev).unwrap().file_type();
    assert!(t.is_char_device(), "{dev} is still a character device");
}

#[cfg(unix)]
#[test]
fn links_to_inputs_are_refused() {
    let d = dir("links");
    let input = d.join("s.jsonl");
    let text = samples(2);
    std::fs::write(&input, &text).unwrap();
    std::fs::hard_link(&input, d.join("hard.csv")).unwrap();
    std::os::unix::fs::symlink(&input, d.join("soft.csv")).unwrap();
    for name in ["hard.csv", "soft.csv"] {
        let o = run(&[
            "replay".as_ref(),
            input.as_os_str(),
            "-o".as_ref(),
            d.join(name).as_os_str(),
        ]);
        assert!(failed_cleanly(&o), "{name}: {}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&input).unwrap(), text);
    }
}

// ---- class 3: a failed run replaces nothing -----------------------------------------------

#[test]
fn a_devices_replay_without_samples_replaces_nothing() {
    let d = dir("devnone");
    std::fs::write(d.join("gps.nmea"), vec![0x55u8; 5000]).unwrap();
    let cfg = d.join("dev.toml");
    std::fs::write(
        &cfg,
        "[[serial]]\nname = \"gps\"\nfile = \"gps.nmea\"\nformat = \"nmea\"\n",
    )
    .unwrap();
    let (out, mcap) = (d.join("keep.csv"), d.join("keep.mcap"));
    std::fs::write(&out, "precious\n").unwrap();
    std::fs::write(&mcap, "precious mcap\n").unwrap();
    let o = run(&[
        "replay".as_ref(),
        "--devices".as_ref(),
        cfg.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--mcap".as_ref(),
        mcap.as_os_str(),
    ]);
    assert!(failed_cleanly(&o), "{}", stderr(&o));
    assert!(stderr(&o).contains("no sample"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious\n");
    assert_eq!(std::fs::read_to_string(&mcap).unwrap(), "precious mcap\n");
}

#[test]
fn a_bag_replay_with_a_bad_export_replaces_nothing() {
    let d = dir("bagexport");
    let bag = bag_copy(&d);
    let (out, mcap, export) = (d.join("keep.csv"), d.join("keep.mcap"), d.join("export"));
    std::fs::write(&out, "precious\n").unwrap();
    std::fs::write(&mcap, "precious mcap\n").unwrap();
    std::fs::write(&export, "a file, not a folder\n").unwrap();
    let o = run(&[
        "replay".as_ref(),
        bag.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--mcap".as_ref(),
        mcap.as_os_str(),
        "--export".as_ref(),
        export.as_os_str(),
    ]);
    assert!(failed_cleanly(&o), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a directory"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious\n");
    assert_eq!(std::fs::read_to_string(&mcap).unwrap(), "precious mcap\n");
}

#[test]
fn a_cut_recording_replaces_nothing() {
    let d = dir("cutrec");
    let cfg = can_daemon(&d, "");
    let rec = d.join("r.mcap");
    let o = run(&[
        "run".as_ref(),
        cfg.as_os_str(),
        "--record".as_ref(),
        rec.as_os_str(),
        "--duration-s".as_ref(),
        "20".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&rec).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = d.join("keep.csv");
    std::fs::write(&out, "precious\n").unwrap();
    let o = run(&[
        "replay".as_ref(),
        cut.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert!(failed_cleanly(&o), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing written"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious\n");
}

// ---- class 4: bounds ----------------------------------------------------------------------

#[cfg(unix)]
#[test]
fn a_fifo_state_file_does_not_block_run() {
    let d = dir("fifo");
    let fifo = d.join("state.fifo");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    for (name, state) in [("fifo", fifo.clone()), ("folder", d.clone())] {
        let cfg = can_daemon(&d, &format!("\n[state]\nfile = \"{}\"\n", state.display()));
        let t0 = Instant::now();
        let o = run(&[
            "run".as_ref(),
            cfg.as_os_str(),
            "--duration-s".as_ref(),
            "1".as_ref(),
        ]);
        let took = t0.elapsed();
        assert!(failed_cleanly(&o), "{name}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("not a regular file"),
            "{name}: {}",
            stderr(&o)
        );
        // Measured ≈ 0.1 s; the bound is the run's own 1 s plus start-up on a loaded machine.
        assert!(took < Duration::from_secs(20), "{name}: {took:?}");
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::metadata(&fifo).unwrap().file_type().is_fifo(),
        "FIFO kept"
    );
}

#[test]
fn an_outage_every_half_millisecond_is_refused() {
    let d = dir("outage");
    std::fs::write(d.join("s.jsonl"), samples(60)).unwrap();
    std::fs::write(
        d.join("truth.csv"),
        "t_s,lat_deg,lon_deg,height_m\n0,52.5,13.4,40\n60,52.5006,13.4,40\n",
    )
    .unwrap();
    let t0 = Instant::now();
    let o = run(&[
        "eval".as_ref(),
        "--samples".as_ref(),
        d.join("s.jsonl").as_os_str(),
        "--reference".as_ref(),
        d.join("truth.csv").as_os_str(),
        "--out".as_ref(),
        d.join("out").as_os_str(),
        "--outage-len".as_ref(),
        "0.0001".as_ref(),
        "--outage-every".as_ref(),
        "0.0005".as_ref(),
    ]);
    assert!(failed_cleanly(&o), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("more than 10000 windows"),
        "{}",
        stderr(&o)
    );
    assert!(t0.elapsed() < Duration::from_secs(30), "{:?}", t0.elapsed());
}

#[test]
fn a_sparse_huge_config_is_not_read() {
    let d = dir("sparse");
    for name in ["big.toml", "daemon.toml"] {
        let p = d.join(name);
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(1_500_000_000).unwrap();
        drop(f);
        let t0 = Instant::now();
        let o = if name == "big.toml" {
            run(&["config".as_ref(), "check".as_ref(), p.as_os_str()])
        } else {
            run(&["replay".as_ref(), "--devices".as_ref(), p.as_os_str()])
        };
        assert!(failed_cleanly(&o), "{}", stderr(&o));
        assert!(stderr(&o).contains("larger than"), "{}", stderr(&o));
        assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
        let _ = std::fs::remove_file(&p);
    }
    // Not UTF-8: a clear error too.
    let p = d.join("bin.toml");
    std::fs::write(&p, [0xffu8, 0xfe, 0x00, 0x41]).unwrap();
    let o = run(&["config".as_ref(), "check".as_ref(), p.as_os_str()]);
    assert!(
        failed_cleanly(&o) && stderr(&o).contains("UTF-8"),
        "{}",
        stderr(&o)
    );
}

// ---- class 5: silently wrong output -------------------------------------------------------

#[test]
fn dead_reckoning_over_the_pole_stays_on_the_globe() {
    // GNSS for 5 s heading north 111 m short of the pole, then 30 s of odometer only: dead
    // reckoning runs 300 m north, over the pole.
    let d = dir("pole");
    let mut s = String::new();
    for k in 0..3500u32 {
        let t = f64::from(k) * 0.01;
        s += &format!(
            "{{\"t_meas_s\":{t},\"t_arrival_s\":{t},\"sensor\":\"fog\",\"angle_rad\":0.0}}\n"
        );
        if k % 10 == 0 {
            s += &format!(
                "{{\"t_meas_s\":{t},\"t_arrival_s\":{t},\"sensor\":\"odometer\",\"speed_mps\":10.0}}\n"
            );
            if t < 5.0 {
                let lat = 89.999 + t * 10.0 / 111_700.0;
                s += &format!(
                    "{{\"t_meas_s\":{t},\"t_arrival_s\":{t},\"sensor\":\"gnss\",\"lat_deg\":{lat},\"lon_deg\":0.0,\"height_m\":0.0,\"pdop\":1.5,\"speed_mps\":10.0,\"course_deg\":0.0}}\n"
                );
            }
        }
    }
    std::fs::write(d.join("pole.jsonl"), s).unwrap();
    let out = d.join("pole.csv");
    let o = run(&[
        "replay".as_ref(),
        d.join("pole.jsonl").as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(&out).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (la, lo) = (col("lat_deg"), col("lon_deg"));
    let mut max_lat = f64::MIN;
    for row in csv.lines().skip(1) {
        let r: Vec<&str> = row.split(',').collect();
        let (lat, lon): (f64, f64) = (r[la].parse().unwrap(), r[lo].parse().unwrap());
        assert!((-90.0..=90.0).contains(&lat), "latitude {lat}: {row}");
        assert!((-180.0..=180.0).contains(&lon), "longitude {lon}: {row}");
        max_lat = max_lat.max(lat);
    }
    assert!(
        max_lat > 89.9995,
        "reached the pole's neighbourhood: {max_lat}"
    );
}

#[test]
fn calibrate_refuses_a_spinning_gyro_and_warns_on_garbage() {
    let d = dir("calib");
    let fog = |t: f64, a: f64| {
        format!("{{\"t_meas_s\":{t},\"t_arrival_s\":{t},\"sensor\":\"fog\",\"angle_rad\":{a:e}}}\n")
    };
    // A gyro turning at 20 °/s: no static drift.
    let spin: String = (0..6000)
        .map(|k| {
            let t = f64::from(k) * 0.01;
            fog(t, (20.0 * t).to_radians())
        })
        .collect();
    std::fs::write(d.join("spin.jsonl"), spin).unwrap();
    let o = run(&[
        "calibrate",
        "fog-drift",
        d.join("spin.jsonl").to_str().unwrap(),
    ]);
    assert!(failed_cleanly(&o), "{}", stderr(&o));
    assert!(stderr(&o).contains("no snippet printed"), "{}", stderr(&o));
    assert!(
        o.stdout.is_empty(),
        "nothing printed: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    // Half the samples 1e300: left out with a warning; the other half calibrates.
    let half: String = (0..6000)
        .map(|k| {
            let t = f64::from(k) * 0.01;
            let a = if k % 2 == 0 {
                1e300
            } else {
                (-0.005 * t).to_radians()
            };
            fog(t, a)
        })
        .collect();
    std::fs::write(d.join("half.jsonl"), half).unwrap();
    let o = run(&[
        "calibrate",
        "fog-drift",
        d.join("half.jsonl").to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert!(
        e.contains("3000 of 6000 samples") && e.contains("at least half"),
        "{e}"
    );
    if o.status.success() {
        let v: toml::Value = toml::from_str(&String::from_utf8_lossy(&o.stdout)).unwrap();
        let drift = v["fog"]["static_drift_degps"].as_float().unwrap();
        assert!((drift + 0.005).abs() < 1e-4, "{drift}");
    }
}

// ---- class 6: error text ------------------------------------------------------------------

#[test]
fn an_error_quoting_a_huge_value_is_cut() {
    let d = dir("errtext");
    std::fs::write(d.join("c.bin"), b"").unwrap();
    // A "format" of 50,000 short words: one value, 100,000 characters with spaces.
    let words = vec!["ab"; 50_000].join(" ");
    let p = d.join("c.toml");
    std::fs::write(
        &p,
        format!("[[serial]]\nname = \"x\"\nfile = \"c.bin\"\nformat = \"{words}\"\n"),
    )
    .unwrap();
    let o = run(&["config".as_ref(), "check".as_ref(), p.as_os_str()]);
    let e = stderr(&o);
    assert!(failed_cleanly(&o), "{}", &e[..e.len().min(400)]);
    assert!(e.len() < 4000, "{} characters of error", e.len());
    assert!(e.contains("more characters"), "{e}");
}

// ---- round 3: cases of our own (captures, sidecars, recordings, the run's outputs) ---------

/// A sparse file of `len` bytes (zeros, nothing on disk).
fn sparse(p: &Path, len: u64) {
    std::fs::File::create(p).unwrap().set_len(len).unwrap();
}

/// The binary under a virtual-memory limit of `limit_kib` (the shell's `ulimit -v`): an input
/// read whole, or any allocation beyond it, aborts instead of succeeding.
fn run_limited(limit_kib: u64, args: &[&std::ffi::OsStr]) -> Output {
    let mut script = format!("ulimit -v {limit_kib}; exec \"$0\"");
    for k in 1..=args.len() {
        script += &format!(" \"${k}\"");
    }
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(bin().get_program())
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap()
}

/// 1 GiB of address space: the binary needs ≈ 60 MB of it on a capture replay; reading a
/// 1.5 GB input whole needs more than the limit.
const VM_LIMIT_KIB: u64 = 1 << 20;

#[test]
fn a_sparse_huge_capture_is_streamed_in_bounded_memory() {
    let d = dir("sparsecap");
    sparse(&d.join("gps.nmea"), 1_500_000_000);
    let cfg = d.join("dev.toml");
    std::fs::write(
        &cfg,
        "[[serial]]\nname = \"gps\"\nfile = \"gps.nmea\"\nformat = \"nmea\"\n",
    )
    .unwrap();
    let out = d.join("out.csv");
    // Device time (no sidecar), then one sidecar row for all 1.5 GB (one read, fed in pieces).
    for with_sidecar in [false, true] {
        if with_sidecar {
            std::fs::write(
                d.join("gps.arrivals.csv"),
                "offset_bytes,t_arrival_s\n0,1.0\n",
            )
            .unwrap();
        }
        let t0 = Instant::now();
        let o = run_limited(
            VM_LIMIT_KIB,
            &[
                "replay".as_ref(),
                "--quiet".as_ref(),
                "--devices".as_ref(),
                cfg.as_os_str(),
                "-o".as_ref(),
                out.as_os_str(),
            ],
        );
        let took = t0.elapsed();
        let e = stderr(&o);
        eprintln!("sparse 1.5 GB capture (sidecar: {with_sidecar}): {took:?}");
        assert!(failed_cleanly(&o), "sidecar {with_sidecar}: {e}");
        assert!(e.contains("gave no sample"), "sidecar {with_sidecar}: {e}");
        assert!(e.contains("1500000000 B"), "{e}");
        assert!(!out.exists());
        // Linear in the length: zeros decode at well over 100 MB/s even on a loaded machine.
        assert!(took < Duration::from_secs(60), "{took:?}");
    }
}

#[test]
fn a_json_lines_input_without_newlines_is_read_in_bounded_memory() {
    let d = dir("sparsejsonl");
    let input = d.join("s.jsonl");
    sparse(&input, 1_500_000_000);
    let o = run_limited(
        VM_LIMIT_KIB,
        &["replay".as_ref(), "--quiet".as_ref(), input.as_os_str()],
    );
    let e = stderr(&o);
    assert!(failed_cleanly(&o), "{e}");
    assert!(e.contains("line longer than 1 MiB"), "{e}");
    assert!(e.contains("no samples"), "{e}");
}

#[test]
fn a_recording_that_is_a_device_or_too_big_is_not_read() {
    let d = dir("mcapdev");
    let zero = d.join("zero.mcap");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let huge = d.join("huge.mcap");
    sparse(&huge, 3 << 30);
    for (p, want) in [(&zero, "not a regular file"), (&huge, "holds in memory")] {
        let t0 = Instant::now();
        let o = run_limited(VM_LIMIT_KIB, &["replay".as_ref(), p.as_os_str()]);
        let e = stderr(&o);
        assert!(failed_cleanly(&o), "{}: {e}", p.display());
        assert!(e.contains(want), "{}: {e}", p.display());
        assert!(t0.elapsed() < Duration::from_secs(20));
    }
}

/// 256 MiB of address space, the bound: a recording is walked from the file in a
/// window (the largest record it may hold, 16 MiB, twice), what it holds is budgeted (192 MiB).
const RECORDING_VM_LIMIT_KIB: u64 = 256 << 10;

#[test]
fn a_sparse_or_garbage_tailed_recording_replays_in_bounded_memory() {
    let d = dir("mcapsparse");
    // Valid magic, then 900 MB of zeros (sparse): read before as a whole (≈ 890 MB resident).
    let zeros = d.join("zeros.mcap");
    sparse(&zeros, 900_000_000);
    {
        use std::io::Write as _;
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(&zeros)
            .unwrap();
        f.write_all(b"\x89MCAP0\r\n").unwrap();
    }
    // A real recording's records, then garbage (a byte pattern with no valid chunk), then zeros
    // to 900 MB.
    let cfg = can_daemon(&d, "");
    let rec = d.join("r.mcap");
    let o = run(&[
        "run".as_ref(),
        cfg.as_os_str(),
        "--record".as_ref(),
        rec.as_os_str(),
        "--duration-s".as_ref(),
        "20".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let garbage = d.join("garbage.mcap");
    let mut bytes = std::fs::read(&rec).unwrap();
    bytes.truncate(bytes.len() - 8); // no closing magic: the garbage follows the footer
    let n = bytes.len();
    bytes.extend((0..8_000_000u32).map(|k| (k.wrapping_mul(2_654_435_761) >> 13) as u8 | 0x80));
    std::fs::write(&garbage, &bytes).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&garbage)
        .unwrap()
        .set_len(900_000_000)
        .unwrap();
    for (p, want) in [
        (&zeros, "recording has no header"),
        (
            &garbage,
            &format!("damaged records skipped (first at byte {n}") as &str,
        ),
    ] {
        let t0 = Instant::now();
        let o = run_limited(RECORDING_VM_LIMIT_KIB, &["replay".as_ref(), p.as_os_str()]);
        let took = t0.elapsed();
        let e = stderr(&o);
        eprintln!("{}: {took:?}", p.display());
        assert!(failed_cleanly(&o), "{}: {e}", p.display());
        assert!(e.contains(want), "{}: {e}", p.display());
        // Linear in the length: a scan of 900 MB at well over 100 MB/s on a loaded machine.
        assert!(took < Duration::from_secs(60), "{took:?}");
    }
}

#[test]
fn a_record_path_on_an_input_or_the_state_file_is_refused() {
    let d = dir("recpath");
    let state = d.join("s.state");
    // The default sidecar of the candump log (not there: the next run would read it) and the
    // state file (both rewritten: two outputs in one file).
    for (name, target) in [
        ("sidecar", d.join("odo.arrivals.csv")),
        ("state", state.clone()),
    ] {
        let extra = format!(
            "\n[state]\nfile = \"{}\"\n\n[record]\npath = \"{}\"\n",
            state.display(),
            target.display()
        );
        let cfg = can_daemon(&d, &extra);
        let o = run(&[
            "run".as_ref(),
            cfg.as_os_str(),
            "--duration-s".as_ref(),
            "1".as_ref(),
        ]);
        let e = stderr(&o);
        assert!(failed_cleanly(&o), "{name}: {e}");
        assert!(e.contains("refusing to overwrite"), "{name}: {e}");
        assert!(!target.exists(), "{name}: nothing written");
    }
}

#[test]
fn hostile_sidecar_rows_are_held_skipped_or_refused() {
    let d = dir("siderows");
    let mut log = String::new();
    let mut rows = Vec::new();
    for k in 0..2000u32 {
        rows.push((log.len(), 1.0 + f64::from(k) * 0.01));
        log += &format!("(0.0) can0 0B4#0000000000{:04X}00\n", 3600 + k % 7);
    }
    std::fs::write(d.join("odo.log"), &log).unwrap();
    std::fs::write(d.join("speed.dbc"), DBC).unwrap();
    let cfg = d.join("dev.toml");
    std::fs::write(
        &cfg,
        "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"odo.log\"\narrivals = \"side.csv\"\ndbc = \"speed.dbc\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\n",
    )
    .unwrap();
    let replay = |csv: String| {
        std::fs::write(d.join("side.csv"), csv).unwrap();
        let out = d.join("out.jsonl");
        let _ = std::fs::remove_file(&out);
        let o = run(&[
            "replay".as_ref(),
            "--devices".as_ref(),
            cfg.as_os_str(),
            "--format".as_ref(),
            "jsonl".as_ref(),
            "-o".as_ref(),
            out.as_os_str(),
        ]);
        (o, std::fs::read(&out).ok())
    };
    let csv = |rows: &[(usize, f64)]| {
        let mut s = String::from("offset_bytes,t_arrival_s\n");
        for (o, t) in rows {
            s += &format!("{o},{t}\n");
        }
        s
    };
    let (o, clean) = replay(csv(&rows));
    assert!(o.status.success(), "{}", stderr(&o));
    // Every row twice: the duplicates are empty reads, skipped: the same output byte for byte.
    let twice: Vec<_> = rows.iter().flat_map(|r| [*r, *r]).collect();
    let (o, dup) = replay(csv(&twice));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(dup, clean, "duplicated rows");
    // Arrivals that step back are held at the previous one and reported.
    let mut back = rows.clone();
    back[100].1 = 0.5;
    back[200].1 = -0.0;
    let (o, _) = replay(csv(&back));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("2 sidecar rows stepped back"),
        "{}",
        stderr(&o)
    );
    // Offsets out of order, an absurd offset or stamp: refused, naming the line.
    for (k, bad) in [
        (50, (10usize, 1.5)),
        (3, (usize::MAX, 1.0)),
        (7, (rows[7].0, 1e300)),
    ] {
        let mut r = rows.clone();
        r[k] = bad;
        let (o, out) = replay(csv(&r));
        assert!(failed_cleanly(&o), "{bad:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("line {}", k + 2)),
            "{}",
            stderr(&o)
        );
        assert!(out.is_none());
    }
}
