//! `landfix run CONFIG --play INPUT`: a bag, a recording or a JSON Lines log played into the live
//! outputs ends with its summary; `--play` with device sources or `--record` is refused.

use std::path::PathBuf;
use std::process::Command;

fn husky_db3() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../landfix-ros/tests/data/husky_db3")
}

fn run_play(tag: &str, config: &str, extra: &[&str]) -> std::process::Output {
    run_play_input(tag, config, &husky_db3(), extra)
}

fn run_play_input(
    tag: &str,
    config: &str,
    input: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let dir = std::env::temp_dir().join(format!("landfix-run-play-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join(format!("daemon-{tag}.toml"));
    std::fs::write(&cfg, config).unwrap();
    Command::new(env!("CARGO_BIN_EXE_landfix"))
        .arg("run")
        .arg(&cfg)
        .arg("--play")
        .arg(input)
        .args(extra)
        .env("NO_COLOR", "1")
        .output()
        .unwrap()
}

#[test]
fn run_play_ends_with_the_input_and_its_summary() {
    // UDP to the discard port: the packets themselves are checked in landfix-io's play_input test.
    let o = run_play(
        "udp",
        "[udp]\ndestinations = [\"127.0.0.1:9\"]\n",
        &["--speed", "0"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // The same 1200 solutions `landfix replay` makes of the bag.
    assert!(err.contains("play ended"), "{err}");
    assert!(err.contains("solutions=1200"), "{err}");
}

#[test]
fn run_play_refuses_device_sources_and_recording() {
    let o = run_play(
        "serial",
        "[[serial]]\nname = \"gps\"\npath = \"/dev/does-not-exist-landfix\"\nformat = \"nmea\"\n",
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("one input kind"), "{err}");
    let o = run_play(
        "record",
        "[udp]\n",
        &["--record", "/tmp/never-landfix-play.mcap"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("cannot be used with"), "{err}");
    assert!(!std::path::Path::new("/tmp/never-landfix-play.mcap").exists());
}

/// A `run --record` recording and a JSON Lines log go through `--play` too: each makes as many
/// solutions into the live outputs as `landfix replay` writes rows for it (39 and 101 for these
/// fuzz seeds).
#[test]
fn run_play_takes_a_recording_and_a_log_like_replay() {
    let seeds = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds");
    let dir = std::env::temp_dir().join(format!("landfix-run-play-kinds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (tag, input) in [
        (
            "recording",
            seeds.join("mcap_replay/candump-40-frames.mcap"),
        ),
        ("log", seeds.join("jsonl_sample/lines.jsonl")),
    ] {
        let csv = dir.join(format!("{tag}.csv"));
        let o = Command::new(env!("CARGO_BIN_EXE_landfix"))
            .arg("replay")
            .arg(&input)
            .arg("-o")
            .arg(&csv)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
        assert!(rows > 0, "{tag}: replay made no solution");
        let o = run_play_input(
            tag,
            "[udp]\ndestinations = [\"127.0.0.1:9\"]\n",
            &input,
            &["--speed", "0"],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{tag}: {err}");
        let line = err
            .lines()
            .find(|l| l.contains("input="))
            .expect("play ended line");
        assert!(
            line.contains(&format!("solutions={rows} ")),
            "{tag}: {rows} rows; {line}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
