//! Position filter tests. `predict` (mean and covariance in one call, at a given speed) is a
//! test convenience: the engine moves the mean every output step and the covariance at its own
//! rate.

use super::*;
use approx::assert_abs_diff_eq;

const WHITE: GnssErrorModel = GnssErrorModel {
    correlated_fraction: 0.0,
    correlation_time_s: 1.0,
};

/// A dead-reckoning step at a given speed (the engine moves the mean itself).
#[derive(Debug, Clone, Copy)]
struct St {
    dt_s: f64,
    speed_mps: f64,
    yaw_rad: f64,
    var_speed: f64,
    var_yaw: f64,
    p_cc: Matrix3<f64>,
    f_c: Matrix3<f64>,
}

impl PositionKf {
    /// Mean and covariance over one step: `move_mean` by V·T along ψ, then `predict_covariance`.
    fn predict(&mut self, t_s: f64, st: &St) {
        let (sn, cs) = st.yaw_rad.sin_cos();
        let d = st.speed_mps * st.dt_s;
        self.move_mean(t_s, d * cs, d * sn);
        self.predict_covariance(&DrStep {
            dt_s: st.dt_s,
            yaw_rad: st.yaw_rad,
            var_speed: st.var_speed,
            var_yaw: st.var_yaw,
            p_cc: st.p_cc,
            f_c: st.f_c,
        });
    }
}

fn step(dt: f64, v: f64, yaw: f64) -> St {
    St {
        dt_s: dt,
        speed_mps: v,
        yaw_rad: yaw,
        var_speed: 0.0,
        var_yaw: 0.0,
        p_cc: Matrix3::zeros(),
        f_c: Matrix3::identity(),
    }
}

/// The element-by-element prediction equals the textbook matrix form
/// P ← F P Fᵀ + Q_b + J_v J_vᵀ σv² + F P_sc J_cᵀ + J_c (F P_sc)ᵀ + J_c P_cc J_cᵀ,
/// P_sc ← (F P_sc + J_c P_cc) F_cᵀ, on random states (relative error < 1e-12).
#[test]
fn predict_matches_the_matrix_form() {
    use rand::{RngExt, SeedableRng};
    let gm = GnssErrorModel {
        correlated_fraction: 0.6,
        correlation_time_s: 20.0,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut u = |lo: f64, hi: f64| rng.random_range(lo..hi);
    for _ in 0..200 {
        let a = Matrix4::from_fn(|_, _| u(-1.0, 1.0));
        let c = Matrix3::from_fn(|_, _| u(-1.0, 1.0));
        let mut kf = PositionKf::new(true, 1.0, gm);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
        kf.p = a * a.transpose() + Matrix4::identity();
        kf.p_sc = Matrix4x3::from_fn(|_, _| u(-0.1, 0.1));
        kf.bias_var_m2 = u(0.0, 2.0);
        let mut f_c = Matrix3::identity();
        f_c[(0, 1)] = -u(0.0, 0.02);
        let st = St {
            dt_s: u(0.001, 0.1),
            speed_mps: u(-2.0, 30.0),
            yaw_rad: u(-4.0, 4.0),
            var_speed: u(0.0, 0.1),
            var_yaw: 0.0,
            p_cc: c * c.transpose(),
            f_c,
        };
        let (p0, psc0, bv) = (kf.p, kf.p_sc, kf.bias_var_m2);
        kf.predict(st.dt_s, &st);
        // Reference: the generic matrix algebra.
        let (sn, cs) = st.yaw_rad.sin_cos();
        let d = st.speed_mps * st.dt_s;
        let phi = (-st.dt_s / gm.correlation_time_s).exp();
        let f = Matrix4::from_diagonal(&Vector4::new(1.0, 1.0, phi, phi));
        let jv = Vector4::new(cs, sn, 0.0, 0.0) * st.dt_s;
        let mut js = Matrix4x3::zeros();
        js[(0, 0)] = sn * d;
        js[(1, 0)] = -cs * d;
        js[(0, 2)] = cs * d;
        js[(1, 2)] = sn * d;
        let qb = bv * (1.0 - phi * phi);
        let fpsc = f * psc0;
        let p_ref = f * p0 * f.transpose()
            + Matrix4::from_diagonal(&Vector4::new(0.0, 0.0, qb, qb))
            + jv * jv.transpose() * st.var_speed
            + fpsc * js.transpose()
            + js * fpsc.transpose()
            + js * st.p_cc * js.transpose();
        let psc_ref = (fpsc + js * st.p_cc) * st.f_c.transpose();
        let scale = p_ref.norm();
        assert!((kf.p - p_ref).norm() < 1e-12 * scale, "{}", kf.p - p_ref);
        assert!((kf.p_sc - psc_ref).norm() < 1e-12 * scale.max(1.0));
    }
}

/// Dead reckoning with ψ counted from East, counter-clockwise: heading North (ψ = π/2) moves +north.
#[test]
fn straight_line_perfect_sensors() {
    let mut kf = PositionKf::new(true, 1.0, WHITE);
    kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
    for k in 1..=1000 {
        kf.predict(
            k as f64 * 0.01,
            &step(0.01, 10.0, std::f64::consts::FRAC_PI_2),
        );
    }
    assert_abs_diff_eq!(kf.position()[0], 0.0, epsilon = 1e-9);
    assert_abs_diff_eq!(kf.position()[1], 100.0, epsilon = 1e-9);
    // Heading East.
    let mut kf = PositionKf::new(false, 1.0, WHITE);
    kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
    kf.predict(1.0, &step(1.0, 5.0, 0.0));
    assert_abs_diff_eq!(kf.position()[0], 5.0, epsilon = 1e-12);
}

#[test]
fn late_fix_equals_in_time_fix() {
    // Filter A gets the fix at its epoch; filter B gets it 0.2 s late via the history.
    let mk = || {
        let mut kf = PositionKf::new(false, 1.0, WHITE);
        kf.initialise(0.0, Vector2::zeros(), Matrix2::identity() * 4.0);
        kf
    };
    let mut a = mk();
    let mut b = mk();
    let mut st = step(0.01, 10.0, 0.3);
    st.var_speed = 0.01;
    st.var_yaw = 1e-4;
    let z = Vector2::new(5.5, 1.0);
    let r = Matrix2::identity();
    for k in 1..=70 {
        let t = k as f64 * 0.01;
        a.predict(t, &st);
        b.predict(t, &st);
        if k == 50 {
            a.update(t, &z, &r, None);
        }
    }
    b.update(0.5, &z, &r, None);
    assert_abs_diff_eq!(a.position(), b.position(), epsilon = 1e-9);
    assert_abs_diff_eq!(a.position_cov(), b.position_cov(), epsilon = 1e-9);
}

#[test]
fn consider_heading_error_grows_linearly_with_distance() {
    // A constant heading error σ = 0.01 rad over 1000 m gives a 10 m cross-track σ; white
    // per-step noise with the same σ would give only √N·d·σ.
    let mut kf = PositionKf::new(true, 1.0, WHITE);
    kf.initialise(0.0, Vector2::zeros(), Matrix2::identity() * 1e-6);
    let mut st = step(0.1, 10.0, 0.0);
    st.p_cc = Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-4, 0.0, 0.0));
    for k in 1..=1000 {
        kf.predict(k as f64 * 0.1, &st);
    }
    assert_abs_diff_eq!(kf.position_cov()[(1, 1)].sqrt(), 10.0, epsilon = 1e-6);
    assert_abs_diff_eq!(kf.position_cov()[(0, 0)].sqrt(), 1e-3, epsilon = 1e-6);
}

/// Oracle: the paper-mode filter's linear part (F = I, Q = J·P·Jᵀ, H = I) against
/// adskalman. Speed 0 makes the dead-reckoning control input vanish (adskalman has none).
#[test]
fn matches_adskalman_in_paper_mode() {
    use crate::oracle::{Identity, Motion};
    use adskalman::{KalmanFilterNoControl, StateAndCovariance};

    let mut st = step(0.1, 0.0, 0.3);
    st.var_speed = 2.0;
    let (s, c) = 0.3f64.sin_cos();
    let jv = Vector2::new(c, s) * 0.1;
    let motion = Motion::new(Matrix2::identity(), jv * jv.transpose() * 2.0);
    let r = Matrix2::new(2.0, 0.0, 0.0, 3.0);
    let obs = Identity::new(r);
    let oracle = KalmanFilterNoControl::new(&motion, &obs);
    let p0 = Matrix2::new(4.0, 0.5, 0.5, 5.0);
    let mut est = StateAndCovariance::new(Vector2::new(1.0, -1.0), p0);
    let mut kf = PositionKf::new(false, 1.0, WHITE);
    kf.initialise(0.0, Vector2::new(1.0, -1.0), p0);
    for k in 1..=40 {
        let t = k as f64 * 0.1;
        let z = Vector2::new((t * 0.7).sin(), (t * 0.3).cos());
        est = oracle.step(&est, &z).unwrap();
        kf.predict(t, &st);
        kf.update(t, &z, &r, None);
        assert_abs_diff_eq!(kf.position(), *est.state(), epsilon = 1e-9);
        assert_abs_diff_eq!(kf.position_cov(), *est.covariance(), epsilon = 1e-9);
    }
}

/// The correlated GNSS error is PDOP-scaled: when the fix σ doubles, so do the error
/// state's σ (and its share of the innovation), instead of lagging by the correlation time.
#[test]
fn correlated_error_state_follows_the_fix_sigma() {
    let gm = GnssErrorModel {
        correlated_fraction: 0.5,
        correlation_time_s: 20.0,
    };
    let mut kf = PositionKf::new(true, 1.0, gm);
    let r1 = Matrix2::identity();
    kf.initialise(0.0, Vector2::zeros(), r1);
    for k in 1..=100 {
        let t = k as f64 * 0.05;
        kf.predict(t, &step(0.05, 0.0, 0.0));
        kf.update(t, &Vector2::zeros(), &r1, None);
    }
    let pbb_1 = kf.p[(2, 2)];
    let r2 = r1 * 4.0;
    kf.predict(5.05, &step(0.05, 0.0, 0.0));
    let before = kf.p[(2, 2)];
    kf.rescale_bias(2.0);
    assert_abs_diff_eq!(kf.p[(2, 2)], 4.0 * before, epsilon = 1e-12);
    kf.rescale_bias(0.5);
    kf.update(5.05, &Vector2::zeros(), &r2, None);
    // Rescaled (×4) before the update, which then shrinks it only a little.
    assert!(kf.p[(2, 2)] > 3.0 * pbb_1, "{} vs {pbb_1}", kf.p[(2, 2)]);
}

#[test]
fn gate_rejects_and_history_too_late() {
    let mut kf = PositionKf::new(true, 0.5, WHITE);
    kf.initialise(0.0, Vector2::zeros(), Matrix2::identity());
    for k in 1..=100 {
        kf.predict(k as f64 * 0.01, &step(0.01, 1.0, 0.0));
    }
    let r = Matrix2::identity();
    let out = kf.update(1.0, &Vector2::new(30.0, 0.0), &r, Some(13.82));
    assert!(matches!(out, FixOutcome::Rejected { .. }));
    assert_eq!(
        kf.update(0.1, &Vector2::new(0.1, 0.0), &r, None),
        FixOutcome::TooLate
    );
}

/// The history takes the bias rescales lazily ([`BiasRescales`]): whenever the points catch up,
/// every state, covariance and cross-covariance ends bit for bit where points that took each
/// rescale at once end (late fixes whose σ changes at every fix, as with adaptive noise).
#[test]
fn lazy_bias_rescale_is_bit_identical_to_an_eager_one() {
    lazy_rescales_match_eager_ones(false);
}

/// The same with the correlated factor changing before every fix (its covariance rescales
/// join the log: [`PositionKf::set_noise_var_scales`]).
#[test]
fn lazy_covariance_rescale_is_bit_identical_to_an_eager_one() {
    lazy_rescales_match_eager_ones(true);
}

fn lazy_rescales_match_eager_ones(corr_changes: bool) {
    let gm = GnssErrorModel {
        correlated_fraction: 0.5,
        correlation_time_s: 20.0,
    };
    let mut lazy = PositionKf::new(true, 1.0, gm);
    lazy.initialise(0.0, Vector2::zeros(), Matrix2::identity());
    let mut eager = lazy.clone();
    let mut pending_max = 0;
    for k in 1..=400 {
        let t = k as f64 * 0.05;
        for kf in [&mut lazy, &mut eager] {
            kf.predict(t, &step(0.05, 10.0, 0.01 * t));
        }
        if corr_changes {
            let corr = 1.0 + 2.0 * (0.23 * k as f64).sin().abs();
            for kf in [&mut lazy, &mut eager] {
                kf.set_noise_var_scales(1.0, corr);
            }
        }
        // A fix 0.1 s late, its σ changing every time.
        let sigma = 1.0 + 0.5 * (0.37 * k as f64).sin();
        let r = Matrix2::identity() * (sigma * sigma);
        let z = Vector2::new(0.5 * t, 0.1 * (t * 0.3).cos());
        let a = lazy.update(t - 0.1, &z, &r, Some(1e9));
        let b = eager.update(t - 0.1, &z, &r, Some(1e9));
        assert_eq!(a, b, "fix {k}");
        eager.catch_up_history();
        pending_max = pending_max.max(lazy.rescales.factors.len());
    }
    assert!(
        pending_max > 1,
        "the lazy filter held rescales back ({pending_max})"
    );
    lazy.catch_up_history();
    let bits = |kf: &PositionKf| -> Vec<u64> {
        std::iter::once(kf.now())
            .chain(kf.history.iter().copied())
            .flat_map(|h| {
                (h.s.iter().chain(h.p.iter()).chain(h.p_sc.iter()))
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    assert_eq!(lazy.history.len(), eager.history.len());
    assert_eq!(bits(&lazy), bits(&eager));
}

/// The decay cache returns exp(−Δt/τ) bit for bit, for repeated, colliding and odd Δt.
#[test]
fn decay_cache_is_exact() {
    let tau = 20.0;
    let mut cache = DecayCache::new(tau);
    let mut dts: Vec<f64> = (1..200)
        .map(|k| k as f64 * 0.01 - (k - 1) as f64 * 0.01)
        .collect();
    dts.extend((0..64).map(|k| 0.05 + k as f64 * 1e-17));
    dts.extend([
        0.0,
        -0.0,
        f64::NAN,
        f64::from_bits(u64::MAX),
        f64::INFINITY,
        1e300,
        -3.0,
    ]);
    for _ in 0..3 {
        for &dt in &dts {
            let want = (-dt / tau).exp();
            let got = cache.get(dt);
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "{dt}: {got} vs {want}"
            );
        }
    }
}

/// An adaptive change of the correlated factor keeps the mean and moves the covariance: the
/// error state's with every change, the position's only past the largest factor so far.
#[test]
fn correlated_factor_rescales_the_covariance_not_the_mean() {
    let gm = GnssErrorModel {
        correlated_fraction: 0.5,
        correlation_time_s: 20.0,
    };
    let mut kf = PositionKf::new(true, 1.0, gm);
    let r = Matrix2::identity();
    kf.initialise(0.0, Vector2::zeros(), r);
    for k in 1..=100 {
        let t = k as f64 * 0.05;
        kf.predict(t, &step(0.05, 1.0, 0.0));
        kf.update(t, &Vector2::new(0.05 * t + 0.3, -0.2), &r, None);
    }
    let (s0, p0) = (kf.s, kf.p);
    assert!(s0[2].abs() > 1e-3, "an error state to keep: {}", s0[2]);
    // Raised 1 → 4 (σ × 2): the mean stays, the whole covariance × 4.
    kf.set_noise_var_scales(1.0, 4.0);
    assert_eq!(kf.s, s0);
    for i in 0..4 {
        for j in 0..4 {
            assert_abs_diff_eq!(kf.p[(i, j)], 4.0 * p0[(i, j)], epsilon = 1e-12);
        }
    }
    // Lowered to 2: the error state's block × 1/2, cross terms × 1/√2, the position's kept.
    kf.set_noise_var_scales(1.0, 2.0);
    assert_abs_diff_eq!(kf.p[(0, 0)], 4.0 * p0[(0, 0)], epsilon = 1e-12);
    assert_abs_diff_eq!(kf.p[(2, 2)], 2.0 * p0[(2, 2)], epsilon = 1e-12);
    assert_abs_diff_eq!(
        kf.p[(0, 2)],
        4.0 * p0[(0, 2)] / 2f64.sqrt(),
        epsilon = 1e-12
    );
    // Back to 4 (not past the largest so far): the position's still kept.
    kf.set_noise_var_scales(1.0, 4.0);
    assert_abs_diff_eq!(kf.p[(0, 0)], 4.0 * p0[(0, 0)], epsilon = 1e-12);
    assert_abs_diff_eq!(kf.p[(2, 2)], 4.0 * p0[(2, 2)], epsilon = 1e-12);
    assert_eq!(kf.s, s0);
}
