//! The solutions file sink: CSV (one header line, one row per solution) or JSON Lines (one
//! object per solution), to standard output or a staged file ([`crate::outfile::Output`]).

use std::io::Write;
use std::path::{Path, PathBuf};

use landfix_core::{CsvRowWriter, Solution};

use super::{BatchContext, PipelineError, Sink};
use crate::outfile::Output;

/// The format of a solutions file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolutionFormat {
    /// One header line, one row per solution.
    Csv,
    /// One JSON object per solution.
    Jsonl,
}

/// Solutions to a file (or standard output), committed by [`Sink::finish`].
pub struct SolutionsWriter {
    out: Output,
    name: PathBuf,
    format: SolutionFormat,
    row: String,
    /// CSV rows: the previous row's text reused for the columns that did not change.
    csv: CsvRowWriter,
    flush: bool,
}

impl SolutionsWriter {
    /// Open `path` (standard output when `None`) and write the CSV header.
    pub fn open(path: Option<&Path>, format: SolutionFormat) -> Result<Self, PipelineError> {
        let mut w = Self {
            out: Output::open(path)?,
            name: path.map_or_else(|| "standard output".into(), Path::to_path_buf),
            format,
            row: String::with_capacity(1024),
            csv: CsvRowWriter::default(),
            flush: false,
        };
        if format == SolutionFormat::Csv {
            writeln!(w.out, "{}", Solution::CSV_HEADER).map_err(|e| w.err(e))?;
        }
        Ok(w)
    }

    fn err(&self, e: impl std::fmt::Display) -> PipelineError {
        PipelineError::Input(format!("writing {}: {e}", self.name.display()))
    }

    /// Flush after every batch of solutions (a real-time replay to standard output: each line
    /// leaves when it is made).
    pub fn flush_each_batch(mut self) -> Self {
        self.flush = true;
        self
    }

    /// Write one solution.
    pub fn write_one(&mut self, s: &Solution) -> Result<(), PipelineError> {
        self.row.clear();
        match self.format {
            SolutionFormat::Csv => self.csv.write_row(s, &mut self.row),
            SolutionFormat::Jsonl => {
                let json = serde_json::to_string(s).map_err(|e| self.err(e))?;
                self.row.push_str(&json);
            }
        }
        self.row.push('\n');
        let res = self.out.write_all(self.row.as_bytes());
        res.map_err(|e| self.err(e))
    }
}

impl Sink for SolutionsWriter {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        sols.iter().try_for_each(|s| self.write_one(s))?;
        if self.flush {
            self.out.flush().map_err(|e| self.err(e))?;
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        Ok(self.out.finish()?)
    }
}
