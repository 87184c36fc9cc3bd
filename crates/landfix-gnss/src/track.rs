//! The tight filter's initialisation geometry: dead reckoning from odometry and the robust 2-D
//! track fit (rotation + translation) of that track onto the SPP fixes ([`crate::tight`]).

use crate::observations::Odom;

/// Robust 2-D Procrustes: rotation θ and translation p0 with `fix ≈ p0 + R(θ)·dr`.
/// Huber-reweighted (threshold `k_m`) for `iters` rounds. Returns (θ, p0, rms residual).
pub fn fit_track(
    dr: &[[f64; 2]],
    fix: &[[f64; 2]],
    k_m: f64,
    iters: usize,
) -> Option<(f64, [f64; 2], f64)> {
    if dr.len() != fix.len() || dr.len() < 3 {
        return None;
    }
    let n = dr.len();
    let mut w = vec![1.0; n];
    let mut out = None;
    for _ in 0..iters.max(1) {
        let sw: f64 = w.iter().sum();
        if sw <= 0.0 {
            return None;
        }
        let mean =
            |v: &[[f64; 2]], k: usize| v.iter().zip(&w).map(|(p, wi)| p[k] * wi).sum::<f64>() / sw;
        let (dx, dy, fx, fy) = (mean(dr, 0), mean(dr, 1), mean(fix, 0), mean(fix, 1));
        let (mut sxx, mut sxy) = (0.0, 0.0);
        for i in 0..n {
            let (a, b) = (
                [dr[i][0] - dx, dr[i][1] - dy],
                [fix[i][0] - fx, fix[i][1] - fy],
            );
            sxx += w[i] * (a[0] * b[0] + a[1] * b[1]);
            sxy += w[i] * (a[0] * b[1] - a[1] * b[0]);
        }
        let th = sxy.atan2(sxx);
        let (s, c) = th.sin_cos();
        let p0 = [fx - (c * dx - s * dy), fy - (s * dx + c * dy)];
        let mut ss = 0.0;
        for i in 0..n {
            let pr = [
                p0[0] + c * dr[i][0] - s * dr[i][1],
                p0[1] + s * dr[i][0] + c * dr[i][1],
            ];
            let e = (pr[0] - fix[i][0]).hypot(pr[1] - fix[i][1]);
            ss += e * e;
            w[i] = if e <= k_m { 1.0 } else { k_m / e };
        }
        out = Some((th, p0, (ss / n as f64).sqrt()));
    }
    out
}

/// Dead reckoning from odometry with heading 0 at the first time, ENU metres, at each `t_s`.
pub fn dead_reckon(odom: &[Odom], t_s: &[f64]) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(t_s.len());
    let Some(&t0) = t_s.first() else { return out };
    let (mut x, mut y, mut psi) = (0.0f64, 0.0f64, 0.0f64);
    let mut t = t0;
    let mut j = odom.partition_point(|o| o.t_s <= t0).saturating_sub(1);
    for &tk in t_s {
        while t < tk {
            let o = odom.get(j).copied();
            let t_next = odom
                .get(j + 1)
                .map(|n| n.t_s)
                .unwrap_or(f64::INFINITY)
                .min(tk);
            let dt = t_next - t;
            if let Some(o) = o {
                x += o.speed_mps * psi.cos() * dt;
                y += o.speed_mps * psi.sin() * dt;
                psi += o.yaw_rate_radps * dt;
            }
            t = t_next;
            if odom.get(j + 1).is_some_and(|n| n.t_s <= t) {
                j += 1;
            }
        }
        out.push([x, y]);
    }
    out
}
