//! Raw-capture benchmark (issue 12 §2): one hour of the paper's four-sensor captures (NovAtel
//! binary 20 Hz, KVH binary 1 kHz, Xsens MTData2 50 Hz, candump 10 Hz; no sidecars, so every
//! message is dated by its device's own time) → solutions CSV, on one core (the replay is a
//! single-threaded loop). The captures are the default scenario's route driven 5 times
//! (`landfix sim --wire`'s encoders); times are scaled to one hour.
//!
//! ```sh
//! cargo run --release -p landfix-io --example capture_bench [-- REPEATS]
//! ```

use landfix_io::capture::{CaptureOptions, replay_captures};
use landfix_io::config::DaemonConfig;
use std::time::Instant;

/// CPU time of this thread, s (`/proc/thread-self/schedstat`: ns on CPU), so the figure does not
/// depend on how many other processes share the machine.
fn thread_cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|t| t.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn main() {
    let laps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let mut sc = landfix_sim::Scenario::default_scenario();
    let route = sc.route.clone();
    for _ in 1..laps {
        sc.route.extend(route.iter().cloned());
    }
    let sim = landfix_sim::simulate(&sc, 1).expect("simulate");
    let dir = tempfile::tempdir().expect("tempdir");
    landfix_sim::wire::write_wire(&sim.samples, &sim.scenario, dir.path()).expect("wire");
    let mut bytes = 0u64;
    for f in ["novatel", "kvh", "xsens"] {
        std::fs::remove_file(dir.path().join(format!("{f}.arrivals.csv"))).expect("sidecar");
    }
    for f in ["novatel.bin", "kvh.bin", "xsens.bin", "can.log"] {
        bytes += std::fs::metadata(dir.path().join(f))
            .expect("capture")
            .len();
    }
    let text = std::fs::read_to_string(dir.path().join("daemon.toml")).expect("toml");
    let cfg = DaemonConfig::from_toml_str(&text).expect("config");
    let hours = sim.stats.duration_s / 3600.0;
    println!(
        "captures: {:.0} s of drive ({hours:.3} h), {:.1} MB",
        sim.stats.duration_s,
        bytes as f64 / 1e6
    );
    for csv in [true, false] {
        let mut best = f64::INFINITY;
        let mut best_cpu = f64::INFINITY;
        let mut rows = 0u64;
        let mut out_bytes = 0usize;
        for _ in 0..3 {
            let mut row = String::with_capacity(512);
            let mut n = 0u64;
            let mut len = 0usize;
            let t0 = Instant::now();
            let c0 = thread_cpu_s();
            replay_captures(&cfg, dir.path(), &CaptureOptions::default(), &mut |s| {
                n += 1;
                if csv {
                    row.clear();
                    s.write_csv_row(&mut row);
                    len += row.len() + 1;
                }
                Ok(())
            })
            .expect("replay");
            best = best.min(t0.elapsed().as_secs_f64());
            best_cpu = best_cpu.min(thread_cpu_s() - c0);
            rows = n;
            out_bytes = len;
        }
        println!(
            "{}: best of 3: CPU {best_cpu:.3} s = {:.3} s per hour of captures (wall {best:.3} s); {rows} solutions{}",
            if csv {
                "decode + date + fuse + CSV rows"
            } else {
                "decode + date + fuse"
            },
            best_cpu / hours,
            if csv {
                format!(", {:.1} MB of CSV", out_bytes as f64 / 1e6)
            } else {
                String::new()
            }
        );
    }
}
