//! The simulation loop: one 1 kHz time base, the driver, every sensor, truth and outage windows.
//!
//! Each sensor draws from its own ChaCha8 stream (seed, stream = sensor), so changing one
//! sensor's parameters does not change the others' noise. The result is bit-identical for the
//! same scenario and seed.

use landfix_core::geodesy::{Datum, heading_deg_to_yaw, wrap_pi, yaw_to_heading_deg};
use landfix_core::{Sample, SensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::fog::Fog;
use crate::gnss::{Gnss, GnssState};
use crate::imu::Imu;
use crate::motion::{Driver, Kinematics};
use crate::odometer::Odometer;
use crate::route::Route;
use crate::scenario::{Scenario, Zone};
use crate::{SIM_RATE_HZ, SimError};

/// One truth epoch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TruthPoint {
    /// Time, s.
    pub t_s: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// ENU yaw, rad, wrapped to (−π, π].
    pub yaw_rad: f64,
    /// Speed along the road (what the odometer and the estimator's speed measure), m/s.
    pub speed_mps: f64,
    /// East of the start point, m.
    pub east_m: f64,
    /// North of the start point, m.
    pub north_m: f64,
    /// Up of the start point, m.
    pub up_m: f64,
    /// Heading, degrees from North clockwise.
    pub heading_deg: f64,
    /// Acceleration along the road, m/s².
    pub accel_mps2: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Horizontal distance driven since start, m.
    pub distance_m: f64,
    /// Environment.
    pub zone: Zone,
    /// Slippery surface.
    pub wet: bool,
    /// PDOP of the last receiver epoch.
    pub pdop: f64,
    /// State of the last receiver epoch.
    #[serde(skip)]
    pub gnss: GnssState,
}

/// A window without usable GNSS fixes (from the last fix before it to the first fix after it).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimOutage {
    /// Start (epoch of the last fix before), s.
    pub start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// `garage` or `dropout`.
    pub label: String,
}

/// Summary figures of a simulated run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimStats {
    /// Duration, s.
    pub duration_s: f64,
    /// Horizontal distance, m.
    pub distance_m: f64,
    /// Highest speed, m/s.
    pub max_speed_mps: f64,
    /// Longest GNSS outage, s.
    pub longest_outage_s: f64,
    /// Samples per sensor: gnss (incl. no-fix), fog, imu, odometer.
    pub samples_gnss: usize,
    /// FOG samples.
    pub samples_fog: usize,
    /// IMU samples.
    pub samples_imu: usize,
    /// Odometer samples.
    pub samples_odometer: usize,
    /// Usable GNSS fixes.
    pub gnss_fixes: usize,
    /// Multipath bursts.
    pub outlier_bursts: u32,
    /// Urban drop-outs.
    pub dropouts: u32,
    /// This run's FOG drift, deg/s.
    pub fog_drift_degps: f64,
    /// This run's forward accelerometer bias, m/s².
    pub accel_fwd_bias_mps2: f64,
}

/// Everything one simulation produces.
#[derive(Debug, Clone)]
pub struct SimOutput {
    /// The scenario as run (with the seed used).
    pub scenario: Scenario,
    /// Samples sorted by arrival time (the order a live system sees them; replay input).
    pub samples: Vec<Sample>,
    /// Truth at `truth_rate_hz`.
    pub truth: Vec<TruthPoint>,
    /// GNSS outage windows.
    pub outages: Vec<SimOutage>,
    /// Summary.
    pub stats: SimStats,
}

fn every(rate_hz: f64) -> u64 {
    (SIM_RATE_HZ / rate_hz).round() as u64
}

/// Run the scenario with `seed`.
pub fn simulate(scenario: &Scenario, seed: u64) -> Result<SimOutput, SimError> {
    scenario.validate()?;
    let mut sc = scenario.clone();
    sc.seed = seed;
    let route = Route::from_scenario(&sc);
    let o = sc.origin;
    let datum = Datum::new(o.lat_deg, o.lon_deg, o.height_m);
    let stream = |k: u64| {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(k);
        r
    };
    let mut gnss = Gnss::new(sc.gnss, stream(1));
    let mut fog = Fog::new(sc.fog, stream(2));
    let mut imu = Imu::new(sc.imu, stream(3));
    let mut odo = Odometer::new(sc.odometer, stream(4));
    let mut driver = Driver::new(&route, sc.vehicle, heading_deg_to_yaw(o.heading_deg));

    let dt = 1.0 / SIM_RATE_HZ;
    let (n_gnss, n_fog, n_imu, n_odo) = (
        every(sc.gnss.rate_hz),
        every(sc.fog.rate_hz),
        every(sc.imu.rate_hz),
        every(sc.odometer.rate_hz),
    );
    let n_truth = every(sc.truth_rate_hz).max(1);
    let mut samples = Vec::with_capacity(1_100_000);
    let mut truth = Vec::with_capacity(80_000);
    let mut gnss_epochs: Vec<(f64, GnssState)> = Vec::new();
    let (mut last_state, mut last_pdop) = (GnssState::Ok, sc.gnss.open_pdop);
    let mut max_speed = 0.0f64;
    let mut step: u64 = 0;
    // Keep simulating 1 s past the final stop so every sensor covers the end.
    let mut tail_steps = SIM_RATE_HZ as u64;
    let max_steps = 4 * 3600 * SIM_RATE_HZ as u64;
    loop {
        if step > 0 {
            driver.step(dt);
            fog.integrate(driver.state(), dt);
        }
        // Exact time on the grid (no accumulated floating-point drift).
        let t = step as f64 / SIM_RATE_HZ;
        let mut k = *driver.state();
        k.t_s = t;
        max_speed = max_speed.max(k.v_mps);
        if step.is_multiple_of(n_gnss) {
            let (s, st, pdop) = gnss.epoch(&k, &datum);
            samples.extend(s);
            gnss_epochs.push((t, st));
            last_state = st;
            last_pdop = pdop;
        }
        if step.is_multiple_of(n_fog) {
            samples.push(fog.sample(t));
        }
        if step.is_multiple_of(n_imu) {
            samples.push(imu.sample(&k));
        }
        if step.is_multiple_of(n_odo) {
            samples.push(odo.sample(&k));
        }
        if step.is_multiple_of(n_truth) {
            truth.push(truth_point(&k, t, &datum, last_pdop, last_state));
        }
        step += 1;
        if driver.finished() {
            if tail_steps == 0 {
                break;
            }
            tail_steps -= 1;
        }
        if step > max_steps {
            return Err(SimError::Scenario(
                "route not finished within 4 h of simulated time".into(),
            ));
        }
    }
    samples.sort_by(|a, b| a.t_arrival_s.total_cmp(&b.t_arrival_s));

    let outages = outage_windows(&gnss_epochs);
    let stats = sim_stats(
        &samples,
        &truth,
        &gnss_epochs,
        &outages,
        max_speed,
        &gnss,
        (&fog, &imu),
    );
    Ok(SimOutput {
        scenario: sc,
        samples,
        truth,
        outages,
        stats,
    })
}

/// The true state at `t`, as a `truth.csv` row.
fn truth_point(k: &Kinematics, t: f64, datum: &Datum, pdop: f64, gnss: GnssState) -> TruthPoint {
    let (lat, lon, h) = datum.enu_to_geodetic(k.enu_m);
    let yaw = wrap_pi(k.yaw_unwrapped_rad);
    TruthPoint {
        t_s: t,
        lat_deg: lat,
        lon_deg: lon,
        height_m: h,
        yaw_rad: yaw,
        speed_mps: k.v_mps,
        east_m: k.enu_m[0],
        north_m: k.enu_m[1],
        up_m: k.enu_m[2],
        heading_deg: yaw_to_heading_deg(yaw),
        accel_mps2: k.a_mps2,
        yaw_rate_radps: k.yaw_rate_radps,
        pitch_rad: k.pitch_rad,
        roll_rad: k.roll_rad,
        distance_m: k.dist_h_m,
        zone: k.zone,
        wet: k.wet,
        pdop,
        gnss,
    }
}

/// Counts and extremes of a finished run.
fn sim_stats(
    samples: &[Sample],
    truth: &[TruthPoint],
    gnss_epochs: &[(f64, GnssState)],
    outages: &[SimOutage],
    max_speed: f64,
    gnss: &Gnss,
    (fog, imu): (&Fog, &Imu),
) -> SimStats {
    let last = truth.last();
    let count = |f: fn(&SensorData) -> bool| samples.iter().filter(|s| f(&s.data)).count();
    SimStats {
        duration_s: last.map_or(0.0, |p| p.t_s),
        distance_m: last.map_or(0.0, |p| p.distance_m),
        max_speed_mps: max_speed,
        longest_outage_s: outages.iter().map(|o| o.duration_s).fold(0.0, f64::max),
        samples_gnss: count(|d| matches!(d, SensorData::Gnss(_))),
        samples_fog: count(|d| matches!(d, SensorData::Fog(_))),
        samples_imu: count(|d| matches!(d, SensorData::Imu(_))),
        samples_odometer: count(|d| matches!(d, SensorData::Odometer(_))),
        gnss_fixes: gnss_epochs.iter().filter(|e| e.1.has_fix()).count(),
        outlier_bursts: gnss.outlier_bursts,
        dropouts: gnss.dropouts,
        fog_drift_degps: fog.drift_radps.to_degrees(),
        accel_fwd_bias_mps2: imu.accel_bias_mps2[0],
    }
}

/// Group receiver epochs without a fix into windows from the last fix before to the first fix
/// after; a window containing a garage epoch is labelled `garage`, otherwise `dropout`.
fn outage_windows(epochs: &[(f64, GnssState)]) -> Vec<SimOutage> {
    let mut out = Vec::new();
    let mut last_fix: Option<f64> = None;
    let mut gap_garage: Option<bool> = None;
    for &(t, st) in epochs {
        if st.has_fix() {
            if let (Some(g), Some(t0)) = (gap_garage, last_fix) {
                out.push(SimOutage {
                    start_s: t0,
                    duration_s: t - t0,
                    label: if g { "garage" } else { "dropout" }.into(),
                });
            }
            gap_garage = None;
            last_fix = Some(t);
        } else {
            let g = matches!(st, GnssState::Garage | GnssState::Reacquire);
            gap_garage = Some(gap_garage.unwrap_or(false) || g);
        }
    }
    out
}
