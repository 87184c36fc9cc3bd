//! End-to-end evaluations on the shared recordings (`landfix eval-dataset`'s library; each well
//! under a second of fusion in release). They fail loudly when the data is missing.

use landfix_datasets::evaluate::{EvalDatasetOptions, comma2k19, husky, smartloc};
use landfix_datasets::{husky as husky_adapter, shared_data_dir};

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
    let husky::HuskyRun::OdometryImu(r) = run("extended_odom_imu") else {
        panic!("extended_odom_imu is not an odometry + IMU run")
    };
    let fin = r.final_position_m.expect("a valid solution");
    let e = (fin[0] - husky_adapter::RL_EXPECTED_FINAL_XY_M[0])
        .hypot(fin[1] - husky_adapter::RL_EXPECTED_FINAL_XY_M[1]);
    // Target: within robot_localization's own 1.0452 m (docs/notes/datasets.md has the figures).
    assert!(
        e < husky_adapter::RL_EXPECTED_TOLERANCE_M,
        "extended end {fin:?}, {e:.2} m off"
    );
    assert_eq!(r.final_error_vs_robot_localization_m, Some(e));
    // With GPS the fused track stays on the SBAS fixes.
    let husky::HuskyRun::Scored(m) = run("extended") else {
        panic!("extended is not a scored run")
    };
    assert!(m.horizontal_rmse_m.unwrap() < 1.0);
    assert!(ev.markdown.starts_with("# eval-dataset husky\n"));
}

#[test]
fn comma2k19_outage_median_within_one_percent() {
    let ev = comma2k19::evaluate_dir(&shared_data_dir("comma2k19-rav4-seg40"), &opts())
        .expect("comma2k19 data in ../shared/data");
    // Target: median end error ≤ 1 % of distance over the 30 s windows at 20/25/30 s, scored
    // with the estimated constant reference offset applied (the alignment caveat); as stamped
    // it is looser.
    let m = ev.report.median_by_run["extended"];
    assert!(m.median_end_error_pct_ref_offset.unwrap() <= 1.0, "{m:?}");
    assert!(m.median_end_error_pct.unwrap() <= 1.5, "{m:?}");
    let off = ev.report.reference_time_offset_s;
    assert!((0.05..0.2).contains(&off), "offset {off}");
    // 3 windows × 6 runs, named RUN@START:DUR.
    assert_eq!(ev.report.runs.len(), 18);
    assert_eq!(ev.report.outage_summary.len(), 18);
    assert!(ev.report.runs.iter().any(|r| r.name == "extended@25:30"));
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
        "spp_only",
        "spp_asymmetric",
        "extended",
        "tight",
        "spp_only_outages",
        "extended_outages",
        "tight_outages",
    ] {
        assert!(rmse(name).is_some(), "{name}");
    }
    // Target ≤ 25 m 3D (stretch 19 m).
    assert!(rmse("tight").unwrap() <= 19.0);
    assert!(rmse("tight_outages").unwrap() <= 25.0);
    // The SPP runs come last and carry only the libRSF columns.
    let v = serde_json::to_value(ev.report.runs.last().unwrap()).unwrap();
    assert_eq!(v["name"], "spp_asymmetric_outages");
    assert_eq!(v.as_object().unwrap().len(), 7);
}
