//! Simple baselines, evaluated in the same run as the fused estimators.
//!
//! - [`gps_only`]: every usable fix as a solution (no filtering, no gating), heading = course over
//!   ground; starts at the first fix with speed ≥ 1 m/s (before that there is no GPS heading). No
//!   output between fixes or during outages: that is the point of the comparison.
//! - [`dead_reckoning`]: odometer speed (raw, uncalibrated) and FOG heading with the paper's fixed
//!   static drift compensation, initialised once — position and course — from the first fix with
//!   speed ≥ 4 m/s, then never corrected. Output at 100 Hz.
//!
//! Both take the samples in the order given (arrival order: fixes of one receiver arrive in
//! measurement order; the odometer's ≤ 20 ms CAN latency is ignored by the dead reckoning) and
//! produce ordinary [`Solution`]s, so they are evaluated exactly like the estimators.

use landfix_core::geodesy::{Datum, heading_deg_to_yaw, wrap_pi, yaw_to_heading_deg};
use landfix_core::{Sample, SensorData, Solution, Status};

fn fill_geodetic(s: &mut Solution, datum: &Datum) {
    let (lat, lon, h) = datum.enu_to_geodetic([s.east_m, s.north_m, s.up_m]);
    s.lat_deg = lat;
    s.lon_deg = lon;
    s.height_m = h;
    s.heading_deg = yaw_to_heading_deg(s.yaw_rad);
}

/// GPS-only baseline. `sigma_uere_m`: 1σ per axis per unit PDOP when the fix has no σ of its own.
pub fn gps_only(samples: &[Sample], sigma_uere_m: f64) -> Vec<Solution> {
    let mut out = Vec::new();
    let mut g = GpsOnly::new(sigma_uere_m);
    for s in samples {
        g.push(s, &mut out);
    }
    out
}

/// [`gps_only`] one sample at a time.
#[derive(Debug, Clone)]
pub struct GpsOnly {
    sigma_uere_m: f64,
    datum: Option<Datum>,
    yaw: Option<f64>,
}

impl GpsOnly {
    /// A fresh baseline.
    pub fn new(sigma_uere_m: f64) -> Self {
        Self {
            sigma_uere_m,
            datum: None,
            yaw: None,
        }
    }

    /// Feed one sample; a usable fix (once a course is known) appends a solution.
    pub fn push(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        let sigma_uere_m = self.sigma_uere_m;
        let SensorData::Gnss(g) = &s.data else {
            return;
        };
        if !g.quality.is_usable() {
            return;
        }
        let d = *self
            .datum
            .get_or_insert_with(|| Datum::new(g.lat_deg, g.lon_deg, g.height_m));
        if let (Some(sp), Some(c)) = (g.speed_mps, g.course_deg)
            && sp >= 1.0
        {
            self.yaw = Some(heading_deg_to_yaw(c));
        }
        let Some(y) = self.yaw else { return };
        let [e, n, u] = d.geodetic_to_enu(g.lat_deg, g.lon_deg, g.height_m);
        let pd = g.pdop.unwrap_or(2.0);
        let se = g.sigma_e_m.unwrap_or(pd * sigma_uere_m);
        let sn = g.sigma_n_m.unwrap_or(pd * sigma_uere_m);
        let mut sol = Solution {
            t_s: s.t_meas_s,
            east_m: e,
            north_m: n,
            up_m: u,
            speed_mps: g.speed_mps.unwrap_or(0.0),
            yaw_rad: y,
            sigma_east_m: se,
            sigma_north_m: sn,
            sigma_up_m: g.sigma_u_m.unwrap_or(1.6 * se),
            status: Status::GpsAided,
            odometer_scale: 1.0,
            ..Default::default()
        };
        fill_geodetic(&mut sol, &d);
        out.push(sol);
    }
}

/// Options of the dead-reckoning baseline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrOptions {
    /// FOG static drift removed from the integrated angle, rad/s (paper §3.2: −0.005 deg/s).
    pub fog_drift_radps: f64,
    /// Initialise at the first fix at least this fast, m/s (its course is the initial heading).
    pub init_min_speed_mps: f64,
    /// Output rate, Hz.
    pub output_rate_hz: f64,
    /// Position 1σ growth per metre driven (scale and heading errors), m/m.
    pub sigma_growth_per_m: f64,
}

impl Default for DrOptions {
    fn default() -> Self {
        Self {
            fog_drift_radps: (-0.005f64).to_radians(),
            init_min_speed_mps: 4.0,
            output_rate_hz: 100.0,
            sigma_growth_per_m: 0.03,
        }
    }
}

/// Dead-reckoning-only baseline (odometer + FOG), initialised at the first fast-enough fix.
pub fn dead_reckoning(samples: &[Sample], opt: &DrOptions) -> Vec<Solution> {
    let mut out = Vec::new();
    let mut dr = DeadReckoning::new(opt);
    for s in samples {
        dr.push(s, &mut out);
    }
    out
}

/// [`dead_reckoning`] one sample at a time.
#[derive(Debug, Clone)]
pub struct DeadReckoning {
    opt: DrOptions,
    datum: Option<Datum>,
    /// State once initialised: (t, e, n, yaw_offset, dist); yaw = fog + offset − drift·t.
    st: Option<(f64, f64, f64, f64, f64)>,
    fog_prev: Option<f64>,
    fog_unwrapped: f64,
    fog_t: f64,
    speed: f64,
    sigma0: f64,
    dt_out: f64,
    next_out: f64,
}

impl DeadReckoning {
    /// A fresh baseline.
    pub fn new(opt: &DrOptions) -> Self {
        Self {
            opt: *opt,
            datum: None,
            st: None,
            fog_prev: None,
            fog_unwrapped: 0.0,
            fog_t: 0.0,
            speed: 0.0,
            sigma0: 1.0,
            dt_out: 1.0 / opt.output_rate_hz,
            next_out: f64::NAN,
        }
    }

    /// Feed one sample; a FOG sample on the output grid appends a solution.
    pub fn push(&mut self, s: &Sample, out: &mut Vec<Solution>) {
        let opt = self.opt;
        match s.data {
            SensorData::Fog(f) => {
                if let Some(p) = self.fog_prev {
                    self.fog_unwrapped += wrap_pi(f.angle_rad - p);
                }
                self.fog_prev = Some(f.angle_rad);
                let t = s.t_meas_s;
                let speed = self.speed;
                let dt_out = self.dt_out;
                if let Some((t0, e, n, off, dist)) = self.st.as_mut() {
                    let dt = t - *t0;
                    if dt > 0.0 {
                        let yaw = self.fog_unwrapped + *off - opt.fog_drift_radps * t;
                        *e += speed * dt * yaw.cos();
                        *n += speed * dt * yaw.sin();
                        *dist += speed.abs() * dt;
                        *t0 = t;
                    }
                    if t + 1e-9 >= self.next_out {
                        self.next_out += dt_out
                            * ((t + 1e-9 - self.next_out) / dt_out).floor().max(0.0)
                            + dt_out;
                        let yaw = self.fog_unwrapped + *off - opt.fog_drift_radps * t;
                        let sig = self.sigma0.hypot(opt.sigma_growth_per_m * *dist);
                        let mut sol = Solution {
                            t_s: t,
                            east_m: *e,
                            north_m: *n,
                            speed_mps: speed,
                            yaw_rad: wrap_pi(yaw),
                            sigma_east_m: sig,
                            sigma_north_m: sig,
                            status: Status::DeadReckoning,
                            odometer_scale: 1.0,
                            ..Default::default()
                        };
                        if let Some(d) = self.datum.as_ref() {
                            fill_geodetic(&mut sol, d);
                        }
                        out.push(sol);
                    }
                }
                self.fog_t = t;
            }
            SensorData::Odometer(o) => self.speed = o.speed_mps,
            SensorData::Gnss(g)
                if self.st.is_none() && g.quality.is_usable() && self.fog_prev.is_some() =>
            {
                if let (Some(sp), Some(c)) = (g.speed_mps, g.course_deg)
                    && sp >= opt.init_min_speed_mps
                {
                    let d = Datum::new(g.lat_deg, g.lon_deg, g.height_m);
                    let yaw0 = heading_deg_to_yaw(c);
                    let off = yaw0 - self.fog_unwrapped + opt.fog_drift_radps * self.fog_t;
                    self.sigma0 = g.sigma_e_m.unwrap_or(g.pdop.unwrap_or(2.0) * 0.5);
                    self.st = Some((self.fog_t, 0.0, 0.0, off, 0.0));
                    self.datum = Some(d);
                    self.next_out = (self.fog_t / self.dt_out).ceil() * self.dt_out;
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use landfix_core::{FogAngle, GnssFix, OdometerSpeed};

    /// Straight east at 10 m/s: DR integrates exactly; GPS-only echoes the fixes.
    #[test]
    fn straight_line() {
        let d = Datum::new(40.0, 116.0, 50.0);
        let mut samples = Vec::new();
        for k in 0..=10_000 {
            let t = k as f64 * 0.001;
            // Drift-compensated FOG: the angle carries the drift the DR removes.
            let drift = (-0.005f64).to_radians() * t;
            samples.push(Sample::at(
                t,
                SensorData::Fog(FogAngle {
                    angle_rad: wrap_pi(1.0 + drift),
                }),
            ));
            if k % 100 == 0 {
                samples.push(Sample::at(
                    t,
                    SensorData::Odometer(OdometerSpeed { speed_mps: 10.0 }),
                ));
            }
            if k % 50 == 0 {
                let (lat, lon, h) = d.enu_to_geodetic([10.0 * t, 0.0, 0.0]);
                let mut g = GnssFix::position(lat, lon, h);
                g.speed_mps = Some(10.0);
                g.course_deg = Some(90.0);
                g.pdop = Some(1.5);
                samples.push(Sample::at(t, SensorData::Gnss(g)));
            }
        }
        let gps = gps_only(&samples, 0.5);
        assert_eq!(gps.len(), 201);
        assert!((gps[0].sigma_east_m - 0.75).abs() < 1e-12);
        let dr = dead_reckoning(&samples, &DrOptions::default());
        assert!(dr.len() >= 999, "{}", dr.len());
        let last = dr.last().unwrap();
        let [e, n, _] = d.geodetic_to_enu(last.lat_deg, last.lon_deg, last.height_m);
        assert!((e - 100.0).abs() < 0.02 && n.abs() < 0.02, "{e} {n}");
        assert!(last.yaw_rad.abs() < 1e-9);
    }
}
