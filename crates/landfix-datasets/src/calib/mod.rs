//! Calibration procedures of the paper, each producing a TOML snippet for the config.
//!
//! - [`fog_drift`]: static FOG recording → drift per segment and the mean (paper §3.2, Table 1),
//!   for `[fog] static_drift_degps`.
//! - [`odometer`]: odometer speed against a reference speed on straight segments → separate scale
//!   coefficients while accelerating and decelerating, with 1σ (paper §3.4), for `[odometer]`.
//! - [`speed_noise`]: speed/acceleration measurement covariance per speed interval (paper eq. 7),
//!   checked positive definite, for `[speed] r_low/r_normal/r_high`.
//!
//! Inputs are plain time series so that any source works (a sample log, a dataset adapter, a
//! simulator); every series is `(t_s, value)` on one time axis.

pub mod fog_drift;
pub mod odometer;
pub mod speed_noise;

/// A time series `(t_s, value)`, sorted by time.
pub type Series = Vec<(f64, f64)>;

/// Linear interpolation of a sorted series at `t_s` (None outside it or across a gap > `max_gap_s`).
pub fn interp(s: &[(f64, f64)], t_s: f64, max_gap_s: f64) -> Option<f64> {
    if s.is_empty() || t_s < s[0].0 || t_s > s[s.len() - 1].0 {
        return None;
    }
    let i = s.partition_point(|p| p.0 <= t_s);
    if i == 0 {
        return Some(s[0].1);
    }
    if i >= s.len() {
        return Some(s[s.len() - 1].1);
    }
    let (a, b) = (s[i - 1], s[i]);
    if b.0 - a.0 > max_gap_s {
        return None;
    }
    let w = if b.0 > a.0 {
        (t_s - a.0) / (b.0 - a.0)
    } else {
        0.0
    };
    Some(a.1 + w * (b.1 - a.1))
}

/// Mean of a series' values over `[t0, t1]` (None when empty): used to average a fast, noisy
/// signal (CAN speed at ~90 Hz, IMU at 100 Hz) onto slower calibration epochs.
pub fn mean_over(s: &[(f64, f64)], t0_s: f64, t1_s: f64) -> Option<f64> {
    let lo = s.partition_point(|p| p.0 < t0_s);
    let hi = s.partition_point(|p| p.0 <= t1_s);
    (hi > lo).then(|| s[lo..hi].iter().map(|p| p.1).sum::<f64>() / (hi - lo) as f64)
}

/// Ordinary least-squares line `y = a + b·t`: returns (a, b, σ_b) or None with < 3 points.
pub fn fit_line(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let stt: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    if stt <= 0.0 {
        return None;
    }
    let sty: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    let b = sty / stt;
    let a = my - b * mt;
    let ssr: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
    let sb = (ssr / (nf - 2.0) / stt).sqrt();
    Some((a, b, sb))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helpers() {
        let s = vec![(0.0, 0.0), (1.0, 2.0), (3.0, 6.0)];
        assert_eq!(interp(&s, 0.5, 5.0), Some(1.0));
        assert_eq!(interp(&s, 2.0, 1.5), None);
        assert_eq!(mean_over(&s, 0.0, 1.0), Some(1.0));
        let (a, b, sb) = fit_line(&s).unwrap();
        assert!((a - 0.0).abs() < 1e-12 && (b - 2.0).abs() < 1e-12 && sb < 1e-9);
    }
}
