//! `landfix replay … --mcap OUT.mcap` through the real binary: a JSON Lines log and a layout-1
//! recording (the fuzz seed, written by the code before layout 2) in; the MCAP read back with
//! the `mcap` crate's reader.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_landfix"))
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("landfix-replay-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn messages(path: &Path) -> Vec<(String, u64, u64)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.publish_time)
        })
        .collect()
}

/// The profile of an MCAP's header record (right after the magic: opcode 1, u64 length,
/// then the profile as a u32-prefixed string).
fn ros2_profile(bytes: &[u8]) -> String {
    assert_eq!(bytes[8], 0x01, "header record");
    let n = u32::from_le_bytes(bytes[17..21].try_into().unwrap()) as usize;
    String::from_utf8(bytes[21..21 + n].to_vec()).unwrap()
}

#[test]
fn jsonl_replay_writes_a_deterministic_mcap_with_unix_log_times() {
    let d = dir();
    let sim = landfix_sim::simulate(&landfix_sim::Scenario::short_scenario(), 5).unwrap();
    let log = d.join("drive.jsonl");
    let f = std::io::BufWriter::new(std::fs::File::create(&log).unwrap());
    landfix_sim::output::write_samples_jsonl(&sim.samples, f).unwrap();
    let origin_s = 1_765_000_000.0;
    let run = |out: &Path| {
        let o = bin()
            .args(["replay", log.to_str().unwrap(), "--format", "jsonl", "-o"])
            .arg(d.join("sols.jsonl"))
            .arg("--mcap")
            .arg(out)
            .arg("--ros2-mcap")
            .arg(out.with_extension("ros2.mcap"))
            .args(["--t0-unix-s", "1765000000"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (a, b) = (d.join("a.mcap"), d.join("b.mcap"));
    run(&a);
    run(&b);
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "deterministic"
    );
    let sols = std::fs::read_to_string(d.join("sols.jsonl")).unwrap();
    let n_sols = sols.lines().count();
    let first_t: f64 = serde_json::from_str::<serde_json::Value>(sols.lines().next().unwrap())
        .unwrap()["t_s"]
        .as_f64()
        .unwrap();
    let msgs = messages(&a);
    let count = |t: &str| msgs.iter().filter(|m| m.0 == t).count();
    assert_eq!(count("/landfix/solution"), n_sols);
    assert!(
        count("/landfix/location") > n_sols / 2,
        "{}",
        count("/landfix/location")
    );
    assert_eq!(count("/landfix/location"), count("/landfix/fix"));
    assert_eq!(count("/tf"), count("/landfix/fix"));
    // No raw channels (a JSON Lines input has none) and Unix log times from the origin.
    assert!(msgs.iter().all(|m| !m.0.starts_with("/raw/")));
    let first = msgs.iter().find(|m| m.0 == "/landfix/solution").unwrap();
    let want = (origin_s * 1e9) as u64 + (first_t * 1e9).round() as u64;
    assert_eq!(first.1, want);
    // The pure ROS 2 bag: profile ros2, only the cdr channels (what rosbags accepts).
    let ros2 = std::fs::read(a.with_extension("ros2.mcap")).unwrap();
    let summary = mcap::Summary::read(&ros2).unwrap().unwrap();
    let mut topics: Vec<(String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                c.message_encoding.clone(),
                s.encoding.clone(),
            )
        })
        .collect();
    topics.sort();
    assert_eq!(
        topics,
        [
            ("/landfix/fix".into(), "cdr".into(), "ros2msg".into()),
            ("/landfix/odom".into(), "cdr".into(), "ros2msg".into()),
            ("/tf".into(), "cdr".into(), "ros2msg".into())
        ]
    );
    assert_eq!(ros2_profile(&ros2), "ros2");
    let n_fix = messages(&a.with_extension("ros2.mcap"))
        .iter()
        .filter(|m| m.0 == "/landfix/fix")
        .count();
    assert_eq!(n_fix, count("/landfix/fix"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_layout_1_recording_is_rewritten_into_a_recording_that_replays_bit_for_bit() {
    let d = dir().join("rewrite");
    std::fs::create_dir_all(&d).unwrap();
    let seed = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fuzz/seeds/mcap_replay/candump-40-frames.mcap"
    );
    let out = d.join("new.mcap");
    let o = bin()
        .args(["replay", seed, "-o"])
        .arg(d.join("a.csv"))
        .arg("--mcap")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .args(["replay", out.to_str().unwrap(), "-o"])
        .arg(d.join("b.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("bit for bit"), "{err}");
    assert_eq!(
        std::fs::read(d.join("a.csv")).unwrap(),
        std::fs::read(d.join("b.csv")).unwrap()
    );
    // Same raw reads; log time = the recording's Unix start + monotonic publish time.
    let old = messages(Path::new(seed));
    let new = messages(&out);
    let raw = |v: &[(String, u64, u64)]| {
        v.iter()
            .filter(|m| m.0.starts_with("/raw/"))
            .map(|m| m.2)
            .collect::<Vec<_>>()
    };
    assert_eq!(raw(&old), raw(&new));
    let header: serde_json::Value = {
        let bytes = std::fs::read(&out).unwrap();
        let m = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .find(|m| m.channel.topic == "/landfix/config")
            .unwrap();
        serde_json::from_slice(&m.data).unwrap()
    };
    assert_eq!(header["layout_version"], 2);
    let start = header["wall_start_unix_ns"].as_u64().unwrap();
    assert!(
        new.iter()
            .all(|m| m.1 == start + m.2 || m.0 == "/landfix/config")
    );
    std::fs::remove_dir_all(&d).ok();
}

/// `replay RECORDING --realtime --speed 2`: the 40-frame candump recording (0.4 s of reads on the
/// daemon clock) plays in 0.2 s at least, still bit for bit, the same solutions as at full speed.
#[test]
fn a_recording_replays_in_real_time_bit_for_bit() {
    let d = dir().join("realtime");
    std::fs::create_dir_all(&d).unwrap();
    let seed = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fuzz/seeds/mcap_replay/candump-40-frames.mcap"
    );
    let run = |name: &str, realtime: bool| {
        let mut c = bin();
        c.args(["replay", seed, "-o"]).arg(d.join(name));
        if realtime {
            c.args(["--realtime", "--speed", "2"]);
        }
        let started = std::time::Instant::now();
        let o = c.output().unwrap();
        let wall_s = started.elapsed().as_secs_f64();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{err}");
        assert!(err.contains("bit for bit"), "{err}");
        (std::fs::read_to_string(d.join(name)).unwrap(), err, wall_s)
    };
    let (fast, _, _) = run("fast.csv", false);
    let (paced, err, wall_s) = run("paced.csv", true);
    assert_eq!(fast, paced);
    let line = err.lines().find(|l| l.starts_with("realtime:")).unwrap();
    let played_s: f64 = line["realtime: ".len()..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    eprintln!("{line}; process {wall_s:.3} s, due {:.3} s", played_s / 2.0);
    assert!(played_s > 0.3, "{line}");
    assert!(
        wall_s >= played_s / 2.0 - 0.05,
        "{wall_s} s: faster than the pace"
    );
    std::fs::remove_dir_all(&d).ok();
}

/// `--memory-budget-mib`: the recording replay's memory budget is the user's to raise (the
/// library's budget test, `landfix-io/tests/recording.rs`, checks the error past it); 0 is
/// refused, and the 40-frame recording (a few KiB held) replays within 1 MiB bit for bit.
#[test]
fn the_recording_memory_budget_is_a_flag() {
    let d = dir().join("budget");
    std::fs::create_dir_all(&d).unwrap();
    let seed = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fuzz/seeds/mcap_replay/candump-40-frames.mcap"
    );
    let o = bin()
        .args(["replay", seed, "--memory-budget-mib", "0", "-o"])
        .arg(d.join("zero.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("memory-budget-mib"),
        "{err}"
    );
    let o = bin()
        .args(["replay", seed, "--memory-budget-mib", "1", "-o"])
        .arg(d.join("one.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("bit for bit"), "{err}");
    std::fs::remove_dir_all(&d).ok();
}
