//! Issue 11 (hostile input), the estimator's part: implausible time, output gaps, implausible
//! samples counted per sensor, every config key range-checked, the re-acquisition blend.

mod common;

use common::*;
use landfix_core::config::{Config, DEFAULT_CONFIG_TOML};
use landfix_core::engine::{Engine, run};
use landfix_core::{
    GnssDop, GnssFix, OdometerSpeed, RejectCounts, Sample, SensorData, Solution, Status,
};

fn drive(dur_s: f64) -> (Vec<Truth>, Vec<Sample>) {
    let tr = truth(&[seg(5.0, 10.0, 0.0), seg(dur_s - 5.0, 10.0, 0.0)], 0.0);
    let s = samples(&tr, &Noise::realistic(), 7, |_| false);
    (tr, s)
}

fn run_all(samples: &[Sample]) -> Vec<Solution> {
    run(&Config::default(), samples).unwrap()
}

fn shifted(samples: &[Sample], dt: f64) -> Vec<Sample> {
    samples
        .iter()
        .map(|s| Sample {
            t_meas_s: s.t_meas_s + dt,
            t_arrival_s: s.t_arrival_s + dt,
            data: s.data,
        })
        .collect()
}

#[test]
fn one_hour_gap_restarts_the_grid_with_one_invalid_marker() {
    let (_, s) = drive(20.0);
    let mut all = s.clone();
    all.extend(shifted(&s, 3600.0));
    let sols = run_all(&all);
    // 2 × 20 s at 100 Hz and a few more; today: 362 000 rows.
    assert!(sols.len() < 4010, "{} solutions", sols.len());
    let last = sols.last().unwrap();
    assert_eq!(last.rejected.output_gaps, 1, "{}", last.rejected);
    let i = sols.iter().position(|s| s.t_s > 1000.0).unwrap();
    let gap = sols[i].t_s - sols[i - 1].t_s;
    assert!(gap > 3500.0, "the grid jumped {gap} s");
    assert_eq!(sols[i].status, Status::Invalid, "gap marker: {:?}", sols[i]);
    // The position was not dead-reckoned over the hour at 10 m/s (36 km): it stayed put, with
    // an honest σ, until GNSS re-acquired.
    assert!(sols[i].sigma_east_m > 1000.0, "{:?}", sols[i]);
    assert!(
        last.status == Status::GpsAided,
        "recovered after the gap: {last:?}"
    );
}

#[test]
fn one_stray_time_stamp_is_rejected_and_changes_nothing_else() {
    let (_, s) = drive(30.0);
    let clean = run_all(&s);
    let mut hostile = s.clone();
    let k = hostile.len() / 3;
    let t = hostile[k].t_arrival_s;
    hostile.insert(
        k,
        Sample::at(
            t + 5_000.0,
            SensorData::Odometer(OdometerSpeed { speed_mps: 10.0 }),
        ),
    );
    let sols = run_all(&hostile);
    assert_eq!(sols.len(), clean.len());
    let last = sols.last().unwrap();
    assert_eq!(last.rejected.time_jump, 1, "{}", last.rejected);
    for (a, b) in sols.iter().zip(&clean) {
        assert_eq!(
            (a.t_s, a.east_m, a.north_m, a.status),
            (b.t_s, b.east_m, b.north_m, b.status)
        );
    }
}

#[test]
fn extreme_times_are_rejected_not_gridded() {
    let (_, s) = drive(10.0);
    let mut e = Engine::new(&Config::default()).unwrap();
    let mut out = Vec::new();
    for (i, x) in s.iter().enumerate() {
        e.push_ref(x, &mut out);
        if i == 100 {
            for t in [1e308, -1e308, 1e11, -1e11] {
                let odo = SensorData::Odometer(OdometerSpeed { speed_mps: 1.0 });
                e.push(Sample::at(t, odo), &mut out);
                e.push(
                    Sample {
                        t_meas_s: t,
                        t_arrival_s: x.t_arrival_s,
                        data: odo,
                    },
                    &mut out,
                );
            }
        }
    }
    e.finish(&mut out);
    assert!(out.len() < 1010, "{}", out.len());
    let r = e.rejected();
    // Every one counted: |t| > 1e10 s (time jump) or measured in the future (bad time).
    assert_eq!(r.time_jump + r.bad_time, 8, "{r}");
}

#[test]
fn a_confirmed_forward_jump_of_the_time_axis_is_followed() {
    // A real restart of the clock (+1e6 s): the first sample after it is rejected, the next
    // confirms it; the output does not fill the 11 days in between.
    let (_, s) = drive(20.0);
    let mut all = s.clone();
    all.extend(shifted(&s, 1e6));
    let sols = run_all(&all);
    assert!(sols.len() < 4010, "{}", sols.len());
    let last = sols.last().unwrap();
    assert_eq!(last.rejected.time_jump, 1, "{}", last.rejected);
    assert!(
        last.t_s > 1e6 + 19.0 && last.status == Status::GpsAided,
        "{last:?}"
    );
}

#[test]
fn implausible_samples_are_counted_per_sensor() {
    let (_, s) = drive(10.0);
    let mut all = s.clone();
    let gnss = |f: fn(&mut GnssFix)| {
        let (lat, lon, h) =
            landfix_core::geodesy::Datum::new(LAT0, LON0, 10.0).enu_to_geodetic([50.0, 0.0, 0.0]);
        let mut g = GnssFix::position(lat, lon, h);
        f(&mut g);
        Sample::at(5.0, SensorData::Gnss(g))
    };
    let bad = [
        gnss(|g| g.course_deg = Some(720.0)),
        gnss(|g| g.pdop = Some(0.0)),
        gnss(|g| g.pdop = Some(-5.0)),
        gnss(|g| g.lat_deg = 1e308),
        gnss(|g| g.height_m = 1e308),
        Sample::at(
            5.0,
            SensorData::Dop(GnssDop {
                pdop: 0.0,
                hdop: None,
            }),
        ),
        Sample::at(
            5.0,
            SensorData::Dop(GnssDop {
                pdop: -5.0,
                hdop: None,
            }),
        ),
        Sample::at(
            5.0,
            SensorData::Odometer(OdometerSpeed { speed_mps: 300.0 }),
        ),
        Sample::at(
            5.0,
            SensorData::Odometer(OdometerSpeed { speed_mps: 1e308 }),
        ),
    ];
    let k = all.iter().position(|x| x.t_arrival_s >= 5.0).unwrap();
    for b in bad {
        all.insert(k, b);
    }
    let sols = run_all(&all);
    let r: RejectCounts = sols.last().unwrap().rejected;
    assert_eq!(r.implausible, 9, "{r}");
    assert_eq!((r.implausible_gnss, r.implausible_odometer), (7, 2), "{r}");
    let text = r.to_string();
    for word in [
        "9 implausible",
        "gnss 7",
        "odometer 2",
        "too late",
        "time jumps",
    ] {
        assert!(text.contains(word), "{word:?} missing in {text}");
    }
}

/// Every numeric key of the documented default file, set to NaN, ±1e308 and 0 where 0 is not
/// physical: rejected, naming the key.
#[test]
fn every_numeric_config_key_is_range_checked() {
    let mut table = String::new();
    let mut checked = 0;
    for line in DEFAULT_CONFIG_TOML.lines() {
        let code = line.split('#').next().unwrap().trim();
        if code.starts_with('[') && !code.starts_with("[[") {
            table = code.trim_matches(|c| c == '[' || c == ']').to_string();
            continue;
        }
        let Some((key, value)) = code.split_once('=') else {
            continue;
        };
        let (key, value) = (key.trim(), value.trim());
        if value.parse::<f64>().is_err() {
            continue; // strings, booleans, matrices (checked as SPD, tested in config/tests.rs)
        }
        let integer = !value.contains('.');
        let bad: &[&str] = if integer {
            &["0", "4294967295"]
        } else {
            &["nan", "1e308", "-1e308", "inf"]
        };
        for b in bad {
            let text = format!("[{table}]\n{key} = {b}\n");
            let Err(err) = Config::from_toml_str(&text) else {
                panic!("{table}.{key} = {b} accepted");
            };
            let msg = err.to_string();
            assert!(msg.contains(key), "{table}.{key} = {b}: {msg}");
            checked += 1;
        }
    }
    assert!(checked > 150, "{checked} checked");
}

#[test]
fn the_issues_config_values_are_rejected() {
    for (text, key) in [
        (
            "[odometer]\nscale_cruising = nan",
            "odometer.scale_cruising",
        ),
        (
            "[odometer]\nscale_cruising = 0.0",
            "odometer.scale_cruising",
        ),
        (
            "[odometer]\nscale_cruising = -1.0",
            "odometer.scale_cruising",
        ),
        (
            "[odometer]\nscale_cruising = 1e308",
            "odometer.scale_cruising",
        ),
        ("[gnss]\nsigma_uere_m = 1e308", "gnss.sigma_uere_m"),
        ("[gnss]\nsigma_uere_m = 1e-300", "gnss.sigma_uere_m"),
        (
            "[speed]\nmax_accel_change_mps2 = 1e308",
            "speed.max_accel_change_mps2",
        ),
        ("[engine]\nhistory_s = 0.0", "engine.history_s"),
        (
            "[heading]\nmax_consecutive_rejections = 0",
            "heading.max_consecutive_rejections",
        ),
        (
            "[engine]\nmax_output_gap_s = 0.001",
            "engine.max_output_gap_s",
        ),
    ] {
        let msg = Config::from_toml_str(text).unwrap_err().to_string();
        assert!(msg.contains(key), "{text}: {msg}");
    }
}

#[test]
fn without_odometer_the_output_follows_a_consistent_gnss_track() {
    // 60 s at 10 m/s East; the odometer is missing. Today the output crept at blend_rate
    // (59.8 m at t = 60 s) while GNSS said 600 m.
    let tr = truth(&[seg(1.0, 10.0, 0.0), seg(59.0, 10.0, 0.0)], 0.0);
    let s: Vec<Sample> = samples(&tr, &Noise::realistic(), 11, |_| false)
        .into_iter()
        .filter(|x| !matches!(x.data, SensorData::Odometer(_)))
        .collect();
    let sols = run_all(&s);
    let at60 = sols.iter().rev().find(|x| x.t_s <= 60.0).unwrap();
    let t = truth_at(&tr, at60.t_s);
    let (e, n) = enu_of(at60.lat_deg, at60.lon_deg);
    let err = (e - t.e_m).hypot(n - t.n_m);
    assert!(
        err < 20.0,
        "output {e:.1} m east vs truth {:.1} m: {err:.1} m off",
        t.e_m
    );
    // Once the IMU-only speed is out of date, no output is held far from the GNSS track.
    let worst = sols
        .iter()
        .filter(|x| x.t_s > 10.0)
        .map(|x| {
            let (e, n) = enu_of(x.lat_deg, x.lon_deg);
            let t = truth_at(&tr, x.t_s);
            (e - t.e_m).hypot(n - t.n_m)
        })
        .fold(0.0, f64::max);
    assert!(worst < 20.0, "worst {worst:.1} m after 10 s");
}

mod props {
    use super::*;
    use proptest::prelude::*;

    /// A step of the stream's clock: mostly normal, sometimes a jump, sometimes an absurd stamp
    /// on one sample only.
    #[derive(Debug, Clone, Copy)]
    enum Step {
        Normal(f64),
        Jump(f64),
        Absurd(f64),
    }

    fn step() -> impl Strategy<Value = Step> {
        prop_oneof![
            40 => (0.0f64..0.05).prop_map(Step::Normal),
            1 => prop_oneof![Just(1e6), Just(3600.0), Just(6.0), Just(-1e6), Just(-30.0)]
                .prop_map(Step::Jump),
            1 => prop_oneof![
                Just(1e308), Just(-1e308), Just(f64::NAN), Just(f64::INFINITY), Just(1e11)
            ]
            .prop_map(Step::Absurd),
        ]
    }

    fn data(k: usize) -> SensorData {
        let (lat, lon, h) = landfix_core::geodesy::Datum::new(LAT0, LON0, 10.0)
            .enu_to_geodetic([k as f64, 0.0, 0.0]);
        match k % 4 {
            0 => SensorData::Gnss(GnssFix::position(lat, lon, h)),
            1 => SensorData::Imu(landfix_core::ImuSample::planar(0.1, 0.01)),
            2 => SensorData::Fog(landfix_core::FogAngle {
                angle_rad: 0.001 * k as f64,
            }),
            _ => SensorData::Odometer(OdometerSpeed { speed_mps: 5.0 }),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        #[test]
        fn extreme_times_never_panic_and_output_stays_bounded(
            steps in prop::collection::vec((step(), 0.0f64..0.3), 1..600),
        ) {
            let cfg = Config::default();
            let mut e = Engine::new(&cfg).unwrap();
            let mut out = Vec::new();
            let (mut t, mut normal_s, mut jumps) = (0.0f64, 0.0f64, 0usize);
            for (k, (st, lat)) in steps.iter().enumerate() {
                let tm = match *st {
                    Step::Normal(dt) => { t += dt; normal_s += dt; t }
                    Step::Jump(dt) => { t += dt; jumps += 1; t }
                    Step::Absurd(v) => { jumps += 1; v }
                };
                e.push(Sample { t_meas_s: tm, t_arrival_s: tm + lat, data: data(k) }, &mut out);
                prop_assert!(out.len() < 1_000_000);
            }
            e.finish(&mut out);
            let period = 1.0 / cfg.engine.output_rate_hz;
            let per_event = cfg.engine.max_output_gap_s / period + 2.0;
            let bound = normal_s / period + (jumps as f64 + 2.0) * per_event;
            prop_assert!((out.len() as f64) <= bound, "{} rows > {bound}", out.len());
            for w in out.windows(2) {
                prop_assert!(w[1].t_s > w[0].t_s, "{} then {}", w[0].t_s, w[1].t_s);
            }
            for s in &out {
                prop_assert!(s.status == Status::Invalid || s.is_finite(), "{s:?}");
            }
        }
    }
}

#[test]
fn a_stray_first_time_stamp_does_not_set_the_clock() {
    // The first sample of a log is stamped +5000 s (or −5000 s), the rest is a normal drive: it
    // is dropped as a time jump and the drive comes out as without it.
    let (_, s) = drive(30.0);
    let clean = run_all(&s);
    for dt in [5_000.0, -5_000.0] {
        let mut hostile = vec![Sample::at(
            s[0].t_arrival_s + dt,
            SensorData::Odometer(OdometerSpeed { speed_mps: 10.0 }),
        )];
        hostile.extend_from_slice(&s);
        let sols = run_all(&hostile);
        let last = sols.last().unwrap();
        assert_eq!(last.rejected.time_jump, 1, "{dt}: {}", last.rejected);
        assert_eq!(sols.len(), clean.len(), "{dt}");
        for (a, b) in sols.iter().zip(&clean) {
            assert_eq!(
                (a.t_s, a.east_m, a.north_m, a.status),
                (b.t_s, b.east_m, b.north_m, b.status),
                "{dt}"
            );
        }
    }
}
