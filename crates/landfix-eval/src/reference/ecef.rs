//! References given in ECEF (the datasets' tracks) and the metrics that work in ECEF.
//!
//! ECEF is the neutral frame of the recordings: comma2k19's `global_pose` and smartLoc's GT are
//! ECEF already, GPS fixes convert exactly, and any consumer can project into its own ENU datum.
//! A reference built by [`Reference::from_ecef_track`] keeps every ECEF point exactly as given
//! (and its ECEF velocity, when known); the ECEF metrics here — nearest in time (libRSF's smartLoc
//! metric), linear interpolation in ECEF, the reference time-offset search — read those bits
//! directly and never go through geodetic. The geodetic columns are derived once from them
//! (`ecef_to_geodetic`; yaw and speed from the velocity), so the evaluation's ENU metrics see the
//! same numbers as when a dataset track was converted point by point.
//!
//! **Invariants of a dataset track.** Unlike a reference built from geodetic points (at least two,
//! strictly increasing times), a track from [`Reference::from_ecef_track`] is what the dataset
//! adapters always produced: its points sorted by time here (stable), possibly **empty**, possibly
//! with **repeated times**. The ECEF metrics and [`Reference::geodetic`] accept any track; the
//! interpolating evaluation ([`Reference::at`], the distances, [`Reference::time_span_s`]) needs
//! the strict form, which [`Reference::strict`] gives (points not later than their predecessor
//! dropped, at least two required).

use super::{Reference, ReferenceBuilder, ReferencePoint};
use crate::EvalError;
use landfix_core::geodesy::{Datum, ecef_to_geodetic, geodetic_to_ecef};

/// One reference epoch in ECEF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcefPoint {
    /// Epoch on the dataset's time axis, s.
    pub t_s: f64,
    /// Position, ECEF, m.
    pub ecef_m: [f64; 3],
    /// Velocity, ECEF, m/s, when the reference has it.
    pub vel_ecef_mps: Option<[f64; 3]>,
}

impl EcefPoint {
    /// A position-only point.
    pub fn new(t_s: f64, ecef_m: [f64; 3]) -> Self {
        Self {
            t_s,
            ecef_m,
            vel_ecef_mps: None,
        }
    }

    /// The geodetic point (yaw/speed from the ECEF velocity if known).
    fn geodetic(&self) -> ReferencePoint {
        let (lat, lon, h) = ecef_to_geodetic(self.ecef_m);
        let (yaw, speed) = match self.vel_ecef_mps {
            Some(v) => {
                let e = Datum::new(lat, lon, h).rotate_ecef_to_enu(v);
                let sp = e[0].hypot(e[1]);
                ((sp > 0.5).then(|| e[1].atan2(e[0])), Some(sp))
            }
            None => (None, None),
        };
        ReferencePoint {
            t_s: self.t_s,
            lat_deg: lat,
            lon_deg: lon,
            height_m: h,
            yaw_rad: yaw,
            speed_mps: speed,
        }
    }
}

impl Reference {
    /// A dataset track from ECEF points (sorted here by time, stable; may be empty or repeat a
    /// time: see the module docs). The ECEF points are kept exactly.
    pub fn from_ecef_track(description: impl Into<String>, mut points: Vec<EcefPoint>) -> Self {
        points.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let mut b = ReferenceBuilder::default();
        for p in &points {
            b.append(p.geodetic());
            b.r.ecef_m.push(p.ecef_m);
            b.r.vel_ecef_mps.push(p.vel_ecef_mps);
        }
        let mut r = b.finish_unchecked();
        r.description = description.into();
        r
    }

    /// A dataset track from geodetic points `(t_s, lat_deg, lon_deg, height_m)`: each converted
    /// to ECEF (`geodetic_to_ecef`), then as [`Reference::from_ecef_track`] (so the geodetic
    /// columns are those of the ECEF points).
    pub fn from_geodetic_track(
        description: impl Into<String>,
        pts: impl IntoIterator<Item = (f64, f64, f64, f64)>,
    ) -> Self {
        Self::from_ecef_track(
            description,
            pts.into_iter()
                .map(|(t_s, la, lo, h)| EcefPoint::new(t_s, geodetic_to_ecef(la, lo, h)))
                .collect(),
        )
    }

    /// The strict form for the evaluation: points not later than their predecessor dropped, all
    /// numbers finite, at least two points; `max_gap_s` as [`Reference::with_max_gap_s`].
    pub fn strict(&self, max_gap_s: f64) -> Result<Reference, EvalError> {
        let mut b = ReferenceBuilder::default();
        let mut last_t = f64::NEG_INFINITY;
        for i in 0..self.len() {
            if self.t_s[i] <= last_t {
                continue;
            }
            last_t = self.t_s[i];
            if self.has_ecef() {
                let p = self.ecef_point(i);
                b.push(p.geodetic())?;
                b.r.ecef_m.push(p.ecef_m);
                b.r.vel_ecef_mps.push(p.vel_ecef_mps);
            } else {
                b.push(self.point(i))?;
            }
        }
        let mut r = b.finish()?;
        r.description = self.description.clone();
        Ok(r.with_max_gap_s(max_gap_s))
    }

    /// What it is (empty when not said).
    pub fn description(&self) -> &str {
        &self.description
    }

    fn has_ecef(&self) -> bool {
        !self.t_s.is_empty() && self.ecef_m.len() == self.t_s.len()
    }

    /// ECEF position of point `i`, m (as given, or from the geodetic columns).
    fn ecef_at(&self, i: usize) -> [f64; 3] {
        if self.has_ecef() {
            self.ecef_m[i]
        } else {
            geodetic_to_ecef(self.lat_deg[i], self.lon_deg[i], self.height_m[i])
        }
    }

    /// Point `i` in ECEF (velocity only when given in ECEF).
    pub fn ecef_point(&self, i: usize) -> EcefPoint {
        EcefPoint {
            t_s: self.t_s[i],
            ecef_m: self.ecef_at(i),
            vel_ecef_mps: if self.has_ecef() {
                self.vel_ecef_mps[i]
            } else {
                None
            },
        }
    }

    /// The points in ECEF (a copy: the reference stores them column by column).
    pub fn ecef_points(&self) -> Vec<EcefPoint> {
        (0..self.len()).map(|i| self.ecef_point(i)).collect()
    }

    /// Linear interpolation in ECEF at `t_s`; `None` outside the track or across a gap longer
    /// than `max_gap_s` (interpolating over a long gap would invent a path).
    pub fn interpolate_ecef(&self, t_s: f64, max_gap_s: f64) -> Option<[f64; 3]> {
        let p = &self.t_s;
        if p.is_empty() || t_s < p[0] || t_s > p[p.len() - 1] {
            return None;
        }
        let i = p.partition_point(|&q| q <= t_s);
        if i == 0 {
            return Some(self.ecef_at(0));
        }
        if i >= p.len() {
            return Some(self.ecef_at(p.len() - 1));
        }
        let (a, b) = (self.ecef_point(i - 1), self.ecef_point(i));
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
    pub fn nearest(&self, t_s: f64) -> Option<EcefPoint> {
        let p = &self.t_s;
        if p.is_empty() {
            return None;
        }
        let i = p.partition_point(|&q| q < t_s);
        let cand = [i.checked_sub(1), (i < p.len()).then_some(i)];
        cand.into_iter()
            .flatten()
            .min_by(|&a, &b| (p[a] - t_s).abs().total_cmp(&(p[b] - t_s).abs()))
            .map(|k| self.ecef_point(k))
    }

    /// Geodetic `(t_s, lat_deg, lon_deg, height_m)` of every point.
    pub fn geodetic(&self) -> Vec<(f64, f64, f64, f64)> {
        (0..self.len())
            .map(|i| {
                (
                    self.t_s[i],
                    self.lat_deg[i],
                    self.lon_deg[i],
                    self.height_m[i],
                )
            })
            .collect()
    }

    /// A datum at the first point (convenient local frame for plots and metrics); `None` when
    /// there are no points.
    pub fn first_datum(&self) -> Option<Datum> {
        (!self.is_empty()).then_some(self.datum)
    }

    /// Horizontal path length, m (sum of ENU steps about the first point, from the ECEF points).
    pub fn path_length_m(&self) -> f64 {
        let Some(d) = self.first_datum() else {
            return 0.0;
        };
        let enu: Vec<[f64; 3]> = (0..self.len())
            .map(|i| d.ecef_to_enu(self.ecef_at(i)))
            .collect();
        enu.windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }

    /// The same reference with every time shifted by `dt_s` (`t + dt_s`); used only in the
    /// evaluation to apply an estimated constant reference time offset.
    pub fn shifted(&self, dt_s: f64) -> Self {
        let mut r = self.clone();
        r.description = format!("{} (time shifted {dt_s:+.3} s)", self.description);
        for t in &mut r.t_s {
            *t += dt_s;
        }
        r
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
    reference: &Reference,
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
    reference: &Reference,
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
            if let Some(r) = reference.interpolate_ecef(t + dt, 1.0) {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn track() -> Reference {
        Reference::from_ecef_track(
            "t",
            vec![
                EcefPoint::new(1.0, [10.0, 0.0, 0.0]),
                EcefPoint::new(0.0, [0.0, 0.0, 0.0]),
                EcefPoint::new(5.0, [50.0, 0.0, 0.0]),
            ],
        )
    }

    #[test]
    fn interpolation_and_nearest() {
        let t = track();
        assert_eq!(t.interpolate_ecef(0.5, 2.0), Some([5.0, 0.0, 0.0]));
        assert_eq!(t.interpolate_ecef(-0.1, 2.0), None);
        assert_eq!(t.interpolate_ecef(3.0, 2.0), None, "gap of 4 s > 2 s");
        assert_eq!(t.interpolate_ecef(3.0, 10.0), Some([30.0, 0.0, 0.0]));
        assert_eq!(t.nearest(0.6).unwrap().t_s, 1.0);
        assert_eq!(t.nearest(0.4).unwrap().t_s, 0.0);
        assert_eq!(t.nearest(100.0).unwrap().t_s, 5.0);
        assert_eq!(t.shifted(0.5).times_s()[0], 0.5);
    }
}
