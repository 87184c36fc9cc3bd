//! Raw heading from the gyros: the FOG's integrated angle (paper §3.2) or an integrated MEMS yaw
//! rate, unwrapped into one continuous angle ψ_raw that the heading filter corrects.
//!
//! - FOG: the integrated angle may wrap at any period; successive differences are wrapped to ±π
//!   (the vehicle cannot turn π in one FOG period), and the static drift of Table 1 is removed:
//!   ψ_raw += Δθ − drift·Δt.
//! - Rate gyro: the yaw rate about the vertical is ω_v = (ω_left·sin φ + ω_up·cos φ) / cos θ (FLU
//!   body, roll φ, pitch θ), integrated with the trapezoid rule.
//!
//! The FOG is the source while it is fresh; when it falls silent the IMU gyro takes over, and back.
//! A short history of (t, ψ_raw) lets GNSS courses be compared at their own epoch.

use std::collections::VecDeque;

use crate::geodesy::wrap_pi;

/// Which gyro drives ψ_raw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingSource {
    /// No gyro seen yet.
    None,
    /// Fiber-optic gyro integrated angle.
    Fog,
    /// MEMS IMU yaw rate.
    ImuGyro,
}

/// The unwrapped raw heading.
#[derive(Debug, Clone)]
pub struct RawHeading {
    /// Current raw heading, rad (continuous, not wrapped).
    raw_rad: f64,
    /// Time of `raw_rad`, s.
    t_s: f64,
    /// Current source.
    source: HeadingSource,
    /// Raw yaw rate over the last RATE_WINDOW_S, rad/s.
    rate_radps: f64,
    fog_drift_radps: f64,
    fog_timeout_s: f64,
    last_fog: Option<(f64, f64)>,
    last_imu: Option<(f64, f64)>,
    history: VecDeque<(f64, f64)>,
    history_s: f64,
}

/// Window of the raw yaw-rate estimate, s.
pub const RATE_WINDOW_S: f64 = 0.05;

/// Spacing of the raw-heading history, s.
const HISTORY_SPACING_S: f64 = 0.01;

impl RawHeading {
    /// A new integrator.
    pub fn new(fog_drift_degps: f64, fog_timeout_s: f64, history_s: f64) -> Self {
        Self {
            raw_rad: 0.0,
            t_s: f64::NEG_INFINITY,
            source: HeadingSource::None,
            rate_radps: 0.0,
            fog_drift_radps: fog_drift_degps.to_radians(),
            fog_timeout_s,
            last_fog: None,
            last_imu: None,
            history: VecDeque::with_capacity(1024),
            history_s,
        }
    }

    /// Current raw heading, rad (continuous, not wrapped).
    pub fn raw_rad(&self) -> f64 {
        self.raw_rad
    }

    /// Time of [`RawHeading::raw_rad`], s.
    #[inline]
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// The gyro in use.
    #[inline]
    pub fn source(&self) -> HeadingSource {
        self.source
    }

    /// Raw yaw rate over the last [`RATE_WINDOW_S`], rad/s.
    pub fn rate_radps(&self) -> f64 {
        self.rate_radps
    }

    #[inline(always)]
    fn advance(&mut self, t_s: f64, d_rad: f64) {
        self.raw_rad += d_rad;
        self.t_s = t_s;
        // The history is decimated to one point per HISTORY_SPACING_S: linear interpolation over
        // 10 ms errs by ψ̈·dt²/8 (< 1e-5 rad at 0.5 rad/s²), and a 1 kHz history would cost more
        // than everything else the FOG sample needs.
        if self
            .history
            .back()
            .is_some_and(|&(t0, _)| t_s - t0 < HISTORY_SPACING_S)
        {
            return;
        }
        self.remember();
    }

    /// Append the current point to the history and refresh the rate (every 10 ms; kept out of
    /// line so the per-sample path stays small).
    #[inline(never)]
    fn remember(&mut self) {
        let t_s = self.t_s;
        self.history.push_back((t_s, self.raw_rad));
        while let Some(&(t0, _)) = self.history.front() {
            if t_s - t0 > self.history_s && self.history.len() > 2 {
                self.history.pop_front();
            } else {
                break;
            }
        }
        // Rate over the last RATE_WINDOW_S, refreshed with the history.
        // Oldest point inside the window, searched from the newest end (≤ 6 points back).
        let t_start = t_s - RATE_WINDOW_S;
        let (t0, r0) = self
            .history
            .iter()
            .rev()
            .take_while(|&&(t, _)| t >= t_start)
            .last()
            .copied()
            .unwrap_or((t_s, self.raw_rad));
        if t_s > t0 {
            self.rate_radps = (self.raw_rad - r0) / (t_s - t0);
        }
    }

    /// [`RawHeading::on_fog`] for the common case — the FOG is the source, time moves on, no
    /// wrap — in a few instructions; false (nothing done) otherwise.
    #[inline(always)]
    pub fn on_fog_fast(&mut self, t_s: f64, angle_rad: f64, tilt_factor: f64) -> bool {
        if self.source != HeadingSource::Fog {
            return false;
        }
        let Some((t0, a0)) = self.last_fog else {
            return false;
        };
        let d = angle_rad - a0;
        if !(t_s > t0 && d.abs() <= std::f64::consts::PI) {
            return false;
        }
        self.advance(t_s, (d - self.fog_drift_radps * (t_s - t0)) * tilt_factor);
        self.last_fog = Some((t_s, angle_rad));
        true
    }

    /// A FOG integrated angle. `tilt_factor` = 1 / (cos θ · cos φ): the FOG is fixed to the body,
    /// so on a slope or in a bank it sees only cos θ·cos φ of the yaw rate (0.1° lost per 90°
    /// turn on a 5 % ramp). The caller sees a change of gyro in [`RawHeading::source`].
    #[inline]
    pub fn on_fog(&mut self, t_s: f64, angle_rad: f64, tilt_factor: f64) {
        let switched = self.source != HeadingSource::Fog;
        match self.last_fog {
            Some((t0, a0)) if !switched && t_s > t0 => {
                let mut d = angle_rad - a0;
                // Wrap-around (the vehicle cannot turn π in one FOG period); branches are cheaper
                // than a float remainder at 1 kHz.
                if d > std::f64::consts::PI {
                    d -= std::f64::consts::TAU;
                    if d > std::f64::consts::PI {
                        d = wrap_pi(d);
                    }
                } else if d < -std::f64::consts::PI {
                    d += std::f64::consts::TAU;
                    if d < -std::f64::consts::PI {
                        d = wrap_pi(d);
                    }
                }
                let d = (d - self.fog_drift_radps * (t_s - t0)) * tilt_factor;
                self.advance(t_s, d);
            }
            Some((t0, _)) if t_s <= t0 => return,
            _ => {
                // First FOG sample, or taking over from the IMU gyro: continue ψ_raw from here.
                if self.t_s < t_s {
                    let d = self.rate_radps * (t_s - self.t_s).max(0.0);
                    let d = if self.t_s.is_finite() { d } else { 0.0 };
                    self.advance(t_s, d);
                }
            }
        }
        self.last_fog = Some((t_s, angle_rad));
        self.source = HeadingSource::Fog;
    }

    /// True when the FOG has been silent past its timeout at time `t_s`.
    pub fn fog_stale(&self, t_s: f64) -> bool {
        self.last_fog
            .is_none_or(|(t0, _)| t_s - t0 > self.fog_timeout_s)
    }

    /// An IMU yaw rate about the vertical. Integrated only when the FOG is absent or stale.
    pub fn on_imu_rate(&mut self, t_s: f64, rate_radps: f64) {
        let mut switched = false;
        if self.source != HeadingSource::ImuGyro && self.fog_stale(t_s) {
            switched = self.source == HeadingSource::Fog;
            self.source = HeadingSource::ImuGyro;
            self.last_fog = None;
        }
        if self.source == HeadingSource::ImuGyro {
            match self.last_imu {
                _ if switched && self.t_s.is_finite() && t_s > self.t_s => {
                    // Hand-over from the FOG: bridge the gap since its last sample.
                    let dt = t_s - self.t_s;
                    let d = if dt < 1.0 {
                        0.5 * (self.rate_radps + rate_radps) * dt
                    } else {
                        0.0
                    };
                    self.advance(t_s, d);
                }
                Some((t0, w0)) if t_s > t0 && self.t_s.is_finite() => {
                    let dt = t_s - t0;
                    // Trapezoid; cap a long gap so a stalled IMU does not inject a big step.
                    let d = if dt < 1.0 {
                        0.5 * (w0 + rate_radps) * dt
                    } else {
                        0.0
                    };
                    self.advance(t_s, d);
                }
                Some((t0, _)) if t_s <= t0 => return,
                _ => self.advance(t_s, 0.0),
            }
        }
        self.last_imu = Some((t_s, rate_radps));
    }

    /// ψ_raw at time t: interpolated in the history, extrapolated with the rate beyond it.
    pub fn at(&self, t_s: f64) -> f64 {
        if t_s >= self.t_s || self.history.is_empty() {
            let dt = t_s - self.t_s;
            return if dt.is_finite() {
                self.raw_rad + self.rate_radps * dt
            } else {
                self.raw_rad
            };
        }
        // Requests are for the last few tens of ms: count from the newest end.
        let n = self.history.len();
        let back = self
            .history
            .iter()
            .rev()
            .take_while(|&&(t, _)| t > t_s)
            .count();
        let i = n - back;
        if i == 0 {
            let (t0, r0) = self.history[0];
            return r0 + self.rate_radps * (t_s - t0);
        }
        let (ta, ra) = self.history[i - 1];
        // Past the last history point: interpolate towards the current sample.
        let (tb, rb) = self
            .history
            .get(i)
            .copied()
            .unwrap_or((self.t_s, self.raw_rad));
        if tb > ta {
            ra + (rb - ra) * (t_s - ta) / (tb - ta)
        } else {
            ra
        }
    }

    /// True when a gyro has produced at least one sample.
    pub fn is_running(&self) -> bool {
        self.source != HeadingSource::None && self.t_s.is_finite()
    }
}

/// Yaw rate about the vertical from FLU body rates, roll φ and pitch θ.
pub fn vertical_rate_radps(gyro_left: f64, gyro_up: f64, roll_rad: f64, pitch_rad: f64) -> f64 {
    let (sin_roll, cos_roll) = roll_rad.sin_cos();
    vertical_rate_sc(gyro_left, gyro_up, sin_roll, cos_roll, pitch_rad.cos())
}

/// [`vertical_rate_radps`] from sin φ, cos φ and cos θ (the caller has them already).
#[inline]
pub fn vertical_rate_sc(
    gyro_left: f64,
    gyro_up: f64,
    sin_roll: f64,
    cos_roll: f64,
    cos_pitch: f64,
) -> f64 {
    if cos_pitch.abs() < 0.2 {
        return gyro_up;
    }
    (gyro_left * sin_roll + gyro_up * cos_roll) / cos_pitch
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn fog_unwraps_across_pi() {
        let mut g = RawHeading::new(0.0, 0.05, 1.0);
        // Turning CCW at 1 rad/s from 3.0 rad: the FOG output wraps from +π to −π.
        for k in 0..=500 {
            let t = k as f64 * 0.001;
            g.on_fog(t, wrap_pi(3.0 + t), 1.0);
        }
        assert_abs_diff_eq!(g.raw_rad, 0.5, epsilon = 1e-9);
        // Rate over the last 50 ms of a constant 1 rad/s turn.
        assert_abs_diff_eq!(g.rate_radps, 1.0, epsilon = 1e-9);
    }

    #[test]
    fn static_drift_is_removed() {
        let drift = -0.00497;
        let mut g = RawHeading::new(drift, 0.05, 1.0);
        for k in 0..=10_000 {
            let t = k as f64 * 0.001;
            g.on_fog(t, (drift * t).to_radians(), 1.0);
        }
        assert_abs_diff_eq!(g.raw_rad, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn falls_back_to_imu_when_fog_silent() {
        let mut g = RawHeading::new(0.0, 0.05, 1.0);
        for k in 0..100 {
            let t = k as f64 * 0.001;
            g.on_fog(t, 0.1 * t, 1.0);
        }
        assert_eq!(g.source, HeadingSource::Fog);
        // FOG stops; IMU at 50 Hz with the same rate.
        let mut switched_at = None;
        for k in 0..100 {
            let t = 0.1 + k as f64 * 0.02;
            g.on_imu_rate(t, 0.1);
            if switched_at.is_none() && g.source == HeadingSource::ImuGyro {
                switched_at = Some(t);
            }
        }
        // Last FOG sample at 0.099 s, timeout 50 ms: the first IMU sample after 0.149 s takes over.
        let t_switch = switched_at.expect("IMU gyro took over");
        assert!((0.149..0.161).contains(&t_switch), "{t_switch}");
        assert_eq!(g.source, HeadingSource::ImuGyro);
        // ψ_raw keeps tracking 0.1 rad/s across the hand-over (the 60 ms gap is bridged with the
        // rate of the last 50 ms).
        assert_abs_diff_eq!(g.raw_rad, 0.1 * (0.1 + 99.0 * 0.02), epsilon = 1e-3);
    }

    #[test]
    fn history_interpolates() {
        let mut g = RawHeading::new(0.0, 0.05, 1.0);
        for k in 0..=100 {
            let t = k as f64 * 0.01;
            g.on_fog(t, 0.5 * t, 1.0);
        }
        assert_abs_diff_eq!(g.at(0.505), 0.2525, epsilon = 1e-9);
    }

    #[test]
    fn vertical_rate_level_and_banked() {
        assert_abs_diff_eq!(vertical_rate_radps(0.0, 0.3, 0.0, 0.0), 0.3);
        // Pitched up 30°, pure body-up rate: vertical rate is larger by 1/cos θ.
        assert_abs_diff_eq!(
            vertical_rate_radps(0.0, 0.3, 0.0, 30f64.to_radians()),
            0.3 / 30f64.to_radians().cos(),
            epsilon = 1e-12
        );
    }
}
