use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn lim() -> Limits {
    Limits {
        tau_s: 120.0,
        min_scale: 0.2,
        max_scale: 5.0,
        max_bias_scale: 30.0,
        max_accel_scale: 30.0,
        corr_gain: 16.0,
        white_share: 0.75,
    }
}

/// White fix noise 2× the configured white part: the pair estimator finds λ_w ≈ 2 whatever
/// the (slow) offset of the fixes from the dead-reckoning track. 6000 pairs: the mean of
/// χ²₂/2 has relative σ 1/√6000·… over τ = 120 s ≈ 2400 effective pairs → σ(λ²)/λ² ≈ 0.02,
/// so |λ − 2| < 0.1 is a 5σ bound.
#[test]
fn white_scale_is_found_from_fix_pairs() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut a = AdaptiveNoise::new(lim());
    let r = 1.0;
    let sigma_true = 2.0 * (0.75f64 * r).sqrt();
    for k in 0..6000 {
        let t = k as f64 * 0.05;
        let drift = 0.01 * t;
        let e = [0, 1].map(|_| {
            drift
                + sigma_true
                    * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng)
        });
        a.on_fix(AcceptedFix {
            t_s: t,
            e_m: e,
            r_m2: [r, r],
            u: [0.0, 0.0],
        });
    }
    let s = a.scales(1e-5).gnss_white;
    assert!((s - 2.0).abs() < 0.1, "{s}");
}

/// Positively correlated innovations raise the correlated share, white ones leave it.
#[test]
fn correlated_share_follows_innovation_whiteness() {
    let run = |rho: f64| {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut a = AdaptiveNoise::new(lim());
        let mut c = [0.0f64; 2];
        let phi: f64 = (-0.05f64 / 2.0).exp();
        for k in 0..6000 {
            let t = k as f64 * 0.05;
            let mut u = [0.0; 2];
            for (ax, ui) in u.iter_mut().enumerate() {
                let n1: f64 = StandardNormal.sample(&mut rng);
                let n2: f64 = StandardNormal.sample(&mut rng);
                c[ax] = phi * c[ax] + (1.0 - phi * phi).sqrt() * n1;
                *ui = rho.sqrt() * c[ax] + (1.0 - rho).sqrt() * n2;
            }
            a.on_fix(AcceptedFix {
                t_s: t,
                e_m: [0.0, 0.0],
                r_m2: [1.0, 1.0],
                u,
            });
        }
        a.scales(1e-5).gnss_corr
    };
    // White: the loop's random walk over 300 s is σ ≈ g·√(n_eff)·dt/τ ≈ 0.4 in ln λ²; the
    // factor is floored at 1, so it stays below e^{0.5·3·0.4} ≈ 1.8.
    let white = run(0.0);
    assert!((1.0..1.8).contains(&white), "{white}");
    // 0.4 of the variance correlated over 2 s (ρ(1 s) ≈ 0.24): ln λ² grows ≈ 16·0.24·300/120,
    // to the bound.
    let corr = run(0.4);
    assert!(corr > 2.0, "{corr}");
}

/// Zero-velocity windows: ARW from consecutive windows, bias σ floor from the bias innovations.
#[test]
fn gyro_arw_and_bias_floor_from_zero_velocity_windows() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut a = AdaptiveNoise::new(lim());
    let arw_cfg = 1e-4;
    let arw_true = 0.5 * arw_cfg;
    let bias_true = 1e-4;
    for k in 0..400 {
        let n: f64 = StandardNormal.sample(&mut rng);
        a.on_zupt_window(
            k as f64,
            bias_true + arw_true * n,
            1.0,
            0.0,
            arw_cfg,
            k % 20 != 0,
        );
    }
    let s = a.scales(1e-5);
    // 380 pairs: σ(λ²)/λ² ≈ √(2/380) = 0.07 → |λ − 0.5| < 0.06 is about 3σ.
    assert!((s.gyro_arw - 0.5).abs() < 0.06, "{}", s.gyro_arw);
    // The unlearned bias (b̂ = 0) of 1e-4 = 10 configured σ: the floor follows it.
    assert!((s.gyro_bias - 10.0).abs() < 1.0, "{}", s.gyro_bias);
}

/// A 10 Hz odometer (σ 0.02 m/s, a CAN wheel speed) and an accelerometer whose noise is `k` ×
/// the configured σ, on a drive accelerating as a 20 s sine of 1 m/s² with a 0.1 m/s² bias:
/// the comparison with the odometer derivative finds k. The derivative over D = 0.5 s adds
/// V_d = 2σ_v²/D² = 0.0032 (m/s²)², so σ(λ²)/λ² ≈ (1 + V_d/(k²R_aa))·√(2/n_eff); 300 s through
/// τ = 120 s is ≈ 2400 effective samples, halved for the shared odometer samples → n_eff 1200;
/// the bound is 5σ of λ (half that of λ²). The 0.5 s smoothing of the sine changes the
/// variance by (ωH)²/6 < 0.1 %. Below k ≈ 1 the derivative noise dominates and the estimate
/// is only loosely determined (the default `min_scale` 1 never shrinks R_aa anyway).
/// Samples marked not usable (a slipping wheel with 3 m/s errors) do not enter; the
/// configured odometer variance (100× its white noise) does not either.
#[test]
fn accelerometer_noise_from_the_odometer_derivative() {
    let run = |k: f64| {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mut a = AdaptiveNoise::new(lim());
        let (sigma_v, r_aa) = (0.02f64, 0.0027f64);
        let w = std::f64::consts::TAU / 20.0;
        for i in 1..3000 {
            let t = i as f64 * 0.1;
            let v = 10.0 + (1.0 - (w * t).cos()) / w;
            // Mean acceleration over (t − 0.1, t]: (v(t) − v(t − 0.1)) / 0.1.
            let a_mean = ((w * t).cos() - (w * (t - 0.1)).cos()) / (-w * 0.1);
            let slipping = i % 50 == 0;
            let n_v: f64 = StandardNormal.sample(&mut rng);
            let n_a: f64 = StandardNormal.sample(&mut rng);
            a.on_odometer(OdometerSample {
                t_s: t,
                v_mps: v + sigma_v * n_v + if slipping { 3.0 } else { 0.0 },
                a_mps2: Some(a_mean + 0.1 + k * r_aa.sqrt() * n_a),
                dt_s: 0.1,
                // Configured 100× the white noise (as R_vv also covers scale and slip).
                r_vv: 100.0 * sigma_v * sigma_v,
                r_aa,
                usable: !slipping,
            });
        }
        a.scales(1e-5).accel
    };
    for k in [1.0, 3.0, 8.0] {
        let v_d = 2.0 * 0.02f64.powi(2) / 0.25;
        let tol = 5.0 * 0.5 * (1.0 + v_d / (k * k * 0.0027)) * (2.0f64 / 1200.0).sqrt();
        let got = run(k);
        eprintln!("true {k}: estimated {got:.3} (bound ±{tol:.3})");
        assert!((got / k - 1.0).abs() < tol, "true {k}, estimated {got}");
    }
}

/// Without GNSS the odometer factor is its white noise against the configured R_vv, within
/// [1/`max_scale`, 1]. A 10 Hz odometer on the 20 s sine drive above, R_vv = 0.01 (m/s)²:
/// white σ 0.05 m/s → factor 0.5. The second differences of neighbours are correlated
/// (ρ = −2/3 at lag 1, 1/6 at lag 2; their squares ρ²), which nearly doubles the variance of the
/// mean of squares: σ(λ²)/λ² ≈ √(2·1.94/1200) = 0.057 over τ = 120 s, so |λ/0.5 − 1| < 0.15
/// is a 5σ bound. σ 0.001 m/s (factor 0.01) is held at 1/5, σ 0.2 m/s (2) at 1. The sine's
/// curvature adds (0.1²/2 · 0.31 m/s³)² ≈ 2.5e-6 (m/s)², 0.1 % of the smallest variance that
/// is not clamped. Until the estimate has [`MIN_SAMPLES`] samples there is none. The
/// accelerometer factor is 1 while no acceleration came, its upper bound once one has and its
/// noise is not learnt.
#[test]
fn odometer_white_noise_deflates_its_factor_within_bounds() {
    let run = |sigma_v: f64| {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut a = AdaptiveNoise::new(lim());
        let w = std::f64::consts::TAU / 20.0;
        assert_eq!(a.scales(1e-5).accel, 1.0, "no accelerometer yet");
        assert!(a.odometer_white_scale().is_none());
        for i in 1..3000 {
            let t = i as f64 * 0.1;
            let v = 10.0 + (1.0 - (w * t).cos()) / w;
            let n_v: f64 = StandardNormal.sample(&mut rng);
            a.on_odometer(OdometerSample {
                t_s: t,
                v_mps: v + sigma_v * n_v,
                a_mps2: None,
                dt_s: 0.1,
                r_vv: 0.01,
                r_aa: 0.0027,
                usable: true,
            });
        }
        // No acceleration came: nothing to distrust.
        assert_eq!(a.scales(1e-5).accel, 1.0);
        let k = a.odometer_white_scale().unwrap();
        // The first acceleration: an accelerometer whose noise is not learnt, least trust.
        a.on_odometer(OdometerSample {
            t_s: 300.0,
            v_mps: 10.0,
            a_mps2: Some(0.0),
            dt_s: 0.1,
            r_vv: 0.01,
            r_aa: 0.0027,
            usable: true,
        });
        assert_eq!(a.scales(1e-5).accel, 30.0, "not learnt: least trust");
        k
    };
    let got = run(0.05);
    eprintln!("white σ 0.05 m/s on R_vv 0.01: factor {got:.3} (0.5 ± 0.075)");
    assert!((got / 0.5 - 1.0).abs() < 0.15, "{got}");
    assert_eq!(run(0.001), 0.2);
    assert_eq!(run(0.2), 1.0);
}
