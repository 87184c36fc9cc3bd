//! Reader threads: one per input, stamping each read at once and never blocking.
//!
//! A reader does as little as possible: `read()` returns, the monotonic clock is read, the bytes
//! get the next global read counter, and the [`Chunk`] is offered with `try_send` to the
//! recorder queue and to the estimator queue. A full queue drops that one chunk *for that
//! consumer only* and counts it ([`SourceCounters`]); the reader goes straight back to reading,
//! so a stalled estimator or a slow disk can never make it miss bytes from the device.
//!
//! Offline sources (a candump log file, a serial source whose path is a regular file) are the
//! exception: nothing is lost by waiting, so their context is `offline` and a full queue makes
//! the reader wait (back-pressure, checking the stop flag) instead of dropping the chunk.
//!
//! Serial devices vanish (USB unplug, cable, adapter reset): any read error other than a time-out
//! closes the port, marks the source disconnected, and the reader retries `open` every
//! `REOPEN_INTERVAL` until the path is back — a stable `/dev/serial/by-id/…` symlink makes that
//! the same device. After each (re)open the init commands are sent again.
//!
//! The estimator sleeps on a [`Doorbell`] between reads, not in a blocking channel receive: a
//! blocked `crossbeam_channel` receiver spins and calls `sched_yield` before it parks (≈ 1,000
//! yields a second at the paper's rates, the largest part of the estimator thread's CPU); the
//! doorbell parks at once, and a reader rings it (one `futex` wake) only when the estimator sleeps.

use crate::health::SourceCounters;
use crate::record::{Chunk, RecItem};
use crate::time_map::MonoClock;
use crossbeam_channel::{Sender, TrySendError};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::Duration;

/// Time between attempts to reopen a vanished device.
pub const REOPEN_INTERVAL: Duration = Duration::from_millis(100);
/// Read time-out: bounds how long a reader takes to notice the stop flag.
pub const READ_TIMEOUT: Duration = Duration::from_millis(50);

/// What every reader shares with the daemon.
#[derive(Clone)]
pub struct ReaderContext {
    /// Source index.
    pub source: u16,
    /// Source name (logs).
    pub name: String,
    /// Clock for arrival stamps.
    pub clock: MonoClock,
    /// Global read counter.
    pub seq: Arc<AtomicU32>,
    /// Queue to the estimator.
    pub estimator_tx: Sender<Chunk>,
    /// Queue to the recorder, when recording.
    pub recorder_tx: Option<Sender<RecItem>>,
    /// Counters.
    pub counters: Arc<SourceCounters>,
    /// Set to stop.
    pub stop: Arc<AtomicBool>,
    /// Offline source (file): block on a full queue instead of dropping (back-pressure).
    pub offline: bool,
    /// Rung after each read queued for the estimator (and when the reader ends).
    pub bell: Arc<Doorbell>,
}

/// How the reader threads wake the one thread that waits for their reads (the estimator)
/// without a spinning receive: the waiter parks ([`std::thread::park_timeout`]), a reader
/// unparks it only when it is parked. No wake-up is lost: the waiter announces itself, then
/// looks at the queue once more before it parks; a reader queues, then looks for a waiter
/// (sequentially consistent fences between the two steps on both sides), and an unpark that
/// comes before the park makes the park return at once.
#[derive(Debug, Default)]
pub struct Doorbell {
    waiting: AtomicBool,
    waiter: OnceLock<std::thread::Thread>,
}

impl Doorbell {
    /// Wake the waiter if it sleeps (something was queued for it, or a reader ended).
    pub fn ring(&self) {
        std::sync::atomic::fence(Ordering::SeqCst);
        if self.waiting.load(Ordering::Relaxed)
            && self.waiting.swap(false, Ordering::Relaxed)
            && let Some(t) = self.waiter.get()
        {
            t.unpark();
        }
    }

    /// Sleep up to `timeout` unless `ready()` (asked after announcing the wait): until a ring,
    /// the time-out, or a spurious wake-up (the caller looks again). Always the same thread.
    pub fn wait(&self, timeout: Duration, ready: impl FnOnce() -> bool) {
        let me = self.waiter.get_or_init(std::thread::current);
        debug_assert_eq!(me.id(), std::thread::current().id(), "one waiting thread");
        self.waiting.store(true, Ordering::Relaxed);
        std::sync::atomic::fence(Ordering::SeqCst);
        if !ready() {
            std::thread::park_timeout(timeout);
        }
        self.waiting.store(false, Ordering::Relaxed);
    }
}

/// A reader thread that panics ends the run at once, not only at its end: its context,
/// dropped while the thread unwinds, sets the readers' stop flag, so every other reader ends
/// within its read time-out, the queue disconnects, and the live source joins the threads and
/// fails the run naming the one that panicked ("reader thread … panicked").
impl Drop for ReaderContext {
    fn drop(&mut self) {
        if std::thread::panicking() {
            tracing::error!(source = %self.name, "reader thread panicked: stopping the run");
            self.stop.store(true, Ordering::Relaxed);
        }
        // This may be the last sender: close it now (not after this `drop`) and wake the
        // waiter, so it sees the queue disconnect at once instead of at its poll time-out.
        let (closed, _) = crossbeam_channel::bounded(1);
        drop(std::mem::replace(&mut self.estimator_tx, closed));
        self.bell.ring();
    }
}

impl ReaderContext {
    /// Stamp and dispatch one read. Never blocks.
    pub fn dispatch(&self, bytes: &[u8]) {
        let t_arrival_ns = self.clock.now_ns();
        self.dispatch_at(bytes, t_arrival_ns);
    }

    /// Offline sources: wait until the queue takes `item` (or stop / disconnect). `Ok` when sent.
    fn send_blocking<T>(&self, tx: &Sender<T>, item: T) -> Result<(), TrySendError<T>> {
        let mut item = item;
        loop {
            match tx.send_timeout(item, READ_TIMEOUT) {
                Ok(()) => return Ok(()),
                Err(crossbeam_channel::SendTimeoutError::Timeout(back)) => {
                    if self.stopped() {
                        return Err(TrySendError::Full(back));
                    }
                    item = back;
                }
                Err(crossbeam_channel::SendTimeoutError::Disconnected(back)) => {
                    return Err(TrySendError::Disconnected(back));
                }
            }
        }
    }

    fn offer<T>(&self, tx: &Sender<T>, item: T) -> Result<(), TrySendError<T>> {
        if self.offline {
            self.send_blocking(tx, item)
        } else {
            tx.try_send(item)
        }
    }

    /// Dispatch one read with a given arrival stamp (live: never blocks; offline: waits for room).
    pub fn dispatch_at(&self, bytes: &[u8], t_arrival_ns: u64) {
        let chunk = Chunk {
            source: self.source,
            seq: self.seq.fetch_add(1, Ordering::Relaxed),
            t_arrival_ns,
            bytes: Arc::from(bytes),
        };
        let c = &self.counters;
        c.chunks.fetch_add(1, Ordering::Relaxed);
        c.bytes.fetch_add(bytes.len() as u64, Ordering::Relaxed);
        c.last_arrival_ns.store(t_arrival_ns, Ordering::Relaxed);
        // Recorder first: its copy is the one that must not be lost.
        if let Some(tx) = &self.recorder_tx {
            match self.offer(tx, RecItem::Raw(chunk.clone())) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => {
                    let n = c.recorder_overflow.fetch_add(1, Ordering::Relaxed);
                    if n.is_power_of_two() {
                        tracing::error!(source = %self.name, dropped = n + 1,
                            "recorder queue full: the disk cannot keep up, raw bytes lost from the recording");
                    }
                }
                Err(TrySendError::Disconnected(_)) => {}
            }
        }
        match self.offer(&self.estimator_tx, chunk) {
            Ok(()) => self.bell.ring(),
            Err(TrySendError::Full(_)) => {
                let n = c.estimator_overflow.fetch_add(1, Ordering::Relaxed);
                if n.is_power_of_two() {
                    tracing::warn!(source = %self.name, dropped = n + 1,
                        "estimator queue full: the estimator is behind, reads skipped (still recorded)");
                }
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// Serial port settings for a reader.
#[derive(Debug, Clone)]
pub struct SerialSpec {
    /// Device path.
    pub path: PathBuf,
    /// Baud rate.
    pub baud: u32,
    /// Init lines, each sent followed by CR LF after every open.
    pub init: Vec<String>,
    /// Wait this long after each read (batching; zero = none).
    pub batch: Duration,
}

fn open_serial(spec: &SerialSpec) -> Result<serialport::TTYPort, serialport::Error> {
    let path = spec.path.to_string_lossy();
    serialport::new(path, spec.baud)
        .timeout(READ_TIMEOUT)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .open_native()
}

/// A serial source whose path is a regular file (a capture): read offline, to the end.
pub fn is_file_source(spec: &SerialSpec) -> bool {
    std::fs::metadata(&spec.path).is_ok_and(|m| m.is_file())
}

/// Thread body of a file-backed serial source: the file's bytes in 4 KiB reads, once, with
/// back-pressure (the context should be `offline`), then the source ends.
pub fn file_reader(ctx: ReaderContext, path: PathBuf) {
    let mut f = match std::fs::File::open(&path) {
        Ok(f) => f,
        Err(e) => {
            tracing::warn!(source = %ctx.name, path = %path.display(), error = %e, "cannot open file");
            return;
        }
    };
    ctx.counters.opens.fetch_add(1, Ordering::Relaxed);
    ctx.counters.connected.store(true, Ordering::Relaxed);
    let mut buf = vec![0u8; 4096];
    while !ctx.stopped() {
        match f.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => ctx.dispatch(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                tracing::warn!(source = %ctx.name, path = %path.display(), error = %e, "read failed");
                break;
            }
        }
    }
    ctx.counters.connected.store(false, Ordering::Relaxed);
}

/// Thread body of a serial reader: read until `stop`, reopening whenever the device vanishes.
pub fn serial_reader(ctx: ReaderContext, spec: SerialSpec) {
    let mut buf = vec![0u8; 4096];
    let mut logged_missing = false;
    while !ctx.stopped() {
        let mut port = match open_serial(&spec) {
            Ok(p) => p,
            Err(e) => {
                if !logged_missing {
                    tracing::warn!(source = %ctx.name, path = %spec.path.display(), error = %e,
                        "cannot open serial device; retrying");
                    logged_missing = true;
                }
                std::thread::sleep(REOPEN_INTERVAL);
                continue;
            }
        };
        logged_missing = false;
        ctx.counters.opens.fetch_add(1, Ordering::Relaxed);
        ctx.counters.connected.store(true, Ordering::Relaxed);
        tracing::info!(source = %ctx.name, path = %spec.path.display(), baud = spec.baud, "serial device open");
        for line in &spec.init {
            let mut l = line.clone().into_bytes();
            l.extend_from_slice(b"\r\n");
            if let Err(e) = port.write_all(&l) {
                tracing::warn!(source = %ctx.name, error = %e, "init command not written");
            }
        }
        let mut zero_reads = 0u32;
        while !ctx.stopped() {
            match port.read(&mut buf) {
                Ok(0) => {
                    // A hung-up tty reads 0 forever; a few in a row mean the device is gone.
                    zero_reads += 1;
                    if zero_reads > 3 {
                        break;
                    }
                }
                Ok(n) => {
                    zero_reads = 0;
                    ctx.dispatch(&buf[..n]);
                    if !spec.batch.is_zero() {
                        std::thread::sleep(spec.batch);
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    tracing::warn!(source = %ctx.name, error = %e, "serial device vanished; will reopen");
                    break;
                }
            }
        }
        ctx.counters.connected.store(false, Ordering::Relaxed);
        if !ctx.stopped() {
            ctx.counters.vanished.fetch_add(1, Ordering::Relaxed);
            std::thread::sleep(REOPEN_INTERVAL);
        }
    }
}

/// Thread body of a candump-log source: replays the file's lines at `rate` × the log's own
/// timing (0 = as fast as possible), one line per read, like a CAN socket delivering frames.
/// Lines are passed on verbatim (the pipeline parses them), so out-of-order or malformed lines
/// reach the decoder exactly as they are in the file.
pub fn candump_log_reader(ctx: ReaderContext, text: String, rate: f64) {
    ctx.counters.opens.fetch_add(1, Ordering::Relaxed);
    ctx.counters.connected.store(true, Ordering::Relaxed);
    let start = std::time::Instant::now();
    let mut t0_log: Option<f64> = None;
    for line in text.lines() {
        if ctx.stopped() {
            break;
        }
        if rate > 0.0
            && let Some(t) = candump_time_s(line)
        {
            let t0 = *t0_log.get_or_insert(t);
            // Pace by the log's clock; an out-of-order (earlier) stamp is sent at once.
            let due = Duration::from_secs_f64(((t - t0) / rate).max(0.0));
            // Sleep in short steps so a stop request is seen during long gaps in the log.
            while let Some(wait) = due.checked_sub(start.elapsed()) {
                if ctx.stopped() {
                    break;
                }
                std::thread::sleep(wait.min(READ_TIMEOUT));
            }
        }
        let mut l = line.as_bytes().to_vec();
        l.push(b'\n');
        ctx.dispatch(&l);
    }
    ctx.counters.connected.store(false, Ordering::Relaxed);
}

/// The `(sec.frac)` time stamp at the start of a candump line.
pub(crate) fn candump_time_s(line: &str) -> Option<f64> {
    let rest = line.trim_start().strip_prefix('(')?;
    let end = rest.find(')')?;
    rest[..end].parse().ok()
}

/// Thread body of a SocketCAN source: each frame becomes one candump-format line (arrival time
/// stamped at `read_frame` return), so live CAN, candump logs and recordings share one decoder.
pub fn socketcan_reader(ctx: ReaderContext, interface: String) {
    use socketcan::{CanSocket, EmbeddedFrame, Frame, Socket};
    let mut logged = false;
    while !ctx.stopped() {
        let sock = match CanSocket::open(&interface) {
            Ok(s) => s,
            Err(e) => {
                if !logged {
                    tracing::warn!(source = %ctx.name, interface = %interface, error = %e,
                        "cannot open CAN interface; retrying");
                    logged = true;
                }
                std::thread::sleep(REOPEN_INTERVAL);
                continue;
            }
        };
        logged = false;
        if let Err(e) = sock.set_read_timeout(READ_TIMEOUT) {
            tracing::warn!(source = %ctx.name, error = %e, "cannot set CAN read time-out");
        }
        ctx.counters.opens.fetch_add(1, Ordering::Relaxed);
        ctx.counters.connected.store(true, Ordering::Relaxed);
        let mut line = String::with_capacity(64);
        while !ctx.stopped() {
            match sock.read_frame() {
                Ok(frame) => {
                    let t = ctx.clock.now_ns();
                    line.clear();
                    if frame.is_error_frame() {
                        // candump's form for error frames: the id with the error flag, 8 digits.
                        let id = frame.raw_id() | 0x2000_0000;
                        format_candump_line(&mut line, t, &interface, id, true, frame.data());
                    } else if frame.is_remote_frame() {
                        format_candump_line(
                            &mut line,
                            t,
                            &interface,
                            frame.raw_id(),
                            frame.is_extended(),
                            &[],
                        );
                        // `ID#R`: a remote request, no data.
                        line.insert(line.len() - 1, 'R');
                    } else {
                        let id = frame.raw_id();
                        format_candump_line(
                            &mut line,
                            t,
                            &interface,
                            id,
                            frame.is_extended(),
                            frame.data(),
                        );
                    }
                    ctx.dispatch_at(line.as_bytes(), t);
                }
                Err(e)
                    if e.kind() == std::io::ErrorKind::WouldBlock
                        || e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => {
                    tracing::warn!(source = %ctx.name, error = %e, "CAN interface error; reopening");
                    break;
                }
            }
        }
        ctx.counters.connected.store(false, Ordering::Relaxed);
        if !ctx.stopped() {
            ctx.counters.vanished.fetch_add(1, Ordering::Relaxed);
            std::thread::sleep(REOPEN_INTERVAL);
        }
    }
}

/// `(sec.usec) iface ID#DATA\n` as candump `-L` writes it.
pub fn format_candump_line(
    out: &mut String,
    t_ns: u64,
    iface: &str,
    id: u32,
    extended: bool,
    data: &[u8],
) {
    use std::fmt::Write as _;
    let _ = write!(
        out,
        "({}.{:06}) {} ",
        t_ns / 1_000_000_000,
        (t_ns % 1_000_000_000) / 1000,
        iface
    );
    let _ = if extended {
        write!(out, "{id:08X}#")
    } else {
        write!(out, "{id:03X}#")
    };
    for b in data {
        let _ = write!(out, "{b:02X}");
    }
    out.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candump_line_format() {
        let mut s = String::new();
        format_candump_line(
            &mut s,
            46_408_584_954_000,
            "can0",
            0xB4,
            false,
            &[0, 0, 0, 0, 0x1D, 0x0B, 0x7A, 0x5E],
        );
        assert_eq!(s, "(46408.584954) can0 0B4#000000001D0B7A5E\n");
        assert_eq!(candump_time_s(&s), Some(46408.584954));
        s.clear();
        format_candump_line(&mut s, 0, "vcan0", 0x1234_5678, true, &[]);
        assert_eq!(s, "(0.000000) vcan0 12345678#\n");
    }

    /// Offline sources wait for room: with a queue of 2 and a slow consumer, all 50 arrive in
    /// order and nothing is counted as dropped (live sources would drop 48).
    #[test]
    fn offline_sources_wait_instead_of_dropping() {
        let (etx, erx) = crossbeam_channel::bounded(2);
        let ctx = ReaderContext {
            source: 0,
            name: "f".into(),
            clock: MonoClock::new(),
            seq: Arc::new(AtomicU32::new(0)),
            estimator_tx: etx,
            recorder_tx: None,
            counters: Arc::new(SourceCounters::default()),
            stop: Arc::new(AtomicBool::new(false)),
            offline: true,
            bell: Arc::default(),
        };
        let consumer = std::thread::spawn(move || {
            let mut seqs = Vec::new();
            while let Ok(c) = erx.recv() {
                std::thread::sleep(Duration::from_micros(200));
                seqs.push(c.seq);
            }
            seqs
        });
        for _ in 0..50 {
            ctx.dispatch(b"abc");
        }
        let counters = ctx.counters.clone();
        drop(ctx);
        assert_eq!(consumer.join().unwrap(), (0..50).collect::<Vec<u32>>());
        assert_eq!(counters.snapshot().estimator_overflow, 0);
    }

    /// A reader that panics stops every reader (the run ends at once, with the error the live
    /// source gives for a dead reader); contexts dropped without a panic stop nothing.
    #[test]
    fn a_panicking_reader_stops_the_run_at_once() {
        let (etx, erx) = crossbeam_channel::bounded(2);
        let stop = Arc::new(AtomicBool::new(false));
        let ctx = ReaderContext {
            source: 0,
            name: "p".into(),
            clock: MonoClock::new(),
            seq: Arc::new(AtomicU32::new(0)),
            estimator_tx: etx,
            recorder_tx: None,
            counters: Arc::new(SourceCounters::default()),
            stop: stop.clone(),
            offline: true,
            bell: Arc::default(),
        };
        drop(ctx.clone());
        assert!(!stop.load(Ordering::Relaxed));
        let t = std::thread::spawn(move || {
            ctx.dispatch(b"abc");
            panic!("a reader bug");
        });
        assert!(t.join().is_err());
        assert!(stop.load(Ordering::Relaxed));
        assert_eq!(erx.try_iter().count(), 1);
    }

    /// No wake-up is lost: 2,000 reads queued one at a time by another thread, each waited for
    /// with a 10 s time-out, all arrive within 5 s (one lost ring would cost 10 s).
    #[test]
    fn the_doorbell_loses_no_wake_up() {
        let (tx, rx) = crossbeam_channel::bounded::<u32>(4);
        let bell = Arc::new(Doorbell::default());
        let ring = bell.clone();
        let (ack_tx, ack_rx) = crossbeam_channel::bounded::<()>(1);
        let producer = std::thread::spawn(move || {
            for i in 0..2000 {
                tx.send(i).unwrap();
                ring.ring();
                ack_rx.recv().unwrap();
            }
        });
        let t0 = std::time::Instant::now();
        for want in 0..2000 {
            let got = loop {
                if let Ok(v) = rx.try_recv() {
                    break v;
                }
                bell.wait(Duration::from_secs(10), || !rx.is_empty());
            };
            assert_eq!(got, want);
            ack_tx.send(()).unwrap();
        }
        producer.join().unwrap();
        let took = t0.elapsed();
        eprintln!("2000 rings in {took:?}");
        assert!(
            took < Duration::from_secs(5),
            "{took:?}: a wake-up was lost"
        );
    }

    #[test]
    fn full_queues_count_and_never_block() {
        let (etx, _erx) = crossbeam_channel::bounded(2);
        let (rtx, rrx) = crossbeam_channel::bounded(3);
        let ctx = ReaderContext {
            source: 0,
            name: "t".into(),
            clock: MonoClock::new(),
            seq: Arc::new(AtomicU32::new(0)),
            estimator_tx: etx,
            recorder_tx: Some(rtx),
            counters: Arc::new(SourceCounters::default()),
            stop: Arc::new(AtomicBool::new(false)),
            offline: false,
            bell: Arc::default(),
        };
        for _ in 0..10 {
            ctx.dispatch(b"abc");
        }
        let c = ctx.counters.snapshot();
        assert_eq!(c.chunks, 10);
        assert_eq!(c.bytes, 30);
        assert_eq!(c.estimator_overflow, 8);
        assert_eq!(c.recorder_overflow, 7);
        // The recorder got the first three, with consecutive counters and non-decreasing times.
        let got: Vec<_> = rrx.try_iter().collect();
        assert_eq!(got.len(), 3);
        let seqs: Vec<u32> = got
            .iter()
            .map(|i| match i {
                RecItem::Raw(c) => c.seq,
                _ => unreachable!(),
            })
            .collect();
        assert_eq!(seqs, vec![0, 1, 2]);
    }
}
