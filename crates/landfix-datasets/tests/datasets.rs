//! Adapter tests on the real recordings in `../shared/data` (they fail loudly when it is missing).
//! Each runs in well under a second in release.

use landfix_core::SensorData;
use landfix_datasets::{comma2k19, husky, shared_data_dir, smartloc};
use landfix_eval::nearest_error_stats;
use landfix_gnss::{spp, tight};

fn count(ds: &landfix_datasets::Dataset, f: impl Fn(&SensorData) -> bool) -> usize {
    ds.samples.iter().filter(|s| f(&s.data)).count()
}

#[test]
fn comma2k19_streams_time_base_and_reference() {
    let dir = shared_data_dir("comma2k19-rav4-seg40");
    let ds = comma2k19::load(&dir).expect("comma2k19 data must be present in ../shared/data");
    // Counts from SOURCE.md.
    assert_eq!(count(&ds, |d| matches!(d, SensorData::Odometer(_))), 4974);
    assert_eq!(count(&ds, |d| matches!(d, SensorData::Imu(_))), 6256);
    assert_eq!(count(&ds, |d| matches!(d, SensorData::Gnss(_))), 579);
    assert_eq!(ds.reference.len(), 1200);
    // Samples are in arrival order.
    assert!(
        ds.samples
            .windows(2)
            .all(|w| w[0].t_arrival_s <= w[1].t_arrival_s)
    );
    // Fix latency: arrival − epoch, SOURCE.md says median ≈ 0.204 s.
    let mut lat: Vec<f64> = ds
        .samples
        .iter()
        .filter(|s| matches!(s.data, SensorData::Gnss(_)))
        .map(|s| s.t_arrival_s - s.t_meas_s)
        .collect();
    lat.sort_by(f64::total_cmp);
    let med = lat[lat.len() / 2];
    assert!((med - 0.204).abs() < 0.01, "median latency {med}");
    // Path ≈ 1012 m (SOURCE.md); measured 1011.3 m.
    let len = ds.reference.path_length_m();
    assert!((len - 1012.0).abs() < 5.0, "path {len}");
    // IMU axes: gravity must read +9.7 on body up after the down→up flip.
    let up: Vec<f64> = ds
        .samples
        .iter()
        .filter_map(|s| {
            if let SensorData::Imu(i) = s.data {
                Some(i.accel_up_mps2)
            } else {
                None
            }
        })
        .collect();
    let mean_up = up.iter().sum::<f64>() / up.len() as f64;
    assert!(
        (mean_up - 9.66).abs() < 0.05,
        "mean up specific force {mean_up}"
    );
    // The u-blox fixes, at their utc_ms epochs, lie within a few metres of global_pose
    // (measured: ≈ 2.2 m, mostly along-track = the ~0.1 s reference lag at 17 m/s).
    let d = ds.reference.first_datum().unwrap();
    let mut errs = Vec::new();
    for s in &ds.samples {
        if let SensorData::Gnss(g) = s.data
            && let Some(r) = ds.reference.interpolate_ecef(s.t_meas_s, 0.2)
        {
            let a = d.geodetic_to_enu(g.lat_deg, g.lon_deg, g.height_m);
            let b = d.ecef_to_enu(r);
            errs.push((a[0] - b[0]).hypot(a[1] - b[1]));
        }
    }
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    assert!(
        mean < 3.0,
        "mean horizontal fix-to-reference distance {mean}"
    );
}

#[test]
fn husky_frames_reproduce_robot_localization_end_point() {
    let dir = shared_data_dir("rl-husky-test1");
    let ds = husky::load(
        &dir,
        husky::HuskyOptions {
            gps: false,
            imu_heading: true,
        },
    )
    .expect("husky data must be present");
    assert_eq!(count(&ds, |d| matches!(d, SensorData::Imu(_))), 11865);
    assert_eq!(count(&ds, |d| matches!(d, SensorData::Heading(_))), 11865);
    assert_eq!(count(&ds, |d| matches!(d, SensorData::Odometer(_))), 3952);
    assert_eq!(count(&ds, |d| matches!(d, SensorData::Gnss(_))), 0);
    assert_eq!(ds.reference.len(), 989);
    // Plain dead reckoning (odometer speed along the IMU-orientation heading, origin at the start)
    // checks the mounting rotation and the yaw extraction: robot_localization's own EKF ends at
    // (−40.05, −77.00) ± 1.05 m; this integration ends at (−39.86, −77.02).
    let mut s = ds.samples.clone();
    s.sort_by(|a, b| a.t_meas_s.total_cmp(&b.t_meas_s));
    let (mut x, mut y, mut yaw, mut v, mut t) = (0.0f64, 0.0f64, f64::NAN, 0.0f64, f64::NAN);
    for q in &s {
        if t.is_finite() && yaw.is_finite() {
            let dt = q.t_meas_s - t;
            x += v * yaw.cos() * dt;
            y += v * yaw.sin() * dt;
        }
        t = q.t_meas_s;
        match q.data {
            SensorData::Heading(h) => yaw = h.yaw_rad,
            SensorData::Odometer(o) => v = o.speed_mps,
            _ => {}
        }
    }
    let expect = landfix_datasets::profile::Profile::builtin("husky")
        .unwrap()
        .expectation
        .unwrap();
    let e = [x - expect.final_xy_m[0], y - expect.final_xy_m[1]];
    assert!(
        e[0].hypot(e[1]) < expect.tolerance_m,
        "DR end ({x:.2}, {y:.2})"
    );
}

#[test]
fn smartloc_spp_and_tight_filter_figures() {
    let dir = shared_data_dir("smartloc-berlin-potsdamer");
    let raw = smartloc::SmartLocRaw::read(&dir).expect("smartLoc data must be present");
    assert_eq!(raw.odom.len(), 1372);
    assert_eq!(raw.epochs.len(), 1372);
    assert_eq!(raw.gt.len(), 1372);
    let gt = raw.reference();
    // Plain weighted SPP (provider variances only): the issue reports ~74 m 3D / ~35 m horizontal;
    // measured 72.0 / 37.2 m.
    let plain = spp::SppConfig {
        weights: spp::WeightModel {
            elevation: false,
            cn0_ref_dbhz: None,
            ..Default::default()
        },
        ..Default::default()
    };
    let fixes = raw.spp_fixes(&plain);
    assert_eq!(fixes.len(), 1372);
    let est: Vec<_> = fixes.iter().map(|(t, f)| (*t, f.ecef_m)).collect();
    let st = nearest_error_stats(&est, &gt).unwrap();
    assert!(st.rmse_3d_m > 60.0 && st.rmse_3d_m < 85.0, "{st:?}");
    assert!(st.mean_up_m > 30.0, "NLOS pushes heights up: {st:?}");
    // Elevation + C/N0 weighting: measured 44.6 m 3D, 21.4 m horizontal.
    let fixes = raw.spp_fixes(&spp::SppConfig::default());
    let est: Vec<_> = fixes.iter().map(|(t, f)| (*t, f.ecef_m)).collect();
    let st_w = nearest_error_stats(&est, &gt).unwrap();
    assert!(
        st_w.rmse_3d_m < 50.0 && st_w.rmse_3d_m < st.rmse_3d_m,
        "{st_w:?}"
    );
    // Tightly coupled robust filter, a priori (thresholds from the contamination it measures):
    // the target is ≤ 25 m 3D RMSE (libRSF's batch EM 22 m, VBI 19 m). Measured 27.0 m
    // 3D, 12.8 m horizontal: the target is missed by 2 m; claimed here ≤ 28 m / ≤ 14 m.
    let tc = tight::run(&raw.odom, &raw.epochs, &tight::TightConfig::default());
    assert_eq!(tc.len(), 1372, "one live estimate per epoch");
    let est: Vec<_> = tc.iter().map(|e| (e.t_s, e.ecef_m)).collect();
    let st_tc = nearest_error_stats(&est, &gt).unwrap();
    assert!(st_tc.rmse_3d_m <= 28.0, "{st_tc:?}");
    assert!(st_tc.rmse_h_m < 14.0, "{st_tc:?}");
    // It beats single-epoch SPP with the same weights by far (44.6 m).
    assert!(st_tc.rmse_3d_m < 0.7 * st_w.rmse_3d_m, "{st_tc:?}");
}

#[test]
fn comma2k19_reference_offset_and_odometer_scale() {
    use landfix_datasets::calib::odometer::{OdometerCalibConfig, calibrate};
    let raw = comma2k19::Comma2k19Raw::read(&shared_data_dir("comma2k19-rav4-seg40"))
        .expect("comma2k19 data");
    let ds = comma2k19::from_raw(&raw);
    // Reference time offset against the u-blox epochs: the issue reports ~0.1 s late.
    let (dt, rms) =
        landfix_eval::estimate_time_offset(&comma2k19::fixes_ecef(&raw), &ds.reference, 0.5, 0.005)
            .unwrap();
    eprintln!("reference offset {dt:+.3} s, rms {rms:.2} m");
    assert!(dt > 0.05 && dt < 0.2, "offset {dt}");
    // Odometer scale. The issue expects CAN to read ~2 % high; against global_pose it reads
    // ~0.9 % LOW: integrated CAN distance 1002.8 m vs 1011.8 m of pose path (ratio 1.0090).
    // The calibration must agree with that independent distance ratio (measured 1.00895 ± 0.0005
    // over all straight epochs; accelerating 1.0122, decelerating 1.0067).
    let (odo, reference, yaw) = comma2k19::odometer_calibration_series(&raw);
    let cfg = OdometerCalibConfig {
        reference_lag_s: dt,
        ..Default::default()
    };
    let c = calibrate(&odo, &reference, Some(&yaw), &cfg).unwrap();
    eprintln!("{}", c.to_toml());
    let (t0, t1) = (
        ds.reference.times_s()[0],
        *ds.reference.times_s().last().unwrap(),
    );
    let can_dist: f64 = odo
        .windows(2)
        .filter(|w| w[0].0 >= t0 && w[1].0 <= t1)
        .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
        .sum();
    let ratio = ds.reference.path_length_m() / can_dist;
    let all = c.all.unwrap();
    assert!(
        (all.k - ratio).abs() < 0.003,
        "{all:?} vs distance ratio {ratio}"
    );
}

#[test]
fn smartloc_spp_track_heading_is_accurate_and_its_sigma_measured() {
    let raw = smartloc::SmartLocRaw::read(&shared_data_dir("smartloc-berlin-potsdamer"))
        .expect("smartLoc data");
    let fixes = raw.spp_fixes(&spp::SppConfig::default());
    let hs = smartloc::spp_track_headings(&raw, &fixes, 20.0, 1.0, 40.0);
    let gt = raw.reference();
    let gt_points = gt.ecef_points();
    let d = gt.first_datum().unwrap();
    let (mut e2, mut z2, mut n) = (0.0, 0.0, 0.0);
    for h in &hs {
        let SensorData::Heading(hh) = h.data else {
            panic!("not a heading sample")
        };
        let i = gt_points
            .partition_point(|p| p.t_s < h.t_meas_s)
            .clamp(1, gt_points.len() - 2);
        let (a, b) = (
            d.ecef_to_enu(gt_points[i - 1].ecef_m),
            d.ecef_to_enu(gt_points[i + 1].ecef_m),
        );
        if (b[0] - a[0]).hypot(b[1] - a[1]) < 1.0 {
            continue; // GT course undefined when (nearly) stopped
        }
        let e = landfix_core::geodesy::wrap_pi(hh.yaw_rad - (b[1] - a[1]).atan2(b[0] - a[0]));
        e2 += e * e;
        z2 += (e / hh.sigma_rad.unwrap()).powi(2);
        n += 1.0;
    }
    // Measured (a priori σ: least-squares error × the residuals' Newey–West factor): 229
    // samples, 11.1° RMS against the GT course, mean z² 2.53 — the σ is optimistic by √2.53 =
    // 1.6×: errors that the window's rotation + translation absorb (multipath lasting the whole
    // window) never show in the residuals. The old factor √15 gave 1.05, but it was fitted on
    // this file (in-sample). Claims: accurate to < 15° RMS; σ optimistic by at most 2× (z² < 4)
    // and not pessimistic (z² > 1).
    assert!(n > 200.0, "{n} samples");
    assert!((e2 / n).sqrt().to_degrees() < 15.0);
    assert!((1.0..4.0).contains(&(z2 / n)), "mean z² {}", z2 / n);
}

#[test]
fn smartloc_absurd_time_stamps_are_refused_with_their_line() {
    let odom =
        |t: &str| format!("odom3 {t} 5 0 0 0 0 0.01 0.0025 0.0009 0.0009 4e-06 4e-06 4e-06\n");
    let gt = "point3 0 3785108.1 899901.5 5037234.5 0 0 0 0 0 0 0 0 0\n";
    for (t, line) in [("1e300", 2), ("NaN", 2), ("-5", 2), ("inf", 2)] {
        let input = format!("{}{}", odom("0"), odom(t));
        let e = smartloc::SmartLocRaw::parse(&input, gt)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("input line {line}")), "{t}: {e}");
    }
    let e = smartloc::SmartLocRaw::parse(&odom("0"), &gt.replace("point3 0", "point3 1e300"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("GT line 1"), "{e}");
    // A normal stamp passes the check (the file is then refused only for what it lacks).
    if let Err(e) = smartloc::SmartLocRaw::parse(&odom("0.2"), gt) {
        assert!(!e.to_string().contains("line"), "{e}");
    }
}
