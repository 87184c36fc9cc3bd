//! The arrival-time sidecar of a raw device capture (public format, `docs/wire-formats.md`).
//!
//! A capture of a device's bytes says what the device sent, not when it reached the computer.
//! The sidecar says when: a CSV file with a header line naming its columns (any order, extra
//! columns ignored, `#` lines skipped), one row per read or message:
//!
//! | column | unit | meaning |
//! |---|---|---|
//! | `offset_bytes` | bytes | where the row's bytes start in the capture (non-decreasing) |
//! | `t_arrival_s` | s | when they arrived, on one monotonic axis shared by every sidecar of the drive |
//! | `len_bytes` | bytes | optional, informative: the rows' ranges are `[offset, next offset)` |
//! | `t_meas_s` | s | optional, informative (what the simulator knew); never used for dating |
//!
//! `landfix sim --wire` writes this beside each stream as `<stem>.arrivals.csv`. Reading turns
//! it into [`Read`]s that cover the whole file: bytes before the first offset join the first read,
//! the last read runs to the end of the file. Arrival times that step back are held at the
//! previous one (bytes must be fed in file order) and counted.

use crate::IoError;
use std::path::Path;

/// One read of a capture: a byte range and its arrival time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Read {
    /// Arrival time, ns on the sidecar's axis.
    pub t_arrival_ns: u64,
    /// First byte.
    pub start: usize,
    /// One past the last byte.
    pub end: usize,
}

/// A parsed sidecar.
#[derive(Debug, Clone, Default)]
pub struct Sidecar {
    /// The reads, in file order, covering the whole capture.
    pub reads: Vec<Read>,
    /// Rows whose arrival time stepped back and was held at the previous one.
    pub held_back: u64,
}

/// Arrival times must be in [0, MAX_ARRIVAL_S) s: they become u64 ns on the daemon's axis.
const MAX_ARRIVAL_S: f64 = 1.0e10;

/// Parse a sidecar for a capture of `file_len` bytes; `name` labels errors.
pub fn parse(text: &str, file_len: usize, name: &str) -> Result<Sidecar, IoError> {
    let mut reads = Reads::new(text.as_bytes(), file_len, name)?;
    let mut out = Sidecar::default();
    while let Some(r) = reads.next_read()? {
        out.reads.push(r);
    }
    out.held_back = reads.held_back();
    Ok(out)
}

/// A sidecar read row by row into [`Read`]s (memory flat in its length): the same reads and
/// errors as [`parse`], one at a time (a read's end is the next row's offset, so one row is held).
#[derive(Debug)]
pub struct Reads<R> {
    rows: Rows<R>,
    /// The row after the last read given (offset, stamp), and whether it is the first row.
    pending: Option<(usize, u64, bool)>,
    started: bool,
}

impl Reads<std::io::BufReader<std::fs::File>> {
    /// The sidecar file `path` (errors reading it name the path, as [`std::fs::read_to_string`]'s
    /// would); `name` labels format errors.
    pub fn open(path: &Path, file_len: usize, name: &str) -> Result<Self, IoError> {
        let label = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| IoError::Open(label.clone(), e))?;
        let input = std::io::BufReader::with_capacity(1 << 16, file);
        Ok(Self {
            rows: Rows::new(input, file_len, name, label)?,
            pending: None,
            started: false,
        })
    }
}

impl<R: std::io::BufRead> Reads<R> {
    /// Read the header; `name` labels errors, `file_len` is the capture's length.
    pub fn new(input: R, file_len: usize, name: &str) -> Result<Self, IoError> {
        Ok(Self {
            rows: Rows::new(input, file_len, name, name.to_string())?,
            pending: None,
            started: false,
        })
    }

    /// Rows so far whose arrival time stepped back and was held at the previous one.
    pub fn held_back(&self) -> u64 {
        self.rows.held_back
    }

    /// The next read, `None` after the last.
    pub fn next_read(&mut self) -> Result<Option<Read>, IoError> {
        if !self.started {
            self.started = true;
            self.pending = self.rows.next_row()?.map(|(o, t)| (o, t, true));
            if self.pending.is_none() && self.rows.file_len > 0 {
                // Found by the `sidecar` fuzz target: the capture's bytes would be read at no time.
                return Err(IoError::Source(
                    self.rows.name.clone(),
                    format!(
                        "arrival sidecar has no rows for the capture's {} B",
                        self.rows.file_len
                    ),
                ));
            }
        }
        while let Some((off, t_ns, first)) = self.pending.take() {
            let next = self.rows.next_row()?;
            let start = if first { 0 } else { off };
            let end = next.map_or(self.rows.file_len, |r| r.0);
            self.pending = next.map(|(o, t)| (o, t, false));
            if end > start {
                return Ok(Some(Read {
                    t_arrival_ns: t_ns,
                    start,
                    end,
                }));
            }
        }
        Ok(None)
    }
}

/// The rows of a sidecar (offset, stamp ns), checked one by one.
#[derive(Debug)]
struct Rows<R> {
    input: R,
    name: String,
    /// What errors reading the input name.
    path: String,
    file_len: usize,
    line: String,
    line_no: usize,
    i_off: usize,
    i_t: usize,
    last: Option<(usize, u64)>,
    held_back: u64,
}

impl<R: std::io::BufRead> Rows<R> {
    fn new(input: R, file_len: usize, name: &str, path: String) -> Result<Self, IoError> {
        let mut rows = Self {
            input,
            name: name.to_string(),
            path,
            file_len,
            line: String::new(),
            line_no: 0,
            i_off: 0,
            i_t: 0,
            last: None,
            held_back: 0,
        };
        if !rows.next_line()? {
            return Err(IoError::Source(name.into(), "empty arrival sidecar".into()));
        }
        let header = rows.line.trim();
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let col = |c: &str| {
            cols.iter()
                .position(|h| *h == c)
                .ok_or_else(|| rows.bad(format!("no `{c}` column in header {:.80?}", header)))
        };
        let (i_off, i_t) = (col("offset_bytes")?, col("t_arrival_s")?);
        (rows.i_off, rows.i_t) = (i_off, i_t);
        Ok(rows)
    }

    fn bad(&self, m: String) -> IoError {
        IoError::Source(self.name.clone(), format!("line {}: {m}", self.line_no))
    }

    /// The next line that is neither blank nor a `#` comment into `self.line`; false at the end.
    fn next_line(&mut self) -> Result<bool, IoError> {
        loop {
            self.line.clear();
            let n = self
                .input
                .read_line(&mut self.line)
                .map_err(|e| IoError::Open(self.path.clone(), e))?;
            if n == 0 {
                return Ok(false);
            }
            self.line_no += 1;
            let l = self.line.trim();
            if !l.is_empty() && !l.starts_with('#') {
                return Ok(true);
            }
        }
    }

    fn next_row(&mut self) -> Result<Option<(usize, u64)>, IoError> {
        let (off, t) = match self.plain_row() {
            Some(row) => row?,
            None => {
                if !self.next_line()? {
                    return Ok(None);
                }
                self.parse_line()?
            }
        };
        if !(0.0..MAX_ARRIVAL_S).contains(&t) {
            return Err(self.bad(format!("t_arrival_s {t} not in [0, 1e10) s")));
        }
        let file_len = self.file_len;
        if off > file_len || self.last.is_some_and(|(o, _)| off < o) {
            return Err(self.bad(format!(
                "offset_bytes {off} beyond the capture ({file_len} B) or before the previous row"
            )));
        }
        let mut t_ns = (t * 1e9).round() as u64;
        if let Some((_, p)) = self.last
            && t_ns < p
        {
            t_ns = p;
            self.held_back += 1;
        }
        self.last = Some((off, t_ns));
        Ok(Some((off, t_ns)))
    }
}

impl<R: std::io::BufRead> Rows<R> {
    /// The offset and arrival time of the row in `self.line` (the general path).
    fn parse_line(&self) -> Result<(usize, f64), IoError> {
        let (mut off_s, mut t_s) = ("", "");
        let last = self.i_off.max(self.i_t);
        for (i, v) in self.line.trim().split(',').take(last + 1).enumerate() {
            if i == self.i_off {
                off_s = v.trim();
            }
            if i == self.i_t {
                t_s = v.trim();
            }
        }
        let off: usize = off_s
            .parse()
            .map_err(|_| self.bad(format!("offset_bytes {off_s:.80?} is not a byte offset")))?;
        let t: f64 = t_s
            .parse()
            .map_err(|_| self.bad(format!("t_arrival_s {t_s:.80?} is not a number")))?;
        Ok((off, t))
    }

    /// The next row read in place from the input's buffer when it is a plain line there:
    /// wholly in the buffer, ending in `\n` (or `\r\n`), every other byte printable ASCII other
    /// than `#` (so nothing to trim, not blank, not a comment, valid UTF-8), with both columns.
    /// Then it is the row [`Self::parse_line`] would read from that line, with the same errors
    /// (its two fields read in the same pass when they are plain digits, else by `str::parse`).
    /// `None` (nothing consumed) for anything else: the general path decides.
    fn plain_row(&mut self) -> Option<Result<(usize, f64), IoError>> {
        let (i_off, i_t) = (self.i_off, self.i_t);
        let buf = self.input.fill_buf().ok()?;
        let (mut i, mut field) = (0usize, 0usize);
        let (mut off, mut t) = (None, None);
        let used = loop {
            let start = i;
            let mut num = None;
            if field == i_off || field == i_t {
                // Digits, and for the time a point and more digits: (w, digits, after the point).
                let (mut w, mut n, mut k) = (0u64, 0usize, 0usize);
                while let Some(d) = buf.get(i).map(|b| b.wrapping_sub(b'0')).filter(|&d| d <= 9) {
                    w = w.wrapping_mul(10).wrapping_add(u64::from(d));
                    (n, i) = (n + 1, i + 1);
                }
                if field == i_t && buf.get(i) == Some(&b'.') {
                    i += 1;
                    while let Some(d) = buf.get(i).map(|b| b.wrapping_sub(b'0')).filter(|&d| d <= 9)
                    {
                        w = w.wrapping_mul(10).wrapping_add(u64::from(d));
                        (n, k, i) = (n + 1, k + 1, i + 1);
                    }
                }
                num = (1..=19).contains(&n).then_some((w, k));
            }
            let mut plain = true;
            let end = loop {
                match *buf.get(i)? {
                    b',' | b'\n' | b'\r' => break i,
                    b'#' => return None,
                    0x21..=0x7e => (plain, i) = (false, i + 1),
                    _ => return None,
                }
            };
            let num = num.filter(|_| plain);
            if field == i_off {
                off = Some((start, end, num));
            }
            if field == i_t {
                t = Some((start, end, num));
            }
            match buf[end] {
                b'\n' => break end + 1,
                b'\r' if buf.get(end + 1) == Some(&b'\n') => break end + 2,
                b'\r' => return None,
                _ => (field, i) = (field + 1, end + 1),
            }
        };
        let (Some(off), Some(t)) = (off, t) else {
            return None;
        };
        if buf[0] == b'\n' || buf[0] == b'\r' {
            return None; // blank
        }
        let text = |(a, b, _): (usize, usize, _)| std::str::from_utf8(&buf[a..b]).unwrap_or("");
        let off = match off.2.and_then(|(w, _)| usize::try_from(w).ok()) {
            Some(v) => Ok(v),
            None => text(off)
                .parse::<usize>()
                .map_err(|_| text(off).to_string()),
        };
        let t = match t.2.and_then(|(w, k)| digits_f64(w, k)) {
            Some(v) => Ok(v),
            None => text(t).parse::<f64>().map_err(|_| text(t).to_string()),
        };
        self.input.consume(used);
        self.line_no += 1;
        Some(match (off, t) {
            (Err(s), _) => Err(self.bad(format!("offset_bytes {s:.80?} is not a byte offset"))),
            (Ok(_), Err(s)) => Err(self.bad(format!("t_arrival_s {s:.80?} is not a number"))),
            (Ok(off), Ok(t)) => Ok((off, t)),
        })
    }
}

/// Exact powers of ten (all representable in an `f64`).
const POW10: [f64; 20] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19,
];

/// The decimal w / 10^k (w < 10^19, k ≤ 19) as the `f64` `str::parse` gives (correctly rounded,
/// ties to even), or `None` when this cannot tell. w ≤ 2^53: w and 10^k are exact and the one
/// division is correctly rounded (Clinger's fast path, the one std takes). A longer w: the
/// quotient of the two roundings is a candidate f = m·2^e, checked against the exact value with
/// integers — it is the correctly rounded double when w/10^k lies strictly between its two
/// midpoints (2m ± 1)·2^(e−1), or on one with m even, i.e. when w·2^(1−e) lies so between
/// (2m ± 1)·10^k (exact in u128 for 1 ≤ 1 − e ≤ 64, f ≥ 2^−11) — else its neighbour on that
/// side is checked (twice at most; never across a power of two, where the spacing changes).
fn digits_f64(w: u64, k: usize) -> Option<f64> {
    let f = w as f64 / POW10[k];
    if w <= 1 << 53 {
        return Some(f);
    }
    let p = 10u128.pow(k as u32);
    let mut bits = f.to_bits();
    for _ in 0..3 {
        let m = (bits & ((1 << 52) - 1)) | (1 << 52);
        let shift = 1075 + 1 - ((bits >> 52) & 0x7ff) as i64;
        if !(1..=64).contains(&shift) || m == 1 << 52 {
            return None;
        }
        let x = u128::from(w) << shift;
        let (lo, hi) = (u128::from(2 * m - 1) * p, u128::from(2 * m + 1) * p);
        if (lo < x && x < hi) || ((x == lo || x == hi) && m & 1 == 0) {
            return Some(f64::from_bits(bits));
        }
        bits = if x >= hi { bits + 1 } else { bits - 1 };
    }
    None
}

/// The longest piece of a capture held in memory at once, bytes: a sidecar row (or a candump
/// line) longer than this is fed in pieces of this size with the row's stamp.
pub const MAX_PIECE_BYTES: usize = 1 << 20;

/// The bytes of a capture file read front to back, one range at a time (memory: one piece),
/// for its length as [`CaptureBytes::open`] found it.
#[derive(Debug)]
pub struct CaptureBytes {
    input: std::io::BufReader<std::fs::File>,
    pos: u64,
    len: u64,
    label: String,
}

impl CaptureBytes {
    /// Open `path` (a regular file: anything else is refused), its length taken now.
    pub fn open(path: &Path) -> Result<Self, IoError> {
        let label = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| IoError::Open(label.clone(), e))?;
        let meta = file
            .metadata()
            .map_err(|e| IoError::Open(label.clone(), e))?;
        if !meta.is_file() {
            return Err(IoError::Source(
                label,
                "is not a regular file (a capture is read to its end)".into(),
            ));
        }
        Ok(Self {
            input: std::io::BufReader::with_capacity(1 << 16, file),
            pos: 0,
            len: meta.len(),
            label,
        })
    }

    /// The capture's length, bytes.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the capture is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Bytes read so far (where the next piece starts).
    pub fn pos(&self) -> u64 {
        self.pos
    }

    /// The next piece into `buf` (replacing its content): from the current position up to
    /// `end` (clamped to the length), at most `max` bytes. Empty when nothing is left before
    /// `end`; an error when the file is shorter than its length was (changed while read).
    pub fn read_piece(&mut self, end: u64, max: usize, buf: &mut Vec<u8>) -> Result<(), IoError> {
        use std::io::{BufRead as _, Read as _};
        let end = end.min(self.len);
        let n = end.saturating_sub(self.pos).min(max.max(1) as u64) as usize;
        buf.clear();
        // Copied from the reader's buffer when it holds the piece (no zeroing first); else (the
        // buffer's end, the file's end, an error) read as before.
        let held = self.input.buffer();
        if held.len() >= n {
            buf.extend_from_slice(&held[..n]);
            self.input.consume(n);
            self.pos += n as u64;
            return Ok(());
        }
        buf.resize(n, 0);
        self.input.read_exact(buf).map_err(|e| {
            IoError::Source(
                self.label.clone(),
                format!(
                    "capture ended before its {} B at byte {} (changed while read?): {e}",
                    self.len, self.pos
                ),
            )
        })?;
        self.pos += n as u64;
        Ok(())
    }
}

/// A candump log's own receive stamps as its reads: one read per line (a line longer than
/// [`MAX_PIECE_BYTES`] is cut there), stamped with the line's `(sec.frac)` in exact
/// nanoseconds. A line without a stamp takes the previous one (0 before the first); a stamp
/// that steps back is held at the previous one and counted, as in a sidecar.
#[derive(Debug)]
pub struct CandumpReads<R> {
    input: R,
    pos: usize,
    len: usize,
    head: Vec<u8>,
    last_ns: u64,
    held_back: u64,
}

/// The first bytes of a line kept to read its stamp.
const STAMP_HEAD_BYTES: usize = 64;

impl CandumpReads<std::io::BufReader<std::fs::File>> {
    /// The candump log `path`, read for its first `file_len` bytes.
    pub fn open(path: &Path, file_len: usize) -> Result<Self, IoError> {
        let label = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|e| IoError::Open(label, e))?;
        Ok(Self::new(
            std::io::BufReader::with_capacity(1 << 16, file),
            file_len,
        ))
    }
}

impl<R: std::io::BufRead> CandumpReads<R> {
    /// The reads of the first `file_len` bytes of `input`.
    pub fn new(input: R, file_len: usize) -> Self {
        Self {
            input,
            pos: 0,
            len: file_len,
            head: Vec::with_capacity(STAMP_HEAD_BYTES),
            last_ns: 0,
            held_back: 0,
        }
    }

    /// Lines so far whose stamp stepped back and was held at the previous one.
    pub fn held_back(&self) -> u64 {
        self.held_back
    }

    /// The next read, `None` after the last.
    pub fn next_read(&mut self) -> Result<Option<Read>, IoError> {
        let start = self.pos;
        self.head.clear();
        while self.pos < self.len && self.pos - start < MAX_PIECE_BYTES {
            let buf = self.input.fill_buf()?;
            if buf.is_empty() {
                break;
            }
            let room = (self.len - self.pos).min(MAX_PIECE_BYTES - (self.pos - start));
            let buf = &buf[..buf.len().min(room)];
            let (n, done) = match buf.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (buf.len(), false),
            };
            let keep = n.min(STAMP_HEAD_BYTES.saturating_sub(self.head.len()));
            self.head.extend_from_slice(&buf[..keep]);
            self.input.consume(n);
            self.pos += n;
            if done {
                break;
            }
        }
        if self.pos == start {
            return Ok(None);
        }
        if let Some(t) = candump_stamp_ns(&self.head) {
            if t < self.last_ns {
                self.held_back += 1;
            } else {
                self.last_ns = t;
            }
        }
        Ok(Some(Read {
            t_arrival_ns: self.last_ns,
            start,
            end: self.pos,
        }))
    }
}

/// The `(sec.frac)` stamp at the start of a candump line, exact in ns (digits past the ninth
/// decimal dropped); `None` without one or at or beyond 1e10 s (the sidecars' range).
pub fn candump_stamp_ns(line: &[u8]) -> Option<u64> {
    let s = line.trim_ascii_start().strip_prefix(b"(")?;
    let end = s.iter().position(|&b| b == b')')?;
    let s = &s[..end];
    let (sec, frac) = match s.iter().position(|&b| b == b'.') {
        Some(i) => (&s[..i], &s[i + 1..]),
        None => (s, &b""[..]),
    };
    let digits = |d: &[u8]| !d.is_empty() && d.iter().all(u8::is_ascii_digit);
    if !digits(sec) || !(frac.is_empty() || digits(frac)) || sec.len() > 10 {
        return None;
    }
    let sec: u64 = std::str::from_utf8(sec).ok()?.parse().ok()?;
    if sec as f64 >= MAX_ARRIVAL_S {
        return None;
    }
    let mut ns = 0u64;
    for k in 0..9 {
        ns = ns * 10 + frac.get(k).map_or(0, |&b| u64::from(b - b'0'));
    }
    Some(sec * 1_000_000_000 + ns)
}

/// The default sidecar of a capture: `<stem>.arrivals.csv` beside it (`gps.bin` →
/// `gps.arrivals.csv`, `can.log` → `can.arrivals.csv`).
pub fn default_path(capture: &Path) -> std::path::PathBuf {
    let stem = capture
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    capture.with_file_name(format!("{stem}.arrivals.csv"))
}

#[cfg(test)]
mod tests;
