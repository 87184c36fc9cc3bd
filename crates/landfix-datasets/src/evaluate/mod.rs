//! Evaluate every estimator and baseline on a real recording: what `landfix eval-dataset` runs.
//!
//! Each dataset module returns a [`DatasetEvaluation`]: a typed report (`report.json`), the
//! markdown (`report.md`, also printed), the evaluation to plot and the tracks to export. Writing
//! files is left to the caller.
//!
//! - [`comma2k19`]: each outage window is its own run set (the default windows at 20/25/30 s
//!   overlap). Every run is scored twice: against `global_pose` as stamped, and with the estimated
//!   constant reference time offset applied to the reference (evaluation only, never the filter).
//! - [`husky`]: (a) odometry + IMU only, heading from the IMU orientation, origin at the start:
//!   `final_position_m` vs robot_localization's (−40.05, −77.00); (b) with GPS, scored against the
//!   GPS fixes.
//! - [`smartloc`]: SPP only, loosely coupled fused (core engine on SPP fixes), tightly coupled
//!   robust filter ([`landfix_gnss::tight`]), each without and with 30 s outages every 60 s;
//!   `rmse_3d_m` uses libRSF's metric (nearest-in-time GT, ECEF, height included).
//!
//! `report.json` is written through a [`serde_json::Value`], so its object keys are sorted
//! ([`DatasetEvaluation::report_json`]); the report structs declare their own fields in that order.

pub mod comma2k19;
pub mod husky;
pub mod smartloc;

use crate::DatasetError;
use landfix_core::config::Config;
use landfix_core::geodesy::{geodetic_to_ecef, wrap_pi};
use landfix_core::{FogAngle, Sample, SensorData, Solution, Status};
use landfix_eval::{Evaluation, OutageWindow, Reference, Report, RunAllOptions};
use std::path::PathBuf;

/// What to run.
#[derive(Debug, Clone, Default)]
pub struct EvalDatasetOptions {
    /// Base configuration; its output rate is capped at 100 Hz ([`Self::engine_config`]).
    pub config: Config,
    /// GPS outages `START:DUR,...` in seconds from the dataset's start (`None`: the profile's
    /// `outages.windows`).
    pub outages: Option<String>,
    /// Generated outages `LEN:EVERY` in s (smartloc's outage runs; `None`: the profile's
    /// `outages.every`).
    pub outage_every: Option<String>,
    /// comma2k19/husky: also run the calibrated variants (cross-validated and in-sample;
    /// `false`: a priori only).
    pub calibrate: bool,
    /// The dataset's profile (`None`: the built-in one, [`crate::profile::Profile::builtin`]).
    pub profile: Option<crate::profile::Profile>,
}

impl EvalDatasetOptions {
    /// The profile for `dataset`: the given one (checked to be for it) or the built-in one.
    pub fn profile_for(&self, dataset: &str) -> Result<crate::profile::Profile, DatasetError> {
        match &self.profile {
            Some(p) => {
                p.expect_dataset(dataset)?;
                Ok(p.clone())
            }
            None => crate::profile::Profile::builtin(dataset),
        }
    }

    /// The base configuration with the output rate capped at 100 Hz.
    pub fn engine_config(&self) -> Config {
        let mut cfg = self.config.clone();
        cfg.engine.output_rate_hz = cfg.engine.output_rate_hz.min(100.0);
        cfg
    }
}

/// How a figure relates to the recording it is scored on (issue 14's protocol). The label is
/// part of every run's name in `report.json`: `RUN[@WINDOW]/LABEL`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// Defaults and datasheet values only: nothing fitted on this recording.
    APriori,
    /// Fitted on data of this recording outside the scored window (never the window itself).
    CrossValidated,
    /// Fitted on the data it is scored on. Shown for comparison, never as a headline.
    InSample,
}

impl Protocol {
    /// `a_priori`, `cross_validated`, `in_sample`.
    pub fn label(self) -> &'static str {
        match self {
            Self::APriori => "a_priori",
            Self::CrossValidated => "cross_validated",
            Self::InSample => "in_sample",
        }
    }

    /// `name/label`.
    pub fn name(self, run: &str) -> String {
        format!("{run}/{}", self.label())
    }
}

/// Named solution series: (run name, solutions).
pub type NamedRuns = Vec<(String, Vec<Solution>)>;

/// The result of one dataset's evaluation.
#[derive(Debug, Clone)]
pub struct DatasetEvaluation<R> {
    /// The report (`report.json`).
    pub report: R,
    /// `report.md`.
    pub markdown: String,
    /// What `eval-dataset` prints: one short line per run (the headline figures, or why a run
    /// has none); the details are in `report.md`.
    pub summary: String,
    /// The evaluation to plot (the first run set).
    pub plots: Option<Plots>,
    /// Tracks to export as GeoJSON/KML/GPX.
    pub exports: Exports,
}

impl<R: serde::Serialize> DatasetEvaluation<R> {
    /// `report.json`: pretty JSON with sorted keys and a final newline.
    pub fn report_json(&self) -> Result<String, serde_json::Error> {
        Ok(serde_json::to_string_pretty(&serde_json::to_value(&self.report)?)? + "\n")
    }
}

/// An evaluation to plot with `landfix_eval::plots::write_plots`.
#[derive(Debug, Clone)]
pub struct Plots {
    /// The runs.
    pub evaluation: Evaluation,
    /// Their reference.
    pub reference: Reference,
    /// Their input samples.
    pub samples: Vec<Sample>,
    /// One plot set per entry: (fused run, sub-folder of the output folder, `""` = itself).
    pub sets: Vec<(String, PathBuf)>,
}

/// Tracks to export.
#[derive(Debug, Clone)]
pub struct Exports {
    /// File stem.
    pub stem: String,
    /// (run name, solutions).
    pub runs: NamedRuns,
    /// The reference track (exported first, as `reference`).
    pub reference: Reference,
    /// Unix time of the dataset's time 0, s, when known.
    pub t0_unix_s: Option<f64>,
}

/// Outage windows from `START:DUR,...` (`default` when `spec` is `None`), each item parsed alone:
/// comma2k19's windows overlap on purpose (one run set per window).
pub fn outage_windows(
    spec: Option<&str>,
    default: &str,
    t0: f64,
) -> Result<Vec<OutageWindow>, DatasetError> {
    let s = spec.unwrap_or(default);
    let mut out = Vec::new();
    for item in s.split(',').filter(|x| !x.trim().is_empty()) {
        out.extend(landfix_eval::parse_outage_spec(item.trim(), t0)?);
    }
    Ok(out)
}

/// `LEN:EVERY` (s) → (LEN, EVERY).
pub fn parse_every(spec: &str) -> Result<(f64, f64), DatasetError> {
    let bad = || DatasetError::Format(format!("--outage-every wants LEN:EVERY, got {spec:?}"));
    let (a, b) = spec.split_once(':').ok_or_else(bad)?;
    Ok((
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    ))
}

/// Integrate `ImuSample::gyro_up_radps` into virtual FOG angle samples (trapezoid, at each IMU
/// sample's times, wrapped to ±π), added to the samples, result sorted by arrival. Used only for
/// the `dead_reckoning` and `full_ekf*` baselines, which read a FOG; the engine runs keep the
/// plain IMU input.
pub fn with_virtual_fog(samples: &[Sample]) -> Vec<Sample> {
    let mut imu: Vec<(f64, f64, f64)> = samples
        .iter()
        .filter_map(|s| match s.data {
            SensorData::Imu(i) => Some((s.t_meas_s, s.t_arrival_s, i.gyro_up_radps)),
            _ => None,
        })
        .collect();
    imu.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = samples.to_vec();
    let mut angle = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for (t, ta, w) in imu {
        if let Some((pt, pw)) = prev {
            angle += 0.5 * (w + pw) * (t - pt);
        }
        prev = Some((t, w));
        out.push(Sample {
            t_meas_s: t,
            t_arrival_s: ta,
            data: SensorData::Fog(FogAngle {
                angle_rad: wrap_pi(angle),
            }),
        });
    }
    out.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    out
}

/// `run_all`, with the FOG-reading baselines (`dead_reckoning`, `full_ekf*`) fed virtual FOG
/// samples from the IMU gyro ([`with_virtual_fog`]) when the recording has an IMU and no FOG
/// (all three datasets); the report is then rebuilt with a note saying so.
pub fn run_all_full(
    samples: &[Sample],
    reference: &Reference,
    wins: &[OutageWindow],
    notes: Vec<String>,
    opts: &RunAllOptions,
) -> Result<Evaluation, DatasetError> {
    let mut ev = landfix_eval::run_all(samples, reference, wins, notes.clone(), opts)?;
    let has_fog = samples.iter().any(|s| matches!(s.data, SensorData::Fog(_)));
    let has_imu = samples.iter().any(|s| matches!(s.data, SensorData::Imu(_)));
    if has_fog || !has_imu {
        return Ok(ev);
    }
    let aug = with_virtual_fog(samples);
    let ev2 = landfix_eval::run_all(&aug, reference, wins, notes.clone(), opts)?;
    for r in &mut ev.runs {
        if matches!(
            r.name.as_str(),
            "dead_reckoning" | "full_ekf" | "full_ekf_1khz"
        ) && let Some(r2) = ev2.run(&r.name)
        {
            *r = r2.clone();
        }
    }
    let mut arrival = samples.to_vec();
    arrival.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    let metrics = landfix_eval::score_runs(&ev.runs, reference, &arrival, wins, &opts.eval);
    let mut notes = notes;
    notes.push("dead_reckoning / full_ekf baselines: virtual FOG = integrated IMU gyro_up (no FOG in this recording)".into());
    ev.report = Report::new(metrics, notes);
    Ok(ev)
}

/// Live estimate at each reference epoch: the latest valid solution at or before it (epochs
/// before the first valid solution are skipped).
pub fn live_at_reference(sols: &[Solution], r: &Reference) -> Vec<(f64, [f64; 3])> {
    let valid: Vec<&Solution> = sols
        .iter()
        .filter(|s| s.status != Status::Invalid)
        .collect();
    let mut out = Vec::new();
    for &t_s in r.times_s() {
        let i = valid.partition_point(|s| s.t_s <= t_s + 1e-9);
        if i == 0 {
            continue;
        }
        let s = valid[i - 1];
        out.push((t_s, geodetic_to_ecef(s.lat_deg, s.lon_deg, s.height_m)));
    }
    out
}

/// Median (mean of the middle two for an even count); sorts `v`.
pub(crate) fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Two decimals, `-` when unavailable (markdown cells).
pub(crate) fn fmt2(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into())
}

#[cfg(test)]
mod tests;
