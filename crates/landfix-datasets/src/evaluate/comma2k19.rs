//! comma2k19: one run set per outage window, scored as stamped and with the reference time
//! offset applied; odometer scales and the speed KF's R calibrated on the segment.

use super::{
    DatasetEvaluation, EvalDatasetOptions, Exports, Plots, Protocol, fmt2, median, outage_windows,
    run_all_full,
};
use crate::calib::{odometer, speed_noise};
use crate::comma2k19::{self as adapter, Comma2k19Raw};
use crate::{Dataset, DatasetError};
use landfix_core::SensorData;
use landfix_core::config::Config;
use landfix_eval::{OutageMetrics, OutageWindow, Reference, RunAllOptions, RunMetrics, evaluate};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `report.json` of comma2k19 (fields in key order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Comma2k19Report {
    /// CPU time of each run divided by `full_ekf`'s (empty: no run is named `full_ekf`).
    pub cpu_ratio_to_full_ekf: BTreeMap<String, f64>,
    /// Median end error over the windows, per run.
    pub median_by_run: BTreeMap<String, MedianEndError>,
    /// The dataset's and the calibration's notes.
    pub notes: Vec<String>,
    /// One row per (window, run).
    pub outage_summary: Vec<OutageSummary>,
    /// Estimated constant offset of `global_pose` against the u-blox epochs, s.
    pub reference_time_offset_s: f64,
    /// Every run of every window, named `RUN@START:DUR`, scored as stamped.
    pub runs: Vec<RunMetrics>,
}

/// Median end error of one run over the windows, % of distance.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MedianEndError {
    /// Against the reference as stamped.
    pub median_end_error_pct: Option<f64>,
    /// With the reference time offset applied.
    pub median_end_error_pct_ref_offset: Option<f64>,
}

/// The end error of one run in one window (fields in key order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OutageSummary {
    /// Reference distance travelled in the window, m.
    pub distance_m: f64,
    /// End error, m (reference as stamped).
    pub end_error_m: Option<f64>,
    /// End error, m (reference time offset applied).
    pub end_error_m_ref_offset: Option<f64>,
    /// End error, % of distance (as stamped).
    pub end_error_pct: Option<f64>,
    /// End error, % of distance (offset applied).
    pub end_error_pct_ref_offset: Option<f64>,
    /// Run name.
    pub run: String,
    /// Window `START:DUR` (s from the start), `none` without outages.
    pub window: String,
}

/// The recording, its reference (as stamped and shifted) and the calibrated configuration.
struct Prepared {
    raw: Comma2k19Raw,
    ds: Dataset,
    offset_s: f64,
    offset_rms_m: f64,
    reference: Reference,
    reference_shifted: Reference,
    opts: RunAllOptions,
    cal_notes: Vec<String>,
}

fn prepare(dir: &Path, o: &EvalDatasetOptions) -> Result<Prepared, DatasetError> {
    let raw = Comma2k19Raw::read(dir)?;
    let ds = adapter::from_raw(&raw);
    let (offset_s, offset_rms_m) = reference_offset(&raw, &ds)?;
    let mut cfg = o.engine_config();
    let mut cal_notes = Vec::new();
    if o.calibrate {
        cal_notes = calibrate(&raw, &ds, offset_s, &mut cfg)?;
    }
    Ok(Prepared {
        reference: ds.reference.strict(0.2)?,
        reference_shifted: ds.reference.shifted(-offset_s).strict(0.2)?,
        opts: RunAllOptions {
            config: cfg,
            ..Default::default()
        },
        raw,
        ds,
        offset_s,
        offset_rms_m,
        cal_notes,
    })
}

/// Constant time offset of `global_pose` against the u-blox fixes, s, and the fit's rms, m.
fn reference_offset(raw: &Comma2k19Raw, ds: &Dataset) -> Result<(f64, f64), DatasetError> {
    landfix_eval::estimate_time_offset(&adapter::fixes_ecef(raw), &ds.reference, 0.5, 0.005)
        .ok_or_else(|| DatasetError::Insufficient("reference offset".into()))
}

/// Evaluate the segment in `dir`.
pub fn evaluate_dir(
    dir: &Path,
    o: &EvalDatasetOptions,
) -> Result<DatasetEvaluation<Comma2k19Report>, DatasetError> {
    let p = prepare(dir, o)?;
    let t0 = p.ds.time_span_s().0;
    let profile = o.profile_for("comma2k19")?;
    let margin_s = profile.cross_validation.margin_s;
    let default_windows = profile.outages.windows.clone().unwrap_or_default();
    let wins = outage_windows(o.outages.as_deref(), &default_windows, t0)?;
    let mut md = String::from("# eval-dataset comma2k19\n\n");
    md += &format!(
        "Reference time offset (global_pose vs u-blox epochs, evaluation only): {:+.3} s (fit rms {:.2} m).\n\n",
        p.offset_s, p.offset_rms_m
    );
    for n in &p.cal_notes {
        md += &format!("- {n}\n");
    }
    md += "\n| window | run | end error m | % distance | end error m (offset applied) | % (offset applied) |\n|---|---|---|---|---|---|\n";
    let mut pct: BTreeMap<String, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    let mut all_runs = Vec::new();
    let mut summary = Vec::new();
    let mut plots = None;
    let mut md_cal: Vec<String> = Vec::new();
    let mut md_split = String::from(SPLIT_HEADER);
    // One run set per window (they may overlap); no window → one run set without outages.
    let sets: Vec<Vec<OutageWindow>> = if wins.is_empty() {
        vec![Vec::new()]
    } else {
        wins.iter().map(|w| vec![w.clone()]).collect()
    };
    for ws in &sets {
        let label = ws
            .first()
            .map(|w| format!("{:.0}:{:.0}", w.start_s - t0, w.duration_s))
            .unwrap_or_else(|| "none".into());
        // Mount angles from the data before the window (no window: the first 10 s, an initial
        // alignment), so the window's own accelerations never level the IMU.
        let (before_s, exclude) = match ws.first() {
            Some(w) => (
                w.start_s,
                Some((w.start_s - margin_s, w.start_s + w.duration_s + margin_s)),
            ),
            None => (t0 + 10.0, None),
        };
        let mount = adapter::mount_angles_between(&p.raw, f64::NEG_INFINITY, before_s);
        let ds_w = adapter::from_raw_with_mount(&p.raw, mount);
        for proto in protocols(o.calibrate) {
            let (ds, opts) = match proto {
                Protocol::APriori => (&ds_w, with_config(o.engine_config())),
                Protocol::CrossValidated => {
                    let mut cfg = o.engine_config();
                    let notes = calibrate_outside(&p.raw, &ds_w, p.offset_s, exclude, &mut cfg)?;
                    for n in notes {
                        md_cal.push(format!("{label} cross-validated: {n}"));
                    }
                    (&ds_w, with_config(cfg))
                }
                Protocol::InSample => (&p.ds, p.opts.clone()),
            };
            let samples = landfix_eval::inject_outages(&ds.samples, ws);
            let notes = vec![format!("comma2k19, outage {label}, {}", proto.label())];
            let ev = run_all_full(&samples, &p.reference, ws, notes, &opts)?;
            for r in &ev.runs {
                let score = |reference: &Reference| {
                    let m = evaluate(
                        &r.name,
                        &r.solutions,
                        reference,
                        &samples,
                        ws,
                        Some(r.cpu_s),
                        &opts.eval,
                    );
                    let o = m.outages.first().cloned().unwrap_or_else(no_outage);
                    (m, o)
                };
                let (mut m, o) = score(&p.reference);
                let (ms, os) = score(&p.reference_shifted);
                let run = proto.name(&r.name);
                md_split += &split_row(&label, &run, &r.solutions, &p, ws, &ms);
                md += &format!(
                    "| {label} | {run} | {} | {} | {} | {} |\n",
                    fmt2(o.end_error_m),
                    fmt2(o.end_error_pct),
                    fmt2(os.end_error_m),
                    fmt2(os.end_error_pct)
                );
                let e = pct.entry(run.clone()).or_default();
                e.0.extend(o.end_error_pct);
                e.1.extend(os.end_error_pct);
                summary.push(OutageSummary {
                    distance_m: o.distance_m,
                    end_error_m: o.end_error_m,
                    end_error_m_ref_offset: os.end_error_m,
                    end_error_pct: o.end_error_pct,
                    end_error_pct_ref_offset: os.end_error_pct,
                    run: run.clone(),
                    window: label.clone(),
                });
                m.name = proto.name(&format!("{}@{label}", r.name));
                all_runs.push(m);
            }
            if plots.is_none() {
                plots = Some(Plots {
                    evaluation: ev,
                    reference: p.reference.clone(),
                    samples,
                    sets: vec![("extended".into(), PathBuf::new())],
                });
            }
        }
    }
    md += &md_cal
        .iter()
        .map(|n| format!("\n- {n}"))
        .collect::<String>();
    md += "\n";
    finish(p, md + &md_split, pct, all_runs, summary, plots)
}

/// Header of the end-error split table.
const SPLIT_HEADER: &str = "\n## End error split (offset applied)\n\nThe last solution inside the outage against the reference shifted by the time offset, split along / across the reference's direction of travel over ±0.5 s (+ along: ahead; + cross: left); its 1σ along and across; NEES in band with the offset applied (the reference's own lag is an error of the evaluation, ≈ 2 m along-track at highway speed).\n\n| window | run | along m | cross m | σ along m | σ cross m | NEES in band (offset applied) |\n|---|---|---|---|---|---|---|\n";

/// One row of the end-error split table: the run's split at the end of the window `ws` against
/// the shifted reference and its NEES in band there (`ms`).
fn split_row(
    label: &str,
    run: &str,
    sols: &[landfix_core::Solution],
    p: &Prepared,
    ws: &[OutageWindow],
    ms: &RunMetrics,
) -> String {
    let Some(w) = ws.first() else {
        return String::new();
    };
    let sp = end_split(sols, &p.reference_shifted, w.end_s());
    let f = |i: usize| fmt2(sp.map(|v| v[i]));
    format!(
        "| {label} | {run} | {} | {} | {} | {} | {} |\n",
        f(0),
        f(1),
        f(2),
        f(3),
        fmt2(ms.nees_in_band_fraction)
    )
}

/// The last valid solution at or before `t_end_s` against `reference` at its epoch: error along
/// and across the reference's direction of travel (over ±0.5 s, or the last second at the reference's end) and the solution's σ in those
/// directions, m. None without a solution or a reference around it.
fn end_split(
    sols: &[landfix_core::Solution],
    reference: &Reference,
    t_end_s: f64,
) -> Option<[f64; 4]> {
    let s = sols
        .iter()
        .rev()
        .find(|s| s.t_s <= t_end_s && s.status != landfix_core::Status::Invalid)?;
    let r = reference.at(s.t_s)?;
    // Centred over ±0.5 s; at the end of the reference, over the last second.
    let (a, b) = match (reference.at(s.t_s - 0.5), reference.at(s.t_s + 0.5)) {
        (Some(a), Some(b)) => (a, b),
        _ => (reference.at(s.t_s - 1.0)?, r),
    };
    let (dx, dy) = (b.east_m - a.east_m, b.north_m - a.north_m);
    let n = dx.hypot(dy);
    if n < 1e-3 {
        return None;
    }
    let (ux, uy) = (dx / n, dy / n);
    let e = reference
        .datum()
        .geodetic_to_enu(s.lat_deg, s.lon_deg, s.height_m);
    let (ex, ey) = (e[0] - r.east_m, e[1] - r.north_m);
    let (se2, sn2, c) = (s.sigma_east_m.powi(2), s.sigma_north_m.powi(2), s.cov_en_m2);
    Some([
        ex * ux + ey * uy,
        -ex * uy + ey * ux,
        (se2 * ux * ux + sn2 * uy * uy + 2.0 * c * ux * uy).sqrt(),
        (se2 * uy * uy + sn2 * ux * ux - 2.0 * c * ux * uy).sqrt(),
    ])
}

/// The protocols to run: a priori always; cross-validated and in-sample with calibration.
fn protocols(calibrate: bool) -> Vec<Protocol> {
    let all = [
        Protocol::APriori,
        Protocol::CrossValidated,
        Protocol::InSample,
    ];
    all[..if calibrate { 3 } else { 1 }].to_vec()
}

fn with_config(config: Config) -> RunAllOptions {
    RunAllOptions {
        config,
        ..Default::default()
    }
}

/// The window's outage metrics when the run set has no window.
fn no_outage() -> OutageMetrics {
    OutageMetrics {
        label: "none".into(),
        start_s: 0.0,
        duration_s: 0.0,
        distance_m: 0.0,
        end_error_m: None,
        end_error_pct: None,
        max_error_m: None,
        max_output_gap_s: 0.0,
        epochs: 0,
    }
}

/// Medians, the report and the exports.
fn finish(
    p: Prepared,
    mut md: String,
    mut pct: BTreeMap<String, (Vec<f64>, Vec<f64>)>,
    all_runs: Vec<RunMetrics>,
    outage_summary: Vec<OutageSummary>,
    plots: Option<Plots>,
) -> Result<DatasetEvaluation<Comma2k19Report>, DatasetError> {
    md += "\n| run | median % (as stamped) | median % (offset applied) |\n|---|---|---|\n";
    let mut median_by_run = BTreeMap::new();
    for (name, (a, b)) in pct.iter_mut() {
        let m = MedianEndError {
            median_end_error_pct: median(a),
            median_end_error_pct_ref_offset: median(b),
        };
        md += &format!(
            "| {name} | {} | {} |\n",
            fmt2(m.median_end_error_pct),
            fmt2(m.median_end_error_pct_ref_offset)
        );
        median_by_run.insert(name.clone(), m);
    }
    let mut notes = p.ds.notes.clone();
    notes.extend(p.cal_notes.iter().cloned());
    let report = landfix_eval::Report::new(all_runs, notes);
    md += "\n";
    md += &report.to_markdown();
    let runs = plots
        .iter()
        .flat_map(|pl| &pl.evaluation.runs)
        .map(|r| (r.name.clone(), r.solutions.clone()))
        .collect();
    // The segment's time 0 in Unix time: boot → GPS time of week → GPS time → UTC (18 leap s).
    let t0_unix_s = p.ds.t0_native_s
        + p.raw.boot_to_gps_tow_s
        + p.raw.gps_week * adapter::WEEK_S
        + adapter::GPS_EPOCH_UNIX_S
        - 18.0;
    let summary = report.table();
    Ok(DatasetEvaluation {
        report: Comma2k19Report {
            cpu_ratio_to_full_ekf: report.cpu_ratio_to_full_ekf,
            median_by_run,
            notes: report.notes,
            outage_summary,
            reference_time_offset_s: p.offset_s,
            runs: report.runs,
        },
        markdown: md,
        summary,
        plots,
        exports: Exports {
            stem: "comma2k19".into(),
            runs,
            reference: p.ds.reference,
            t0_unix_s: Some(t0_unix_s),
        },
    })
}

/// The paper's calibrations run on this segment against `global_pose` (the paper uses a separate
/// DGPS calibration drive; this recording has one segment, so calibration and evaluation share
/// it — stated in the report): odometer accelerate/decelerate coefficients (§3.4) and the speed
/// KF's R (eq. 7; the phone accelerometer is far noisier than the paper's Xsens, σa ≈ 0.39 vs
/// 0.05 m/s², and the paper's R would drag the fused speed). One R for all intervals: the segment
/// has too few epochs below 10 m/s for separate ones. Sets them in `cfg`; returns the report notes.
pub fn calibrate(
    raw: &Comma2k19Raw,
    ds: &Dataset,
    lag_s: f64,
    cfg: &mut Config,
) -> Result<Vec<String>, DatasetError> {
    calibrate_outside(raw, ds, lag_s, None, cfg)
}

/// [`calibrate`] on the data outside `exclude` = `[from_s, to_s)` (dataset time) only: the
/// cross-validated calibration never sees the scored window.
pub fn calibrate_outside(
    raw: &Comma2k19Raw,
    ds: &Dataset,
    lag_s: f64,
    exclude: Option<(f64, f64)>,
    cfg: &mut Config,
) -> Result<Vec<String>, DatasetError> {
    let keep = |t: f64| exclude.is_none_or(|(a, b)| !(a..b).contains(&t));
    let outside = |v: crate::calib::Series| -> crate::calib::Series {
        v.into_iter().filter(|&(t, _)| keep(t)).collect()
    };
    let (odo, reference, yaw) = adapter::odometer_calibration_series(raw);
    let (odo, reference, yaw) = (outside(odo), outside(reference), outside(yaw));
    let oc = odometer::calibrate(
        &odo,
        &reference,
        Some(&yaw),
        &odometer::OdometerCalibConfig {
            reference_lag_s: lag_s,
            accel_threshold_mps2: cfg.odometer.accel_threshold_mps2,
            ..Default::default()
        },
    )?;
    let all = oc
        .all
        .ok_or_else(|| DatasetError::Insufficient("odometer calibration".into()))?;
    cfg.odometer.scale_accelerating = oc.accelerating.map(|s| s.k).unwrap_or(all.k);
    cfg.odometer.scale_decelerating = oc.decelerating.map(|s| s.k).unwrap_or(all.k);
    cfg.odometer.scale_cruising = oc.cruising.map(|s| s.k).unwrap_or(all.k);
    // Levelled forward specific force of the dataset's IMU samples (what the engine is fed).
    let mut acc: Vec<(f64, f64)> = ds
        .samples
        .iter()
        .filter_map(|s| match s.data {
            SensorData::Imu(i) if keep(s.t_meas_s) => Some((s.t_meas_s, i.accel_fwd_mps2)),
            _ => None,
        })
        .collect();
    acc.sort_by(|x, y| x.0.total_cmp(&y.0));
    let reference_shifted: Vec<(f64, f64)> =
        reference.iter().map(|&(t, v)| (t - lag_s, v)).collect();
    let sn = speed_noise::estimate(
        &odo,
        &acc,
        &reference_shifted,
        &speed_noise::SpeedNoiseConfig {
            odometer_scale: all.k,
            ..Default::default()
        },
    )?;
    let iv = sn
        .intervals
        .iter()
        .flatten()
        .max_by_key(|c| c.n)
        .ok_or_else(|| DatasetError::Insufficient("speed-noise calibration".into()))?;
    let r = if iv.positive_definite {
        iv.cov
    } else {
        speed_noise::nearest_pd(iv.cov, 1e-6)
    };
    cfg.speed.r_low = r;
    cfg.speed.r_normal = r;
    cfg.speed.r_high = r;
    Ok(vec![
        format!(
            "calibrated on {} vs global_pose (lag {lag_s:+.3} s): odometer accelerating {:.5}, decelerating {:.5} (all {:.5} ± {:.5})",
            exclude.map_or("the whole segment".to_string(), |(a, b)| format!(
                "the segment outside {a:.0}–{b:.0} s"
            )),
            cfg.odometer.scale_accelerating,
            cfg.odometer.scale_decelerating,
            all.k,
            all.sigma
        ),
        format!(
            "speed KF R (eq. 7, n = {}): [[{:.5}, {:.5}], [{:.5}, {:.5}]] for all speed intervals",
            iv.n, r[0][0], r[0][1], r[1][0], r[1][1]
        ),
    ])
}
