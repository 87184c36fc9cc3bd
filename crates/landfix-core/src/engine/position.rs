//! The position stage, paper §4.3: dead reckoning (eq. (10): the mean moved at every output step
//! by the speed and the mid-step yaw, the covariance propagated at the covariance rate with the
//! heading and odometer-scale errors as consider parameters) and the GNSS position update
//! (eq. (11)). Paper mode fuses every fix at arrival; extended mode fuses it at its epoch through
//! the filter's history, behind a chi-square gate, with staged re-acquisition after a long outage
//! and a rate-bounded blend that keeps the output continuous.
//!
//! The stage owns its filter, the datum, the held vertical (the last accepted fix's height, paper
//! mode's output; extended mode outputs the vertical channel's, `vertical.rs`) and the output
//! blend. It receives the other stages' couplings as values: the speed and yaw of
//! each output step ([`DrMotion`]), the heading's [`Consider`] block and the scale's relative
//! variance at each covariance step, the heading filter's I − KH and the scale's change factor.

use nalgebra::{Matrix2, Matrix3, Vector2};

use crate::config::{Config, Mode};
use crate::geodesy::{Datum, GeodeticTrack};
use crate::position_kf::{DrStep, FixOutcome, GnssErrorModel, PositionKf};
use crate::sample::GnssFix;
use crate::stored_state::StoredState;

use super::adapt::Adapt;
use super::heading::{Consider, YawStep};
use super::restore::m2;
use super::speed::SpeedErrorModel;
use super::yaw_sin_cos::YawSinCos;

/// Speed bound over a gap in the output (see [`PositionStage::dead_reckon`]), m/s: a ground
/// vehicle's top speed.
const GAP_MAX_SPEED_MPS: f64 = 150.0;
/// Smallest PDOP believed (a perfect geometry gives about 1; smaller is a receiver artefact).
const MIN_PDOP: f64 = 0.5;
/// Vertical σ from the horizontal one when the receiver gives none (VDOP ≈ 1.5 HDOP for a
/// typical open-sky constellation).
const SIGMA_UP_PER_HORIZONTAL: f64 = 1.5;
/// DR error allowed between two re-acquisition candidates besides their own noise, m (1σ).
const REACQ_DR_SIGMA_M: f64 = 0.5;
/// A filter correction is "explained" up to this many of the filter's own position σ before it.
const BLEND_EXPLAINED_SIGMA: f64 = 5.0;
/// Time constant at which the unexplained part of the blend offset decays, s.
const BLEND_EXCESS_TAU_S: f64 = 2.0;

/// The motion over one output step, from the speed and heading stages.
#[derive(Debug, Clone, Copy)]
pub(super) struct DrMotion {
    /// Speed driven (zero while held at zero velocity or over a gap), m/s.
    pub v_mps: f64,
    /// The speed filter's speed (bounds the distance over a gap), m/s.
    pub v_filter_mps: f64,
    /// The step spans a gap in the output: the motion is unknown.
    pub gap: bool,
    /// The yaw over the step, when the heading is known.
    pub yaw: Option<YawStep>,
    /// Eq. (10)'s speed-error density over the step.
    pub speed_error_density: f64,
}

/// Unused fixes of one GNSS update (counted in the reject counters).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct FixRejects {
    pub gnss_position: u32,
    pub too_late: u32,
}

/// What the position stage reports with a solution (blended output).
#[derive(Debug, Clone, Copy)]
pub(super) struct PositionReport {
    pub east_north_m: Vector2<f64>,
    pub cov_m2: Matrix2<f64>,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    pub up_m: f64,
    pub sigma_up_m: f64,
    pub last_reset_m: f64,
    pub initialised: bool,
    pub has_datum: bool,
}

/// A GNSS fix waiting for staged re-acquisition.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    t_meas_s: f64,
    z: Vector2<f64>,
    r: Matrix2<f64>,
    nu: Vector2<f64>,
}

/// Offset between the output and the filter's position after a correction: the output stays
/// continuous and moves to the estimate at a bounded rate (`position.blend_rate_mps`).
///
/// The bound holds only for what the filter's own σ explains: each absorbed correction adds
/// at most BLEND_EXPLAINED_SIGMA·σ (σ of the filter's position before it) to `explained_m`,
/// which shrinks at the blend rate like the offset. The part of the offset beyond
/// `explained_m` (a consistent GNSS track far from a wrong prior, corrections piling up) decays
/// in proportion to its size, with BLEND_EXCESS_TAU_S. Without a speed source the position was
/// not dead-reckoned and the offset is dropped at once (see [`PositionStage::blend_step`]).
/// While every correction is explained (all gated fixes are: the gate bounds them near 3.7σ)
/// this is the plain rate-bounded blend, bit for bit.
#[derive(Debug, Clone, Copy, Default)]
struct Blend {
    offset: Vector2<f64>,
    explained_m: f64,
}

impl Blend {
    /// The filter moved by `correction`; the output stays where it was. `sigma_prior_m`: the
    /// filter's horizontal position σ before the correction.
    fn absorb(&mut self, correction: Vector2<f64>, sigma_prior_m: f64) {
        self.offset -= correction;
        self.explained_m += correction
            .norm()
            .min(BLEND_EXPLAINED_SIGMA * sigma_prior_m.max(0.0));
    }

    /// Shrink the offset by `step_m` over `dt` s (never past zero), faster for its unexplained part.
    fn shrink(&mut self, step_m: f64, dt: f64) {
        let n = self.offset.norm();
        if n > 0.0 {
            let excess = (n - self.explained_m).max(0.0);
            let step = step_m.max(excess * (dt / BLEND_EXCESS_TAU_S).min(1.0));
            self.offset *= ((n - step) / n).max(0.0);
        }
        self.explained_m = (self.explained_m - step_m).max(0.0);
    }
}

/// How a fix is fused, chosen with the mode.
#[derive(Debug, Clone, Copy)]
enum FixPolicy {
    /// Paper: at arrival, ungated.
    AtArrival,
    /// Extended: at its epoch, gated, staged re-acquisition after a long outage.
    Gated(Gate),
}

/// The extended fix policy's gate and re-acquisition settings.
#[derive(Debug, Clone, Copy)]
struct Gate {
    gate_chi2: f64,
    reacquire_after_s: f64,
    tolerance_sigma: f64,
    fixes: usize,
}

/// Position KF (§4.3), its datum, the dead-reckoning cursor and the output blend.
#[derive(Debug, Clone)]
pub(super) struct PositionStage {
    kf: PositionKf,
    datum: Option<Datum>,
    geodetic: GeodeticTrack,
    up_m: f64,
    sigma_up_m: f64,
    pdop_held: Option<f64>,
    sin_cos: YawSinCos,
    /// Σ speed-error density·dt since the last covariance step (see `dead_reckon`).
    var_speed_dt_sum: f64,
    speed_error: SpeedErrorModel,
    policy: FixPolicy,
    /// Extended and `gnss.use_receiver_sigma`: the receiver's σ when it gives one.
    receiver_sigma: bool,
    default_pdop: f64,
    sigma_uere_m: f64,
    blend_rate_mps: f64,
    candidates: Vec<Candidate>,
    blend: Blend,
    last_fix_s: Option<f64>,
    last_reset_m: f64,
    /// The newest fix's (lat, lon, height) and its ENU about the datum: [`PositionStage::fix_up`]
    /// reads the fix [`PositionStage::on_fix`] has just converted (one conversion per fix).
    fix_enu: Option<([f64; 3], [f64; 3])>,
}

impl PositionStage {
    pub fn new(cfg: &Config) -> Self {
        let (p, g) = (&cfg.position, &cfg.gnss);
        let (consider, correlated_fraction, policy) = match cfg.mode {
            Mode::Paper => (false, 0.0, FixPolicy::AtArrival),
            Mode::Extended => (
                true,
                g.correlated_fraction,
                FixPolicy::Gated(Gate {
                    gate_chi2: p.gate_chi2,
                    reacquire_after_s: p.reacquire_after_s,
                    tolerance_sigma: p.reacquire_tolerance_sigma,
                    fixes: p.reacquire_fixes as usize,
                }),
            ),
        };
        let gnss_model = GnssErrorModel {
            correlated_fraction,
            correlation_time_s: g.correlation_time_s,
        };
        let mut kf = PositionKf::new(consider, cfg.engine.history_s, gnss_model);
        if consider {
            kf.set_robust_chi2(Some(p.robust_chi2));
        }
        let mut datum = None;
        if let Some(d) = p.datum {
            datum = Some(Datum::new(d.lat_deg, d.lon_deg, d.height_m));
            if p.start_at_datum {
                let s2 = p.start_sigma_m.powi(2);
                kf.initialise(
                    f64::NEG_INFINITY,
                    Vector2::zeros(),
                    Matrix2::identity() * s2,
                );
            }
        }
        Self {
            kf,
            datum,
            geodetic: GeodeticTrack::default(),
            up_m: 0.0,
            sigma_up_m: 0.0,
            pdop_held: None,
            sin_cos: YawSinCos::new(),
            var_speed_dt_sum: 0.0,
            speed_error: SpeedErrorModel::of(cfg.mode),
            policy,
            receiver_sigma: consider && g.use_receiver_sigma,
            default_pdop: g.default_pdop,
            sigma_uere_m: g.sigma_uere_m,
            blend_rate_mps: p.blend_rate_mps,
            candidates: Vec::new(),
            blend: Blend::default(),
            last_fix_s: None,
            last_reset_m: 0.0,
            fix_enu: None,
        }
    }

    pub fn start_at(&mut self, t: f64) {
        if self.kf.is_initialised() {
            self.kf.restart_clock(t);
        }
    }

    #[inline]
    pub fn is_initialised(&self) -> bool {
        self.kf.is_initialised()
    }

    pub fn datum(&self) -> Option<&Datum> {
        self.datum.as_ref()
    }

    /// Measurement time of the newest accepted fix, s.
    #[inline]
    pub fn last_fix_s(&self) -> Option<f64> {
        self.last_fix_s
    }

    /// A DOP sample: its PDOP stands for the fixes that come without one.
    pub fn hold_pdop(&mut self, pdop: f64) {
        self.pdop_held = Some(pdop);
    }

    /// The heading filter fused a measurement: its I − KH acts on the heading cross-covariance.
    pub fn heading_updated(&mut self, i_kh: &Matrix2<f64>) {
        self.kf.heading_updated(i_kh);
    }

    /// The odometer coefficient in use changed by `factor` (§3.4).
    pub fn scale_updated(&mut self, factor: f64) {
        self.kf.scale_updated(factor);
    }

    /// Eq. (10)'s mean over one output step of `dt` s ending at `t`.
    #[inline]
    pub fn dead_reckon(&mut self, t: f64, dt: f64, m: &DrMotion) {
        self.var_speed_dt_sum += m.speed_error_density * dt;
        if !self.kf.is_initialised() {
            return;
        }
        if m.gap {
            // Over a gap (grid restarted) the motion is unknown: the mean stays, the variance
            // grows by the distance the last speed could have covered, in any direction.
            let d = m.v_filter_mps.abs().min(GAP_MAX_SPEED_MPS) * dt;
            self.kf.add_position_variance(d * d, t);
        } else if let Some(yaw) = m.yaw {
            let (sn, cs) = self.sin_cos.of(0.5 * (yaw.start_rad + yaw.end_rad));
            let d = m.v_mps * dt;
            self.kf.move_mean(t, d * cs, d * sn);
        } else {
            // Heading unknown: the position can only be bounded by the distance driven.
            let d = m.v_mps.abs() * dt;
            self.kf.add_position_variance(d * d, t);
        }
    }

    /// The output blend over one step of `dt` s: dropped when the position was not
    /// dead-reckoned (no speed source), else shrunk (see [`Blend`]).
    #[inline]
    pub fn blend_step(&mut self, dt: f64, dead_reckoned: bool) {
        if dead_reckoned {
            let step_m = self.blend_rate_mps * dt;
            self.blend.shrink(step_m, dt);
        } else {
            self.blend = Blend::default();
        }
    }

    /// Eq. (10)'s covariance over a covariance step of `dt` s: the speed variance (the density
    /// summed over the output steps it spans: extended 2·Σ density·dt / T², paper the variance
    /// itself, one output step per covariance step), the heading error `c` and the scale's
    /// relative variance `var_scale` as consider parameters.
    #[inline]
    pub fn predict_covariance(&mut self, dt: f64, c: &Consider, var_scale: f64) {
        if self.kf.is_initialised() && c.initialised {
            let mut p_cc = Matrix3::zeros();
            p_cc.fixed_view_mut::<2, 2>(0, 0).copy_from(&c.p_before);
            p_cc[(2, 2)] = var_scale;
            let mut f_c = Matrix3::identity();
            f_c.fixed_view_mut::<2, 2>(0, 0).copy_from(&c.f);
            // Q = J_v J_vᵀ·var_speed with J_v ∝ T.
            let var_speed = match self.speed_error {
                SpeedErrorModel::Correlated => 2.0 * self.var_speed_dt_sum / (dt * dt),
                SpeedErrorModel::White => self.var_speed_dt_sum / dt,
            };
            let step = DrStep {
                dt_s: dt,
                yaw_rad: c.yaw_rad,
                var_speed,
                var_yaw: c.var_yaw,
                p_cc,
                f_c,
            };
            self.kf.predict_covariance(&step);
        }
        self.var_speed_dt_sum = 0.0;
    }

    /// GNSS fix noise: the receiver's σ (extended, when given), else R = (PDOP·σ_UERE)²·I.
    fn gnss_r(&self, fix: &GnssFix) -> Matrix2<f64> {
        if self.receiver_sigma
            && let (Some(se), Some(sn)) = (fix.sigma_e_m, fix.sigma_n_m)
            && se > 0.0
            && sn > 0.0
        {
            return Matrix2::new(se * se, 0.0, 0.0, sn * sn);
        }
        let pdop = fix
            .pdop
            .or(self.pdop_held)
            .unwrap_or(self.default_pdop)
            .max(MIN_PDOP);
        let s = pdop * self.sigma_uere_m;
        Matrix2::identity() * s * s
    }

    /// A fix's height above the datum and its σ (the receiver's σ_U, else the horizontal σ of
    /// [`PositionStage::gnss_r`] × 1.5), for the vertical channel; None before a datum.
    pub fn fix_up(&self, fix: &GnssFix) -> Option<(f64, f64)> {
        let d = self.datum.as_ref()?;
        let key = [fix.lat_deg, fix.lon_deg, fix.height_m];
        let up = match self.fix_enu {
            Some((k, enu)) if k.map(f64::to_bits) == key.map(f64::to_bits) => enu[2],
            _ => d.geodetic_to_enu(fix.lat_deg, fix.lon_deg, fix.height_m)[2],
        };
        let sigma = match fix.sigma_u_m {
            Some(s) if self.receiver_sigma && s > 0.0 => s,
            _ => self.gnss_r(fix)[(0, 0)].sqrt() * SIGMA_UP_PER_HORIZONTAL,
        };
        Some((up, sigma))
    }

    /// The height above the datum and its σ held from the last accepted fix (or stored state).
    pub fn held_up(&self) -> (f64, f64) {
        (self.up_m, self.sigma_up_m)
    }

    /// The vertical: taken from the fix (the cascade is 2-D).
    fn hold_vertical(&mut self, up_m: f64, fix: &GnssFix, r: &Matrix2<f64>) {
        self.up_m = up_m;
        self.sigma_up_m = fix
            .sigma_u_m
            .unwrap_or(r[(0, 0)].sqrt() * SIGMA_UP_PER_HORIZONTAL);
    }

    /// A fix was fused at `t_meas`.
    fn accept_fix(&mut self, t_meas: f64, up_m: f64, fix: &GnssFix, r: &Matrix2<f64>) {
        self.last_fix_s = Some(self.last_fix_s.map_or(t_meas, |t| t.max(t_meas)));
        self.hold_vertical(up_m, fix, r);
    }

    /// Horizontal 1σ of the filter's position (without the blend), m.
    fn sigma_m(&self) -> f64 {
        self.kf.position_cov().trace().max(0.0).sqrt()
    }

    /// Eq. (11): a usable GNSS fix measured at `t_meas`, the filters being at `t_now`. Until the
    /// heading is known there is no dead reckoning: the position is the latest fix.
    pub fn on_fix(
        &mut self,
        t_meas: f64,
        t_now: f64,
        fix: &GnssFix,
        heading_initialised: bool,
        adapt: &mut Adapt,
    ) -> FixRejects {
        if let Some(p) = fix.pdop {
            self.pdop_held = Some(p);
        }
        let datum = *self
            .datum
            .get_or_insert_with(|| Datum::new(fix.lat_deg, fix.lon_deg, fix.height_m));
        let enu = datum.geodetic_to_enu(fix.lat_deg, fix.lon_deg, fix.height_m);
        self.fix_enu = Some(([fix.lat_deg, fix.lon_deg, fix.height_m], enu));
        let z = Vector2::new(enu[0], enu[1]);
        let r = self.gnss_r(fix);
        if !self.kf.is_initialised() || !heading_initialised {
            self.kf.initialise(t_now, z, r);
            self.last_fix_s = Some(t_meas);
            self.hold_vertical(enu[2], fix, &r);
            return FixRejects::default();
        }
        match self.policy {
            FixPolicy::AtArrival => {
                if let FixOutcome::Accepted { .. } = self.kf.update(t_now, &z, &r, None) {
                    self.accept_fix(t_meas, enu[2], fix, &r);
                }
                FixRejects::default()
            }
            FixPolicy::Gated(gate) => self.gated_fix(gate, t_meas, enu, r, fix, adapt),
        }
    }

    /// Extended GNSS position update: chi-square gate, then staged re-acquisition after a long
    /// outage; every correction goes through the output blend.
    fn gated_fix(
        &mut self,
        gate: Gate,
        t_meas: f64,
        enu: [f64; 3],
        r: Matrix2<f64>,
        fix: &GnssFix,
        adapt: &mut Adapt,
    ) -> FixRejects {
        let mut rejects = FixRejects::default();
        let (z, up_m) = (Vector2::new(enu[0], enu[1]), enu[2]);
        let outage = self.last_fix_s.map_or(f64::INFINITY, |t| t_meas - t);
        // Staging after a long outage, which includes a long run of rejected fixes (the filter may
        // be lost): a multipath burst shorter than this cannot capture the filter.
        let staging = outage > gate.reacquire_after_s;
        if !staging {
            let before = self.kf.position();
            let sigma_prior = self.sigma_m();
            match self.kf.update(t_meas, &z, &r, Some(gate.gate_chi2)) {
                FixOutcome::Accepted { .. } => {
                    // The output absorbs every correction and follows it at a bounded rate.
                    let correction = self.kf.position() - before;
                    self.blend.absorb(correction, sigma_prior);
                    self.accept_fix(t_meas, up_m, fix, &r);
                    // Adaptive: the GNSS estimators, then the fix variance split.
                    if let Some(inn) = self.kf.take_innovation()
                        && let Some((white, corr)) = adapt.on_fix(&inn, &r)
                    {
                        self.kf.set_noise_var_scales(white.powi(2), corr.powi(2));
                    }
                }
                FixOutcome::Rejected { .. } => rejects.gnss_position += 1,
                FixOutcome::TooLate => rejects.too_late += 1,
            }
            return rejects;
        }
        // Staged re-acquisition: collect mutually consistent fixes (their innovations agree once
        // the dead-reckoned motion between them is removed) before trusting any.
        adapt.break_fixes();
        let Some((nu, _)) = self.kf.innovation(t_meas, &z, &r) else {
            rejects.too_late += 1;
            return rejects;
        };
        let tolerance2 = gate.tolerance_sigma.powi(2);
        if let Some(last) = self.candidates.last() {
            let d = nu - last.nu;
            let c = r + last.r + Matrix2::identity() * REACQ_DR_SIGMA_M.powi(2);
            let m2 = c
                .try_inverse()
                .map_or(f64::INFINITY, |ci| (d.transpose() * ci * d)[0]);
            if m2 > tolerance2 {
                rejects.gnss_position += self.candidates.len() as u32;
                self.candidates.clear();
            }
        }
        self.candidates.push(Candidate {
            t_meas_s: t_meas,
            z,
            r,
            nu,
        });
        if self.candidates.len() < gate.fixes {
            return rejects;
        }
        let before = self.kf.position() + self.blend.offset;
        let sigma_prior = self.sigma_m();
        for c in std::mem::take(&mut self.candidates) {
            match self.kf.update(c.t_meas_s, &c.z, &c.r, None) {
                FixOutcome::TooLate => rejects.too_late += 1,
                _ => self.accept_fix(c.t_meas_s, up_m, fix, &c.r),
            }
        }
        let jump = self.kf.position() + self.blend.offset - before;
        self.last_reset_m = jump.norm();
        // Keep the output continuous; it then moves to the new estimate at a bounded rate.
        self.blend.absorb(jump, sigma_prior);
        self.last_fix_s = Some(t_meas);
        rejects
    }

    /// The blended output position, its covariance and geodetic coordinates. `vertical`: the
    /// height above the datum and its σ from the vertical channel, when it gives the output
    /// height (else the last fix's).
    #[inline]
    pub fn report(&mut self, vertical: Option<(f64, f64)>) -> PositionReport {
        let blend = self.blend.offset;
        let e = self.kf.position() + blend;
        let p = self.kf.position_cov() + blend * blend.transpose();
        let (up_m, sigma_up_m) = vertical.unwrap_or((self.up_m, self.sigma_up_m));
        let (lat, lon, h) = match &self.datum {
            Some(d) => self.geodetic.to_geodetic(d, [e[0], e[1], up_m]),
            None => (0.0, 0.0, 0.0),
        };
        PositionReport {
            east_north_m: e,
            cov_m2: p,
            lat_deg: lat,
            lon_deg: lon,
            height_m: h,
            up_m,
            sigma_up_m,
            last_reset_m: self.last_reset_m,
            initialised: self.kf.is_initialised(),
            has_datum: self.datum.is_some(),
        }
    }

    /// The filter's mean (not the blended output) as geodetic coordinates, and its covariance,
    /// for a stored state; None before a datum and a position.
    pub fn stored(&self) -> Option<((f64, f64, f64), Matrix2<f64>)> {
        let datum = self.datum.as_ref()?;
        if !self.kf.is_initialised() {
            return None;
        }
        let p = self.kf.position();
        let geo = datum.enu_to_geodetic([p[0], p[1], self.up_m]);
        Some((geo, self.kf.position_cov()))
    }

    /// Garage start at `t_now`: the stored position and covariance (eq. (11)'s state).
    pub fn restore(&mut self, t_now: f64, s: &StoredState) {
        let datum = *self
            .datum
            .get_or_insert_with(|| Datum::new(s.lat_deg, s.lon_deg, s.height_m));
        let enu = datum.geodetic_to_enu(s.lat_deg, s.lon_deg, s.height_m);
        let p = m2(&s.position_cov_m2);
        self.kf.initialise(t_now, Vector2::new(enu[0], enu[1]), p);
        self.up_m = enu[2];
        // Vertical σ per horizontal σ, as for a fix without its own σ_up.
        self.sigma_up_m = p[(0, 0)].max(p[(1, 1)]).sqrt() * SIGMA_UP_PER_HORIZONTAL;
    }
}
