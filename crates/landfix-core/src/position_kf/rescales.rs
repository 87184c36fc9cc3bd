//! The position history's pending bias rescales.

use std::collections::VecDeque;

use nalgebra::{Matrix4, Matrix4x3, Vector4};

use super::Past;

/// The rescales ([`super::PositionKf::rescale_bias`], [`super::PositionKf::rescale_cov`]) not
/// yet applied to every history point.
///
/// A rescale multiplies the GNSS error state (a bias rescale: its mean and uncertainty) or the
/// uncertainty alone (a covariance rescale, from a given row) of the current state and of every
/// history point by its factor (with adaptive noise, up to one of each per fix). A fix reads or corrects only the few newest
/// points, so a history point takes its pending factors when it is next read or corrected, one
/// by one in their order: every value goes through the same multiplications as if each rescale
/// had been applied to the whole history at once (bit for bit), and points that leave the
/// history unread never take them.
#[derive(Debug, Clone, Default)]
pub(super) struct BiasRescales {
    /// Rescales `start`, `start + 1`, …, oldest first.
    pub(super) factors: VecDeque<Rescale>,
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
        for &r in self.factors.range(from..) {
            r.apply(&mut p.s, &mut p.p, &mut p.p_sc);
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

/// One rescale: rows and columns `first..4` of the covariance and rows of the consider
/// cross-covariance × `k`, and with `mean` the state's rows `first..4` too.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rescale {
    pub(super) k: f64,
    pub(super) first: usize,
    pub(super) mean: bool,
}

impl Rescale {
    /// The GNSS error state b × `k`: mean, covariance and cross-covariance.
    pub(super) fn bias(k: f64) -> Self {
        Self {
            k,
            first: 2,
            mean: true,
        }
    }

    /// The uncertainty alone × `k` from row `first` (0: the position's too; 2: the error state's).
    pub(super) fn cov(k: f64, first: usize) -> Self {
        Self {
            k,
            first,
            mean: false,
        }
    }

    /// Apply to a state, its covariance and cross-covariance.
    #[inline]
    pub(super) fn apply(
        self,
        s: &mut Vector4<f64>,
        p: &mut Matrix4<f64>,
        psc: &mut Matrix4x3<f64>,
    ) {
        let k = self.k;
        for i in self.first..4 {
            if self.mean {
                s[i] *= k;
            }
            for j in 0..4 {
                p[(i, j)] *= k;
                p[(j, i)] *= k;
            }
            for c in 0..3 {
                psc[(i, c)] *= k;
            }
        }
    }
}
