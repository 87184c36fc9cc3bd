use super::*;
use landfix_core::geodesy::geodetic_to_ecef;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// Synthetic sky: satellites on a 20 200 km-altitude shell in a spread of azimuth/elevation,
/// pseudoranges generated with the full Sagnac model and known clocks.
fn sky(rx: [f64; 3], clocks: [f64; 2], noise_m: f64, seed: u64) -> Vec<Pseudorange> {
    let (lat, lon, h) = ecef_to_geodetic(rx);
    let d = Datum::new(lat, lon, h);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let nrm = Normal::new(0.0, noise_m).unwrap();
    let mut out = Vec::new();
    let sats = [
        (0.0, 80.0),
        (45.0, 35.0),
        (110.0, 50.0),
        (170.0, 25.0),
        (220.0, 60.0),
        (280.0, 30.0),
        (330.0, 45.0),
        (20.0, 15.0),
        (140.0, 70.0),
        (250.0, 20.0),
    ];
    for (k, &(az, el)) in sats.iter().enumerate() {
        let (az, el): (f64, f64) = (f64::to_radians(az), f64::to_radians(el));
        let dir_enu = [el.cos() * az.sin(), el.cos() * az.cos(), el.sin()];
        // ECEF direction: inverse rotation of ENU.
        let p = d.enu_to_ecef([dir_enu[0] * 2.2e7, dir_enu[1] * 2.2e7, dir_enu[2] * 2.2e7]);
        // Satellite position in the transmit-time frame: un-rotate what the receiver sees.
        let tau = ((p[0] - rx[0]).powi(2) + (p[1] - rx[1]).powi(2) + (p[2] - rx[2]).powi(2)).sqrt()
            / C_MPS;
        let (s, c) = (OMEGA_E_RADPS * tau).sin_cos();
        let sat = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
        let (rho, _) = range_and_los(sat, rx, true);
        let system = if k % 2 == 0 {
            Constellation::Gps
        } else {
            Constellation::Glonass
        };
        let clk = if system == Constellation::Gps {
            clocks[0]
        } else {
            clocks[1]
        };
        out.push(Pseudorange {
            pr_m: rho + clk + nrm.sample(&mut rng),
            var_m2: Some(noise_m * noise_m),
            sat_ecef_m: sat,
            sat_id: k as u32,
            system,
            elevation_deg: None,
            cn0_dbhz: Some(45.0),
        });
    }
    out
}

#[test]
fn recovers_position_and_clocks_noise_free() {
    let rx = geodetic_to_ecef(52.51, 13.37, 40.0);
    let obs = sky(rx, [1234.5, -321.0], 1e-6, 1);
    let f = solve(&obs, &SppConfig::default(), None).unwrap();
    let err = ((f.ecef_m[0] - rx[0]).powi(2)
        + (f.ecef_m[1] - rx[1]).powi(2)
        + (f.ecef_m[2] - rx[2]).powi(2))
    .sqrt();
    assert!(err < 1e-3, "position error {err} m");
    assert!((f.clocks_m[0].1 - 1234.5).abs() < 1e-3);
    assert!((f.clocks_m[1].1 + 321.0).abs() < 1e-3);
    assert!(f.excluded.is_empty());
    assert!(f.pdop > 1.0 && f.pdop < 5.0, "pdop {}", f.pdop);
}

#[test]
fn sagnac_matters_tens_of_metres() {
    let rx = geodetic_to_ecef(52.51, 13.37, 40.0);
    let obs = sky(rx, [0.0, 0.0], 1e-6, 2);
    let cfg = SppConfig {
        sagnac: false,
        fault_exclusion: false,
        ..Default::default()
    };
    let f = solve(&obs, &cfg, None).unwrap();
    let err = ((f.ecef_m[0] - rx[0]).powi(2)
        + (f.ecef_m[1] - rx[1]).powi(2)
        + (f.ecef_m[2] - rx[2]).powi(2))
    .sqrt();
    // Earth rotation during ~70 ms of travel moves a point at 52° latitude by ~ω·τ·R·cos(lat)
    // ≈ 7.3e-5·0.075·3.9e6 ≈ 20 m: ignoring it must cost metres.
    assert!(err > 2.0, "without Sagnac the error is only {err} m");
}

#[test]
fn excludes_a_blunder() {
    let rx = geodetic_to_ecef(52.51, 13.37, 40.0);
    let mut obs = sky(rx, [100.0, 50.0], 3.0, 3);
    obs[4].pr_m += 150.0; // one NLOS-like blunder
    let f = solve(&obs, &SppConfig::default(), None).unwrap();
    assert_eq!(f.excluded, vec![4]);
    let err = ((f.ecef_m[0] - rx[0]).powi(2)
        + (f.ecef_m[1] - rx[1]).powi(2)
        + (f.ecef_m[2] - rx[2]).powi(2))
    .sqrt();
    // 3 m noise × PDOP ≈ 2–3 → expect < 20 m (≈ 3σ).
    assert!(err < 20.0, "error {err} m");
    let sig3 = (f.sigma_enu_m.iter().map(|s| s * s).sum::<f64>()).sqrt();
    assert!(sig3 > 1.0 && sig3 < 30.0, "σ3d {sig3}");
}

#[test]
fn asymmetric_weighting_resists_positive_nlos_delays() {
    // The four lowest satellites (15–30° elevation) carry NLOS delays of 30–50 m on top of
    // 1 m noise — the urban-canyon pattern that pushes SPP heights up; fault exclusion off so
    // only the weighting acts.
    let rx = geodetic_to_ecef(52.51, 13.37, 40.0);
    let mut obs = sky(rx, [10.0, 20.0], 1.0, 9);
    for (i, d) in [(3, 40.0), (5, 30.0), (7, 50.0), (9, 35.0)] {
        obs[i].pr_m += d;
        obs[i].var_m2 = Some(25.0); // the provider's σ (5 m) does not flag them
    }
    let err = |f: &SppFix| {
        ((f.ecef_m[0] - rx[0]).powi(2)
            + (f.ecef_m[1] - rx[1]).powi(2)
            + (f.ecef_m[2] - rx[2]).powi(2))
        .sqrt()
    };
    let plain = SppConfig {
        fault_exclusion: false,
        ..Default::default()
    };
    let asym = SppConfig {
        asymmetric: Some(AsymmetricHuber {
            k_pos: 0.1,
            k_neg: 2.0,
            iterations: 10,
        }),
        ..plain
    };
    let (e0, e1) = (
        err(&solve(&obs, &plain, None).unwrap()),
        err(&solve(&obs, &asym, None).unwrap()),
    );
    // Measured: least squares 10.4 m, asymmetric 6.3 m. Claim: at least 30 % better.
    assert!(e1 < 0.7 * e0, "plain {e0:.1} m, asymmetric {e1:.1} m");
}

#[test]
fn too_few_is_an_error() {
    let rx = geodetic_to_ecef(52.51, 13.37, 40.0);
    let obs = sky(rx, [0.0, 0.0], 1.0, 4);
    assert!(matches!(
        solve(&obs[..4], &SppConfig::default(), None),
        Err(SppError::TooFew { .. })
    ));
}

#[test]
fn chi2_quantiles() {
    // Published: χ²(0.999; 5) = 20.515, χ²(0.999; 10) = 29.588, χ²(0.99; 3) = 11.345.
    assert!((chi2_quantile(5, 1e-3) - 20.515).abs() < 0.4);
    assert!((chi2_quantile(10, 1e-3) - 29.588).abs() < 0.4);
    assert!((chi2_quantile(3, 1e-2) - 11.345).abs() < 0.3);
    assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-6);
}
