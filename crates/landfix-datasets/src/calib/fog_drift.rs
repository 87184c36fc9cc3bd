//! FOG static drift (paper §3.2, Table 1).
//!
//! The vehicle stands still on level ground with the engine and generator running (vibration is
//! part of the error being measured). The FOG's integrated angle then grows about linearly; the
//! slope of a straight-line fit over each recording segment is that segment's drift in deg/s, and
//! the mean over segments is the compensation the heading filter subtracts
//! (`[fog] static_drift_degps`). The spread over segments tells how repeatable the drift is.
//!
//! Segments are split at time gaps (separate recordings concatenated) and, optionally, into
//! fixed-length pieces. Angles are unwrapped first because the FOG output may wrap.

use super::fit_line;
use crate::DatasetError;
use landfix_core::geodesy::wrap_pi;

/// One segment's result.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SegmentDrift {
    /// Segment start, s.
    pub t0_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Drift, deg/s (counter-clockwise positive, like the FOG angle).
    pub drift_degps: f64,
    /// 1σ of the slope from the fit residuals, deg/s.
    pub sigma_degps: f64,
}

/// The calibration result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FogDrift {
    /// Per-segment drifts (Table 1's rows).
    pub segments: Vec<SegmentDrift>,
    /// Mean drift, deg/s.
    pub mean_degps: f64,
    /// Standard deviation over segments, deg/s (NaN for one segment).
    pub spread_degps: f64,
}

impl FogDrift {
    /// TOML snippet for the config.
    pub fn to_toml(&self) -> String {
        let mut s = String::from("# landfix calibrate fog-drift (paper §3.2, Table 1)\n");
        for (i, g) in self.segments.iter().enumerate() {
            s += &format!(
                "# segment {}: t0 {:.1} s, {:.1} s long, drift {:.6} deg/s (±{:.1e})\n",
                i + 1,
                g.t0_s,
                g.duration_s,
                g.drift_degps,
                g.sigma_degps
            );
        }
        let spread = if self.spread_degps.is_finite() {
            format!("{:.6} deg/s", self.spread_degps)
        } else {
            "n/a (one segment)".to_string()
        };
        s += &format!(
            "# spread over segments: {spread}\n[fog]\nstatic_drift_degps = {:.6}\n",
            self.mean_degps
        );
        s
    }
}

/// Estimate the drift from `(t_s, angle_rad)` samples of a static recording.
/// `gap_s`: a time gap longer than this starts a new segment; `segment_s`: optional fixed length.
pub fn estimate(
    samples: &[(f64, f64)],
    gap_s: f64,
    segment_s: Option<f64>,
) -> Result<FogDrift, DatasetError> {
    let mut segs: Vec<(f64, Vec<(f64, f64)>)> = Vec::new();
    let mut prev: Option<(f64, f64)> = None;
    let mut unwrapped = 0.0;
    let mut seg_start = f64::NAN;
    for &(t, a) in samples {
        if !(t.is_finite() && a.is_finite()) {
            continue;
        }
        let new_seg = match prev {
            None => true,
            Some((pt, _)) => t - pt > gap_s || segment_s.is_some_and(|l| t - seg_start >= l),
        };
        if new_seg {
            segs.push((t, Vec::new()));
            unwrapped = a;
            seg_start = t;
        } else if let Some((_, pa)) = prev {
            unwrapped += wrap_pi(a - pa);
        }
        if let Some((_, s)) = segs.last_mut() {
            s.push((t - seg_start, unwrapped));
        }
        prev = Some((t, a));
    }
    let mut out = Vec::new();
    for (t0, s) in &segs {
        let Some((_, b, sb)) = fit_line(s) else {
            continue;
        };
        let dur = s.last().map(|p| p.0).unwrap_or(0.0);
        if dur <= 0.0 {
            continue;
        }
        out.push(SegmentDrift {
            t0_s: *t0,
            duration_s: dur,
            drift_degps: b.to_degrees(),
            sigma_degps: sb.to_degrees(),
        });
    }
    if out.is_empty() {
        return Err(DatasetError::Insufficient(
            "fog-drift: no segment with at least 3 samples".into(),
        ));
    }
    let n = out.len() as f64;
    let mean = out.iter().map(|s| s.drift_degps).sum::<f64>() / n;
    let spread = if out.len() > 1 {
        (out.iter()
            .map(|s| (s.drift_degps - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0))
            .sqrt()
    } else {
        f64::NAN
    };
    Ok(FogDrift {
        segments: out,
        mean_degps: mean,
        spread_degps: spread,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn recovers_table1_drifts() {
        // Six static recordings with the paper's Table 1 drifts, 600 s each at 10 Hz, separated by
        // gaps, angle white noise 1e-4 rad plus angle random walk q = 2e-5 rad/√s (a KVH
        // DSP-3000 class FOG: 0.0667 °/√h), output wrapped.
        let truth: [f64; 6] = [-0.0053, -0.0051, -0.0049, -0.0050, -0.0047, -0.0048];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let white = Normal::new(0.0, 1e-4).unwrap();
        let arw = Normal::new(0.0, 2e-5 * 0.1f64.sqrt()).unwrap();
        let mut samples = Vec::new();
        for (k, d) in truth.iter().enumerate() {
            let t0 = k as f64 * 1000.0;
            let mut walk = 0.0;
            let start_angle = 3.0; // near +π so the drift wraps through −π
            for i in 0..6000 {
                let t = i as f64 * 0.1;
                walk += arw.sample(&mut rng);
                let a = start_angle + d.to_radians() * t + walk + white.sample(&mut rng);
                samples.push((t0 + t, wrap_pi(a)));
            }
        }
        let r = estimate(&samples, 5.0, None).unwrap();
        assert_eq!(r.segments.len(), 6);
        // The least-squares slope of a random walk over T has σ = q·√(6/(5T)) = 2e-5·√(1.2/600)
        // = 8.9e-7 rad/s = 5.1e-5 deg/s (white noise adds < 1e-7). Bound per segment 4σ = 2e-4,
        // on the mean of six 4σ/√6 ≈ 1e-4 deg/s.
        for (s, d) in r.segments.iter().zip(truth) {
            assert!((s.drift_degps - d).abs() < 2e-4, "{} vs {d}", s.drift_degps);
        }
        let mean_truth = truth.iter().sum::<f64>() / 6.0;
        assert!((r.mean_degps - mean_truth).abs() < 1e-4, "{}", r.mean_degps);
        assert!(r.to_toml().contains("static_drift_degps = -0.00"));
    }

    #[test]
    fn empty_input_is_an_error() {
        assert!(estimate(&[], 5.0, None).is_err());
    }
}
