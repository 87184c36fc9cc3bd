//! End-to-end evaluations on the shared recordings (`landfix eval-dataset`'s library; each well
//! under a second of fusion in release). They fail loudly when the data is missing.

use landfix_datasets::evaluate::{EvalDatasetOptions, comma2k19, husky, smartloc};
use landfix_datasets::profile::Profile;
use landfix_datasets::shared_data_dir;

fn opts() -> EvalDatasetOptions {
    EvalDatasetOptions {
        calibrate: true,
        ..Default::default()
    }
}

#[test]
fn husky_odometry_imu_end_point_matches_robot_localization() {
    let ev = husky::evaluate_dir(&shared_data_dir("rl-husky-test1"), &opts())
        .expect("husky data in ../shared/data");
    let run = |name: &str| {
        ev.report
            .runs
            .iter()
            .find(|r| r.name() == name)
            .unwrap_or_else(|| panic!("no run {name}"))
    };
    let expect = Profile::builtin("husky").unwrap().expectation.unwrap();
    let end_error = |name: &str| {
        let husky::HuskyRun::OdometryImu(r) = run(name) else {
            panic!("{name} is not an odometry + IMU run")
        };
        let fin = r.final_position_m.expect("a valid solution");
        let e = (fin[0] - expect.final_xy_m[0]).hypot(fin[1] - expect.final_xy_m[1]);
        assert_eq!(r.final_error_vs_robot_localization_m, Some(e));
        e
    };
    // In-sample (accelerometer variance measured on this bag): within robot_localization's own
    // 1.0452 m (measured 0.51 m).
    let e = end_error("extended_odom_imu/in_sample");
    assert!(e < expect.tolerance_m, "in-sample end {e:.2} m off");
    // A priori (defaults for an Xsens in a car, whose accelerometer variance is 84× too small for
    // this IMU): the online accelerometer-noise estimate brings the end from 12.98 m (without
    // it) to 1.50 m — robot_localization's 1.05 m is missed by 0.45 m (docs/datasets.md). The
    // bound is a regression guard at 1.5× the measured figure, 8× below the unlearnt one.
    let e = end_error("extended_odom_imu/a_priori");
    assert!(e < 2.25, "a priori end {e:.2} m off");
    // With GPS the fused track stays on the SBAS fixes.
    let husky::HuskyRun::Scored(m) = run("extended/a_priori") else {
        panic!("extended is not a scored run")
    };
    assert!(m.horizontal_rmse_m.unwrap() < 1.0);
    assert!(ev.markdown.starts_with("# eval-dataset husky\n"));
}

#[test]
fn comma2k19_outage_median_within_one_percent() {
    let ev = comma2k19::evaluate_dir(&shared_data_dir("comma2k19-rav4-seg40"), &opts())
        .expect("comma2k19 data in ../shared/data");
    // Target: cross-validated median end error ≤ 1 % of distance over the 30 s windows at
    // 20/25/30 s (calibrated on the segment outside each window ± 2 s; measured 0.75 % as
    // stamped, 0.46 % with the reference offset applied).
    let m = ev.report.median_by_run["extended/cross_validated"];
    assert!(m.median_end_error_pct.unwrap() <= 1.0, "{m:?}");
    assert!(m.median_end_error_pct_ref_offset.unwrap() <= 1.0, "{m:?}");
    // The same target a priori (defaults, mount from the data before the window; the speed
    // filter's accelerometer noise learnt online): measured 0.76 % / 0.47 % (5.53 % without the
    // accelerometer estimate: the default R_aa is 140× below this phone's).
    let a = ev.report.median_by_run["extended/a_priori"];
    assert!(a.median_end_error_pct.unwrap() <= 1.0, "{a:?}");
    assert!(a.median_end_error_pct_ref_offset.unwrap() <= 1.0, "{a:?}");
    let off = ev.report.reference_time_offset_s;
    assert!((0.05..0.2).contains(&off), "offset {off}");
    // 3 windows × 3 protocols × 6 runs, named RUN@START:DUR/LABEL.
    assert_eq!(ev.report.runs.len(), 54);
    assert_eq!(ev.report.outage_summary.len(), 54);
    for label in ["a_priori", "cross_validated", "in_sample"] {
        let name = format!("extended@25:30/{label}");
        assert!(ev.report.runs.iter().any(|r| r.name == name), "{name}");
    }
}

#[test]
fn smartloc_report_has_librsf_rmse_for_every_run_kind() {
    let ev = smartloc::evaluate_dir(&shared_data_dir("smartloc-berlin-potsdamer"), &opts())
        .expect("smartLoc data in ../shared/data");
    let rmse = |name: &str| {
        ev.report
            .runs
            .iter()
            .find(|r| r.name() == name)
            .unwrap_or_else(|| panic!("no run {name}"))
            .librsf
            .rmse_3d_m
    };
    for name in [
        "spp_only/a_priori",
        "spp_asymmetric/in_sample",
        "extended/a_priori",
        "tight/a_priori",
        "tight/in_sample",
        "spp_only_outages/a_priori",
        "extended_outages/a_priori",
        "tight_outages/a_priori",
    ] {
        assert!(rmse(name).is_some(), "{name}");
    }
    // A priori (k₊ of least one-sided MSE from the contamination, scale and information
    // measured online, crate::robust): measured 17.3 m without and 20.1 m with outages; the
    // claim is the target, ≤ 25 m (libRSF's batch optimisers: 22 m EM, 19 m VBI).
    // In-sample (k₊ = 0.1σ from the sweep on this file): 13.1 m.
    assert!(rmse("tight/a_priori").unwrap() <= 25.0);
    assert!(rmse("tight_outages/a_priori").unwrap() <= 25.0);
    assert!(rmse("tight/in_sample").unwrap() <= 19.0);
    // Issue 22 §3: the loose filter is not worse than its own input horizontally. Measured
    // (a priori) 17.0 m against the SPP fixes' 21.4 m, after the SPP-track heading samples
    // were made one per window (overlapping windows counted each fix 20 times; was 27.5 m).
    let rmse_h = |name: &str| {
        ev.report
            .runs
            .iter()
            .find(|r| r.name() == name)
            .and_then(|r| r.librsf.rmse_h_m)
            .unwrap_or_else(|| panic!("no horizontal RMSE for {name}"))
    };
    assert!(
        rmse_h("extended/a_priori") <= rmse_h("spp_only/a_priori"),
        "extended {} m vs its SPP input {} m",
        rmse_h("extended/a_priori"),
        rmse_h("spp_only/a_priori")
    );
    // Issue 22 §3: the tight filter's σ is honest (NEES in the 95 % band ≥ 0.8), with every
    // range variance's serial-correlation factor measured from its innovations
    // (landfix_gnss::serial; the estimate is unchanged). Measured 0.956 without and 0.919 with
    // outages (before: 0.519 / 0.628).
    let nees = |name: &str| {
        ev.report
            .runs
            .iter()
            .find(|r| r.name() == name)
            .and_then(|r| match &r.metrics {
                smartloc::SmartlocMetrics::Scored(m) => m.nees_in_band_fraction,
                smartloc::SmartlocMetrics::NameOnly { .. } => None,
            })
            .unwrap_or_else(|| panic!("no NEES for {name}"))
    };
    assert!(nees("tight/a_priori") >= 0.8, "{}", nees("tight/a_priori"));
    assert!(
        nees("tight_outages/a_priori") >= 0.8,
        "{}",
        nees("tight_outages/a_priori")
    );
    // Issue 22 §3, one-sided NLOS model (TightConfig::delay_threshold_base_sigma: the delay
    // threshold in units of each range's base σ, so smaller in σ at low elevation / low C/N0):
    // the target, 3D ≤ 12 m, a priori. Measured 9.5 m (was 17.3 m); with 30 s outages
    // every 60 s 12.1 m (was 20.1 m). And the height bias one-sided delays cause is no longer
    // the largest error: |mean up| ≤ the horizontal RMSE, measured +3.7 m vs 8.3 m without and
    // +3.8 m vs 11.1 m with outages (before: +15.5 m vs 7.2 m, +16.5 m vs 11.0 m).
    assert!(
        rmse("tight/a_priori").unwrap() <= 12.0,
        "{:?}",
        rmse("tight/a_priori")
    );
    for name in ["tight/a_priori", "tight_outages/a_priori"] {
        let up = ev
            .report
            .runs
            .iter()
            .find(|r| r.name() == name)
            .and_then(|r| r.librsf.mean_up_m)
            .unwrap_or_else(|| panic!("no mean up error for {name}"));
        assert!(
            up.abs() <= rmse_h(name),
            "{name}: up {up} m vs {} m",
            rmse_h(name)
        );
    }
    // The sensitivity table: smaller fixed k₊, smaller error on this file (in-sample).
    let s = &ev.report.tight_sensitivity_in_sample;
    assert_eq!(s.len(), 7);
    assert!(s.first().unwrap().rmse_3d_m > s.last().unwrap().rmse_3d_m);
    // The SPP runs come last and carry only the libRSF columns.
    let v = serde_json::to_value(ev.report.runs.last().unwrap()).unwrap();
    assert_eq!(v["name"], "spp_asymmetric_outages/in_sample");
    assert_eq!(v.as_object().unwrap().len(), 7);
}
