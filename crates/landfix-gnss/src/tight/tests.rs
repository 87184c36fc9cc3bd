use super::*;

#[test]
fn fit_track_recovers_rotation_and_offset_despite_outliers() {
    // An L-shaped DR track rotated by 30° and shifted; two fixes are 80 m off (NLOS jumps).
    let th: f64 = 30f64.to_radians();
    let (s, c) = th.sin_cos();
    let dr: Vec<[f64; 2]> = (0..40)
        .map(|i| {
            if i < 20 {
                [i as f64 * 3.0, 0.0]
            } else {
                [57.0, (i - 19) as f64 * 3.0]
            }
        })
        .collect();
    let mut fix: Vec<[f64; 2]> = dr
        .iter()
        .map(|p| [100.0 + c * p[0] - s * p[1], -50.0 + s * p[0] + c * p[1]])
        .collect();
    fix[5][0] += 80.0;
    fix[30][1] -= 80.0;
    let (t, p0, _) = fit_track(&dr, &fix, 5.0, 20).unwrap();
    // Huber IRLS bounds the two outliers' pull; residual bias of a few tenths of a degree.
    assert!((t - th).abs() < 0.5f64.to_radians(), "θ {}", t.to_degrees());
    assert!(
        (p0[0] - 100.0).abs() < 2.0 && (p0[1] + 50.0).abs() < 2.0,
        "{p0:?}"
    );
}

#[test]
fn dead_reckoning_integrates_a_quarter_circle() {
    // 10 m/s with π/20 rad/s for 10 s: a quarter circle of radius 10/(π/20) ≈ 63.66 m.
    let w = std::f64::consts::PI / 20.0;
    let odom: Vec<Odom> = (0..=1000)
        .map(|k| Odom {
            t_s: k as f64 * 0.01,
            speed_mps: 10.0,
            yaw_rate_radps: w,
            var_speed: 0.0,
            var_yaw_rate: 0.0,
        })
        .collect();
    let p = dead_reckon(&odom, &[0.0, 10.0]);
    let r = 10.0 / w;
    assert!(
        (p[1][0] - r).abs() < 0.1 && (p[1][1] - r).abs() < 0.1,
        "{:?}",
        p[1]
    );
}

/// Up error after a static receiver's epochs whose low satellites (elevation < 19°, three of eight) are all
/// delayed by 8 m (NLOS: never early), with the delay threshold in base or inflated σ.
fn up_error_with_low_satellites_delayed(delay_threshold_base_sigma: bool) -> f64 {
    let datum = Datum::new(52.5, 13.37, 40.0);
    let obs: Vec<Pseudorange> = [(80.0, 0.0), (60.0, 120.0), (45.0, 240.0), (30.0, 60.0)]
        .into_iter()
        .chain([(20.0, 180.0), (15.0, 300.0), (12.0, 30.0), (18.0, 210.0)])
        .enumerate()
        .map(|(i, (el_deg, az_deg)): (usize, (f64, f64))| {
            let (el, az) = (el_deg.to_radians(), az_deg.to_radians());
            let r = 2.0e7;
            let sat = datum.enu_to_ecef([
                r * el.cos() * az.sin(),
                r * el.cos() * az.cos(),
                r * el.sin(),
            ]);
            let (rho, _) = spp::range_and_los(sat, datum.enu_to_ecef([0.0; 3]), true);
            Pseudorange {
                pr_m: rho + if el_deg < 19.0 { 8.0 } else { 0.0 },
                var_m2: Some(1.0),
                sat_ecef_m: sat,
                sat_id: i as u32 + 1,
                system: Constellation::Gps,
                elevation_deg: Some(el_deg),
                cn0_dbhz: Some(45.0),
            }
        })
        .collect();
    let cfg = TightConfig {
        robust: RobustWeights::Fixed {
            k_neg: 1.345,
            k_pos: 1.345,
        },
        delay_threshold_base_sigma,
        ..Default::default()
    };
    let mut p = Mx::identity() * 1e-6;
    for (i, s) in [(IE, 10.0), (IN, 10.0), (IU, 20.0), (ICB, 30.0), (ICD, 1.0)] {
        p[(i, i)] = s * s;
    }
    let mut f = TightFilter::new(cfg, datum, Vx::zeros(), p, 0.0);
    for k in 1..=20 {
        f.predict_to(0.2 * k as f64);
        f.update(&obs);
    }
    f.x[IU]
}

#[test]
fn delay_threshold_in_base_sigma_resists_the_upward_pull_of_low_nlos_satellites() {
    // Low satellites' delays, fitted by clock and height, lift the height (their line of sight
    // has a small up component, the high ones' a large one). Weighting them by the inflated σ
    // clips each delayed range's influence ψ at k₊ = 1.345 (an 8 m delay is 1.7–2.7 σ at 12–18°);
    // in base σ at k₊·sin(el) ≤ 0.31 of that. The equilibrium moves less than the influence
    // (the fit absorbs part of the delays), so the claim is half: measured 2.3 m vs 5.7 m.
    let inflated = up_error_with_low_satellites_delayed(false);
    let base = up_error_with_low_satellites_delayed(true);
    assert!(inflated > 1.0, "inflated-σ threshold: up {inflated} m");
    assert!(base.abs() < 0.5 * inflated, "base {base} m vs {inflated} m");
}
