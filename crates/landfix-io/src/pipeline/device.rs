//! The deterministic heart of the daemon: reads in, solutions out.
//!
//! [`Pipeline::push_read`] takes one read (source, arrival time, bytes) and runs it through that
//! source's landfix-proto [`StreamDecoder`] (framing, checksums, resynchronisation), the
//! [`SourceConverter`] (units, frames, time rules) and the core [`Engine`], appending every
//! solution that became due. It keeps per-source [`SourceHealth`] from the same data.
//!
//! It has no clock, no thread, no I/O: live (`runtime`) and replay (`mcap_replay`) drive the
//! very same object with the very same reads in the very same order, so they produce the same
//! solutions bit for bit.

use crate::IoError;
use crate::config::DaemonConfig;
use crate::convert::{SourceConverter, spec_for_can, spec_for_serial};
use crate::health::{SourceHealth, health_mask};
use crate::output::GnssInfo;
use crate::time_map::ns_to_s;
use landfix_core::config::Config;
use landfix_core::engine::Engine;
use landfix_core::{Sample, SensorData, SensorKind, Solution};
use landfix_proto::StreamDecoder;
use std::collections::BTreeMap;

struct PipeSource {
    decoder: StreamDecoder,
    conv: SourceConverter,
}

/// The device part of the pipeline: per source a landfix-proto decoder and a converter, and the
/// per-source health and GNSS info from the same data; reads in, samples out (no estimator).
pub struct DeviceDecoder {
    sources: Vec<PipeSource>,
    health: Vec<SourceHealth>,
    latest_arrival_s: f64,
    reads: u64,
    gnss: GnssInfo,
}

/// Decoders + converters + estimator for all sources of one configuration.
pub struct Pipeline {
    dev: DeviceDecoder,
    engine: Engine,
    samples: Vec<Sample>,
}

/// The estimator configuration of a daemon config: its `[estimator]` table, with the output
/// rate taken from `[udp] rate_hz`.
pub fn estimator_config(cfg: &DaemonConfig) -> Result<Config, IoError> {
    let mut c = match &cfg.estimator {
        Some(t) => {
            let text = toml::to_string(t).map_err(|e| IoError::Estimator(e.to_string()))?;
            Config::from_toml_str(&text).map_err(|e| IoError::Estimator(e.to_string()))?
        }
        None => Config::default(),
    };
    c.engine.output_rate_hz = cfg.udp.rate_hz;
    c.validate()
        .map_err(|e| IoError::Estimator(e.to_string()))?;
    Ok(c)
}

/// Read every DBC file a configuration names (path → text), for the pipeline and the recording.
pub fn load_dbc_files(cfg: &DaemonConfig) -> Result<BTreeMap<String, String>, IoError> {
    let mut m = BTreeMap::new();
    for d in &cfg.can {
        let key = d.dbc.display().to_string();
        if let std::collections::btree_map::Entry::Vacant(v) = m.entry(key.clone()) {
            v.insert(std::fs::read_to_string(&d.dbc).map_err(|e| IoError::Open(key, e))?);
        }
    }
    Ok(m)
}

impl DeviceDecoder {
    /// Build from a daemon configuration and the DBC texts it names.
    pub fn new(cfg: &DaemonConfig, dbc_files: &BTreeMap<String, String>) -> Result<Self, IoError> {
        let mut sources = Vec::new();
        let mut health = Vec::new();
        for d in &cfg.serial {
            let (spec, opts) = spec_for_serial(d)?;
            sources.push(PipeSource {
                decoder: StreamDecoder::with_options(spec.format, opts),
                conv: SourceConverter::new(spec),
            });
            health.push(SourceHealth::new(&d.name, d.timeout_s));
        }
        for d in &cfg.can {
            let key = d.dbc.display().to_string();
            let text = dbc_files
                .get(&key)
                .ok_or_else(|| IoError::Source(d.name.clone(), format!("DBC {key} not loaded")))?;
            let spec = spec_for_can(d, text)?;
            sources.push(PipeSource {
                decoder: StreamDecoder::new(spec.format),
                conv: SourceConverter::new(spec),
            });
            health.push(SourceHealth::new(&d.name, d.timeout_s));
        }
        Ok(Self {
            sources,
            health,
            latest_arrival_s: 0.0,
            reads: 0,
            gnss: GnssInfo::default(),
        })
    }

    /// Decode one read (source, arrival time, bytes); appends its samples, in the order the
    /// estimator takes them, to `out`. Reads for an unknown source are ignored (a recording
    /// from another configuration).
    pub fn decode_read(
        &mut self,
        source: usize,
        t_arrival_ns: u64,
        bytes: &[u8],
        out: &mut Vec<Sample>,
    ) {
        let (Some(src), Some(health)) = (self.sources.get_mut(source), self.health.get_mut(source))
        else {
            return;
        };
        self.reads += 1;
        let t_s = ns_to_s(t_arrival_ns);
        self.latest_arrival_s = self.latest_arrival_s.max(t_s);
        health.on_bytes(t_s);
        let first = out.len();
        let PipeSource { decoder, conv } = src;
        decoder.feed(bytes, &mut |m| conv.convert(&m, t_s, out));
        let st = decoder.stats();
        health.checksum_errors = st.checksum_failures;
        health.resyncs = st.resyncs;
        health.bytes_skipped = st.bytes_skipped;
        health.unusable = conv.unusable;
        let samples = &mut out[first..];
        // Several gyro records in one read (a batching reader, a burst from the UART) share one
        // arrival stamp; the last is the newest, the others are one nominal period apart
        // (unless their own counter dated them).
        let n_fog = match samples.len() {
            0 | 1 => samples.len(), // (one sample: nothing to back-date either way)
            _ => samples
                .iter()
                .filter(|s| matches!(s.data, SensorData::Fog(_)))
                .count(),
        };
        if n_fog > 1 && !conv.fog_dated_by_counter() {
            let period = conv.gyro_period_s();
            let mut k = n_fog;
            for s in samples
                .iter_mut()
                .filter(|s| matches!(s.data, SensorData::Fog(_)))
            {
                k -= 1;
                s.t_meas_s -= k as f64 * period;
            }
        }
        for s in samples.iter() {
            health.on_sample(s.data.kind(), s.t_arrival_s);
            self.gnss.observe(s);
        }
    }

    /// Decode one read of a capture without arrival stamps: `arrival_of` dates each message on
    /// the pipeline's axis (from the device's own time, [`crate::capture_clock`]); the samples
    /// are appended to `samples` for the caller to merge across sources by arrival and hand,
    /// through [`Self::observe_sample`], to the estimator. Same decoder and converter as
    /// [`Self::decode_read`].
    pub fn decode_dated(
        &mut self,
        source: usize,
        bytes: &[u8],
        arrival_of: &mut dyn FnMut(&landfix_proto::Message) -> f64,
        samples: &mut Vec<Sample>,
    ) {
        let (Some(src), Some(health)) = (self.sources.get_mut(source), self.health.get_mut(source))
        else {
            return;
        };
        self.reads += 1;
        let PipeSource { decoder, conv } = src;
        let mut last = None;
        decoder.feed(bytes, &mut |m| {
            let t = arrival_of(&m);
            last = Some(t);
            conv.convert(&m, t, samples);
        });
        if let Some(t) = last {
            health.on_bytes(t);
        }
        let st = decoder.stats();
        health.checksum_errors = st.checksum_failures;
        health.resyncs = st.resyncs;
        health.bytes_skipped = st.bytes_skipped;
        health.unusable = conv.unusable;
    }

    /// Count one sample of `source` (from [`Self::decode_dated`]) that goes to the estimator
    /// now: health, GNSS info, latest arrival.
    pub fn observe_sample(&mut self, source: usize, s: &Sample) {
        if let Some(h) = self.health.get_mut(source) {
            h.on_sample(s.data.kind(), s.t_arrival_s);
        }
        self.gnss.observe(s);
        self.latest_arrival_s = self.latest_arrival_s.max(s.t_arrival_s);
    }

    /// Samples the device counters of `source` say were lost, and its counter clock resets.
    pub fn counter_stats(&self, source: usize) -> (u64, u64) {
        self.sources
            .get(source)
            .map_or((0, 0), |s| s.conv.counter_stats())
    }

    /// Per-source health (data-derived).
    pub fn health(&self) -> &[SourceHealth] {
        &self.health
    }

    /// Health mask from our silence rule alone.
    pub fn silence_mask(&self, now_s: f64) -> u8 {
        health_mask(&self.health, now_s)
    }

    /// Health mask at `now_s` (monotonic seconds): our silence rule AND the estimator's own mask.
    pub fn health_mask(&self, now_s: f64, engine_mask: u8) -> u8 {
        health_mask(&self.health, now_s) & engine_mask
    }

    /// Latest arrival time seen, s.
    pub fn latest_arrival_s(&self) -> f64 {
        self.latest_arrival_s
    }

    /// Reads fed so far.
    pub fn reads(&self) -> u64 {
        self.reads
    }

    /// GPS week and time of week of a monotonic epoch, from the first source that gives GPS
    /// time.
    pub fn gps_time(&self, mono_s: f64) -> Option<(u16, f64)> {
        self.sources
            .iter()
            .find(|s| s.conv.gives_gps_time)
            .and_then(|s| s.conv.mapper().gps_week_tow(mono_s))
    }

    /// Satellites used and HDOP of the latest GNSS input that gave them (for NMEA GGA).
    pub fn gnss_info(&self) -> GnssInfo {
        self.gnss
    }

    /// GPS seconds since the GPS epoch of a monotonic epoch.
    pub fn gps_seconds(&self, mono_s: f64) -> Option<f64> {
        self.sources
            .iter()
            .find(|s| s.conv.gives_gps_time)
            .and_then(|s| s.conv.mapper().device_time_of(mono_s))
    }

    /// Sensor kinds configured (bit per [`SensorKind`]) as seen so far.
    pub fn kinds_seen(&self) -> u8 {
        self.health.iter().fold(0, |m, h| m | h.kinds_mask)
    }
}

/// A new estimator for a daemon configuration.
pub fn new_engine(cfg: &DaemonConfig) -> Result<Engine, IoError> {
    Engine::new(&estimator_config(cfg)?).map_err(|e| IoError::Estimator(e.to_string()))
}

impl Pipeline {
    /// Build from a daemon configuration and the DBC texts it names.
    pub fn new(cfg: &DaemonConfig, dbc_files: &BTreeMap<String, String>) -> Result<Self, IoError> {
        let engine = new_engine(cfg)?;
        Ok(Self {
            dev: DeviceDecoder::new(cfg, dbc_files)?,
            engine,
            samples: Vec::with_capacity(16),
        })
    }

    /// Feed one read; appends the solutions that became due. Reads for an unknown source are
    /// ignored (a recording from another configuration).
    pub fn push_read(
        &mut self,
        source: usize,
        t_arrival_ns: u64,
        bytes: &[u8],
        out: &mut Vec<Solution>,
    ) {
        self.samples.clear();
        self.dev
            .decode_read(source, t_arrival_ns, bytes, &mut self.samples);
        for s in &self.samples {
            self.engine.push_ref(s, out);
        }
    }

    /// The device part (decoders, converters, health).
    pub fn device(&self) -> &DeviceDecoder {
        &self.dev
    }

    /// The estimator (stored state, restore status).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// The estimator, mutably (to hand it a stored state before the first read).
    pub fn engine_mut(&mut self) -> &mut Engine {
        &mut self.engine
    }

    /// See [`DeviceDecoder::decode_dated`].
    pub fn decode_dated(
        &mut self,
        source: usize,
        bytes: &[u8],
        arrival_of: &mut dyn FnMut(&landfix_proto::Message) -> f64,
        samples: &mut Vec<Sample>,
    ) {
        self.dev.decode_dated(source, bytes, arrival_of, samples);
    }

    /// Hand one sample of `source` (from [`Self::decode_dated`]) to the estimator.
    pub fn push_sample(&mut self, source: usize, s: Sample, out: &mut Vec<Solution>) {
        self.dev.observe_sample(source, &s);
        self.engine.push(s, out);
    }

    /// Samples the device counters of `source` say were lost, and its counter clock resets.
    pub fn counter_stats(&self, source: usize) -> (u64, u64) {
        self.dev.counter_stats(source)
    }

    /// The estimator's reject counters so far.
    pub fn rejected(&self) -> landfix_core::solution::RejectCounts {
        self.engine.rejected()
    }

    /// Flush the estimator's reorder buffer (clean end of input).
    pub fn finish(&mut self, out: &mut Vec<Solution>) {
        self.engine.finish(out);
    }

    /// Per-source health (data-derived).
    pub fn health(&self) -> &[SourceHealth] {
        self.dev.health()
    }

    /// Health mask at `now_s` (monotonic seconds): our silence rule AND the estimator's own mask.
    pub fn health_mask(&self, now_s: f64, engine_mask: u8) -> u8 {
        health_mask(self.dev.health(), now_s) & engine_mask
    }

    /// Health mask from our silence rule alone.
    pub fn silence_mask(&self, now_s: f64) -> u8 {
        self.dev.silence_mask(now_s)
    }

    /// Latest arrival time seen, s.
    pub fn latest_arrival_s(&self) -> f64 {
        self.dev.latest_arrival_s()
    }

    /// Reads fed so far.
    pub fn reads(&self) -> u64 {
        self.dev.reads()
    }

    /// GPS week and time of week of a monotonic epoch, from the first source that gives GPS
    /// time.
    pub fn gps_time(&self, mono_s: f64) -> Option<(u16, f64)> {
        self.dev.gps_time(mono_s)
    }

    /// Satellites used and HDOP of the latest GNSS input that gave them (for NMEA GGA).
    pub fn gnss_info(&self) -> GnssInfo {
        self.dev.gnss_info()
    }

    /// GPS seconds since the GPS epoch of a monotonic epoch.
    pub fn gps_seconds(&self, mono_s: f64) -> Option<f64> {
        self.dev.gps_seconds(mono_s)
    }

    /// Sensor kinds configured (bit per [`SensorKind`]) as seen so far.
    pub fn kinds_seen(&self) -> u8 {
        self.dev.kinds_seen()
    }

    /// Names of the kinds bits, for convenience.
    pub fn kind_bit(kind: SensorKind) -> u8 {
        1 << kind.bit()
    }
}
