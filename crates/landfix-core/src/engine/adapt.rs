//! The adaptive stage ([`crate::adaptive`]): takes innovations from the other stages, returns
//! the noise factors they apply to their own filters. Extended mode with `adaptive.enabled`
//! only; in paper mode the stage is built empty, every call returns nothing and the output is as
//! printed.
//!
//! - accepted GNSS fix (position stage, gated, outside staged re-acquisition) → GNSS white and
//!   correlated factors → the position filter's fix variance split ([`Adapt::on_fix`]);
//! - zero-velocity window (heading stage, before the bias update) → gyro ARW factor and
//!   bias-σ floor → the heading filter ([`Adapt::on_zupt`]);
//! - accepted GNSS-speed comparison (speed stage) → odometer factor → the speed filter's R
//!   ([`Adapt::on_speed`]);
//! - odometer sample with the mean IMU acceleration (speed stage) → accelerometer factor → the
//!   speed filter's R_aa ([`Adapt::on_odometer`]).

use nalgebra::Matrix2;

use crate::adaptive::{
    AcceptedFix, AdaptiveNoise, Limits, NoiseScales, OdometerSample, SlowGnssError,
};
use crate::config::{Config, Mode};
use crate::position_kf::FixInnovation;

/// The estimators, the switches and the factors in use.
#[derive(Debug, Clone)]
struct Estimators {
    est: AdaptiveNoise,
    /// The correlated GNSS error's size from the fix-minus-dead-reckoning series.
    slow: SlowGnssError,
    /// Bounds of the correlated factor.
    corr_bounds: (f64, f64),
    gnss: bool,
    gyro: bool,
    odometer: bool,
    accel: bool,
    /// A GNSS fix has been accepted (the odometer is then judged against GNSS speed only).
    fix_seen: bool,
    /// The odometer factor in use comes from the odometer's own white noise.
    odometer_from_white: bool,
    /// End of the last zero-velocity window (a window starting there is of the same stop), s.
    last_window_end_s: f64,
    current: NoiseScales,
}

/// Adaptive noise estimation, or nothing (paper mode, or `adaptive.enabled = false`).
#[derive(Debug, Clone)]
pub(super) struct Adapt(Option<Estimators>);

impl Adapt {
    pub fn new(cfg: &Config) -> Self {
        let a = &cfg.adaptive;
        if !(cfg.mode == Mode::Extended && a.enabled) {
            return Self(None);
        }
        Self(Some(Estimators {
            est: AdaptiveNoise::new(Limits::of(cfg)),
            slow: SlowGnssError::new(
                cfg.gnss.correlated_fraction.powi(2),
                cfg.gnss.correlation_time_s,
                a.time_constant_s,
            ),
            corr_bounds: (a.min_scale.max(1.0), a.max_scale.max(1.0)),
            gnss: a.gnss,
            gyro: a.gyro,
            odometer: a.odometer,
            accel: a.accel,
            fix_seen: false,
            odometer_from_white: false,
            last_window_end_s: f64::NAN,
            current: NoiseScales::default(),
        }))
    }

    /// The factors in use (all 1 without the stage).
    #[inline]
    pub fn scales(&self) -> NoiseScales {
        self.0
            .as_ref()
            .map_or_else(NoiseScales::default, |a| a.current)
    }

    /// A fix passed the gate (not in staging) with innovation `inn` and noise `r`: the GNSS
    /// estimators; returns the (white, correlated) σ factors.
    pub fn on_fix(&mut self, inn: &FixInnovation, r: &Matrix2<f64>) -> Option<(f64, f64)> {
        let a = self.0.as_mut()?;
        a.fix_seen = true;
        if !a.gnss {
            return None;
        }
        let u = [0, 1].map(|i| inn.nu_m[i] / inn.s_m2[(i, i)].max(f64::MIN_POSITIVE).sqrt());
        let fix = AcceptedFix {
            t_s: inn.t_s,
            e_m: [inn.fix_minus_dr_m[0], inn.fix_minus_dr_m[1]],
            r_m2: [r[(0, 0)], r[(1, 1)]],
            u,
        };
        a.est.on_fix(fix);
        let s = a.est.scales(1.0);
        let corr_in_use = a.current.gnss_corr;
        a.slow
            .on_fix(&fix, s.gnss_white.powi(2), corr_in_use.powi(2));
        let (lo, hi) = a.corr_bounds;
        let slow = a
            .slow
            .corr2()
            .map_or(1.0, |v| v.max(0.0).sqrt().clamp(lo, hi));
        // The whiteness loop sees a correlated error the model under-states only slowly, the
        // slow-error estimate sees one with a longer correlation time only in part: the larger.
        let corr = s.gnss_corr.max(slow);
        a.current.gnss_white = s.gnss_white;
        a.current.gnss_corr = corr;
        Some((s.gnss_white, corr))
    }

    /// Staged re-acquisition or an outage: no fix pair spans it.
    pub fn break_fixes(&mut self) {
        if let Some(a) = self.0.as_mut() {
            a.est.break_fix_chain();
            a.slow.break_chain();
        }
    }

    /// A zero-velocity window from `t0` to `t` with raw rate `rate_radps`, before the bias
    /// update; `bias_radps` the filter's bias, `arw` and `bias0` the configured ARW and initial
    /// bias σ of the gyro in use. Returns the (ARW, bias-σ) factors.
    pub fn on_zupt(
        &mut self,
        t0: f64,
        t: f64,
        rate_radps: f64,
        bias_radps: f64,
        arw: f64,
        bias0: f64,
    ) -> Option<(f64, f64)> {
        let a = self.0.as_mut().filter(|a| a.gyro)?;
        let same_stop = a.last_window_end_s == t0;
        a.last_window_end_s = t;
        a.est
            .on_zupt_window(t, rate_radps, t - t0, bias_radps, arw, same_stop);
        let s = a.est.scales(bias0);
        a.current.gyro_arw = s.gyro_arw;
        a.current.gyro_bias = s.gyro_bias;
        Some((s.gyro_arw, s.gyro_bias))
    }

    /// The heading filter switched gyro (its noise model was reset to the configured one).
    pub fn gyro_changed(&mut self) {
        if let Some(a) = self.0.as_mut() {
            a.est.reset_gyro();
            a.current.gyro_arw = 1.0;
            a.current.gyro_bias = 1.0;
        }
    }

    /// The odometer factor is estimated ([`Adapt::on_speed`] does something).
    #[inline]
    pub fn wants_odometer(&self) -> bool {
        self.0.as_ref().is_some_and(|a| a.odometer)
    }

    /// An accepted GNSS-speed comparison at `t`: `d_mps` = v_GNSS − k·v_odo, `var_gnss` its GNSS
    /// variance, `r_odo` the odometer's share of it (R_vv times the interpolation weight).
    /// Returns the odometer σ factor.
    pub fn on_speed(&mut self, t: f64, d_mps: f64, var_gnss: f64, r_odo: f64) -> Option<f64> {
        let a = self.0.as_mut().filter(|a| a.odometer)?;
        a.est.on_speed_comparison(t, d_mps, var_gnss, r_odo);
        let s = a.est.scales(1.0);
        a.current.odometer = s.odometer;
        Some(s.odometer)
    }

    /// The accelerometer factor is estimated ([`Adapt::on_odometer`] does something).
    #[inline]
    pub fn wants_accel(&self) -> bool {
        self.0.as_ref().is_some_and(|a| a.accel)
    }

    /// An odometer sample with the mean IMU acceleration; returns the accelerometer σ factor
    /// and, when it changes, the odometer σ factor.
    ///
    /// The odometer factor: before any GNSS fix, once an accelerometer is there (odometry + IMU
    /// only; without an accelerometer R_vv only smooths the odometer), the odometer's own white
    /// noise against its configured R_vv, deflating only (≥ 1/`max_scale`). The configured R_vv
    /// is an error budget (scale error and slip as well as noise); nothing without GNSS observes
    /// scale or slip, and the accelerometer, whose bias is learnt from this very odometer, cannot
    /// correct them either: there R_vv only decides how much the speed follows an accelerometer
    /// of unknown noise and bias instead of the wheels, and the wheels' short-term noise is
    /// measurable from themselves. With GNSS the GNSS-speed comparisons set it
    /// ([`Adapt::on_speed`]); the first fix restores the configured value.
    pub fn on_odometer(&mut self, sample: OdometerSample) -> Option<(f64, Option<f64>)> {
        let a = self.0.as_mut().filter(|a| a.accel)?;
        a.est.on_odometer(sample);
        let s = a.est.scales(1.0);
        a.current.accel = s.accel;
        let odometer = if !a.odometer {
            None
        } else if !a.fix_seen && a.est.accel_seen() {
            a.est
                .odometer_white_scale()
                .inspect(|_| a.odometer_from_white = true)
        } else if a.odometer_from_white {
            a.odometer_from_white = false;
            Some(1.0)
        } else {
            None
        };
        if let Some(k) = odometer {
            a.current.odometer = k;
        }
        Some((s.accel, odometer))
    }
}
