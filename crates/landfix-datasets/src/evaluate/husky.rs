//! Husky (robot_localization `test1.bag`): (a) odometry + IMU only, IMU-orientation heading,
//! origin at the start, end point vs robot_localization's; (b) with GPS, scored against the
//! GPS fixes.

use super::{
    DatasetEvaluation, EvalDatasetOptions, Exports, NamedRuns, Plots, Protocol, fmt2,
    outage_windows, run_all_full,
};
use crate::husky::{self as adapter, HuskyOptions};
use crate::profile::Expectation;
use crate::{Dataset, DatasetError};
use landfix_core::config::{Config, DatumConfig, Mode};
use landfix_core::geodesy::{Datum, GRAVITY_MPS2, ecef_to_geodetic};
use landfix_core::{SensorData, Status};
use landfix_eval::{RunAllOptions, RunMetrics};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `report.json` of Husky (fields in key order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HuskyReport {
    /// CPU time of each GPS run divided by `full_ekf`'s.
    pub cpu_ratio_to_full_ekf: BTreeMap<String, f64>,
    /// The dataset's notes.
    pub notes: Vec<String>,
    /// What the GPS runs are scored against.
    pub reference: String,
    /// The GPS runs, then the odometry + IMU runs.
    pub runs: Vec<HuskyRun>,
}

/// One `runs[]` entry.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum HuskyRun {
    /// A run with GPS, scored against the fixes.
    Scored(RunMetrics),
    /// An odometry + IMU run, scored by its end point.
    OdometryImu(OdometryImuRun),
}

impl HuskyRun {
    /// The run's name.
    pub fn name(&self) -> &str {
        match self {
            Self::Scored(m) => &m.name,
            Self::OdometryImu(r) => &r.name,
        }
    }
}

/// An odometry + IMU run's end point (fields in key order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OdometryImuRun {
    /// Distance of the end point to robot_localization's, m.
    pub final_error_vs_robot_localization_m: Option<f64>,
    /// Last valid solution, east/north of the start, m.
    pub final_position_m: Option<[f64; 2]>,
    /// `paper_odom_imu` / `extended_odom_imu`.
    pub name: String,
    /// robot_localization's end point, m.
    pub robot_localization_expected_m: [f64; 2],
    /// Solutions produced.
    pub solutions: usize,
    /// robot_localization's own end-point tolerance, m.
    pub tolerance_m: f64,
}

/// One line per odometry + IMU run: its end point against robot_localization's.
fn odometry_summary(runs: &[HuskyRun]) -> String {
    let mut s = String::new();
    for r in runs {
        if let HuskyRun::OdometryImu(o) = r {
            s += &format!(
                "{:<16} final ({}, {}) m, {} m from robot_localization's end (tolerance {} m)\n",
                o.name,
                fmt2(o.final_position_m.map(|f| f[0])),
                fmt2(o.final_position_m.map(|f| f[1])),
                fmt2(o.final_error_vs_robot_localization_m),
                o.tolerance_m
            );
        }
    }
    s
}

/// Evaluate the recording in `dir`.
pub fn evaluate_dir(
    dir: &Path,
    o: &EvalDatasetOptions,
) -> Result<DatasetEvaluation<HuskyReport>, DatasetError> {
    let cfg = o.engine_config();
    let profile = o.profile_for("husky")?;
    let bag = dir.join(profile.files.bag.as_deref().ok_or_else(|| {
        DatasetError::Format("the husky profile needs files.bag (the bag inside DIR)".into())
    })?);
    let expect = profile.expectation.clone().ok_or_else(|| {
        DatasetError::Format("the husky profile needs an [expectation] table".into())
    })?;
    let mut md = format!(
        "# eval-dataset husky\n\nExpectation: ({}, {}) ± {} m ({}).\n\n## odometry + IMU only (IMU orientation heading, origin at start)\n\n",
        expect.final_xy_m[0], expect.final_xy_m[1], expect.tolerance_m, expect.source
    );
    // A priori (defaults) always; with calibration also the in-sample runs (the accelerometer
    // variance and bias prior measured on this bag).
    let (mut odom_imu, mut odom_imu_sols) =
        odometry_imu_runs(&bag, &cfg, &expect, Protocol::APriori, &mut md)?;
    if o.calibrate {
        let (r, s) = odometry_imu_runs(&bag, &cfg, &expect, Protocol::InSample, &mut md)?;
        odom_imu.extend(r);
        odom_imu_sols.extend(s);
    }
    // (b) with GPS, scored against the fixes. The IMU orientation is not ENU-referenced (its yaw
    // is ~130° off the GPS course), so it is not used as a heading source here. These runs use
    // the base configuration (no calibration).
    let ds = adapter::load(
        &bag,
        HuskyOptions {
            gps: true,
            imu_heading: false,
        },
    )?;
    let reference = ds.reference.strict(1.5)?;
    let wins = outage_windows(o.outages.as_deref(), "", ds.time_span_s().0)?;
    let opts = RunAllOptions {
        config: cfg,
        ..Default::default()
    };
    let samples = landfix_eval::inject_outages(&ds.samples, &wins);
    let ev = run_all_full(&samples, &reference, &wins, ds.notes.clone(), &opts)?;
    md += "\n## with GPS (scored against the GPS fixes)\n\n";
    md += &ev.report.to_markdown();
    // The GPS runs use the base configuration: nothing fitted on the bag.
    let mut runs: Vec<HuskyRun> = ev
        .report
        .runs
        .iter()
        .cloned()
        .map(|mut m| {
            m.name = Protocol::APriori.name(&m.name);
            HuskyRun::Scored(m)
        })
        .collect();
    runs.extend(odom_imu.into_iter().map(HuskyRun::OdometryImu));
    let report = HuskyReport {
        cpu_ratio_to_full_ekf: ev.report.cpu_ratio_to_full_ekf.clone(),
        notes: ev.report.notes.clone(),
        reference: "GPS fixes (SBAS), not ground truth".into(),
        runs,
    };
    let mut export_runs: NamedRuns = ev
        .runs
        .iter()
        .map(|r| (r.name.clone(), r.solutions.clone()))
        .collect();
    export_runs.extend(odom_imu_sols);
    Ok(DatasetEvaluation {
        summary: format!("{}{}", odometry_summary(&report.runs), ev.report.table()),
        report,
        markdown: md,
        exports: Exports {
            stem: "husky".into(),
            runs: export_runs,
            reference: ds.reference,
            t0_unix_s: Some(ds.t0_native_s),
        },
        plots: Some(Plots {
            evaluation: ev,
            reference,
            samples,
            sets: vec![("extended".into(), PathBuf::new())],
        }),
    })
}

/// (a) `paper_odom_imu` and `extended_odom_imu`: odometry + IMU only, IMU-orientation heading,
/// origin at the first GPS fix; with `calibrate`, the speed KF's acceleration variance and
/// accelerometer-bias prior are measured first. Appends to `md`.
fn odometry_imu_runs(
    bag: &Path,
    cfg: &Config,
    expect: &Expectation,
    protocol: Protocol,
    md: &mut String,
) -> Result<(Vec<OdometryImuRun>, NamedRuns), DatasetError> {
    let calibrate = protocol == Protocol::InSample;
    let ds = adapter::load(
        bag,
        HuskyOptions {
            gps: false,
            imu_heading: true,
        },
    )?;
    let first_fix = (!ds.reference.is_empty())
        .then(|| ds.reference.ecef_point(0))
        .ok_or_else(|| DatasetError::Insufficient("husky: no GPS fix for the datum".into()))?;
    let (lat0, lon0, h0) = ecef_to_geodetic(first_fix.ecef_m);
    let datum = Datum::new(lat0, lon0, h0);
    let mut c = cfg.clone();
    if calibrate {
        *md += &calibrate_speed_kf(&ds, &mut c)?;
    }
    c.position.datum = Some(DatumConfig {
        lat_deg: lat0,
        lon_deg: lon0,
        height_m: h0,
    });
    c.position.start_at_datum = true;
    c.heading.use_absolute_heading = true;
    *md += "| run | final x m | final y m | distance to robot_localization's end m |\n|---|---|---|---|\n";
    let mut entries = Vec::new();
    let mut sols_out = Vec::new();
    for (name, mode) in [("paper", Mode::Paper), ("extended", Mode::Extended)] {
        let sols = landfix_eval::run::run_engine(&c, mode, &ds.samples)?;
        let last = sols.iter().rev().find(|s| s.status != Status::Invalid);
        let fin = last.map(|s| {
            let e = datum.geodetic_to_enu(s.lat_deg, s.lon_deg, s.height_m);
            [e[0], e[1]]
        });
        let d = fin.map(|f| (f[0] - expect.final_xy_m[0]).hypot(f[1] - expect.final_xy_m[1]));
        let run = protocol.name(&format!("{name}_odom_imu"));
        *md += &format!(
            "| {run} | {} | {} | {} |\n",
            fmt2(fin.map(|f| f[0])),
            fmt2(fin.map(|f| f[1])),
            fmt2(d)
        );
        entries.push(OdometryImuRun {
            final_error_vs_robot_localization_m: d,
            final_position_m: fin,
            name: run.clone(),
            robot_localization_expected_m: expect.final_xy_m,
            solutions: sols.len(),
            tolerance_m: expect.tolerance_m,
        });
        sols_out.push((run, sols));
    }
    Ok((entries, sols_out))
}

/// Set the speed KF's acceleration variance (R's acceleration term, no cross term) from
/// [`accel_variance`] and the accelerometer-bias prior from the measured mean (2.5×, at least
/// 0.005 m/s²: the default 0.05 m/s² lets vibration leak into the speed, +0.25 % path).
/// Returns the markdown paragraph saying so.
fn calibrate_speed_kf(ds: &Dataset, c: &mut Config) -> Result<String, DatasetError> {
    let (v, bias) = accel_variance(ds)?;
    let bias_sigma = (2.5 * bias.abs()).max(0.005);
    c.speed.accel_bias_initial_sigma_mps2 = bias_sigma;
    for r in [
        &mut c.speed.r_low,
        &mut c.speed.r_normal,
        &mut c.speed.r_high,
    ] {
        r[0][1] = 0.0;
        r[1][0] = 0.0;
        r[1][1] = v;
    }
    Ok(format!(
        "Speed KF acceleration variance set to {v:.4} (m/s²)², measured as the Microstrain's forward acceleration against the wheel odometry's derivative (speed-noise procedure with the odometer as reference; the paper's 0.0027 is for an Xsens in a car). Accelerometer-bias prior σ {bias_sigma:.4} m/s² (measured mean {bias:+.4} m/s²).\n\n"
    ))
}

/// Variance of the IMU's gravity-compensated forward acceleration against the odometer speed's
/// derivative (the speed-noise procedure with the odometer as the reference; only its
/// acceleration term is meaningful then), from the interval with the most epochs.
/// Returns (variance (m/s²)², mean of the gravity-compensated forward acceleration m/s²).
pub fn accel_variance(ds: &Dataset) -> Result<(f64, f64), DatasetError> {
    let mut s = ds.samples.clone();
    s.sort_by(|x, y| x.t_meas_s.total_cmp(&y.t_meas_s));
    let odo: Vec<(f64, f64)> = s
        .iter()
        .filter_map(|q| match q.data {
            SensorData::Odometer(o) => Some((q.t_meas_s, o.speed_mps)),
            _ => None,
        })
        .collect();
    let acc: Vec<(f64, f64)> = s
        .iter()
        .filter_map(|q| match q.data {
            SensorData::Imu(i) => Some((
                q.t_meas_s,
                i.accel_fwd_mps2 - GRAVITY_MPS2 * i.pitch_rad.unwrap_or(0.0).sin(),
            )),
            _ => None,
        })
        .collect();
    let r = crate::calib::speed_noise::estimate(&odo, &acc, &odo, &Default::default())?;
    let iv = r
        .intervals
        .iter()
        .flatten()
        .max_by_key(|c| c.n)
        .ok_or_else(|| DatasetError::Insufficient("husky speed noise".into()))?;
    let mean = acc.iter().map(|p| p.1).sum::<f64>() / acc.len().max(1) as f64;
    Ok((iv.cov[1][1], mean))
}
