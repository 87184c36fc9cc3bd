//! Whitespace-separated numeric records (smartLoc). Values are parsed as f64; a malformed value
//! is an error, never a silent zero. (The CSV table of the Husky `derived/` files went with the
//! adapter's move to `test1.bag`.)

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
    fn record_parse() {
        let (tag, n) = parse_record("odom3 0 5.85 0   ").unwrap().unwrap();
        assert_eq!(tag, "odom3");
        assert_eq!(n, vec![0.0, 5.85, 0.0]);
        assert!(parse_record("   ").is_none());
        assert!(parse_record("odom3 x").unwrap().is_err());
    }
}
