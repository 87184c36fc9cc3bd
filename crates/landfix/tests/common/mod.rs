//! Helpers shared by the CLI test files that drive the real binary (each test file is its own
//! crate and uses what it needs).
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `landfix` binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_landfix"))
}

/// A fresh directory per test under the system temp dir (`tag` names the test file).
pub fn fresh_dir(tag: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("landfix-{tag}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The process's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `n_s` seconds of 100 Hz FOG, 10 Hz odometer and GNSS as JSON Lines.
pub fn samples(n_s: u32) -> String {
    let mut s = String::new();
    for k in 0..n_s * 100 {
        let t = f64::from(k) * 0.01;
        s += &format!(
            "{{\"t_meas_s\":{t},\"t_arrival_s\":{t},\"sensor\":\"fog\",\"angle_rad\":0.0}}\n"
        );
        if k % 10 == 0 {
            let lat = 52.5 + t * 1e-5;
            s += &format!(
                "{{\"t_meas_s\":{t},\"t_arrival_s\":{t},\"sensor\":\"odometer\",\"speed_mps\":0.0}}\n\
                 {{\"t_meas_s\":{t},\"t_arrival_s\":{},\"sensor\":\"gnss\",\"lat_deg\":{lat},\"lon_deg\":13.4,\"height_m\":40.0,\"pdop\":1.5,\"speed_mps\":0.0,\"course_deg\":0.0}}\n",
                t + 0.05
            );
        }
    }
    s
}
