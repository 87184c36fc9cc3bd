//! Load bench: CPU and memory of the real `landfix run` process at the paper's sensor rates
//! (FOG 1000 Hz, IMU 50 Hz, GPS 20 Hz, odometer 10 Hz), recording on, 100 Hz UDP output; then
//! SIGTERM and a check that the recording was closed cleanly and replays bit for bit.
//!
//! `cargo build --release -p landfix && cargo bench -p landfix-io --bench load [-- FOG_BATCH_S]`
//! (FOG read batching, default 0.005 s; 0 = one read per record)
//! The daemon is `$LANDFIX_BIN run …` when set (an absolute path such as
//! `$PWD/target/release/landfix`: the bench runs in the crate directory), else this bench binary
//! re-run in child mode, which makes the same `landfix_io::runtime::run` call.
//!
//! CPU = Δ(utime + stime) of the daemon process from /proc/PID/stat over the steady part of the
//! drive, as a percentage of one core; memory = VmRSS and VmHWM (peak) from /proc/PID/status.
#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use std::io::Write;
use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn proc_cpu_s(pid: u32) -> f64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // Fields after the ")" of the command name: state is field 3; utime 14, stime 15.
    let rest = &s[s.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap();
    // USER_HZ is 100 on Linux (sysconf(_SC_CLK_TCK)); getconf confirms it below.
    ticks / clk_tck()
}

/// (thread name, CPU seconds, voluntary + involuntary context switches, involuntary ones,
/// run-queue wait s) of every thread.
fn threads(pid: u32) -> Vec<(String, f64, u64, u64, f64)> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return out;
    };
    for t in dir.flatten() {
        let tid = t.file_name().to_string_lossy().to_string();
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/stat")) else {
            continue;
        };
        let name = stat[stat.find('(').unwrap() + 1..stat.rfind(')').unwrap()].to_string();
        let rest = &stat[stat.rfind(')').unwrap() + 2..];
        let f: Vec<&str> = rest.split_whitespace().collect();
        let cpu =
            (f[11].parse::<f64>().unwrap_or(0.0) + f[12].parse::<f64>().unwrap_or(0.0)) / clk_tck();
        let st =
            std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/status")).unwrap_or_default();
        let count = |key: &str| -> u64 {
            st.lines()
                .filter(|l| l.contains(key))
                .filter_map(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
                .sum()
        };
        // schedstat: on-CPU ns, run-queue wait ns (runnable, not running: the machine's load).
        let wait_s = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/schedstat"))
            .ok()
            .and_then(|v| v.split_whitespace().nth(1)?.parse::<f64>().ok())
            .map_or(0.0, |ns| ns * 1e-9);
        out.push((
            name,
            cpu,
            count("ctxt_switches"),
            count("nonvoluntary_ctxt_switches"),
            wait_s,
        ));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn clk_tck() -> f64 {
    std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8_lossy(&o.stdout).trim().parse().ok())
        .unwrap_or(100.0)
}

fn proc_kb(pid: u32, key: &str) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Child mode: what `landfix run CONFIG --record FILE` does (the same library call, SIGINT and
/// SIGTERM stop it), without depending on the state of the binary's build.
fn child(config: &str, record: &str) {
    let text = std::fs::read_to_string(config).unwrap();
    let cfg = landfix_io::config::DaemonConfig::from_toml_str(&text).unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).unwrap();
    }
    let mut opts = landfix_io::runtime::RunOptions::new(text, stop);
    opts.record = Some(PathBuf::from(record));
    landfix_io::runtime::run(&cfg, opts).unwrap();
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--child") {
        child(&args[i + 1], &args[i + 2]);
        return;
    }
    // The daemon process: `$LANDFIX_BIN run ...` when set (the real binary), else this bench
    // binary in child mode.
    let bin_env = std::env::var_os("LANDFIX_BIN").map(PathBuf::from);
    // FOG read batching (`batch_s` of the FOG device): first numeric argument, default 5 ms.
    let fog_batch_s: f64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(0.005);
    let sim = simulate();
    let events = wire_events(&sim.samples);
    let dir = tempfile::tempdir().unwrap();
    let links: Vec<PathBuf> = NAMES.iter().map(|n| dir.path().join(n)).collect();
    let mut masters: Vec<_> = links.iter().map(|l| pty_behind(l)).collect();
    let dbc = dir.path().join("speed.dbc");
    std::fs::write(&dbc, DBC).unwrap();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let cfg = dir.path().join("landfix.toml");
    let text = config_toml(&links, &dbc, rx.local_addr().unwrap().port(), "").replace(
        "format = \"kvh-binary\"",
        &format!("format = \"kvh-binary\"\nbatch_s = {fog_batch_s:?}"),
    );
    assert!(text.contains("batch_s"));
    std::fs::write(&cfg, text).unwrap();
    let rec = dir.path().join("load.mcap");
    let log = std::fs::File::create(dir.path().join("daemon.log")).unwrap();
    let mut cmd = match &bin_env {
        Some(b) => {
            let mut c = std::process::Command::new(b);
            c.args([
                "run",
                cfg.to_str().unwrap(),
                "--record",
                rec.to_str().unwrap(),
            ]);
            c
        }
        None => {
            let mut c = std::process::Command::new(std::env::current_exe().unwrap());
            c.args(["--child", cfg.to_str().unwrap(), rec.to_str().unwrap()]);
            c
        }
    };
    let mut child = cmd.stderr(log).spawn().unwrap();
    let pid = child.id();
    let counter = std::thread::spawn(move || {
        let mut buf = [0u8; 512];
        let (mut n, mut quiet) = (0u64, 0);
        while quiet < 20 {
            match rx.recv(&mut buf) {
                Ok(_) => {
                    n += 1;
                    quiet = 0;
                }
                Err(_) => quiet += 1,
            }
        }
        n
    });
    // The daemon opens its devices within milliseconds; give it half a second.
    std::thread::sleep(Duration::from_millis(500));
    let start = Instant::now();
    let duration_s = events.last().unwrap().t_s;
    let (t_a, t_b) = (2.0, duration_s - 1.0);
    let (mut cpu_a, mut cpu_b, mut wall_a, mut wall_b) = (None, None, None, None);
    let (mut threads_a, mut threads_b) = (Vec::new(), Vec::new());
    for e in &events {
        let due = start + Duration::from_secs_f64(e.t_s);
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        masters[e.dev].write_all(&e.bytes).unwrap();
        let el = start.elapsed().as_secs_f64();
        if cpu_a.is_none() && el >= t_a {
            threads_a = threads(pid);
            cpu_a = Some(proc_cpu_s(pid));
            wall_a = Some(Instant::now());
        }
        if cpu_b.is_none() && el >= t_b {
            threads_b = threads(pid);
            cpu_b = Some(proc_cpu_s(pid));
            wall_b = Some(Instant::now());
        }
    }
    let rss_kb = proc_kb(pid, "VmRSS:");
    let hwm_kb = proc_kb(pid, "VmHWM:");
    let threads = proc_kb(pid, "Threads:");
    std::thread::sleep(Duration::from_millis(300));
    // Clean stop by SIGTERM, as systemd does.
    let t_kill = Instant::now();
    std::process::Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    let stop_ms = t_kill.elapsed().as_secs_f64() * 1e3;
    let packets = counter.join().unwrap();
    let cpu = (cpu_b.unwrap() - cpu_a.unwrap()) / (wall_b.unwrap() - wall_a.unwrap()).as_secs_f64();
    let n_by_dev: Vec<usize> = (0..4)
        .map(|d| events.iter().filter(|e| e.dev == d).count())
        .collect();
    println!(
        "load: {:.1} s drive, writes per device (gps, fog, imu, odo) = {:?} ≈ {:?} Hz",
        duration_s,
        n_by_dev,
        n_by_dev
            .iter()
            .map(|&n| (n as f64 / duration_s).round())
            .collect::<Vec<_>>()
    );
    println!(
        "  daemon: {}; FOG batch_s = {fog_batch_s} s",
        bin_env.as_ref().map_or(
            "bench child running landfix_io::runtime::run".to_string(),
            |b| b.display().to_string()
        )
    );
    println!(
        "  daemon CPU {:.2} % of one core (over {:.1} s), VmRSS {:.1} MB, VmHWM {:.1} MB, {} threads",
        100.0 * cpu,
        t_b - t_a,
        rss_kb as f64 / 1024.0,
        hwm_kb as f64 / 1024.0,
        threads
    );
    let span = (wall_b.unwrap() - wall_a.unwrap()).as_secs_f64();
    for ((name, c1, s1, i1, w1), (_, c0, s0, i0, w0)) in threads_b.iter().zip(&threads_a) {
        println!(
            "    thread {name:<16} {:5.2} % CPU ({:.3} s), {:6.0} context switches/s ({:.0} involuntary), run-queue wait {:.2} ms/s",
            100.0 * (c1 - c0) / span,
            c1 - c0,
            (s1 - s0) as f64 / span,
            (i1 - i0) as f64 / span,
            1e3 * (w1 - w0) / span
        );
    }
    println!("  {packets} pose packets received; SIGTERM → exit {status} in {stop_ms:.0} ms");
    let out = landfix_io::mcap_replay::replay(&rec).unwrap();
    println!(
        "  recording: {} reads, closed cleanly: {}, replay matches live: {} ({} solutions)",
        out.reads_fed,
        out.truncated.is_none(),
        out.matches_live(),
        out.live.len()
    );
}
