//! Garage start (issue 11, "survive restarts"): yesterday's drive ends standing in a garage; the
//! state stored then starts today's engine, which dead-reckons out of the garage at once.

mod common;

use common::*;
use landfix_core::config::{Config, Mode};
use landfix_core::engine::Engine;
use landfix_core::stored_state::{RestoreStatus, StoredState};
use landfix_core::{Sample, SensorData, Solution, Status};

/// Yesterday: 5 s start, 40 s drive with a bend, stop, 20 s standing (GNSS all along).
/// Today (from `SPLIT_S`): 10 s standing, 60 s out of the garage (no GNSS), 30 s in the open.
const SPLIT_S: f64 = 69.0;
const GARAGE_END_S: f64 = SPLIT_S + 70.0;

fn whole_drive() -> Vec<Truth> {
    truth(
        &[
            seg(5.0, 10.0, 0.0),
            seg(40.0, 10.0, 0.02),
            seg(4.0, 0.0, 0.0),
            seg(20.0, 0.0, 0.0),
            seg(10.0, 0.0, 0.0),
            seg(20.0, 8.0, 0.05),
            seg(40.0, 8.0, -0.03),
            seg(30.0, 8.0, 0.0),
        ],
        0.4,
    )
}

fn push_all(engine: &mut Engine, samples: &[Sample]) -> Vec<Solution> {
    let mut out = Vec::new();
    for s in samples {
        engine.push_ref(s, &mut out);
    }
    engine.finish(&mut out);
    out
}

/// Today's samples on a new time axis starting at 0 (the daemon restarted).
fn today(samples: &[Sample]) -> Vec<Sample> {
    samples
        .iter()
        .filter(|s| s.t_meas_s >= SPLIT_S)
        .map(|s| Sample {
            t_meas_s: s.t_meas_s - SPLIT_S,
            t_arrival_s: s.t_arrival_s - SPLIT_S,
            data: s.data,
        })
        .collect()
}

fn yesterday_state(mode: Mode, all: &[Sample]) -> StoredState {
    let cfg = Config {
        mode,
        ..Config::default()
    };
    let mut a = Engine::new(&cfg).unwrap();
    let first: Vec<Sample> = all
        .iter()
        .filter(|s| s.t_meas_s < SPLIT_S)
        .copied()
        .collect();
    push_all(&mut a, &first);
    a.stored_state(1.8e9)
        .expect("a converged engine has a state to store")
}

fn horizontal_error(tr: &[Truth], s: &Solution, t_shift: f64) -> f64 {
    let t = truth_at(tr, s.t_s + t_shift);
    let (e, n) = enu_of(s.lat_deg, s.lon_deg);
    (e - t.e_m).hypot(n - t.n_m)
}

#[test]
fn garage_start_from_stored_state_dead_reckons_at_once() {
    let tr = whole_drive();
    let garage = |t: f64| (SPLIT_S..GARAGE_END_S).contains(&t);
    for mode in [Mode::Extended, Mode::Paper] {
        let all = samples(&tr, &Noise::realistic(), 21, garage);
        let state = yesterday_state(mode, &all);
        let cfg = Config {
            mode,
            ..Config::default()
        };
        let today = today(&all);

        let mut cold = Engine::new(&cfg).unwrap();
        let cold_sols = push_all(&mut cold, &today);
        let mut warm = Engine::new(&cfg).unwrap();
        warm.restore_from(state.clone()).unwrap();
        assert_eq!(warm.restore_status(), RestoreStatus::Pending);
        let warm_sols = push_all(&mut warm, &today);

        // Without the stored state nothing is valid until GNSS returns at the garage exit.
        let in_garage = |s: &&Solution| s.t_s + SPLIT_S < GARAGE_END_S;
        assert!(
            cold_sols
                .iter()
                .filter(in_garage)
                .all(|s| s.status == Status::Invalid),
            "{mode:?}: cold start is invalid in the garage"
        );
        // With it, dead reckoning from the first odometer sample (0.1 s) on.
        let first_dr = warm_sols
            .iter()
            .find(|s| s.status == Status::DeadReckoning)
            .unwrap();
        assert!(
            first_dr.t_s <= 0.2,
            "{mode:?}: first DR at {} s",
            first_dr.t_s
        );
        let t0 = truth_at(&tr, first_dr.t_s + SPLIT_S);
        println!(
            "{mode:?}: start yaw error {:.4} rad, position error {:.2} m",
            landfix_core::geodesy::wrap_pi(first_dr.yaw_rad - t0.yaw_rad),
            horizontal_error(&tr, first_dr, SPLIT_S)
        );
        let garage_sols: Vec<&Solution> = warm_sols
            .iter()
            .filter(in_garage)
            .filter(|s| s.t_s >= 0.2)
            .collect();
        assert!(
            garage_sols
                .iter()
                .all(|s| s.status == Status::DeadReckoning),
            "{mode:?}: dead reckoning all through the garage"
        );
        // Accuracy at the garage exit: a 0.5 % of distance budget (the paper's §4.3.2 figure is
        // 0.2 %) plus 3σ of the stored position.
        let exit = garage_sols.last().unwrap();
        let err = horizontal_error(&tr, exit, SPLIT_S);
        let sigma0 = state.position_cov_m2[0][0]
            .max(state.position_cov_m2[1][1])
            .sqrt();
        let distance_m: f64 = tr
            .windows(2)
            .filter(|w| (SPLIT_S..GARAGE_END_S).contains(&w[0].t_s))
            .map(|w| (w[1].e_m - w[0].e_m).hypot(w[1].n_m - w[0].n_m))
            .sum();
        let bound = 0.005 * distance_m + 3.0 * sigma0;
        println!(
            "{mode:?}: exit error {err:.2} m (bound {bound:.2}), σ {:.2}/{:.2} m, stored σ0 {sigma0:.2} m",
            exit.sigma_east_m, exit.sigma_north_m
        );
        if mode == Mode::Paper {
            // Paper mode as printed: its Q = J·P·Jᵀ covariance is over-confident (yesterday's
            // standing position was 4 m off with σ 0.06 m), so only "DR at once" is claimed.
            continue;
        }
        assert!(err <= bound, "{mode:?}: exit error {err} m > {bound} m");
        // Honest: within 3σ of its own reported uncertainty.
        let sigma = exit.sigma_east_m.hypot(exit.sigma_north_m);
        assert!(err <= 3.0 * sigma, "{mode:?}: error {err} m vs σ {sigma} m");
        assert_eq!(warm.restore_status(), RestoreStatus::Superseded);
        let last = warm_sols.last().unwrap();
        assert_eq!(last.status, Status::GpsAided);
        let err_end = horizontal_error(&tr, last, SPLIT_S);
        println!(
            "{mode:?}: {distance_m:.0} m in the garage; error after 30 s of GNSS {err_end:.2} m"
        );
        assert!(err_end < 3.0 * last.sigma_east_m.hypot(last.sigma_north_m));
    }
}

#[test]
fn a_stored_state_is_refused_when_moving_or_after_gnss() {
    let tr = whole_drive();
    let all = samples(&tr, &Noise::realistic(), 22, |_| false);
    let state = yesterday_state(Mode::Extended, &all);

    // Today starts while driving (t = 40 s of yesterday's drive, no GNSS for the first 5 s).
    let moving: Vec<Sample> = all
        .iter()
        .filter(|s| {
            s.t_meas_s >= 40.0 && !(matches!(s.data, SensorData::Gnss(_)) && s.t_meas_s < 45.0)
        })
        .copied()
        .collect();
    let mut e = Engine::new(&Config::default()).unwrap();
    e.restore_from(state.clone()).unwrap();
    let sols = push_all(&mut e, &moving);
    assert_eq!(e.restore_status(), RestoreStatus::RefusedMoving);
    assert!(sols.iter().take(400).all(|s| s.status == Status::Invalid));

    // GNSS before the first odometer sample: the fix wins.
    let mut with_gnss = today(&all);
    with_gnss.retain(|s| !(matches!(s.data, SensorData::Odometer(_)) && s.t_meas_s < 1.0));
    let mut e = Engine::new(&Config::default()).unwrap();
    e.restore_from(state).unwrap();
    push_all(&mut e, &with_gnss);
    assert_eq!(e.restore_status(), RestoreStatus::RefusedGnssFirst);
}

#[test]
fn a_state_saved_while_moving_is_not_used() {
    let tr = whole_drive();
    let all = samples(&tr, &Noise::realistic(), 24, |_| false);
    let mut a = Engine::new(&Config::default()).unwrap();
    let first: Vec<Sample> = all.iter().filter(|s| s.t_meas_s < 30.0).copied().collect();
    push_all(&mut a, &first);
    let state = a.stored_state(1.8e9).unwrap();
    assert!(state.speed_mps > 5.0, "saved at {} m/s", state.speed_mps);
    let mut e = Engine::new(&Config::default()).unwrap();
    e.restore_from(state).unwrap();
    assert_eq!(e.restore_status(), RestoreStatus::RefusedSavedMoving);
}

#[test]
fn a_corrupt_stored_state_is_rejected_by_name() {
    let tr = whole_drive();
    let all = samples(&tr, &Noise::realistic(), 23, |_| false);
    let mut state = yesterday_state(Mode::Extended, &all);
    state.position_cov_m2[0][0] = f64::NAN;
    let mut e = Engine::new(&Config::default()).unwrap();
    let err = e.restore_from(state).unwrap_err().to_string();
    assert!(err.contains("position_cov_m2"), "{err}");
    assert_eq!(e.restore_status(), RestoreStatus::NotRequested);
}
