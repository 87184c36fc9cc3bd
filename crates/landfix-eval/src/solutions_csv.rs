//! Reading solutions written as CSV by `landfix replay` (header [`Solution::CSV_HEADER`]), so
//! that any run — also one produced elsewhere — can be evaluated by `landfix eval --solutions`.
//!
//! Columns are found by header name; the ones the metrics need are `t_s`, `lat_deg`, `lon_deg`,
//! `height_m`, `speed_mps`, `yaw_rad`, `sigma_east_m`, `sigma_north_m`, `status`; `cov_en_m2` and
//! every other column are optional.

use landfix_core::{Solution, Status};

use crate::EvalError;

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
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| EvalError::Solutions("empty file".into()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |n: &str| cols.iter().position(|c| *c == n);
    let need = |n: &str| find(n).ok_or_else(|| EvalError::Solutions(format!("no column `{n}`")));
    let idx = [
        need("t_s")?,
        need("lat_deg")?,
        need("lon_deg")?,
        need("height_m")?,
        need("speed_mps")?,
        need("yaw_rad")?,
        need("sigma_east_m")?,
        need("sigma_north_m")?,
    ];
    let i_status = need("status")?;
    let i_cov = find("cov_en_m2");
    let mut out = Vec::new();
    for (ln, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| -> Result<f64, EvalError> {
            f.get(i)
                .and_then(|s| s.parse::<f64>().ok())
                .ok_or_else(|| EvalError::Solutions(format!("line {}: bad `{}`", ln + 1, cols[i])))
        };
        let v: Vec<f64> = idx.iter().map(|&i| num(i)).collect::<Result<_, _>>()?;
        let st = f
            .get(i_status)
            .and_then(|s| status(s))
            .ok_or_else(|| EvalError::Solutions(format!("line {}: bad status", ln + 1)))?;
        out.push(Solution {
            t_s: v[0],
            lat_deg: v[1],
            lon_deg: v[2],
            height_m: v[3],
            speed_mps: v[4],
            yaw_rad: v[5],
            sigma_east_m: v[6],
            sigma_north_m: v[7],
            cov_en_m2: match i_cov {
                Some(i) => num(i)?,
                None => 0.0,
            },
            status: st,
            ..Default::default()
        });
    }
    Ok(out)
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
