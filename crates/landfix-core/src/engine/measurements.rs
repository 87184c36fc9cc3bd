//! How each released measurement enters the cascade: odometer and IMU → speed KF (eqs. (1)–(7)),
//! gyros → raw heading, GNSS course and absolute heading → heading KF (eq. (9)), GNSS position →
//! position KF (eq. (11), through the supervisor), GNSS speed → odometer scale and speed KF.

use nalgebra::{Matrix2, Vector2};

use crate::geodesy::{Datum, GRAVITY_MPS2, heading_deg_to_yaw, wrap_pi};
use crate::gyro::vertical_rate_sc;
use crate::heading_kf::Update;
use crate::odometer_scale::Motion;
use crate::position_kf::FixOutcome;
use crate::sample::{GnssFix, ImuSample, SensorData, SensorKind};

use super::Engine;
use super::cascade::GnssSpeed;

/// Chi-square gate for the odometer-scale speed comparison (1 dof, 99.9 %).
const SPEED_GATE_CHI2: f64 = 10.83;
/// Wheel-slip detection (extended): time constant of the mean GNSS − odometer speed, s; without a
/// comparison for `SLIP_MEMORY_S` the odometer is trusted again; a slip is taken as correlated
/// over this many odometer samples when turned into an odometer variance.
const SLIP_TIME_CONSTANT_S: f64 = 0.5;
pub(super) const SLIP_MEMORY_S: f64 = 1.0;
const SLIP_CORRELATED_SAMPLES: f64 = 10.0;
/// A slip counts beyond twice the mean's own noise: m² − (2σ)².
const SLIP_THRESHOLD_SIGMA2: f64 = 4.0;
/// Smallest cos θ·cos φ used to correct for the slope (60°): the FOG tilt factor is capped at 2
/// and the GNSS speed along the slope at twice the horizontal one.
const MIN_TILT_COS: f64 = 0.5;
/// Below this raw odometer speed the GNSS/odometer ratio is dominated by noise, m/s.
const SCALE_MIN_ODOMETER_MPS: f64 = 0.5;
/// The speed filter says the vehicle reverses below this, m/s: the course then points backwards.
const REVERSING_BELOW_MPS: f64 = -0.5;
/// Smallest PDOP believed (a perfect geometry gives about 1; smaller is a receiver artefact).
const MIN_PDOP: f64 = 0.5;
/// Vertical σ from the horizontal one when the receiver gives none (VDOP ≈ 1.5 HDOP for a
/// typical open-sky constellation).
pub(super) const SIGMA_UP_PER_HORIZONTAL: f64 = 1.5;

impl Engine {
    /// A released sample at its measurement time `t`.
    pub(super) fn dispatch(&mut self, t: f64, data: &SensorData) {
        match data {
            SensorData::Gnss(fix) => self.on_gnss(t, fix),
            SensorData::Dop(d) => self.position.pdop_held = Some(d.pdop),
            SensorData::Fog(f) => self.on_fog(t, f.angle_rad),
            SensorData::Imu(imu) => self.on_imu(t, imu),
            SensorData::Odometer(o) => self.on_odometer(t.max(self.speed.t_s()), o.speed_mps),
            SensorData::Heading(h) => {
                if self.cfg.heading.use_absolute_heading {
                    let sigma = h
                        .sigma_rad
                        .unwrap_or(self.cfg.heading.absolute_heading_sigma_deg.to_radians());
                    self.heading_measurement(t, h.yaw_rad, sigma * sigma, false);
                }
            }
        }
    }

    /// IMU: attitude, along-track acceleration for the speed KF, yaw rate for the raw heading.
    fn on_imu(&mut self, t: f64, imu: &ImuSample) {
        if let Some(p) = imu.pitch_rad {
            self.imu.pitch_rad = p;
        } else if self.cfg.imu.remove_gravity_with_pitch {
            // No attitude: the along-track acceleration carries g·sin(grade); no bias state.
            self.speed.kf_mut().disable_bias();
        }
        if let Some(r) = imu.roll_rad {
            self.imu.roll_rad = r;
        }
        // Extended: FOG tilt compensation with the IMU attitude (the paper mounts the FOG level
        // and ignores slopes). Computed here at the IMU rate, not per FOG sample.
        let (sin_pitch, cos_pitch) = self.imu.pitch_rad.sin_cos();
        let (sin_roll, cos_roll) = self.imu.roll_rad.sin_cos();
        if self.extended {
            self.heading
                .set_tilt_factor(1.0 / (cos_pitch * cos_roll).max(MIN_TILT_COS));
        }
        let along_track = if self.cfg.imu.remove_gravity_with_pitch {
            imu.accel_fwd_mps2 - GRAVITY_MPS2 * sin_pitch
        } else {
            imu.accel_fwd_mps2
        };
        self.imu.add_accel(along_track);
        let odo_stale = t - self.sup.seen.get(SensorKind::Odometer) > self.cfg.odometer.timeout_s;
        if odo_stale && self.speed.is_initialised() {
            // Odometer silent: short-term IMU-integrated speed (status degraded, then invalid).
            self.sup.imu_only_since_s.get_or_insert(t);
            self.speed.accel_update(t, along_track);
            self.imu.clear_accel();
        }
        let w = vertical_rate_sc(
            imu.gyro_left_radps,
            imu.gyro_up_radps,
            sin_roll,
            cos_roll,
            cos_pitch,
        );
        self.imu.rate_radps = w;
        // FOG silent → the IMU gyro takes over.
        self.heading.raw_mut().on_imu_rate(t, w);
        self.follow_gyro_source();
    }

    /// Odometer: calibrated (§3.4) and fused with the mean IMU acceleration (eq. (5)).
    fn on_odometer(&mut self, t: f64, v_raw_mps: f64) {
        self.try_restore(v_raw_mps);
        self.sup.imu_only_since_s = None;
        if t - self.odo.slip.t_s > SLIP_MEMORY_S {
            self.speed.kf_mut().set_odometer_slip_var(0.0);
        }
        let motion = self.current_motion();
        let k = if self.extended {
            self.odo.scale.coefficient(motion)
        } else {
            match motion {
                Motion::Accelerating => self.cfg.odometer.scale_accelerating,
                Motion::Decelerating => self.cfg.odometer.scale_decelerating,
                Motion::Cruising => self.cfg.odometer.scale_cruising,
            }
        };
        let v_cal = k * v_raw_mps;
        let a_imu = self.imu.take_accel();
        if self.speed.is_initialised() {
            let moving = v_raw_mps.abs() > self.cfg.odometer.stopped_speed_mps;
            let usable = moving && self.speed.kf().odometer_slip_var() == 0.0;
            let dt_s = t - self.speed.t_s();
            self.adapt_on_odometer(t, v_cal, a_imu, dt_s, usable);
        }
        self.speed.odometer_update(t, v_cal, a_imu);
        self.odo.remember(t, v_raw_mps, self.cfg.engine.history_s);
        if let Some(p) = self.odo.pending_speed
            && t >= p.t_meas_s
        {
            self.odo.pending_speed = None;
            self.scale_update(p);
        }
        self.detect_zero_velocity(t, v_raw_mps);
    }

    /// Eq. (9): fuse a reference heading `yaw_ref_rad` (ENU) measured at `t_meas`.
    pub(super) fn heading_measurement(
        &mut self,
        t_meas: f64,
        yaw_ref_rad: f64,
        var: f64,
        course: bool,
    ) {
        let t_now = self.sched.t_s();
        let raw = self.heading.raw();
        let (raw_at, lag) = if self.extended {
            (raw.at(t_meas), (t_now - t_meas).max(0.0))
        } else {
            (raw.at(t_now), 0.0)
        };
        let z = raw_at - yaw_ref_rad;
        if !self.heading.is_initialised() {
            self.heading.kf_mut().initialise(z, var);
            // δψ was set at t_meas; carry it to now with the (zero) bias: nothing to do.
            self.position.yaw_prev_rad = self.heading.kf().heading(self.heading.raw().at(t_now));
            self.sup.heading_rejects = 0;
            return;
        }
        let gate = self.extended.then_some(self.cfg.heading.gate_chi2);
        let (u, ikh) = self.heading.kf_mut().update_angle(z, var, lag, gate);
        match u {
            Update::Accepted { .. } => {
                self.position.kf.heading_updated(&ikh);
                self.sup.heading_rejects = 0;
            }
            Update::Rejected { .. } => {
                if course {
                    self.sup.rejected.gnss_course += 1;
                }
                self.sup.heading_rejects += 1;
                if self.sup.heading_rejects >= self.cfg.heading.max_consecutive_rejections {
                    // Persistently inconsistent: the heading is lost, start again from here.
                    self.heading.kf_mut().initialise(z, var);
                    self.sup.heading_rejects = 0;
                }
            }
        }
        self.position.yaw_prev_rad = self.heading.kf().heading(self.heading.raw().at(t_now));
    }

    /// GNSS fix noise: the receiver's σ (extended, when given), else R = (PDOP·σ_UERE)²·I.
    fn gnss_r(&self, fix: &GnssFix) -> Matrix2<f64> {
        if self.extended
            && self.cfg.gnss.use_receiver_sigma
            && let (Some(se), Some(sn)) = (fix.sigma_e_m, fix.sigma_n_m)
            && se > 0.0
            && sn > 0.0
        {
            return Matrix2::new(se * se, 0.0, 0.0, sn * sn);
        }
        let pdop = fix
            .pdop
            .or(self.position.pdop_held)
            .unwrap_or(self.cfg.gnss.default_pdop)
            .max(MIN_PDOP);
        let s = pdop * self.cfg.gnss.sigma_uere_m;
        Matrix2::identity() * s * s
    }

    /// The vertical: taken from the fix (the cascade is 2-D).
    pub(super) fn hold_vertical(&mut self, up_m: f64, fix: &GnssFix, r: &Matrix2<f64>) {
        self.position.up_m = up_m;
        self.position.sigma_up_m = fix
            .sigma_u_m
            .unwrap_or(r[(0, 0)].sqrt() * SIGMA_UP_PER_HORIZONTAL);
    }

    /// A GNSS fix fans out to the three filters: position (eq. (11)), course (eq. (9)), speed.
    fn on_gnss(&mut self, t_meas: f64, fix: &GnssFix) {
        if !fix.quality.is_usable() {
            return;
        }
        if let Some(p) = fix.pdop {
            self.position.pdop_held = Some(p);
        }
        let datum = *self
            .position
            .datum
            .get_or_insert_with(|| Datum::new(fix.lat_deg, fix.lon_deg, fix.height_m));
        let enu = datum.geodetic_to_enu(fix.lat_deg, fix.lon_deg, fix.height_m);
        let z = Vector2::new(enu[0], enu[1]);
        let r = self.gnss_r(fix);
        let t_now = self.sched.t_s();
        let t_fix = if self.extended { t_meas } else { t_now };

        if !self.position.kf.is_initialised() || !self.heading.is_initialised() {
            // No heading yet, so no dead reckoning: the position is the latest fix.
            self.position.kf.initialise(t_now, z, r);
            self.sup.last_fix_s = Some(t_meas);
            self.hold_vertical(enu[2], fix, &r);
        } else if !self.extended {
            if let FixOutcome::Accepted { .. } = self.position.kf.update(t_fix, &z, &r, None) {
                self.accept_fix(t_meas, enu[2], fix, &r);
            }
        } else {
            self.extended_fix(t_meas, z, r, enu[2], fix);
        }
        self.gnss_course(t_meas, fix);
        self.gnss_speed(t_meas, fix);
    }

    /// Course → heading filter (eq. (9)), only when moving.
    fn gnss_course(&mut self, t_meas: f64, fix: &GnssFix) {
        let (Some(course_deg), Some(v)) = (fix.course_deg, fix.speed_mps) else {
            return;
        };
        let h = &self.cfg.heading;
        let min_v = if self.heading.is_initialised() {
            h.min_speed_for_course_mps
        } else {
            h.init_min_speed_mps
        };
        if v >= min_v && v > 0.0 {
            let mut yaw = heading_deg_to_yaw(course_deg);
            if self.speed.v_mps() < REVERSING_BELOW_MPS {
                yaw = wrap_pi(yaw + std::f64::consts::PI);
            }
            let sv = fix.sigma_speed_mps.unwrap_or(h.course_sigma_speed_mps);
            let var = (sv / v).powi(2) + h.course_sigma_floor_deg.to_radians().powi(2);
            self.heading_measurement(t_meas, yaw, var, true);
        }
    }

    /// GNSS speed (extended) → odometer scale and speed filter.
    fn gnss_speed(&mut self, t_meas: f64, fix: &GnssFix) {
        // Odometer scale, once an odometer sample after the fix epoch brackets it (comparing
        // with a stale odometer reading biases the scale when accelerating).
        if self.extended
            && self.cfg.odometer.online_scale
            && let Some(v_gnss) = fix.speed_mps
            && v_gnss >= self.cfg.odometer.scale_min_speed_mps
        {
            let sv = fix
                .sigma_speed_mps
                .unwrap_or(self.cfg.heading.course_sigma_speed_mps);
            // GNSS speed is horizontal; the wheels measure along the slope.
            let v_along = v_gnss / self.imu.pitch_rad.cos().max(MIN_TILT_COS);
            let m = GnssSpeed {
                t_meas_s: t_meas,
                v_along_mps: v_along,
                sigma_mps: sv,
            };
            if self.odo.newest_t_s().is_some_and(|t| t >= t_meas) {
                self.scale_update(m);
            } else {
                self.odo.pending_speed = Some(m);
            }
        }
        // Speed filter, at its own epoch: with the odometer's robust update this holds the
        // speed when the wheels slip.
        if self.extended
            && self.cfg.speed.gnss_speed
            && self.speed.is_initialised()
            && let Some(v_gnss) = fix.speed_mps
            && v_gnss >= self.cfg.odometer.scale_min_speed_mps
            && self.speed.v_mps() > 0.0
        {
            let sv = fix
                .sigma_speed_mps
                .unwrap_or(self.cfg.heading.course_sigma_speed_mps);
            let v_along = v_gnss / self.imu.pitch_rad.cos().max(MIN_TILT_COS);
            let lag = self.speed.t_s() - t_meas;
            self.speed
                .kf_mut()
                .update_speed_lagged(v_along, lag, sv * sv, SPEED_GATE_CHI2);
        }
    }

    /// GNSS speed against the odometer at the fix epoch: odometer scale (§3.4) and slip.
    fn scale_update(&mut self, m: GnssSpeed) {
        let Some((v_raw, weight)) = self.odo.raw_at(m.t_meas_s) else {
            return;
        };
        if v_raw.abs() < SCALE_MIN_ODOMETER_MPS {
            return;
        }
        if self.cfg.speed.gnss_speed {
            let k = self.odo.scale.coefficient(self.current_motion());
            self.track_slip(m.t_meas_s, m.v_along_mps - k * v_raw, m.sigma_mps);
        }
        let motion = self.current_motion();
        let d = m.v_along_mps - self.odo.scale.coefficient(motion) * v_raw;
        match self
            .odo
            .scale
            .update(v_raw, m.v_along_mps, m.sigma_mps, motion, SPEED_GATE_CHI2)
        {
            Some((_, factor)) => {
                self.position.kf.scale_updated(factor);
                let v = self.speed.v_mps();
                self.adapt_on_speed(m.t_meas_s, d, m.sigma_mps * m.sigma_mps, weight, v);
            }
            None => self.sup.rejected.gnss_speed += 1,
        }
    }

    /// Wheel slip: the running mean of GNSS − odometer speed `d` beyond twice its own noise is
    /// an odometer error the calibrated R does not cover; it becomes extra odometer variance.
    fn track_slip(&mut self, t: f64, d: f64, sigma_mps: f64) {
        let s = self.odo.slip;
        let dt = t - s.t_s;
        let alpha = if dt > SLIP_MEMORY_S {
            1.0
        } else {
            1.0 - (-dt.max(0.0) / SLIP_TIME_CONSTANT_S).exp()
        };
        let kf = self.speed.kf();
        let var = sigma_mps * sigma_mps + kf.measurement_noise(kf.x()[0])[(0, 0)];
        let m = s.mean_mps + alpha * (d - s.mean_mps);
        let n = (1.0 - alpha).powi(2) * s.noise_var + alpha * alpha * var;
        self.odo.slip.mean_mps = m;
        self.odo.slip.noise_var = n;
        self.odo.slip.t_s = t.max(s.t_s);
        self.speed.kf_mut().set_odometer_slip_var(
            (m * m - SLIP_THRESHOLD_SIGMA2 * n).max(0.0) * SLIP_CORRELATED_SAMPLES,
        );
    }
}
