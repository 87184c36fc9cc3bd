//! Reference trajectories: time-stamped ECEF positions on the dataset's sample time axis.
//!
//! ECEF is the neutral frame here: comma2k19's `global_pose` and smartLoc's GT are ECEF already,
//! GPS fixes convert exactly, and any consumer can project into its own ENU datum. Comparison
//! against an estimate goes through `lat/lon/height` → ECEF, so it never depends on the engine's
//! datum choice.

use landfix_core::geodesy::{Datum, ecef_to_geodetic, geodetic_to_ecef};

/// One reference epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefPoint {
    /// Epoch on the dataset's time axis, s.
    pub t_s: f64,
    /// Position, ECEF, m.
    pub ecef_m: [f64; 3],
    /// Velocity, ECEF, m/s, when the reference has it.
    pub vel_ecef_mps: Option<[f64; 3]>,
}

impl RefPoint {
    /// A position-only point.
    pub fn new(t_s: f64, ecef_m: [f64; 3]) -> Self {
        Self {
            t_s,
            ecef_m,
            vel_ecef_mps: None,
        }
    }
}

/// A reference trajectory sorted by time.
#[derive(Debug, Clone, Default)]
pub struct ReferenceTrack {
    /// What it is (e.g. "global_pose camera position (ECEF)").
    pub description: String,
    /// Epochs, sorted by `t_s`.
    pub points: Vec<RefPoint>,
}

impl ReferenceTrack {
    /// Build from points (sorted here).
    pub fn new(description: impl Into<String>, mut points: Vec<RefPoint>) -> Self {
        points.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        Self {
            description: description.into(),
            points,
        }
    }

    /// Build from geodetic points `(t_s, lat_deg, lon_deg, height_m)`.
    pub fn from_geodetic(
        description: impl Into<String>,
        pts: impl IntoIterator<Item = (f64, f64, f64, f64)>,
    ) -> Self {
        Self::new(
            description,
            pts.into_iter()
                .map(|(t_s, la, lo, h)| RefPoint::new(t_s, geodetic_to_ecef(la, lo, h)))
                .collect(),
        )
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Linear interpolation in ECEF at `t_s`; `None` outside the track or across a gap longer
    /// than `max_gap_s` (interpolating over a long gap would invent a path).
    pub fn interpolate(&self, t_s: f64, max_gap_s: f64) -> Option<[f64; 3]> {
        let p = &self.points;
        if p.is_empty() || t_s < p[0].t_s || t_s > p[p.len() - 1].t_s {
            return None;
        }
        let i = p.partition_point(|q| q.t_s <= t_s);
        if i == 0 {
            return Some(p[0].ecef_m);
        }
        if i >= p.len() {
            return Some(p[p.len() - 1].ecef_m);
        }
        let (a, b) = (p[i - 1], p[i]);
        let dt = b.t_s - a.t_s;
        if dt > max_gap_s {
            return None;
        }
        let w = if dt > 0.0 { (t_s - a.t_s) / dt } else { 0.0 };
        Some(std::array::from_fn(|k| {
            a.ecef_m[k] + w * (b.ecef_m[k] - a.ecef_m[k])
        }))
    }

    /// The point nearest in time to `t_s` (libRSF's smartLoc metric: no interpolation).
    pub fn nearest(&self, t_s: f64) -> Option<RefPoint> {
        let p = &self.points;
        if p.is_empty() {
            return None;
        }
        let i = p.partition_point(|q| q.t_s < t_s);
        let cand = [i.checked_sub(1), (i < p.len()).then_some(i)];
        cand.into_iter()
            .flatten()
            .min_by(|&a, &b| (p[a].t_s - t_s).abs().total_cmp(&(p[b].t_s - t_s).abs()))
            .map(|k| p[k])
    }

    /// Geodetic `(lat_deg, lon_deg, height_m)` of every point, with its time.
    pub fn geodetic(&self) -> Vec<(f64, f64, f64, f64)> {
        self.points
            .iter()
            .map(|p| {
                let (la, lo, h) = ecef_to_geodetic(p.ecef_m);
                (p.t_s, la, lo, h)
            })
            .collect()
    }

    /// A datum at the first point (convenient local frame for plots and metrics).
    pub fn first_datum(&self) -> Option<Datum> {
        let p = self.points.first()?;
        let (la, lo, h) = ecef_to_geodetic(p.ecef_m);
        Some(Datum::new(la, lo, h))
    }

    /// Horizontal path length, m (sum of ENU steps about the first point).
    pub fn path_length_m(&self) -> f64 {
        let Some(d) = self.first_datum() else {
            return 0.0;
        };
        let enu: Vec<[f64; 3]> = self
            .points
            .iter()
            .map(|p| d.ecef_to_enu(p.ecef_m))
            .collect();
        enu.windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }

    /// The same track with every time shifted by `dt_s` (`t + dt_s`); used only in the
    /// evaluation to apply an estimated constant reference time offset.
    pub fn shifted(&self, dt_s: f64) -> Self {
        Self {
            description: format!("{} (time shifted {dt_s:+.3} s)", self.description),
            points: self
                .points
                .iter()
                .map(|p| RefPoint {
                    t_s: p.t_s + dt_s,
                    ..*p
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track() -> ReferenceTrack {
        ReferenceTrack::new(
            "t",
            vec![
                RefPoint::new(1.0, [10.0, 0.0, 0.0]),
                RefPoint::new(0.0, [0.0, 0.0, 0.0]),
                RefPoint::new(5.0, [50.0, 0.0, 0.0]),
            ],
        )
    }

    #[test]
    fn interpolation_and_nearest() {
        let t = track();
        assert_eq!(t.interpolate(0.5, 2.0), Some([5.0, 0.0, 0.0]));
        assert_eq!(t.interpolate(-0.1, 2.0), None);
        assert_eq!(t.interpolate(3.0, 2.0), None, "gap of 4 s > 2 s");
        assert_eq!(t.interpolate(3.0, 10.0), Some([30.0, 0.0, 0.0]));
        assert_eq!(t.nearest(0.6).unwrap().t_s, 1.0);
        assert_eq!(t.nearest(0.4).unwrap().t_s, 0.0);
        assert_eq!(t.nearest(100.0).unwrap().t_s, 5.0);
        assert_eq!(t.shifted(0.5).points[0].t_s, 0.5);
    }
}

/// Position error statistics against a reference, the libRSF way: for every estimate, the
/// distance to the **nearest-in-time** reference sample in ECEF (height included, no alignment,
/// no interpolation). Horizontal figures use the ENU frame of the reference's first point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct NearestErrorStats {
    /// Number of estimates scored.
    pub n: usize,
    /// 3-D RMSE, m.
    pub rmse_3d_m: f64,
    /// Horizontal RMSE, m.
    pub rmse_h_m: f64,
    /// 95th percentile of the horizontal error, m.
    pub p95_h_m: f64,
    /// 95th percentile of the 3-D error, m.
    pub p95_3d_m: f64,
    /// Mean up error (estimate − reference), m.
    pub mean_up_m: f64,
}

/// Score `(t_s, ecef_m)` estimates with [`NearestErrorStats`]. `None` when nothing to score.
pub fn nearest_error_stats(
    est: &[(f64, [f64; 3])],
    reference: &ReferenceTrack,
) -> Option<NearestErrorStats> {
    let d = reference.first_datum()?;
    let mut e3 = Vec::with_capacity(est.len());
    let mut eh = Vec::with_capacity(est.len());
    let mut up = 0.0;
    for (t, p) in est {
        let Some(g) = reference.nearest(*t) else {
            continue;
        };
        let a = d.ecef_to_enu(*p);
        let b = d.ecef_to_enu(g.ecef_m);
        let e = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        e3.push((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt());
        eh.push(e[0].hypot(e[1]));
        up += e[2];
    }
    if e3.is_empty() {
        return None;
    }
    let n = e3.len();
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let p95 = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let k = ((0.95 * (s.len() - 1) as f64).round() as usize).min(s.len() - 1);
        s[k]
    };
    Some(NearestErrorStats {
        n,
        rmse_3d_m: rms(&e3),
        rmse_h_m: rms(&eh),
        p95_h_m: p95(&eh),
        p95_3d_m: p95(&e3),
        mean_up_m: up / n as f64,
    })
}

/// Estimate a constant time offset δ of a reference track against position fixes: the δ that
/// minimises the mean squared horizontal distance between each fix at `t` and the reference at
/// `t + δ` (grid search, `step_s` resolution within ±`max_s`). A positive δ means the reference's
/// time stamps are late (a position is stamped δ after it was true). Used **only in evaluation**.
pub fn estimate_time_offset(
    fixes: &[(f64, [f64; 3])],
    reference: &ReferenceTrack,
    max_s: f64,
    step_s: f64,
) -> Option<(f64, f64)> {
    let d = reference.first_datum()?;
    let steps = (max_s / step_s).round() as i64;
    let mut best: Option<(f64, f64)> = None;
    for i in -steps..=steps {
        let dt = i as f64 * step_s;
        let (mut ss, mut n) = (0.0, 0usize);
        for (t, p) in fixes {
            if let Some(r) = reference.interpolate(t + dt, 1.0) {
                let a = d.ecef_to_enu(*p);
                let b = d.ecef_to_enu(r);
                ss += (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
                n += 1;
            }
        }
        if n > 0 {
            let rms = (ss / n as f64).sqrt();
            if best.is_none_or(|b| rms < b.1) {
                best = Some((dt, rms));
            }
        }
    }
    best
}
