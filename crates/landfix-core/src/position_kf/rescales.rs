//! The position history's pending bias rescales.

use std::collections::VecDeque;

use nalgebra::{Matrix4, Matrix4x3, Vector4};

use super::Past;

/// The bias rescales ([`super::PositionKf::rescale_bias`]) not yet applied to every history point.
///
/// A rescale multiplies the GNSS error state of the current state and of every history point by
/// its factor (once per fix with adaptive noise). A fix reads or corrects only the few newest
/// points, so a history point takes its pending factors when it is next read or corrected, one
/// by one in their order: every value goes through the same multiplications as if each rescale
/// had been applied to the whole history at once (bit for bit), and points that leave the
/// history unread never take them.
#[derive(Debug, Clone, Default)]
pub(super) struct BiasRescales {
    /// Factors of rescales `start`, `start + 1`, …, oldest first.
    pub(super) factors: VecDeque<f64>,
    /// Index of `factors[0]` among all rescales.
    pub(super) start: u64,
}

impl BiasRescales {
    /// Rescales so far (the index of the next one).
    pub(super) fn count(&self) -> u64 {
        self.start + self.factors.len() as u64
    }

    /// Bring a history point up to date with every rescale.
    #[inline]
    pub(super) fn catch_up(&self, p: &mut Past) {
        let n = self.count();
        if p.rescaled == n {
            return;
        }
        let from = (p.rescaled - self.start) as usize;
        for &k in self.factors.range(from..) {
            scale_bias(k, &mut p.s, &mut p.p, &mut p.p_sc);
        }
        p.rescaled = n;
    }

    /// Drop the factors every history point has taken.
    pub(super) fn trim(&mut self, history: &VecDeque<Past>) {
        let Some(oldest) = history.iter().map(|h| h.rescaled).min() else {
            self.start = self.count();
            self.factors.clear();
            return;
        };
        while self.start < oldest {
            self.factors.pop_front();
            self.start += 1;
        }
    }
}

/// Scale the GNSS error state b by `k` in a state, its covariance and cross-covariance.
#[inline]
pub(super) fn scale_bias(
    k: f64,
    s: &mut Vector4<f64>,
    p: &mut Matrix4<f64>,
    psc: &mut Matrix4x3<f64>,
) {
    for i in 2..4 {
        s[i] *= k;
        for j in 0..4 {
            p[(i, j)] *= k;
            p[(j, i)] *= k;
        }
        for c in 0..3 {
            psc[(i, c)] *= k;
        }
    }
}
