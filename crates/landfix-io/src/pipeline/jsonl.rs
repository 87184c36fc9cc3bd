//! The JSON Lines sample source: a file read line by line (memory stays flat whatever its
//! length) through the one line parser, [`landfix_core::SampleLineParser`]. Lines are numbered
//! from 1; a bad line is an error naming it (`strict`) or skipped and reported (the first five).
//! Warnings (skipped lines, unknown fields) go to the caller's `warn` hook.

use std::io::{BufRead, BufReader, Read as _};
use std::path::{Path, PathBuf};

use landfix_core::{Sample, SampleLine, SampleLineParser};

use super::{PipelineError, Source};

/// How many bad lines are reported one by one.
const REPORTED_BAD_LINES: u64 = 5;

/// Where warnings go (one line each, without a trailing newline).
pub type Warn = Box<dyn FnMut(&str)>;

/// A JSON Lines sample log, read as a [`Source`].
pub struct JsonlSource {
    path: PathBuf,
    reader: BufReader<std::fs::File>,
    parser: SampleLineParser,
    strict: bool,
    warn: Warn,
    progress: Option<Box<dyn FnMut(u64)>>,
    line: Vec<u8>,
    lines: u64,
    bad: u64,
    bytes: u64,
}

fn open(path: &Path) -> Result<std::fs::File, PipelineError> {
    if path.is_dir() {
        return Err(PipelineError::Input(format!(
            "reading {}: is a directory, not a file",
            path.display()
        )));
    }
    std::fs::File::open(path)
        .map_err(|e| PipelineError::Input(format!("opening {}: {e}", path.display())))
}

impl JsonlSource {
    /// Open `path` (a directory or a missing file is an error naming it).
    pub fn open(path: &Path, strict: bool, warn: Warn) -> Result<Self, PipelineError> {
        let file = open(path)?;
        Ok(Self {
            path: path.to_path_buf(),
            reader: BufReader::with_capacity(1 << 16, file),
            parser: SampleLineParser::default(),
            strict,
            warn,
            progress: None,
            line: Vec::new(),
            lines: 0,
            bad: 0,
            bytes: 0,
        })
    }

    /// Call `f(bytes read so far)` every 4096 lines.
    pub fn with_progress(mut self, f: Box<dyn FnMut(u64)>) -> Self {
        self.progress = Some(f);
        self
    }

    /// Size of the file, bytes (0 when unknown).
    pub fn len_bytes(&self) -> u64 {
        self.reader
            .get_ref()
            .metadata()
            .map(|m| m.len())
            .unwrap_or(0)
    }

    /// Lines read so far.
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// Lines that were not samples (skipped; 0 when strict).
    pub fn bad_lines(&self) -> u64 {
        self.bad
    }

    /// Every sample of the file, in file order.
    pub fn read_all(path: &Path, strict: bool, warn: Warn) -> Result<Vec<Sample>, PipelineError> {
        let mut src = Self::open(path, strict, warn)?;
        let mut out = Vec::new();
        while let Some(s) = src.next_sample()? {
            out.push(s);
        }
        Ok(out)
    }
}

/// The longest line read, bytes (a sample line is under 1 KiB): the rest of a longer one is
/// skipped and the line counted as unparsable.
const MAX_LINE_BYTES: u64 = 1 << 20;

/// Skip to the end of the current line (past its newline), bytes skipped; memory flat.
fn skip_line(r: &mut impl BufRead) -> std::io::Result<usize> {
    let mut n = 0;
    loop {
        let buf = r.fill_buf()?;
        if buf.is_empty() {
            return Ok(n);
        }
        let (k, done) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (buf.len(), false),
        };
        r.consume(k);
        n += k;
        if done {
            return Ok(n);
        }
    }
}

impl JsonlSource {
    /// The next line whole in the reader's buffer, parsed there (no copy): `None` when the
    /// buffer holds no newline (a line across its end, the last line without one, the end).
    fn next_in_buffer(&mut self) -> Result<Option<SampleLine>, PipelineError> {
        let buf = self
            .reader
            .fill_buf()
            .map_err(|e| PipelineError::Input(format!("reading {}: {e}", self.path.display())))?;
        let Some(i) = memchr::memchr(b'\n', buf) else {
            return Ok(None);
        };
        // Under the buffer's 64 KiB: never longer than MAX_LINE_BYTES.
        let n = i + 1;
        self.lines += 1;
        self.bytes += n as u64;
        if self.lines.is_multiple_of(4096)
            && let Some(p) = self.progress.as_mut()
        {
            p(self.bytes);
        }
        let (path, line_no, warn) = (&self.path, self.lines, &mut self.warn);
        let parsed = self.parser.parse(&buf[..n], |k, sensor| {
            warn(&format!(
                "warning: {}:{line_no}: unknown field `{k}` in a `{sensor}` sample, ignored (reported once)",
                path.display()
            ))
        });
        self.reader.consume(n);
        Ok(Some(parsed))
    }

    /// The next line read by copying (see [`JsonlSource::next_in_buffer`]), parsed; `None` at
    /// the end, `Some(SampleLine::Skip)` for a line too long and skipped.
    fn next_copied(&mut self) -> Result<Option<SampleLine>, PipelineError> {
        self.line.clear();
        let read_err = |e: std::io::Error| {
            PipelineError::Input(format!("reading {}: {e}", self.path.display()))
        };
        // At most MAX_LINE_BYTES of a line are held (/dev/zero, a sparse file: no newline).
        let mut n = (&mut self.reader)
            .take(MAX_LINE_BYTES)
            .read_until(b'\n', &mut self.line)
            .map_err(read_err)?;
        if n == 0 {
            return Ok(None);
        }
        let too_long = n as u64 == MAX_LINE_BYTES && self.line.last() != Some(&b'\n');
        if too_long {
            n += skip_line(&mut self.reader).map_err(read_err)?;
        }
        self.lines += 1;
        self.bytes += n as u64;
        if too_long {
            let e = format!(
                "{}:{}: line longer than 1 MiB",
                self.path.display(),
                self.lines
            );
            if self.strict {
                return Err(PipelineError::Input(e));
            }
            self.bad += 1;
            if self.bad <= REPORTED_BAD_LINES {
                (self.warn)(&format!("{e}: skipped"));
            }
            return Ok(Some(SampleLine::Skip));
        }
        if self.lines.is_multiple_of(4096)
            && let Some(p) = self.progress.as_mut()
        {
            p(self.bytes);
        }
        let (path, line_no, warn) = (&self.path, self.lines, &mut self.warn);
        Ok(Some(self.parser.parse(&self.line, |k, sensor| {
            warn(&format!(
                "warning: {}:{line_no}: unknown field `{k}` in a `{sensor}` sample, ignored (reported once)",
                path.display()
            ))
        })))
    }
}

impl Source for JsonlSource {
    fn next_sample(&mut self) -> Result<Option<Sample>, PipelineError> {
        loop {
            let parsed = match self.next_in_buffer()? {
                Some(p) => p,
                None => match self.next_copied()? {
                    Some(p) => p,
                    None => return Ok(None),
                },
            };
            let line_no = self.lines;
            match parsed {
                SampleLine::Skip => {}
                SampleLine::Sample(s) => return Ok(Some(s)),
                SampleLine::Bad(e) if self.strict => {
                    return Err(PipelineError::Input(format!(
                        "{}:{line_no}: {e}",
                        self.path.display()
                    )));
                }
                SampleLine::Bad(e) => {
                    self.bad += 1;
                    if self.bad <= REPORTED_BAD_LINES {
                        (self.warn)(&format!("{}:{line_no}: skipped: {e}", self.path.display()));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::rc::Rc;

    const LOG: &str = "# a comment\n\n{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\",\"angle_rad\":0.1,\"x\":1}\nnot json\n{\"t_meas_s\":2,\"t_arrival_s\":2,\"sensor\":\"fog\",\"angle_rad\":0.2,\"x\":2}\n";

    fn warnings() -> (Rc<RefCell<Vec<String>>>, Warn) {
        let w = Rc::new(RefCell::new(Vec::new()));
        let w2 = Rc::clone(&w);
        (
            w,
            Box::new(move |s: &str| w2.borrow_mut().push(s.to_string())),
        )
    }

    #[test]
    fn lines_are_numbered_bad_ones_skipped_or_fatal_and_unknown_fields_reported_once() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("log.jsonl");
        std::fs::write(&p, LOG).unwrap();
        let (w, warn) = warnings();
        let mut src = JsonlSource::open(&p, false, warn).unwrap();
        let mut n = 0;
        while src.next_sample().unwrap().is_some() {
            n += 1;
        }
        assert_eq!((n, src.lines(), src.bad_lines()), (2, 5, 1));
        let w = w.borrow();
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].contains("log.jsonl:3: unknown field `x`"), "{w:?}");
        assert!(w[1].contains("log.jsonl:4: skipped:"), "{w:?}");

        let (_, warn) = warnings();
        let e = JsonlSource::read_all(&p, true, warn)
            .unwrap_err()
            .to_string();
        assert!(e.contains("log.jsonl:4:"), "{e}");
        assert!(JsonlSource::open(dir.path(), false, warnings().1).is_err());
    }
}
