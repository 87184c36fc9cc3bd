//! Test support: a simulated drive rendered as the real devices' wire bytes, ptys behind
//! symlinks, and a daemon configuration pointing at them.
#![allow(dead_code)]

use landfix_core::geodesy::Datum;
use landfix_core::{FixQuality, Sample, SensorData, Solution, Status};
use landfix_proto::can::dbc::SignalEncoder;
use landfix_proto::kvh::{KvhMode, KvhSample};
use landfix_proto::novatel::{
    BestPos, BestVel, Header, PositionType, PsrDop, SolutionStatus, encode_bestpos_binary,
    encode_bestvel_binary, encode_psrdop_binary,
};
use landfix_proto::xsens::{MtData, encode_mtdata2};
use landfix_sim::{Scenario, SimOutput, TruthPoint};
use serialport::SerialPort;
use std::path::{Path, PathBuf};

/// The RAV4 speedometer message (protocols.md §4.3), without its checksum.
pub const DBC: &str = r#"VERSION ""

BU_: XXX

BO_ 180 SPEED: 8 XXX
 SG_ SPEED : 47|16@0+ (0.01,0) [0|250] "km/h" XXX
"#;

/// GPS time of sim t = 0: week 2300, TOW 100000 s.
pub const GPS_WEEK: u16 = 2300;
/// TOW at sim t = 0, s.
pub const GPS_TOW0_S: f64 = 100_000.0;

/// Device indices in the test configuration.
pub const GPS: usize = 0;
/// FOG.
pub const FOG: usize = 1;
/// IMU.
pub const IMU: usize = 2;
/// Odometer (slcan).
pub const ODO: usize = 3;
/// Device names in index order.
pub const NAMES: [&str; 4] = ["gps", "fog", "imu", "odo"];

/// One write to one device at a sim arrival time.
#[derive(Debug, Clone)]
pub struct WireEvent {
    /// Sim arrival time, s.
    pub t_s: f64,
    /// Device index.
    pub dev: usize,
    /// Bytes.
    pub bytes: Vec<u8>,
    /// True for a GPS or odometer message (the latency benchmark's subjects).
    pub is_gps_or_odo: bool,
}

/// A short open-sky drive: 3 s standstill, 40 m straight at 6 m/s, a 90° left turn, 30 m.
pub fn scenario() -> Scenario {
    let mut sc = Scenario::short_scenario();
    let text = r#"
[[route]]
kind = "stop"
duration_s = 3.0
[[route]]
kind = "straight"
length_m = 40.0
speed_mps = 6.0
[[route]]
kind = "turn"
angle_deg = 90.0
radius_m = 12.0
speed_mps = 4.0
[[route]]
kind = "straight"
length_m = 30.0
speed_mps = 6.0
"#;
    #[derive(serde::Deserialize)]
    struct R {
        route: Vec<landfix_sim::scenario::Leg>,
    }
    let r: R = toml::from_str(text).expect("route");
    sc.route = r.route;
    sc.gnss.outlier_rate_per_min = 0.0;
    sc.gnss.dropout_rate_per_min = 0.0;
    sc
}

/// The route of [`scenario`] replaced by `route_toml` (`[[route]]` tables).
pub fn scenario_with_route(route_toml: &str) -> Scenario {
    #[derive(serde::Deserialize)]
    struct R {
        route: Vec<landfix_sim::scenario::Leg>,
    }
    let mut sc = scenario();
    sc.route = toml::from_str::<R>(route_toml).expect("route").route;
    sc
}

/// Simulate the drive.
pub fn simulate() -> SimOutput {
    landfix_sim::simulate(&scenario(), 11).expect("simulate")
}

/// Render samples (in arrival order) as wire bytes, one event per sample.
pub fn wire_events(samples: &[Sample]) -> Vec<WireEvent> {
    let mut odo_enc = SignalEncoder::from_dbc_str(DBC, "SPEED", "SPEED").expect("dbc");
    let mut out = Vec::with_capacity(samples.len());
    let mut kvh_sync = 0u8;
    let mut xsens_counter = 0u16;
    let mut scratch = Vec::new();
    for s in samples {
        let gps_ms = ((GPS_TOW0_S + s.t_meas_s) * 1000.0).round() as u32;
        let mut b = Vec::with_capacity(128);
        let (dev, key) = match &s.data {
            SensorData::Gnss(g) => {
                let hdr = Header::new(landfix_proto::novatel::id::BESTPOS, GPS_WEEK, gps_ms);
                let fixed = g.quality.is_usable();
                if let (true, Some(v), Some(c)) = (fixed, g.speed_mps, g.course_deg) {
                    let vel = BestVel {
                        header: Header::new(landfix_proto::novatel::id::BESTVEL, GPS_WEEK, gps_ms),
                        solution_status: SolutionStatus::SOL_COMPUTED,
                        velocity_type: PositionType::DOPPLER_VELOCITY,
                        hor_speed_mps: v,
                        trk_gnd_deg: c,
                        vert_speed_mps: g.vel_up_mps.unwrap_or(0.0),
                        ..BestVel::default()
                    };
                    encode_bestvel_binary(&vel, GPS_WEEK, gps_ms, &mut b);
                }
                let p = BestPos {
                    header: hdr,
                    solution_status: if fixed {
                        SolutionStatus::SOL_COMPUTED
                    } else {
                        SolutionStatus::INSUFFICIENT_OBS
                    },
                    position_type: if fixed {
                        PositionType::SINGLE
                    } else {
                        PositionType::NONE
                    },
                    lat_deg: g.lat_deg,
                    lon_deg: g.lon_deg,
                    height_msl_m: g.height_m,
                    undulation_m: 0.0,
                    datum_id: 61,
                    sigma_lat_m: g.sigma_n_m.unwrap_or(1.0) as f32,
                    sigma_lon_m: g.sigma_e_m.unwrap_or(1.0) as f32,
                    sigma_height_m: g.sigma_u_m.unwrap_or(2.0) as f32,
                    num_svs_tracked: g.num_sats,
                    num_svs_used: g.num_sats,
                    ..BestPos::default()
                };
                encode_bestpos_binary(&p, GPS_WEEK, gps_ms, &mut b);
                (GPS, true)
            }
            SensorData::Dop(d) => {
                let p = PsrDop {
                    header: Header::new(landfix_proto::novatel::id::PSRDOP, GPS_WEEK, gps_ms),
                    pdop: d.pdop as f32,
                    hdop: d.hdop.unwrap_or(d.pdop) as f32,
                    ..PsrDop::default()
                };
                encode_psrdop_binary(&p, GPS_WEEK, gps_ms, &mut b);
                (GPS, false)
            }
            SensorData::Fog(f) => {
                // The KVH reports clockwise positive: the daemon's gyro_sign = −1 undoes this.
                let k = KvhSample {
                    mode: KvhMode::IntegratedAngle,
                    valid: true,
                    sync_counter: Some(kvh_sync),
                    angle_rad: Some((-f.angle_rad).rem_euclid(std::f64::consts::TAU)),
                    turn_counter: Some(0),
                    ..KvhSample::default()
                };
                kvh_sync = (kvh_sync + 1) & 3;
                landfix_proto::kvh::encode_binary(&k, &mut b);
                (FOG, false)
            }
            SensorData::Imu(i) => {
                let m = MtData {
                    packet_counter: Some(xsens_counter),
                    // 10 kHz device time of the sample: what the daemon dates it by.
                    sample_time_fine: Some(
                        ((s.t_meas_s * 1e4).round() as u64 & 0xFFFF_FFFF) as u32,
                    ),
                    acceleration_mps2: Some([i.accel_fwd_mps2, i.accel_left_mps2, i.accel_up_mps2]),
                    rate_of_turn_radps: Some([
                        i.gyro_fwd_radps,
                        i.gyro_left_radps,
                        i.gyro_up_radps,
                    ]),
                    euler_deg: Some([
                        i.roll_rad.unwrap_or(0.0).to_degrees(),
                        -i.pitch_rad.unwrap_or(0.0).to_degrees(),
                        0.0,
                    ]),
                    ..MtData::default()
                };
                xsens_counter = xsens_counter.wrapping_add(1);
                encode_mtdata2(&m, &mut b, &mut scratch);
                (IMU, false)
            }
            SensorData::Odometer(o) => {
                let f = odo_enc.encode((o.speed_mps * 3.6).max(0.0));
                // With the adapter's ms time stamp (slcan `Z1`): what the daemon dates it by.
                let ms = ((s.t_meas_s * 1000.0).round() as i64).rem_euclid(60_000) as u16;
                landfix_proto::can::slcan::encode_frame(&f, Some(ms), &mut b);
                (ODO, true)
            }
            SensorData::Heading(_) => continue,
        };
        out.push(WireEvent {
            t_s: s.t_arrival_s,
            dev,
            bytes: b,
            is_gps_or_odo: key,
        });
    }
    out
}

/// The daemon configuration for the four test devices.
pub fn config_toml(paths: &[PathBuf], dbc: &Path, udp_port: u16, extra: &str) -> String {
    format!(
        r#"
[[serial]]
name = "gps"
path = "{gps}"
format = "novatel"
init = ["log bestposb ontime 0.05"]
latency_s = 0.05
timeout_s = 0.5

[[serial]]
name = "fog"
path = "{fog}"
format = "kvh-binary"
latency_s = 0.0005
timeout_s = 0.05

[[serial]]
name = "imu"
path = "{imu}"
format = "xsens"
latency_s = 0.003
timeout_s = 0.2

[udp]
destinations = ["127.0.0.1:{udp_port}"]
rate_hz = 100.0
{extra}
"#,
        gps = paths[GPS].display(),
        fog = paths[FOG].display(),
        imu = paths[IMU].display(),
    ) + &format!(
        "\n[[can]]\nname = \"odo\"\nsource = \"slcan\"\npath = \"{}\"\ndbc = \"{}\"\nmessage = \"SPEED\"\nsignal = \"SPEED\"\ntimeout_s = 0.5\n",
        paths[ODO].display(),
        dbc.display()
    )
}

/// Truth at time `t_s` (nearest sample of the 100 Hz truth).
pub fn truth_at(truth: &[TruthPoint], t_s: f64) -> &TruthPoint {
    let i = truth.partition_point(|p| p.t_s < t_s).min(truth.len() - 1);
    if i > 0 && (truth[i - 1].t_s - t_s).abs() < (truth[i].t_s - t_s).abs() {
        &truth[i - 1]
    } else {
        &truth[i]
    }
}

/// Horizontal error of a solution against the truth at `t_sim_s`, m.
pub fn horizontal_error_m(
    datum: &Datum,
    truth: &[TruthPoint],
    t_sim_s: f64,
    lat_deg: f64,
    lon_deg: f64,
) -> f64 {
    let p = truth_at(truth, t_sim_s);
    let a = datum.geodetic_to_enu(lat_deg, lon_deg, p.height_m);
    let b = datum.geodetic_to_enu(p.lat_deg, p.lon_deg, p.height_m);
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// True for a solution that claims a usable position.
pub fn usable(s: &Solution) -> bool {
    matches!(s.status, Status::GpsAided | Status::DeadReckoning)
}

/// Fixes in the samples that are usable.
pub fn usable_fixes(samples: &[Sample]) -> usize {
    samples
        .iter()
        .filter(|s| matches!(&s.data, SensorData::Gnss(g) if g.quality != FixQuality::NoFix))
        .count()
}

/// A pty pair whose slave is reachable through `link` (a symlink), like a
/// `/dev/serial/by-id/...` name. Returns the master; the slave end is closed so the daemon can
/// open it.
pub fn pty_behind(link: &Path) -> serialport::TTYPort {
    let (master, slave) = serialport::TTYPort::pair().expect("pty pair");
    let name = slave.name().expect("slave name");
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(&name, link).expect("symlink");
    drop(slave);
    master
}
