//! Weighted least-squares single-point positioning (SPP) from pseudoranges.
//!
//! Unknowns: receiver ECEF position and **one receiver clock bias per constellation** (GPS and
//! GLONASS clocks differ by an inter-system bias, so each system gets its own clock, in metres).
//! The measurement model for satellite *i* of system *s* is
//!
//! ```text
//! ρᵢ = | R₃(ωₑ·τᵢ)·xˢᵃᵗᵢ − x | + c·δtₛ + εᵢ,      τᵢ = |xˢᵃᵗᵢ − x| / c
//! ```
//!
//! where `R₃(ωₑτ)` is the **Sagnac (Earth-rotation) correction**: satellite positions are given in
//! the ECEF frame of the transmit time, and the Earth turns by ωₑτ (≈ 70 ms × 7.29e-5 rad/s) while
//! the signal travels, which moves the receiver up to ~30 m in that frame. Satellite clock and
//! atmosphere are assumed removed by the data provider (smartLoc says so).
//!
//! Gauss–Newton iterations solve the weighted normal equations `(HᵀWH) δ = HᵀW r`. Weights are
//! `1/σᵢ²` with σᵢ² from [`WeightModel`]: the provider's variance (or a zenith σ), inflated at low
//! elevation (`1/sin²el`) and low C/N0 (`10^((C/N0_ref − C/N0)/10)`, the SIGMA-ε form) — low and weak
//! signals in urban canyons are the ones that arrive by reflection.
//!
//! **Fault exclusion** (residual based): after convergence, if the weighted sum of squared residuals
//! exceeds the χ² quantile for `n − m` degrees of freedom, the measurement with the largest
//! standardised residual is dropped and the solve repeats, while redundancy remains.
//!
//! Outputs: position, clocks, PDOP (from the unweighted geometry, as receivers report it) and 1σ
//! east/north/up from the weighted covariance (scaled by the a-posteriori variance factor when that
//! exceeds one, so a poor fit reports a poor σ).

use landfix_core::geodesy::{Datum, ecef_to_geodetic};
use nalgebra::{DMatrix, DVector};

/// Speed of light, m/s.
pub const C_MPS: f64 = 299_792_458.0;
/// WGS-84 Earth rotation rate, rad/s.
pub const OMEGA_E_RADPS: f64 = 7.292_115_146_7e-5;

/// GNSS constellation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Constellation {
    /// GPS.
    Gps,
    /// SBAS.
    Sbas,
    /// GLONASS.
    Glonass,
    /// Galileo.
    Galileo,
    /// QZSS.
    Qzss,
    /// BeiDou.
    Beidou,
}

impl Constellation {
    /// From the smartLoc / libRSF system code (1 GPS, 2 SBAS, 4 GLONASS, 8 Galileo, 16 QZSS, 32 BeiDou).
    pub fn from_librsf_code(code: i64) -> Option<Self> {
        Some(match code {
            1 => Self::Gps,
            2 => Self::Sbas,
            4 => Self::Glonass,
            8 => Self::Galileo,
            16 => Self::Qzss,
            32 => Self::Beidou,
            _ => return None,
        })
    }

    /// Index used for the clock state (stable order).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One pseudorange observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pseudorange {
    /// Pseudorange, m (satellite clock and atmosphere removed).
    pub pr_m: f64,
    /// Provider's variance, m² (None: use the weight model's zenith σ).
    pub var_m2: Option<f64>,
    /// Satellite position at transmit time, ECEF, m.
    pub sat_ecef_m: [f64; 3],
    /// Satellite number within its system.
    pub sat_id: u32,
    /// Constellation.
    pub system: Constellation,
    /// Elevation from the provider, degrees (None: computed from the position estimate).
    pub elevation_deg: Option<f64>,
    /// Carrier-to-noise density, dB-Hz.
    pub cn0_dbhz: Option<f64>,
}

/// Measurement variance model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightModel {
    /// Use the provider's variance as the base (else `sigma_zenith_m²`).
    pub use_provider_variance: bool,
    /// Base σ at zenith when no provider variance, m.
    pub sigma_zenith_m: f64,
    /// Apply the `1/sin²(el)` elevation inflation.
    pub elevation: bool,
    /// C/N0 at or above which no inflation applies, dB-Hz (None: no C/N0 weighting).
    pub cn0_ref_dbhz: Option<f64>,
    /// Elevation mask, degrees.
    pub elevation_mask_deg: f64,
    /// C/N0 mask, dB-Hz.
    pub cn0_mask_dbhz: f64,
}

impl Default for WeightModel {
    fn default() -> Self {
        Self {
            use_provider_variance: true,
            sigma_zenith_m: 5.0,
            elevation: true,
            cn0_ref_dbhz: Some(45.0),
            elevation_mask_deg: 10.0,
            cn0_mask_dbhz: 0.0,
        }
    }
}

impl WeightModel {
    /// Variance of one observation, m², for a given elevation (rad).
    pub fn variance_m2(&self, obs: &Pseudorange, el_rad: f64) -> f64 {
        let base = self.base_variance_m2(obs);
        let el_f = if self.elevation {
            1.0 / el_rad.sin().max(0.1).powi(2)
        } else {
            1.0
        };
        let cn0_f = match (self.cn0_ref_dbhz, obs.cn0_dbhz) {
            (Some(r), Some(c)) => 10f64.powf(((r - c).max(0.0)) / 10.0),
            _ => 1.0,
        };
        base * el_f * cn0_f
    }

    /// The base variance, m², before the elevation and C/N0 inflation: the provider's (or
    /// `sigma_zenith_m²`), the ranging noise of an unobstructed signal at zenith.
    pub fn base_variance_m2(&self, obs: &Pseudorange) -> f64 {
        match (self.use_provider_variance, obs.var_m2) {
            (true, Some(v)) if v > 0.0 => v,
            _ => self.sigma_zenith_m * self.sigma_zenith_m,
        }
    }
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SppConfig {
    /// Variance model and masks.
    pub weights: WeightModel,
    /// Apply the Sagnac correction.
    pub sagnac: bool,
    /// Residual-based fault exclusion.
    pub fault_exclusion: bool,
    /// False-alarm probability of the χ² test.
    pub p_false_alarm: f64,
    /// At most this many exclusions per epoch.
    pub max_exclusions: usize,
    /// Scale the covariance by the a-posteriori variance factor when > 1.
    pub scale_by_variance_factor: bool,
    /// NLOS-aware asymmetric re-weighting after fault exclusion (see [`AsymmetricHuber`]).
    pub asymmetric: Option<AsymmetricHuber>,
}

/// Asymmetric Huber re-weighting: a post-fit residual `z = v/σ` beyond `k_pos` (measured range
/// longer than predicted, the NLOS side) gets weight `k_pos/z`, beyond `−k_neg` weight `k_neg/|z|`.
/// With a small `k_pos` the fit tracks the *lower envelope* of the ranges; the receiver clock
/// absorbs the common offset that this implies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AsymmetricHuber {
    /// Threshold on the positive side, σ.
    pub k_pos: f64,
    /// Threshold on the negative side, σ.
    pub k_neg: f64,
    /// Re-weighting rounds.
    pub iterations: usize,
}

impl Default for SppConfig {
    fn default() -> Self {
        Self {
            weights: WeightModel::default(),
            sagnac: true,
            fault_exclusion: true,
            p_false_alarm: 1e-3,
            max_exclusions: 4,
            scale_by_variance_factor: true,
            asymmetric: None,
        }
    }
}

/// Why an epoch has no fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SppError {
    /// Fewer usable measurements than unknowns.
    #[error("{have} usable measurements for {need} unknowns")]
    TooFew {
        /// Usable measurements.
        have: usize,
        /// Unknowns (3 + clocks).
        need: usize,
    },
    /// The normal matrix is singular (bad geometry).
    #[error("singular geometry")]
    Singular,
    /// Gauss–Newton did not converge.
    #[error("no convergence")]
    NoConvergence,
}

/// One single-point fix.
#[derive(Debug, Clone, PartialEq)]
pub struct SppFix {
    /// Receiver position, ECEF, m.
    pub ecef_m: [f64; 3],
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// Clock bias per constellation present, m.
    pub clocks_m: Vec<(Constellation, f64)>,
    /// Position DOP (unweighted geometry).
    pub pdop: f64,
    /// 1σ east, north, up, m.
    pub sigma_enu_m: [f64; 3],
    /// A-posteriori variance factor (weighted SSE / redundancy; NaN without redundancy).
    pub variance_factor: f64,
    /// Measurements used.
    pub used: usize,
    /// Indices (into the input slice) of the excluded measurements.
    pub excluded: Vec<usize>,
}

/// Geometric range with optional Sagnac correction, and the line-of-sight unit vector (receiver → satellite).
pub fn range_and_los(sat: [f64; 3], rx: [f64; 3], sagnac: bool) -> (f64, [f64; 3]) {
    let d0 = [sat[0] - rx[0], sat[1] - rx[1], sat[2] - rx[2]];
    let mut s = sat;
    if sagnac {
        let tau = (d0[0] * d0[0] + d0[1] * d0[1] + d0[2] * d0[2]).sqrt() / C_MPS;
        let (sn, cs) = (OMEGA_E_RADPS * tau).sin_cos();
        s = [
            cs * sat[0] + sn * sat[1],
            -sn * sat[0] + cs * sat[1],
            sat[2],
        ];
    }
    let d = [s[0] - rx[0], s[1] - rx[1], s[2] - rx[2]];
    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    (r, [d[0] / r, d[1] / r, d[2] / r])
}

/// Elevation of a line of sight seen from `rx`, rad.
pub fn elevation_rad(rx: [f64; 3], los: [f64; 3]) -> f64 {
    let n = (rx[0] * rx[0] + rx[1] * rx[1] + rx[2] * rx[2]).sqrt();
    if n < 1.0 {
        return std::f64::consts::FRAC_PI_2;
    }
    // Geocentric up is within 0.2° of geodetic up: good enough for weighting.
    let up = [rx[0] / n, rx[1] / n, rx[2] / n];
    (los[0] * up[0] + los[1] * up[1] + los[2] * up[2])
        .clamp(-1.0, 1.0)
        .asin()
}

/// Standard normal quantile (Acklam's rational approximation, |ε| < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let pl = 0.02425;
    if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// Upper χ² quantile with `k` degrees of freedom at false-alarm probability `p_fa`
/// (Wilson–Hilferty; within ~1 % for k ≥ 3, conservative enough for a test threshold at k = 1, 2).
pub fn chi2_quantile(k: usize, p_fa: f64) -> f64 {
    let k = k.max(1) as f64;
    let z = normal_quantile(1.0 - p_fa);
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

struct Lsq {
    x: DVector<f64>,
    n_inv: DMatrix<f64>,
    std_res: Vec<f64>,
    sse: f64,
}

/// Solve one epoch. `prior_ecef_m` seeds Gauss–Newton (the Earth's centre works too, just slower).
pub fn solve(
    obs: &[Pseudorange],
    cfg: &SppConfig,
    prior_ecef_m: Option<[f64; 3]>,
) -> Result<SppFix, SppError> {
    let wm = &cfg.weights;
    // Masks on provider values first (elevation from the provider when given).
    let mut active: Vec<usize> = (0..obs.len())
        .filter(|&i| {
            let o = &obs[i];
            o.pr_m.is_finite()
                && o.sat_ecef_m.iter().all(|v| v.is_finite())
                && o.elevation_deg.is_none_or(|e| e >= wm.elevation_mask_deg)
                && o.cn0_dbhz.is_none_or(|c| c >= wm.cn0_mask_dbhz)
        })
        .collect();
    let mut excluded = Vec::new();
    let mut x0 = prior_ecef_m.unwrap_or([0.0; 3]);
    loop {
        let systems = systems_of(obs, &active);
        let m = 3 + systems.len();
        if active.len() < m {
            return Err(SppError::TooFew {
                have: active.len(),
                need: m,
            });
        }
        let sol = gauss_newton(obs, &active, &systems, cfg, x0)?;
        x0 = [sol.x[0], sol.x[1], sol.x[2]];
        let dof = active.len() - m;
        let too_many = excluded.len() >= cfg.max_exclusions;
        if cfg.fault_exclusion
            && dof >= 1
            && !too_many
            && sol.sse > chi2_quantile(dof, cfg.p_false_alarm)
            && active.len() > m + 1
        {
            let worst = (0..active.len())
                .max_by(|&a, &b| sol.std_res[a].abs().total_cmp(&sol.std_res[b].abs()))
                .unwrap_or(0);
            excluded.push(active.remove(worst));
            continue;
        }
        let sol = match cfg.asymmetric {
            Some(a) => asymmetric_refit(obs, &active, &systems, cfg, sol, a)?,
            None => sol,
        };
        return Ok(finish(obs, &active, &systems, cfg, sol, dof, excluded));
    }
}

fn asymmetric_refit(
    obs: &[Pseudorange],
    active: &[usize],
    systems: &[Constellation],
    cfg: &SppConfig,
    mut sol: Lsq,
    a: AsymmetricHuber,
) -> Result<Lsq, SppError> {
    let mut xw = vec![1.0f64; active.len()];
    for _ in 0..a.iterations {
        // std_res is v·√w with w = xw/σ², so z = v/σ = std_res/√xw.
        for (i, r) in sol.std_res.iter().enumerate() {
            let z = r / xw[i].sqrt();
            xw[i] = if z > a.k_pos {
                a.k_pos / z
            } else if z < -a.k_neg {
                a.k_neg / -z
            } else {
                1.0
            };
        }
        let x0 = [sol.x[0], sol.x[1], sol.x[2]];
        sol = gauss_newton_w(obs, active, systems, cfg, x0, Some(&xw))?;
    }
    Ok(sol)
}

fn systems_of(obs: &[Pseudorange], active: &[usize]) -> Vec<Constellation> {
    let mut s: Vec<Constellation> = active.iter().map(|&i| obs[i].system).collect();
    s.sort();
    s.dedup();
    s
}

fn gauss_newton(
    obs: &[Pseudorange],
    active: &[usize],
    systems: &[Constellation],
    cfg: &SppConfig,
    x0: [f64; 3],
) -> Result<Lsq, SppError> {
    gauss_newton_w(obs, active, systems, cfg, x0, None)
}

/// Gauss–Newton with optional extra per-measurement weight factors (robust re-weighting).
fn gauss_newton_w(
    obs: &[Pseudorange],
    active: &[usize],
    systems: &[Constellation],
    cfg: &SppConfig,
    x0: [f64; 3],
    extra_w: Option<&[f64]>,
) -> Result<Lsq, SppError> {
    let m = 3 + systems.len();
    let n = active.len();
    let mut x = DVector::<f64>::zeros(m);
    x[0] = x0[0];
    x[1] = x0[1];
    x[2] = x0[2];
    let near_earth = (x0[0].powi(2) + x0[1].powi(2) + x0[2].powi(2)).sqrt() > 6.0e6;
    for iter in 0..20 {
        let rx = [x[0], x[1], x[2]];
        // Until the position is near the Earth's surface, elevation is meaningless: unit weights.
        let weighted = near_earth || iter >= 3;
        let mut h = DMatrix::<f64>::zeros(n, m);
        let mut r = DVector::<f64>::zeros(n);
        let mut w = DVector::<f64>::zeros(n);
        for (row, &i) in active.iter().enumerate() {
            let o = &obs[i];
            let (rho, los) = range_and_los(o.sat_ecef_m, rx, cfg.sagnac && weighted);
            let k = systems.iter().position(|&s| s == o.system).unwrap_or(0);
            r[row] = o.pr_m - (rho + x[3 + k]);
            h[(row, 0)] = -los[0];
            h[(row, 1)] = -los[1];
            h[(row, 2)] = -los[2];
            h[(row, 3 + k)] = 1.0;
            let el = o
                .elevation_deg
                .map(f64::to_radians)
                .unwrap_or_else(|| elevation_rad(rx, los));
            w[row] = if weighted {
                extra_w.map(|e| e[row]).unwrap_or(1.0) / cfg.weights.variance_m2(o, el)
            } else {
                1.0
            };
        }
        let ht_w = h.transpose() * DMatrix::from_diagonal(&w);
        let nmat = &ht_w * &h;
        let n_inv = nmat.try_inverse().ok_or(SppError::Singular)?;
        let dx = &n_inv * (&ht_w * &r);
        x += &dx;
        let step = (dx[0].powi(2) + dx[1].powi(2) + dx[2].powi(2)).sqrt();
        if weighted && step < 1e-4 {
            // Residuals at the solution.
            let mut std_res = Vec::with_capacity(n);
            let mut sse = 0.0;
            let rx = [x[0], x[1], x[2]];
            for (row, &i) in active.iter().enumerate() {
                let o = &obs[i];
                let (rho, _) = range_and_los(o.sat_ecef_m, rx, cfg.sagnac);
                let k = systems.iter().position(|&s| s == o.system).unwrap_or(0);
                let v = o.pr_m - (rho + x[3 + k]);
                sse += v * v * w[row];
                std_res.push(v * w[row].sqrt());
            }
            return Ok(Lsq {
                x,
                n_inv,
                std_res,
                sse,
            });
        }
    }
    Err(SppError::NoConvergence)
}

fn finish(
    obs: &[Pseudorange],
    active: &[usize],
    systems: &[Constellation],
    cfg: &SppConfig,
    sol: Lsq,
    dof: usize,
    excluded: Vec<usize>,
) -> SppFix {
    let ecef = [sol.x[0], sol.x[1], sol.x[2]];
    let (lat, lon, h) = ecef_to_geodetic(ecef);
    let datum = Datum::new(lat, lon, h);
    // Rotate the position covariance into ENU: C_enu = R C_ecef Rᵀ (rows of R = E, N, U in ECEF).
    let rows: Vec<[f64; 3]> = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        .iter()
        .map(|&e| datum.rotate_ecef_to_enu(e))
        .collect();
    // rows[j][i] = component i of ECEF axis j in ENU, so R[i][j] = rows[j][i].
    let vf = if dof > 0 {
        sol.sse / dof as f64
    } else {
        f64::NAN
    };
    let scale = if cfg.scale_by_variance_factor && vf.is_finite() && vf > 1.0 {
        vf
    } else {
        1.0
    };
    let mut sig = [0.0; 3];
    for (i, s) in sig.iter_mut().enumerate() {
        let mut v = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                v += rows[a][i] * sol.n_inv[(a, b)] * rows[b][i];
            }
        }
        *s = (v * scale).max(0.0).sqrt();
    }
    // PDOP from the unweighted geometry at the solution.
    let m = 3 + systems.len();
    let mut g = DMatrix::<f64>::zeros(active.len(), m);
    for (row, &i) in active.iter().enumerate() {
        let (_, los) = range_and_los(obs[i].sat_ecef_m, ecef, cfg.sagnac);
        let k = systems
            .iter()
            .position(|&s| s == obs[i].system)
            .unwrap_or(0);
        g[(row, 0)] = -los[0];
        g[(row, 1)] = -los[1];
        g[(row, 2)] = -los[2];
        g[(row, 3 + k)] = 1.0;
    }
    let pdop = (g.transpose() * &g)
        .try_inverse()
        .map(|q| (q[(0, 0)] + q[(1, 1)] + q[(2, 2)]).sqrt())
        .unwrap_or(f64::NAN);
    SppFix {
        ecef_m: ecef,
        lat_deg: lat,
        lon_deg: lon,
        height_m: h,
        clocks_m: systems
            .iter()
            .enumerate()
            .map(|(k, &s)| (s, sol.x[3 + k]))
            .collect(),
        pdop,
        sigma_enu_m: sig,
        variance_factor: vf,
        used: active.len(),
        excluded,
    }
}

#[cfg(test)]
mod tests;
