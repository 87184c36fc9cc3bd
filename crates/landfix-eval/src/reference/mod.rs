//! Reference ("ground truth") trajectories.
//!
//! A [`Reference`] is a time-ordered list of [`ReferencePoint`]s on the same time axis as the
//! samples' `t_meas_s`. Position is WGS-84 geodetic so that the evaluation never depends on the
//! estimator's datum: both the reference and the solutions are projected into one local ENU frame
//! whose datum is the reference's first point ([`Reference::datum`]).
//!
//! Yaw and speed are optional because not every dataset has them (a GNSS/INS reference usually
//! has both; a surveyed track may have neither). Metrics that need a missing field are reported as
//! `null`.
//!
//! CSV form (written by `landfix sim` as `truth.csv`, read by `landfix eval --reference`):
//! ```text
//! t_s,lat_deg,lon_deg,height_m,yaw_rad,speed_mps
//! 0,52.5,13.37,40,1.5707963,0
//! ```
//! Extra columns are ignored; `yaw_rad` and `speed_mps` may be absent or empty.
//!
//! A reference given in ECEF (the datasets' tracks) keeps its exact ECEF points too, with the
//! metrics that work on them: see [`ecef`].

pub mod ecef;

use landfix_core::geodesy::{Datum, wrap_pi};

use crate::EvalError;
use crate::csv_header::CsvLines;

/// One reference epoch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferencePoint {
    /// Epoch, s (same axis as the samples' `t_meas_s`).
    pub t_s: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// ENU yaw (from East, counter-clockwise), rad, if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_rad: Option<f64>,
    /// Forward (ground) speed, m/s, if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_mps: Option<f64>,
}

/// A reference point projected into the evaluation's ENU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceEnu {
    /// Epoch, s.
    pub t_s: f64,
    /// East, m.
    pub east_m: f64,
    /// North, m.
    pub north_m: f64,
    /// Up, m.
    pub up_m: f64,
    /// ENU yaw, rad.
    pub yaw_rad: Option<f64>,
    /// Speed, m/s.
    pub speed_mps: Option<f64>,
}

/// A time-ordered reference trajectory, held compactly: six `f64` per point (time, geodetic
/// position, yaw and speed with NaN for "unknown"), the ENU projection recomputed when asked (the
/// same deterministic function, so the same numbers) and the cumulative distance kept at every
/// [`DIST_STRIDE`]-th point (continuing the same running sum, so the same numbers). 48 B a point:
/// 8 h of a 100 Hz truth is 138 MB.
#[derive(Debug, Clone)]
pub struct Reference {
    t_s: Vec<f64>,
    lat_deg: Vec<f64>,
    lon_deg: Vec<f64>,
    height_m: Vec<f64>,
    /// NaN = unknown (every given value is finite).
    yaw_rad: Vec<f64>,
    /// NaN = unknown.
    speed_mps: Vec<f64>,
    /// Cumulative horizontal distance from the first point at points `k · DIST_STRIDE`, m.
    dist_m: Vec<f64>,
    datum: Datum,
    max_gap_s: f64,
    /// What it is (e.g. "global_pose camera position (ECEF)"); empty when not said.
    description: String,
    /// Position, ECEF, m, exactly as given, one per point — only for a reference built from ECEF
    /// points ([`Reference::from_ecef_track`]); empty otherwise (then derived from the geodetic
    /// columns when asked).
    ecef_m: Vec<[f64; 3]>,
    /// Velocity, ECEF, m/s, when given; same length as `ecef_m`.
    vel_ecef_mps: Vec<Option<[f64; 3]>>,
}

/// Default largest gap between two reference points across which the reference is interpolated, s.
pub const DEFAULT_MAX_GAP_S: f64 = 1.5;

/// Every how many points the cumulative distance is stored.
pub const DIST_STRIDE: usize = 64;

/// Builds a [`Reference`] point by point (e.g. from a CSV read line by line), validating each.
#[derive(Debug)]
pub struct ReferenceBuilder {
    r: Reference,
    /// Running distance and the ENU of the last point.
    d_m: f64,
    last_en: [f64; 2],
}

impl Default for ReferenceBuilder {
    fn default() -> Self {
        Self {
            r: Reference {
                t_s: Vec::new(),
                lat_deg: Vec::new(),
                lon_deg: Vec::new(),
                height_m: Vec::new(),
                yaw_rad: Vec::new(),
                speed_mps: Vec::new(),
                dist_m: Vec::new(),
                datum: Datum::new(0.0, 0.0, 0.0),
                max_gap_s: DEFAULT_MAX_GAP_S,
                description: String::new(),
                ecef_m: Vec::new(),
                vel_ecef_mps: Vec::new(),
            },
            d_m: 0.0,
            last_en: [0.0; 2],
        }
    }
}

impl ReferenceBuilder {
    /// Append one point (finite numbers, strictly increasing time).
    pub fn push(&mut self, p: ReferencePoint) -> Result<(), EvalError> {
        let i = self.r.t_s.len();
        let finite = p.t_s.is_finite()
            && p.lat_deg.is_finite()
            && p.lon_deg.is_finite()
            && p.height_m.is_finite()
            && p.yaw_rad.is_none_or(f64::is_finite)
            && p.speed_mps.is_none_or(f64::is_finite);
        if !finite {
            return Err(EvalError::Reference(format!(
                "point {i} has a non-finite number"
            )));
        }
        if i > 0 && p.t_s <= self.r.t_s[i - 1] {
            return Err(EvalError::Reference(format!(
                "time not strictly increasing at point {i} (t_s = {})",
                p.t_s
            )));
        }
        self.append(p);
        Ok(())
    }

    /// Append one point without validating it (the running distance as in [`Self::push`]).
    fn append(&mut self, p: ReferencePoint) {
        let i = self.r.t_s.len();
        if i == 0 {
            self.r.datum = Datum::new(p.lat_deg, p.lon_deg, p.height_m);
        }
        let [e, n, _] = self
            .r
            .datum
            .geodetic_to_enu(p.lat_deg, p.lon_deg, p.height_m);
        if i > 0 {
            self.d_m += (e - self.last_en[0]).hypot(n - self.last_en[1]);
        }
        self.last_en = [e, n];
        if i.is_multiple_of(DIST_STRIDE) {
            self.r.dist_m.push(self.d_m);
        }
        self.r.t_s.push(p.t_s);
        self.r.lat_deg.push(p.lat_deg);
        self.r.lon_deg.push(p.lon_deg);
        self.r.height_m.push(p.height_m);
        self.r.yaw_rad.push(p.yaw_rad.unwrap_or(f64::NAN));
        self.r.speed_mps.push(p.speed_mps.unwrap_or(f64::NAN));
    }

    /// The reference (at least two points).
    pub fn finish(self) -> Result<Reference, EvalError> {
        if self.r.t_s.len() < 2 {
            return Err(EvalError::Reference(
                "need at least two reference points".into(),
            ));
        }
        Ok(self.finish_unchecked())
    }

    /// The reference as built, whatever its length.
    fn finish_unchecked(self) -> Reference {
        let mut r = self.r;
        for v in [
            &mut r.t_s,
            &mut r.lat_deg,
            &mut r.lon_deg,
            &mut r.height_m,
            &mut r.yaw_rad,
            &mut r.speed_mps,
            &mut r.dist_m,
        ] {
            v.shrink_to_fit();
        }
        r.ecef_m.shrink_to_fit();
        r.vel_ecef_mps.shrink_to_fit();
        r
    }
}

fn known(x: f64) -> Option<f64> {
    (!x.is_nan()).then_some(x)
}

impl Reference {
    /// Build from points sorted by strictly increasing `t_s` (all numbers finite).
    pub fn new(points: Vec<ReferencePoint>) -> Result<Self, EvalError> {
        let mut b = ReferenceBuilder::default();
        for p in points {
            b.push(p)?;
        }
        b.finish()
    }

    /// Change the largest gap across which the reference is interpolated (default 1.5 s).
    pub fn with_max_gap_s(mut self, max_gap_s: f64) -> Self {
        self.max_gap_s = max_gap_s;
        self
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when there are no points (never for a reference built from geodetic points, which
    /// has at least two; possible for a dataset track, [`Reference::from_ecef_track`]).
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Point `i` as given.
    pub fn point(&self, i: usize) -> ReferencePoint {
        ReferencePoint {
            t_s: self.t_s[i],
            lat_deg: self.lat_deg[i],
            lon_deg: self.lon_deg[i],
            height_m: self.height_m[i],
            yaw_rad: known(self.yaw_rad[i]),
            speed_mps: known(self.speed_mps[i]),
        }
    }

    /// The epochs, s.
    pub fn times_s(&self) -> &[f64] {
        &self.t_s
    }

    /// The points as given (a copy: the reference stores them column by column).
    pub fn points(&self) -> Vec<ReferencePoint> {
        (0..self.len()).map(|i| self.point(i)).collect()
    }

    /// Point `i` in the evaluation ENU frame.
    pub fn enu_at(&self, i: usize) -> ReferenceEnu {
        let [e, n, u] =
            self.datum
                .geodetic_to_enu(self.lat_deg[i], self.lon_deg[i], self.height_m[i]);
        ReferenceEnu {
            t_s: self.t_s[i],
            east_m: e,
            north_m: n,
            up_m: u,
            yaw_rad: known(self.yaw_rad[i]),
            speed_mps: known(self.speed_mps[i]),
        }
    }

    /// The points in the evaluation ENU frame, one by one.
    pub fn enu(&self) -> impl Iterator<Item = ReferenceEnu> + '_ {
        (0..self.len()).map(|i| self.enu_at(i))
    }

    /// Indices of the points with `t0_s <= t_s < t1_s`.
    pub fn indices_between(&self, t0_s: f64, t1_s: f64) -> std::ops::Range<usize> {
        let a = self.t_s.partition_point(|&x| x < t0_s);
        let b = self.t_s.partition_point(|&x| x < t1_s);
        a..b.max(a)
    }

    /// The evaluation datum (the first reference point).
    pub fn datum(&self) -> &Datum {
        &self.datum
    }

    /// First and last epoch, s.
    pub fn time_span_s(&self) -> (f64, f64) {
        (self.t_s[0], self.t_s[self.len() - 1])
    }

    /// Index `i` such that `t_s[i] <= t < t_s[i+1]` (clamped to the last interval).
    fn index(&self, t_s: f64) -> usize {
        self.t_s
            .partition_point(|&x| x <= t_s)
            .saturating_sub(1)
            .min(self.len() - 2)
    }

    /// Reference at `t_s` in the evaluation ENU frame, linearly interpolated (yaw on the circle);
    /// `None` outside the reference or across a gap longer than the maximum.
    pub fn at(&self, t_s: f64) -> Option<ReferenceEnu> {
        let n = self.len();
        if !(t_s >= self.t_s[0] && t_s <= self.t_s[n - 1]) {
            return None;
        }
        let i = self.index(t_s);
        if self.t_s[i + 1] - self.t_s[i] > self.max_gap_s {
            return None;
        }
        let (a, b) = (self.enu_at(i), self.enu_at(i + 1));
        let f = (t_s - a.t_s) / (b.t_s - a.t_s);
        let lerp = |x: f64, y: f64| x + (y - x) * f;
        let yaw_rad = match (a.yaw_rad, b.yaw_rad) {
            (Some(x), Some(y)) => Some(wrap_pi(x + wrap_pi(y - x) * f)),
            _ => None,
        };
        let speed_mps = match (a.speed_mps, b.speed_mps) {
            (Some(x), Some(y)) => Some(lerp(x, y)),
            _ => None,
        };
        Some(ReferenceEnu {
            t_s,
            east_m: lerp(a.east_m, b.east_m),
            north_m: lerp(a.north_m, b.north_m),
            up_m: lerp(a.up_m, b.up_m),
            yaw_rad,
            speed_mps,
        })
    }

    /// Cumulative distance at point `i`: the stored value at the stride point before it, continued
    /// with the same running sum that built it.
    fn dist_at_index(&self, i: usize) -> f64 {
        let k = i / DIST_STRIDE;
        let mut d = self.dist_m[k];
        let mut p = self.enu_at(k * DIST_STRIDE);
        for j in k * DIST_STRIDE + 1..=i {
            let q = self.enu_at(j);
            d += (q.east_m - p.east_m).hypot(q.north_m - p.north_m);
            p = q;
        }
        d
    }

    /// Horizontal distance travelled along the reference from its start to `t_s`, m (clamped to
    /// the reference's span).
    pub fn distance_at_m(&self, t_s: f64) -> f64 {
        let n = self.len();
        if t_s <= self.t_s[0] {
            return 0.0;
        }
        if t_s >= self.t_s[n - 1] {
            return self.dist_at_index(n - 1);
        }
        let i = self.index(t_s);
        let f = (t_s - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i]);
        let (d0, d1) = (self.dist_at_index(i), self.dist_at_index(i + 1));
        d0 + (d1 - d0) * f
    }

    /// Horizontal distance travelled between two epochs, m.
    pub fn distance_between_m(&self, t0_s: f64, t1_s: f64) -> f64 {
        (self.distance_at_m(t1_s) - self.distance_at_m(t0_s)).abs()
    }

    /// Total horizontal length, m.
    pub fn length_m(&self) -> f64 {
        self.dist_at_index(self.len() - 1)
    }

    /// CSV header written by [`Reference::to_csv`].
    pub const CSV_HEADER: &'static str = "t_s,lat_deg,lon_deg,height_m,yaw_rad,speed_mps";

    /// Serialise as CSV (header + one row per point; shortest round-trip floats).
    pub fn to_csv(&self) -> String {
        write_reference_csv(&self.points())
    }

    /// Parse the CSV form (see the module docs). Columns are found by header name.
    pub fn from_csv_str(text: &str) -> Result<Self, EvalError> {
        Self::from_csv_reader(text.as_bytes())
    }

    /// Parse the CSV form line by line (a reference file is never held whole in memory).
    pub fn from_csv_reader(r: impl std::io::BufRead) -> Result<Self, EvalError> {
        let err = |e: String| EvalError::Reference(format!("reference CSV: {e}"));
        let mut lines = CsvLines::new(r);
        let cols = lines.header().map_err(err)?;
        let need = |name: &str| cols.need(name).map_err(err);
        let (it, ila, ilo, ih) = (
            need("t_s")?,
            need("lat_deg")?,
            need("lon_deg")?,
            need("height_m")?,
        );
        let (iy, isp) = (cols.find("yaw_rad"), cols.find("speed_mps"));
        let mut b = ReferenceBuilder::default();
        while let Some((line, f)) = lines.next_row().map_err(err)? {
            let num = |i: usize| cols.num(line, &f, i).map_err(err);
            let opt = |i: Option<usize>| -> Result<Option<f64>, EvalError> {
                match i.and_then(|i| f.get(i).map(|s| (i, s.as_str()))) {
                    None | Some((_, "")) => Ok(None),
                    Some((i, _)) => num(i).map(Some),
                }
            };
            b.push(ReferencePoint {
                t_s: num(it)?,
                lat_deg: num(ila)?,
                lon_deg: num(ilo)?,
                height_m: num(ih)?,
                yaw_rad: opt(iy)?,
                speed_mps: opt(isp)?,
            })?;
        }
        b.finish()
    }
}

/// Write reference points as CSV (header [`Reference::CSV_HEADER`]).
pub fn write_reference_csv(points: &[ReferencePoint]) -> String {
    use std::fmt::Write;
    let mut s = String::with_capacity(points.len() * 64);
    s.push_str(Reference::CSV_HEADER);
    s.push('\n');
    for p in points {
        let o = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{}",
            p.t_s,
            p.lat_deg,
            p.lon_deg,
            p.height_m,
            o(p.yaw_rad),
            o(p.speed_mps)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_ref() -> Reference {
        // Straight line east at 10 m/s, 1 Hz, from (52.5, 13.4).
        let d = Datum::new(52.5, 13.4, 40.0);
        let pts = (0..11)
            .map(|i| {
                let (lat, lon, h) = d.enu_to_geodetic([10.0 * i as f64, 0.0, 0.0]);
                ReferencePoint {
                    t_s: i as f64,
                    lat_deg: lat,
                    lon_deg: lon,
                    height_m: h,
                    yaw_rad: Some(0.0),
                    speed_mps: Some(10.0),
                }
            })
            .collect();
        Reference::new(pts).unwrap()
    }

    #[test]
    fn interpolation_and_distance() {
        let r = line_ref();
        let p = r.at(2.5).unwrap();
        assert!((p.east_m - 25.0).abs() < 1e-6, "{p:?}");
        assert!(p.north_m.abs() < 1e-6);
        assert!((r.distance_between_m(1.0, 3.5) - 25.0).abs() < 1e-6);
        assert!((r.length_m() - 100.0).abs() < 1e-6);
        assert!(r.at(-0.1).is_none());
        assert!(r.at(10.1).is_none());
    }

    #[test]
    fn yaw_interpolates_on_the_circle() {
        let pts = vec![
            ReferencePoint {
                t_s: 0.0,
                lat_deg: 0.0,
                lon_deg: 0.0,
                height_m: 0.0,
                yaw_rad: Some(3.1),
                speed_mps: None,
            },
            ReferencePoint {
                t_s: 1.0,
                lat_deg: 0.0,
                lon_deg: 0.0,
                height_m: 0.0,
                yaw_rad: Some(-3.1),
                speed_mps: None,
            },
        ];
        let r = Reference::new(pts).unwrap();
        let y = r.at(0.5).unwrap().yaw_rad.unwrap();
        assert!((y.abs() - std::f64::consts::PI).abs() < 1e-9, "{y}");
    }

    #[test]
    fn csv_round_trip_and_errors() {
        let r = line_ref();
        let back = Reference::from_csv_str(&r.to_csv()).unwrap();
        assert_eq!(back.points(), r.points());
        assert_eq!(back.length_m(), r.length_m());
        assert!(Reference::from_csv_str("t_s,lat_deg\n1,2\n").is_err());
        assert!(
            Reference::from_csv_str("t_s,lat_deg,lon_deg,height_m\n1,2,3,x\n2,2,3,4\n").is_err()
        );
        // Time going backwards is rejected, not silently sorted.
        assert!(
            Reference::from_csv_str("t_s,lat_deg,lon_deg,height_m\n2,2,3,4\n1,2,3,4\n").is_err()
        );
    }
}
