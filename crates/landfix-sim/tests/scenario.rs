//! The default scenario has every property issue 3 asks for, measured on the simulated output
//! (seed 1) rather than read back from the scenario file.

use std::sync::OnceLock;

use landfix_core::geodesy::{Datum, GRAVITY_MPS2, wrap_pi};
use landfix_core::{FixQuality, SensorData};
use landfix_sim::{Scenario, SimOutput, TruthPoint, Zone, gnss::GnssState};

fn sim() -> &'static SimOutput {
    static S: OnceLock<SimOutput> = OnceLock::new();
    S.get_or_init(|| landfix_sim::simulate(&Scenario::default_scenario(), 1).expect("simulate"))
}

fn truth_at(t: f64) -> &'static TruthPoint {
    let tr = &sim().truth;
    let i = tr.partition_point(|p| p.t_s < t - 1e-9).min(tr.len() - 1);
    &tr[i]
}

#[test]
fn duration_distance_speed() {
    let s = &sim().stats;
    assert!(s.duration_s >= 600.0, "{} s", s.duration_s);
    assert!(s.distance_m >= 4000.0, "{} m", s.distance_m);
    assert!(s.max_speed_mps <= 20.0 && s.max_speed_mps >= 15.0);
    // Starts stationary in open ground.
    let early: Vec<&TruthPoint> = sim().truth.iter().take_while(|p| p.t_s < 15.0).collect();
    assert!(
        early
            .iter()
            .all(|p| p.speed_mps == 0.0 && p.zone == Zone::Open)
    );
}

#[test]
fn garage_without_gnss_slow_with_turns_and_stops() {
    let sim = sim();
    let g = sim
        .outages
        .iter()
        .find(|o| o.label == "garage")
        .expect("garage outage");
    assert!(g.duration_s >= 90.0, "{}", g.duration_s);
    let inside: Vec<&TruthPoint> = sim
        .truth
        .iter()
        .filter(|p| p.zone == Zone::Garage)
        .collect();
    assert!(inside.iter().all(|p| p.speed_mps <= 4.5), "slow driving");
    // Several 90° turns: total absolute heading change / 90°.
    let turned: f64 = inside
        .windows(2)
        .map(|w| wrap_pi(w[1].yaw_rad - w[0].yaw_rad).abs())
        .sum();
    assert!(
        turned.to_degrees() >= 4.0 * 90.0 - 5.0,
        "{}°",
        turned.to_degrees()
    );
    // Stops: stretches of ≥ 5 s standing still.
    let mut stops = 0;
    let mut still = 0;
    for p in &inside {
        if p.speed_mps == 0.0 {
            still += 1;
            if still == 500 {
                stops += 1;
            }
        } else {
            still = 0;
        }
    }
    assert!(stops >= 2, "{stops} stops");
    // No usable fix is emitted while indoors.
    let (t0, t1) = (inside[0].t_s, inside[inside.len() - 1].t_s);
    for s in &sim.samples {
        if let SensorData::Gnss(f) = s.data
            && s.t_meas_s > t0
            && s.t_meas_s < t1
        {
            assert_eq!(f.quality, FixQuality::NoFix);
        }
    }
    // And GNSS is re-acquired after the exit.
    let last = sim.truth.last().unwrap();
    assert_eq!(last.gnss, GnssState::Ok);
}

#[test]
fn gnss_rate_latency_pdop_outliers_dropouts() {
    let sim = sim();
    let datum = Datum::new(
        sim.scenario.origin.lat_deg,
        sim.scenario.origin.lon_deg,
        sim.scenario.origin.height_m,
    );
    let mut outlier_errors = Vec::new();
    let mut urban_pdop = Vec::new();
    let mut n = 0;
    for s in &sim.samples {
        let SensorData::Gnss(f) = s.data else {
            continue;
        };
        n += 1;
        let lat = s.t_arrival_s - s.t_meas_s;
        assert!((0.05..=0.2 + 1e-3).contains(&lat), "latency {lat}");
        if !f.quality.is_usable() {
            continue;
        }
        let tp = truth_at(s.t_meas_s);
        assert!(
            (tp.t_s - s.t_meas_s).abs() < 1e-9,
            "fix epochs are on the 20 Hz grid"
        );
        let [e, nn, _] = datum.geodetic_to_enu(f.lat_deg, f.lon_deg, f.height_m);
        let err = (e - tp.east_m).hypot(nn - tp.north_m);
        if tp.zone == Zone::Urban {
            urban_pdop.push(f.pdop.unwrap());
        }
        if tp.gnss == GnssState::Outlier {
            outlier_errors.push(err);
        }
    }
    assert_eq!(
        n,
        (sim.stats.duration_s * 20.0).round() as usize + 1,
        "20 Hz including no-fix records"
    );
    let (lo, hi) = urban_pdop
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &p| (a.min(p), b.max(p)));
    assert!(
        lo >= 2.0 && hi <= 8.0 && hi - lo > 3.0,
        "urban PDOP {lo}..{hi}"
    );
    // Multipath offsets are 5–40 m; with PDOP-scaled noise on top, the errors stay in ≈ 2–48 m.
    assert!(sim.stats.outlier_bursts >= 5);
    assert!(!outlier_errors.is_empty());
    assert!(outlier_errors.iter().all(|&e| (1.0..=50.0).contains(&e)));
    assert!(outlier_errors.iter().any(|&e| e > 20.0));
    // Drop-outs of 1–5 s (windows run fix to fix, so up to 5 s + one fix period).
    let drops: Vec<f64> = sim
        .outages
        .iter()
        .filter(|o| o.label == "dropout")
        .map(|o| o.duration_s)
        .collect();
    assert!(drops.len() >= 3, "{drops:?}");
    assert!(drops.iter().all(|&d| (1.0..=5.1).contains(&d)), "{drops:?}");
}

#[test]
fn fog_drift_quantum_and_wrap() {
    let sim = sim();
    let fog: Vec<(f64, f64)> = sim
        .samples
        .iter()
        .filter_map(|s| match s.data {
            SensorData::Fog(f) => Some((s.t_meas_s, f.angle_rad)),
            _ => None,
        })
        .collect();
    let mut t_sorted: Vec<f64> = fog.iter().map(|p| p.0).collect();
    t_sorted.sort_by(f64::total_cmp);
    assert!(
        t_sorted
            .windows(2)
            .all(|w| (w[1] - w[0] - 0.001).abs() < 1e-9),
        "1000 Hz, no gaps"
    );
    assert!(t_sorted[t_sorted.len() - 1] >= sim.stats.duration_s);
    let q = (360.0f64 / 8_388_608.0).to_radians();
    assert!(
        fog.iter()
            .all(|&(_, a)| (0.0..std::f64::consts::TAU).contains(&a))
    );
    assert!(
        fog.iter()
            .all(|&(_, a)| ((a / q) - (a / q).round()).abs() < 1e-6),
        "quantum 360°/2²³"
    );
    // The angle wraps 360° → 0 somewhere on the drive.
    assert!(fog.windows(2).any(|w| (w[1].1 - w[0].1).abs() > 6.0));
    // Drift during the initial standstill (20 s): the least-squares slope of the unwrapped angle
    // equals this run's drift within ARW noise (0.0667°/√h over 20 s → slope σ ≈ 1e-5 °/s).
    let still: Vec<(f64, f64)> = fog.iter().copied().filter(|&(t, _)| t < 19.0).collect();
    let mut un = Vec::with_capacity(still.len());
    let mut acc = 0.0;
    for (i, &(t, a)) in still.iter().enumerate() {
        if i > 0 {
            acc += wrap_pi(a - still[i - 1].1);
        }
        un.push((t, acc));
    }
    let nf = un.len() as f64;
    let (mt, ma) = (
        un.iter().map(|p| p.0).sum::<f64>() / nf,
        un.iter().map(|p| p.1).sum::<f64>() / nf,
    );
    let slope = un.iter().map(|p| (p.0 - mt) * (p.1 - ma)).sum::<f64>()
        / un.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    let drift = sim.stats.fog_drift_degps;
    assert!(
        (-0.0056..=-0.0044).contains(&drift),
        "Table 1 range ± 3σ: {drift}"
    );
    assert!(
        (slope.to_degrees() - drift).abs() < 1e-4,
        "measured {} vs {drift}",
        slope.to_degrees()
    );
}

#[test]
fn imu_gravity_leaks_on_slopes() {
    let sim = sim();
    // Mean forward specific force minus true acceleration on steady grades = g·sin(pitch) + bias.
    let bias = sim.stats.accel_fwd_bias_mps2;
    let mut by_grade: Vec<(f64, f64, usize)> = Vec::new(); // (pitch, sum of residual, count)
    for s in &sim.samples {
        let SensorData::Imu(i) = s.data else { continue };
        let tp = truth_at(s.t_meas_s);
        assert!(i.pitch_rad.is_some() && i.roll_rad.is_some());
        let pitch = (tp.pitch_rad * 1000.0).round() / 1000.0;
        if pitch.abs() < 0.02 {
            continue;
        }
        let r = i.accel_fwd_mps2 - tp.accel_mps2 - bias;
        match by_grade.iter_mut().find(|g| g.0 == pitch) {
            Some(g) => {
                g.1 += r;
                g.2 += 1;
            }
            None => by_grade.push((pitch, r, 1)),
        }
    }
    let steep: Vec<&(f64, f64, usize)> = by_grade.iter().filter(|g| g.2 > 200).collect();
    assert!(steep.len() >= 3, "{by_grade:?}");
    for g in steep {
        let mean = g.1 / g.2 as f64;
        // Noise 0.06 m/s² / √200 ≈ 0.004 m/s².
        assert!(
            (mean - GRAVITY_MPS2 * g.0.sin()).abs() < 0.02,
            "pitch {}: {mean}",
            g.0
        );
    }
}

#[test]
fn odometer_scale_differs_accelerating_and_decelerating() {
    let sim = sim();
    let m = sim.scenario.odometer;
    let (mut acc, mut dec, mut wet_acc) = (Vec::new(), Vec::new(), Vec::new());
    for s in &sim.samples {
        let SensorData::Odometer(o) = s.data else {
            continue;
        };
        let tp = truth_at(s.t_meas_s);
        let q = o.speed_mps / m.quantum_mps;
        assert!((q - q.round()).abs() < 1e-6, "quantised to 0.01 km/h");
        if tp.speed_mps < 3.0 {
            continue;
        }
        let ratio = o.speed_mps / tp.speed_mps;
        if tp.wet {
            if tp.accel_mps2 > 0.5 {
                wet_acc.push(ratio);
            }
        } else if tp.accel_mps2 > m.mode_threshold_mps2 {
            acc.push(ratio);
        } else if tp.accel_mps2 < -m.mode_threshold_mps2 {
            dec.push(ratio);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(acc.len() > 50 && dec.len() > 50 && wet_acc.len() > 10);
    assert!((mean(&acc) - m.scale_accel).abs() < 0.003, "{}", mean(&acc));
    assert!((mean(&dec) - m.scale_decel).abs() < 0.003, "{}", mean(&dec));
    // Wheel spin on the wet stretch reads higher still.
    assert!(
        mean(&wet_acc) > mean(&acc) + 0.01,
        "{} vs {}",
        mean(&wet_acc),
        mean(&acc)
    );
}

#[test]
fn samples_are_in_arrival_order_and_deterministic() {
    let a = sim();
    assert!(
        a.samples
            .windows(2)
            .all(|w| w[0].t_arrival_s <= w[1].t_arrival_s)
    );
    assert!(
        a.samples
            .iter()
            .all(|s| s.t_arrival_s >= s.t_meas_s && s.is_finite())
    );
    let b = landfix_sim::simulate(&Scenario::default_scenario(), 1).unwrap();
    assert!(a.samples == b.samples && a.truth == b.truth);
}

#[test]
fn scenario_files() {
    let d = Scenario::from_toml_str(landfix_sim::DEFAULT_SCENARIO_TOML).unwrap();
    // Round trip through TOML.
    assert_eq!(Scenario::from_toml_str(&d.to_toml()).unwrap(), d);
    let typo = landfix_sim::DEFAULT_SCENARIO_TOML.replace("max_jerk_mps3", "max_jerk");
    assert!(
        Scenario::from_toml_str(&typo).is_err(),
        "unknown keys are rejected"
    );
    let bad = landfix_sim::DEFAULT_SCENARIO_TOML.replace("rate_hz = 20.0", "rate_hz = 30.0");
    let e = Scenario::from_toml_str(&bad).unwrap_err().to_string();
    assert!(e.contains("gnss.rate_hz"), "{e}");
    let neg =
        landfix_sim::DEFAULT_SCENARIO_TOML.replace("max_decel_mps2 = 3.0", "max_decel_mps2 = -3.0");
    assert!(Scenario::from_toml_str(&neg).is_err());
}
