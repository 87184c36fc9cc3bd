//! Arrival times for a raw capture that has no sidecar: from the device's own time.
//!
//! A capture without an arrival sidecar still carries time, in each device's own terms. Each
//! message gets the arrival second it would have had with no transport jitter, on one axis
//! whose zero is the capture start (the earliest GPS time any source gives):
//!
//! | device | its time | arrival on the capture axis |
//! |---|---|---|
//! | NovAtel | header GPS week + ms | GPS time − start + `latency_s` |
//! | UBX | NAV-PVT iTOW in the week of its UTC date (when valid), NAV-DOP iTOW in that week | same |
//! | NMEA | UTC time of day + the last RMC date | same (nothing before the first date) |
//! | KVH | record count (binary: unwrapped sync counter) × `sample_period_s` | count × period + `latency_s` |
//! | Xsens | SampleTimeFine (10 kHz) since the first record; else record count × `sample_period_s` | same |
//! | candump | the log's time stamps (Unix time → GPS time when they look like it, > 1e8 s; else since the first line) | stamp − start |
//!
//! Counted devices (KVH, Xsens) are assumed to start with the capture; their count over the
//! capture is checked against the GPS time span ([`CaptureClock::counted_span_s`]) and the
//! drift reported, which also shows a wrong `sample_period_s`. A message without time (ESF, GGA
//! before the first RMC) takes the previous arrival of its source.

use crate::counter_time::CounterUnwrap;
use landfix_core::gps_time::{days_from_civil, gps_of_utc};
use landfix_proto::{Format, Message};

const SECONDS_PER_WEEK: f64 = landfix_core::gps_time::SECONDS_PER_WEEK;
/// A candump stamp above this is Unix time (1973 onwards), s.
const UNIX_STAMP_MIN_S: f64 = 1e8;

/// What a source's messages say about GPS time, with the state that needs (NMEA date, UBX week).
#[derive(Debug, Clone, Default)]
pub struct GpsTimeOf {
    nmea_days: Option<i64>,
    ubx_week: Option<(i64, u32)>,
}

impl GpsTimeOf {
    /// GPS seconds since the GPS epoch of a message, when it carries absolute time.
    pub fn of(&mut self, m: &Message) -> Option<f64> {
        let week_ms = |w: u16, tow_s: f64| f64::from(w) * SECONDS_PER_WEEK + tow_s;
        match m {
            Message::BestPos(p) => Some(week_ms(p.header.gps_week, p.header.gps_tow_s)),
            Message::BestVel(v) => Some(week_ms(v.header.gps_week, v.header.gps_tow_s)),
            Message::PsrDop(d) => Some(week_ms(d.header.gps_week, d.header.gps_tow_s)),
            Message::NavPvt(p) => {
                let g = crate::convert::nav_pvt_gps_s(p)?;
                self.ubx_week = Some(((g / SECONDS_PER_WEEK).floor() as i64, p.gps_tow_ms));
                Some(g)
            }
            Message::NavDop(d) => {
                let (week, pvt_ms) = self.ubx_week?;
                let diff = i64::from(d.gps_tow_ms) - i64::from(pvt_ms);
                let week = week - i64::from(diff > 302_400_000) + i64::from(diff < -302_400_000);
                Some(week as f64 * SECONDS_PER_WEEK + f64::from(d.gps_tow_ms) * 1e-3)
            }
            Message::Rmc(r) => {
                if let Some(d) = r.utc_date {
                    self.nmea_days = Some(days_from_civil(
                        i64::from(d.year),
                        u32::from(d.month),
                        u32::from(d.day),
                    ));
                }
                Some(gps_of_utc(self.nmea_days?, r.utc_time_s?))
            }
            Message::Gga(g) => Some(gps_of_utc(self.nmea_days?, g.utc_time_s?)),
            Message::Can(f) => {
                let t = f.timestamp_ns? as f64 * 1e-9;
                (t > UNIX_STAMP_MIN_S).then(|| unix_to_gps(t))
            }
            _ => None,
        }
    }
}

/// Unix seconds (UTC) → GPS seconds.
fn unix_to_gps(unix_s: f64) -> f64 {
    let days = (unix_s / 86_400.0).floor();
    // `gps_of_utc` counts days from the Unix epoch.
    gps_of_utc(days as i64, unix_s - days * 86_400.0)
}

/// Dates one source's messages on the capture axis.
#[derive(Debug, Clone)]
pub struct CaptureClock {
    format: Format,
    latency_s: f64,
    period_s: f64,
    start_gps_s: f64,
    gps: GpsTimeOf,
    last_s: f64,
    kvh: CounterUnwrap,
    stf: CounterUnwrap,
    first_ticks: Option<i64>,
    records: u64,
    first_can_s: Option<f64>,
    gps_span: Option<(f64, f64)>,
    counted: Option<(f64, f64)>,
}

impl CaptureClock {
    /// A clock for a source of `format`; `start_gps_s` is the capture start (0 when no source
    /// gives GPS time), `period_s` the configured sample period of a counted device.
    pub fn new(format: Format, latency_s: f64, period_s: f64, start_gps_s: f64) -> Self {
        Self {
            format,
            latency_s,
            period_s,
            start_gps_s,
            gps: GpsTimeOf::default(),
            last_s: 0.0,
            kvh: CounterUnwrap::new(4, true),
            stf: CounterUnwrap::new(1 << 32, false),
            first_ticks: None,
            records: 0,
            first_can_s: None,
            gps_span: None,
            counted: None,
        }
    }

    /// How this source is dated, for the report.
    pub fn describe(&self) -> &'static str {
        match self.format {
            Format::Novatel => "NovAtel header GPS week + ms",
            Format::Ubx => "UBX NAV-PVT UTC / iTOW",
            Format::Nmea => "NMEA UTC + RMC date",
            Format::KvhBinary => "KVH sync counter × sample_period_s",
            Format::KvhAscii => "KVH record count × sample_period_s",
            Format::Xsens => "Xsens SampleTimeFine (record count × sample_period_s without it)",
            Format::Candump => "candump time stamps",
            _ => "none (arrival = previous)",
        }
    }

    /// The arrival second of `m` on the capture axis.
    pub fn arrival_of(&mut self, m: &Message) -> f64 {
        let t = match m {
            Message::Kvh(k) => {
                let n = match k.sync_counter {
                    Some(c) => self.kvh.unwrap(u64::from(c)),
                    None => self.records as i64,
                };
                self.records += 1;
                Some(self.counted_at(n as f64 * self.period_s) + self.latency_s)
            }
            Message::XsensData(x) => {
                let dev = match x.sample_time_fine {
                    Some(stf) => {
                        let ticks = self.stf.unwrap(u64::from(stf));
                        (ticks - *self.first_ticks.get_or_insert(ticks)) as f64 * 1e-4
                    }
                    None => self.records as f64 * self.period_s,
                };
                self.records += 1;
                Some(self.counted_at(dev) + self.latency_s)
            }
            Message::Can(f) => f.timestamp_ns.map(|ns| {
                let t = ns as f64 * 1e-9;
                match self.gps.of(m) {
                    Some(g) => self.on_gps(g) - self.latency_s,
                    None => t - *self.first_can_s.get_or_insert(t),
                }
            }),
            _ => self.gps.of(m).map(|g| self.on_gps(g)),
        };
        if let Some(t) = t {
            self.last_s = t;
        }
        self.last_s
    }

    fn on_gps(&mut self, g: f64) -> f64 {
        let s = self.gps_span.get_or_insert((g, g));
        s.0 = s.0.min(g);
        s.1 = s.1.max(g);
        g - self.start_gps_s + self.latency_s
    }

    fn counted_at(&mut self, dev_s: f64) -> f64 {
        let c = self.counted.get_or_insert((dev_s, dev_s));
        c.1 = c.1.max(dev_s);
        dev_s
    }

    /// First and last GPS time this source gave, s.
    pub fn gps_span(&self) -> Option<(f64, f64)> {
        self.gps_span
    }

    /// Time the device's own count covered over the capture (KVH, Xsens), s.
    pub fn counted_span_s(&self) -> Option<f64> {
        self.counted.map(|(a, b)| b - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unix_time_maps_to_gps_time_with_leap_seconds() {
        // 2024-01-30 15:31:52 UTC = 1706628712 Unix; GPS − UTC = 18 s then.
        let g = unix_to_gps(1_706_628_712.0);
        let want = gps_of_utc(
            days_from_civil(2024, 1, 30),
            15.0 * 3600.0 + 31.0 * 60.0 + 52.0,
        );
        assert!((g - want).abs() < 1e-6);
        let (week, tow) = landfix_core::gps_time::gps_week_tow(g).unwrap();
        assert_eq!(week, 2299);
        assert!((tow - (2.0 * 86_400.0 + 15.0 * 3600.0 + 31.0 * 60.0 + 52.0 + 18.0)).abs() < 1e-6);
    }

    #[test]
    fn kvh_counts_with_its_sync_counter() {
        use landfix_proto::kvh::KvhSample;
        let mut c = CaptureClock::new(Format::KvhBinary, 0.0005, 0.001, 0.0);
        let k = |s: u8| {
            Message::Kvh(KvhSample {
                valid: true,
                sync_counter: Some(s),
                ..KvhSample::default()
            })
        };
        let t: Vec<f64> = [0u8, 1, 3, 0]
            .iter()
            .map(|&s| c.arrival_of(&k(s)))
            .collect();
        // Sample 2 lost: the third record is 3 ms after the first.
        for (got, want) in t.iter().zip([0.0005, 0.0015, 0.0035, 0.0045]) {
            assert!((got - want).abs() < 1e-12, "{t:?}");
        }
        assert!((c.counted_span_s().unwrap() - 0.004).abs() < 1e-12);
    }
}
