//! Adaptive noise estimation on mismatched sensors (issue 14), on the short scenario, seeds 1–3:
//! a FOG whose static drift is 3× the configured Table-1 value, and a GNSS receiver whose white
//! error is 3× what it reports. The engine runs with the nominal configuration (calibrated on the
//! nominal simulation of the same seed, as in the mismatch matrix). Figures measured are quoted
//! next to each assertion; the full matrix (default scenario, seeds 21–23) is in
//! docs/evaluation.md.

use landfix_eval::mismatch::{Param, Row, nominal_config, run_row};
use landfix_sim::Scenario;

const SEEDS: [u64; 3] = [1, 2, 3];

fn row(p: Param, k: f64) -> Row {
    Row {
        scaled: vec![(p, k)],
        label: format!("{} ×{k}", p.name()),
    }
}

/// FOG drift 3× Table 1 (−0.015 °/s against the −0.005 compensated): without adaptation the
/// bias is many configured σ away and the NEES leaves the band in the garage; with it, the
/// zero-velocity windows raise the bias σ floor and the bias is learned. Measured NEES in band
/// off → on: seed 1 0.493 → 0.978, seed 2 0.600 → 0.973, seed 3 0.329 → 0.986 (RMSE 0.68 →
/// 0.42, 0.69 → 0.41, 1.07 → 0.47 m). Asserted: on ≥ 0.9 on every seed, and better than off.
#[test]
fn fog_drift_mismatch_is_absorbed() {
    let sc = Scenario::short_scenario();
    for seed in SEEDS {
        let cfg = nominal_config(&sc, seed).unwrap();
        let (off, on) = run_row(&sc, &cfg, &row(Param::FogDrift, 3.0), seed).unwrap();
        assert!(
            on.nees_in_band >= 0.9,
            "seed {seed}: NEES in band {:.3} with adaptation (off {:.3})",
            on.nees_in_band,
            off.nees_in_band
        );
        assert!(on.nees_in_band > off.nees_in_band, "seed {seed}");
        eprintln!(
            "fog drift ×3, seed {seed}: NEES in band off {:.3} on {:.3}; RMSE off {:.3} on {:.3} m",
            off.nees_in_band, on.nees_in_band, off.rmse_m, on.rmse_m
        );
        // (The bias σ floor is back at 1 by the end of the drive once the bias is learned, so
        // the final factor says nothing here.)
    }
}

/// GNSS white error 3× the reported σ: the pair estimator finds the factor (≈ 3 on the white
/// part; the receiver's reported σ is the nominal one) and the NEES in band improves. Measured:
/// factor 3.16 / 3.12 / 3.05, NEES in band off → on 0.410 → 0.958, 0.711 → 0.843, 0.286 → 0.652
/// (seeds 1–3; the short scenario's triple multipath keeps seed 3 below the 0.9 target, which
/// this test does not claim — the matrix rows do, see docs/evaluation.md).
#[test]
fn gnss_white_mismatch_is_estimated() {
    let sc = Scenario::short_scenario();
    for seed in SEEDS {
        let cfg = nominal_config(&sc, seed).unwrap();
        let (off, on) = run_row(&sc, &cfg, &row(Param::GnssWhite, 3.0), seed).unwrap();
        // True white σ per PDOP 0.9 m against the configured white share √0.75 · 0.335 = 0.29 m:
        // factor 3.1. Bounded below by 2.5 for the seed-to-seed scatter of a 5-min drive.
        assert!(
            on.adapted.gnss_white > 2.5 && on.adapted.gnss_white < 3.7,
            "seed {seed}: {:?}",
            on.adapted
        );
        assert!(
            on.nees_in_band > off.nees_in_band,
            "seed {seed}: NEES off {:.3} on {:.3}",
            off.nees_in_band,
            on.nees_in_band
        );
        eprintln!(
            "gnss white ×3, seed {seed}: factor {:.2}, NEES in band off {:.3} on {:.3}",
            on.adapted.gnss_white, off.nees_in_band, on.nees_in_band
        );
    }
}

/// Accelerometer noise 10× the simulator's nominal (0.6 m/s² per 50 Hz sample): the speed
/// filter's R_aa factor comes from the IMU against the odometer's derivative. From the white
/// accelerometer part alone: the mean of the 5 samples of each 10 Hz odometer interval has σ
/// 0.6/√5 = 0.268 m/s² against the configured √0.0027 = 0.052 → factor 5.2. Seen in the
/// residuals (seeds 1–2, 670-sample stretches): variance 0.083–0.115 (m/s²)², of which the
/// odometer derivative's 0.015–0.04 is measured and removed (the calibrated odometer's white
/// variance is 0.002–0.005 (m/s)², 2–5× its 0.03² noise: it also jumps when its motion-state
/// coefficient switches) → factors 4.0–5.4 along the drive, the end value being the last
/// ~2 minutes' (τ = 120 s). Measured at the end: 4.75 / 4.03 / 4.41 (seeds 1–3); bounds
/// 3.5–6.5, ≈ 12 % beyond the range seen along the drive. With the factor the speed filter
/// follows the wheels and the horizontal RMSE drops: 0.540 → 0.495, 0.379 → 0.333, 0.492 →
/// 0.427 m (asserted: on < off on every seed).
#[test]
fn accelerometer_noise_mismatch_is_estimated() {
    let sc = Scenario::short_scenario();
    for seed in SEEDS {
        let cfg = nominal_config(&sc, seed).unwrap();
        let (off, on) = run_row(&sc, &cfg, &row(Param::AccelNoise, 10.0), seed).unwrap();
        eprintln!(
            "accel noise ×10, seed {seed}: factor {:.2}, NEES in band off {:.3} on {:.3}, \
             RMSE off {:.3} on {:.3} m",
            on.adapted.accel, off.nees_in_band, on.nees_in_band, off.rmse_m, on.rmse_m
        );
        assert!(
            on.adapted.accel > 3.5 && on.adapted.accel < 6.5,
            "seed {seed}: {:?}",
            on.adapted
        );
        assert!(off.adapted.accel == 1.0, "adaptation off reports 1");
        assert!(on.rmse_m < off.rmse_m, "seed {seed}");
    }
}
