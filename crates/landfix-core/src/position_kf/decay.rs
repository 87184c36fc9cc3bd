//! The Gauss-Markov transitions' exp(−Δt/τ), remembered per step length.

/// exp(−Δt/τ) for the Gauss-Markov transitions, remembered per step length Δt (τ fixed per
/// cache): the steps are sums of the output period, whose rounding gives a handful of distinct
/// Δt (the covariance steps a handful of multiples), so one remembered Δt missed about half the
/// time. Direct-mapped on a hash of Δt's bits; exact: an entry holds exp(−Δt/τ) of its Δt, bit
/// for bit (the empty ones that of the NaN whose bits mark them).
#[derive(Debug, Clone, Copy)]
pub(crate) struct DecayCache {
    /// (Δt bits, exp(−Δt/τ)).
    entries: [(u64, f64); DecayCache::LEN],
    tau: f64,
}

impl DecayCache {
    const LEN: usize = 8;
    /// The bits of an empty entry (a NaN).
    const EMPTY: u64 = u64::MAX;

    pub(crate) fn new(tau: f64) -> Self {
        let empty = (-f64::from_bits(Self::EMPTY) / tau).exp();
        Self {
            entries: [(Self::EMPTY, empty); Self::LEN],
            tau,
        }
    }

    /// exp(−dt/τ).
    #[inline]
    pub(crate) fn get(&mut self, dt: f64) -> f64 {
        let key = dt.to_bits();
        let i = (key.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 61) as usize;
        let e = &mut self.entries[i];
        if e.0 != key {
            *e = (key, (-dt / self.tau).exp());
        }
        e.1
    }
}
