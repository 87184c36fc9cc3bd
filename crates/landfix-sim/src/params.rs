//! [`SCENARIO_PARAMS`]: every key of a scenario file, declared once (default, range, unit, doc) in
//! the core's parameter vocabulary ([`landfix_core::config::params`]). `Scenario::validate`
//! checks each key's range from here ([`check_keys`]; the error names the key, the range and the
//! value); the cross-key rules stay code in `scenario.rs` (a sensor rate divides the 1 kHz
//! simulation step, a maximum is not below its minimum, a leg has the fields its kind needs).
//! The tests check that the table covers every key of [`Scenario`](crate::Scenario), that its
//! defaults are the default scenario's bit for bit, and that `docs/config-scenario.md` is
//! [`scenario_doc`]. A key of every `[[route]]` leg is declared as `route.KEY` (its default is
//! the leg's when the key is absent). Scenarios have no estimator modes: every key is `both`,
//! and the docs table has no modes column.
//!
//! The ranges are what a road vehicle and its sensors can physically mean, wide enough for every
//! scenario in the repository and the mismatch matrix's scaled models (landfix-eval).

use landfix_core::config::params::{
    Modes::Both, Param, Range, Value, markdown_table_without_modes, real, rule, switch,
};

/// A sensor rate, Hz: up to the 1 kHz simulation step (`SIM_RATE_HZ`), which it must divide.
const RATE: (f64, f64) = (0.0, 1000.0);
/// A transport latency, s: at most 1 s (the GNSS bound of before; the engine's default history,
/// 1 s, must hold a late sample).
const LATENCY: (f64, f64) = (0.0, 1.0);
/// A correlation time, s: up to a day.
const CORR_TIME: (f64, f64) = (0.0, 86_400.0);
/// An odometer scale factor (raw / true): the core's calibration range.
const SCALE: (f64, f64) = (0.5, 1.5);
/// PDOP: a satellite geometry worse than 100 gives no fix.
const PDOP: (f64, f64) = (1.0, 100.0);
/// A burst or drop-out length, s: up to an hour.
const BURST: (f64, f64) = (0.0, 3600.0);
/// Events per minute on urban roads: up to one per fix period at 10 Hz.
const PER_MIN: (f64, f64) = (0.0, 600.0);
/// A GNSS error per unit PDOP, m.
const GNSS_SIGMA: (f64, f64) = (0.0, 100.0);

/// A rate key: `(0, 1000]` Hz, dividing the simulation step (checked in code).
const fn rate(key: &'static str, default: f64, doc: &'static str) -> Param {
    real(key, default, RATE, "Hz", Both, doc).open_min()
}

/// A positive key: `(0, max]`.
const fn pos(
    key: &'static str,
    default: f64,
    max: f64,
    unit: &'static str,
    doc: &'static str,
) -> Param {
    real(key, default, (0.0, max), unit, Both, doc).open_min()
}

/// A non-negative key: `[0, max]`.
const fn nonneg(
    key: &'static str,
    default: f64,
    max: f64,
    unit: &'static str,
    doc: &'static str,
) -> Param {
    real(key, default, (0.0, max), unit, Both, doc)
}

/// The scenario file's keys, in the order of the default file.
#[rustfmt::skip]
pub const SCENARIO_PARAMS: &[Param] = &[
    rule("name", Value::Str("paper-4.3.2"), "any text", Both, "name, written into the outputs"),
    rule("seed", Value::Int(1), "an integer ≥ 0", Both, "random seed (the command line's `--seed` overrides it); each sensor draws from its own stream"),
    pos("truth_rate_hz", 100.0, 1000.0, "Hz", "rate of the written truth trajectory; at most the 1 kHz simulation step"),
    // [origin]
    real("origin.lat_deg", 39.999, (-90.0, 90.0), "deg", Both, "start latitude"),
    real("origin.lon_deg", 116.326, (-180.0, 180.0), "deg", Both, "start longitude"),
    real("origin.height_m", 50.0, (-1000.0, 10_000.0), "m", Both, "start ellipsoidal height; roads lie between the Dead Sea and the highest passes"),
    real("origin.heading_deg", 90.0, (-360.0, 360.0), "deg", Both, "initial heading, from North clockwise (90: facing East); one turn either way"),
    // [vehicle]
    pos("vehicle.max_accel_mps2", 2.0, 20.0, "m/s²", "largest forward acceleration; ≤ 2 g"),
    pos("vehicle.max_decel_mps2", 3.0, 20.0, "m/s²", "largest braking deceleration (a positive number); ≤ 2 g"),
    pos("vehicle.max_jerk_mps3", 2.5, 100.0, "m/s³", "jerk limit (comfortable driving: 1–3 m/s³)"),
    pos("vehicle.max_lat_accel_mps2", 2.5, 20.0, "m/s²", "turns are driven no faster than √(a_lat / curvature); ≤ 2 g"),
    pos("vehicle.speed_gain_per_s", 0.8, 100.0, "1/s", "speed controller gain"),
    pos("vehicle.max_pitch_change_rad_per_m", 0.02, 1.0, "rad/m", "largest change of road pitch per metre driven (grade transitions)"),
    real("vehicle.roll_per_lat_accel_deg", 0.4, (-10.0, 10.0), "deg/(m/s²)", Both, "body roll per unit lateral acceleration (0: a rigid body)"),
    // [gnss]
    rate("gnss.rate_hz", 20.0, "GNSS fix rate; must divide the 1 kHz simulation step (1000 / rate an integer, code)"),
    nonneg("gnss.latency_min_s", 0.05, LATENCY.1, "s", "smallest latency (measurement epoch to arrival)"),
    nonneg("gnss.latency_max_s", 0.2, LATENCY.1, "s", "largest latency; ≥ `gnss.latency_min_s` (code)"),
    nonneg("gnss.sigma_white_per_pdop_m", 0.3, GNSS_SIGMA.1, "m", "white horizontal noise per axis per unit PDOP"),
    nonneg("gnss.sigma_corr_per_pdop_m", 0.15, GNSS_SIGMA.1, "m", "time-correlated (first-order Gauss-Markov) horizontal error per axis per unit PDOP"),
    pos("gnss.corr_time_s", 20.0, CORR_TIME.1, "s", "correlation time of that error"),
    nonneg("gnss.vertical_factor", 1.6, 10.0, "", "vertical error relative to horizontal"),
    nonneg("gnss.sigma_vel_per_pdop_mps", 0.03, 10.0, "m/s", "velocity noise per axis per unit PDOP"),
    pos("gnss.open_pdop", 1.6, PDOP.1, "", "PDOP in open ground (mean); a many-constellation sky goes below 1"),
    real("gnss.urban_pdop_min", 2.0, PDOP, "", Both, "lower end of the PDOP range on urban roads (varies with sky view); ≤ `gnss.urban_pdop_max` (code)"),
    real("gnss.urban_pdop_max", 8.0, PDOP, "", Both, "upper end of the urban PDOP range"),
    pos("gnss.pdop_corr_time_s", 12.0, CORR_TIME.1, "s", "correlation time of the sky-view (PDOP) process"),
    nonneg("gnss.outlier_rate_per_min", 3.0, PER_MIN.1, "1/min", "multipath outlier bursts per minute on urban roads"),
    nonneg("gnss.outlier_min_m", 5.0, 1000.0, "m", "smallest outlier offset"),
    nonneg("gnss.outlier_max_m", 40.0, 1000.0, "m", "largest outlier offset; ≥ `gnss.outlier_min_m` (code)"),
    nonneg("gnss.outlier_min_s", 0.2, BURST.1, "s", "shortest outlier burst"),
    nonneg("gnss.outlier_max_s", 1.5, BURST.1, "s", "longest outlier burst; ≥ `gnss.outlier_min_s` (code)"),
    nonneg("gnss.dropout_rate_per_min", 1.0, PER_MIN.1, "1/min", "drop-outs (no fix) per minute on urban roads"),
    nonneg("gnss.dropout_min_s", 1.0, BURST.1, "s", "shortest drop-out"),
    nonneg("gnss.dropout_max_s", 5.0, BURST.1, "s", "longest drop-out; ≥ `gnss.dropout_min_s` (code)"),
    nonneg("gnss.reacquire_s", 4.0, BURST.1, "s", "after leaving the garage, no fix for this long (re-acquisition)"),
    switch("gnss.report_sigma", true, Both, "report the receiver's own 1σ (PDOP × nominal error, unaware of multipath) with each fix"),
    pos("gnss.reported_sigma_per_pdop_m", 0.0, GNSS_SIGMA.1, "m", "the 1σ per axis per unit PDOP the receiver reports: a receiver whose reported σ is unlike its real error").unset("the model's own √(white² + correlated²)"),
    switch("gnss.emit_no_fix", true, Both, "emit `no_fix` records at the fix rate while there is no solution (as a receiver logging `ontime` does)"),
    // [fog]
    rate("fog.rate_hz", 1000.0, "FOG output rate; must divide the 1 kHz simulation step (1000 / rate an integer, code)"),
    real("fog.drift_degps", -0.005, (-1.0, 1.0), "deg/s", Both, "mean static drift of the integrated angle (Table 1: −0.0050, includes Earth rate)"),
    nonneg("fog.drift_spread_degps", 0.0002, 1.0, "deg/s", "spread of the drift between runs, 1σ (Table 1: −0.0047 … −0.0053)"),
    nonneg("fog.arw_deg_per_sqrt_h", 0.0667, 100.0, "deg/√h", "angle random walk (DSP-3000: 0.0667); 100 is worse than any MEMS gyro"),
    nonneg("fog.quantum_deg", 4.291534423828125e-5, 1.0, "deg", "output quantum (1000 Hz binary integrated angle: 360/2²³); 0: none"),
    pos("fog.wrap_deg", 360.0, 1e6, "deg", "the output is the integrated angle modulo this (360); a large value: no wrap in practice"),
    nonneg("fog.latency_s", 0.0005, LATENCY.1, "s", "latency"),
    // [imu]
    rate("imu.rate_hz", 50.0, "IMU output rate; must divide the 1 kHz simulation step (1000 / rate an integer, code)"),
    nonneg("imu.accel_bias_sigma_mps2", 0.04, 10.0, "m/s²", "accelerometer bias per axis, 1σ between runs (constant within a run)"),
    nonneg("imu.accel_noise_mps2", 0.06, 10.0, "m/s²", "accelerometer white noise (incl. engine vibration) per sample"),
    nonneg("imu.gyro_bias_sigma_degps", 0.1, 100.0, "deg/s", "gyro bias per axis, 1σ between runs"),
    nonneg("imu.gyro_noise_degps", 0.1, 100.0, "deg/s", "gyro white noise per sample"),
    nonneg("imu.attitude_noise_deg", 0.05, 90.0, "deg", "pitch/roll estimate error: white part per sample"),
    nonneg("imu.attitude_corr_deg", 0.1, 90.0, "deg", "pitch/roll estimate error: correlated (Gauss-Markov) part"),
    pos("imu.attitude_corr_time_s", 2.0, CORR_TIME.1, "s", "its correlation time"),
    nonneg("imu.latency_s", 0.003, LATENCY.1, "s", "latency"),
    // [odometer]
    rate("odometer.rate_hz", 10.0, "odometer output rate; must divide the 1 kHz simulation step (1000 / rate an integer, code)"),
    real("odometer.scale_cruise", 1.012, SCALE, "", Both, "scale factor while cruising (raw / true; speedometers read high)"),
    real("odometer.scale_accel", 1.025, SCALE, "", Both, "scale factor while accelerating (wheel spin)"),
    real("odometer.scale_decel", 0.995, SCALE, "", Both, "scale factor while decelerating (wheel creep under braking)"),
    nonneg("odometer.mode_threshold_mps2", 0.2, 10.0, "m/s²", "|acceleration| above which the vehicle is accelerating / decelerating"),
    nonneg("odometer.wet_slip_per_mps2", 0.03, 1.0, "1/(m/s²)", "on a wet stretch: extra slip per unit acceleration (reads high accelerating, low braking)"),
    nonneg("odometer.wet_slip_noise", 0.01, 1.0, "", "on a wet stretch: random slip, 1σ fraction"),
    nonneg("odometer.noise_mps", 0.03, 10.0, "m/s", "white noise"),
    nonneg("odometer.quantum_mps", 0.002777777777777778, 1.0, "m/s", "quantum of the CAN signal (0.01 km/h); 0: none"),
    nonneg("odometer.min_speed_mps", 0.3, 10.0, "m/s", "below this the wheel-speed sensor reads 0"),
    nonneg("odometer.latency_min_s", 0.005, LATENCY.1, "s", "smallest CAN latency"),
    nonneg("odometer.latency_max_s", 0.02, LATENCY.1, "s", "largest CAN latency; ≥ `odometer.latency_min_s` (code)"),
    // [[route]]
    Param { key: "route.kind", default: Value::Unset("required"), range: Range::OneOf(&["straight", "turn", "stop"]), unit: "", modes: Both, doc: "what the leg is: a straight road, a constant-radius turn with curvature ramps, or stop and wait" },
    nonneg("route.length_m", 0.0, 100_000.0, "m", "length (straight: > 0, code)"),
    real("route.angle_deg", 0.0, (-3600.0, 3600.0), "deg", Both, "turn angle, left (counter-clockwise) positive (turn: ≠ 0, code); ten turns either way (a garage spiral)"),
    nonneg("route.radius_m", 0.0, 10_000.0, "m", "turn radius (turn: > 0, code)"),
    nonneg("route.ramp_m", 4.0, 1000.0, "m", "curvature ramp length at each end of a turn (clothoid-like); ≤ the arc length radius_m × |angle| (code)"),
    nonneg("route.speed_mps", 0.0, 40.0, "m/s", "target speed on the leg (straight and turn: > 0, code)"),
    nonneg("route.duration_s", 0.0, 14_400.0, "s", "waiting time (stop); the simulation ends at 4 h"),
    Param { key: "route.zone", default: Value::Str("open"), range: Range::OneOf(&["open", "urban", "garage"]), unit: "", modes: Both, doc: "road environment: open sky, tree-lined urban road (PDOP range, multipath, drop-outs), indoor (no GNSS at all)" },
    real("route.grade_pct", 0.0, (-20.0, 20.0), "%", Both, "road grade, rise over run (positive uphill)"),
    switch("route.wet", false, Both, "slippery surface (wheel slip on the odometer)"),
];

/// Check every key of `flat` (a flattened TOML table, keys under `prefix`) declared in
/// [`SCENARIO_PARAMS`] against its range, in table order. `Err` is `"KEY why"`.
pub(crate) fn check_keys(
    flat: &std::collections::BTreeMap<String, toml::Value>,
    prefix: &str,
) -> Result<(), String> {
    for p in SCENARIO_PARAMS {
        let Some(leaf) = p.key.strip_prefix(prefix) else {
            continue;
        };
        if prefix.is_empty() && p.key.starts_with("route.") {
            continue;
        }
        if let Some(v) = flat.get(leaf) {
            p.check(v).map_err(|why| format!("{leaf} {why}"))?;
        }
    }
    Ok(())
}

/// The command that rewrites `docs/config-scenario.md`.
pub const REGENERATE: &str =
    "LANDFIX_REGENERATE_DOCS=1 cargo test --release -p landfix-sim scenario_doc";

/// `docs/config-scenario.md`.
pub fn scenario_doc() -> String {
    format!(
        "# Scenario file keys (`landfix sim --scenario FILE`)\n\n\
         Generated from `landfix_sim::params::SCENARIO_PARAMS`; do not edit: change the table and\n\
         run `{REGENERATE}`.\n\n\
         The default column is the default scenario's value (`landfix sim --print-default-scenario`).\n\
         A scenario file gives every key except `gnss.reported_sigma_per_pdop_m` (absent: the\n\
         model's own σ); unknown keys are rejected. `route.KEY` is a key of every `[[route]]` leg:\n\
         `kind` is required, an absent other key takes the default shown. Ranges: `[a, b]`\n\
         closed, `(a, b]` open at `a`; numbers are finite. The cross-key rules (a rate divides the\n\
         1 kHz simulation step, a maximum is not below its minimum, the fields a leg's kind needs)\n\
         are checked in code and stated in the description. The model behind the keys:\n\
         docs/scenario.md.\n\n{}",
        markdown_table_without_modes(SCENARIO_PARAMS)
    )
}

#[cfg(test)]
mod tests;
