//! `landfix config check` names the keys the chosen mode ignores (a warning, not an error), and
//! rejects daemon numbers that would panic `landfix run`.

use std::process::Command;

fn check(name: &str, text: &str) -> std::process::Output {
    let d = std::env::temp_dir().join(format!("landfix-config-warn-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    Command::new(env!("CARGO_BIN_EXE_landfix"))
        .args(["config", "check"])
        .arg(&p)
        .output()
        .unwrap()
}

#[test]
fn config_check_warns_of_keys_the_mode_ignores() {
    let out = check(
        "paper.toml",
        "mode = \"paper\"\n[heading]\ngate_chi2 = 9.0\n[adaptive]\nenabled = false\n",
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("`heading.gate_chi2`") && err.contains("`adaptive.enabled`"),
        "{err}"
    );
    assert!(err.contains("paper mode ignores it"), "{err}");
    let out = check("ext.toml", "[heading]\ngate_chi2 = 9.0\n");
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
}

#[test]
fn config_check_warns_of_estimator_keys_in_a_daemon_file() {
    let text = "[[can]]\nname = \"o\"\nsource = \"candump_log\"\nfile = \"/dev/null\"\n\
                dbc = \"/dev/null\"\nmessage = \"M\"\nsignal = \"S\"\n\
                [estimator]\nmode = \"paper\"\n[estimator.position]\nblend_rate_mps = 2.0\n";
    let out = check("daemon.toml", text);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("`estimator.position.blend_rate_mps`"), "{err}");
}

#[test]
fn config_check_rejects_daemon_numbers_that_would_panic_run() {
    for (text, key) in [
        ("[udp]\nheartbeat_s = 1e300\n", "udp.heartbeat_s"),
        (
            "[record]\npath = \"r.mcap\"\nflush_s = 1e300\n",
            "record.flush_s",
        ),
        (
            "[queues]\nestimator = 1000000000000000000\n",
            "queues.estimator",
        ),
        ("[udp]\nrate_hz = nan\n", "udp.rate_hz"),
    ] {
        let out = check("bad-daemon.toml", text);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{text}");
        assert!(err.contains(key), "{text}: {err}");
    }
}
