//! Time: one monotonic clock for every arrival stamp, and its mapping onto GPS time.
//!
//! The estimator needs every sample on **one** monotonic axis. The daemon's axis is
//! [`MonoClock`]: nanoseconds since the daemon started, read from `std::time::Instant`
//! (CLOCK_MONOTONIC on Linux, which NTP may slew but never steps). Readers stamp each read with it
//! the moment `read()` returns.
//!
//! Measurement epochs on that axis:
//! - **Devices with their own time** (a GPS receiver stamps each fix with GPS week and seconds):
//!   the [`TimeMapper`] learns `offset = arrival − device_time` as the **minimum** over a sliding
//!   window (the fastest message saw the least transport and scheduling delay, so the minimum is
//!   the best estimate of the true offset plus the irreducible latency), then subtracts the
//!   configured `latency_s`. A fix's epoch is `device_time + offset`: it no longer inherits
//!   the jitter of the serial line or of the OS scheduler.
//! - **Devices without time** (FOG, IMU, CAN speed): `arrival − latency_s`.
//!
//! The same offset maps a solution epoch back to GPS time for the UDP packet.
//!
//! Everything here is a pure function of its inputs, so replaying the recorded arrival times
//! gives the same epochs bit for bit.

use std::collections::VecDeque;
use std::time::Instant;

pub use landfix_core::gps_time::SECONDS_PER_WEEK;

/// The daemon's monotonic clock: nanoseconds since creation.
#[derive(Debug, Clone, Copy)]
pub struct MonoClock {
    origin: Instant,
}

impl Default for MonoClock {
    fn default() -> Self {
        Self::new()
    }
}

impl MonoClock {
    /// Start the clock now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }

    /// Nanoseconds since start (u64 lasts 584 years).
    pub fn now_ns(&self) -> u64 {
        self.origin.elapsed().as_nanos() as u64
    }

    /// The `Instant` of a stamp (for sleeping until it).
    pub fn instant_of(&self, t_ns: u64) -> Instant {
        self.origin + std::time::Duration::from_nanos(t_ns)
    }
}

/// Nanoseconds → seconds on the estimator's axis.
pub fn ns_to_s(t_ns: u64) -> f64 {
    t_ns as f64 * 1e-9
}

/// Learns the offset between the monotonic axis and a device's clock (GPS time).
#[derive(Debug, Clone)]
pub struct TimeMapper {
    window_s: f64,
    /// (arrival_s, arrival_s − device_s), increasing in the second element: a monotone deque for
    /// the sliding-window minimum.
    window: VecDeque<(f64, f64)>,
    latency_s: f64,
}

impl TimeMapper {
    /// A mapper with a `window_s` sliding window and the device's minimum transport latency.
    pub fn new(window_s: f64, latency_s: f64) -> Self {
        Self {
            window_s,
            window: VecDeque::new(),
            latency_s,
        }
    }

    /// Feed one device time stamp (e.g. GPS seconds since the GPS epoch) and its arrival time;
    /// returns the measurement epoch on the monotonic axis.
    pub fn observe(&mut self, arrival_s: f64, device_s: f64) -> f64 {
        let d = arrival_s - device_s;
        if !d.is_finite() {
            return arrival_s - self.latency_s;
        }
        // A late or out-of-order stamp has a larger difference and leaves the minimum alone; a
        // device clock that jumped ahead gives a smaller one and becomes the minimum at once.
        // A clock that jumped back is adopted when the old minimum leaves the window.
        while let Some(&(_, back)) = self.window.back() {
            if back >= d {
                self.window.pop_back();
            } else {
                break;
            }
        }
        self.window.push_back((arrival_s, d));
        while let Some(&(t, _)) = self.window.front() {
            if arrival_s - t > self.window_s && self.window.len() > 1 {
                self.window.pop_front();
            } else {
                break;
            }
        }
        device_s + self.offset_s().unwrap_or(d)
    }

    /// The same observations under another window length (applied from the next observation).
    pub fn resized(&self, window_s: f64) -> Self {
        Self {
            window_s,
            ..self.clone()
        }
    }

    /// Current `monotonic − device` offset, s (None before the first observation).
    pub fn offset_s(&self) -> Option<f64> {
        self.window.front().map(|&(_, d)| d - self.latency_s)
    }

    /// Device time of a monotonic epoch.
    pub fn device_time_of(&self, mono_s: f64) -> Option<f64> {
        self.offset_s().map(|o| mono_s - o)
    }

    /// GPS week and time of week of a monotonic epoch, when the device time is GPS seconds since
    /// the GPS epoch (1980-01-06).
    pub fn gps_week_tow(&self, mono_s: f64) -> Option<(u16, f64)> {
        landfix_core::gps_time::gps_week_tow(self.device_time_of(mono_s)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_latency_defines_offset() {
        let mut m = TimeMapper::new(30.0, 0.002);
        let gps0 = 2209.0 * SECONDS_PER_WEEK + 100.0;
        // Fixes every 50 ms; arrival = mono origin 10 s + transport 5 ms + jitter 0..4 ms.
        let jitter_ms = [3.0, 0.0, 4.0, 1.0, 2.0, 0.5, 3.5];
        let mut epochs = Vec::new();
        for (i, j) in jitter_ms.iter().enumerate() {
            let dev = gps0 + 0.05 * i as f64;
            let arr = 10.0 + 0.05 * i as f64 + 0.005 + j * 1e-3;
            epochs.push(m.observe(arr, dev));
        }
        // After the zero-jitter fix (i = 1), offset = 10 − gps0 + 5 ms − 2 ms latency.
        let expect = 10.0 - gps0 + 0.003;
        assert!((m.offset_s().unwrap() - expect).abs() < 1e-6);
        // Later epochs are spaced exactly 50 ms: jitter no longer leaks into them.
        for w in epochs[1..].windows(2) {
            assert!(((w[1] - w[0]) - 0.05).abs() < 1e-6, "{w:?}");
        }
        let (week, tow) = m.gps_week_tow(10.0 + 0.003 + 1.0).unwrap();
        assert_eq!(week, 2209);
        assert!((tow - 101.0).abs() < 1e-6);
    }

    #[test]
    fn window_forgets_old_minimum_and_follows_jumps_ahead() {
        let mut m = TimeMapper::new(1.0, 0.0);
        m.observe(0.0, -5.0); // d = 5.0
        m.observe(0.5, -5.2); // d = 5.7
        m.observe(2.0, -3.5); // d = 5.5; first one has left the 1 s window
        assert!((m.offset_s().unwrap() - 5.5).abs() < 1e-12);
        m.observe(2.2, -3.0); // a faster message: d = 5.2 < 5.5 becomes the minimum
        assert!((m.offset_s().unwrap() - 5.2).abs() < 1e-12);
        m.observe(2.25, -4.0); // a late (out-of-order) stamp: d = 6.25, minimum unchanged
        assert!((m.offset_s().unwrap() - 5.2).abs() < 1e-12);
        m.observe(2.3, -1.0); // device clock jumped ahead: d = 3.3 is the minimum at once
        assert!((m.offset_s().unwrap() - 3.3).abs() < 1e-12);
    }

    #[test]
    fn mono_clock_is_monotonic() {
        let c = MonoClock::new();
        let a = c.now_ns();
        let b = c.now_ns();
        assert!(b >= a);
    }
}
