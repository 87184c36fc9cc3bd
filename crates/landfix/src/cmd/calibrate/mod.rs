//! `landfix calibrate fog-drift|odometer|speed-noise`: the paper's calibration procedures
//! (`landfix_datasets::calib`), printing TOML snippets for the config.
//!
//! Inputs: a sample log (JSON Lines, the `replay` format) and, for `odometer` / `speed-noise`, a
//! reference CSV (`t_s,...,speed_mps`, the `landfix sim` truth format) — or `--comma2k19 DIR` to
//! calibrate directly on that recording against `global_pose`.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use landfix_core::SensorData;
use landfix_datasets::calib::{Series, fog_drift, odometer, speed_noise};
use landfix_datasets::comma2k19;
use std::path::PathBuf;

mod check;
use check::read_samples;

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum CalibrateCmd {
    /// Static FOG recording → drift per segment and mean (paper Table 1).
    FogDrift(FogArgs),
    /// Odometer scale (accelerating / decelerating) against a reference speed (paper §3.4).
    Odometer(OdoArgs),
    /// Speed/acceleration measurement covariance per speed interval (paper eq. 7).
    SpeedNoise(NoiseArgs),
}

/// `fog-drift` arguments.
#[derive(Debug, Args)]
pub struct FogArgs {
    /// Sample log (JSON Lines) with `fog` samples of a static recording.
    pub samples: PathBuf,
    /// A time gap longer than this starts a new segment, s.
    #[arg(long, default_value_t = 5.0, value_parser = super::flags::seconds_positive)]
    pub gap_s: f64,
    /// Split into segments of this length, s.
    #[arg(long, value_parser = super::flags::seconds_positive)]
    pub segment_s: Option<f64>,
}

/// Common inputs of `odometer` and `speed-noise`.
#[derive(Debug, Args)]
pub struct SpeedInputs {
    /// Sample log (JSON Lines) with odometer (and IMU) samples.
    #[arg(long, required_unless_present = "comma2k19")]
    pub samples: Option<PathBuf>,
    /// Reference CSV with `t_s` and `speed_mps` columns.
    #[arg(long, required_unless_present = "comma2k19")]
    pub reference: Option<PathBuf>,
    /// Use the comma2k19 segment in this folder instead (reference = global_pose velocity).
    #[arg(long)]
    pub comma2k19: Option<PathBuf>,
    /// Reference time lag behind the odometer, s (comma2k19: default = the estimated global_pose
    /// offset against the u-blox epochs).
    #[arg(long, value_parser = super::flags::seconds_offset)]
    pub reference_lag_s: Option<f64>,
}

/// `odometer` arguments.
#[derive(Debug, Args)]
pub struct OdoArgs {
    #[command(flatten)]
    pub inputs: SpeedInputs,
    /// Straight-segment threshold on |yaw rate|, rad/s.
    #[arg(long, default_value_t = 0.02, value_parser = super::flags::yaw_rate_radps)]
    pub straight_max_yaw_rate_radps: f64,
    /// |a| above this counts as accelerating/decelerating, m/s².
    #[arg(long, default_value_t = 0.1, value_parser = super::flags::accel_mps2)]
    pub accel_threshold_mps2: f64,
}

/// `speed-noise` arguments.
#[derive(Debug, Args)]
pub struct NoiseArgs {
    #[command(flatten)]
    pub inputs: SpeedInputs,
    /// Odometer coefficient applied before comparing (from `calibrate odometer`).
    #[arg(long, default_value_t = 1.0, value_parser = super::flags::odometer_scale)]
    pub odometer_scale: f64,
}

/// The reference's speed column, read by the same reader as `eval --reference` (so `sim`'s
/// `truth.csv`, with its `zone` column and `#` comments, is accepted).
fn reference_speed(p: &std::path::Path) -> Result<Series> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    let r = landfix_eval::Reference::from_csv_str(&text)
        .with_context(|| format!("in {}", p.display()))?;
    let s: Series = r
        .points()
        .iter()
        .filter_map(|q| q.speed_mps.map(|v| (q.t_s, v)))
        .collect();
    if s.is_empty() {
        bail!("{}: no speed_mps values", p.display());
    }
    Ok(s)
}

/// (odometer, imu forward accel, yaw rate, reference speed, default lag).
fn inputs(i: &SpeedInputs) -> Result<(Series, Series, Series, Series, f64)> {
    if let Some(dir) = &i.comma2k19 {
        let raw = comma2k19::Comma2k19Raw::read(dir)?;
        let ds = comma2k19::from_raw(&raw);
        let (odo, reference, yaw) = comma2k19::odometer_calibration_series(&raw);
        let (lag, _) = landfix_eval::estimate_time_offset(
            &comma2k19::fixes_ecef(&raw),
            &ds.reference,
            0.5,
            0.005,
        )
        .unwrap_or((0.0, 0.0));
        let t0 = raw.t0_boot_s();
        // Phone accelerometer forward axis; its mean (−0.57 m/s², mounting pitch) is removed.
        let acc: Series = raw.imu.iter().map(|&(t, a, _)| (t - t0, a[0])).collect();
        let mean = acc.iter().map(|p| p.1).sum::<f64>() / acc.len().max(1) as f64;
        let acc = acc.into_iter().map(|(t, a)| (t, a - mean)).collect();
        return Ok((odo, acc, yaw, reference, lag));
    }
    let (Some(sp), Some(rp)) = (&i.samples, &i.reference) else {
        bail!("--samples and --reference are required")
    };
    let s = read_samples(sp)?;
    let mut odo = Vec::new();
    let mut acc = Vec::new();
    let mut yaw = Vec::new();
    for q in &s {
        match q.data {
            SensorData::Odometer(o) => odo.push((q.t_meas_s, o.speed_mps)),
            SensorData::Imu(m) => {
                let g = m
                    .pitch_rad
                    .map(|p| landfix_core::geodesy::GRAVITY_MPS2 * p.sin())
                    .unwrap_or(0.0);
                acc.push((q.t_meas_s, m.accel_fwd_mps2 - g));
                yaw.push((q.t_meas_s, m.gyro_up_radps));
            }
            _ => {}
        }
    }
    Ok((odo, acc, yaw, reference_speed(rp)?, 0.0))
}

/// Entry point: print the snippet.
pub fn run(c: CalibrateCmd) -> Result<()> {
    print!("{}", snippet(c)?);
    Ok(())
}

/// The TOML snippet of one calibration, validated as `config check` would ([`check::validated`]).
pub fn snippet(c: CalibrateCmd) -> Result<String> {
    check::validated(raw_snippet(c)?)
}

fn raw_snippet(c: CalibrateCmd) -> Result<String> {
    Ok(match c {
        CalibrateCmd::FogDrift(a) => {
            let s = read_samples(&a.samples)?;
            let fog: Vec<(f64, f64)> = s
                .iter()
                .filter_map(|q| {
                    if let SensorData::Fog(f) = q.data {
                        Some((q.t_meas_s, f.angle_rad))
                    } else {
                        None
                    }
                })
                .collect();
            fog_drift::estimate(&fog, a.gap_s, a.segment_s)?.to_toml()
        }
        CalibrateCmd::Odometer(a) => {
            let (odo, _, yaw, reference, lag) = inputs(&a.inputs)?;
            let cfg = odometer::OdometerCalibConfig {
                reference_lag_s: a.inputs.reference_lag_s.unwrap_or(lag),
                straight_max_yaw_rate_radps: a.straight_max_yaw_rate_radps,
                accel_threshold_mps2: a.accel_threshold_mps2,
                ..Default::default()
            };
            let yaw = (!yaw.is_empty()).then_some(&yaw);
            odometer::calibrate(&odo, &reference, yaw, &cfg)?.to_toml()
        }
        CalibrateCmd::SpeedNoise(a) => {
            let (odo, acc, _, reference, lag) = inputs(&a.inputs)?;
            let lag = a.inputs.reference_lag_s.unwrap_or(lag);
            // Apply the lag by shifting the reference onto the odometer's time axis.
            let reference: Series = reference.into_iter().map(|(t, v)| (t - lag, v)).collect();
            let cfg = speed_noise::SpeedNoiseConfig {
                odometer_scale: a.odometer_scale,
                ..Default::default()
            };
            speed_noise::estimate(&odo, &acc, &reference, &cfg)?.to_toml()
        }
    })
}

#[cfg(test)]
mod tests;
