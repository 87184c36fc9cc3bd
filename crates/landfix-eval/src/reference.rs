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

use landfix_core::geodesy::{Datum, wrap_pi};

use crate::EvalError;
use crate::csv_header::Csv;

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

/// A time-ordered reference trajectory.
#[derive(Debug, Clone)]
pub struct Reference {
    points: Vec<ReferencePoint>,
    enu: Vec<ReferenceEnu>,
    /// Cumulative horizontal distance from the first point, m.
    dist_m: Vec<f64>,
    datum: Datum,
    max_gap_s: f64,
}

/// Default largest gap between two reference points across which the reference is interpolated, s.
pub const DEFAULT_MAX_GAP_S: f64 = 1.5;

impl Reference {
    /// Build from points sorted by strictly increasing `t_s` (all numbers finite).
    pub fn new(points: Vec<ReferencePoint>) -> Result<Self, EvalError> {
        if points.len() < 2 {
            return Err(EvalError::Reference(
                "need at least two reference points".into(),
            ));
        }
        for (i, p) in points.iter().enumerate() {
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
            if i > 0 && p.t_s <= points[i - 1].t_s {
                return Err(EvalError::Reference(format!(
                    "time not strictly increasing at point {i} (t_s = {})",
                    p.t_s
                )));
            }
        }
        let p0 = points[0];
        let datum = Datum::new(p0.lat_deg, p0.lon_deg, p0.height_m);
        let enu: Vec<ReferenceEnu> = points
            .iter()
            .map(|p| {
                let [e, n, u] = datum.geodetic_to_enu(p.lat_deg, p.lon_deg, p.height_m);
                ReferenceEnu {
                    t_s: p.t_s,
                    east_m: e,
                    north_m: n,
                    up_m: u,
                    yaw_rad: p.yaw_rad,
                    speed_mps: p.speed_mps,
                }
            })
            .collect();
        let mut dist_m = Vec::with_capacity(enu.len());
        let mut d = 0.0;
        for (i, q) in enu.iter().enumerate() {
            if i > 0 {
                let p = enu[i - 1];
                d += (q.east_m - p.east_m).hypot(q.north_m - p.north_m);
            }
            dist_m.push(d);
        }
        Ok(Self {
            points,
            enu,
            dist_m,
            datum,
            max_gap_s: DEFAULT_MAX_GAP_S,
        })
    }

    /// Change the largest gap across which the reference is interpolated (default 1.5 s).
    pub fn with_max_gap_s(mut self, max_gap_s: f64) -> Self {
        self.max_gap_s = max_gap_s;
        self
    }

    /// The points as given.
    pub fn points(&self) -> &[ReferencePoint] {
        &self.points
    }

    /// The points in the evaluation ENU frame.
    pub fn enu(&self) -> &[ReferenceEnu] {
        &self.enu
    }

    /// The evaluation datum (the first reference point).
    pub fn datum(&self) -> &Datum {
        &self.datum
    }

    /// First and last epoch, s.
    pub fn time_span_s(&self) -> (f64, f64) {
        (self.points[0].t_s, self.points[self.points.len() - 1].t_s)
    }

    /// Index `i` such that `t_s[i] <= t < t_s[i+1]`, or `None` outside / across a gap.
    fn bracket(&self, t_s: f64) -> Option<(usize, f64)> {
        let n = self.enu.len();
        if !(t_s >= self.enu[0].t_s && t_s <= self.enu[n - 1].t_s) {
            return None;
        }
        let i = self
            .enu
            .partition_point(|p| p.t_s <= t_s)
            .saturating_sub(1)
            .min(n - 2);
        let (a, b) = (self.enu[i], self.enu[i + 1]);
        if b.t_s - a.t_s > self.max_gap_s {
            return None;
        }
        Some((i, (t_s - a.t_s) / (b.t_s - a.t_s)))
    }

    /// Reference at `t_s` in the evaluation ENU frame, linearly interpolated (yaw on the circle);
    /// `None` outside the reference or across a gap longer than the maximum.
    pub fn at(&self, t_s: f64) -> Option<ReferenceEnu> {
        let (i, f) = self.bracket(t_s)?;
        let (a, b) = (self.enu[i], self.enu[i + 1]);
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

    /// Horizontal distance travelled along the reference from its start to `t_s`, m (clamped to
    /// the reference's span).
    pub fn distance_at_m(&self, t_s: f64) -> f64 {
        let n = self.enu.len();
        if t_s <= self.enu[0].t_s {
            return 0.0;
        }
        if t_s >= self.enu[n - 1].t_s {
            return self.dist_m[n - 1];
        }
        let i = self
            .enu
            .partition_point(|p| p.t_s <= t_s)
            .saturating_sub(1)
            .min(n - 2);
        let (a, b) = (self.enu[i], self.enu[i + 1]);
        let f = (t_s - a.t_s) / (b.t_s - a.t_s);
        self.dist_m[i] + (self.dist_m[i + 1] - self.dist_m[i]) * f
    }

    /// Horizontal distance travelled between two epochs, m.
    pub fn distance_between_m(&self, t0_s: f64, t1_s: f64) -> f64 {
        (self.distance_at_m(t1_s) - self.distance_at_m(t0_s)).abs()
    }

    /// Total horizontal length, m.
    pub fn length_m(&self) -> f64 {
        self.dist_m[self.dist_m.len() - 1]
    }

    /// CSV header written by [`Reference::to_csv`].
    pub const CSV_HEADER: &'static str = "t_s,lat_deg,lon_deg,height_m,yaw_rad,speed_mps";

    /// Serialise as CSV (header + one row per point; shortest round-trip floats).
    pub fn to_csv(&self) -> String {
        write_reference_csv(&self.points)
    }

    /// Parse the CSV form (see the module docs). Columns are found by header name.
    pub fn from_csv_str(text: &str) -> Result<Self, EvalError> {
        let err = |e: String| EvalError::Reference(format!("reference CSV: {e}"));
        let csv = Csv::parse(text).ok_or_else(|| err("empty".into()))?;
        let (it, ila, ilo, ih) = (
            csv.need("t_s").map_err(err)?,
            csv.need("lat_deg").map_err(err)?,
            csv.need("lon_deg").map_err(err)?,
            csv.need("height_m").map_err(err)?,
        );
        let (iy, isp) = (csv.find("yaw_rad"), csv.find("speed_mps"));
        let mut points = Vec::with_capacity(csv.rows.len());
        for (line, f) in &csv.rows {
            let num = |i: usize| csv.num(*line, f, i).map_err(err);
            let opt = |i: Option<usize>| -> Result<Option<f64>, EvalError> {
                match i.and_then(|i| f.get(i).map(|s| (i, *s))) {
                    None | Some((_, "")) => Ok(None),
                    Some((i, _)) => num(i).map(Some),
                }
            };
            points.push(ReferencePoint {
                t_s: num(it)?,
                lat_deg: num(ila)?,
                lon_deg: num(ilo)?,
                height_m: num(ih)?,
                yaw_rad: opt(iy)?,
                speed_mps: opt(isp)?,
            });
        }
        Self::new(points)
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
