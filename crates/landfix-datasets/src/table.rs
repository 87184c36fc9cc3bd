//! Numeric text tables: CSV with a header line (the `derived/` files) and whitespace-separated
//! records (smartLoc). Values are parsed as f64; a malformed line is an error naming the line,
//! never a silent zero.

use crate::DatasetError;
use std::path::Path;

/// A CSV file with a header: column names and rows of numbers.
#[derive(Debug, Clone)]
pub struct CsvTable {
    /// Column names from the header line.
    pub columns: Vec<String>,
    /// Rows, each with `columns.len()` values.
    pub rows: Vec<Vec<f64>>,
}

impl CsvTable {
    /// Parse CSV text.
    pub fn parse(text: &str, what: &str) -> Result<Self, DatasetError> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header = lines
            .next()
            .ok_or_else(|| DatasetError::Format(format!("{what}: empty file")))?;
        let columns: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut rows = Vec::new();
        for (i, l) in lines.enumerate() {
            let row: Result<Vec<f64>, _> = l.split(',').map(|s| s.trim().parse::<f64>()).collect();
            let row =
                row.map_err(|e| DatasetError::Format(format!("{what}: data line {}: {e}", i + 1)))?;
            if row.len() != columns.len() {
                return Err(DatasetError::Format(format!(
                    "{what}: data line {} has {} fields, header has {}",
                    i + 1,
                    row.len(),
                    columns.len()
                )));
            }
            rows.push(row);
        }
        Ok(Self { columns, rows })
    }

    /// Read and parse a CSV file.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let text = std::fs::read_to_string(path).map_err(|e| DatasetError::io(path, e))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Index of a named column.
    pub fn col(&self, name: &str) -> Result<usize, DatasetError> {
        self.columns
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| DatasetError::Format(format!("missing column {name}")))
    }
}

/// Split a whitespace-separated record into its type tag and numbers (`odom3 0 5.85 ...`).
pub fn parse_record(line: &str) -> Option<Result<(&str, Vec<f64>), String>> {
    let mut it = line.split_whitespace();
    let tag = it.next()?;
    let nums: Result<Vec<f64>, _> = it.map(str::parse::<f64>).collect();
    Some(nums.map(|n| (tag, n)).map_err(|e| e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_parse_and_errors() {
        let t = CsvTable::parse("a,b\n1,2\n3.5,-4e1\n", "t").unwrap();
        assert_eq!(t.rows, vec![vec![1.0, 2.0], vec![3.5, -40.0]]);
        assert_eq!(t.col("b").unwrap(), 1);
        assert!(t.col("c").is_err());
        assert!(CsvTable::parse("a,b\n1,x\n", "t").is_err());
        assert!(CsvTable::parse("a,b\n1\n", "t").is_err());
        assert!(CsvTable::parse("", "t").is_err());
    }

    #[test]
    fn record_parse() {
        let (tag, n) = parse_record("odom3 0 5.85 0   ").unwrap().unwrap();
        assert_eq!(tag, "odom3");
        assert_eq!(n, vec![0.0, 5.85, 0.0]);
        assert!(parse_record("   ").is_none());
        assert!(parse_record("odom3 x").unwrap().is_err());
    }
}
