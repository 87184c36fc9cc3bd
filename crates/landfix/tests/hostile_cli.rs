//! Hostile input through the real binary (issue 11): corrupt and cut-off MCAP recordings, outputs
//! that are inputs, bad input over an existing output, binary garbage, paths in errors, numeric
//! flags out of range; plus a property test feeding random bytes to `replay`.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

mod common;
use common::{bin, samples, stderr};

/// A fresh directory per test under the system temp dir.
fn dir(name: &str) -> PathBuf {
    common::fresh_dir("hostile", name)
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    bin().args(args).output().unwrap()
}

/// Exited by itself with a code other than 101 (a Rust panic) — not killed by a signal (abort).
fn no_crash(o: &Output) -> bool {
    matches!(o.status.code(), Some(c) if c != 101)
}

/// A real recording: `landfix run` on a candump log (CAN odometer), recorded to MCAP.
fn recording() -> &'static [u8] {
    static REC: OnceLock<Vec<u8>> = OnceLock::new();
    REC.get_or_init(|| {
        let d = dir("rec");
        let mut log = String::new();
        for k in 0..3000u32 {
            let t = 1_700_000_000.0 + f64::from(k) * 0.001;
            log += &format!("({t:.6}) can0 0B4#0000000000{:04X}00\n", 3600 + k % 7);
        }
        std::fs::write(d.join("odo.log"), log).unwrap();
        std::fs::write(
            d.join("speed.dbc"),
            "VERSION \"\"\n\nBU_: XXX\n\nBO_ 180 SPEED: 8 XXX\n SG_ SPEED : 47|16@0+ (0.01,0) [0|250] \"km/h\" XXX\n",
        )
        .unwrap();
        let cfg = format!(
            "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"{}\"\nlog_rate = 1.0\ndbc = \"{}\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\n\n[udp]\ndestinations = [\"127.0.0.1:9\"]\n",
            d.join("odo.log").display(),
            d.join("speed.dbc").display()
        );
        std::fs::write(d.join("cfg.toml"), cfg).unwrap();
        let o = bin()
            .arg("run")
            .arg(d.join("cfg.toml"))
            .arg("--record")
            .arg(d.join("r.mcap"))
            .args(["--duration-s", "20"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(d.join("r.mcap")).unwrap()
    })
}

fn replay_bytes(d: &Path, name: &str, bytes: &[u8]) -> Output {
    let p = d.join(name);
    std::fs::write(&p, bytes).unwrap();
    let out = d.join(format!("{name}.csv"));
    let o = run(&[
        "replay".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(std::fs::read(&p).unwrap(), bytes, "input modified");
    o
}

#[test]
fn intact_recording_replays_bit_for_bit() {
    let d = dir("intact");
    let o = replay_bytes(&d, "ok.mcap", recording());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("bit for bit"), "{}", stderr(&o));
}

/// Random bytes overwritten, and a 4 KB zeroed region: no panic, no abort, corruption reported.
#[test]
fn corrupt_recording_is_an_error_not_a_panic() {
    let d = dir("corrupt");
    let rec = recording();
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    for trial in 0..12 {
        let mut b = rec.to_vec();
        for _ in 0..8 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let at = 8 + (x as usize) % (b.len() - 8);
            b[at] = (x >> 40) as u8;
        }
        let o = replay_bytes(&d, &format!("flip{trial}.mcap"), &b);
        assert!(no_crash(&o), "trial {trial}: {:?} {}", o.status, stderr(&o));
    }
    let mut b = rec.to_vec();
    let at = b.len() / 3;
    b[at..at + 4096].fill(0);
    let o = replay_bytes(&d, "zeroed.mcap", &b);
    assert!(no_crash(&o), "{:?} {}", o.status, stderr(&o));
    assert!(!o.status.success());
    assert!(stderr(&o).contains("corrupt"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("bit for bit"), "{}", stderr(&o));
}

/// A cut-off recording is not "bit for bit": non-zero exit, says it was cut off and what was lost.
#[test]
fn truncated_recording_is_not_bit_for_bit() {
    let d = dir("trunc");
    let rec = recording();
    let o = replay_bytes(&d, "cut.mcap", &rec[..rec.len() / 2]);
    let e = stderr(&o);
    assert!(no_crash(&o), "{e}");
    assert!(!o.status.success(), "{e}");
    assert!(!e.contains("matches the live solutions bit for bit"), "{e}");
    assert!(e.contains("cut off"), "{e}");
    assert!(
        !e.contains("corrupt"),
        "truncation told apart from corruption: {e}"
    );
}

#[test]
fn output_that_is_the_input_is_refused() {
    let d = dir("same");
    let p = d.join("same.jsonl");
    let text = samples(2);
    std::fs::write(&p, &text).unwrap();
    let o = run(&[
        "replay".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        p.as_os_str(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("refusing"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&p).unwrap(), text);
}

/// Bad (empty) input exits non-zero and leaves an existing output untouched.
#[test]
fn bad_input_does_not_truncate_existing_output() {
    let d = dir("keep");
    let keep = d.join("keep.csv");
    std::fs::write(&keep, "precious\n").unwrap();
    let empty = d.join("empty.jsonl");
    std::fs::write(&empty, "").unwrap();
    let o = run(&[
        "replay".as_ref(),
        empty.as_os_str(),
        "-o".as_ref(),
        keep.as_os_str(),
    ]);
    assert!(!o.status.success(), "empty input must fail");
    assert!(stderr(&o).contains("no samples"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&keep).unwrap(), "precious\n");
    let leftovers = std::fs::read_dir(&d).unwrap().count();
    assert_eq!(leftovers, 2, "no temporary file left behind");
}

#[test]
fn fog_only_input_warns() {
    let d = dir("fog");
    let p = d.join("fog.jsonl");
    std::fs::write(
        &p,
        "{\"t_meas_s\":0.0,\"t_arrival_s\":0.0,\"sensor\":\"fog\",\"angle_rad\":0.0}\n",
    )
    .unwrap();
    let out = d.join("o.csv");
    let o = run(&[
        "replay".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert!(stderr(&o).contains("warning"), "{}", stderr(&o));
}

/// A line of binary garbage is reported with its line number and skipped, like any bad line.
#[test]
fn binary_garbage_line_is_skipped_with_its_number() {
    let d = dir("utf8");
    let p = d.join("g.jsonl");
    let mut b =
        b"{\"t_meas_s\":0.0,\"t_arrival_s\":0.0,\"sensor\":\"fog\",\"angle_rad\":0.0}\n".to_vec();
    b.extend_from_slice(b"\xff\xfe\x00garbage\x80\n");
    b.extend_from_slice(samples(3).as_bytes());
    std::fs::write(&p, &b).unwrap();
    let out = d.join("o.csv");
    let o = run(&[
        "replay".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("g.jsonl:2:"), "{e}");
    assert!(std::fs::read_to_string(&out).unwrap().lines().count() > 10);
}

#[test]
fn io_errors_name_the_path() {
    let d = dir("paths");
    let o = run(&["replay".as_ref(), d.as_os_str()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains(&*d.to_string_lossy()), "{}", stderr(&o));
    let p = d.join("s.jsonl");
    std::fs::write(&p, samples(1)).unwrap();
    let o = run(&[
        "replay".as_ref(),
        p.as_os_str(),
        "-o".as_ref(),
        "/proc/x/out.csv".as_ref(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/proc/x/out.csv"), "{}", stderr(&o));
}

mod random_bytes {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
        /// Random bytes as .jsonl and as .mcap (also after a valid MCAP magic): no panic, no
        /// signal, the input untouched.
        #[test]
        fn replay_survives_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..4096), magic in any::<bool>()) {
            let d = dir("prop");
            let o = replay_bytes(&d, "r.jsonl", &bytes);
            prop_assert!(no_crash(&o), "jsonl: {:?} {}", o.status, stderr(&o));
            let mut m = if magic { b"\x89MCAP0\r\n".to_vec() } else { Vec::new() };
            m.extend_from_slice(&bytes);
            let o = replay_bytes(&d, "r.mcap", &m);
            prop_assert!(no_crash(&o), "mcap: {:?} {}", o.status, stderr(&o));
        }
    }
}

/// Every numeric flag is checked finite and in range, and the error names the flag.
#[test]
fn numeric_flags_are_validated() {
    let cases: [&[&str]; 7] = [
        &[
            "eval",
            "--samples",
            "s.jsonl",
            "--reference",
            "r.csv",
            "--outages",
            "0:1e308",
        ],
        &["run", "cfg.toml", "--duration-s", "NaN"],
        &[
            "eval",
            "--samples",
            "s.jsonl",
            "--reference",
            "r.csv",
            "--timing-repetitions",
            "0",
        ],
        &["eval-dataset", "comma2k19", "d", "--outage-every", "30"],
        &["calibrate", "fog-drift", "s.jsonl", "--segment-s", "0"],
        &[
            "calibrate",
            "odometer",
            "--samples",
            "s",
            "--reference",
            "r",
            "--reference-lag-s",
            "NaN",
        ],
        &[
            "calibrate",
            "speed-noise",
            "--samples",
            "s",
            "--reference",
            "r",
            "--odometer-scale",
            "NaN",
        ],
    ];
    for args in cases {
        let o = bin().args(args).output().unwrap();
        let flag = args
            .iter()
            .find(|a| a.starts_with("--") && **a != "--reference" && **a != "--samples")
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(flag), "{args:?}: {}", stderr(&o));
    }
    // --outage-every with a well-formed value is refused for a dataset that ignores it.
    let o = bin()
        .args([
            "eval-dataset",
            "comma2k19",
            "/nonexistent",
            "--outage-every",
            "30:60",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--outage-every"), "{}", stderr(&o));
}

/// `config check` validates a daemon file too, including that its devices exist.
#[test]
fn config_check_understands_daemon_files() {
    let d = dir("daemon");
    let p = d.join("d.toml");
    std::fs::write(
        &p,
        "[[serial]]\nname = \"gps\"\npath = \"/dev/does-not-exist-landfix\"\nformat = \"nmea\"\n",
    )
    .unwrap();
    let o = bin().args(["config", "check"]).arg(&p).output().unwrap();
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(!e.contains("unknown field"), "{e}");
    assert!(e.contains("/dev/does-not-exist-landfix"), "{e}");
    let p2 = d.join("long.toml");
    std::fs::write(&p2, format!("mode = \"{}\"\n", "x".repeat(1_000_000))).unwrap();
    let o = bin().args(["config", "check"]).arg(&p2).output().unwrap();
    assert!(!o.status.success());
    assert!(o.stderr.len() < 4000, "{} bytes of stderr", o.stderr.len());
}

#[test]
fn run_fails_at_once_when_no_device_exists() {
    let d = dir("nodev");
    let missing = d.join("no-such-tty");
    let cfg = format!(
        "[[serial]]\nname = \"gps\"\npath = \"{}\"\nformat = \"nmea\"\n\n[udp]\ndestinations = [\"127.0.0.1:9\"]\n",
        missing.display()
    );
    std::fs::write(d.join("cfg.toml"), cfg).unwrap();
    // No --duration-s: before, this ran until killed, sending heartbeats about nothing.
    let mut child = bin()
        .arg("run")
        .arg(d.join("cfg.toml"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > std::time::Duration::from_secs(20) {
            child.kill().unwrap();
            panic!("run kept running with no device");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let o = child.wait_with_output().unwrap();
    assert!(!status.success() && no_crash(&o));
    let e = stderr(&o);
    assert!(
        e.contains("no-such-tty") && e.contains("--wait-for-devices"),
        "{e}"
    );
    // Told to wait, it runs, and still fails at the end for having read nothing.
    let o = run(&[
        "run".as_ref(),
        d.join("cfg.toml").as_os_str(),
        "--wait-for-devices".as_ref(),
        "--duration-s".as_ref(),
        "1".as_ref(),
    ]);
    assert!(!o.status.success() && no_crash(&o), "{}", stderr(&o));
    assert!(stderr(&o).contains("no data was read"), "{}", stderr(&o));
}

#[test]
fn eval_refuses_to_write_over_its_own_inputs() {
    let d = dir("evalsame");
    let input = d.join("report.json");
    std::fs::write(&input, samples(2)).unwrap();
    std::fs::write(
        d.join("truth.csv"),
        "t_s,lat_deg,lon_deg,height_m\n0,52.5,13.4,40\n",
    )
    .unwrap();
    let before = std::fs::read(&input).unwrap();
    let o = run(&[
        "eval".as_ref(),
        "--samples".as_ref(),
        input.as_os_str(),
        "--reference".as_ref(),
        d.join("truth.csv").as_os_str(),
        "--out".as_ref(),
        d.as_os_str(),
    ]);
    assert!(!o.status.success() && no_crash(&o), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("would be overwritten"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(&input).unwrap(), before, "input untouched");
}

#[test]
fn run_refuses_a_state_file_that_is_its_own_config() {
    let d = dir("statecfg");
    let cfg_path = d.join("cfg.toml");
    let cfg = format!(
        "[[serial]]\nname = \"gps\"\npath = \"{}\"\nformat = \"nmea\"\n\n[udp]\ndestinations = [\"127.0.0.1:9\"]\n\n[state]\nfile = \"{}\"\n",
        d.join("gps.nmea").display(),
        cfg_path.display()
    );
    std::fs::write(d.join("gps.nmea"), "").unwrap();
    std::fs::write(&cfg_path, &cfg).unwrap();
    let o = run(&[
        "run".as_ref(),
        cfg_path.as_os_str(),
        "--duration-s".as_ref(),
        "1".as_ref(),
    ]);
    assert!(!o.status.success() && no_crash(&o), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("refusing to overwrite"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(&cfg_path).unwrap(),
        cfg,
        "config untouched"
    );
}
