//! Route geometry: the scenario's legs laid out along the arc length `s` of the road.
//!
//! Straights and turns become [`Piece`]s with a curvature profile `κ(s)`; stops become
//! [`StopPoint`]s at the arc length where they happen. A turn of angle θ on radius R with ramp
//! length r has a trapezoidal curvature profile (ramp up over r, plateau, ramp down over r), whose
//! integral is θ exactly: plateau length `R|θ| − r`, total length `R|θ| + r`.

use crate::scenario::{Leg, LegKind, Scenario, Zone};

/// A stretch of road with constant properties.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// Arc length at its start, m.
    pub s0_m: f64,
    /// Length, m.
    pub len_m: f64,
    /// Peak curvature, 1/m, signed (left positive); 0 for straights.
    pub kappa_max_per_m: f64,
    /// Curvature ramp length, m.
    pub ramp_m: f64,
    /// Target speed, m/s (already limited by the lateral-acceleration limit on turns).
    pub speed_mps: f64,
    /// Environment.
    pub zone: Zone,
    /// Road pitch, rad.
    pub pitch_rad: f64,
    /// Slippery surface.
    pub wet: bool,
}

impl Piece {
    /// Curvature at arc length `s_m` (inside the piece), 1/m.
    pub fn kappa_at(&self, s_m: f64) -> f64 {
        if self.kappa_max_per_m == 0.0 {
            return 0.0;
        }
        let u = (s_m - self.s0_m).clamp(0.0, self.len_m);
        if self.ramp_m <= 0.0 {
            return self.kappa_max_per_m;
        }
        let f = (u / self.ramp_m)
            .min(1.0)
            .min((self.len_m - u) / self.ramp_m)
            .max(0.0);
        self.kappa_max_per_m * f
    }

    /// End arc length, m.
    pub fn s1_m(&self) -> f64 {
        self.s0_m + self.len_m
    }
}

/// A place to stop and wait.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopPoint {
    /// Arc length, m.
    pub s_m: f64,
    /// Waiting time, s.
    pub duration_s: f64,
}

/// The laid-out route.
#[derive(Debug, Clone)]
pub struct Route {
    /// Road pieces in order.
    pub pieces: Vec<Piece>,
    /// Stops in order (the route always ends with one).
    pub stops: Vec<StopPoint>,
}

impl Route {
    /// Lay out the scenario's legs.
    pub fn from_scenario(sc: &Scenario) -> Self {
        let mut pieces = Vec::new();
        let mut stops = Vec::new();
        let mut s = 0.0;
        for leg in &sc.route {
            match leg.kind {
                LegKind::Stop => stops.push(StopPoint {
                    s_m: s,
                    duration_s: leg.duration_s,
                }),
                LegKind::Straight | LegKind::Turn => {
                    let p = piece(leg, s, sc.vehicle.max_lat_accel_mps2);
                    s += p.len_m;
                    pieces.push(p);
                }
            }
        }
        if stops.last().is_none_or(|st| st.s_m < s) {
            stops.push(StopPoint {
                s_m: s,
                duration_s: 0.0,
            });
        }
        Self { pieces, stops }
    }

    /// Total length, m.
    pub fn length_m(&self) -> f64 {
        self.pieces.last().map_or(0.0, Piece::s1_m)
    }

    /// Index of the piece containing `s_m` (the last piece beyond the end).
    pub fn piece_index(&self, s_m: f64) -> usize {
        self.pieces
            .partition_point(|p| p.s1_m() <= s_m)
            .min(self.pieces.len().saturating_sub(1))
    }
}

fn piece(leg: &Leg, s0_m: f64, max_lat_accel_mps2: f64) -> Piece {
    let pitch_rad = (leg.grade_pct / 100.0).atan();
    match leg.kind {
        LegKind::Turn => {
            let theta = leg.angle_deg.to_radians();
            let kappa = theta.signum() / leg.radius_m;
            let v_lat = (max_lat_accel_mps2 * leg.radius_m).sqrt();
            Piece {
                s0_m,
                len_m: leg.radius_m * theta.abs() + leg.ramp_m,
                kappa_max_per_m: kappa,
                ramp_m: leg.ramp_m,
                speed_mps: leg.speed_mps.min(v_lat),
                zone: leg.zone,
                pitch_rad,
                wet: leg.wet,
            }
        }
        _ => Piece {
            s0_m,
            len_m: leg.length_m,
            kappa_max_per_m: 0.0,
            ramp_m: 0.0,
            speed_mps: leg.speed_mps,
            zone: leg.zone,
            pitch_rad,
            wet: leg.wet,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turn_curvature_integrates_to_the_angle() {
        let sc = Scenario::default_scenario();
        let r = Route::from_scenario(&sc);
        let turns: Vec<(&Leg, &Piece)> = {
            let legs: Vec<&Leg> = sc
                .route
                .iter()
                .filter(|l| l.kind != LegKind::Stop)
                .collect();
            legs.into_iter()
                .zip(r.pieces.iter())
                .filter(|(l, _)| l.kind == LegKind::Turn)
                .collect()
        };
        assert!(turns.len() >= 10);
        for (leg, p) in turns {
            let n = 20_000;
            let ds = p.len_m / n as f64;
            let integral: f64 = (0..n)
                .map(|i| p.kappa_at(p.s0_m + (i as f64 + 0.5) * ds) * ds)
                .sum();
            assert!(
                (integral - leg.angle_deg.to_radians()).abs() < 1e-6,
                "{leg:?}: {integral}"
            );
        }
        assert!(r.stops.last().unwrap().s_m == r.length_m());
    }
}
