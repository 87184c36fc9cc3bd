//! Adaptive noise estimation (extended mode): the sensors' noise levels estimated online from the
//! innovations the filters *accepted*, each as a bounded factor λ on a configured 1σ.
//!
//! Every estimate is a running mean with exponential forgetting over `adaptive.time_constant_s`
//! (τ, 120 s by default): m ← (e^{−Δt/τ}·S + x) / (e^{−Δt/τ}·W + 1). Slow on purpose: a noise
//! level is a property of the sensor and its environment, not of the last second; a fast estimator
//! would follow the noise of its own estimate (and, through the filter, chase its tail). Nothing
//! is estimated per FOG sample: the GNSS estimators run at the fix rate, the gyro ones once per
//! zero-velocity window, the odometer one at the GNSS-speed rate.
//!
//! **Why gated.** Only measurements the chi-square gates accepted enter (and, for the pair
//! statistics, pairs whose normalised square stays below [`PAIR_CLIP`]·λ², a second gate with
//! e^{−16} false rejection for Gaussian noise). A multipath burst or a slipping wheel is not
//! "noise"; learning it would widen R until the gate lets every outlier through.
//!
//! **Why bounded.** λ ∈ [`min_scale`, `max_scale`] (1–5 by default): an estimate from a short or
//! unrepresentative stretch (a stop-free drive, an open-sky hour) cannot switch a sensor off or
//! make it exact. By default the factors only inflate (min 1; the one exception is the odometer
//! before any GNSS fix, from its own white noise, below): each estimator sees one error
//! source in isolation (the gyro at standstill, the GNSS over 50 ms), while the configured σ may
//! stand for more (tilt, vibration, model error): the configured values are defaults with a
//! margin (the FOG's 1e-4 rad/√s is 5× the DSP-3000's datasheet ARW), and shrinking them to
//! the isolated estimate cost NEES on the matrix's tuning seeds. Until an estimate has
//! [`MIN_SAMPLES`] samples it is not applied (λ = 1) — except the accelerometer's, which starts
//! at its upper bound: "learn before trusting" (see [`AdaptiveNoise::on_odometer`] and
//! docs/evaluation.md, "Unknown sensors").
//!
//! The estimators (νᵢ: innovation, R: configured covariance, f: `gnss.correlated_fraction`):
//! - **GNSS white part** λ_w: two consecutive accepted fixes j, k (≤ [`PAIR_MAX_DT_S`] apart) with
//!   the dead-reckoned motion between them removed, Δ = (z_k − d_k) − (z_j − d_j) (d: the
//!   uncorrected dead-reckoning track). The correlated error and the dead-reckoning error barely
//!   change in 50 ms, so per axis E[Δ²] = λ_w²·(1 − f²)·(R_j + R_k): λ_w² = mean of
//!   Δ²/((1 − f²)(R_j + R_k)) over both axes. The filter's own covariance does not enter, so
//!   this estimate does not feed back on itself.
//! - **GNSS correlated part** λ_c: an optimal filter's innovations are white (Mehra 1970).
//!   Correlated GNSS error the model under-states leaves them positively correlated, an
//!   over-stated one slightly negatively. With u = ν/√diag(S) of accepted fixes, the product
//!   u_k·u_j of fixes [`CORR_LAG_S`] apart drives ln λ_c² ← ln λ_c² + g·u_k·u_j·Δt/τ
//!   (g = `gnss_corr_gain`): an integral loop that settles where the innovations are white.
//!   The factor only grows (λ_c ≥ 1): the 1-s autocorrelation cannot tell a smaller correlated
//!   σ from a shorter *or a longer* correlation time than configured (the filter's error state
//!   then follows the slow error and whitens the innovations: measured on seeds 1–3, a 3× longer
//!   true correlation time drove λ_c to 0.7 and the NEES in band from 0.97 to 0.87), so the loop
//!   only ever adds correlated share; an over-stated share costs little (the 0.5× rows).
//!   The correlation time stays as configured (a 10-minute drive does not determine it).
//!   The factor in use (`engine/adapt.rs`) is the larger of this loop's and the slow-error
//!   estimate of [`SlowGnssError`] (`adaptive/gnss.rs`: the fixes' own slow error, faster and
//!   not read through the filter's covariance).
//! - **Gyro angle random walk** λ_arw: at standstill each zero-velocity window of length W gives
//!   the raw heading rate r = b + n, Var(n) = ARW²/W; two consecutive windows of one stop:
//!   λ_arw² = mean of (r_k − r_j)²/(ARW²·(1/W_k + 1/W_j)) (the bias cancels).
//! - **Gyro bias (drift)**: the bias innovation of each window, ν_b = r − b̂, has
//!   E[ν_b²] = P_bb + λ_arw²·ARW²/W. Covariance matching: v_b = mean(ν_b² − λ_arw²·ARW²/W), and
//!   the heading filter's bias variance is kept at least max(σ_b0², v_b) (σ_b0: the configured
//!   initial bias σ; at most `max_gyro_bias_scale`·σ_b0). A static drift unlike Table 1's then
//!   becomes learnable (from the next window and from the courses) instead of being held at a
//!   σ it is many times outside, and the dead-reckoning covariance carries it.
//! - **Odometer noise** λ_o: accepted comparisons d = v_GNSS − k·v_odo (speed along the slope),
//!   their slow mean (scale error, slip) removed: E[(d − d̄)²] = σ_GNSS² + λ_o²·w·R_vv, with
//!   w = (1 − a)² + a² for an odometer value interpolated at fraction a between two readings.
//!   Without GNSS (no fix yet), the factor is instead the odometer's own white noise (measured
//!   as below) against the configured R_vv, deflating only, ≥ 1/`max_scale`
//!   ([`AdaptiveNoise::odometer_white_scale`]; why: `engine::adapt`'s `on_odometer`).
//! - **Accelerometer noise** λ_acc (the speed filter's R_aa, eq. (7)): the mean IMU acceleration ā
//!   of each odometer interval against the odometer's own derivative across it,
//!   r = ā − (v_hi − v_lo)/(t_hi − t_lo), v_lo and v_hi the calibrated odometer speeds
//!   [`ACCEL_HALF_SPAN_S`] before and after the interval's centre (so the estimate lags by that
//!   much). Its slow mean (bias, road grade) removed, E[(r − r̄)²] = λ_acc²·R_aa + 2σ_v²/D²
//!   with D = t_hi − t_lo and σ_v² the odometer's *white* noise, measured from the odometer alone:
//!   each sample against the line through its neighbours, e = v₁ − (w·v₀ + (1 − w)·v₂), has
//!   Var(e) = σ_v²·(1 + w² + (1 − w)²) (acceleration changes within two odometer intervals are
//!   negligible). Not the configured R_vv: that covers scale error and slip as well (0.07 (m/s)²
//!   above 10 m/s, for a CAN speed whose white noise is < 1e-4). Acceleration the derivative
//!   smooths away counts as accelerometer noise — the speed filter's constant-acceleration model
//!   cannot follow it either. Neither filter's covariance enters (no feedback), and only moving,
//!   non-slipping samples are taken. Why: R_aa is a property of the vehicle as much as of the
//!   sensor (vibration, a phone in a cradle, a skid-steer's lever arm); a datasheet value was
//!   55–84× too small on two real recordings (docs/evaluation.md), and a too-small R_aa makes the
//!   speed filter follow the accelerometer instead of the wheels.

/// Samples before an estimate is applied.
pub const MIN_SAMPLES: f64 = 20.0;
/// Consecutive fixes closer than this form a white-noise pair, s.
pub const PAIR_MAX_DT_S: f64 = 0.25;
/// A pair whose normalised square exceeds this many λ² is left out (second gate).
pub const PAIR_CLIP: f64 = 16.0;
/// Lag of the innovation autocorrelation, s.
pub const CORR_LAG_S: f64 = 1.0;
/// Tolerance on that lag, s.
const CORR_LAG_TOL_S: f64 = 0.1;
/// Innovations kept for the autocorrelation (20 Hz over the lag and its tolerance).
const INNOVATION_RING: usize = 64;
/// Half-span of the odometer derivative the accelerometer is compared with, s: wide enough that
/// the derivative's own noise (2·R_vv/D², 0.03 (m/s)² for the paper's odometer) stays below a
/// good accelerometer's, short enough to follow a vehicle's acceleration changes.
pub const ACCEL_HALF_SPAN_S: f64 = 0.25;
/// Odometer samples kept for the derivative (a 200 Hz odometer over 2·[`ACCEL_HALF_SPAN_S`] + slack).
const ODOMETER_RING: usize = 256;

/// A running mean forgetting with time constant τ.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunningMean {
    sum: f64,
    weight: f64,
    t_s: f64,
    n: f64,
}

impl RunningMean {
    /// Add `x` at time `t_s`.
    pub fn push(&mut self, t_s: f64, x: f64, tau_s: f64) {
        let decay = if self.n > 0.0 {
            (-(t_s - self.t_s).max(0.0) / tau_s).exp()
        } else {
            0.0
        };
        self.sum = self.sum * decay + x;
        self.weight = self.weight * decay + 1.0;
        self.t_s = t_s;
        self.n += 1.0;
    }

    /// The mean, once there are [`MIN_SAMPLES`] samples.
    pub fn mean(&self) -> Option<f64> {
        (self.n >= MIN_SAMPLES && self.weight > 0.0).then(|| self.sum / self.weight)
    }

    /// The mean of whatever there is (None when empty).
    pub fn mean_any(&self) -> Option<f64> {
        (self.weight > 0.0).then(|| self.sum / self.weight)
    }
}

/// The current factors on the configured 1σ (1 = as configured), as reported per solution.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NoiseScales {
    /// GNSS position, white part.
    pub gnss_white: f64,
    /// GNSS position, correlated (Gauss-Markov) part.
    pub gnss_corr: f64,
    /// Gyro angle random walk (of the gyro in use).
    pub gyro_arw: f64,
    /// Gyro bias σ floor relative to the configured initial bias σ (1 = no floor raised).
    pub gyro_bias: f64,
    /// Odometer speed noise.
    pub odometer: f64,
    /// Accelerometer noise in the speed filter (its R_aa). Absent in older outputs: 1.
    #[serde(default = "one")]
    pub accel: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for NoiseScales {
    fn default() -> Self {
        Self {
            gnss_white: 1.0,
            gnss_corr: 1.0,
            gyro_arw: 1.0,
            gyro_bias: 1.0,
            odometer: 1.0,
            accel: 1.0,
        }
    }
}

/// `GNSS white ×1.05, correlated ×1.00; gyro ARW ×0.20, bias σ ×1.0; odometer ×1.22;
/// accelerometer ×8.90`.
impl std::fmt::Display for NoiseScales {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "GNSS white ×{:.2}, correlated ×{:.2}; gyro ARW ×{:.2}, bias σ ×{:.1}; odometer ×{:.2}; \
             accelerometer ×{:.2}",
            self.gnss_white,
            self.gnss_corr,
            self.gyro_arw,
            self.gyro_bias,
            self.odometer,
            self.accel
        )
    }
}

impl NoiseScales {
    /// The factors in CSV column order (`adapt_*`).
    pub fn as_array(&self) -> [f64; 6] {
        [
            self.gnss_white,
            self.gnss_corr,
            self.gyro_arw,
            self.gyro_bias,
            self.odometer,
            self.accel,
        ]
    }
}

/// One odometer sample as the accelerometer estimator sees it.
#[derive(Debug, Clone, Copy)]
pub struct OdometerSample {
    /// Measurement time, s.
    pub t_s: f64,
    /// Calibrated speed, m/s.
    pub v_mps: f64,
    /// Mean IMU along-track acceleration since the previous odometer sample, m/s².
    pub a_mps2: Option<f64>,
    /// Time since the previous odometer sample (the interval `a_mps2` averages), s.
    pub dt_s: f64,
    /// Configured odometer variance at this speed, (m/s)².
    pub r_vv: f64,
    /// Configured accelerometer variance at this speed, (m/s²)².
    pub r_aa: f64,
    /// Moving and not slipping (the sample may enter the estimate).
    pub usable: bool,
}

/// One accepted fix as the GNSS estimators remember it.
#[derive(Debug, Clone, Copy)]
pub struct AcceptedFix {
    /// Measurement time, s.
    pub t_s: f64,
    /// Fix minus the dead-reckoning track at its epoch, m (east, north).
    pub e_m: [f64; 2],
    /// Configured fix variance per axis (before any scale), m².
    pub r_m2: [f64; 2],
    /// Innovation normalised per axis by √diag(S).
    pub u: [f64; 2],
}

/// Bounds and rates of the estimators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Time constant, s.
    pub tau_s: f64,
    /// Smallest factor.
    pub min_scale: f64,
    /// Largest factor.
    pub max_scale: f64,
    /// Largest gyro-bias factor.
    pub max_bias_scale: f64,
    /// Largest accelerometer factor.
    pub max_accel_scale: f64,
    /// Gain of the correlated-share loop.
    pub corr_gain: f64,
    /// Configured white share of the fix variance, 1 − f².
    pub white_share: f64,
}

/// Every estimator's state.
#[derive(Debug, Clone)]
pub struct AdaptiveNoise {
    lim: Limits,
    white: RunningMean,
    ln_corr2: f64,
    last_fix: Option<AcceptedFix>,
    ring: std::collections::VecDeque<AcceptedFix>,
    arw: RunningMean,
    bias_excess: RunningMean,
    last_window: Option<(f64, f64, f64)>,
    odo_mean: RunningMean,
    odo_var: RunningMean,
    /// Odometer samples for the derivative, each with "already compared".
    odo_ring: std::collections::VecDeque<(OdometerSample, bool)>,
    accel_mean: RunningMean,
    accel_var: RunningMean,
    /// The odometer's white-noise variance, (m/s)².
    odo_white: RunningMean,
    /// Configured R_vv of the newest usable odometer sample, (m/s)².
    odo_r_vv: f64,
    /// An odometer sample came with an IMU acceleration (there is an accelerometer to distrust).
    accel_seen: bool,
}

impl Limits {
    /// The limits of `cfg.adaptive` (white share from `cfg.gnss.correlated_fraction`).
    pub fn of(cfg: &crate::config::Config) -> Self {
        let a = &cfg.adaptive;
        let f = cfg.gnss.correlated_fraction;
        Self {
            tau_s: a.time_constant_s,
            min_scale: a.min_scale,
            max_scale: a.max_scale,
            max_bias_scale: a.max_gyro_bias_scale,
            max_accel_scale: a.max_accel_scale,
            corr_gain: a.gnss_corr_gain,
            white_share: 1.0 - f * f,
        }
    }
}

impl AdaptiveNoise {
    /// Fresh estimators (every factor 1).
    pub fn new(lim: Limits) -> Self {
        Self {
            lim,
            white: RunningMean::default(),
            ln_corr2: 0.0,
            last_fix: None,
            ring: std::collections::VecDeque::with_capacity(INNOVATION_RING),
            arw: RunningMean::default(),
            bias_excess: RunningMean::default(),
            last_window: None,
            odo_mean: RunningMean::default(),
            odo_var: RunningMean::default(),
            odo_ring: std::collections::VecDeque::with_capacity(ODOMETER_RING),
            accel_mean: RunningMean::default(),
            accel_var: RunningMean::default(),
            odo_white: RunningMean::default(),
            odo_r_vv: 0.0,
            accel_seen: false,
        }
    }

    fn clamp(&self, v: f64) -> f64 {
        v.clamp(self.lim.min_scale, self.lim.max_scale)
    }

    /// σ factor from a mean of normalised squares (1 until it has enough samples).
    fn scale_of(&self, m: &RunningMean) -> f64 {
        m.mean().map_or(1.0, |v| self.clamp(v.max(0.0).sqrt()))
    }

    /// The factors now.
    pub fn scales(&self, bias_initial_sigma: f64) -> NoiseScales {
        NoiseScales {
            gnss_white: self.scale_of(&self.white),
            gnss_corr: self.clamp((0.5 * self.ln_corr2).exp()).max(1.0),
            gyro_arw: self.scale_of(&self.arw),
            gyro_bias: self.bias_sigma(bias_initial_sigma) / bias_initial_sigma,
            odometer: self.odometer_scale(),
            accel: self.accel_scale(),
        }
    }

    /// An accepted fix (GNSS estimators).
    pub fn on_fix(&mut self, f: AcceptedFix) {
        let tau = self.lim.tau_s;
        if let Some(j) = self.last_fix
            && f.t_s - j.t_s <= PAIR_MAX_DT_S
            && f.t_s > j.t_s
        {
            let lw2 = self.scale_of(&self.white).powi(2);
            let mut q = 0.0;
            for a in 0..2 {
                let d = (f.e_m[a] - j.e_m[a]) * (f.e_m[a] - j.e_m[a]);
                q += 0.5 * d / (self.lim.white_share * (f.r_m2[a] + j.r_m2[a]));
            }
            if q.is_finite() && q <= PAIR_CLIP * lw2 {
                self.white.push(f.t_s, q, tau);
            }
        }
        self.last_fix = Some(f);
        // Innovation autocorrelation at CORR_LAG_S.
        let target = f.t_s - CORR_LAG_S;
        if let Some(j) = self
            .ring
            .iter()
            .min_by(|a, b| (a.t_s - target).abs().total_cmp(&(b.t_s - target).abs()))
            .copied()
            && (j.t_s - target).abs() <= CORR_LAG_TOL_S
            && self.white.mean().is_some()
        {
            let prev_t = self.ring.back().map_or(f.t_s, |b| b.t_s);
            let dt = (f.t_s - prev_t).clamp(0.0, PAIR_MAX_DT_S);
            let rho = 0.5 * (f.u[0] * j.u[0] + f.u[1] * j.u[1]);
            if rho.is_finite() {
                // Each product bounded as the pair statistic is (|u| ≤ 4).
                let rho = rho.clamp(-PAIR_CLIP, PAIR_CLIP);
                let lo = 0.0;
                let hi = 2.0 * self.lim.max_scale.ln();
                self.ln_corr2 = (self.ln_corr2 + self.lim.corr_gain * rho * dt / tau).clamp(lo, hi);
            }
        }
        if self.ring.len() == INNOVATION_RING {
            self.ring.pop_front();
        }
        self.ring.push_back(f);
        while self
            .ring
            .front()
            .is_some_and(|a| f.t_s - a.t_s > CORR_LAG_S + 2.0 * CORR_LAG_TOL_S)
        {
            self.ring.pop_front();
        }
    }

    /// A gap in the fixes (outage, staging): no pair spans it.
    pub fn break_fix_chain(&mut self) {
        self.last_fix = None;
        self.ring.clear();
    }

    /// A zero-velocity window: raw heading rate `rate_radps` over `window_s`, the bias estimate
    /// before it, the configured ARW (rad/√s) of the gyro in use. `same_stop`: the previous
    /// window belongs to the same standstill.
    pub fn on_zupt_window(
        &mut self,
        t_s: f64,
        rate_radps: f64,
        window_s: f64,
        bias_radps: f64,
        arw_cfg: f64,
        same_stop: bool,
    ) {
        let tau = self.lim.tau_s;
        if same_stop && let Some((_, r0, w0)) = self.last_window {
            let la2 = self.scale_of(&self.arw).powi(2);
            let q = (rate_radps - r0).powi(2) / (arw_cfg * arw_cfg * (1.0 / window_s + 1.0 / w0));
            if q.is_finite() && q <= PAIR_CLIP * la2 {
                self.arw.push(t_s, q, tau);
            }
        }
        self.last_window = Some((t_s, rate_radps, window_s));
        let meas_var = (self.scale_of(&self.arw) * arw_cfg).powi(2) / window_s;
        let nu = rate_radps - bias_radps;
        let x = nu * nu - meas_var;
        if x.is_finite() {
            self.bias_excess.push(t_s, x, tau);
        }
    }

    /// The gyro changed (FOG ↔ MEMS): its noise estimates start again.
    pub fn reset_gyro(&mut self) {
        self.arw = RunningMean::default();
        self.bias_excess = RunningMean::default();
        self.last_window = None;
    }

    /// The bias σ the heading filter is kept at (at least), rad/s.
    pub fn bias_sigma(&self, bias_initial_sigma: f64) -> f64 {
        let v = self.bias_excess.mean_any().unwrap_or(0.0).max(0.0);
        v.sqrt().clamp(
            bias_initial_sigma,
            self.lim.max_bias_scale * bias_initial_sigma,
        )
    }

    /// An accepted GNSS-speed comparison: d = v_GNSS − k·v_odo, m/s; `var_gnss` its GNSS
    /// variance, `r_vv_w` the configured odometer variance times the interpolation weight.
    pub fn on_speed_comparison(&mut self, t_s: f64, d_mps: f64, var_gnss: f64, r_vv_w: f64) {
        let tau = self.lim.tau_s;
        let mean = self.odo_mean.mean_any();
        self.odo_mean.push(t_s, d_mps, tau);
        let Some(m) = mean else { return };
        let lo2 = self.odometer_scale().powi(2);
        let q = ((d_mps - m).powi(2) - var_gnss) / r_vv_w;
        let expected = 1.0 + var_gnss / r_vv_w / lo2.max(1e-12);
        if q.is_finite() && (d_mps - m).powi(2) <= PAIR_CLIP * lo2 * r_vv_w * expected {
            self.odo_var.push(t_s, q, tau);
        }
    }

    /// σ factor of the odometer noise.
    fn odometer_scale(&self) -> f64 {
        self.scale_of(&self.odo_var)
    }

    /// An odometer sample has come with an IMU acceleration.
    pub fn accel_seen(&self) -> bool {
        self.accel_seen
    }

    /// σ factor of the odometer noise from its own white noise (the second-difference estimate
    /// of [`AdaptiveNoise::on_odometer`]) against the configured R_vv of the newest usable
    /// sample, within [1/`max_scale`, 1]: for use without a GNSS speed to compare with (see
    /// `engine::adapt`). None until that estimate has [`MIN_SAMPLES`] samples.
    pub fn odometer_white_scale(&self) -> Option<f64> {
        let w = self.odo_white.mean()?;
        let r = self.odo_r_vv;
        (r > 0.0 && w.is_finite())
            .then(|| (w.max(0.0) / r).sqrt().clamp(1.0 / self.lim.max_scale, 1.0))
    }

    /// σ factor of the accelerometer noise, bounded by its own `max_accel_scale`; until
    /// [`MIN_SAMPLES`] comparisons, that bound: an accelerometer is trusted only once its noise
    /// is learnt (a configured R_aa can be 100× too small for an unknown vehicle's, and the
    /// speed filter would follow it; the odometer alone carries the speed meanwhile). 1 while
    /// no acceleration has come at all (no accelerometer: nothing to distrust).
    fn accel_scale(&self) -> f64 {
        let unlearnt = if self.accel_seen {
            self.lim.max_accel_scale
        } else {
            1.0
        };
        self.accel_var.mean().map_or(unlearnt, |v| {
            v.max(0.0)
                .sqrt()
                .clamp(self.lim.min_scale, self.lim.max_accel_scale)
        })
    }

    /// An odometer sample: compares every earlier interval whose derivative span it completes.
    pub fn on_odometer(&mut self, s: OdometerSample) {
        if self.odo_ring.len() == ODOMETER_RING {
            self.odo_ring.pop_front();
        }
        self.odo_ring.push_back((s, false));
        if s.usable {
            self.odo_r_vv = s.r_vv;
        }
        self.accel_seen |= s.a_mps2.is_some();
        self.odometer_white_noise();
        for j in 0..self.odo_ring.len() {
            let (sj, done) = self.odo_ring[j];
            let centre = sj.t_s - 0.5 * sj.dt_s;
            if done || centre + ACCEL_HALF_SPAN_S > s.t_s {
                continue;
            }
            self.odo_ring[j].1 = true;
            if let Some(q) = self.accel_comparison(j, centre) {
                self.accel_var.push(sj.t_s, q, self.lim.tau_s);
            }
        }
        let keep_s = 2.0 * ACCEL_HALF_SPAN_S + 1.0;
        while self
            .odo_ring
            .front()
            .is_some_and(|(f, done)| *done && s.t_s - f.t_s > keep_s)
        {
            self.odo_ring.pop_front();
        }
    }

    /// The newest three odometer samples: the middle one against the line through the others.
    fn odometer_white_noise(&mut self) {
        let n = self.odo_ring.len();
        if n < 3 {
            return;
        }
        let [s0, s1, s2] = [n - 3, n - 2, n - 1].map(|i| self.odo_ring[i].0);
        let span = s2.t_s - s0.t_s;
        if !(s0.usable && s1.usable && s2.usable)
            || span <= 0.0
            || span > 3.0 * s2.dt_s.max(s1.dt_s)
        {
            return;
        }
        let w = (s2.t_s - s1.t_s) / span;
        let e2 = (s1.v_mps - (w * s0.v_mps + (1.0 - w) * s2.v_mps)).powi(2);
        let x = e2 / (1.0 + w * w + (1.0 - w).powi(2));
        let ok = self
            .odo_white
            .mean()
            .is_none_or(|m| x <= PAIR_CLIP * m.max(1e-12));
        if x.is_finite() && ok {
            self.odo_white.push(s2.t_s, x, self.lim.tau_s);
        }
    }

    /// The normalised square of sample `j`'s residual against the odometer derivative across
    /// `centre` ± [`ACCEL_HALF_SPAN_S`], or None (no acceleration, span not covered, a gap, a
    /// sample not usable, the second gate).
    fn accel_comparison(&mut self, j: usize, centre: f64) -> Option<f64> {
        let sj = self.odo_ring[j].0;
        let a = sj.a_mps2?;
        let h = ACCEL_HALF_SPAN_S;
        let lo = self
            .odo_ring
            .iter()
            .rev()
            .find(|(o, _)| o.t_s <= centre - h)?
            .0;
        let hi = self.odo_ring.iter().find(|(o, _)| o.t_s >= centre + h)?.0;
        let span_s = hi.t_s - lo.t_s;
        // A gap in the odometer (more than three intervals beyond the span): no comparison.
        if !(sj.usable && lo.usable && hi.usable) || span_s > 2.0 * h + 3.0 * sj.dt_s {
            return None;
        }
        let r = a - (hi.v_mps - lo.v_mps) / span_s;
        let mean = self.accel_mean.mean_any();
        self.accel_mean.push(sj.t_s, r, self.lim.tau_s);
        let m = mean?;
        let white = self.odo_white.mean().unwrap_or(0.5 * (lo.r_vv + hi.r_vv));
        let deriv_var = 2.0 * white / (span_s * span_s);
        let d2 = (r - m).powi(2);
        // Second gate at the largest variance the estimate may reach: a pothole is not noise.
        let bound = PAIR_CLIP * self.lim.max_accel_scale.powi(2) * sj.r_aa;
        (d2.is_finite() && d2 <= bound && sj.r_aa > 0.0).then(|| (d2 - deriv_var) / sj.r_aa)
    }
}

mod gnss;
pub use gnss::SlowGnssError;

#[cfg(test)]
mod tests;
