//! The same scenario as real sensor byte streams, so that the parsers are exercised end to end.
//!
//! [`write_wire`] encodes every sample with `landfix-proto`'s encoders, in arrival order, into one
//! file per sensor port, each serial stream with a sidecar `*.arrivals.csv` (`offset_bytes,
//! len_bytes,t_meas_s,t_arrival_s`: where each message starts in the file and when its bytes
//! arrived; the public format of `docs/wire-formats.md`, "Arrival sidecar"; the candump log
//! needs none: its stamps are its arrival times), the DBC the CAN log refers to, and a
//! daemon configuration naming them all, so that `landfix replay --devices DIR/daemon.toml`
//! replays them through the live decoders:
//!
//! | file | device | content |
//! |---|---|---|
//! | `novatel.bin` | NovAtel ProPak-G2 | binary BESTVEL + BESTPOS per 20 Hz epoch (`INSUFFICIENT_OBS`/`NONE` without a fix), PSRDOP once per second |
//! | `kvh.bin` | KVH DSP-3000, 1000 Hz | 4-byte binary words, integrated-angle mode with the 3-bit turn counter and sync counter |
//! | `xsens.bin` | Xsens MTi | MTData2 (0x36): packet counter, sample time fine, acceleration, rate of turn, Euler angles (ENU) |
//! | `can.log` | CAN odometer | candump log of `VEHICLE_SPEED.SPEED` (0xB4, `landfix-vehicle.dbc`), timestamps = arrival times |
//!
//! Conventions a reader must apply (written into `wire.json` too):
//! - NovAtel time: GPS week [`GPS_WEEK`], time of week = [`TOW_OFFSET_S`] + `t_meas_s`; the height
//!   is ellipsoidal (undulation 0).
//! - KVH sign: the gyro reports clockwise-positive angles (as the DSP-3000 documentation says), so
//!   the wire angle is the negated FOG angle: `gyro_sign = -1`.
//! - Xsens Euler angles are `[roll, −pitch, 0]` in degrees (ENU convention, pitch nose-down
//!   positive), axes x-forward, y-left, z-up.
//! - The CAN speed is the raw odometer speed in km/h (the DBC quantum, 0.01 km/h, is the sim's).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use landfix_core::{FixQuality, GnssFix, Sample, SensorData};
use landfix_proto::can::{candump, dbc};
use landfix_proto::kvh::{self, KvhMode, KvhSample};
use landfix_proto::novatel::{
    self, BestPos, BestVel, Header, PositionType, PsrDop, SolutionStatus,
};
use landfix_proto::xsens::{self, CoordFrame, MtData, Precision};

use crate::{Scenario, SimError};

/// GPS week written into the NovAtel headers.
pub const GPS_WEEK: u16 = 2345;
/// GPS time of week at `t = 0`, s.
pub const TOW_OFFSET_S: f64 = 302_400.0;

/// One sidecar row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival {
    /// Byte offset of the message in the stream.
    pub offset_bytes: usize,
    /// Its length.
    pub len_bytes: usize,
    /// Measurement epoch of the sample it encodes, s.
    pub t_meas_s: f64,
    /// Arrival time of its bytes, s.
    pub t_arrival_s: f64,
}

/// One encoded stream.
#[derive(Debug, Clone, Default)]
pub struct Stream {
    /// The bytes.
    pub bytes: Vec<u8>,
    /// Where each message starts and when it arrived.
    pub arrivals: Vec<Arrival>,
}

impl Stream {
    fn push(&mut self, t_meas_s: f64, t_arrival_s: f64, f: impl FnOnce(&mut Vec<u8>)) {
        let offset_bytes = self.bytes.len();
        f(&mut self.bytes);
        self.arrivals.push(Arrival {
            offset_bytes,
            len_bytes: self.bytes.len() - offset_bytes,
            t_meas_s,
            t_arrival_s,
        });
    }

    /// The sidecar CSV.
    pub fn arrivals_csv(&self) -> String {
        use std::fmt::Write;
        let mut s = String::from("offset_bytes,len_bytes,t_meas_s,t_arrival_s\n");
        for a in &self.arrivals {
            let _ = writeln!(
                s,
                "{},{},{},{}",
                a.offset_bytes, a.len_bytes, a.t_meas_s, a.t_arrival_s
            );
        }
        s
    }
}

/// The four streams.
#[derive(Debug, Clone, Default)]
pub struct WireStreams {
    /// NovAtel binary.
    pub novatel: Stream,
    /// KVH 1000 Hz binary.
    pub kvh: Stream,
    /// Xsens MTData2.
    pub xsens: Stream,
    /// candump log.
    pub can: Stream,
}

fn gps_ms(t_s: f64) -> u32 {
    ((TOW_OFFSET_S + t_s) * 1000.0).round() as u32
}

/// One receiver epoch as NovAtel binary logs: PSRDOP (at most once a second), BESTVEL, BESTPOS.
fn novatel_epoch(g: &GnssFix, tm: f64, last_dop_s: &mut f64, out: &mut Vec<u8>) {
    let ms = gps_ms(tm);
    let ok = g.quality.is_usable();
    let status = if ok {
        SolutionStatus::SOL_COMPUTED
    } else {
        SolutionStatus::INSUFFICIENT_OBS
    };
    if let Some(pdop) = g.pdop
        && tm - *last_dop_s >= 1.0 - 1e-9
    {
        *last_dop_s = tm;
        let d = PsrDop {
            header: Header::new(174, GPS_WEEK, ms),
            gdop: (pdop * 1.15) as f32,
            pdop: pdop as f32,
            hdop: (pdop * 0.8) as f32,
            htdop: (pdop * 0.9) as f32,
            tdop: (pdop * 0.5) as f32,
            elev_cutoff_deg: 5.0,
            ..Default::default()
        };
        novatel::encode_psrdop_binary(&d, GPS_WEEK, ms, out);
    }
    let v = BestVel {
        header: Header::new(99, GPS_WEEK, ms),
        solution_status: if g.speed_mps.is_some() {
            status
        } else {
            SolutionStatus::INSUFFICIENT_OBS
        },
        velocity_type: if ok {
            PositionType::DOPPLER_VELOCITY
        } else {
            PositionType::NONE
        },
        hor_speed_mps: g.speed_mps.unwrap_or(0.0),
        trk_gnd_deg: g.course_deg.unwrap_or(0.0),
        vert_speed_mps: g.vel_up_mps.unwrap_or(0.0),
        ..Default::default()
    };
    novatel::encode_bestvel_binary(&v, GPS_WEEK, ms, out);
    let p = BestPos {
        header: Header::new(42, GPS_WEEK, ms),
        solution_status: status,
        position_type: match g.quality {
            FixQuality::Differential => PositionType::PSRDIFF,
            FixQuality::RtkFloat => PositionType::NARROW_FLOAT,
            FixQuality::RtkFixed => PositionType::NARROW_INT,
            q if q.is_usable() => PositionType::SINGLE,
            _ => PositionType::NONE,
        },
        lat_deg: g.lat_deg,
        lon_deg: g.lon_deg,
        height_msl_m: g.height_m,
        datum_id: 61,
        sigma_lat_m: g.sigma_n_m.unwrap_or(0.0) as f32,
        sigma_lon_m: g.sigma_e_m.unwrap_or(0.0) as f32,
        sigma_height_m: g.sigma_u_m.unwrap_or(0.0) as f32,
        num_svs_tracked: g.num_sats.saturating_add(2),
        num_svs_used: g.num_sats,
        num_l1_used: g.num_sats,
        ..Default::default()
    };
    novatel::encode_bestpos_binary(&p, GPS_WEEK, ms, out);
}

/// Encode samples (in the order given: arrival order) into the four streams.
pub fn encode(samples: &[Sample]) -> Result<WireStreams, SimError> {
    let mut w = WireStreams::default();
    let mut enc =
        dbc::SignalEncoder::from_dbc_str(dbc::LANDFIX_VEHICLE_DBC, "VEHICLE_SPEED", "SPEED")
            .map_err(|e| SimError::Scenario(format!("DBC: {e}")))?;
    let mut scratch = Vec::new();
    let (mut kvh_k, mut imu_k) = (0u64, 0u64);
    let mut kvh_prev: Option<f64> = None;
    let mut kvh_unwrapped_deg = 0.0;
    let mut last_dop_s = f64::NEG_INFINITY;
    for s in samples {
        let (tm, ta) = (s.t_meas_s, s.t_arrival_s);
        match s.data {
            SensorData::Gnss(g) => {
                w.novatel
                    .push(tm, ta, |out| novatel_epoch(&g, tm, &mut last_dop_s, out));
            }
            SensorData::Fog(f) => {
                // Clockwise-positive gyro: the wire carries the negated angle.
                let a_deg = (-f.angle_rad.to_degrees()).rem_euclid(360.0);
                if let Some(p) = kvh_prev {
                    let mut d = a_deg - p;
                    if d > 180.0 {
                        d -= 360.0;
                    } else if d < -180.0 {
                        d += 360.0;
                    }
                    kvh_unwrapped_deg += d;
                } else {
                    kvh_unwrapped_deg = a_deg;
                }
                kvh_prev = Some(a_deg);
                let turns = (kvh_unwrapped_deg / 360.0).floor() as i64;
                let k = KvhSample {
                    mode: KvhMode::IntegratedAngle,
                    valid: true,
                    sync_counter: Some((kvh_k % 4) as u8),
                    angle_rad: Some(a_deg.to_radians()),
                    turn_counter: Some(turns.rem_euclid(8) as u8),
                    ..Default::default()
                };
                kvh_k += 1;
                w.kvh.push(tm, ta, |out| kvh::encode_binary(&k, out));
            }
            SensorData::Imu(i) => {
                let m = MtData {
                    mid: 0x36,
                    packet_counter: Some((imu_k & 0xFFFF) as u16),
                    sample_time_fine: Some(((tm * 10_000.0).round() as u64 & 0xFFFF_FFFF) as u32),
                    euler_deg: Some([
                        i.roll_rad.unwrap_or(0.0).to_degrees(),
                        -i.pitch_rad.unwrap_or(0.0).to_degrees(),
                        0.0,
                    ]),
                    acceleration_mps2: Some([i.accel_fwd_mps2, i.accel_left_mps2, i.accel_up_mps2]),
                    rate_of_turn_radps: Some([
                        i.gyro_fwd_radps,
                        i.gyro_left_radps,
                        i.gyro_up_radps,
                    ]),
                    frame: CoordFrame::Enu,
                    precision: Precision::Float32,
                    ..Default::default()
                };
                imu_k += 1;
                w.xsens
                    .push(tm, ta, |out| xsens::encode_mtdata2(&m, out, &mut scratch));
            }
            SensorData::Odometer(o) => {
                let frame = enc.encode((o.speed_mps * 3.6).max(0.0));
                let t_ns = (ta * 1e9).round().max(0.0) as u64;
                w.can
                    .push(tm, ta, |out| candump::write_line(&frame, t_ns, "can0", out));
            }
            SensorData::Dop(_) | SensorData::Heading(_) => {}
        }
    }
    Ok(w)
}

/// The daemon configuration (`landfix run` / `replay --devices`) of the streams: captures in
/// place of device paths, relative to the folder; latencies and rates from the scenario.
pub fn daemon_toml(sc: &Scenario) -> String {
    format!(
        r#"# Written by `landfix sim --wire`: the streams of this folder as the daemon's devices.
# Replay: landfix replay --devices daemon.toml [-o solutions.csv]   (paths relative to this file;
# each serial capture's arrival times are in <stem>.arrivals.csv beside it, the candump
# log's are its own stamps, on the same clock).

[[serial]]
name = "gps"
file = "novatel.bin"
format = "novatel"
latency_s = {gnss_lat}   # the receiver's minimum latency (scenario gnss.latency_min_s)
timeout_s = 0.5

[[serial]]
name = "fog"
file = "kvh.bin"
format = "kvh-binary"
latency_s = {fog_lat}
sample_period_s = {fog_period}   # 1 / fog.rate_hz: the sync counter's step
timeout_s = 0.05

[[serial]]
name = "imu"
file = "xsens.bin"
format = "xsens"
latency_s = {imu_lat}
timeout_s = 0.2

[[can]]
name = "odo"
source = "candump_log"
file = "can.log"
log_rate = 0.0
dbc = "{DBC_FILE}"
message = "VEHICLE_SPEED"
signal = "SPEED"
latency_s = {odo_lat}
timeout_s = 0.5

[udp]
rate_hz = 100.0
"#,
        gnss_lat = sc.gnss.latency_min_s,
        fog_lat = sc.fog.latency_s,
        fog_period = 1.0 / sc.fog.rate_hz,
        imu_lat = sc.imu.latency_s,
        odo_lat = sc.odometer.latency_min_s,
    )
}

/// The DBC file written beside `can.log`.
pub const DBC_FILE: &str = "landfix-vehicle.dbc";

/// Encode and write `novatel.bin`, `kvh.bin`, `xsens.bin`, `can.log`, the serial streams'
/// `*.arrivals.csv` (the candump log's stamps are its arrival times),
/// `landfix-vehicle.dbc`, `daemon.toml` (the streams as devices, see [`daemon_toml`]) and
/// `wire.json` (the conventions) into `dir`. Returns the files written.
pub fn write_wire(samples: &[Sample], sc: &Scenario, dir: &Path) -> Result<Vec<PathBuf>, SimError> {
    let w = encode(samples)?;
    let io = |p: &Path, e: std::io::Error| SimError::Io {
        path: p.display().to_string(),
        source: e,
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut files = Vec::new();
    for (name, ext, st, sidecar) in [
        ("novatel", "bin", &w.novatel, true),
        ("kvh", "bin", &w.kvh, true),
        ("xsens", "bin", &w.xsens, true),
        ("can", "log", &w.can, false),
    ] {
        let p = dir.join(format!("{name}.{ext}"));
        let mut f = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
        f.write_all(&st.bytes).map_err(|e| io(&p, e))?;
        f.flush().map_err(|e| io(&p, e))?;
        files.push(p);
        if sidecar {
            let p = dir.join(format!("{name}.arrivals.csv"));
            std::fs::write(&p, st.arrivals_csv()).map_err(|e| io(&p, e))?;
            files.push(p);
        }
    }
    let meta = serde_json::json!({
        "novatel": {"file": "novatel.bin", "format": "novatel", "gps_week": GPS_WEEK, "tow_offset_s": TOW_OFFSET_S,
                    "logs": ["BESTVEL", "BESTPOS", "PSRDOP (1 Hz)"], "height": "ellipsoidal (undulation 0)"},
        "kvh": {"file": "kvh.bin", "format": "kvh-binary", "mode": "integrated angle", "rate_hz": 1000, "gyro_sign": -1},
        "xsens": {"file": "xsens.bin", "format": "xsens", "message": "MTData2", "frame": "ENU (x fwd, y left, z up)",
                  "euler_deg": "[roll, -pitch, 0]"},
        "can": {"file": "can.log", "format": "candump", "dbc": "landfix-vehicle.dbc", "message": "VEHICLE_SPEED", "signal": "SPEED",
                "unit": "km/h", "timestamps": "arrival times, s"},
        "arrivals": "*.arrivals.csv of the serial streams: offset_bytes,len_bytes,t_meas_s,t_arrival_s per message; can.log: its stamps",
        "daemon": "daemon.toml: landfix replay --devices daemon.toml"
    });
    for (name, text) in [
        (DBC_FILE, dbc::LANDFIX_VEHICLE_DBC.to_string()),
        ("daemon.toml", daemon_toml(sc)),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| io(&p, e))?;
        files.push(p);
    }
    let p = dir.join("wire.json");
    std::fs::write(&p, serde_json::to_string_pretty(&meta).unwrap_or_default())
        .map_err(|e| io(&p, e))?;
    files.push(p);
    Ok(files)
}
