//! `landfix eval-dataset {comma2k19,husky,smartloc} DIR`: run every estimator and baseline on a
//! real recording (adapters in `landfix-datasets`), with outage injection, and write
//! `report.json` / `report.md` / plots like `landfix demo`, plus optional GeoJSON/KML/GPX exports.
//!
//! Per dataset:
//! - **comma2k19**: each outage window is its own run set (the windows at 20/25/30 s
//!   overlap). Every run is scored twice: against `global_pose` as stamped, and with the estimated
//!   constant reference time offset applied to the reference (evaluation only, never the filter).
//! - **husky**: (a) odometry + IMU only, heading from the IMU orientation, origin at the start:
//!   `final_position_m` vs robot_localization's (−40.05, −77.00); (b) with GPS, scored against the
//!   GPS fixes.
//! - **smartloc**: SPP only, loosely coupled fused (core engine on SPP fixes), tightly coupled
//!   robust filter (`landfix_datasets::tight`), each without and with 30 s outages every 60 s;
//!   `rmse_3d_m` uses libRSF's metric (nearest-in-time GT, ECEF, height included).

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use landfix_core::Solution;
use landfix_core::config::{Config, DatumConfig, Mode};
use landfix_core::geodesy::{Datum, geodetic_to_ecef};
use landfix_core::solution::Status;
use landfix_datasets::export::{Track, write_all};
use landfix_datasets::{
    ReferenceTrack, comma2k19, husky, nearest_error_stats, smartloc, spp, tight,
};
use landfix_eval::{OutageWindow, Reference, ReferencePoint, RunAllOptions};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Which recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DatasetKind {
    /// comma2k19 RAV4 segment (CAN speed, phone IMU, u-blox, global_pose).
    Comma2k19,
    /// robot_localization test1.bag (Husky), from its derived CSVs.
    Husky,
    /// smartLoc Berlin Potsdamer Platz (odometry + pseudoranges).
    Smartloc,
}

/// Arguments.
#[derive(Debug, Args)]
pub struct EvalDatasetArgs {
    /// Dataset kind.
    pub dataset: DatasetKind,
    /// Dataset folder (e.g. ../shared/data/comma2k19-rav4-seg40).
    pub dir: PathBuf,
    /// GPS outages `START:DUR,...` in seconds from the dataset's start. comma2k19 default:
    /// 20:30,25:30,30:30.
    #[arg(long)]
    pub outages: Option<String>,
    /// Generated outages `LEN:EVERY` (s), e.g. 30:60 (smartloc default for its outage runs).
    #[arg(long)]
    pub outage_every: Option<String>,
    /// Output folder.
    #[arg(long, default_value = "eval-dataset-out")]
    pub out: PathBuf,
    /// Also export solutions and reference as GeoJSON/KML/GPX into this folder.
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Base configuration (TOML); default: built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// comma2k19/husky: keep the configuration's odometer scales and speed-KF R instead of the
    /// ones calibrated on the recording (see docs/datasets.md).
    #[arg(long)]
    pub uncalibrated: bool,
}

fn base_config(path: &Option<PathBuf>) -> Result<Config> {
    let mut cfg = match path {
        Some(p) => Config::from_toml_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )?,
        None => Config::default(),
    };
    cfg.engine.output_rate_hz = cfg.engine.output_rate_hz.min(100.0);
    Ok(cfg)
}

/// Our reference track → the evaluation crate's reference (yaw/speed from ECEF velocity if known).
pub fn to_eval_reference(r: &ReferenceTrack, max_gap_s: f64) -> Result<Reference> {
    let mut pts = Vec::with_capacity(r.points.len());
    let mut last_t = f64::NEG_INFINITY;
    for p in &r.points {
        if p.t_s <= last_t {
            continue;
        }
        last_t = p.t_s;
        let (lat, lon, h) = landfix_core::geodesy::ecef_to_geodetic(p.ecef_m);
        let (yaw, speed) = match p.vel_ecef_mps {
            Some(v) => {
                let d = Datum::new(lat, lon, h);
                let e = d.rotate_ecef_to_enu(v);
                let sp = e[0].hypot(e[1]);
                (
                    if sp > 0.5 {
                        Some(e[1].atan2(e[0]))
                    } else {
                        None
                    },
                    Some(sp),
                )
            }
            None => (None, None),
        };
        pts.push(ReferencePoint {
            t_s: p.t_s,
            lat_deg: lat,
            lon_deg: lon,
            height_m: h,
            yaw_rad: yaw,
            speed_mps: speed,
        });
    }
    Ok(Reference::new(pts)?.with_max_gap_s(max_gap_s))
}

fn windows(spec: &Option<String>, default: &str, t0: f64) -> Result<Vec<OutageWindow>> {
    let s = spec.clone().unwrap_or_else(|| default.to_string());
    if s.trim().is_empty() {
        return Ok(Vec::new());
    }
    // Each item parsed alone: comma2k19's windows overlap on purpose (one run set per window).
    let mut out = Vec::new();
    for item in s.split(',').filter(|x| !x.trim().is_empty()) {
        out.extend(landfix_eval::parse_outage_spec(item.trim(), t0)?);
    }
    Ok(out)
}

fn parse_every(spec: &str) -> Result<(f64, f64)> {
    let (a, b) = spec
        .split_once(':')
        .context("--outage-every wants LEN:EVERY")?;
    Ok((a.trim().parse()?, b.trim().parse()?))
}

/// Integrate `ImuSample::gyro_up_radps` into virtual FOG angle samples (trapezoid, at each IMU
/// sample's times). Used only for the `dead_reckoning` and `full_ekf*` baselines, which read a
/// FOG; the engine runs keep the plain IMU input.
pub fn with_virtual_fog(samples: &[landfix_core::Sample]) -> Vec<landfix_core::Sample> {
    use landfix_core::{FogAngle, Sample, SensorData};
    let mut imu: Vec<(f64, f64, f64)> = samples
        .iter()
        .filter_map(|s| {
            if let SensorData::Imu(i) = s.data {
                Some((s.t_meas_s, s.t_arrival_s, i.gyro_up_radps))
            } else {
                None
            }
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
                angle_rad: landfix_core::geodesy::wrap_pi(angle),
            }),
        });
    }
    out.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));
    out
}

/// `run_all`, with the FOG-reading baselines (`dead_reckoning`, `full_ekf*`) fed virtual FOG
/// samples from the IMU gyro when the recording has no FOG (all three datasets).
fn run_all_full(
    samples: &[landfix_core::Sample],
    reference: &Reference,
    wins: &[OutageWindow],
    notes: Vec<String>,
    opts: &RunAllOptions,
) -> Result<landfix_eval::Evaluation> {
    use landfix_core::SensorData;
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
    let metrics = ev
        .runs
        .iter()
        .map(|r| {
            landfix_eval::evaluate(
                &r.name,
                &r.solutions,
                reference,
                &arrival,
                wins,
                Some(r.cpu_s),
                &opts.eval,
            )
        })
        .collect();
    let mut notes = notes;
    notes.push("dead_reckoning / full_ekf baselines: virtual FOG = integrated IMU gyro_up (no FOG in this recording)".into());
    ev.report = landfix_eval::Report::new(metrics, notes);
    Ok(ev)
}

/// Live estimate at each reference epoch: the latest valid solution at or before it.
fn live_at_reference(sols: &[Solution], r: &ReferenceTrack) -> Vec<(f64, [f64; 3])> {
    let valid: Vec<&Solution> = sols
        .iter()
        .filter(|s| s.status != Status::Invalid)
        .collect();
    let mut out = Vec::new();
    for p in &r.points {
        let i = valid.partition_point(|s| s.t_s <= p.t_s + 1e-9);
        if i == 0 {
            continue;
        }
        let s = valid[i - 1];
        out.push((p.t_s, geodetic_to_ecef(s.lat_deg, s.lon_deg, s.height_m)));
    }
    out
}

fn write_report(dir: &Path, report: &Value, md: &str) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let p = dir.join("report.json");
    std::fs::write(&p, serde_json::to_string_pretty(report)? + "\n")?;
    let q = dir.join("report.md");
    std::fs::write(&q, md)?;
    Ok(vec![p, q])
}

fn set_run_key(report: &mut Value, run: &str, key: &str, v: Value) {
    if let Some(runs) = report.get_mut("runs").and_then(Value::as_array_mut) {
        for r in runs {
            if r.get("name").and_then(Value::as_str) == Some(run) {
                r[key] = v.clone();
            }
        }
    }
}

fn export(
    dir: &Option<PathBuf>,
    stem: &str,
    runs: &[(String, &[Solution])],
    reference: &ReferenceTrack,
    t0_unix_s: Option<f64>,
) -> Result<()> {
    let Some(d) = dir else { return Ok(()) };
    let mut tracks = vec![Track::from_reference("reference", reference)];
    for (name, s) in runs {
        tracks.push(Track::from_solutions(name.clone(), s, 10.0));
    }
    for f in write_all(d, stem, &tracks, t0_unix_s)? {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

/// Entry point.
pub fn run(a: EvalDatasetArgs) -> Result<()> {
    let cfg = base_config(&a.config)?;
    match a.dataset {
        DatasetKind::Comma2k19 => run_comma(&a, &cfg),
        DatasetKind::Husky => run_husky(&a, &cfg),
        DatasetKind::Smartloc => run_smartloc(&a, &cfg),
    }
    .map(|_| ())
}

fn median(v: &mut [f64]) -> Option<f64> {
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

fn run_comma(a: &EvalDatasetArgs, cfg: &Config) -> Result<Value> {
    let raw = comma2k19::Comma2k19Raw::read(&a.dir)?;
    let ds = comma2k19::from_raw(&raw);
    let (offset_s, offset_rms_m) = landfix_datasets::estimate_time_offset(
        &comma2k19::fixes_ecef(&raw),
        &ds.reference,
        0.5,
        0.005,
    )
    .context("reference offset")?;
    let reference = to_eval_reference(&ds.reference, 0.2)?;
    let reference_shifted = to_eval_reference(&ds.reference.shifted(-offset_s), 0.2)?;
    let t0 = ds.time_span_s().0;
    let wins = windows(&a.outages, "20:30,25:30,30:30", t0)?;
    let mut cfg = cfg.clone();
    let mut cal_notes = Vec::new();
    if !a.uncalibrated {
        cal_notes = calibrate_comma(&raw, &ds, offset_s, &mut cfg)?;
    }
    let opts = RunAllOptions {
        config: cfg.clone(),
        ..Default::default()
    };
    let mut all_runs = Vec::new();
    let mut summary: Vec<Value> = Vec::new();
    let mut md = String::from("# eval-dataset comma2k19\n\n");
    md += &format!(
        "Reference time offset (global_pose vs u-blox epochs, evaluation only): {offset_s:+.3} s (fit rms {offset_rms_m:.2} m).\n\n"
    );
    for n in &cal_notes {
        md += &format!("- {n}\n");
    }
    md += "\n| window | run | end error m | % distance | end error m (offset applied) | % (offset applied) |\n|---|---|---|---|---|---|\n";
    let mut pct: std::collections::BTreeMap<String, (Vec<f64>, Vec<f64>)> = Default::default();
    let mut first_eval = None;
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
        let samples = landfix_eval::inject_outages(&ds.samples, ws);
        let notes = vec![format!("comma2k19, outage {label}")];
        let ev = run_all_full(&samples, &reference, ws, notes, &opts)?;
        for r in &ev.runs {
            let m = landfix_eval::evaluate(
                &r.name,
                &r.solutions,
                &reference,
                &samples,
                ws,
                Some(r.cpu_s),
                &opts.eval,
            );
            let ms = landfix_eval::evaluate(
                &r.name,
                &r.solutions,
                &reference_shifted,
                &samples,
                ws,
                Some(r.cpu_s),
                &opts.eval,
            );
            let none = landfix_eval::OutageMetrics {
                label: "none".into(),
                start_s: 0.0,
                duration_s: 0.0,
                distance_m: 0.0,
                end_error_m: None,
                end_error_pct: None,
                max_error_m: None,
                max_output_gap_s: 0.0,
                epochs: 0,
            };
            let o = m.outages.first().cloned().unwrap_or_else(|| none.clone());
            let os = ms.outages.first().cloned().unwrap_or(none);
            md += &format!(
                "| {label} | {} | {} | {} | {} | {} |\n",
                r.name,
                fmt(o.end_error_m),
                fmt(o.end_error_pct),
                fmt(os.end_error_m),
                fmt(os.end_error_pct)
            );
            let e = pct.entry(r.name.clone()).or_default();
            if let Some(p) = o.end_error_pct {
                e.0.push(p);
            }
            if let Some(p) = os.end_error_pct {
                e.1.push(p);
            }
            summary.push(json!({
                "window": label, "run": r.name, "distance_m": o.distance_m,
                "end_error_m": o.end_error_m, "end_error_pct": o.end_error_pct,
                "end_error_m_ref_offset": os.end_error_m, "end_error_pct_ref_offset": os.end_error_pct,
            }));
            let mut m = m;
            m.name = format!("{}@{label}", r.name);
            all_runs.push(m);
        }
        if first_eval.is_none() {
            first_eval = Some((ev, samples));
        }
    }
    md += "\n| run | median % (as stamped) | median % (offset applied) |\n|---|---|---|\n";
    let mut medians = serde_json::Map::new();
    for (name, (p, q)) in pct.iter_mut() {
        let (mp, mq) = (median(p), median(q));
        md += &format!("| {name} | {} | {} |\n", fmt(mp), fmt(mq));
        medians.insert(
            name.clone(),
            json!({"median_end_error_pct": mp, "median_end_error_pct_ref_offset": mq}),
        );
    }
    let mut notes = ds.notes.clone();
    notes.extend(cal_notes.iter().cloned());
    let report = landfix_eval::Report::new(all_runs, notes);
    let mut v: Value = serde_json::from_str(&report.to_json())?;
    v["reference_time_offset_s"] = json!(offset_s);
    v["outage_summary"] = Value::Array(summary);
    v["median_by_run"] = Value::Object(medians);
    md += "\n";
    md += &report.to_markdown();
    let mut files = write_report(&a.out, &v, &md)?;
    if let Some((ev, samples)) = &first_eval {
        if !a.no_plots {
            files.extend(landfix_eval::plots::write_plots(
                ev, &reference, samples, "extended", &a.out,
            )?);
        }
        let runs: Vec<(String, &[Solution])> = ev
            .runs
            .iter()
            .map(|r| (r.name.clone(), r.solutions.as_slice()))
            .collect();
        let t0_unix = ds.t0_native_s
            + raw.boot_to_gps_tow_s
            + raw.gps_week * comma2k19::WEEK_S
            + comma2k19::GPS_EPOCH_UNIX_S
            - 18.0;
        export(&a.export, "comma2k19", &runs, &ds.reference, Some(t0_unix))?;
    }
    print!("{md}");
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(v)
}

/// The paper's calibrations run on this segment against `global_pose` (the paper uses a separate
/// DGPS calibration drive; this recording has one segment, so calibration and evaluation share
/// it — stated in the report): odometer accelerate/decelerate coefficients (§3.4) and the speed
/// KF's R (eq. 7; the phone accelerometer is far noisier than the paper's Xsens, σa ≈ 0.39 vs
/// 0.05 m/s², and the paper's R would drag the fused speed). One R for all intervals: the segment
/// has too few epochs below 10 m/s for separate ones.
fn calibrate_comma(
    raw: &comma2k19::Comma2k19Raw,
    ds: &landfix_datasets::Dataset,
    lag_s: f64,
    cfg: &mut Config,
) -> Result<Vec<String>> {
    use landfix_datasets::calib::{odometer, speed_noise};
    let (odo, reference, yaw) = comma2k19::odometer_calibration_series(raw);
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
    let all = oc.all.context("odometer calibration")?;
    cfg.odometer.scale_accelerating = oc.accelerating.map(|s| s.k).unwrap_or(all.k);
    cfg.odometer.scale_decelerating = oc.decelerating.map(|s| s.k).unwrap_or(all.k);
    cfg.odometer.scale_cruising = oc.cruising.map(|s| s.k).unwrap_or(all.k);
    // Levelled forward specific force of the dataset's IMU samples (what the engine is fed).
    let acc: Vec<(f64, f64)> = ds
        .samples
        .iter()
        .filter_map(|s| {
            if let landfix_core::SensorData::Imu(i) = s.data {
                Some((s.t_meas_s, i.accel_fwd_mps2))
            } else {
                None
            }
        })
        .collect();
    let mut acc = acc;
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
        .context("speed-noise calibration")?;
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
            "calibrated on this segment vs global_pose (lag {lag_s:+.3} s): odometer accelerating {:.5}, decelerating {:.5} (all {:.5} ± {:.5})",
            cfg.odometer.scale_accelerating, cfg.odometer.scale_decelerating, all.k, all.sigma
        ),
        format!(
            "speed KF R (eq. 7, n = {}): [[{:.5}, {:.5}], [{:.5}, {:.5}]] for all speed intervals",
            iv.n, r[0][0], r[0][1], r[1][0], r[1][1]
        ),
    ])
}

fn fmt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into())
}

fn run_husky(a: &EvalDatasetArgs, cfg: &Config) -> Result<Value> {
    // (a) odometry + IMU only, IMU-orientation heading, origin at the start.
    let ds_nogps = husky::load(
        &a.dir,
        husky::HuskyOptions {
            gps: false,
            imu_heading: true,
        },
    )?;
    let first_fix = ds_nogps
        .reference
        .points
        .first()
        .context("husky: no GPS fix for the datum")?;
    let (lat0, lon0, h0) = landfix_core::geodesy::ecef_to_geodetic(first_fix.ecef_m);
    let datum = Datum::new(lat0, lon0, h0);
    let mut c = cfg.clone();
    let mut md_cal = String::new();
    if !a.uncalibrated {
        let (v, bias) = husky_accel_variance(&ds_nogps)?;
        // The accelerometer-bias state's prior from the measured mean (2.5×, at least
        // 0.005 m/s²): the default 0.05 m/s² lets vibration leak into the speed (+0.25 % path).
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
        md_cal = format!(
            "Speed KF acceleration variance set to {v:.4} (m/s²)², measured as the Microstrain's forward acceleration against the wheel odometry's derivative (speed-noise procedure with the odometer as reference; the paper's 0.0027 is for an Xsens in a car). Accelerometer-bias prior σ {bias_sigma:.4} m/s² (measured mean {bias:+.4} m/s²).\n\n"
        );
    }
    c.position.datum = Some(DatumConfig {
        lat_deg: lat0,
        lon_deg: lon0,
        height_m: h0,
    });
    c.position.start_at_datum = true;
    c.heading.use_absolute_heading = true;
    let mut md = String::from(
        "# eval-dataset husky\n\n## odometry + IMU only (IMU orientation heading, origin at start)\n\n",
    );
    md += &md_cal;
    md += "| run | final x m | final y m | distance to robot_localization's end m |\n|---|---|---|---|\n";
    let mut entries = Vec::new();
    let mut export_runs: Vec<(String, Vec<Solution>)> = Vec::new();
    for (name, mode) in [("paper", Mode::Paper), ("extended", Mode::Extended)] {
        let sols = landfix_eval::run::run_engine(&c, mode, &ds_nogps.samples)?;
        let last = sols.iter().rev().find(|s| s.status != Status::Invalid);
        let fin = last.map(|s| {
            let e = datum.geodetic_to_enu(s.lat_deg, s.lon_deg, s.height_m);
            [e[0], e[1]]
        });
        let d = fin.map(|f| {
            (f[0] - husky::RL_EXPECTED_FINAL_XY_M[0]).hypot(f[1] - husky::RL_EXPECTED_FINAL_XY_M[1])
        });
        md += &format!(
            "| {name}_odom_imu | {} | {} | {} |\n",
            fmt(fin.map(|f| f[0])),
            fmt(fin.map(|f| f[1])),
            fmt(d)
        );
        entries.push(json!({
            "name": format!("{name}_odom_imu"), "final_position_m": fin, "final_error_vs_robot_localization_m": d,
            "robot_localization_expected_m": husky::RL_EXPECTED_FINAL_XY_M, "tolerance_m": husky::RL_EXPECTED_TOLERANCE_M,
            "solutions": sols.len(),
        }));
        export_runs.push((format!("{name}_odom_imu"), sols));
    }
    // (b) with GPS, scored against the fixes. The IMU orientation is not ENU-referenced (its yaw
    // is ~130° off the GPS course), so it is not used as a heading source here.
    let ds = husky::load(
        &a.dir,
        husky::HuskyOptions {
            gps: true,
            imu_heading: false,
        },
    )?;
    let reference = to_eval_reference(&ds.reference, 1.5)?;
    let t0 = ds.time_span_s().0;
    let wins = windows(&a.outages, "", t0)?;
    let opts = RunAllOptions {
        config: cfg.clone(),
        ..Default::default()
    };
    let samples = landfix_eval::inject_outages(&ds.samples, &wins);
    let ev = run_all_full(&samples, &reference, &wins, ds.notes.clone(), &opts)?;
    let mut v: Value = serde_json::from_str(&ev.report.to_json())?;
    if let Some(runs) = v.get_mut("runs").and_then(Value::as_array_mut) {
        runs.extend(entries);
    }
    v["reference"] = json!("GPS fixes (SBAS), not ground truth");
    md += "\n## with GPS (scored against the GPS fixes)\n\n";
    md += &ev.report.to_markdown();
    let mut files = write_report(&a.out, &v, &md)?;
    if !a.no_plots {
        files.extend(landfix_eval::plots::write_plots(
            &ev, &reference, &samples, "extended", &a.out,
        )?);
    }
    let mut runs: Vec<(String, &[Solution])> = ev
        .runs
        .iter()
        .map(|r| (r.name.clone(), r.solutions.as_slice()))
        .collect();
    runs.extend(export_runs.iter().map(|(n, s)| (n.clone(), s.as_slice())));
    export(
        &a.export,
        "husky",
        &runs,
        &ds.reference,
        Some(ds.t0_native_s),
    )?;
    print!("{md}");
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(v)
}

/// Variance of the IMU's gravity-compensated forward acceleration against the odometer speed's
/// derivative (the speed-noise procedure with the odometer as the reference; only its
/// acceleration term is meaningful then).
/// Returns (variance (m/s²)², mean of the gravity-compensated forward acceleration m/s²).
fn husky_accel_variance(ds: &landfix_datasets::Dataset) -> Result<(f64, f64)> {
    use landfix_core::SensorData;
    let mut s = ds.samples.clone();
    s.sort_by(|x, y| x.t_meas_s.total_cmp(&y.t_meas_s));
    let odo: Vec<(f64, f64)> = s
        .iter()
        .filter_map(|q| {
            if let SensorData::Odometer(o) = q.data {
                Some((q.t_meas_s, o.speed_mps))
            } else {
                None
            }
        })
        .collect();
    let acc: Vec<(f64, f64)> = s
        .iter()
        .filter_map(|q| {
            if let SensorData::Imu(i) = q.data {
                Some((
                    q.t_meas_s,
                    i.accel_fwd_mps2
                        - landfix_core::geodesy::GRAVITY_MPS2 * i.pitch_rad.unwrap_or(0.0).sin(),
                ))
            } else {
                None
            }
        })
        .collect();
    let r = landfix_datasets::calib::speed_noise::estimate(&odo, &acc, &odo, &Default::default())?;
    let iv = r
        .intervals
        .iter()
        .flatten()
        .max_by_key(|c| c.n)
        .context("husky speed noise")?;
    let mean = acc.iter().map(|p| p.1).sum::<f64>() / acc.len().max(1) as f64;
    Ok((iv.cov[1][1], mean))
}

/// Tight-filter estimates as core solutions (for the common evaluation and exports).
fn tight_solutions(est: &[tight::TightEstimate]) -> Vec<Solution> {
    est.iter()
        .map(|e| {
            let (lat, lon, h) = landfix_core::geodesy::ecef_to_geodetic(e.ecef_m);
            Solution {
                t_s: e.t_s,
                lat_deg: lat,
                lon_deg: lon,
                height_m: h,
                speed_mps: if e.speed_mps.is_finite() {
                    e.speed_mps
                } else {
                    0.0
                },
                yaw_rad: if e.yaw_rad.is_finite() {
                    e.yaw_rad
                } else {
                    0.0
                },
                heading_deg: tight::heading_deg(e).max(0.0),
                yaw_rate_radps: if e.yaw_rate_radps.is_finite() {
                    e.yaw_rate_radps
                } else {
                    0.0
                },
                sigma_east_m: e.sigma_enu_m[0],
                sigma_north_m: e.sigma_enu_m[1],
                sigma_up_m: e.sigma_enu_m[2],
                sigma_yaw_rad: if e.sigma_yaw_rad.is_finite() {
                    e.sigma_yaw_rad
                } else {
                    std::f64::consts::PI
                },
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

fn run_smartloc(a: &EvalDatasetArgs, cfg: &Config) -> Result<Value> {
    let spp_cfg = spp::SppConfig::default();
    let (ds, raw) = smartloc::load(&a.dir, &spp_cfg)?;
    let reference = to_eval_reference(&ds.reference, 1.5)?;
    let (t0, t1) = ds.time_span_s();
    let (len, every) = parse_every(a.outage_every.as_deref().unwrap_or("30:60"))?;
    let generated = landfix_eval::generate_outages(t0, t1, len, every)?;
    let user = windows(&a.outages, "", t0)?;
    let outage_sets: Vec<(&str, Vec<OutageWindow>)> = vec![("", user), ("_outages", generated)];
    // The SPP-track heading samples are the only heading source (no Doppler course).
    let mut cfg = cfg.clone();
    cfg.heading.use_absolute_heading = true;
    let opts = RunAllOptions {
        config: cfg.clone(),
        ..Default::default()
    };
    let mut metrics = Vec::new();
    let mut extra: Vec<(String, Value)> = Vec::new();
    let mut first_eval = None;
    let mut export_runs: Vec<(String, Vec<Solution>)> = Vec::new();
    let mut md3 = String::from(
        "| run | 3D RMSE m (libRSF metric) | horizontal RMSE m | horizontal p95 m | 3D p95 m | mean up error m |\n|---|---|---|---|---|---|\n",
    );
    for (suffix, wins) in &outage_sets {
        // The heading samples are GNSS-derived: they go with the fixes.
        let samples: Vec<_> = landfix_eval::inject_outages(&ds.samples, wins)
            .into_iter()
            .filter(|s| {
                !(matches!(s.data, landfix_core::SensorData::Heading(_))
                    && wins.iter().any(|w| w.contains(s.t_meas_s)))
            })
            .collect();
        let ev = run_all_full(&samples, &reference, wins, ds.notes.clone(), &opts)?;
        for r in &ev.runs {
            let mut m = landfix_eval::evaluate(
                &r.name,
                &r.solutions,
                &reference,
                &samples,
                wins,
                Some(r.cpu_s),
                &opts.eval,
            );
            m.name = format!("{}{suffix}", r.name);
            let st = nearest_error_stats(
                &live_at_reference(&r.solutions, &ds.reference),
                &ds.reference,
            );
            extra.push((m.name.clone(), serde_json::to_value(st)?));
            md3 += &row(&m.name, st);
            metrics.push(m);
        }
        // SPP only: the fixes themselves (every epoch, outage epochs have none).
        let fixes: Vec<(f64, [f64; 3])> = raw
            .spp_fixes(&spp_cfg)
            .into_iter()
            .filter(|(t, _)| !wins.iter().any(|w| w.contains(*t)))
            .map(|(t, f)| (t, f.ecef_m))
            .collect();
        let st = nearest_error_stats(&fixes, &ds.reference);
        let name = format!("spp_only{suffix}");
        md3 += &row(&name, st);
        extra.push((name, serde_json::to_value(st)?));
        // SPP with the NLOS-aware asymmetric re-weighting (single epoch, no dynamics).
        let asym = spp::SppConfig {
            asymmetric: Some(spp::AsymmetricHuber {
                k_pos: 0.05,
                k_neg: 2.0,
                iterations: 10,
            }),
            ..spp_cfg
        };
        let fixes: Vec<(f64, [f64; 3])> = raw
            .spp_fixes(&asym)
            .into_iter()
            .filter(|(t, _)| !wins.iter().any(|w| w.contains(*t)))
            .map(|(t, f)| (t, f.ecef_m))
            .collect();
        let st = nearest_error_stats(&fixes, &ds.reference);
        let name = format!("spp_asymmetric{suffix}");
        md3 += &row(&name, st);
        extra.push((name, serde_json::to_value(st)?));
        // Tightly coupled: pseudoranges removed inside the outage windows.
        let epochs: Vec<smartloc::Epoch> = raw
            .epochs
            .iter()
            .map(|e| smartloc::Epoch {
                t_s: e.t_s,
                obs: if wins.iter().any(|w| w.contains(e.t_s)) {
                    Vec::new()
                } else {
                    e.obs.clone()
                },
            })
            .collect();
        let est = tight::run(&raw.odom, &epochs, &tight::TightConfig::default());
        let sols = tight_solutions(&est);
        let name = format!("tight{suffix}");
        let mut m =
            landfix_eval::evaluate(&name, &sols, &reference, &samples, wins, None, &opts.eval);
        m.name = name.clone();
        let st = nearest_error_stats(
            &est.iter().map(|e| (e.t_s, e.ecef_m)).collect::<Vec<_>>(),
            &ds.reference,
        );
        md3 += &row(&name, st);
        extra.push((name.clone(), serde_json::to_value(st)?));
        metrics.push(m);
        if suffix.is_empty() {
            let mut ev = ev;
            export_runs.extend(
                ev.runs
                    .iter()
                    .map(|r| (r.name.clone(), r.solutions.clone())),
            );
            // The tight run joins the evaluation's runs only for plotting (OUT/tight/).
            ev.runs.push(landfix_eval::RunSeries {
                name: name.clone(),
                solutions: sols.clone(),
                cpu_s: 0.0,
            });
            export_runs.push((name, sols));
            first_eval = Some((ev, samples));
        }
    }
    let report = landfix_eval::Report::new(metrics, ds.notes.clone());
    let mut v: Value = serde_json::from_str(&report.to_json())?;
    for (name, st) in &extra {
        let exists = v["runs"]
            .as_array()
            .is_some_and(|r| r.iter().any(|x| x["name"] == json!(name)));
        if !exists && let Some(runs) = v.get_mut("runs").and_then(Value::as_array_mut) {
            runs.push(json!({ "name": name }));
        }
        for k in [
            "rmse_3d_m",
            "rmse_h_m",
            "p95_h_m",
            "p95_3d_m",
            "mean_up_m",
            "n",
        ] {
            set_run_key(
                &mut v,
                name,
                if k == "n" { "librsf_epochs" } else { k },
                st.get(k).cloned().unwrap_or(Value::Null),
            );
        }
    }
    v["rmse_3d_metric"] = json!(
        "libRSF: per live estimate, ECEF distance to the nearest-in-time GT sample, height included, no alignment"
    );
    let mut md = String::from("# eval-dataset smartloc\n\n");
    md += &md3;
    md += "\n";
    md += &report.to_markdown();
    let mut files = write_report(&a.out, &v, &md)?;
    if let Some((ev, samples)) = &first_eval
        && !a.no_plots
    {
        files.extend(landfix_eval::plots::write_plots(
            ev, &reference, samples, "extended", &a.out,
        )?);
        let tight_dir = a.out.join("tight");
        std::fs::create_dir_all(&tight_dir)?;
        files.extend(landfix_eval::plots::write_plots(
            ev, &reference, samples, "tight", &tight_dir,
        )?);
    }
    let runs: Vec<(String, &[Solution])> = export_runs
        .iter()
        .map(|(n, s)| (n.clone(), s.as_slice()))
        .collect();
    export(&a.export, "smartloc", &runs, &ds.reference, None)?;
    print!("{md}");
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(v)
}

fn row(name: &str, st: Option<landfix_datasets::NearestErrorStats>) -> String {
    match st {
        Some(s) => format!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:+.1} |\n",
            s.rmse_3d_m, s.rmse_h_m, s.p95_h_m, s.p95_3d_m, s.mean_up_m
        ),
        None => format!("| {name} | - | - | - | - | - |\n"),
    }
}

#[cfg(test)]
mod tests {
    //! End-to-end runs on the shared recordings (each well under a second in release).
    use super::*;

    fn args(kind: DatasetKind, dir: &str, name: &str) -> EvalDatasetArgs {
        EvalDatasetArgs {
            dataset: kind,
            dir: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
                .join(dir),
            outages: None,
            outage_every: None,
            out: std::env::temp_dir().join(format!(
                "landfix-eval-dataset-test-{name}-{}",
                std::process::id()
            )),
            export: None,
            config: None,
            no_plots: true,
            uncalibrated: false,
        }
    }

    fn run_named<'a>(v: &'a Value, name: &str) -> &'a Value {
        v["runs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["name"] == json!(name))
            .unwrap_or_else(|| panic!("no run {name}"))
    }

    #[test]
    fn husky_odometry_imu_end_point_matches_robot_localization() {
        let a = args(DatasetKind::Husky, "rl-husky-test1", "husky");
        let v = run_husky(&a, &Config::default()).expect("husky data in ../shared/data");
        let r = run_named(&v, "extended_odom_imu");
        let fin: Vec<f64> = r["final_position_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let e = (fin[0] - husky::RL_EXPECTED_FINAL_XY_M[0])
            .hypot(fin[1] - husky::RL_EXPECTED_FINAL_XY_M[1]);
        // Issue target: within robot_localization's 1.0452 m. Measured: (−39.63, −77.18), 0.46 m.
        assert!(
            e < husky::RL_EXPECTED_TOLERANCE_M,
            "extended end {fin:?}, {e:.2} m off"
        );
        // With GPS the fused track stays on the SBAS fixes (measured 0.25 m RMS).
        assert!(
            run_named(&v, "extended")["horizontal_rmse_m"]
                .as_f64()
                .unwrap()
                < 1.0
        );
        let _ = std::fs::remove_dir_all(&a.out);
    }

    #[test]
    fn comma2k19_outage_median_within_one_percent() {
        let a = args(DatasetKind::Comma2k19, "comma2k19-rav4-seg40", "comma");
        let v = run_comma(&a, &Config::default()).expect("comma2k19 data in ../shared/data");
        // Issue target: median end error ≤ 1 % of distance over the 30 s windows at 20/25/30 s,
        // scored with the estimated constant reference offset applied (the alignment
        // caveat). Measured (extended, calibrated, core ff943f6): 0.73 % with the +0.12 s offset,
        // 1.09 % as stamped (reported, not asserted); paper mode 1.85 % (no online gyro bias).
        let m = &v["median_by_run"]["extended"];
        assert!(
            m["median_end_error_pct_ref_offset"].as_f64().unwrap() <= 1.0,
            "{m}"
        );
        assert!(m["median_end_error_pct"].as_f64().unwrap() <= 1.5, "{m}");
        let off = v["reference_time_offset_s"].as_f64().unwrap();
        assert!((0.05..0.2).contains(&off), "offset {off}");
        let _ = std::fs::remove_dir_all(&a.out);
    }

    #[test]
    fn smartloc_report_has_librsf_rmse_for_every_run_kind() {
        let a = args(
            DatasetKind::Smartloc,
            "smartloc-berlin-potsdamer",
            "smartloc",
        );
        let v = run_smartloc(&a, &Config::default()).expect("smartLoc data in ../shared/data");
        for name in [
            "spp_only",
            "extended",
            "tight",
            "spp_only_outages",
            "extended_outages",
            "tight_outages",
        ] {
            assert!(
                run_named(&v, name)["rmse_3d_m"].as_f64().is_some(),
                "{name}"
            );
        }
        // Issue target ≤ 25 m 3D (stretch 19 m): measured tight 13.1 m, with outages 13.4 m.
        assert!(run_named(&v, "tight")["rmse_3d_m"].as_f64().unwrap() <= 19.0);
        assert!(
            run_named(&v, "tight_outages")["rmse_3d_m"]
                .as_f64()
                .unwrap()
                <= 25.0
        );
        let _ = std::fs::remove_dir_all(&a.out);
    }
}
