//! The engine's side of the adaptive noise estimation ([`crate::adaptive`]): where the gated
//! innovations are taken from and where the adapted factors go. Extended mode with
//! `adaptive.enabled` only; paper mode never builds the stage, so its output is as printed.
//!
//! - accepted GNSS fix (`supervisor::extended_fix`, outside staged re-acquisition) → GNSS white
//!   and correlated factors → the position filter's fix variance split;
//! - zero-velocity window (`supervisor::detect_zero_velocity`, before the bias update) → gyro
//!   ARW factor → the heading filter's angle noise, and the bias-σ floor;
//! - accepted GNSS-speed comparison (`measurements::scale_update`) → odometer factor → the speed
//!   filter's R;
//! - odometer sample with the mean IMU acceleration (`measurements::on_odometer`) → accelerometer
//!   factor → the speed filter's R_aa.

use nalgebra::Matrix2;

use crate::adaptive::{AcceptedFix, AdaptiveNoise, Limits, NoiseScales, OdometerSample};
use crate::config::Config;
use crate::gyro::HeadingSource;

use super::Engine;

/// The estimators, the switches and the factors in use.
#[derive(Debug, Clone)]
pub(super) struct AdaptiveStage {
    est: AdaptiveNoise,
    gnss: bool,
    gyro: bool,
    odometer: bool,
    accel: bool,
    /// End of the last zero-velocity window (a window starting there is of the same stop), s.
    last_window_end_s: f64,
    pub current: NoiseScales,
}

impl AdaptiveStage {
    /// The stage for this configuration, or None (paper mode, or `adaptive.enabled = false`).
    pub fn new(cfg: &Config, extended: bool) -> Option<Self> {
        let a = &cfg.adaptive;
        if !(extended && a.enabled) {
            return None;
        }
        Some(Self {
            est: AdaptiveNoise::new(Limits::of(cfg)),
            gnss: a.gnss,
            gyro: a.gyro,
            odometer: a.odometer,
            accel: a.accel,
            last_window_end_s: f64::NAN,
            current: NoiseScales::default(),
        })
    }
}

/// The configured ARW (rad/√s) and initial bias σ (rad/s) of the gyro in use.
fn gyro_noise(cfg: &Config, source: HeadingSource) -> (f64, f64) {
    match source {
        HeadingSource::Fog => (cfg.fog.arw_rad_per_sqrt_s, cfg.fog.bias_initial_sigma_radps),
        _ => (
            cfg.imu.gyro_arw_rad_per_sqrt_s,
            cfg.heading.bias_initial_sigma_radps,
        ),
    }
}

impl Engine {
    /// A fix passed the gate (not in staging): GNSS estimators, then the fix variance split.
    pub(super) fn adapt_on_fix(&mut self, r: &Matrix2<f64>) {
        let Some(inn) = self.position.kf.take_innovation() else {
            return;
        };
        let Some(a) = self.adapt.as_mut().filter(|a| a.gnss) else {
            return;
        };
        let u = [0, 1].map(|i| inn.nu_m[i] / inn.s_m2[(i, i)].max(f64::MIN_POSITIVE).sqrt());
        a.est.on_fix(AcceptedFix {
            t_s: inn.t_s,
            e_m: [inn.fix_minus_dr_m[0], inn.fix_minus_dr_m[1]],
            r_m2: [r[(0, 0)], r[(1, 1)]],
            u,
        });
        let s = a.est.scales(1.0);
        a.current.gnss_white = s.gnss_white;
        a.current.gnss_corr = s.gnss_corr;
        self.position
            .kf
            .set_noise_var_scales(s.gnss_white.powi(2), s.gnss_corr.powi(2));
    }

    /// Staged re-acquisition or an outage: no fix pair spans it.
    pub(super) fn adapt_break_fixes(&mut self) {
        if let Some(a) = self.adapt.as_mut() {
            a.est.break_fix_chain();
        }
    }

    /// A zero-velocity window from `t0` to `t` with raw rate `rate_radps`, before the bias update.
    pub(super) fn adapt_on_zupt(&mut self, t0: f64, t: f64, rate_radps: f64) {
        let source = self.heading.raw().source();
        let (arw, bias0) = gyro_noise(&self.cfg, source);
        let Some(a) = self.adapt.as_mut().filter(|a| a.gyro) else {
            return;
        };
        let kf = self.heading.kf_mut();
        let same_stop = a.last_window_end_s == t0;
        a.last_window_end_s = t;
        a.est
            .on_zupt_window(t, rate_radps, t - t0, kf.bias_radps(), arw, same_stop);
        let s = a.est.scales(bias0);
        a.current.gyro_arw = s.gyro_arw;
        a.current.gyro_bias = s.gyro_bias;
        kf.set_q_angle((s.gyro_arw * arw).powi(2));
        kf.floor_bias_var((s.gyro_bias * bias0).powi(2));
    }

    /// The heading filter switched gyro (its noise model was reset to the configured one).
    pub(super) fn adapt_gyro_changed(&mut self) {
        if let Some(a) = self.adapt.as_mut() {
            a.est.reset_gyro();
            a.current.gyro_arw = 1.0;
            a.current.gyro_bias = 1.0;
        }
    }

    /// An accepted GNSS-speed comparison at `t`: `d_mps` = v_GNSS − k·v_odo, `var_gnss` its GNSS
    /// variance, `weight` the odometer interpolation weight, `v_mps` the speed.
    pub(super) fn adapt_on_speed(
        &mut self,
        t: f64,
        d_mps: f64,
        var_gnss: f64,
        weight: f64,
        v_mps: f64,
    ) {
        let r_vv = self.speed.kf().configured_measurement_noise(v_mps)[(0, 0)];
        let Some(a) = self.adapt.as_mut().filter(|a| a.odometer) else {
            return;
        };
        a.est.on_speed_comparison(t, d_mps, var_gnss, r_vv * weight);
        let s = a.est.scales(1.0);
        a.current.odometer = s.odometer;
        self.speed.kf_mut().set_odometer_sigma_scale(s.odometer);
    }

    /// An odometer sample at `t`: calibrated speed `v_mps`, mean IMU acceleration since the
    /// previous one `a_mps2` over `dt_s`; `usable` when moving and not slipping.
    pub(super) fn adapt_on_odometer(
        &mut self,
        t: f64,
        v_mps: f64,
        a_mps2: Option<f64>,
        dt_s: f64,
        usable: bool,
    ) {
        if !self.adapt.as_ref().is_some_and(|a| a.accel) {
            return;
        }
        let r = self.speed.kf().configured_measurement_noise(v_mps);
        let Some(a) = self.adapt.as_mut() else { return };
        a.est.on_odometer(OdometerSample {
            t_s: t,
            v_mps,
            a_mps2,
            dt_s,
            r_vv: r[(0, 0)],
            r_aa: r[(1, 1)],
            usable,
        });
        let s = a.est.scales(1.0);
        a.current.accel = s.accel;
        self.speed.kf_mut().set_accel_sigma_scale(s.accel);
    }

    /// The factors in use (all 1 without the stage).
    pub(super) fn adapted_scales(&self) -> NoiseScales {
        self.adapt
            .as_ref()
            .map_or_else(NoiseScales::default, |a| a.current)
    }
}
