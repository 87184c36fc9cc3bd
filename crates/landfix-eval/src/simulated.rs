//! Evaluating a simulation from `landfix-sim`: the reference is its truth, the outages are its
//! true GNSS outages (labelled `garage` / `dropout`), and the odometer is calibrated over the
//! initial open-ground stretch against the truth, as the paper calibrates it with DGPS (§3.4),
//! before the estimators run. Used by `landfix demo`, the end-to-end tests and the seeds example.

use landfix_core::Sample;
use landfix_core::config::Config;
use landfix_sim::{SimOutput, Zone};

use crate::EvalError;
use crate::calibration::calibrate_odometer;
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

/// Set both odometer coefficients of `cfg` from a calibration over `[t0_s, t1_s]`; returns a
/// note for the report.
pub fn calibrate(
    cfg: &mut Config,
    samples: &[Sample],
    reference: &Reference,
    t0_s: f64,
    t1_s: f64,
) -> String {
    match calibrate_odometer(
        samples,
        reference,
        t0_s,
        t1_s,
        cfg.odometer.accel_threshold_mps2,
        1.0,
    ) {
        Some(c) => {
            cfg.odometer.scale_accelerating = c.scale_accelerating;
            cfg.odometer.scale_decelerating = c.scale_decelerating;
            format!(
                "odometer calibrated against the reference over {t0_s:.1}–{t1_s:.1} s (paper §3.4): accelerating {:.5} ({} samples), decelerating {:.5} ({} samples)",
                c.scale_accelerating,
                c.samples_accelerating,
                c.scale_decelerating,
                c.samples_decelerating
            )
        }
        None => format!(
            "odometer calibration over {t0_s:.1}–{t1_s:.1} s skipped: too few accelerating/decelerating samples"
        ),
    }
}

/// Calibrate on the open-ground start, run everything, evaluate. Returns the evaluation and the
/// reference (for plots).
pub fn evaluate_simulation(
    sim: &SimOutput,
    mut opt: RunAllOptions,
    mut notes: Vec<String>,
) -> Result<(Evaluation, Reference), EvalError> {
    let reference = reference_of(sim)?;
    let open_end_s = sim
        .truth
        .iter()
        .find(|p| p.zone != Zone::Open)
        .map_or(sim.stats.duration_s, |p| p.t_s);
    notes.push(calibrate(
        &mut opt.config,
        &sim.samples,
        &reference,
        0.0,
        open_end_s,
    ));
    let ev = run_all(&sim.samples, &reference, &outages_of(sim), notes, &opt)?;
    Ok((ev, reference))
}
