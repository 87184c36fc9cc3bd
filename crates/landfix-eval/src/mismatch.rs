//! The mismatch matrix: the simulator's true sensor parameters unlike the estimator's
//! configuration, one sensor at a time and all together, the extended engine with adaptive noise
//! estimation off and on.
//!
//! For each seed, the engine configuration is fixed once: the defaults, calibrated (paper §3.4,
//! §4.1.2, as `landfix demo` does) on the *nominal* simulation of that seed. Every row then
//! simulates the same seed with some true parameters at a factor × their nominal (scenario)
//! value, and runs the engine with that nominal configuration. The receiver keeps reporting the
//! nominal σ (`gnss.reported_sigma_per_pdop_m`): a receiver does not know its real error either.
//! Each row gives, over the seeds, the NEES in-band share (mean and worst seed) and the horizontal
//! RMSE relative to the matched row of the same seed and adaptive setting.

use landfix_core::config::{Config, Mode};
use landfix_sim::Scenario;

use crate::EvalError;
use crate::metrics::{EvalOptions, evaluate};
use crate::run::{RunAllOptions, run_engine};
use crate::simulated::{calibrated, outages_of, reference_of};

/// A sensor parameter of the simulator that a row scales.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Param {
    /// FOG static drift (`fog.drift_degps`).
    FogDrift,
    /// FOG angle random walk (`fog.arw_deg_per_sqrt_h`).
    FogArw,
    /// GNSS white σ per PDOP.
    GnssWhite,
    /// GNSS correlated σ per PDOP.
    GnssCorrSigma,
    /// GNSS correlation time.
    GnssCorrTime,
    /// Odometer white noise.
    OdometerNoise,
    /// IMU accelerometer white noise (the speed filter's R_aa).
    AccelNoise,
}

impl Param {
    /// Every parameter.
    pub const ALL: [Param; 7] = [
        Param::FogDrift,
        Param::FogArw,
        Param::GnssWhite,
        Param::GnssCorrSigma,
        Param::GnssCorrTime,
        Param::OdometerNoise,
        Param::AccelNoise,
    ];

    /// Short name for the table.
    pub fn name(self) -> &'static str {
        match self {
            Param::FogDrift => "fog drift",
            Param::FogArw => "fog ARW",
            Param::GnssWhite => "gnss white σ",
            Param::GnssCorrSigma => "gnss corr σ",
            Param::GnssCorrTime => "gnss corr time",
            Param::OdometerNoise => "odometer noise",
            Param::AccelNoise => "accel noise",
        }
    }

    fn apply(self, sc: &mut Scenario, k: f64) {
        match self {
            Param::FogDrift => sc.fog.drift_degps *= k,
            Param::FogArw => sc.fog.arw_deg_per_sqrt_h *= k,
            Param::GnssWhite => sc.gnss.sigma_white_per_pdop_m *= k,
            Param::GnssCorrSigma => sc.gnss.sigma_corr_per_pdop_m *= k,
            Param::GnssCorrTime => sc.gnss.corr_time_s *= k,
            Param::OdometerNoise => sc.odometer.noise_mps *= k,
            Param::AccelNoise => sc.imu.accel_noise_mps2 *= k,
        }
    }
}

/// One row: which parameters at which factor (none: the matched case).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Scaled parameters and their factors.
    pub scaled: Vec<(Param, f64)>,
    /// Label for the table.
    pub label: String,
}

impl Row {
    /// The scenario of this row from the nominal one.
    pub fn scenario(&self, nominal: &Scenario) -> Scenario {
        let mut sc = nominal.clone();
        let g = &nominal.gnss;
        sc.gnss.reported_sigma_per_pdop_m = Some(
            g.reported_sigma_per_pdop_m
                .unwrap_or(g.sigma_white_per_pdop_m.hypot(g.sigma_corr_per_pdop_m)),
        );
        for &(p, k) in &self.scaled {
            p.apply(&mut sc, k);
        }
        sc
    }
}

/// The rows of the matrix: matched, each parameter at each factor, all at each factor, and the
/// two mismatches issue 14 measured (FOG drift −0.012 °/s with ARW 0.15 °/√h; GNSS correlation
/// time 60 s, correlated σ 0.35 m, white σ 0.2 m per PDOP), relative to the default scenario.
pub fn rows(factors: &[f64]) -> Vec<Row> {
    let mut out = vec![Row {
        scaled: vec![],
        label: "matched".into(),
    }];
    for p in Param::ALL {
        for &f in factors {
            out.push(Row {
                scaled: vec![(p, f)],
                label: format!("{} ×{f}", p.name()),
            });
        }
    }
    for &f in factors {
        out.push(Row {
            scaled: Param::ALL.iter().map(|&p| (p, f)).collect(),
            label: format!("all ×{f}"),
        });
    }
    out.push(Row {
        scaled: vec![
            (Param::FogDrift, 0.012 / 0.005),
            (Param::FogArw, 0.15 / 0.0667),
        ],
        label: "issue: fog drift −0.012 °/s, ARW 0.15 °/√h".into(),
    });
    out.push(Row {
        scaled: vec![
            (Param::GnssCorrTime, 3.0),
            (Param::GnssCorrSigma, 0.35 / 0.15),
            (Param::GnssWhite, 0.2 / 0.3),
        ],
        label: "issue: gnss τ 60 s, corr 0.35, white 0.2 m".into(),
    });
    out
}

/// One row × seed × adaptive setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// NEES in-band share.
    pub nees_in_band: f64,
    /// Horizontal RMSE, m.
    pub rmse_m: f64,
    /// Garage end error, % of distance (None without a garage).
    pub garage_pct: Option<f64>,
    /// The adapted factors at the end of the run.
    pub adapted: landfix_core::adaptive::NoiseScales,
}

/// The extended engine with `adaptive` on or off on one simulation, scored.
fn score(cfg: &Config, adaptive: bool, sim: &landfix_sim::SimOutput) -> Result<Cell, EvalError> {
    let reference = reference_of(sim)?;
    let mut c = cfg.clone();
    c.adaptive.enabled = adaptive;
    let mut arrival = sim.samples.clone();
    arrival.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    let sols = run_engine(&c, Mode::Extended, &arrival)?;
    let m = evaluate(
        "extended",
        &sols,
        &reference,
        &arrival,
        &outages_of(sim),
        None,
        &EvalOptions::default(),
    );
    Ok(Cell {
        nees_in_band: m.nees_in_band_fraction.unwrap_or(0.0),
        rmse_m: m.horizontal_rmse_m.unwrap_or(f64::INFINITY),
        garage_pct: m
            .outages
            .iter()
            .find(|o| o.label == "garage")
            .and_then(|o| o.end_error_pct),
        adapted: sols.last().map(|s| s.adapted).unwrap_or_default(),
    })
}

/// The engine configuration for a seed: defaults calibrated on the nominal simulation.
pub fn nominal_config(nominal: &Scenario, seed: u64) -> Result<Config, EvalError> {
    let sim = landfix_sim::simulate(nominal, seed).map_err(|e| EvalError::Config(e.to_string()))?;
    let reference = reference_of(&sim)?;
    let (opt, _) = calibrated(&sim, &reference, RunAllOptions::default(), vec![]);
    Ok(opt.config)
}

/// Cells of one row for one seed: (adaptive off, adaptive on).
pub fn run_row(
    nominal: &Scenario,
    cfg: &Config,
    row: &Row,
    seed: u64,
) -> Result<(Cell, Cell), EvalError> {
    let sim = landfix_sim::simulate(&row.scenario(nominal), seed)
        .map_err(|e| EvalError::Config(e.to_string()))?;
    Ok((score(cfg, false, &sim)?, score(cfg, true, &sim)?))
}
