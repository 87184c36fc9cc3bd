//! Planar kinematic vehicle driven along the route with acceleration and jerk limits.
//!
//! The state is arc length `s`, speed `v` along the road, acceleration `a`, ENU yaw `ψ`, road pitch
//! `θ` and body roll `φ`. Each 1 ms step:
//! 1. the speed limit at `s` is the smallest of the current piece's target speed and, for every
//!    slower piece or stop ahead, the braking curve `sqrt(v_ahead² + 2·a_plan·d)` with
//!    `a_plan = ½·max_decel` and `d` shortened by half a second of travel (the jerk limit needs it);
//! 2. the commanded acceleration is the braking curve's slope (feed-forward) plus a proportional
//!    speed term, clamped to the acceleration limits, and the actual acceleration follows it at no
//!    more than the jerk limit;
//! 3. `v`, `s`, `ψ += κ(s)·ds·cos θ`, `θ` (slewing towards the road grade) and the ENU position
//!    (`ds·cos θ` horizontally, `ds·sin θ` up) are integrated.
//!
//! At a stop the vehicle brakes until it is within 3 m and slower than 0.1 m/s, then stands still
//! (v = a = 0) for the stop's duration.

use crate::route::Route;
use crate::scenario::{Vehicle, Zone};

/// Kinematic truth at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Time, s.
    pub t_s: f64,
    /// Arc length driven (along the road), m.
    pub s_m: f64,
    /// East, north, up of the start point, m.
    pub enu_m: [f64; 3],
    /// Speed along the road, m/s.
    pub v_mps: f64,
    /// Acceleration along the road, m/s².
    pub a_mps2: f64,
    /// ENU yaw, rad (unwrapped: it counts whole turns).
    pub yaw_unwrapped_rad: f64,
    /// Yaw rate (ENU, about up), rad/s.
    pub yaw_rate_radps: f64,
    /// Road pitch, rad (nose up positive).
    pub pitch_rad: f64,
    /// Pitch rate, rad/s.
    pub pitch_rate_radps: f64,
    /// Body roll, rad (right side down positive).
    pub roll_rad: f64,
    /// Environment here.
    pub zone: Zone,
    /// Slippery surface here.
    pub wet: bool,
    /// Horizontal distance driven, m.
    pub dist_h_m: f64,
}

/// The driver: advances [`Kinematics`] step by step.
pub struct Driver<'a> {
    route: &'a Route,
    veh: Vehicle,
    k: Kinematics,
    next_stop: usize,
    dwell_left_s: Option<f64>,
    finished: bool,
}

impl<'a> Driver<'a> {
    /// Start at rest at the route's beginning, facing `yaw0_rad`.
    pub fn new(route: &'a Route, veh: Vehicle, yaw0_rad: f64) -> Self {
        let p0 = route.pieces.first().copied();
        Self {
            route,
            veh,
            k: Kinematics {
                t_s: 0.0,
                s_m: 0.0,
                enu_m: [0.0; 3],
                v_mps: 0.0,
                a_mps2: 0.0,
                yaw_unwrapped_rad: yaw0_rad,
                yaw_rate_radps: 0.0,
                pitch_rad: p0.map_or(0.0, |p| p.pitch_rad),
                pitch_rate_radps: 0.0,
                roll_rad: 0.0,
                zone: p0.map_or(Zone::Open, |p| p.zone),
                wet: p0.is_some_and(|p| p.wet),
                dist_h_m: 0.0,
            },
            next_stop: 0,
            dwell_left_s: None,
            finished: route.pieces.is_empty(),
        }
    }

    /// Current state.
    pub fn state(&self) -> &Kinematics {
        &self.k
    }

    /// True once the last stop has been served.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Speed limit at arc length `s` (targets ahead, braking curves).
    fn speed_limit(&self, s: f64, v: f64) -> f64 {
        let a_plan = 0.5 * self.veh.max_decel_mps2;
        let r = self.route;
        let i = r.piece_index(s);
        let mut lim = r.pieces[i].speed_mps;
        let stop_s = r
            .stops
            .get(self.next_stop)
            .map_or(f64::INFINITY, |st| st.s_m);
        let curve = |v_ahead: f64, d: f64| {
            (v_ahead * v_ahead + 2.0 * a_plan * (d - 0.5 * v).max(0.0)).sqrt()
        };
        for p in &r.pieces[i + 1..] {
            if p.s0_m >= stop_s || p.s0_m - s > 400.0 {
                break;
            }
            lim = lim.min(curve(p.speed_mps, p.s0_m - s));
        }
        if stop_s.is_finite() {
            lim = lim.min(curve(0.0, stop_s - s));
        }
        lim
    }

    /// Advance by `dt_s`.
    pub fn step(&mut self, dt_s: f64) {
        let veh = self.veh;
        let k = &mut self.k;
        k.t_s += dt_s;
        if self.finished {
            k.v_mps = 0.0;
            k.a_mps2 = 0.0;
            k.yaw_rate_radps = 0.0;
            k.pitch_rate_radps = 0.0;
            return;
        }
        if let Some(left) = self.dwell_left_s.as_mut() {
            *left -= dt_s;
            k.v_mps = 0.0;
            k.a_mps2 = 0.0;
            k.yaw_rate_radps = 0.0;
            k.pitch_rate_radps = 0.0;
            k.roll_rad = 0.0;
            if *left <= 0.0 {
                self.dwell_left_s = None;
                self.next_stop += 1;
                if self.next_stop >= self.route.stops.len() {
                    self.finished = true;
                }
            }
            return;
        }
        let (s, v) = (self.k.s_m, self.k.v_mps);
        // Feed-forward: slope of the limit along the path over 50 ms of travel.
        let lim = self.speed_limit(s, v);
        let lim_ahead = self.speed_limit(s + v.max(0.5) * 0.05, v);
        let a_ff = ((lim_ahead - lim) / 0.05).clamp(-veh.max_decel_mps2, 0.0);
        let a_cmd = (a_ff + veh.speed_gain_per_s * (lim - v))
            .clamp(-veh.max_decel_mps2, veh.max_accel_mps2);
        let k = &mut self.k;
        let da = (a_cmd - k.a_mps2).clamp(-veh.max_jerk_mps3 * dt_s, veh.max_jerk_mps3 * dt_s);
        k.a_mps2 += da;
        let mut v_new = k.v_mps + k.a_mps2 * dt_s;
        if v_new < 0.0 {
            v_new = 0.0;
            k.a_mps2 = k.a_mps2.max(0.0);
        }
        let ds = 0.5 * (k.v_mps + v_new) * dt_s;
        k.v_mps = v_new;
        let p = self.route.pieces[self.route.piece_index(k.s_m + 0.5 * ds)];
        let kappa = p.kappa_at(k.s_m + 0.5 * ds);
        // Pitch slews towards the road grade.
        let max_dp = veh.max_pitch_change_rad_per_m * ds;
        let dp = (p.pitch_rad - k.pitch_rad).clamp(-max_dp, max_dp);
        let pitch_mid = k.pitch_rad + 0.5 * dp;
        k.pitch_rad += dp;
        k.pitch_rate_radps = dp / dt_s;
        let ds_h = ds * pitch_mid.cos();
        let dyaw = kappa * ds_h;
        let yaw_mid = k.yaw_unwrapped_rad + 0.5 * dyaw;
        k.yaw_unwrapped_rad += dyaw;
        k.yaw_rate_radps = dyaw / dt_s;
        k.enu_m[0] += ds_h * yaw_mid.cos();
        k.enu_m[1] += ds_h * yaw_mid.sin();
        k.enu_m[2] += ds * pitch_mid.sin();
        k.s_m += ds;
        k.dist_h_m += ds_h;
        // Body roll from lateral acceleration (a left turn rolls the right side down: positive).
        k.roll_rad = (veh.roll_per_lat_accel_deg * k.v_mps * k.yaw_rate_radps).to_radians();
        k.zone = p.zone;
        k.wet = p.wet;
        // Arrived at the stop?
        if let Some(st) = self.route.stops.get(self.next_stop)
            && st.s_m - k.s_m < 3.0
            && k.v_mps < 0.1
        {
            k.v_mps = 0.0;
            k.a_mps2 = 0.0;
            self.dwell_left_s = Some(st.duration_s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    /// Drive the whole default route: limits hold, every stop is served, the route is covered.
    #[test]
    fn drives_the_default_route_within_limits() {
        let sc = Scenario::default_scenario();
        let route = Route::from_scenario(&sc);
        let mut d = Driver::new(&route, sc.vehicle, 0.0);
        let dt = 0.001;
        let (mut max_v, mut max_a, mut min_a, mut max_j) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut prev_a, mut prev_v) = (0.0, 0.0);
        let mut steps = 0u64;
        while !d.finished() && steps < 3_000_000 {
            d.step(dt);
            let k = d.state();
            max_v = max_v.max(k.v_mps);
            max_a = max_a.max(k.a_mps2);
            min_a = min_a.min(k.a_mps2);
            // Jerk is limited while driving; the instant of stopping (v clamps to 0) is a real step.
            if k.v_mps > 0.2 && prev_v > 0.2 {
                max_j = max_j.max(((k.a_mps2 - prev_a) / dt).abs());
            }
            prev_a = k.a_mps2;
            prev_v = k.v_mps;
            steps += 1;
        }
        let k = d.state();
        assert!(d.finished(), "route not finished after {} s", k.t_s);
        assert!(max_v <= 20.0 && max_v > 15.0, "max speed {max_v}");
        assert!(
            max_a <= sc.vehicle.max_accel_mps2 + 1e-9 && min_a >= -sc.vehicle.max_decel_mps2 - 1e-9
        );
        assert!(max_j <= sc.vehicle.max_jerk_mps3 + 1e-6, "jerk {max_j}");
        assert!(
            (k.s_m - route.length_m()).abs() < 3.0,
            "s {} of {}",
            k.s_m,
            route.length_m()
        );
        assert!(k.t_s >= 600.0, "duration {} s", k.t_s);
        assert!(k.dist_h_m >= 4000.0, "distance {} m", k.dist_h_m);
    }
}
