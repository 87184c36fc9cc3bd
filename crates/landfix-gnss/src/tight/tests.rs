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
