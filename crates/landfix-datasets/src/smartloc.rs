//! smartLoc, Berlin Potsdamer Platz (TU Chemnitz, via libRSF): odometry + raw pseudoranges.
//!
//! Data license: CC BY-SA 4.0 (the files stay in `shared/data`; nothing derived is stored here).
//!
//! ## Time base
//! One axis for everything: **seconds from the start of the sequence** (not GPS time). Odometry,
//! pseudorange epochs and GT share it. There is no latency information, so every sample's
//! arrival time equals its measurement time; `t0_native_s = 0`.
//!
//! ## Frames and conversion
//! - `odom3`: `vx` is the forward speed (m/s, quantised to 1/360 m/s: CAN) → [`SensorData::Odometer`];
//!   `wz` is the yaw rate about body up (counter-clockwise positive, checked against the GT heading
//!   by the data's curator) → [`ImuSample::gyro_up_radps`]. It has a bias and scale error (its
//!   integral turns −173.7° where the GT turns −190.3°); the filters have to learn them.
//! - There is no accelerometer. The core's speed KF expects `accel_fwd_mps2`; we give it the
//!   **causal** backward difference of consecutive odometer speeds (what a live system could
//!   compute), which carries no new information but keeps the speed KF's acceleration state honest
//!   instead of pinning it to zero. Pitch/roll are unknown and left `None`.
//! - `pseudorange3`: pseudorange (satellite clock and atmosphere removed by the provider), its
//!   variance, the satellite ECEF position, system (1 GPS, 4 GLONASS), elevation, C/N0. There are
//!   no receiver fixes: [`landfix_gnss::spp`] computes one per epoch, which becomes a
//!   [`SensorData::Gnss`] sample with PDOP and σ east/north/up.
//! - GT `point3`: ECEF position → the [`Reference`].

use crate::table::parse_record;
use crate::{Dataset, DatasetError, sort_by_arrival};
use landfix_core::{FixQuality, GnssFix, ImuSample, OdometerSpeed, Sample, SensorData};
use landfix_eval::{EcefPoint, Reference};
pub use landfix_gnss::observations::{Epoch, Odom};
use landfix_gnss::spp::{self, Constellation, Pseudorange, SppConfig, SppFix};
use std::path::Path;

/// Suffix of a smartLoc sequence's input file (`NAME_Input.txt`, e.g. `Berlin_Potsdamer_Platz_Input.txt`
/// or the RTKLIB-processed `Berlin_Potsdamer_Platz_RTK_Input.txt`).
pub const INPUT_SUFFIX: &str = "_Input.txt";
/// Suffix of its ground truth (`NAME_GT.txt`).
pub const GT_SUFFIX: &str = "_GT.txt";

/// The (input, GT) pair of one sequence: `path` is an input file, or a folder holding exactly one
/// `*_Input.txt` with its `*_GT.txt`.
pub fn sequence_files(
    path: &Path,
) -> Result<(std::path::PathBuf, std::path::PathBuf), DatasetError> {
    let input = if path.is_dir() {
        let rd = std::fs::read_dir(path).map_err(|e| DatasetError::io(path, e))?;
        let mut inputs: Vec<_> = rd
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.ends_with(INPUT_SUFFIX))
            })
            .collect();
        inputs.sort();
        match inputs.len() {
            1 => inputs.remove(0),
            0 => {
                return Err(DatasetError::Format(format!(
                    "{}: no smartLoc sequence (*{INPUT_SUFFIX}) in this folder",
                    path.display()
                )));
            }
            _ => {
                let names: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
                return Err(DatasetError::Format(format!(
                    "{}: several smartLoc sequences, name one input file instead: {}",
                    path.display(),
                    names.join(", ")
                )));
            }
        }
    } else {
        path.to_path_buf()
    };
    let name = input.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let Some(stem) = name.strip_suffix(INPUT_SUFFIX) else {
        return Err(DatasetError::Format(format!(
            "{}: a smartLoc input file is named NAME{INPUT_SUFFIX}",
            input.display()
        )));
    };
    let gt = input.with_file_name(format!("{stem}{GT_SUFFIX}"));
    if !gt.exists() {
        return Err(DatasetError::Format(format!(
            "{}: its ground truth {} is missing",
            input.display(),
            gt.display()
        )));
    }
    Ok((input, gt))
}

/// The parsed recording.
#[derive(Debug, Clone, Default)]
pub struct SmartLocRaw {
    /// Odometry, time order.
    pub odom: Vec<Odom>,
    /// Pseudorange epochs, time order.
    pub epochs: Vec<Epoch>,
    /// Ground truth: (t_s, ECEF m).
    pub gt: Vec<(f64, [f64; 3])>,
}

impl SmartLocRaw {
    /// Parse the input and GT texts.
    pub fn parse(input: &str, gt: &str) -> Result<Self, DatasetError> {
        let mut raw = SmartLocRaw::default();
        for (ln, line) in input.lines().enumerate() {
            let Some(rec) = parse_record(line) else {
                continue;
            };
            let (tag, v) =
                rec.map_err(|e| DatasetError::Format(format!("input line {}: {e}", ln + 1)))?;
            check_time("input", ln, &v)?;
            let short = |n: usize| {
                DatasetError::Format(format!(
                    "input line {}: {tag} needs {n} numbers, has {}",
                    ln + 1,
                    v.len()
                ))
            };
            match tag {
                "odom3" => {
                    if v.len() < 13 {
                        return Err(short(13));
                    }
                    raw.odom.push(Odom {
                        t_s: v[0],
                        speed_mps: v[1],
                        yaw_rate_radps: v[6],
                        var_speed: v[7],
                        var_yaw_rate: v[12],
                    });
                }
                // The RTKLIB variant's readme calls the line type `range3`; its files say
                // `pseudorange3`. Both are read.
                "pseudorange3" | "range3" => {
                    if v.len() < 10 {
                        return Err(short(10));
                    }
                    let Some(system) = Constellation::from_librsf_code(v[7] as i64) else {
                        return Err(DatasetError::Format(format!(
                            "input line {}: unknown system {}",
                            ln + 1,
                            v[7]
                        )));
                    };
                    let t = v[0];
                    let obs = Pseudorange {
                        pr_m: v[1],
                        var_m2: Some(v[2]),
                        sat_ecef_m: [v[3], v[4], v[5]],
                        sat_id: v[6] as u32,
                        system,
                        elevation_deg: Some(v[8]),
                        cn0_dbhz: Some(v[9]),
                    };
                    match raw.epochs.last_mut() {
                        Some(e) if e.t_s == t => e.obs.push(obs),
                        _ => raw.epochs.push(Epoch {
                            t_s: t,
                            obs: vec![obs],
                        }),
                    }
                }
                // Unknown record types are skipped: the libRSF format has more (e.g. IMU) that this
                // sequence does not use.
                _ => {}
            }
        }
        for (ln, line) in gt.lines().enumerate() {
            let Some(rec) = parse_record(line) else {
                continue;
            };
            let (tag, v) =
                rec.map_err(|e| DatasetError::Format(format!("GT line {}: {e}", ln + 1)))?;
            check_time("GT", ln, &v)?;
            if tag == "point3" {
                if v.len() < 4 {
                    return Err(DatasetError::Format(format!(
                        "GT line {}: point3 needs 4 numbers",
                        ln + 1
                    )));
                }
                raw.gt.push((v[0], [v[1], v[2], v[3]]));
            }
        }
        raw.odom.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        raw.epochs.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        raw.gt.sort_by(|a, b| a.0.total_cmp(&b.0));
        if raw.odom.is_empty() || raw.epochs.is_empty() || raw.gt.is_empty() {
            return Err(DatasetError::Insufficient(
                "smartLoc: odometry, pseudoranges or GT missing".into(),
            ));
        }
        Ok(raw)
    }

    /// Read one sequence ([`sequence_files`]: an input file, or a folder with one sequence).
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let (input, gt) = sequence_files(path)?;
        let rd = |p: &Path| std::fs::read_to_string(p).map_err(|e| DatasetError::io(p, e));
        Self::parse(&rd(&input)?, &rd(&gt)?)
    }

    /// The GT as a reference track.
    pub fn reference(&self) -> Reference {
        Reference::from_ecef_track(
            "smartLoc GT point3 (ECEF; provenance and accuracy undocumented)",
            self.gt.iter().map(|&(t, p)| EcefPoint::new(t, p)).collect(),
        )
    }

    /// Single-point fixes for every epoch that solves, seeded by the previous fix.
    pub fn spp_fixes(&self, cfg: &SppConfig) -> Vec<(f64, SppFix)> {
        let mut prior = None;
        let mut out = Vec::with_capacity(self.epochs.len());
        for e in &self.epochs {
            if let Ok(f) = spp::solve(&e.obs, cfg, prior) {
                prior = Some(f.ecef_m);
                out.push((e.t_s, f));
            }
        }
        out
    }
}

/// An SPP fix as an engine GNSS sample.
pub fn fix_to_sample(t_s: f64, f: &SppFix) -> Sample {
    let mut g = GnssFix::position(f.lat_deg, f.lon_deg, f.height_m);
    g.quality = FixQuality::Single;
    g.num_sats = f.used.min(255) as u8;
    g.pdop = f.pdop.is_finite().then_some(f.pdop);
    g.sigma_e_m = Some(f.sigma_enu_m[0]);
    g.sigma_n_m = Some(f.sigma_enu_m[1]);
    g.sigma_u_m = Some(f.sigma_enu_m[2]);
    Sample::at(t_s, SensorData::Gnss(g))
}

/// Engine samples from odometry alone (speed, yaw rate, causal speed difference as accel).
pub fn odometry_samples(raw: &SmartLocRaw) -> Vec<Sample> {
    let mut out = Vec::with_capacity(2 * raw.odom.len());
    let mut prev: Option<Odom> = None;
    for o in &raw.odom {
        out.push(Sample::at(
            o.t_s,
            SensorData::Odometer(OdometerSpeed {
                speed_mps: o.speed_mps,
            }),
        ));
        let accel = match prev {
            Some(p) if o.t_s > p.t_s => (o.speed_mps - p.speed_mps) / (o.t_s - p.t_s),
            _ => 0.0,
        };
        out.push(Sample::at(
            o.t_s,
            SensorData::Imu(ImuSample {
                accel_fwd_mps2: accel,
                accel_left_mps2: 0.0,
                accel_up_mps2: landfix_core::geodesy::GRAVITY_MPS2,
                gyro_fwd_radps: 0.0,
                gyro_left_radps: 0.0,
                gyro_up_radps: o.yaw_rate_radps,
                pitch_rad: None,
                roll_rad: None,
            }),
        ));
        prev = Some(*o);
    }
    out
}

/// Live heading samples from the SPP track: every `step_s`, the rotation that best fits the
/// odometry-integrated track of the last `window_s` onto the SPP fixes of that window (robust
/// 2-D Procrustes, [`landfix_gnss::tight::fit_track`]), turned into the current ENU yaw. This is a
/// course-over-ground substitute for a receiver without Doppler (smartLoc has none): the engine's
/// heading filter is otherwise never initialised from these fixes. Only past data is used.
///
/// σ: the least-squares standard error of the rotation, `rms / √Σ|dᵢ − d̄|²`, which assumes
/// independent fixes; consecutive SPP errors are not (5 Hz fixes, multipath lasting seconds). So
/// its variance is multiplied by the long-run variance factor of the fit's own residual vectors in
/// the window, `1 + 2·Σₖ (1 − k/(L+1))·ρₖ` (Newey–West / Bartlett weights, L = n/4 lags; measured
/// from the fixes, no reference), and σ is floored at 1°.
pub fn spp_track_headings(
    raw: &SmartLocRaw,
    fixes: &[(f64, SppFix)],
    window_s: f64,
    step_s: f64,
    min_distance_m: f64,
) -> Vec<Sample> {
    use landfix_core::geodesy::Datum;
    use landfix_core::{HeadingSample, SensorData};
    let mut out = Vec::new();
    let Some((_, f0)) = fixes.first() else {
        return out;
    };
    let d = Datum::new(f0.lat_deg, f0.lon_deg, f0.height_m);
    let enu: Vec<(f64, [f64; 2])> = fixes
        .iter()
        .map(|(t, f)| {
            let p = d.ecef_to_enu(f.ecef_m);
            (*t, [p[0], p[1]])
        })
        .collect();
    let mut t_next = fixes[0].0 + window_s;
    for (k, &(t, _)) in enu.iter().enumerate() {
        if t < t_next {
            continue;
        }
        t_next = t + step_s;
        let lo = enu.partition_point(|e| e.0 < t - window_s);
        let win = &enu[lo..=k];
        let times: Vec<f64> = win.iter().map(|e| e.0).collect();
        let dr = landfix_gnss::tight::dead_reckon(&raw.odom, &times);
        let dist: f64 = dr
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        if dist < min_distance_m {
            continue;
        }
        let pts: Vec<[f64; 2]> = win.iter().map(|e| e.1).collect();
        let Some((th, p0, rms)) = landfix_gnss::tight::fit_track(&dr, &pts, 15.0, 10) else {
            continue;
        };
        let lrv = long_run_variance_factor(&dr, &pts, th, p0);
        // DR yaw at the window end (relative to its start) + fitted rotation = ENU yaw now.
        let mut psi = 0.0;
        let lo_o = raw.odom.partition_point(|o| o.t_s < times[0]);
        let hi_o = raw.odom.partition_point(|o| o.t_s < t);
        for j in lo_o..hi_o {
            let t_a = raw.odom[j].t_s.max(times[0]);
            let t_b = raw.odom.get(j + 1).map(|o| o.t_s).unwrap_or(t).min(t);
            psi += raw.odom[j].yaw_rate_radps * (t_b - t_a).max(0.0);
        }
        let (mx, my) = (
            dr.iter().map(|p| p[0]).sum::<f64>() / dr.len() as f64,
            dr.iter().map(|p| p[1]).sum::<f64>() / dr.len() as f64,
        );
        let spread: f64 = dr
            .iter()
            .map(|p| (p[0] - mx).powi(2) + (p[1] - my).powi(2))
            .sum();
        let inflation = lrv.sqrt();
        let sigma = (rms / spread.max(1e-6).sqrt() * inflation).max(1f64.to_radians());
        out.push(Sample::at(
            t,
            SensorData::Heading(HeadingSample {
                yaw_rad: landfix_core::geodesy::wrap_pi(th + psi),
                sigma_rad: Some(sigma),
            }),
        ));
    }
    out
}

/// A record's time stamp (its first number, s from the start of the sequence) must be finite
/// and within 0 … 10⁶ s (11.6 days): a sequence is minutes long, and an absurd stamp would
/// otherwise reach the outage generator and the output grid.
fn check_time(file: &str, ln: usize, v: &[f64]) -> Result<(), DatasetError> {
    match v.first() {
        Some(t) if !(t.is_finite() && (0.0..=1e6).contains(t)) => Err(DatasetError::Format(
            format!("{file} line {}: time {t} s is not within 0 … 1e6 s", ln + 1),
        )),
        _ => Ok(()),
    }
}

/// Newey–West long-run variance factor of the residual vectors `fixᵢ − (p0 + R(θ)·drᵢ)`:
/// `1 + 2·Σₖ₌₁..L (1 − k/(L+1))·ρₖ` with L = n/4, at least 1.
fn long_run_variance_factor(dr: &[[f64; 2]], fix: &[[f64; 2]], th: f64, p0: [f64; 2]) -> f64 {
    let (s, c) = th.sin_cos();
    let e: Vec<[f64; 2]> = dr
        .iter()
        .zip(fix)
        .map(|(d, f)| {
            [
                f[0] - (p0[0] + c * d[0] - s * d[1]),
                f[1] - (p0[1] + s * d[0] + c * d[1]),
            ]
        })
        .collect();
    let den: f64 = e.iter().map(|v| v[0] * v[0] + v[1] * v[1]).sum();
    if den <= 0.0 {
        return 1.0;
    }
    let lags = e.len() / 4;
    let mut f = 1.0;
    for k in 1..=lags {
        let rho_k: f64 = e[k..]
            .iter()
            .zip(&e)
            .map(|(a, b)| a[0] * b[0] + a[1] * b[1])
            .sum::<f64>()
            / den;
        f += 2.0 * (1.0 - k as f64 / (lags + 1) as f64) * rho_k;
    }
    f.max(1.0)
}

/// Convert: odometry samples + SPP GNSS samples, and the GT reference.
pub fn load(dir: &Path, spp_cfg: &SppConfig) -> Result<(Dataset, SmartLocRaw), DatasetError> {
    let raw = SmartLocRaw::read(dir)?;
    let ds = dataset_from_raw(&raw, spp_cfg);
    Ok((ds, raw))
}

/// Window of the SPP-track heading samples ([`spp_track_headings`]), s.
pub const HEADING_WINDOW_S: f64 = 20.0;
/// Distance the odometry must cover in a heading window, m.
pub const HEADING_MIN_DISTANCE_M: f64 = 40.0;

/// Build the dataset from parsed data.
pub fn dataset_from_raw(raw: &SmartLocRaw, spp_cfg: &SppConfig) -> Dataset {
    let mut samples = odometry_samples(raw);
    let fixes = raw.spp_fixes(spp_cfg);
    let n_fix = fixes.len();
    samples.extend(fixes.iter().map(|(t, f)| fix_to_sample(*t, f)));
    // One sample per window: samples of overlapping windows share their fixes (a 1 Hz sample of
    // a 20 s window shares each fix with 19 others), and the heading filter fuses every sample
    // as independent, so overlapping samples would count each fix's information 20 times.
    let headings = spp_track_headings(
        raw,
        &fixes,
        HEADING_WINDOW_S,
        HEADING_WINDOW_S,
        HEADING_MIN_DISTANCE_M,
    );
    let n_head = headings.len();
    samples.extend(headings);
    sort_by_arrival(&mut samples);
    Dataset {
        name: "smartloc".into(),
        samples,
        reference: raw.reference(),
        t0_native_s: 0.0,
        notes: vec![
            "time axis: seconds from the start of the sequence (shared by odometry, pseudoranges, GT); arrival = measurement".into(),
            format!("GNSS: {n_fix} of {} epochs solved by WLS SPP (Sagnac, per-constellation clocks, fault exclusion)", raw.epochs.len()),
            "IMU accel_fwd synthesised as the causal odometer speed difference (no accelerometer in the data)".into(),
            format!("{n_head} heading samples (one per {HEADING_WINDOW_S} s, non-overlapping windows) from the SPP track fitted to the last {HEADING_WINDOW_S} s of odometry (no Doppler course in the data); GNSS-derived, so outage injection must drop them too"),
        ],
    }
}
