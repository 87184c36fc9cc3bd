//! WGS-84 geodesy: geodetic ↔ ECEF ↔ local East-North-Up about a datum (paper §3.1, ref. [9]).
//!
//! Geodetic ↔ ECEF uses the `map_3d` crate; the ENU rotation is precomputed once per [`Datum`]
//! because it runs on every solution at up to 1 kHz.

use map_3d::Ellipsoid;

/// Standard gravity, m/s² (used to remove gravity from the IMU's forward specific force).
pub const GRAVITY_MPS2: f64 = 9.80665;

/// Geodetic → ECEF. Angles in degrees, height and result in metres.
pub fn geodetic_to_ecef(lat_deg: f64, lon_deg: f64, height_m: f64) -> [f64; 3] {
    let (x, y, z) = map_3d::geodetic2ecef(
        lat_deg.to_radians(),
        lon_deg.to_radians(),
        height_m,
        Ellipsoid::WGS84,
    );
    [x, y, z]
}

/// ECEF → geodetic: `(lat_deg, lon_deg, height_m)`.
pub fn ecef_to_geodetic(ecef_m: [f64; 3]) -> (f64, f64, f64) {
    let (lat, lon, h) = map_3d::ecef2geodetic(ecef_m[0], ecef_m[1], ecef_m[2], Ellipsoid::WGS84);
    (lat.to_degrees(), lon.to_degrees(), h)
}

/// The origin of the local ENU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datum {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    ecef0_m: [f64; 3],
    /// Rows: east, north, up unit vectors in ECEF.
    rot: [[f64; 3]; 3],
}

impl Datum {
    /// A datum at the given WGS-84 point.
    pub fn new(lat_deg: f64, lon_deg: f64, height_m: f64) -> Self {
        let (sp, cp) = lat_deg.to_radians().sin_cos();
        let (sl, cl) = lon_deg.to_radians().sin_cos();
        Self {
            lat_deg,
            lon_deg,
            height_m,
            ecef0_m: geodetic_to_ecef(lat_deg, lon_deg, height_m),
            rot: [
                [-sl, cl, 0.0],
                [-sp * cl, -sp * sl, cp],
                [cp * cl, cp * sl, sp],
            ],
        }
    }

    /// ECEF → ENU about this datum, m.
    pub fn ecef_to_enu(&self, ecef_m: [f64; 3]) -> [f64; 3] {
        let d = [
            ecef_m[0] - self.ecef0_m[0],
            ecef_m[1] - self.ecef0_m[1],
            ecef_m[2] - self.ecef0_m[2],
        ];
        let r = &self.rot;
        [
            r[0][0] * d[0] + r[0][1] * d[1] + r[0][2] * d[2],
            r[1][0] * d[0] + r[1][1] * d[1] + r[1][2] * d[2],
            r[2][0] * d[0] + r[2][1] * d[1] + r[2][2] * d[2],
        ]
    }

    /// ENU about this datum → ECEF, m.
    pub fn enu_to_ecef(&self, enu_m: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        let mut out = self.ecef0_m;
        for (i, o) in out.iter_mut().enumerate() {
            *o += r[0][i] * enu_m[0] + r[1][i] * enu_m[1] + r[2][i] * enu_m[2];
        }
        out
    }

    /// Geodetic (degrees, m) → ENU, m.
    pub fn geodetic_to_enu(&self, lat_deg: f64, lon_deg: f64, height_m: f64) -> [f64; 3] {
        self.ecef_to_enu(geodetic_to_ecef(lat_deg, lon_deg, height_m))
    }

    /// ENU, m → geodetic `(lat_deg, lon_deg, height_m)`.
    pub fn enu_to_geodetic(&self, enu_m: [f64; 3]) -> (f64, f64, f64) {
        ecef_to_geodetic(self.enu_to_ecef(enu_m))
    }

    /// Rotate an ECEF vector (e.g. a velocity) into ENU.
    pub fn rotate_ecef_to_enu(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }
}

/// Fast ENU → geodetic for a moving point near its previous position: exact at a reference point,
/// first order (with the exact Jacobian) within [`GeodeticTrack::REFRESH_M`] of it. The neglected
/// second-order term is ≈ d²/(2R) ≈ 0.2 mm at 50 m; the exact conversion costs ~1000
/// instructions and runs at the output rate otherwise.
///
/// Near the poles the longitude term is d²/(2ρ), ρ the distance from the Earth's axis, and a
/// first-order latitude can pass ±90° (a track over the pole): beyond
/// [`GeodeticTrack::MAX_FAST_LAT_DEG`] (ρ ≥ 1100 km, ≤ 1.1 mm at 50 m) every conversion is exact,
/// so the latitude stays in [−90°, 90°]. The longitude is always wrapped into (−180°, 180°]
/// (a track over the antimeridian).
#[derive(Debug, Clone, Copy, Default)]
pub struct GeodeticTrack {
    reference: Option<TrackReference>,
}

/// (ENU m, (lat°, lon°, h m), ∂(lat°, lon°, h)/∂ENU) at the last exact conversion.
type TrackReference = ([f64; 3], [f64; 3], [[f64; 3]; 3]);

impl GeodeticTrack {
    /// Distance from the reference beyond which the conversion is redone exactly, m.
    pub const REFRESH_M: f64 = 50.0;
    /// Latitude beyond which (north or south) every conversion is exact, °.
    pub const MAX_FAST_LAT_DEG: f64 = 80.0;

    /// ENU (about `datum`) → (lat_deg, lon_deg, height_m).
    pub fn to_geodetic(&mut self, datum: &Datum, enu_m: [f64; 3]) -> (f64, f64, f64) {
        if let Some((enu0, geo0, j)) = &self.reference
            && geo0[0].abs() <= Self::MAX_FAST_LAT_DEG
        {
            let d = [enu_m[0] - enu0[0], enu_m[1] - enu0[1], enu_m[2] - enu0[2]];
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= Self::REFRESH_M * Self::REFRESH_M {
                let f = |r: usize| geo0[r] + j[r][0] * d[0] + j[r][1] * d[1] + j[r][2] * d[2];
                return (f(0), wrap_lon_deg(f(1)), f(2));
            }
        }
        let (lat, lon, h) = datum.enu_to_geodetic(enu_m);
        // ∂(lat, lon, h)/∂ECEF at the point: rows north/(M+h), east/((N+h)cos φ), up; then the
        // datum's ENU → ECEF rotation (the transpose of its rows).
        let (sp, cp) = lat.to_radians().sin_cos();
        let (sl, cl) = lon.to_radians().sin_cos();
        const A: f64 = 6_378_137.0;
        const E2: f64 = 0.006_694_379_990_141;
        let w = (1.0 - E2 * sp * sp).sqrt();
        let n_rad = A / w;
        let m_rad = A * (1.0 - E2) / (w * w * w);
        let rows = [
            [-sp * cl, -sp * sl, cp].map(|x| x / (m_rad + h)),
            [-sl, cl, 0.0].map(|x| x / ((n_rad + h) * cp.max(1e-9))),
            [cp * cl, cp * sl, sp],
        ];
        let mut j = [[0.0; 3]; 3];
        for (r, row) in rows.iter().enumerate() {
            for (c, jc) in j[r].iter_mut().enumerate() {
                // ECEF column c of the datum's ENU axis c: rot[c] (row c of rot).
                *jc =
                    row[0] * datum.rot[c][0] + row[1] * datum.rot[c][1] + row[2] * datum.rot[c][2];
            }
        }
        for row in j.iter_mut().take(2) {
            for jc in row.iter_mut() {
                *jc = jc.to_degrees();
            }
        }
        self.reference = Some((enu_m, [lat, lon, h], j));
        (lat, lon, h)
    }
}

/// A longitude in (−180°, 180°]: unchanged when it is there already (bit for bit), else moved by
/// one turn (a first-order step over the antimeridian is a small fraction of one).
pub fn wrap_lon_deg(lon_deg: f64) -> f64 {
    if lon_deg > 180.0 {
        lon_deg - 360.0
    } else if lon_deg <= -180.0 {
        lon_deg + 360.0
    } else {
        lon_deg
    }
}

/// Wrap an angle to (−π, π].
#[inline]
pub fn wrap_pi(a_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // Already in range (the common case): the remainder below would return it unchanged (a
    // float remainder is exact, and |a| < 2π), without its ~30 instructions.
    if a_rad > -PI && a_rad <= PI {
        return a_rad;
    }
    let mut a = a_rad % TAU;
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

/// ENU yaw (from East, CCW, rad) → heading from North, clockwise, degrees in [0, 360).
#[inline]
pub fn yaw_to_heading_deg(yaw_rad: f64) -> f64 {
    let h = 90.0 - yaw_rad.to_degrees();
    // In [0, 360) already: `rem_euclid` would return it unchanged (exact remainder, not negative).
    if (0.0..360.0).contains(&h) {
        return h;
    }
    let h = h.rem_euclid(360.0);
    if h >= 360.0 { 0.0 } else { h }
}

/// Heading from North, clockwise, degrees → ENU yaw (from East, CCW), rad in (−π, π].
pub fn heading_deg_to_yaw(heading_deg: f64) -> f64 {
    wrap_pi((90.0 - heading_deg).to_radians())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use proptest::prelude::*;

    /// The in-range fast paths of `wrap_pi` / `yaw_to_heading_deg` return exactly (bit for bit)
    /// what the remainder forms return, at the range ends and across them.
    #[test]
    fn angle_fast_paths_equal_the_remainder_forms() {
        use std::f64::consts::{PI, TAU};
        let wrap_ref = |a: f64| {
            let mut a = a % TAU;
            if a > PI {
                a -= TAU;
            } else if a <= -PI {
                a += TAU;
            }
            a
        };
        let heading_ref = |yaw: f64| {
            let h = (90.0 - f64::to_degrees(yaw)).rem_euclid(360.0);
            if h >= 360.0 { 0.0 } else { h }
        };
        let mut xs = vec![0.0, -0.0, PI, -PI, TAU, -TAU, f64::NAN, f64::INFINITY];
        for e in [PI, -PI, 0.5 * PI, -1.5 * PI] {
            xs.extend([e.next_down(), e, e.next_up()]);
        }
        xs.extend((-4000..=4000).map(|k| f64::from(k) * 1e-3));
        for x in xs {
            assert_eq!(wrap_pi(x).to_bits(), wrap_ref(x).to_bits(), "wrap_pi({x})");
            let (h, r) = (yaw_to_heading_deg(x), heading_ref(x));
            assert!(
                h.to_bits() == r.to_bits() || (h.is_nan() && r.is_nan()),
                "heading({x})"
            );
        }
    }

    /// Published point: RTKLIB / NIMA convention check. The equator-prime meridian point is
    /// (a, 0, 0); the north pole is (0, 0, b).
    #[test]
    fn published_points() {
        let p = geodetic_to_ecef(0.0, 0.0, 0.0);
        assert_abs_diff_eq!(p[0], 6_378_137.0, epsilon = 1e-6);
        assert_abs_diff_eq!(p[1], 0.0, epsilon = 1e-6);
        let p = geodetic_to_ecef(90.0, 0.0, 0.0);
        assert_abs_diff_eq!(p[2], 6_356_752.314_245, epsilon = 1e-3);
        // Vectors from protocols.md §5.4 (computed from the RTKLIB formulas; the second is
        // cross-checked there against a NovAtel BESTXYZ of the same receiver).
        let cases = [
            (
                32.59535912622,
                -85.29567789741,
                170.7777,
                [441_145.588_8, -5_360_805.747_2, 3_416_329.288_8],
                1e-3,
            ),
            (
                51.11636418888,
                -114.03832502118,
                1048.6808,
                [-1_634_531.288938, -3_664_618.438283, 4_942_497.547746],
                1e-5,
            ),
        ];
        for (lat, lon, h, xyz, tol) in cases {
            let p = geodetic_to_ecef(lat, lon, h);
            for i in 0..3 {
                assert_abs_diff_eq!(p[i], xyz[i], epsilon = tol);
            }
        }
    }

    #[test]
    fn enu_axes() {
        let d = Datum::new(48.0, 11.0, 500.0);
        // 0.001° north is ≈ 111.2 m north and nothing east.
        let enu = d.geodetic_to_enu(48.001, 11.0, 500.0);
        assert_abs_diff_eq!(enu[0], 0.0, epsilon = 1e-6);
        assert_abs_diff_eq!(enu[1], 111.2, epsilon = 0.2);
        // 0.001° east at 48° is ≈ 74.6 m east.
        let enu = d.geodetic_to_enu(48.0, 11.001, 500.0);
        assert_abs_diff_eq!(enu[0], 74.6, epsilon = 0.2);
        assert_abs_diff_eq!(enu[1], 0.0, epsilon = 1e-3);
    }

    #[test]
    fn heading_conventions() {
        assert_abs_diff_eq!(yaw_to_heading_deg(0.0), 90.0); // facing East
        assert_abs_diff_eq!(yaw_to_heading_deg(std::f64::consts::FRAC_PI_2), 0.0); // North
        assert_abs_diff_eq!(yaw_to_heading_deg(-std::f64::consts::FRAC_PI_2), 180.0); // South
        assert_abs_diff_eq!(heading_deg_to_yaw(270.0), std::f64::consts::PI); // West
        assert_abs_diff_eq!(wrap_pi(3.0 * std::f64::consts::PI), std::f64::consts::PI);
        assert_abs_diff_eq!(wrap_pi(-std::f64::consts::PI), std::f64::consts::PI);
    }

    /// A track over the north pole (from a stored state at 89.9995°) and one over the
    /// antimeridian: latitudes never pass 90°, longitudes stay in (−180°, 180°], and every point
    /// is the exact conversion's within 1 mm.
    #[test]
    fn geodetic_track_over_the_pole_and_the_antimeridian() {
        // (datum, step, sign of the last longitude: over the pole to 180°, over the antimeridian
        // to −179.99…°)
        for (lat, lon, step, sign) in [
            (89.9995, 0.0, [0.0, 10.0], 1.0),
            (10.0, 179.9999, [10.0, 0.0], -1.0),
        ] {
            let d = Datum::new(lat, lon, 0.0);
            let mut track = GeodeticTrack::default();
            let mut last_lon = 0.0;
            for k in 0..40 {
                let p = [step[0] * f64::from(k), step[1] * f64::from(k), 0.0];
                let (la, lo, h) = track.to_geodetic(&d, p);
                last_lon = lo;
                assert!((-90.0..=90.0).contains(&la), "lat {la} at {p:?}");
                assert!(lo > -180.0 && lo <= 180.0, "lon {lo} at {p:?}");
                let back = d.geodetic_to_enu(la, lo, h);
                let err = (0..3).map(|i| (back[i] - p[i]).abs()).fold(0.0, f64::max);
                assert!(err < 1e-3, "{err} m at {p:?}");
            }
            assert!(last_lon * sign > 179.0, "crossed: {last_lon}");
        }
        assert_eq!(wrap_lon_deg(180.0), 180.0);
        assert_eq!(wrap_lon_deg(-180.0), 180.0);
        assert_eq!(wrap_lon_deg(180.25), 180.25 - 360.0);
    }

    proptest! {
        #[test]
        fn geodetic_track_matches_exact(lat in -70.0f64..70.0, lon in -180.0f64..180.0,
                                        e in -5000.0f64..5000.0, n in -5000.0f64..5000.0,
                                        de in -50.0f64..50.0, dn in -35.0f64..35.0) {
            let d = Datum::new(lat, lon, 100.0);
            let mut track = GeodeticTrack::default();
            track.to_geodetic(&d, [e, n, 3.0]);
            let p = [e + de, n + dn, 3.5];
            let (la, lo, h) = track.to_geodetic(&d, p);
            let back = d.geodetic_to_enu(la, lo, h);
            // Second-order residual d²/(2R) with d ≤ 61 m: ≤ 0.3 mm; allow 1 mm.
            prop_assert!((back[0] - p[0]).abs() < 1e-3 && (back[1] - p[1]).abs() < 1e-3 && (back[2] - p[2]).abs() < 1e-3,
                "{back:?} vs {p:?}");
        }

        #[test]
        fn geodetic_ecef_round_trip(lat in -89.9f64..89.9, lon in -180.0f64..180.0, h in -100.0f64..10_000.0) {
            let (la, lo, hh) = ecef_to_geodetic(geodetic_to_ecef(lat, lon, h));
            prop_assert!((la - lat).abs() < 1e-9);
            prop_assert!((wrap_pi((lo - lon).to_radians())).abs() < 1e-9);
            prop_assert!((hh - h).abs() < 1e-4);
        }

        #[test]
        fn enu_round_trip(lat in -80.0f64..80.0, lon in -180.0f64..180.0,
                          e in -5000.0f64..5000.0, n in -5000.0f64..5000.0, u in -50.0f64..50.0) {
            let d = Datum::new(lat, lon, 100.0);
            let (la, lo, h) = d.enu_to_geodetic([e, n, u]);
            let back = d.geodetic_to_enu(la, lo, h);
            prop_assert!((back[0] - e).abs() < 1e-4 && (back[1] - n).abs() < 1e-4 && (back[2] - u).abs() < 1e-4);
        }

        #[test]
        fn heading_yaw_inverse(h in 0.0f64..359.999) {
            let back = yaw_to_heading_deg(heading_deg_to_yaw(h));
            prop_assert!((back - h).abs() < 1e-9);
        }
    }
}
