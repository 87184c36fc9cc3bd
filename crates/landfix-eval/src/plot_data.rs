//! The series the plots draw, collected as samples and solutions stream by, each decimated to a
//! bounded number of points ([`Decimated`]), so plotting an 8-hour log costs what a 10-minute one
//! does. The y limits that used percentiles of whole series (99.5 % of the odometer error, 99.9 %
//! of the horizontal error) come from [`ExactQuantile`], exact.

use landfix_core::{Sample, SensorData, Solution};

use crate::metrics::{EvalOptions, epoch_error};
use crate::reference::Reference;
use crate::score::ExactQuantile;

/// Points per plotted series (trajectory: twice as many); a series keeps between this many and
/// twice this many.
pub const N: usize = 8000;

/// Every `stride`-th point of a stream; when `2·cap` are held, every other one is dropped and the
/// stride doubles (so the points stay evenly spaced in index).
#[derive(Debug, Clone)]
pub struct Decimated {
    cap: usize,
    stride: usize,
    seen: usize,
    pts: Vec<(f64, f64)>,
}

impl Decimated {
    /// Keep between `cap` and `2·cap` points (all of them while fewer came).
    pub fn new(cap: usize) -> Self {
        Self {
            cap: cap.max(1),
            stride: 1,
            seen: 0,
            pts: Vec::new(),
        }
    }

    /// Offer a point.
    pub fn push(&mut self, p: (f64, f64)) {
        if self.seen.is_multiple_of(self.stride) {
            self.pts.push(p);
            if self.pts.len() >= 2 * self.cap {
                let mut k = 0;
                self.pts.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride *= 2;
            }
        }
        self.seen += 1;
    }

    /// The points kept.
    pub fn points(self) -> Vec<(f64, f64)> {
        self.pts
    }
}

/// The plot series of one evaluation.
#[derive(Debug, Clone)]
pub struct PlotData {
    /// The run shown as fused.
    pub fused: String,
    /// Reference start, s (plots count time from it).
    pub t0_s: f64,
    /// Raw odometer speed error, (s from `t0_s`, m/s).
    pub odometer_err: Vec<(f64, f64)>,
    /// 99.5th percentile of |odometer error| (fig. 3's y range).
    pub odometer_p995: Option<f64>,
    /// Fused speed error.
    pub fused_speed_err: Vec<(f64, f64)>,
    /// Fused heading error, degrees.
    pub fused_heading_err: Vec<(f64, f64)>,
    /// GPS-only heading error, degrees (None without that run).
    pub gps_heading_err: Option<Vec<(f64, f64)>>,
    /// Usable GNSS fixes, (east, north) in the reference frame.
    pub gps_fixes: Vec<(f64, f64)>,
    /// Fused track, (east, north).
    pub fused_track: Vec<(f64, f64)>,
    /// Fused horizontal error, m.
    pub fused_horizontal: Vec<(f64, f64)>,
    /// Its 2σ, m.
    pub fused_two_sigma: Vec<(f64, f64)>,
    /// 99.9th percentile of the fused horizontal error (the error plot's y range).
    pub horizontal_p999: Option<f64>,
}

/// Collects [`PlotData`] from a stream.
#[derive(Debug)]
pub struct PlotCollector<'a> {
    fused: String,
    t0_s: f64,
    reference: &'a Reference,
    odo: Decimated,
    odo_q: ExactQuantile,
    speed: Decimated,
    heading: Decimated,
    gps_heading: Option<Decimated>,
    fixes: Decimated,
    track: Decimated,
    horizontal: Decimated,
    two_sigma: Decimated,
    h_q: ExactQuantile,
}

impl<'a> PlotCollector<'a> {
    /// Collect for the run named `fused` (and for `gps_only` when `gps_only_runs`).
    pub fn new(fused: &str, reference: &'a Reference, gps_only_runs: bool) -> Self {
        Self {
            fused: fused.to_string(),
            t0_s: reference.time_span_s().0,
            reference,
            odo: Decimated::new(N),
            odo_q: ExactQuantile::new(99.5),
            speed: Decimated::new(N),
            heading: Decimated::new(N),
            gps_heading: gps_only_runs.then(|| Decimated::new(N)),
            fixes: Decimated::new(2 * N),
            track: Decimated::new(2 * N),
            horizontal: Decimated::new(N),
            two_sigma: Decimated::new(N),
            h_q: ExactQuantile::new(99.9),
        }
    }

    /// One sample, with its odometer error if it has one.
    pub fn sample(&mut self, s: &Sample, odometer_err: Option<(f64, f64)>) {
        if let Some((t, e)) = odometer_err {
            self.odo.push((t - self.t0_s, e));
            self.odo_q.push(e.abs());
        }
        if let SensorData::Gnss(g) = s.data
            && g.quality.is_usable()
        {
            let [e, n, _] = self
                .reference
                .datum()
                .geodetic_to_enu(g.lat_deg, g.lon_deg, g.height_m);
            self.fixes.push((e, n));
        }
    }

    /// One solution of run `run`.
    pub fn solution(&mut self, run: &str, s: &Solution) {
        let is_gps = run == "gps_only";
        if run != self.fused && !is_gps {
            return;
        }
        // The plots use the default options (heading error at any speed).
        let Some(e) = epoch_error(s, self.reference, &EvalOptions::default()) else {
            return;
        };
        let t = e.t_s - self.t0_s;
        if is_gps {
            if let (Some(h), Some(g)) = (e.heading_err_rad, self.gps_heading.as_mut()) {
                g.push((t, h.to_degrees()));
            }
            if run != self.fused {
                return;
            }
        }
        if let Some(v) = e.speed_err_mps {
            self.speed.push((t, v));
        }
        if let Some(h) = e.heading_err_rad {
            self.heading.push((t, h.to_degrees()));
        }
        self.track.push((e.east_m, e.north_m));
        self.horizontal.push((t, e.horizontal_m));
        self.two_sigma.push((t, e.two_sigma_m));
        self.h_q.push(e.horizontal_m);
    }

    /// The series.
    pub fn finish(self) -> PlotData {
        PlotData {
            fused: self.fused,
            t0_s: self.t0_s,
            odometer_err: self.odo.points(),
            odometer_p995: self.odo_q.value(),
            fused_speed_err: self.speed.points(),
            fused_heading_err: self.heading.points(),
            gps_heading_err: self.gps_heading.map(Decimated::points),
            gps_fixes: self.fixes.points(),
            fused_track: self.track.points(),
            fused_horizontal: self.horizontal.points(),
            fused_two_sigma: self.two_sigma.points(),
            horizontal_p999: self.h_q.value(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1 000 000 points into a cap of 1000: between 1000 and 2000 kept, evenly spaced, first kept.
    #[test]
    fn decimation_is_bounded_and_even() {
        let mut d = Decimated::new(1000);
        for i in 0..1_000_000 {
            d.push((f64::from(i), 0.0));
        }
        let p = d.points();
        assert!((1000..2000).contains(&p.len()), "{}", p.len());
        let step = p[1].0 - p[0].0;
        assert_eq!(p[0].0, 0.0);
        assert!(p.windows(2).all(|w| w[1].0 - w[0].0 == step), "uneven");
    }
}
