//! Header-named CSV as the evaluation reads it (reference trajectories, solution files): columns
//! are found by their header name, blank lines are skipped, and every bad number names its line
//! and column.

/// A parsed CSV text: the header's column names and the data rows with their line numbers.
pub(crate) struct Csv<'a> {
    /// Column names, trimmed.
    pub cols: Vec<&'a str>,
    /// (1-based line number, trimmed fields) of every non-blank line after the header.
    pub rows: Vec<(usize, Vec<&'a str>)>,
}

impl<'a> Csv<'a> {
    /// Split `text`; None when it has no header line.
    pub fn parse(text: &'a str) -> Option<Self> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) = lines.next()?;
        let split = |l: &'a str| l.split(',').map(str::trim).collect::<Vec<_>>();
        Some(Self {
            cols: split(header),
            rows: lines.map(|(i, l)| (i + 1, split(l))).collect(),
        })
    }

    /// Index of an optional column.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.cols.iter().position(|c| *c == name)
    }

    /// Index of a required column; the error names it.
    pub fn need(&self, name: &str) -> Result<usize, String> {
        self.find(name)
            .ok_or_else(|| format!("lacks column `{name}`"))
    }

    /// Field `i` of a row as a number; the error names the line and the column.
    pub fn num(&self, line: usize, fields: &[&str], i: usize) -> Result<f64, String> {
        fields
            .get(i)
            .and_then(|s| s.parse::<f64>().ok())
            .ok_or_else(|| format!("line {line}: bad number in column {}", self.cols[i]))
    }
}
