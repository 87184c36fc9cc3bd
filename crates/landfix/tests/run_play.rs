//! `landfix run CONFIG --play INPUT`: a bag played into the live outputs ends with its summary;
//! `--play` with device sources or `--record` is refused.

use std::path::PathBuf;
use std::process::Command;

fn husky_db3() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../landfix-ros/tests/data/husky_db3")
}

fn run_play(tag: &str, config: &str, extra: &[&str]) -> std::process::Output {
    let dir = std::env::temp_dir().join(format!("landfix-run-play-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join(format!("daemon-{tag}.toml"));
    std::fs::write(&cfg, config).unwrap();
    Command::new(env!("CARGO_BIN_EXE_landfix"))
        .arg("run")
        .arg(&cfg)
        .arg("--play")
        .arg(husky_db3())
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
