//! Header-named CSV as the evaluation reads it (reference trajectories, solution files): columns
//! are found by their header name, blank lines are skipped, and every bad number names its line
//! and column.

/// Column names of a header line, for [`CsvLines`].
pub(crate) struct Cols(Vec<String>);

impl Cols {
    /// Index of an optional column.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.0.iter().position(|c| c == name)
    }

    /// Index of a required column; the error names it.
    pub fn need(&self, name: &str) -> Result<usize, String> {
        self.find(name)
            .ok_or_else(|| format!("lacks column `{name}`"))
    }

    /// Field `i` of a row as a number; the error names the line and the column.
    pub fn num(&self, line: usize, fields: &[String], i: usize) -> Result<f64, String> {
        fields
            .get(i)
            .and_then(|s| s.parse::<f64>().ok())
            .ok_or_else(|| format!("line {line}: bad number in column {}", self.0[i]))
    }
}

/// The same CSV read line by line from a reader (so an 8-hour reference is never one string):
/// blank and `#` lines skipped, 1-based line numbers, a line that is not UTF-8 is an error.
pub(crate) struct CsvLines<R> {
    r: R,
    line: usize,
    buf: Vec<u8>,
}

impl<R: std::io::BufRead> CsvLines<R> {
    /// Wrap a reader.
    pub fn new(r: R) -> Self {
        Self {
            r,
            line: 0,
            buf: Vec::new(),
        }
    }

    /// The next non-blank, non-comment line's trimmed fields with its line number.
    pub fn next_row(&mut self) -> Result<Option<(usize, Vec<String>)>, String> {
        loop {
            self.buf.clear();
            let n = self
                .r
                .read_until(b'\n', &mut self.buf)
                .map_err(|e| format!("line {}: {e}", self.line + 1))?;
            if n == 0 {
                return Ok(None);
            }
            self.line += 1;
            let l = std::str::from_utf8(&self.buf)
                .map_err(|_| format!("line {}: not valid UTF-8", self.line))?;
            if l.trim().is_empty() || l.trim_start().starts_with('#') {
                continue;
            }
            let f = l.split(',').map(|s| s.trim().to_string()).collect();
            return Ok(Some((self.line, f)));
        }
    }

    /// The header (the first row).
    pub fn header(&mut self) -> Result<Cols, String> {
        self.next_row()?
            .map(|(_, f)| Cols(f))
            .ok_or_else(|| "empty".to_string())
    }
}
