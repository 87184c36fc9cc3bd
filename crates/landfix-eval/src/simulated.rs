//! Evaluating a simulation from `landfix-sim`: the reference is its truth, the outages are its
//! true GNSS outages (labelled `garage` / `dropout`), and before the estimators run the odometer
//! coefficients and the speed filter's R are calibrated over the initial open-ground stretch
//! against the truth, as the paper calibrates them with DGPS (§3.4, §4.1.2). Used by `landfix demo`, the end-to-end tests and the seeds example.

use landfix_core::Sample;
use landfix_core::config::Config;
use landfix_sim::{SimOutput, Zone};

use crate::EvalError;
use crate::calibration::{calibrate_odometer, calibrate_speed_noise};
use crate::outage::OutageWindow;
use crate::reference::{Reference, ReferencePoint};
use crate::run::{Evaluation, RunAllOptions, run_all};

/// The simulation's truth as a [`Reference`] (with yaw and speed).
pub fn reference_of(sim: &SimOutput) -> Result<Reference, EvalError> {
    Reference::new(
        sim.truth
            .iter()
            .map(|p| ReferencePoint {
                t_s: p.t_s,
                lat_deg: p.lat_deg,
                lon_deg: p.lon_deg,
                height_m: p.height_m,
                yaw_rad: Some(p.yaw_rad),
                speed_mps: Some(p.speed_mps),
            })
            .collect(),
    )
}

/// The simulation's GNSS outages as [`OutageWindow`]s.
pub fn outages_of(sim: &SimOutput) -> Vec<OutageWindow> {
    sim.outages
        .iter()
        .map(|o| OutageWindow::new(o.start_s, o.duration_s, o.label.clone()))
        .collect()
}

/// Calibrate `cfg` against the reference over `[t0_s, t1_s]` as the paper does with DGPS: the
/// three odometer coefficients (§3.4) and the speed filter's R per speed interval (§4.1.2; an
/// interval without enough data keeps its configured R). Returns notes for the report.
pub fn calibrate(
    cfg: &mut Config,
    samples: &[Sample],
    reference: &Reference,
    t0_s: f64,
    t1_s: f64,
) -> Vec<String> {
    let Some(c) = calibrate_odometer(
        samples,
        reference,
        t0_s,
        t1_s,
        cfg.odometer.accel_threshold_mps2,
        1.0,
    ) else {
        return vec![format!(
            "calibration over {t0_s:.1}–{t1_s:.1} s skipped: too few accelerating/cruising/decelerating odometer samples"
        )];
    };
    cfg.odometer.scale_accelerating = c.scale_accelerating;
    cfg.odometer.scale_decelerating = c.scale_decelerating;
    cfg.odometer.scale_cruising = c.scale_cruising;
    let mut notes = vec![format!(
        "odometer calibrated against the reference over {t0_s:.1}–{t1_s:.1} s (paper §3.4): accelerating {:.5} ({} samples), cruising {:.5} ({}), decelerating {:.5} ({})",
        c.scale_accelerating,
        c.samples_accelerating,
        c.scale_cruising,
        c.samples_cruising,
        c.scale_decelerating,
        c.samples_decelerating
    )];
    let sn = calibrate_speed_noise(
        samples,
        reference,
        t0_s,
        t1_s,
        &c,
        cfg.speed.low_speed_max_mps,
        cfg.speed.normal_speed_max_mps,
    );
    let slots = [
        &mut cfg.speed.r_low,
        &mut cfg.speed.r_normal,
        &mut cfg.speed.r_high,
    ];
    let mut parts = Vec::new();
    for ((slot, r), (name, n)) in slots
        .into_iter()
        .zip(sn.r)
        .zip(["low", "normal", "high"].into_iter().zip(sn.samples))
    {
        match r {
            Some(r) => {
                *slot = r;
                parts.push(format!(
                    "{name} σv {:.4} m/s σa {:.4} m/s² ({}/{} samples)",
                    r[0][0].sqrt(),
                    r[1][1].sqrt(),
                    n.0,
                    n.1
                ));
            }
            None => parts.push(format!("{name}: too few samples, configured R kept")),
        }
    }
    notes.push(format!(
        "speed KF R calibrated per speed interval (paper §4.1.2): {}",
        parts.join("; ")
    ));
    notes
}

/// Calibrate on the open-ground start, run everything, evaluate. Returns the evaluation and the
/// reference (for plots).
pub fn evaluate_simulation(
    sim: &SimOutput,
    opt: RunAllOptions,
    notes: Vec<String>,
) -> Result<(Evaluation, Reference), EvalError> {
    let reference = reference_of(sim)?;
    let (opt, notes) = calibrated(sim, &reference, opt, notes);
    let ev = run_all(&sim.samples, &reference, &outages_of(sim), notes, &opt)?;
    Ok((ev, reference))
}

/// The options and notes of [`evaluate_simulation`] after the open-ground calibration (for a
/// streaming evaluation of the same simulation, [`crate::stream::StreamEval`]).
pub fn calibrated(
    sim: &SimOutput,
    reference: &Reference,
    mut opt: RunAllOptions,
    mut notes: Vec<String>,
) -> (RunAllOptions, Vec<String>) {
    let open_end_s = sim
        .truth
        .iter()
        .find(|p| p.zone != Zone::Open)
        .map_or(sim.stats.duration_s, |p| p.t_s);
    let before = opt.config.clone();
    notes.extend(calibrate(
        &mut opt.config,
        &sim.samples,
        reference,
        0.0,
        open_end_s,
    ));
    // The full EKF gets the same calibration: its odometer-scale prior and its odometer and
    // accelerometer σ (mean over the speed intervals).
    if opt.config != before
        && let Some(fc) = opt.full_ekf.as_mut()
    {
        let sp = &opt.config.speed;
        let rs = [sp.r_low, sp.r_normal, sp.r_high];
        fc.initial_scale = 1.0 / opt.config.odometer.scale_cruising;
        fc.sigma_odo_mps = (rs.iter().map(|r| r[0][0]).sum::<f64>() / 3.0).sqrt();
        fc.sigma_accel_mps2 = (rs.iter().map(|r| r[1][1]).sum::<f64>() / 3.0).sqrt();
    }
    (opt, notes)
}
