//! Real-time playback of captures in `landfix run` ([`super::RunOptions::playback`]).
//!
//! A capture (`file =` of a serial source, a candump log) is played by its reader thread at
//! the pace it was recorded, times the playback speed, so every live output (UDP, NMEA, JSON
//! Lines, DDS, Foxglove, the recorder) sees what it would see with the devices; the arrival
//! stamps are the daemon's clock at dispatch, as for a device. Pacing lives in the reader
//! threads, the live source's clock: no second loop.
//!
//! Stamps: a played read is stamped with its capture time moved onto the daemon clock (the
//! clock at the start of the playback + its time since the common zero), not with the moment
//! the thread woke up. At speed 1 the two differ by the sleep's jitter only; at any other speed
//! (and at 0) the estimator still sees the drive on its own time axis, so the solutions do not
//! depend on the speed (the wall-clock outputs — UDP heartbeats, status lines — run at the wall
//! pace, solution stamps at the capture's).
//!
//! Where the pace comes from:
//! - a serial capture with an arrival sidecar ([`crate::sidecar`]; `arrivals =` or
//!   `<stem>.arrivals.csv` beside it): each row's bytes at its `t_arrival_s`;
//! - a candump log: each line at its own receive stamp (its sidecar, if it has one, is not
//!   needed: candump's stamps are the arrival times). The candump stamps share the sidecars'
//!   clock when they are on the same axis (seconds; `landfix sim --wire` writes both from one
//!   arrival clock; a real rig must stamp both from the same computer's clock, e.g. Unix time
//!   for candump `-L` and the sidecar writer). When the first stamps of the two are more than
//!   [`SAME_CLOCK_S`] apart, they are taken for different clocks (warned) and each source is
//!   played from its own start;
//! - a serial capture without a sidecar: read as fast as the queue takes it (warned: the
//!   device-time pacing of `replay --devices` is not implemented here).
//!
//! The sources share one zero: the earliest first stamp among those on the common clock. At
//! speed 0 everything goes as fast as the estimator takes it (back-pressure, nothing lost). The
//! run ends when every capture has been played (the live source sees the queue disconnect).

use crate::IoError;
use crate::config::{CanSource, DaemonConfig};
use crate::reader::{ReaderContext, candump_time_s};
use crate::sidecar::{self, CandumpReads, CaptureBytes, MAX_PIECE_BYTES, Reads};
use crate::time_map::MonoClock;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// First stamps further apart than this are on different clocks, s (a drive's sources start
/// within seconds of each other).
pub const SAME_CLOCK_S: f64 = 600.0;

/// The longest sleep between checks of the stop flag.
const STOP_POLL: Duration = Duration::from_millis(50);

/// The pace of one source: its zero on the capture clock, the shared wall start, the speed.
#[derive(Debug, Clone, Copy)]
pub struct Pace {
    start: Instant,
    start_ns: u64,
    t0_s: f64,
    speed: f64,
}

impl Pace {
    /// The daemon-clock stamp of capture time `t_s`.
    fn stamp_ns(&self, t_s: f64) -> u64 {
        let off = ((t_s - self.t0_s) * 1e9).round().clamp(0.0, 1e18);
        self.start_ns + off as u64
    }

    /// Dispatch `bytes` with the stamp of capture time `t_s` (the clock now, without one).
    fn dispatch(&self, ctx: &ReaderContext, bytes: &[u8], t_s: f64) {
        if t_s.is_finite() {
            ctx.dispatch_at(bytes, self.stamp_ns(t_s));
        } else {
            ctx.dispatch(bytes);
        }
    }

    /// Wait until the capture time `t_s` is due; false when the run stopped meanwhile.
    fn wait(&self, ctx: &ReaderContext, t_s: f64) -> bool {
        if self.speed <= 0.0 || !t_s.is_finite() {
            return !ctx.stop.load(Ordering::Relaxed);
        }
        let due = Duration::from_secs_f64(((t_s - self.t0_s) / self.speed).clamp(0.0, 1e9));
        loop {
            if ctx.stop.load(Ordering::Relaxed) {
                return false;
            }
            match due.checked_sub(self.start.elapsed()) {
                Some(w) if !w.is_zero() => std::thread::sleep(w.min(STOP_POLL)),
                _ => return true,
            }
        }
    }
}

type FileReader = std::io::BufReader<std::fs::File>;

/// What one capture source plays, read as it plays (memory flat in the capture's length).
pub enum Played {
    /// Serial capture rows (bytes, the sidecar's reads; checked whole at [`plan`]).
    Sidecar(CaptureBytes, Reads<FileReader>),
    /// Candump log (bytes, its lines).
    Candump(CaptureBytes, CandumpReads<FileReader>),
    /// No pace known: as fast as the queue takes it (the bytes).
    Unpaced(CaptureBytes),
}

/// One capture source, loaded: what it plays and its first stamp.
pub struct Planned {
    /// Source index (serial first, then CAN).
    pub index: usize,
    /// What it plays.
    pub played: Played,
    first_s: Option<f64>,
    pace: Option<Pace>,
}

impl Planned {
    /// The pace (after [`plan`]).
    pub fn pace(&self) -> Pace {
        self.pace.unwrap_or(Pace {
            start: Instant::now(),
            start_ns: 0,
            t0_s: 0.0,
            speed: 0.0,
        })
    }
}

fn open_capture(name: &str, p: &Path) -> Result<CaptureBytes, IoError> {
    CaptureBytes::open(p).map_err(|e| match e {
        IoError::Open(_, e) => IoError::Open(format!("{name}: {}", p.display()), e),
        e => e,
    })
}

fn len_of(bytes: &CaptureBytes) -> usize {
    usize::try_from(bytes.len()).unwrap_or(usize::MAX)
}

/// The next line of a candump log (its bytes into `buf`, ending in a newline) and its stamp;
/// `None` at the end or when the log can no longer be read.
fn next_line(
    bytes: &mut CaptureBytes,
    lines: &mut CandumpReads<FileReader>,
    buf: &mut Vec<u8>,
) -> Option<f64> {
    let r = lines.next_read().ok()??;
    bytes.read_piece(r.end as u64, MAX_PIECE_BYTES, buf).ok()?;
    if buf.last() != Some(&b'\n') {
        buf.push(b'\n');
    }
    let t = candump_time_s(&String::from_utf8_lossy(buf)).unwrap_or(f64::NAN);
    Some(t)
}

/// Load the capture sources of `cfg` (paths already resolved) and give each its pace at
/// `speed`, stamps on `clock`. Live devices are not in the plan. Serial sources that are not
/// regular files are live devices.
pub fn plan(cfg: &DaemonConfig, speed: f64, clock: MonoClock) -> Result<Vec<Planned>, IoError> {
    let mut out = Vec::new();
    for (i, d) in cfg.serial.iter().enumerate() {
        let file = d.source_path();
        if !std::fs::metadata(file).is_ok_and(|m| m.is_file()) {
            continue;
        }
        let bytes = open_capture(&d.name, file)?;
        let side = d
            .arrivals
            .clone()
            .or_else(|| Some(sidecar::default_path(file)).filter(|p| p.is_file()));
        let (played, first_s) = match side {
            Some(p) => {
                let label = format!("{} ({})", d.name, p.display());
                // Checked whole now (a bad row fails the start), then read as it plays.
                let mut check = Reads::open(&p, len_of(&bytes), &label)?;
                let first = check.next_read()?;
                while check.next_read()?.is_some() {}
                let reads = Reads::open(&p, len_of(&bytes), &label)?;
                let first_s = first.map(|r| r.t_arrival_ns as f64 * 1e-9);
                (Played::Sidecar(bytes, reads), first_s)
            }
            None => {
                tracing::warn!(
                    source = %d.name,
                    "capture {} has no arrival sidecar: played as fast as it is read",
                    file.display()
                );
                (Played::Unpaced(bytes), None)
            }
        };
        out.push(planned(i, played, first_s));
    }
    for (j, d) in cfg.can.iter().enumerate() {
        if d.source != CanSource::CandumpLog {
            continue;
        }
        let f = d.file.clone().unwrap_or_default();
        let (mut scan, bytes) = (open_capture(&d.name, &f)?, open_capture(&d.name, &f)?);
        let mut scan_lines = CandumpReads::open(&f, len_of(&scan))?;
        let mut buf = Vec::with_capacity(128);
        let first_s = std::iter::from_fn(|| next_line(&mut scan, &mut scan_lines, &mut buf))
            .find(|t| !t.is_nan());
        let lines = CandumpReads::open(&f, len_of(&bytes))?;
        let played = Played::Candump(bytes, lines);
        out.push(planned(cfg.serial.len() + j, played, first_s));
    }
    let (start, start_ns) = (Instant::now(), clock.now_ns());
    let common = out
        .iter()
        .filter(|p| matches!(p.played, Played::Sidecar(..)))
        .filter_map(|p| p.first_s)
        .reduce(f64::min);
    let t0 = out
        .iter()
        .filter_map(|p| p.first_s)
        .filter(|t| common.is_none_or(|c| (t - c).abs() <= SAME_CLOCK_S))
        .reduce(f64::min);
    for p in &mut out {
        let own = p.first_s.unwrap_or(0.0);
        let t0_s = match t0 {
            Some(t0) if (own - t0).abs() <= SAME_CLOCK_S => t0,
            _ => {
                if p.first_s.is_some() && t0.is_some() {
                    tracing::warn!(
                        source = p.index,
                        "its first stamp ({own:.3} s) is not on the sidecars' clock \
                         ({:.3} s): played from its own start",
                        t0.unwrap_or(0.0)
                    );
                }
                own
            }
        };
        p.pace = Some(Pace {
            start,
            start_ns,
            t0_s,
            speed,
        });
    }
    Ok(out)
}

fn planned(index: usize, played: Played, first_s: Option<f64>) -> Planned {
    Planned {
        index,
        played,
        first_s,
        pace: None,
    }
}

/// Thread body of one planned capture.
pub fn play(ctx: ReaderContext, played: Played, pace: Pace) {
    ctx.counters.opens.fetch_add(1, Ordering::Relaxed);
    ctx.counters.connected.store(true, Ordering::Relaxed);
    match played {
        Played::Sidecar(mut bytes, mut reads) => {
            let mut buf = Vec::with_capacity(4096);
            'rows: while let Some(r) = reads.next_read().ok().flatten() {
                let t = r.t_arrival_ns as f64 * 1e-9;
                if !pace.wait(&ctx, t) {
                    break;
                }
                // One dispatch per row (a row over MAX_PIECE_BYTES in pieces, same stamp).
                loop {
                    if bytes
                        .read_piece(r.end as u64, MAX_PIECE_BYTES, &mut buf)
                        .is_err()
                    {
                        break 'rows;
                    }
                    if buf.is_empty() {
                        break;
                    }
                    pace.dispatch(&ctx, &buf, t);
                }
            }
        }
        Played::Candump(mut bytes, mut lines) => {
            let mut line_buf = Vec::with_capacity(128);
            while let Some(t) = next_line(&mut bytes, &mut lines, &mut line_buf) {
                if !pace.wait(&ctx, t) {
                    break;
                }
                pace.dispatch(&ctx, &line_buf, t);
            }
        }
        Played::Unpaced(mut bytes) => {
            let mut buf = Vec::with_capacity(4096);
            while bytes.read_piece(u64::MAX, 4096, &mut buf).is_ok() && !buf.is_empty() {
                if ctx.stop.load(Ordering::Relaxed) {
                    break;
                }
                ctx.dispatch(&buf);
            }
        }
    }
    ctx.counters.connected.store(false, Ordering::Relaxed);
}
