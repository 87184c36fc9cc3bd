//! Device counters → measurement epochs, so scheduling jitter does not reach the filter.
//!
//! A FOG or IMU read that the OS scheduler delays by 30 ms used to be dated 30 ms late (arrival
//! − latency). Most fixed-rate devices number or time-stamp their own samples: the KVH binary
//! word has a 2-bit sync counter (one count per sample at the configured rate), Xsens MTData2
//! carries SampleTimeFine (10 kHz ticks, 32-bit wrap). [`DeviceClock`] unwraps such a counter
//! into device seconds and maps them onto the monotonic axis with the same minimum-delay
//! [`TimeMapper`] the GPS uses: the least-delayed sample in the window fixes the offset, every
//! other sample keeps the device's own spacing.
//!
//! What a short counter cannot tell, and what is done about it:
//! - **Lost samples.** A 2-bit counter sees 1–3 lost samples (counted in [`DeviceClock::gaps`]);
//!   4 or more lost in a row look like fewer. Two guards keep that from dating samples early for
//!   a whole mapper window: a source silent for longer than `reset_gap_s` starts a new segment
//!   (the offset is learnt again), and when the minimum delay over the last
//!   [`SHORT_WINDOW_S`] stays more than [`SLIP_S`] above the long window's, the counter has
//!   slipped and the long window is re-anchored. Only sample counters slip; a time-stamp
//!   counter (SampleTimeFine, slcan milliseconds) is a clock, and at 10–50 Hz a loaded machine
//!   can delay every sample of a second by more than [`SLIP_S`] (measured: re-anchoring the
//!   10 Hz slcan clock on that made the loaded live p95 1.9 m instead of 0.12 m).
//! - **Clock rate.** A device clock slower than the monotonic clock by ε makes the 30 s minimum
//!   up to 30 s × ε stale (3 ms at 100 ppm); for sample counters the slip guard bounds it at
//!   [`SLIP_S`].
//!
//! Pure functions of (arrival, counter) sequences: replay gives the same epochs bit for bit.

use crate::time_map::TimeMapper;

/// Window of the long (dating) minimum, s: as the GPS mapper's.
pub const LONG_WINDOW_S: f64 = 30.0;
/// Window of the short minimum that detects a slipped counter, s.
pub const SHORT_WINDOW_S: f64 = 1.0;
/// A short-window minimum this far above the long one means the counter slipped, s. Larger than
/// any scheduling delay that lasts a whole second on a loaded machine would be implausible;
/// smaller than the 40 ms a 20 Hz GPS period would make visible.
pub const SLIP_S: f64 = 0.02;

/// Unwraps a counter of `modulus` values into a monotone tick count.
#[derive(Debug, Clone)]
pub struct CounterUnwrap {
    modulus: u64,
    per_sample: bool,
    last_raw: Option<u64>,
    ticks: i64,
    /// Samples the counter says were skipped (per-sample counters only).
    pub gaps: u64,
}

impl CounterUnwrap {
    /// `per_sample`: the counter advances by exactly one per sample (a step of 0 is a whole
    /// wrap, never a repeat); otherwise it is a time stamp (a step of 0 is a repeat, a step of
    /// more than half the range is backwards).
    pub fn new(modulus: u64, per_sample: bool) -> Self {
        Self {
            modulus: modulus.max(2),
            per_sample,
            last_raw: None,
            ticks: 0,
            gaps: 0,
        }
    }

    /// Feed the raw counter; returns the unwrapped ticks (the first value starts at the raw
    /// value itself, so a time-stamp counter keeps its own zero).
    pub fn unwrap(&mut self, raw: u64) -> i64 {
        let m = self.modulus;
        let raw = raw % m;
        let Some(last) = self.last_raw.replace(raw) else {
            self.ticks = raw as i64;
            return self.ticks;
        };
        let fwd = (raw + m - last) % m;
        let step = if self.per_sample {
            let s = if fwd == 0 { m } else { fwd };
            self.gaps += s - 1;
            s as i64
        } else if fwd > m / 2 {
            fwd as i64 - m as i64
        } else {
            fwd as i64
        };
        self.ticks += step;
        self.ticks
    }
}

/// A fixed-rate device's counter mapped onto the monotonic axis.
#[derive(Debug, Clone)]
pub struct DeviceClock {
    unwrap: CounterUnwrap,
    tick_s: f64,
    latency_s: f64,
    reset_gap_s: f64,
    long: TimeMapper,
    short: TimeMapper,
    last_arrival_s: Option<f64>,
    segment_start_s: f64,
    /// New segments started after a silence, and re-anchors after a slip.
    pub resets: u64,
}

impl DeviceClock {
    /// A clock for a counter of `modulus` values, one tick = `tick_s`; `latency_s` is the
    /// device's minimum transport latency (as for the GPS mapper); a silence longer than
    /// `reset_gap_s` starts a new segment.
    pub fn new(
        modulus: u64,
        per_sample: bool,
        tick_s: f64,
        latency_s: f64,
        reset_gap_s: f64,
    ) -> Self {
        Self {
            unwrap: CounterUnwrap::new(modulus, per_sample),
            tick_s,
            latency_s,
            reset_gap_s,
            long: TimeMapper::new(LONG_WINDOW_S, latency_s),
            short: TimeMapper::new(SHORT_WINDOW_S, latency_s),
            last_arrival_s: None,
            segment_start_s: f64::NEG_INFINITY,
            resets: 0,
        }
    }

    /// KVH DSP-3000 binary: 2-bit sync counter, one count per sample at `period_s`.
    pub fn kvh(period_s: f64, latency_s: f64) -> Self {
        // The counter repeats every 4 samples (4 ms at 1 kHz): a silence cannot be told from
        // lost samples. A scheduling stall loses nothing (the bytes wait in the UART buffer),
        // so only a silence of 1 s, longer than any stall, starts a new segment; shorter
        // device gaps are caught by the slip guard.
        Self::new(4, true, period_s, latency_s, 1.0)
    }

    /// Xsens SampleTimeFine: 10 kHz ticks, 32-bit wrap (≈ 5 days): unambiguous across any
    /// silence, so segments never reset on gaps.
    pub fn xsens_sample_time_fine(latency_s: f64) -> Self {
        Self::new(1 << 32, false, 1e-4, latency_s, f64::INFINITY)
    }

    /// Samples the counter says were lost.
    pub fn gaps(&self) -> u64 {
        self.unwrap.gaps
    }

    /// Feed one sample's raw counter and its arrival time; returns its measurement epoch.
    pub fn observe(&mut self, arrival_s: f64, raw: u64) -> f64 {
        if self
            .last_arrival_s
            .is_some_and(|t| arrival_s - t > self.reset_gap_s)
        {
            self.start_segment(arrival_s);
        }
        if self.last_arrival_s.is_none() {
            self.segment_start_s = arrival_s;
        }
        self.last_arrival_s = Some(arrival_s);
        let dev_s = self.unwrap.unwrap(raw) as f64 * self.tick_s;
        let t = self.long.observe(arrival_s, dev_s);
        if !self.unwrap.per_sample {
            return t; // a time stamp does not slip
        }
        self.short.observe(arrival_s, dev_s);
        let (Some(long), Some(short)) = (self.long.offset_s(), self.short.offset_s()) else {
            return t;
        };
        if short - long > SLIP_S && arrival_s - self.segment_start_s >= SHORT_WINDOW_S {
            // Every sample of the last second was later than the long minimum by > SLIP_S:
            // no scheduler does that, a slipped counter does.
            self.long = self.short.resized(LONG_WINDOW_S);
            self.segment_start_s = arrival_s;
            self.resets += 1;
            return dev_s + short;
        }
        t
    }

    fn start_segment(&mut self, arrival_s: f64) {
        self.long = TimeMapper::new(LONG_WINDOW_S, self.latency_s);
        self.short = TimeMapper::new(SHORT_WINDOW_S, self.latency_s);
        self.segment_start_s = arrival_s;
        self.resets += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny deterministic generator (xorshift) for jitter.
    fn jitter(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state % 1_000_000) as f64 * 1e-6
    }

    /// 1 kHz KVH, reads delayed by 0–40 ms and bunched (as under CPU starvation): the epoch
    /// error of sample k is exactly min over i ≤ k of its delay beyond the minimum latency
    /// (the mapper can only know the fastest sample so far), so it never grows, reaches zero at
    /// the first undelayed sample and the spacing is then the device's 1 ms.
    #[test]
    fn jittered_arrivals_keep_the_device_spacing() {
        let (period, lat) = (0.001, 0.0005);
        let mut c = DeviceClock::kvh(period, lat);
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        let mut min_j = f64::INFINITY;
        let mut epochs = Vec::new();
        for read in 0..1000u64 {
            // A read every 5 samples, stamped when its last sample came in, plus a scheduling
            // delay of 0–40 ms, except that read 3 goes through at once.
            let j = if read == 3 {
                0.0
            } else {
                0.04 * jitter(&mut s)
            };
            let arrival = 10.0 + (read * 5 + 4) as f64 * period + lat + j;
            for k in read * 5..read * 5 + 5 {
                let t = 10.0 + k as f64 * period;
                // Delay of this sample beyond the minimum latency.
                min_j = min_j.min(arrival - lat - t);
                let e = c.observe(arrival, k % 4);
                assert!(
                    (e - t - min_j).abs() < 1e-9,
                    "k {k}: error {} vs {min_j}",
                    e - t
                );
                epochs.push(e);
            }
        }
        // Exact after the first undelayed read (k = 15..19).
        for w in epochs[20..].windows(2) {
            assert!(((w[1] - w[0]) - period).abs() < 1e-9, "{w:?}");
        }
        assert_eq!((c.gaps(), c.resets), (0, 0));
    }

    #[test]
    fn two_bit_counter_counts_lost_samples_and_silence_starts_a_segment() {
        let mut c = DeviceClock::kvh(0.001, 0.0);
        let mut t = 0.0;
        for k in [0u64, 1, 2, 4, 5] {
            // Sample 3 lost: the counter steps by 2, the epoch keeps the true time.
            t = k as f64 * 0.001;
            let e = c.observe(t, k % 4);
            assert!((e - t).abs() < 1e-12, "{k}: {e}");
        }
        assert_eq!(c.gaps(), 1);
        // 1.5 s silent (1500 samples lost: the counter cannot tell): a new segment, dated again
        // from its own least-delayed sample.
        let t1 = t + 1.5;
        let e = c.observe(t1, 2);
        assert!((e - t1).abs() < 1e-12);
        assert_eq!(c.resets, 1);
        let e = c.observe(t1 + 0.001, 3);
        assert!((e - t1 - 0.001).abs() < 1e-12);
    }

    /// 24 samples lost to line noise without a silence (a multiple of 4: the 2-bit counter
    /// comes back to the same value and says nothing was lost): the count falls 24 ms behind
    /// and every later sample looks 24 ms late. Once the short window holds only such samples
    /// (1 s after the last good one, at t = 0.999 s) the long window is re-anchored and the
    /// error is zero again. A slip below
    /// SLIP_S is never re-anchored: that is the residual this guard allows.
    #[test]
    fn slipped_counter_is_reanchored() {
        let mut c = DeviceClock::kvh(0.001, 0.0);
        let mut worst_after = 0.0f64;
        for k in 0..4000u64 {
            let lost = if k >= 1000 { 24 } else { 0 };
            let t = (k + lost) as f64 * 0.001;
            let e = c.observe(t, (k + lost) % 4);
            if k >= 1000 && t < 0.999 + SHORT_WINDOW_S - 1e-6 {
                assert!((t - e - 0.024).abs() < 1e-9, "k {k}: error {}", e - t);
            }
            if t > 0.999 + SHORT_WINDOW_S + 0.0015 {
                worst_after = worst_after.max((e - t).abs());
            }
        }
        assert_eq!(c.resets, 1);
        assert!(worst_after < 1e-9, "error after re-anchor {worst_after}");
    }

    #[test]
    fn sample_time_fine_wraps_at_32_bits() {
        let mut c = DeviceClock::xsens_sample_time_fine(0.0);
        let start = (1u64 << 32) - 150; // 15 ms before the wrap
        for k in 0..10u64 {
            let raw = (start + k * 100) % (1 << 32); // 100 Hz
            let t = 5.0 + k as f64 * 0.01;
            let e = c.observe(t, raw);
            assert!((e - t).abs() < 1e-9, "{k}: {e} vs {t}");
        }
        // Hours of silence do not reset it: the counter is unambiguous.
        let e = c.observe(5.09 + 3600.0, (start + 9 * 100 + 36_000_000) % (1 << 32));
        assert!((e - 3605.09).abs() < 1e-6);
        assert_eq!(c.resets, 0);
    }

    #[test]
    fn timestamp_counter_steps_back_and_repeats() {
        let mut u = CounterUnwrap::new(1000, false);
        assert_eq!(u.unwrap(990), 990);
        assert_eq!(u.unwrap(5), 1005);
        assert_eq!(u.unwrap(5), 1005);
        assert_eq!(u.unwrap(995), 995);
        let mut p = CounterUnwrap::new(4, true);
        assert_eq!([0, 1, 1, 2].map(|r| p.unwrap(r)), [0, 1, 5, 6]);
        assert_eq!(p.gaps, 3);
    }
}
