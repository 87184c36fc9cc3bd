//! Tightly coupled odometry + pseudorange filter with NLOS-aware robust weighting.
//!
//! Why: in an urban canyon a single-epoch fix averages reflected (non-line-of-sight, NLOS)
//! signals into the position — every NLOS delay is *positive* and weak/low signals carry most of
//! them, so SPP heights drift tens of metres up and a loosely coupled filter's χ² gate ends up
//! rejecting nearly every fix. Updating with each pseudorange instead lets the filter reject or
//! down-weight individual satellites while the odometry holds the track.
//!
//! ## State (10), local ENU about the first SPP fix
//! `[E, N, U, ψ, b_ω, k_ω, k_v, c·δt, c·δṫ, ISB_GLO]`: position (m), ENU yaw (rad), yaw-rate bias
//! (rad/s) and relative scale error of the odometry's yaw rate, relative odometer speed scale
//! error, receiver clock bias (m) and drift (m/s), and the GLONASS−GPS inter-system bias (m).
//!
//! ## Prediction (odometry, zero-order hold over Δt)
//! ```text
//! v = (1 + k_v)·v_odo      ψ̇ = (1 + k_ω)·ω_odo − b_ω
//! E += v·cos ψ·Δt,  N += v·sin ψ·Δt,  U random walk,  ψ += ψ̇·Δt,  c·δt += c·δṫ·Δt
//! ```
//! ## Update (pseudoranges, one joint iterated update per epoch)
//! `ρᵢ = |R₃(ωₑτ)·xˢᵃᵗ − x(E,N,U)| + c·δt + ISB·[GLONASS] + εᵢ` (Sagnac as in [`crate::spp`]).
//! σᵢ² comes from the provider's variance inflated at low elevation and low C/N0
//! ([`crate::spp::WeightModel`]). Each epoch is solved by iteratively re-weighted, re-linearised
//! Kalman updates (IEKF + IRLS): a post-fit residual beyond `k·σ` gets Huber weight `k/|z|`, with a
//! **smaller threshold on the positive side** (NLOS delays are positive; in units of the
//! range's base σ, so smaller in σ at low elevation / low C/N0), and residuals beyond
//! `reject_sigma` are dropped for that epoch. Every range variance is multiplied by the
//! long-run factor of the errors' serial correlation measured from the innovations
//! ([`crate::serial`]): multipath lasting seconds is not independent from epoch to epoch.
//!
//! ## Initialisation
//! Heading is not observable from one epoch. The filter buffers the first `init_window_s` of SPP
//! fixes and odometry, fits the dead-reckoned track shape to the fixes (robust 2-D Procrustes:
//! rotation + translation, Huber-reweighted), then replays the buffer from its start. Before that
//! its live output is the SPP fix itself, so every epoch has an estimate and nothing uses the future.

use crate::observations::{Epoch, Odom};
use crate::robust::{Contamination, RobustWeights};
use crate::serial::SerialCorrelation;
use crate::spp::{self, Constellation, Pseudorange, SppConfig, WeightModel};
pub use crate::track::{dead_reckon, fit_track};
use landfix_core::geodesy::{Datum, wrap_pi, yaw_to_heading_deg};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

const NX: usize = 10;
type Vx = SVector<f64, NX>;
type Mx = SMatrix<f64, NX, NX>;
const IE: usize = 0;
const IN: usize = 1;
const IU: usize = 2;
const IPSI: usize = 3;
const IBW: usize = 4;
const IKW: usize = 5;
const IKV: usize = 6;
const ICB: usize = 7;
const ICD: usize = 8;
const IISB: usize = 9;

/// Smoothing time constant of the serial-correlation estimate, s: the contamination's
/// (several street blocks, slower than one building's shadow; [`crate::robust`]).
const SERIAL_TAU_S: f64 = 30.0;

/// Filter settings (units in names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TightConfig {
    /// Pseudorange variance model (provider variance, elevation and C/N0 inflation, masks).
    pub weights: WeightModel,
    /// Apply the Sagnac correction.
    pub sagnac: bool,
    /// Huber thresholds: fixed, or the positive (NLOS) side from the contamination measured in
    /// the innovations ([`crate::robust`]; the default, chosen a priori).
    pub robust: RobustWeights,
    /// Residuals beyond this many σ are dropped for the epoch.
    pub reject_sigma: f64,
    /// One-sided NLOS model: the positive (delay) threshold is `k₊` × the range's *base* σ
    /// ([`WeightModel::base_variance_m2`]) instead of its inflated σ, i.e. `k₊·σ·√(base/σ²)`.
    /// A reflection's excess path is metres whatever the elevation or C/N0; the inflations
    /// describe the Gaussian core (troposphere mapping, tracking noise) and must not widen the
    /// window through which delays pass at full weight. So low elevation / low C/N0 — where NLOS
    /// is most likely — get a smaller k₊ in σ units. The negative side keeps the inflated σ.
    pub delay_threshold_base_sigma: bool,
    /// Inflate every range variance by the long-run factor of the errors' serial correlation,
    /// measured from the innovations ([`crate::serial`]); false: epochs fused as independent.
    pub serial_correlation: bool,
    /// IRLS iterations per epoch.
    pub iterations: usize,
    /// Odometer speed white noise, m/s.
    pub speed_sigma_mps: f64,
    /// Lateral (slip) velocity white noise, m/s.
    pub lateral_sigma_mps: f64,
    /// Yaw-rate white noise, rad/s.
    pub yaw_rate_sigma_radps: f64,
    /// Up random walk, m/√s.
    pub up_random_walk_m_per_sqrt_s: f64,
    /// Yaw-rate bias random walk, rad/s/√s.
    pub bias_random_walk: f64,
    /// Clock drift random walk, m/s/√s.
    pub clock_drift_random_walk: f64,
    /// Clock bias white noise, m/√s.
    pub clock_bias_random_walk: f64,
    /// Initial 1σ of the yaw-rate bias, rad/s.
    pub init_sigma_bias_radps: f64,
    /// Initial 1σ of the yaw-rate scale error.
    pub init_sigma_yaw_scale: f64,
    /// Initial 1σ of the speed scale error.
    pub init_sigma_speed_scale: f64,
    /// Initialisation window, s.
    pub init_window_s: f64,
    /// Minimum distance travelled in the window, m.
    pub init_min_distance_m: f64,
}

impl Default for TightConfig {
    fn default() -> Self {
        Self {
            weights: WeightModel::default(),
            sagnac: true,
            robust: RobustWeights::default(),
            reject_sigma: 4.0,
            delay_threshold_base_sigma: true,
            serial_correlation: true,
            iterations: 4,
            speed_sigma_mps: 0.1,
            lateral_sigma_mps: 0.1,
            yaw_rate_sigma_radps: 0.003,
            up_random_walk_m_per_sqrt_s: 0.1,
            bias_random_walk: 2e-5,
            clock_drift_random_walk: 0.5,
            clock_bias_random_walk: 0.5,
            init_sigma_bias_radps: 0.005,
            init_sigma_yaw_scale: 0.1,
            init_sigma_speed_scale: 0.02,
            init_window_s: 10.0,
            init_min_distance_m: 40.0,
        }
    }
}

/// One live estimate (at a pseudorange epoch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TightEstimate {
    /// Epoch, s.
    pub t_s: f64,
    /// Position, ECEF, m.
    pub ecef_m: [f64; 3],
    /// 1σ east, north, up, m.
    pub sigma_enu_m: [f64; 3],
    /// ENU yaw, rad.
    pub yaw_rad: f64,
    /// 1σ yaw, rad.
    pub sigma_yaw_rad: f64,
    /// Corrected speed, m/s.
    pub speed_mps: f64,
    /// Corrected yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Yaw-rate bias estimate, rad/s.
    pub yaw_rate_bias_radps: f64,
    /// Yaw-rate scale error estimate.
    pub yaw_rate_scale_error: f64,
    /// Speed scale error estimate.
    pub speed_scale_error: f64,
    /// Pseudoranges used with full weight / down-weighted / dropped in this epoch.
    pub used_full: u16,
    /// Down-weighted pseudoranges.
    pub downweighted: u16,
    /// Dropped pseudoranges.
    pub dropped: u16,
    /// True while initialising (the estimate is the SPP fix).
    pub initialising: bool,
    /// NLOS contamination estimated from the innovations ([`crate::robust`]; 0 while
    /// initialising or with fixed thresholds).
    pub nlos_contamination: f64,
}

/// The running filter.
#[derive(Debug, Clone)]
pub struct TightFilter {
    cfg: TightConfig,
    datum: Datum,
    x: Vx,
    p: Mx,
    /// The covariance reported with the estimate: [`TightFilter::p`] propagated with the same
    /// gains but the ranges' long-run variance ([`crate::serial`]); equal to it without.
    p_reported: Mx,
    t_s: f64,
    last_odom: Option<Odom>,
    contamination: Contamination,
    serial: SerialCorrelation,
}

impl TightFilter {
    fn new(cfg: TightConfig, datum: Datum, x: Vx, p: Mx, t_s: f64) -> Self {
        Self {
            cfg,
            datum,
            x,
            p,
            p_reported: p,
            t_s,
            last_odom: None,
            contamination: Contamination::new(cfg.robust),
            serial: SerialCorrelation::new(SERIAL_TAU_S),
        }
    }

    /// The NLOS contamination currently estimated from the innovations (0 with fixed thresholds).
    pub fn contamination(&self) -> f64 {
        self.contamination.eps()
    }

    /// Propagate with the held odometry to `t_s`.
    pub fn predict_to(&mut self, t_s: f64) {
        let dt = t_s - self.t_s;
        if dt <= 0.0 {
            return;
        }
        let (v_odo, w_odo) = self
            .last_odom
            .map(|o| (o.speed_mps, o.yaw_rate_radps))
            .unwrap_or((0.0, 0.0));
        let c = &self.cfg;
        let x = self.x;
        let psi = x[IPSI];
        let v = (1.0 + x[IKV]) * v_odo;
        let (s, co) = psi.sin_cos();
        let mut f = Mx::identity();
        f[(IE, IPSI)] = -v * s * dt;
        f[(IN, IPSI)] = v * co * dt;
        f[(IE, IKV)] = v_odo * co * dt;
        f[(IN, IKV)] = v_odo * s * dt;
        f[(IPSI, IBW)] = -dt;
        f[(IPSI, IKW)] = w_odo * dt;
        f[(ICB, ICD)] = dt;
        let mut xn = x;
        xn[IE] += v * co * dt;
        xn[IN] += v * s * dt;
        xn[IPSI] = wrap_pi(psi + ((1.0 + x[IKW]) * w_odo - x[IBW]) * dt);
        xn[ICB] += x[ICD] * dt;
        let mut q = Mx::zeros();
        // Along/cross-track velocity noise rotated into E/N.
        let (sa, sl) = (
            c.speed_sigma_mps.powi(2) * dt * dt,
            c.lateral_sigma_mps.powi(2) * dt * dt,
        );
        q[(IE, IE)] = sa * co * co + sl * s * s;
        q[(IN, IN)] = sa * s * s + sl * co * co;
        q[(IE, IN)] = (sa - sl) * s * co;
        q[(IN, IE)] = q[(IE, IN)];
        q[(IU, IU)] = c.up_random_walk_m_per_sqrt_s.powi(2) * dt;
        q[(IPSI, IPSI)] = c.yaw_rate_sigma_radps.powi(2) * dt * dt + 1e-7 * dt;
        q[(IBW, IBW)] = c.bias_random_walk.powi(2) * dt;
        q[(IKW, IKW)] = 1e-8 * dt;
        q[(IKV, IKV)] = 1e-8 * dt;
        q[(ICB, ICB)] = c.clock_bias_random_walk.powi(2) * dt;
        q[(ICD, ICD)] = c.clock_drift_random_walk.powi(2) * dt;
        q[(IISB, IISB)] = 1e-4 * dt;
        self.x = xn;
        self.p = f * self.p * f.transpose() + q;
        self.p_reported = f * self.p_reported * f.transpose() + q;
        self.t_s = t_s;
    }

    /// Hold a new odometry sample for the next prediction.
    pub fn set_odometry(&mut self, o: Odom) {
        self.last_odom = Some(o);
    }

    fn ecef(&self, x: &Vx) -> [f64; 3] {
        self.datum.enu_to_ecef([x[IE], x[IN], x[IU]])
    }

    /// Robust joint update with one epoch's pseudoranges. Returns (full, down-weighted, dropped).
    pub fn update(&mut self, obs: &[Pseudorange]) -> (u16, u16, u16) {
        let c = self.cfg;
        let wm = &c.weights;
        let act: Vec<&Pseudorange> = obs
            .iter()
            .filter(|o| {
                o.pr_m.is_finite()
                    && o.elevation_deg.is_none_or(|e| e >= wm.elevation_mask_deg)
                    && o.cn0_dbhz.is_none_or(|cn| cn >= wm.cn0_mask_dbhz)
            })
            .collect();
        let n = act.len();
        if n == 0 {
            return (0, 0, 0);
        }
        let x_pred = self.x;
        let p_pred = self.p;
        // ENU rows of the datum for projecting ECEF line-of-sight vectors.
        let e_rows = [
            self.datum.rotate_ecef_to_enu([1.0, 0.0, 0.0]),
            self.datum.rotate_ecef_to_enu([0.0, 1.0, 0.0]),
            self.datum.rotate_ecef_to_enu([0.0, 0.0, 1.0]),
        ];
        let base_var: Vec<f64> = act
            .iter()
            .map(|o| {
                let el = o.elevation_deg.unwrap_or(45.0).to_radians();
                wm.variance_m2(o, el)
            })
            .collect();
        let k_pos_factor = delay_threshold_factors(&c, &act, &base_var);
        let mut w = vec![1.0f64; n];
        let mut x_it = x_pred;
        let mut p_post = p_pred;
        let mut last_gain = None;
        let (mut k_neg, mut k_pos) = self.contamination.thresholds();
        for iteration in 0..c.iterations.max(1) {
            let rx = self.ecef(&x_it);
            let mut h = DMatrix::<f64>::zeros(n, NX);
            let mut y = DVector::<f64>::zeros(n);
            let mut r = DVector::<f64>::zeros(n);
            for (i, o) in act.iter().enumerate() {
                let (rho, los) = spp::range_and_los(o.sat_ecef_m, rx, c.sagnac);
                let glo = o.system == Constellation::Glonass;
                let pred = rho + x_it[ICB] + if glo { x_it[IISB] } else { 0.0 };
                // ∂ρ/∂ENU = −los in ENU.
                for k in 0..3 {
                    h[(i, k)] =
                        -(los[0] * e_rows[0][k] + los[1] * e_rows[1][k] + los[2] * e_rows[2][k]);
                }
                h[(i, ICB)] = 1.0;
                if glo {
                    h[(i, IISB)] = 1.0;
                }
                let dx = x_pred - x_it;
                let mut hdx = 0.0;
                for k in 0..NX {
                    hdx += h[(i, k)] * dx[k];
                }
                y[i] = o.pr_m - pred - hdx;
                r[i] = if w[i] > 0.0 { base_var[i] / w[i] } else { 1e12 };
            }
            let pd = DMatrix::<f64>::from_fn(NX, NX, |a, b| p_pred[(a, b)]);
            let s = &h * &pd * h.transpose() + DMatrix::from_diagonal(&r);
            if iteration == 0 {
                // Innovations at the predicted state, normalised by √S: the contamination
                // estimate's input (before any robust weight, so it cannot feed back on itself).
                let z: Vec<f64> = (0..n).map(|i| y[i] / s[(i, i)].sqrt()).collect();
                // How many measurements' worth the prediction holds, per range: 1 + R/HPHᵀ.
                let mut info: Vec<f64> = (0..n)
                    .map(|i| 1.0 + r[i] / (s[(i, i)] - r[i]).max(1e-12))
                    .collect();
                info.sort_by(f64::total_cmp);
                self.contamination.observe(self.t_s, &z, info[n / 2]);
                self.observe_serial(&act, &z);
                (k_neg, k_pos) = self.contamination.thresholds();
            }
            let Some(s_inv) = s.try_inverse() else { break };
            let k = &pd * h.transpose() * s_inv;
            let dxk = &k * &y;
            let mut xn = x_pred;
            for a in 0..NX {
                xn[a] += dxk[a];
            }
            let ikh = DMatrix::<f64>::identity(NX, NX) - &k * &h;
            let pn = &ikh * &pd * ikh.transpose() + &k * DMatrix::from_diagonal(&r) * k.transpose();
            p_post = Mx::from_fn(|a, b| pn[(a, b)]);
            last_gain = Some((k, ikh, r.clone()));
            x_it = xn;
            // Re-weight from post-fit residuals normalised by the measurement σ.
            let rx = self.ecef(&x_it);
            for (i, o) in act.iter().enumerate() {
                let (rho, _) = spp::range_and_los(o.sat_ecef_m, rx, c.sagnac);
                let glo = o.system == Constellation::Glonass;
                let v = o.pr_m - (rho + x_it[ICB] + if glo { x_it[IISB] } else { 0.0 });
                let z = v / base_var[i].sqrt();
                let kp = k_pos * k_pos_factor[i];
                w[i] = if z.abs() > c.reject_sigma {
                    0.0
                } else if z > kp {
                    kp / z
                } else if z < -k_neg {
                    k_neg / -z
                } else {
                    1.0
                };
            }
        }
        x_it[IPSI] = wrap_pi(x_it[IPSI]);
        self.x = x_it;
        self.p = 0.5 * (p_post + p_post.transpose());
        if let Some((k, ikh, r)) = last_gain {
            self.update_reported(&k, &ikh, &r);
        }
        let full = w.iter().filter(|&&v| v >= 1.0).count() as u16;
        let dropped = w.iter().filter(|&&v| v == 0.0).count() as u16;
        (full, n as u16 - full - dropped, dropped)
    }

    /// Fold this epoch's normalised innovations (at the prediction) into the serial-correlation
    /// estimate, each satellite keyed by constellation and id.
    fn observe_serial(&mut self, act: &[&Pseudorange], z: &[f64]) {
        let keys: Vec<(u64, f64)> = act
            .iter()
            .zip(z)
            .map(|(o, &zi)| (((o.system.index() as u64) << 32) | o.sat_id as u64, zi))
            .collect();
        self.serial
            .observe(self.t_s, &keys, self.contamination.scale());
    }

    /// The reported covariance after an update with gain `k` (I − KH = `ikh`, range variances
    /// `r`): the same gain, the ranges' long-run variance — `r` × the serial-correlation factor
    /// measured up to the previous epoch (Joseph form). The filter's own P keeps R, so the
    /// estimate is the same with or without.
    fn update_reported(&mut self, k: &DMatrix<f64>, ikh: &DMatrix<f64>, r: &DVector<f64>) {
        let serial = if self.cfg.serial_correlation {
            self.serial.factor()
        } else {
            1.0
        };
        let ph = DMatrix::<f64>::from_fn(NX, NX, |a, b| self.p_reported[(a, b)]);
        let pn =
            ikh * &ph * ikh.transpose() + k * DMatrix::from_diagonal(&(r * serial)) * k.transpose();
        let pn = Mx::from_fn(|a, b| pn[(a, b)]);
        self.p_reported = 0.5 * (pn + pn.transpose());
    }

    fn estimate(&self, t_s: f64, counts: (u16, u16, u16)) -> TightEstimate {
        let (v, w) = self
            .last_odom
            .map(|o| (o.speed_mps, o.yaw_rate_radps))
            .unwrap_or((0.0, 0.0));
        TightEstimate {
            t_s,
            ecef_m: self.ecef(&self.x),
            sigma_enu_m: [
                self.p_reported[(IE, IE)].sqrt(),
                self.p_reported[(IN, IN)].sqrt(),
                self.p_reported[(IU, IU)].sqrt(),
            ],
            yaw_rad: self.x[IPSI],
            sigma_yaw_rad: self.p_reported[(IPSI, IPSI)].sqrt(),
            speed_mps: (1.0 + self.x[IKV]) * v,
            yaw_rate_radps: (1.0 + self.x[IKW]) * w - self.x[IBW],
            yaw_rate_bias_radps: self.x[IBW],
            yaw_rate_scale_error: self.x[IKW],
            speed_scale_error: self.x[IKV],
            used_full: counts.0,
            downweighted: counts.1,
            dropped: counts.2,
            initialising: false,
            nlos_contamination: self.contamination.eps(),
        }
    }
}

/// Per range, the factor on the positive (delay) threshold: √(base / inflated variance) with
/// [`TightConfig::delay_threshold_base_sigma`], else 1 (the inflated σ, as the negative side).
fn delay_threshold_factors(c: &TightConfig, act: &[&Pseudorange], var_m2: &[f64]) -> Vec<f64> {
    act.iter()
        .zip(var_m2)
        .map(|(o, v)| match c.delay_threshold_base_sigma {
            true => (c.weights.base_variance_m2(o) / v).sqrt().min(1.0),
            false => 1.0,
        })
        .collect()
}

/// Run the filter over a whole recording (odometry and pseudorange epochs, time order), giving one
/// live estimate per pseudorange epoch.
pub fn run(odom: &[Odom], epochs: &[Epoch], cfg: &TightConfig) -> Vec<TightEstimate> {
    let spp_cfg = SppConfig {
        weights: cfg.weights,
        sagnac: cfg.sagnac,
        ..Default::default()
    };
    let mut out = Vec::with_capacity(epochs.len());
    // --- initialisation: SPP fixes as output, buffer until the window is long enough.
    let mut prior = None;
    let mut spp_fixes: Vec<(usize, spp::SppFix)> = Vec::new();
    let mut datum: Option<Datum> = None;
    for (k, e) in epochs.iter().enumerate() {
        let fix = spp::solve(&e.obs, &spp_cfg, prior).ok();
        if let Some(f) = &fix {
            prior = Some(f.ecef_m);
            if datum.is_none() {
                datum = Some(Datum::new(f.lat_deg, f.lon_deg, f.height_m));
            }
            out.push(spp_estimate(e.t_s, f));
            spp_fixes.push((k, f.clone()));
        }
        let Some(d) = datum else { continue };
        let t_first = epochs[spp_fixes[0].0].t_s;
        if e.t_s - t_first < cfg.init_window_s {
            continue;
        }
        // Dead-reckoned track (heading 0 at the window start) at every fix epoch.
        let t_fixes: Vec<f64> = spp_fixes.iter().map(|(i, _)| epochs[*i].t_s).collect();
        let dr = dead_reckon(odom, &t_fixes);
        let dist: f64 = dr
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        if dist < cfg.init_min_distance_m {
            continue;
        }
        let enu: Vec<[f64; 2]> = spp_fixes
            .iter()
            .map(|(_, f)| {
                let p = d.ecef_to_enu(f.ecef_m);
                [p[0], p[1]]
            })
            .collect();
        let Some((th, p0, _)) = fit_track(&dr, &enu, 15.0, 10) else {
            continue;
        };
        let (x, p) = initial_state(cfg, &d, &spp_fixes, epochs, th, p0);
        let mut filt = TightFilter::new(*cfg, d, x, p, t_first);
        // Replay the buffer from the window start to now (replaces nothing already output).
        replay(&mut filt, odom, &epochs[spp_fixes[0].0..=k], None);
        // --- live phase
        let mut live = Vec::new();
        replay(&mut filt, odom, &epochs[k + 1..], Some(&mut live));
        out.extend(live);
        break;
    }
    out
}

/// The live estimate while initialising: the SPP fix itself.
fn spp_estimate(t_s: f64, f: &spp::SppFix) -> TightEstimate {
    TightEstimate {
        t_s,
        ecef_m: f.ecef_m,
        sigma_enu_m: f.sigma_enu_m,
        yaw_rad: f64::NAN,
        sigma_yaw_rad: f64::NAN,
        speed_mps: f64::NAN,
        yaw_rate_radps: f64::NAN,
        yaw_rate_bias_radps: 0.0,
        yaw_rate_scale_error: 0.0,
        speed_scale_error: 0.0,
        used_full: f.used as u16,
        downweighted: 0,
        dropped: f.excluded.len() as u16,
        initialising: true,
        nlos_contamination: 0.0,
    }
}

/// The fix's GPS receiver clock (the first constellation's without GPS), m; 0 without any.
fn gps_clock_m(f: &spp::SppFix) -> f64 {
    f.clocks_m
        .iter()
        .find(|c| c.0 == Constellation::Gps)
        .or(f.clocks_m.first())
        .map(|c| c.1)
        .unwrap_or(0.0)
}

/// Initial state and covariance after the track fit: position `p0`, height the median SPP up,
/// yaw `th`, clock bias from the first fix and drift from the first and last, and the prior σs.
fn initial_state(
    cfg: &TightConfig,
    d: &Datum,
    spp_fixes: &[(usize, spp::SppFix)],
    epochs: &[Epoch],
    th: f64,
    p0: [f64; 2],
) -> (Vx, Mx) {
    let mut ups: Vec<f64> = spp_fixes
        .iter()
        .map(|(_, f)| d.ecef_to_enu(f.ecef_m)[2])
        .collect();
    ups.sort_by(f64::total_cmp);
    let clk0 = gps_clock_m(&spp_fixes[0].1);
    let mut x = Vx::zeros();
    x[IE] = p0[0];
    x[IN] = p0[1];
    x[IU] = ups[ups.len() / 2];
    x[IPSI] = th;
    x[ICB] = clk0;
    if spp_fixes.len() >= 2 {
        let (a, b) = (&spp_fixes[0], &spp_fixes[spp_fixes.len() - 1]);
        let dt = epochs[b.0].t_s - epochs[a.0].t_s;
        if dt > 0.0 {
            x[ICD] = (gps_clock_m(&b.1) - gps_clock_m(&a.1)) / dt;
        }
    }
    let mut p = Mx::zeros();
    for (i, s) in [
        (IE, 10.0),
        (IN, 10.0),
        (IU, 20.0),
        (IPSI, 0.1),
        (IBW, cfg.init_sigma_bias_radps),
        (IKW, cfg.init_sigma_yaw_scale),
        (IKV, cfg.init_sigma_speed_scale),
        (ICB, 30.0),
        (ICD, 5.0),
        (IISB, 20.0),
    ] {
        p[(i, i)] = s * s;
    }
    (x, p)
}

/// Feed epochs through the filter (odometry at or before each epoch first), collecting estimates.
fn replay(
    filt: &mut TightFilter,
    odom: &[Odom],
    epochs: &[Epoch],
    mut out: Option<&mut Vec<TightEstimate>>,
) {
    for e in epochs {
        // Odometry strictly before this epoch advances the state; the one at the epoch is held next.
        let lo = odom.partition_point(|o| o.t_s < filt.t_s);
        let hi = odom.partition_point(|o| o.t_s < e.t_s);
        for o in &odom[lo..hi] {
            if o.t_s > filt.t_s {
                filt.predict_to(o.t_s);
            }
            filt.set_odometry(*o);
        }
        filt.predict_to(e.t_s);
        let counts = filt.update(&e.obs);
        // Odometry stamped at the epoch is held for the next interval (after the update, so the
        // update sees the state predicted with the previous sample).
        if let Some(o) = odom.get(hi).filter(|o| o.t_s == e.t_s) {
            filt.set_odometry(*o);
        }
        if let Some(v) = out.as_deref_mut() {
            v.push(filt.estimate(e.t_s, counts));
        }
    }
}

/// Heading of an estimate in degrees from North (NaN while initialising).
pub fn heading_deg(e: &TightEstimate) -> f64 {
    if e.yaw_rad.is_finite() {
        yaw_to_heading_deg(e.yaw_rad)
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests;
