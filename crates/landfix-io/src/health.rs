//! Sensor health: per-source rate, last-seen age, framing errors; silence → unhealthy bit.
//!
//! Two kinds of numbers live here:
//! - [`SourceHealth`] is computed by the estimator thread from the data itself (arrival times of
//!   decoded samples, framing statistics), so a replay reproduces it exactly;
//! - [`SourceCounters`] are atomics shared with the reader threads for what only they can see
//!   (bytes read, queue overflows, device reopen count, connected or not).
//!
//! A sensor kind (GNSS, FOG, IMU, odometer, heading) is healthy when some source delivered a
//! sample of that kind within that source's `timeout_s` (a configured silence budget), judged at
//! the time the caller gives (the latest arrival when replaying; the wall clock for heartbeats).

use landfix_core::SensorKind;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Counters shared between a reader thread and the rest of the daemon.
#[derive(Debug, Default)]
pub struct SourceCounters {
    /// Reads that delivered bytes.
    pub chunks: AtomicU64,
    /// Bytes read.
    pub bytes: AtomicU64,
    /// Chunks the estimator queue had no room for (the estimator fell behind).
    pub estimator_overflow: AtomicU64,
    /// Chunks the recorder queue had no room for (the disk cannot keep up).
    pub recorder_overflow: AtomicU64,
    /// Successful (re)opens of the device.
    pub opens: AtomicU64,
    /// Times the device vanished (read error / hang-up) after being open.
    pub vanished: AtomicU64,
    /// True while the device is open.
    pub connected: AtomicBool,
    /// Arrival stamp of the latest read, ns on the daemon clock (latency measurements).
    pub last_arrival_ns: AtomicU64,
}

/// A plain copy of [`SourceCounters`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CountersSnapshot {
    /// Reads that delivered bytes.
    pub chunks: u64,
    /// Bytes read.
    pub bytes: u64,
    /// Estimator queue overflows.
    pub estimator_overflow: u64,
    /// Recorder queue overflows.
    pub recorder_overflow: u64,
    /// Successful opens.
    pub opens: u64,
    /// Vanish events.
    pub vanished: u64,
    /// Open now.
    pub connected: bool,
}

impl SourceCounters {
    /// Copy the counters.
    pub fn snapshot(&self) -> CountersSnapshot {
        let r = |a: &AtomicU64| a.load(Ordering::Relaxed);
        CountersSnapshot {
            chunks: r(&self.chunks),
            bytes: r(&self.bytes),
            estimator_overflow: r(&self.estimator_overflow),
            recorder_overflow: r(&self.recorder_overflow),
            opens: r(&self.opens),
            vanished: r(&self.vanished),
            connected: self.connected.load(Ordering::Relaxed),
        }
    }
}

/// Data-derived health of one source.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceHealth {
    /// Source name.
    pub name: String,
    /// Silence budget, s.
    pub timeout_s: f64,
    /// Bit per [`SensorKind`] this source has produced.
    pub kinds_mask: u8,
    /// Arrival time of the last decoded sample, s (monotonic axis).
    pub last_sample_s: Option<f64>,
    /// Arrival time of the last bytes, s.
    pub last_bytes_s: Option<f64>,
    /// Samples decoded.
    pub samples: u64,
    /// Sample rate over the last full second, Hz.
    pub rate_hz: f64,
    /// Frames that failed their checksum.
    pub checksum_errors: u64,
    /// Times the framer found frames again after garbage.
    pub resyncs: u64,
    /// Bytes discarded by the framer.
    pub bytes_skipped: u64,
    /// Decoded frames that could not become a sample (unsupported message, DBC mismatch, …).
    pub unusable: u64,
    /// Longest gap between two consecutive byte arrivals, s (shows an unplug in the status).
    pub max_gap_s: f64,
    rate_window_start_s: Option<f64>,
    rate_window_count: u64,
}

impl SourceHealth {
    /// A source that has not produced anything yet.
    pub fn new(name: &str, timeout_s: f64) -> Self {
        Self {
            name: name.to_string(),
            timeout_s,
            kinds_mask: 0,
            last_sample_s: None,
            last_bytes_s: None,
            samples: 0,
            rate_hz: 0.0,
            checksum_errors: 0,
            resyncs: 0,
            bytes_skipped: 0,
            unusable: 0,
            max_gap_s: 0.0,
            rate_window_start_s: None,
            rate_window_count: 0,
        }
    }

    /// Bytes arrived at `t_s`.
    pub fn on_bytes(&mut self, t_s: f64) {
        if let Some(last) = self.last_bytes_s {
            self.max_gap_s = self.max_gap_s.max(t_s - last);
        }
        self.last_bytes_s = Some(t_s);
    }

    /// A sample of `kind` arrived at `t_s`.
    pub fn on_sample(&mut self, kind: SensorKind, t_s: f64) {
        self.kinds_mask |= 1 << kind.bit();
        self.samples += 1;
        self.last_sample_s = Some(t_s);
        match self.rate_window_start_s {
            None => {
                self.rate_window_start_s = Some(t_s);
                self.rate_window_count = 0;
            }
            Some(t0) => {
                self.rate_window_count += 1;
                if t_s - t0 >= 1.0 {
                    self.rate_hz = self.rate_window_count as f64 / (t_s - t0);
                    self.rate_window_start_s = Some(t_s);
                    self.rate_window_count = 0;
                }
            }
        }
    }

    /// Seconds since the last sample, at `now_s`.
    pub fn age_s(&self, now_s: f64) -> Option<f64> {
        self.last_sample_s.map(|t| now_s - t)
    }

    /// Healthy at `now_s`: a sample within the timeout.
    pub fn is_healthy(&self, now_s: f64) -> bool {
        self.age_s(now_s).is_some_and(|a| a <= self.timeout_s)
    }
}

/// Health mask over all sources: bit per [`SensorKind`] set when any source of that kind is
/// healthy at `now_s`.
pub fn health_mask(sources: &[SourceHealth], now_s: f64) -> u8 {
    sources
        .iter()
        .filter(|s| s.is_healthy(now_s))
        .fold(0, |m, s| m | s.kinds_mask)
}

/// Names of the kinds in a mask, for logs.
pub fn mask_names(mask: u8) -> Vec<&'static str> {
    SensorKind::ALL
        .iter()
        .filter(|k| mask & (1 << k.bit()) != 0)
        .map(|k| match k {
            SensorKind::Gnss => "gnss",
            SensorKind::Fog => "fog",
            SensorKind::Imu => "imu",
            SensorKind::Odometer => "odometer",
            SensorKind::Heading => "heading",
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silence_clears_the_bit() {
        let mut gps = SourceHealth::new("gps", 0.5);
        let mut fog = SourceHealth::new("fog", 0.05);
        for i in 0..=40 {
            let t = i as f64 * 0.05;
            gps.on_bytes(t);
            gps.on_sample(SensorKind::Gnss, t);
        }
        for i in 0..=2000 {
            let t = i as f64 * 0.001;
            fog.on_sample(SensorKind::Fog, t);
        }
        let all = [gps.clone(), fog.clone()];
        assert_eq!(health_mask(&all, 2.0), 0b11);
        // 0.1 s later the FOG (50 ms budget) is silent, the GPS (500 ms) is not.
        assert_eq!(health_mask(&all, 2.1), 0b01);
        assert_eq!(health_mask(&all, 2.6), 0);
        assert!((gps.rate_hz - 20.0).abs() < 1e-9, "{}", gps.rate_hz);
        assert!((fog.rate_hz - 1000.0).abs() < 1e-6, "{}", fog.rate_hz);
        assert_eq!(mask_names(0b1001), vec!["gnss", "odometer"]);
    }

    #[test]
    fn gap_is_remembered() {
        let mut h = SourceHealth::new("x", 1.0);
        for t in [0.0, 0.1, 0.2, 3.2, 3.3] {
            h.on_bytes(t);
        }
        assert!((h.max_gap_s - 3.0).abs() < 1e-12);
    }
}
