//! Validated parsers for numeric command-line flags: every value must be finite and in a
//! physical range, and clap names the flag in the error (`invalid value 'NaN' for '--duration-s'`).

/// Longest time any flag may name, s (about 116 days; also bounds outage windows).
pub const MAX_SECONDS: f64 = 1e7;

fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{e}"))?;
    if !v.is_finite() {
        return Err(format!("{v} is not a finite number"));
    }
    Ok(v)
}

/// A duration in (0, MAX_SECONDS] s.
pub fn seconds_positive(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v <= 0.0 || v > MAX_SECONDS {
        return Err(format!("must be > 0 and ≤ {MAX_SECONDS} s"));
    }
    Ok(v)
}

/// A duration or time in [0, MAX_SECONDS] s.
pub fn seconds_non_negative(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if !(0.0..=MAX_SECONDS).contains(&v) {
        return Err(format!("must be ≥ 0 and ≤ {MAX_SECONDS} s"));
    }
    Ok(v)
}

/// A signed time offset in [-3600, 3600] s (e.g. a reference lag).
pub fn seconds_offset(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v.abs() > 3600.0 {
        return Err("must be within ±3600 s".into());
    }
    Ok(v)
}

/// A Unix time (UTC) in [0, 4102444800] s (1970 to 2100).
pub fn unix_seconds(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if !(0.0..=4_102_444_800.0).contains(&v) {
        return Err("must be a Unix time in seconds, 0 (1970) to 4102444800 (2100)".into());
    }
    Ok(v)
}

/// A speed in [0, 100] m/s.
pub fn speed_mps(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if !(0.0..=100.0).contains(&v) {
        return Err("must be ≥ 0 and ≤ 100 m/s".into());
    }
    Ok(v)
}

/// An acceleration in (0, 50] m/s².
pub fn accel_mps2(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v <= 0.0 || v > 50.0 {
        return Err("must be > 0 and ≤ 50 m/s²".into());
    }
    Ok(v)
}

/// A yaw rate in (0, 10] rad/s.
pub fn yaw_rate_radps(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v <= 0.0 || v > 10.0 {
        return Err("must be > 0 and ≤ 10 rad/s".into());
    }
    Ok(v)
}

/// An odometer scale factor in [0.5, 2].
pub fn odometer_scale(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if !(0.5..=2.0).contains(&v) {
        return Err("must be between 0.5 and 2".into());
    }
    Ok(v)
}

/// A repetition count in [1, 1000].
pub fn repetitions(s: &str) -> Result<usize, String> {
    let v: usize = s.trim().parse().map_err(|e| format!("{e}"))?;
    if !(1..=1000).contains(&v) {
        return Err("must be between 1 and 1000".into());
    }
    Ok(v)
}

/// `START:DUR,...` outage windows: every number finite, START ≥ 0, DUR > 0, both bounded.
/// Returns the text unchanged (the evaluators parse it).
pub fn outage_spec(s: &str) -> Result<String, String> {
    for w in s.split(',').map(str::trim).filter(|w| !w.is_empty()) {
        let (a, b) = w
            .split_once(':')
            .ok_or_else(|| format!("window {w:?} is not START:DUR"))?;
        seconds_non_negative(a).map_err(|e| format!("start of {w:?}: {e}"))?;
        seconds_positive(b).map_err(|e| format!("duration of {w:?}: {e}"))?;
    }
    Ok(s.to_string())
}

/// `LEN:EVERY` generated outages: both finite, positive and bounded, LEN < EVERY.
pub fn outage_every_spec(s: &str) -> Result<String, String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("{s:?} is not LEN:EVERY"))?;
    let len = seconds_positive(a).map_err(|e| format!("LEN: {e}"))?;
    let every = seconds_positive(b).map_err(|e| format!("EVERY: {e}"))?;
    if len >= every {
        return Err("LEN must be shorter than EVERY".into());
    }
    Ok(s.to_string())
}

/// `--speed` of `run` and `replay --realtime`: a multiple of the recorded pace, in [0, 1000].
pub fn playback_speed(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if !(0.0..=1000.0).contains(&v) {
        return Err("must be in [0, 1000] (0 = as fast as possible)".into());
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_non_finite_and_out_of_range() {
        assert!(seconds_positive("NaN").is_err());
        assert!(seconds_positive("0").is_err());
        assert!(seconds_positive("inf").is_err());
        assert!(repetitions("0").is_err());
        assert!(odometer_scale("NaN").is_err());
        assert!(outage_spec("0:1e308").is_err());
        assert!(outage_spec("20:30,25:30").is_ok());
        assert!(outage_every_spec("30:60").is_ok());
        assert!(outage_every_spec("60:30").is_err());
    }
}
