//! smartLoc Berlin Potsdamer Platz: SPP only (plain and NLOS-aware), the loosely coupled engine
//! runs on SPP fixes, and the tightly coupled filter, each without and with outages; every run
//! is also scored with libRSF's 3-D metric.

use super::{
    DatasetEvaluation, EvalDatasetOptions, Exports, NamedRuns, Plots, Protocol, live_at_reference,
    outage_windows, parse_every, run_all_full,
};
use crate::smartloc::{self as adapter, Epoch, SmartLocRaw};
use crate::{Dataset, DatasetError};
use landfix_core::{Sample, SensorData, Solution, Status};
use landfix_eval::{
    NearestErrorStats, OutageWindow, Reference, RunAllOptions, RunMetrics, RunSeries, evaluate,
    nearest_error_stats,
};
use landfix_gnss::robust::RobustWeights;
use landfix_gnss::spp;
use landfix_gnss::tight::{self, TightEstimate};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What `rmse_3d_m` (and the other libRSF columns) measure.
pub const RMSE_3D_METRIC: &str = "libRSF: per live estimate, ECEF distance to the nearest-in-time GT sample, height included, no alignment";

/// `report.json` of smartLoc (fields in key order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SmartlocReport {
    /// CPU time of each engine run divided by `full_ekf`'s.
    pub cpu_ratio_to_full_ekf: BTreeMap<String, f64>,
    /// The dataset's notes.
    pub notes: Vec<String>,
    /// [`RMSE_3D_METRIC`].
    pub rmse_3d_metric: String,
    /// The engine runs and `tight` (without, then with outages: suffix `_outages`), then the SPP
    /// runs (`spp_only`, `spp_asymmetric`, same suffixes). Every name ends in its protocol label.
    pub runs: Vec<SmartlocRun>,
    /// The tight filter with fixed thresholds k₋ = 2, k₊ swept, scored on this file: in-sample.
    pub tight_sensitivity_in_sample: Vec<SensitivityRow>,
}

/// One row of the sensitivity table.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SensitivityRow {
    /// Fixed positive-side Huber threshold, σ.
    pub k_pos: f64,
    /// 3D RMSE, m (libRSF metric).
    pub rmse_3d_m: Option<f64>,
}

/// One `runs[]` entry: the common metrics (or only the name, for the SPP runs) and the libRSF
/// columns, in one JSON object.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SmartlocRun {
    /// The common metrics.
    #[serde(flatten)]
    pub metrics: SmartlocMetrics,
    /// The libRSF columns.
    #[serde(flatten)]
    pub librsf: LibrsfMetrics,
}

impl SmartlocRun {
    /// The run's name.
    pub fn name(&self) -> &str {
        match &self.metrics {
            SmartlocMetrics::Scored(m) => &m.name,
            SmartlocMetrics::NameOnly { name } => name,
        }
    }
}

/// The common part of a [`SmartlocRun`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum SmartlocMetrics {
    /// Scored by `landfix_eval::evaluate` (engine and tight runs).
    Scored(Box<RunMetrics>),
    /// Scored by the libRSF metric only (SPP runs).
    NameOnly {
        /// Run name.
        name: String,
    },
}

/// [`NearestErrorStats`] as report columns; all `null` when nothing was scored.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LibrsfMetrics {
    /// Estimates scored.
    pub librsf_epochs: Option<usize>,
    /// Mean up error, m.
    pub mean_up_m: Option<f64>,
    /// 3-D p95, m.
    pub p95_3d_m: Option<f64>,
    /// Horizontal p95, m.
    pub p95_h_m: Option<f64>,
    /// 3-D RMSE, m (libRSF's metric).
    pub rmse_3d_m: Option<f64>,
    /// Horizontal RMSE, m.
    pub rmse_h_m: Option<f64>,
}

impl From<Option<NearestErrorStats>> for LibrsfMetrics {
    fn from(s: Option<NearestErrorStats>) -> Self {
        Self {
            librsf_epochs: s.map(|s| s.n),
            mean_up_m: s.map(|s| s.mean_up_m),
            p95_3d_m: s.map(|s| s.p95_3d_m),
            p95_h_m: s.map(|s| s.p95_h_m),
            rmse_3d_m: s.map(|s| s.rmse_3d_m),
            rmse_h_m: s.map(|s| s.rmse_h_m),
        }
    }
}

/// The markdown row of the libRSF table.
fn row(name: &str, st: Option<NearestErrorStats>) -> String {
    match st {
        Some(s) => format!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:+.1} |\n",
            s.rmse_3d_m, s.rmse_h_m, s.p95_h_m, s.p95_3d_m, s.mean_up_m
        ),
        None => format!("| {name} | - | - | - | - | - |\n"),
    }
}

/// Accumulates the runs of both outage sets.
#[derive(Default)]
struct Runs {
    /// Scored runs and their libRSF stats.
    scored: Vec<(RunMetrics, Option<NearestErrorStats>)>,
    /// SPP runs (libRSF stats only).
    spp: Vec<(String, Option<NearestErrorStats>)>,
    /// The libRSF markdown table.
    md: String,
    /// First outage set's evaluation (the tight run added for plotting), its samples, the exports.
    first: Option<(landfix_eval::Evaluation, Vec<Sample>, NamedRuns)>,
}

/// Evaluate the recording in `dir`.
pub fn evaluate_dir(
    dir: &Path,
    o: &EvalDatasetOptions,
) -> Result<DatasetEvaluation<SmartlocReport>, DatasetError> {
    let spp_cfg = spp::SppConfig::default();
    let (ds, raw) = adapter::load(dir, &spp_cfg)?;
    let reference = ds.reference.strict(1.5)?;
    let (t0, t1) = ds.time_span_s();
    let profile = o.profile_for("smartloc")?;
    let every_spec = o
        .outage_every
        .clone()
        .or(profile.outages.every.clone())
        .ok_or_else(|| {
            DatasetError::Format("give --outage-every or the profile's outages.every".into())
        })?;
    let (len, every) = parse_every(&every_spec)?;
    let generated = landfix_eval::generate_outages(t0, t1, len, every)?;
    let user = outage_windows(o.outages.as_deref(), "", t0)?;
    // The SPP-track heading samples are the only heading source (no Doppler course).
    let mut cfg = o.engine_config();
    cfg.heading.use_absolute_heading = true;
    let opts = RunAllOptions {
        config: cfg,
        ..Default::default()
    };
    let mut runs = Runs {
        md: "| run | 3D RMSE m (libRSF metric) | horizontal RMSE m | horizontal p95 m | 3D p95 m | mean up error m |\n|---|---|---|---|---|---|\n".into(),
        ..Default::default()
    };
    for (suffix, wins) in [("", user), ("_outages", generated)] {
        run_set(&ds, &raw, &reference, &opts, suffix, &wins, &mut runs)?;
    }
    let report = landfix_eval::Report::new(
        runs.scored.iter().map(|(m, _)| m.clone()).collect(),
        ds.notes.clone(),
    );
    let sens = tight_sensitivity(&raw, &ds.reference);
    let mut md = String::from("# eval-dataset smartloc\n\n");
    md += "Labels: `a_priori` = defaults only, nothing fitted on this file (the headline); `in_sample` = a parameter chosen on this file, for comparison only.\n\n";
    md += &runs.md;
    for (k, v) in &profile.comparison {
        md += &format!("\nFor comparison ({k}, from the profile): {v} m");
    }
    md += "\n\nTight filter, fixed thresholds (k₋ = 2σ), 3D RMSE vs k₊ — **in-sample** sensitivity (this sweep chose the old default 0.1σ):\n\n| k₊ σ | 3D RMSE m |\n|---|---|\n";
    for (k, r) in &sens {
        md += &format!(
            "| {k} | {} |\n",
            r.map_or("-".into(), |v| format!("{v:.1}"))
        );
    }
    md += "\n";
    md += &report.to_markdown();
    let mut entries: Vec<SmartlocRun> = runs
        .scored
        .into_iter()
        .map(|(m, st)| SmartlocRun {
            metrics: SmartlocMetrics::Scored(Box::new(m)),
            librsf: st.into(),
        })
        .collect();
    entries.extend(runs.spp.into_iter().map(|(name, st)| SmartlocRun {
        metrics: SmartlocMetrics::NameOnly { name },
        librsf: st.into(),
    }));
    let (plots, export_runs) = match runs.first {
        Some((evaluation, samples, exports)) => (
            Some(Plots {
                evaluation,
                reference,
                samples,
                sets: vec![
                    ("extended".into(), PathBuf::new()),
                    ("tight".into(), PathBuf::from("tight")),
                ],
            }),
            exports,
        ),
        None => (None, Vec::new()),
    };
    let summary = report.table();
    Ok(DatasetEvaluation {
        report: SmartlocReport {
            cpu_ratio_to_full_ekf: report.cpu_ratio_to_full_ekf,
            notes: report.notes,
            rmse_3d_metric: RMSE_3D_METRIC.into(),
            runs: entries,
            tight_sensitivity_in_sample: sens
                .into_iter()
                .map(|(k_pos, rmse_3d_m)| SensitivityRow { k_pos, rmse_3d_m })
                .collect(),
        },
        markdown: md,
        summary,
        plots,
        exports: Exports {
            stem: "smartloc".into(),
            runs: export_runs,
            reference: ds.reference,
            t0_unix_s: None,
        },
    })
}

/// The tight filter's fixed thresholds chosen by the sweep on Potsdamer Platz (in-sample).
pub const IN_SAMPLE_FIXED: RobustWeights = RobustWeights::Fixed {
    k_neg: 2.0,
    k_pos: 0.1,
};

/// The in-sample sensitivity of the tight filter to a fixed k₊ (k₋ = 2): (k₊, 3D RMSE m).
pub fn tight_sensitivity(raw: &SmartLocRaw, reference: &Reference) -> Vec<(f64, Option<f64>)> {
    [1.5, 1.0, 0.5, 0.3, 0.2, 0.1, 0.05]
        .into_iter()
        .map(|k_pos| {
            let cfg = tight::TightConfig {
                robust: RobustWeights::Fixed { k_neg: 2.0, k_pos },
                ..Default::default()
            };
            let est = tight::run(&raw.odom, &raw.epochs, &cfg);
            let pts: Vec<(f64, [f64; 3])> = est.iter().map(|e| (e.t_s, e.ecef_m)).collect();
            (
                k_pos,
                nearest_error_stats(&pts, reference).map(|s| s.rmse_3d_m),
            )
        })
        .collect()
}

/// One outage set: the engine runs, SPP plain and asymmetric, and the tight filter.
fn run_set(
    ds: &Dataset,
    raw: &SmartLocRaw,
    reference: &Reference,
    opts: &RunAllOptions,
    suffix: &str,
    wins: &[OutageWindow],
    out: &mut Runs,
) -> Result<(), DatasetError> {
    let in_outage = |t: f64| wins.iter().any(|w| w.contains(t));
    // The heading samples are GNSS-derived: they go with the fixes.
    let samples: Vec<Sample> = landfix_eval::inject_outages(&ds.samples, wins)
        .into_iter()
        .filter(|s| !(matches!(s.data, SensorData::Heading(_)) && in_outage(s.t_meas_s)))
        .collect();
    let ev = run_all_full(&samples, reference, wins, ds.notes.clone(), opts)?;
    for r in &ev.runs {
        let mut m = evaluate(
            &r.name,
            &r.solutions,
            reference,
            &samples,
            wins,
            Some(r.cpu_s),
            &opts.eval,
        );
        // Every engine run uses the defaults (nothing fitted on this file).
        m.name = Protocol::APriori.name(&format!("{}{suffix}", r.name));
        let st = nearest_error_stats(
            &live_at_reference(&r.solutions, &ds.reference),
            &ds.reference,
        );
        out.md += &row(&m.name, st);
        out.scored.push((m, st));
    }
    // SPP only: the fixes themselves (every epoch, outage epochs have none), then with the
    // NLOS-aware asymmetric re-weighting (single epoch, no dynamics).
    let spp_cfg = spp::SppConfig::default();
    let asym = spp::SppConfig {
        asymmetric: Some(spp::AsymmetricHuber {
            k_pos: 0.05,
            k_neg: 2.0,
            iterations: 10,
        }),
        ..spp_cfg
    };
    // The asymmetric SPP's k₊ = 0.05 was chosen on this file: in-sample.
    for (kind, c, p) in [
        ("spp_only", &spp_cfg, Protocol::APriori),
        ("spp_asymmetric", &asym, Protocol::InSample),
    ] {
        let fixes: Vec<(f64, [f64; 3])> = raw
            .spp_fixes(c)
            .into_iter()
            .filter(|(t, _)| !in_outage(*t))
            .map(|(t, f)| (t, f.ecef_m))
            .collect();
        let st = nearest_error_stats(&fixes, &ds.reference);
        let name = p.name(&format!("{kind}{suffix}"));
        out.md += &row(&name, st);
        out.spp.push((name, st));
    }
    // Tightly coupled: pseudoranges removed inside the outage windows.
    let epochs: Vec<Epoch> = raw
        .epochs
        .iter()
        .map(|e| Epoch {
            t_s: e.t_s,
            obs: if in_outage(e.t_s) {
                Vec::new()
            } else {
                e.obs.clone()
            },
        })
        .collect();
    // A priori: k₊ from the contamination measured online (landfix_gnss::robust). In-sample: the fixed
    // k₊ = 0.1σ that the sweep on this file chose (docs/datasets.md).
    let mut sols = Vec::new();
    for (p, robust) in [
        (Protocol::APriori, RobustWeights::default()),
        (Protocol::InSample, IN_SAMPLE_FIXED),
    ] {
        let cfg = tight::TightConfig {
            robust,
            ..Default::default()
        };
        let est = tight::run(&raw.odom, &epochs, &cfg);
        let s = tight_solutions(&est);
        let name = p.name(&format!("tight{suffix}"));
        let m = evaluate(&name, &s, reference, &samples, wins, None, &opts.eval);
        let st = nearest_error_stats(
            &est.iter().map(|e| (e.t_s, e.ecef_m)).collect::<Vec<_>>(),
            &ds.reference,
        );
        out.md += &row(&name, st);
        out.scored.push((m, st));
        if p == Protocol::APriori {
            sols = s;
        }
    }
    let name = format!("tight{suffix}");
    if suffix.is_empty() {
        let mut ev = ev;
        let mut exports: NamedRuns = ev
            .runs
            .iter()
            .map(|r| (r.name.clone(), r.solutions.clone()))
            .collect();
        // The tight run joins the evaluation's runs only for plotting (OUT/tight/).
        ev.runs.push(RunSeries {
            name: name.clone(),
            solutions: sols.clone(),
            cpu_s: 0.0,
        });
        exports.push((name, sols));
        out.first = Some((ev, samples, exports));
    }
    Ok(())
}

/// Tight-filter estimates as core solutions (for the common evaluation and exports): non-finite
/// speed, yaw and yaw rate become 0, a non-finite yaw σ becomes π; `Degraded` while
/// initialising, `GpsAided` after.
pub fn tight_solutions(est: &[TightEstimate]) -> Vec<Solution> {
    let finite_or = |x: f64, d: f64| if x.is_finite() { x } else { d };
    est.iter()
        .map(|e| {
            let (lat, lon, h) = landfix_core::geodesy::ecef_to_geodetic(e.ecef_m);
            Solution {
                t_s: e.t_s,
                lat_deg: lat,
                lon_deg: lon,
                height_m: h,
                speed_mps: finite_or(e.speed_mps, 0.0),
                yaw_rad: finite_or(e.yaw_rad, 0.0),
                heading_deg: tight::heading_deg(e).max(0.0),
                yaw_rate_radps: finite_or(e.yaw_rate_radps, 0.0),
                sigma_east_m: e.sigma_enu_m[0],
                sigma_north_m: e.sigma_enu_m[1],
                sigma_up_m: e.sigma_enu_m[2],
                sigma_yaw_rad: finite_or(e.sigma_yaw_rad, std::f64::consts::PI),
                status: if e.initialising {
                    Status::Degraded
                } else {
                    Status::GpsAided
                },
                gyro_bias_radps: e.yaw_rate_bias_radps,
                odometer_scale: 1.0 + e.speed_scale_error,
                ..Default::default()
            }
        })
        .collect()
}
