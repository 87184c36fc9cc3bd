//! Reading solutions written as CSV by `landfix replay` (header [`Solution::CSV_HEADER`]), so
//! that any run — also one produced elsewhere — can be evaluated by `landfix eval --solutions`.
//!
//! Columns are found by header name; the ones the metrics need are `t_s`, `lat_deg`, `lon_deg`,
//! `height_m`, `speed_mps`, `yaw_rad`, `sigma_east_m`, `sigma_north_m`, `status`; `cov_en_m2` and
//! every other column are optional.

use landfix_core::{Solution, Status};

use crate::EvalError;
use crate::csv_header::{Cols, CsvLines};

fn status(s: &str) -> Option<Status> {
    Some(match s {
        "gps_aided" | "0" => Status::GpsAided,
        "dead_reckoning" | "1" => Status::DeadReckoning,
        "degraded" | "2" => Status::Degraded,
        "invalid" | "3" => Status::Invalid,
        _ => return None,
    })
}

/// Parse solutions from CSV text.
pub fn parse_solutions_csv(text: &str) -> Result<Vec<Solution>, EvalError> {
    let mut r = SolutionsCsv::new(text.as_bytes())?;
    let mut out = Vec::new();
    while let Some(s) = r.next_solution()? {
        out.push(s);
    }
    Ok(out)
}

/// Solutions read one line at a time (`landfix eval --solutions` on an 8-hour file).
pub struct SolutionsCsv<R> {
    lines: CsvLines<R>,
    cols: Cols,
    idx: [usize; 8],
    i_status: usize,
    i_cov: Option<usize>,
}

impl<R: std::io::BufRead> SolutionsCsv<R> {
    /// Read the header; the error names a missing column.
    pub fn new(r: R) -> Result<Self, EvalError> {
        let err = EvalError::Solutions;
        let mut lines = CsvLines::new(r);
        let cols = lines
            .header()
            .map_err(|e| err(if e == "empty" { "empty file".into() } else { e }))?;
        let mut idx = [0; 8];
        for (i, name) in idx.iter_mut().zip([
            "t_s",
            "lat_deg",
            "lon_deg",
            "height_m",
            "speed_mps",
            "yaw_rad",
            "sigma_east_m",
            "sigma_north_m",
        ]) {
            *i = cols.need(name).map_err(err)?;
        }
        let i_status = cols.need("status").map_err(err)?;
        let i_cov = cols.find("cov_en_m2");
        Ok(Self {
            lines,
            cols,
            idx,
            i_status,
            i_cov,
        })
    }

    /// The next solution, `None` at the end of the file.
    pub fn next_solution(&mut self) -> Result<Option<Solution>, EvalError> {
        let err = EvalError::Solutions;
        let Some((line, f)) = self.lines.next_row().map_err(err)? else {
            return Ok(None);
        };
        let num = |i: usize| self.cols.num(line, &f, i).map_err(err);
        let mut v = [0.0; 8];
        for (x, &i) in v.iter_mut().zip(&self.idx) {
            *x = num(i)?;
        }
        let st = f
            .get(self.i_status)
            .and_then(|s| status(s))
            .ok_or_else(|| err(format!("line {line}: bad status")))?;
        Ok(Some(Solution {
            t_s: v[0],
            lat_deg: v[1],
            lon_deg: v[2],
            height_m: v[3],
            speed_mps: v[4],
            yaw_rad: v[5],
            sigma_east_m: v[6],
            sigma_north_m: v[7],
            cov_en_m2: match self.i_cov {
                Some(i) => num(i)?,
                None => 0.0,
            },
            status: st,
            ..Default::default()
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_the_core_csv() {
        let s = Solution {
            t_s: 1.25,
            lat_deg: 52.5,
            lon_deg: 13.4,
            height_m: 40.0,
            speed_mps: 3.5,
            yaw_rad: -0.5,
            sigma_east_m: 0.3,
            sigma_north_m: 0.4,
            cov_en_m2: 0.01,
            status: Status::DeadReckoning,
            ..Default::default()
        };
        let mut text = String::from(Solution::CSV_HEADER);
        text.push('\n');
        s.write_csv_row(&mut text);
        text.push('\n');
        let back = parse_solutions_csv(&text).unwrap();
        assert_eq!(back.len(), 1);
        let b = back[0];
        assert_eq!(
            (b.t_s, b.lat_deg, b.lon_deg, b.yaw_rad, b.cov_en_m2),
            (1.25, 52.5, 13.4, -0.5, 0.01)
        );
        assert_eq!(b.status, Status::DeadReckoning);
        assert!(parse_solutions_csv("t_s,lat_deg\n1,2\n").is_err());
        let bad = text.replace("dead_reckoning", "flying");
        assert!(parse_solutions_csv(&bad).is_err());
    }
}
