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
    let bad =
        |line: usize, m: String| IoError::Source(name.to_string(), format!("line {line}: {m}"));
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hl, header)) = lines.next() else {
        return Err(IoError::Source(name.into(), "empty arrival sidecar".into()));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |c: &str| {
        cols.iter()
            .position(|h| *h == c)
            .ok_or_else(|| bad(hl, format!("no `{c}` column in header {:.80?}", header)))
    };
    let (i_off, i_t) = (col("offset_bytes")?, col("t_arrival_s")?);
    let mut out = Sidecar::default();
    let mut rows: Vec<(usize, u64)> = Vec::new();
    let mut last_t: Option<u64> = None;
    for (ln, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let get = |i: usize| f.get(i).copied().unwrap_or("");
        let off: usize = get(i_off).parse().map_err(|_| {
            bad(
                ln,
                format!("offset_bytes {:.80?} is not a byte offset", get(i_off)),
            )
        })?;
        let t: f64 = get(i_t)
            .parse()
            .map_err(|_| bad(ln, format!("t_arrival_s {:.80?} is not a number", get(i_t))))?;
        if !(0.0..MAX_ARRIVAL_S).contains(&t) {
            return Err(bad(ln, format!("t_arrival_s {t} not in [0, 1e10) s")));
        }
        if off > file_len || rows.last().is_some_and(|&(o, _)| off < o) {
            return Err(bad(
                ln,
                format!(
                    "offset_bytes {off} beyond the capture ({file_len} B) or before the previous row"
                ),
            ));
        }
        let mut t_ns = (t * 1e9).round() as u64;
        if let Some(p) = last_t
            && t_ns < p
        {
            t_ns = p;
            out.held_back += 1;
        }
        last_t = Some(t_ns);
        rows.push((off, t_ns));
    }
    if rows.is_empty() && file_len > 0 {
        // Found by the `sidecar` fuzz target: the capture's bytes would be read at no time.
        return Err(IoError::Source(
            name.into(),
            format!("arrival sidecar has no rows for the capture's {file_len} B"),
        ));
    }
    for (k, &(off, t_ns)) in rows.iter().enumerate() {
        let start = if k == 0 { 0 } else { off };
        let end = rows.get(k + 1).map_or(file_len, |r| r.0);
        if end > start {
            out.reads.push(Read {
                t_arrival_ns: t_ns,
                start,
                end,
            });
        }
    }
    Ok(out)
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
mod tests {
    use super::*;

    #[test]
    fn rows_cover_the_file_and_late_rows_are_held() {
        let text = "# comment\nt_meas_s,t_arrival_s,offset_bytes,len_bytes\n0.1,0.2,3,4\n0.2,0.19,7,4\n0.3,0.4,11,2\n";
        let s = parse(text, 20, "x").unwrap();
        let spans: Vec<_> = s
            .reads
            .iter()
            .map(|r| (r.start, r.end, r.t_arrival_ns))
            .collect();
        assert_eq!(
            spans,
            vec![
                (0, 7, 200_000_000),
                (7, 11, 200_000_000),
                (11, 20, 400_000_000)
            ]
        );
        assert_eq!(s.held_back, 1);
        assert_eq!(
            default_path(Path::new("/d/kvh.bin")),
            Path::new("/d/kvh.arrivals.csv")
        );
    }

    #[test]
    fn hostile_sidecars_are_errors_naming_the_line() {
        for (text, want) in [
            ("", "empty"),
            ("a,b\n", "no `offset_bytes`"),
            ("offset_bytes,t_arrival_s\nx,1\n", "line 2"),
            ("offset_bytes,t_arrival_s\n0,nan\n", "not in"),
            ("offset_bytes,t_arrival_s\n0,-1\n", "not in"),
            ("offset_bytes,t_arrival_s\n99,1\n", "beyond"),
            ("offset_bytes,t_arrival_s\n5,1\n4,2\n", "line 3"),
            ("offset_bytes,t_arrival_s\n5\n", "line 2"),
        ] {
            let e = parse(text, 10, "s").unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
