//! `landfix run` on captures (`runtime::RunOptions::playback`): the `sim --wire` folder of a short
//! drive is played at its recorded pace × the speed through the live daemon, ends by itself when
//! the captures end, and gives the solutions `replay --devices` gives; relative paths resolve
//! against the configuration's folder.

use landfix_io::capture::{CaptureOptions, replay_captures};
use landfix_io::config::DaemonConfig;
use landfix_io::runtime::{RunOptions, run};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// The safety limit of one run: the captures below span ≈ 18 s.
const LIMIT: Duration = Duration::from_secs(60);

/// The short scenario cut to its first legs (a stop, then 50 m straight), as `sim --wire`
/// writes it.
fn wire() -> (tempfile::TempDir, f64) {
    let mut sc = landfix_sim::Scenario::short_scenario();
    sc.route.truncate(2);
    sc.route[0].duration_s = 2.0;
    let sim = landfix_sim::simulate(&sc, 11).unwrap();
    let dir = tempfile::tempdir().unwrap();
    landfix_sim::wire::write_wire(&sim.samples, &sim.scenario, dir.path()).unwrap();
    let (lo, hi) = sim
        .samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s.t_arrival_s), hi.max(s.t_arrival_s))
        });
    (dir, hi - lo)
}

fn play(dir: &Path, speed: f64) -> (landfix_io::runtime::RunReport, Duration) {
    let text = std::fs::read_to_string(dir.join("daemon.toml")).unwrap();
    let mut cfg = DaemonConfig::from_toml_str(&text).unwrap();
    cfg.resolve_paths(dir);
    assert!(cfg.no_live_source());
    let mut opts = RunOptions::new(text, Arc::new(AtomicBool::new(false)));
    opts.playback = Some(speed);
    opts.max_duration = Some(LIMIT);
    let t0 = Instant::now();
    let r = run(&cfg, opts).unwrap();
    (r, t0.elapsed())
}

#[test]
fn captures_play_at_their_pace_end_the_run_and_give_the_replay_solutions() {
    let (dir, span_s) = wire();
    let text = std::fs::read_to_string(dir.path().join("daemon.toml")).unwrap();
    let cfg = DaemonConfig::from_toml_str(&text).unwrap();
    let mut replayed = 0u64;
    replay_captures(&cfg, dir.path(), &CaptureOptions::default(), &mut |_| {
        replayed += 1;
        Ok(())
    })
    .unwrap();

    let speed = 3.0;
    let (paced, wall) = play(dir.path(), speed);
    let (fast, wall_fast) = play(dir.path(), 0.0);
    eprintln!(
        "capture span {span_s:.2} s: speed {speed} played in {wall:?} ({} solutions), speed 0 in \
         {wall_fast:?} ({} solutions); replay --devices {replayed} solutions",
        paced.solutions, fast.solutions
    );
    // At the recorded pace: not faster than span / speed (the last read waits for its stamp),
    // and it ends by itself with the captures (the limit is far away; start-up and the
    // estimator's flush take well under 5 s).
    let due = Duration::from_secs_f64(span_s / speed);
    assert!(wall >= due.mul_f64(0.99), "{wall:?} < {due:?}: not paced");
    assert!(wall < due + Duration::from_secs(5), "{wall:?}: did not end");
    // As fast as possible: well under the paced time (the whole capture is a few MB).
    assert!(wall_fast < due, "{wall_fast:?}");
    // Stamps are the capture's times at any speed. Paced, the reads reach the queue in
    // nearly the replay's merge order: the solutions are the replay's up to the grid's ends
    // (measured: 1785 vs 1786). At speed 0 the reader threads interleave arbitrarily (one
    // source may run seconds ahead, past the engine's reorder window): counts within 2 %
    // (measured +9 of 1786).
    assert!(
        paced.solutions.abs_diff(replayed) <= 3,
        "paced: {} solutions vs replay's {replayed}",
        paced.solutions
    );
    assert!(
        fast.solutions.abs_diff(replayed) <= replayed / 50,
        "fast: {} solutions vs replay's {replayed}",
        fast.solutions
    );
    assert!(replayed > (span_s * 100.0 * 0.8) as u64, "{replayed}");
}

#[test]
fn relative_paths_resolve_against_the_config_folder() {
    let text = "[[serial]]\nname = \"gps\"\nfile = \"caps/gps.bin\"\narrivals = \"gps.csv\"\n\
                format = \"novatel\"\n\n[[serial]]\nname = \"imu\"\npath = \"/dev/ttyUSB0\"\n\
                format = \"xsens\"\n\n[[can]]\nname = \"odo\"\nsource = \"candump_log\"\n\
                file = \"can.log\"\ndbc = \"../v.dbc\"\nmessage = \"M\"\nsignal = \"S\"\n\n\
                [record]\npath = \"rec.mcap\"\n";
    let mut cfg = DaemonConfig::from_toml_str(text).unwrap();
    cfg.resolve_paths(Path::new("/data/wire"));
    let s = &cfg.serial;
    assert_eq!(
        s[0].file.as_deref(),
        Some(Path::new("/data/wire/caps/gps.bin"))
    );
    assert_eq!(
        s[0].arrivals.as_deref(),
        Some(Path::new("/data/wire/gps.csv"))
    );
    // An empty path stays empty, an absolute one as it is.
    assert_eq!(s[0].path, Path::new(""));
    assert_eq!(s[1].path, Path::new("/dev/ttyUSB0"));
    let c = &cfg.can[0];
    assert_eq!(c.file.as_deref(), Some(Path::new("/data/wire/can.log")));
    assert_eq!(c.dbc, Path::new("/data/wire/../v.dbc"));
    assert_eq!(
        cfg.record.as_ref().unwrap().path,
        Path::new("/data/wire/rec.mcap")
    );
}
