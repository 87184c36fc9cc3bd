//! Decoded wire messages → estimator samples: units, frames, and the two time rules.
//!
//! One [`SourceConverter`] per input turns landfix-proto [`Message`]s into core [`Sample`]s:
//!
//! | message | sample | measurement epoch |
//! |---|---|---|
//! | NovAtel BESTPOS | `Gnss` (ellipsoidal height = MSL + undulation; σ from the log; speed and course from a BESTVEL of the same epoch if it came first) | GPS week + TOW of the header, through the [`TimeMapper`] |
//! | NovAtel PSRDOP | `Dop` | header time |
//! | NMEA GGA (+ speed and course of an RMC of the same time of day, if it came first) | `Gnss` | UTC of day + the last RMC date → GPS time, through the mapper; arrival − latency until a date is known |
//! | NMEA HDT | `Heading` | arrival − latency |
//! | UBX NAV-PVT | `Gnss` with velocity | iTOW in the week of its UTC date (when valid), through the mapper |
//! | UBX NAV-DOP | `Dop` | iTOW in the week of the last NAV-PVT, through the mapper; arrival − latency before one |
//! | KVH DSP-3000 | `Fog` (integrated angle; rate and increments are integrated here) | binary: 2-bit sample counter at the configured rate through a [`DeviceClock`]; ASCII: arrival − latency |
//! | Xsens MTData2 | `Imu` (body FLU; pitch/roll from the Euler angles) | SampleTimeFine through a [`DeviceClock`]; arrival − latency without it |
//! | CAN frame with the configured DBC signal | `Odometer` (km/h, mph → m/s) | candump log time through the mapper; slcan adapter time stamps (ms, 60 s wrap) through a [`DeviceClock`]; else arrival − latency |
//!
//! Everything else (receiver INS solutions, ESF, unknown or malformed frames) is counted as
//! unusable, never fused. Device counters (KVH, Xsens) date samples only with
//! `device_time = true` (opt-in): see [`crate::counter_time`] for why and how. The conversion is deterministic: the same messages with the same
//! arrival times give the same samples, which is what makes replay exact.

use crate::IoError;
use crate::counter_time::DeviceClock;
use crate::time_map::{SECONDS_PER_WEEK, TimeMapper};
use landfix_core::geodesy::heading_deg_to_yaw;
use landfix_core::gps_time::{days_from_civil, gps_of_utc};
use landfix_core::{
    FixQuality, FogAngle, GnssDop, GnssFix, HeadingSample, ImuSample, OdometerSpeed, Sample,
    SensorData,
};
use landfix_proto::novatel::{PositionType, SolutionStatus};
use landfix_proto::{Format, Message};

/// Window of the GPS time mapper, s.
const MAPPER_WINDOW_S: f64 = 30.0;

/// What the converter needs to know about its source.
#[derive(Debug, Clone)]
pub struct ConverterSpec {
    /// Wire format.
    pub format: Format,
    /// Transport latency, s.
    pub latency_s: f64,
    /// FOG sign to counter-clockwise positive.
    pub gyro_sign: f64,
    /// FOG nominal sample period (rate and incremental modes), s.
    pub gyro_period_s: f64,
    /// CAN speed signal, when this source carries CAN.
    pub can_signal: Option<landfix_proto::can::dbc::SignalDecoder>,
    /// Use candump time stamps as device time.
    pub use_log_time: bool,
    /// Date FOG and IMU samples by the device's own counter when its frames carry one.
    pub device_time: bool,
}

/// Per-source conversion state.
#[derive(Debug, Clone)]
pub struct SourceConverter {
    spec: ConverterSpec,
    mapper: TimeMapper,
    /// True once this source has given GPS time (its mapper maps to GPS seconds).
    pub gives_gps_time: bool,
    last_vel: Option<(f64, f64, f64, f64)>, // (gps_abs_s, speed, course, vert)
    nmea_date_days: Option<i64>,
    nmea_speed: Option<(f64, f64, f64)>, // (utc sod, speed, course)
    fog_angle_rad: f64,
    fog_clock: Option<DeviceClock>,
    imu_clock: Option<DeviceClock>,
    can_clock: Option<DeviceClock>,
    /// True when the last FOG sample was dated by its counter (no batch back-dating then).
    fog_by_counter: bool,
    /// GPS week of the last dated NAV-PVT and its iTOW, ms (dates NAV-DOP).
    ubx_week: Option<(i64, u32)>,
    /// Messages that did not become a sample.
    pub unusable: u64,
}

// The one mapping from each receiver's native quality code to the estimator's `FixQuality`.
// landfix-proto keeps the codes as the wire has them; types computed by the receiver's own INS or
// by propagation are dead reckoning (not a GNSS measurement, never fused).

/// NovAtel solution status + position type → fix quality (`NoFix` unless SOL_COMPUTED).
pub fn novatel_fix_quality(status: SolutionStatus, pos_type: PositionType) -> FixQuality {
    if status != SolutionStatus::SOL_COMPUTED {
        return FixQuality::NoFix;
    }
    use PositionType as P;
    match pos_type {
        P::SINGLE | P::FIXEDPOS | P::FIXEDHEIGHT => FixQuality::Single,
        P::PSRDIFF
        | P::WAAS
        | P::OMNISTAR
        | P::OMNISTAR_HP
        | P::OMNISTAR_XP
        | P::CDGPS
        | P::PPP_CONVERGING
        | P::PPP => FixQuality::Differential,
        P::FLOATCONV
        | P::WIDELANE
        | P::NARROWLANE
        | P::L1_FLOAT
        | P::IONOFREE_FLOAT
        | P::NARROW_FLOAT => FixQuality::RtkFloat,
        P::L1_INT | P::WIDE_INT | P::NARROW_INT => FixQuality::RtkFixed,
        P::PROPAGATED
        | P::RTK_DIRECT_INS
        | P::INS
        | P::INS_PSRSP
        | P::INS_PSRDIFF
        | P::INS_RTKFLOAT
        | P::INS_RTKFIXED => FixQuality::DeadReckoning,
        _ => FixQuality::NoFix, // NONE, DOPPLER_VELOCITY and unknown types
    }
}

/// NMEA GGA quality digit → fix quality (9 = WAAS on old NovAtel firmware).
pub fn gga_fix_quality(q: u8) -> FixQuality {
    match q {
        1 | 3 => FixQuality::Single,
        2 | 9 => FixQuality::Differential,
        4 => FixQuality::RtkFixed,
        5 => FixQuality::RtkFloat,
        6 => FixQuality::DeadReckoning,
        _ => FixQuality::NoFix,
    }
}

/// UBX NAV-PVT fixType + flags → fix quality (`NoFix` unless gnssFixOK, flags bit 0; carrSoln in
/// bits 6–7, diffSoln in bit 1).
pub fn ubx_fix_quality(fix_type: u8, flags: u8) -> FixQuality {
    if flags & 1 == 0 {
        return FixQuality::NoFix;
    }
    match fix_type {
        1 => FixQuality::DeadReckoning,
        2..=4 => match flags >> 6 {
            1 => FixQuality::RtkFloat,
            2 => FixQuality::RtkFixed,
            _ if flags & 2 != 0 => FixQuality::Differential,
            _ => FixQuality::Single,
        },
        _ => FixQuality::NoFix,
    }
}

/// GPS seconds of a NAV-PVT epoch when its UTC date and time are valid: the week from the UTC
/// date, the time of week from iTOW (the navigation epoch itself; the UTC fields are that epoch
/// rounded, `nano` then carries the sub-millisecond rest, e.g. −0.42 ms in the gpsd capture).
pub fn nav_pvt_gps_s(p: &landfix_proto::ubx::NavPvt) -> Option<f64> {
    if p.valid & 0b11 != 0b11 {
        return None;
    }
    let days = days_from_civil(i64::from(p.year), u32::from(p.month), u32::from(p.day));
    let sod = f64::from(p.hour) * 3600.0
        + f64::from(p.minute) * 60.0
        + f64::from(p.second)
        + f64::from(p.nano_ns) * 1e-9;
    let tow_s = f64::from(p.gps_tow_ms) * 1e-3;
    let week = ((gps_of_utc(days, sod) - tow_s) / SECONDS_PER_WEEK).round();
    Some(week * SECONDS_PER_WEEK + tow_s)
}

/// Speed in m/s from a DBC unit.
fn speed_to_mps(v: f64, unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "km/h" | "kph" | "kmh" => Some(v / 3.6),
        "m/s" | "mps" => Some(v),
        "mph" => Some(v * 0.447_04),
        _ => None,
    }
}

/// An Xsens record with acceleration and rate of turn → IMU sample in body forward-left-up.
fn imu_of(x: &landfix_proto::xsens::MtData) -> Option<ImuSample> {
    let (Some(acc), Some(gyr)) = (x.acceleration_mps2, x.rate_of_turn_radps) else {
        return None;
    };
    use landfix_proto::xsens::CoordFrame;
    // Sensor axes → body forward-left-up; Euler [roll, pitch, yaw] in deg.
    let (fl, pitch_sign) = match x.frame {
        CoordFrame::Enu | CoordFrame::Nwu => ([1.0, 1.0, 1.0], -1.0),
        CoordFrame::Ned => ([1.0, -1.0, -1.0], 1.0),
    };
    let (pitch, roll) = match x.euler_deg {
        Some(e) => (
            Some(pitch_sign * e[1].to_radians()),
            Some(e[0].to_radians()),
        ),
        None => (None, None),
    };
    Some(ImuSample {
        accel_fwd_mps2: fl[0] * acc[0],
        accel_left_mps2: fl[1] * acc[1],
        accel_up_mps2: fl[2] * acc[2],
        gyro_fwd_radps: fl[0] * gyr[0],
        gyro_left_radps: fl[1] * gyr[1],
        gyro_up_radps: fl[2] * gyr[2],
        pitch_rad: pitch,
        roll_rad: roll,
    })
}

impl SourceConverter {
    /// A converter for one source.
    pub fn new(spec: ConverterSpec) -> Self {
        let lat = spec.latency_s;
        Self {
            spec,
            mapper: TimeMapper::new(MAPPER_WINDOW_S, lat),
            gives_gps_time: false,
            last_vel: None,
            nmea_date_days: None,
            nmea_speed: None,
            fog_angle_rad: 0.0,
            fog_clock: None,
            imu_clock: None,
            can_clock: None,
            fog_by_counter: false,
            ubx_week: None,
            unusable: 0,
        }
    }

    /// Nominal gyro sample period, s (dating several gyro records of one read).
    pub fn gyro_period_s(&self) -> f64 {
        self.spec.gyro_period_s
    }

    /// True when the last FOG sample was dated by the device's counter.
    pub fn fog_dated_by_counter(&self) -> bool {
        self.fog_by_counter
    }

    /// Samples the device counters say were lost, and counter clock resets (silences, slips).
    pub fn counter_stats(&self) -> (u64, u64) {
        [&self.fog_clock, &self.imu_clock, &self.can_clock]
            .into_iter()
            .flatten()
            .fold((0, 0), |(g, r), c| (g + c.gaps(), r + c.resets))
    }

    /// The source's time mapper (GPS time when [`Self::gives_gps_time`]).
    pub fn mapper(&self) -> &TimeMapper {
        &self.mapper
    }

    fn by_arrival(&self, t_arrival_s: f64) -> f64 {
        t_arrival_s - self.spec.latency_s
    }

    fn by_gps(&mut self, t_arrival_s: f64, gps_s: f64) -> f64 {
        self.gives_gps_time = true;
        self.mapper.observe(t_arrival_s, gps_s)
    }

    /// A KVH record's epoch: by its sync counter when it has one (binary) and device time is on.
    fn fog_epoch(&mut self, sync: Option<u8>, t_arrival_s: f64) -> f64 {
        self.fog_by_counter = self.spec.device_time && sync.is_some();
        match sync {
            Some(c) if self.spec.device_time => {
                let (p, l) = (self.spec.gyro_period_s, self.spec.latency_s);
                self.fog_clock
                    .get_or_insert_with(|| DeviceClock::kvh(p, l))
                    .observe(t_arrival_s, u64::from(c))
            }
            _ => self.by_arrival(t_arrival_s),
        }
    }

    /// An Xsens record's epoch: by SampleTimeFine when present and device time is on.
    fn imu_epoch(&mut self, stf: Option<u32>, t_arrival_s: f64) -> f64 {
        match stf {
            Some(ticks) if self.spec.device_time => {
                let l = self.spec.latency_s;
                self.imu_clock
                    .get_or_insert_with(|| DeviceClock::xsens_sample_time_fine(l))
                    .observe(t_arrival_s, u64::from(ticks))
            }
            _ => self.by_arrival(t_arrival_s),
        }
    }

    /// NAV-DOP's epoch: its iTOW in the week of the last dated NAV-PVT (the nearer week when
    /// the iTOW wrapped since), through the GPS mapper.
    fn nav_dop_epoch(&mut self, itow_ms: u32, t_arrival_s: f64) -> f64 {
        let Some((week, pvt_ms)) = self.ubx_week else {
            return self.by_arrival(t_arrival_s);
        };
        let half_week_ms = 302_400_000i64;
        let d = i64::from(itow_ms) - i64::from(pvt_ms);
        let week = week - i64::from(d > half_week_ms) + i64::from(d < -half_week_ms);
        let gps = week as f64 * SECONDS_PER_WEEK + f64::from(itow_ms) * 1e-3;
        self.by_gps(t_arrival_s, gps)
    }

    /// A CAN frame carrying the configured speed signal → odometer sample.
    fn convert_can(
        &mut self,
        f: &landfix_proto::can::CanFrame,
        t_arrival_s: f64,
        out: &mut Vec<Sample>,
    ) {
        let Some(dec) = &self.spec.can_signal else {
            self.unusable += 1;
            return;
        };
        if f.id != dec.message_id() {
            return; // other traffic on the bus: not an error, not counted
        }
        let Some(v) = dec.decode(f).and_then(|v| speed_to_mps(v, dec.unit())) else {
            self.unusable += 1;
            return;
        };
        let t = match (self.spec.use_log_time, f.timestamp_ns, self.spec.format) {
            (true, Some(ts), Format::Candump) => self.mapper.observe(t_arrival_s, ts as f64 * 1e-9),
            (true, Some(ts), Format::Slcan) => {
                let l = self.spec.latency_s;
                // The adapter's 0–59 999 ms clock: a time stamp, not a sample counter; a silence
                // of half its wrap (30 s) makes it ambiguous and starts a new segment.
                self.can_clock
                    .get_or_insert_with(|| DeviceClock::new(60_000, false, 1e-3, l, 30.0))
                    .observe(t_arrival_s, ts / 1_000_000)
            }
            _ => self.by_arrival(t_arrival_s),
        };
        out.push(Sample {
            t_meas_s: t,
            t_arrival_s,
            data: SensorData::Odometer(OdometerSpeed { speed_mps: v }),
        });
    }

    /// BESTPOS → (epoch, fix), with speed and course from a BESTVEL of the same epoch.
    fn bestpos_fix(
        &mut self,
        p: &landfix_proto::novatel::BestPos,
        t_arrival_s: f64,
    ) -> (f64, GnssFix) {
        let gps = f64::from(p.header.gps_week) * SECONDS_PER_WEEK + p.header.gps_tow_s;
        let t = self.by_gps(t_arrival_s, gps);
        let mut fix = GnssFix::position(p.lat_deg, p.lon_deg, p.height_ellipsoid_m());
        fix.quality = novatel_fix_quality(p.solution_status, p.position_type);
        fix.num_sats = p.num_svs_used;
        fix.sigma_e_m = Some(f64::from(p.sigma_lon_m));
        fix.sigma_n_m = Some(f64::from(p.sigma_lat_m));
        fix.sigma_u_m = Some(f64::from(p.sigma_height_m));
        if let Some((tv, speed, course, vert)) = self.last_vel
            && (tv - gps).abs() < 1e-3
        {
            fix.speed_mps = Some(speed);
            fix.course_deg = Some(course);
            fix.vel_up_mps = Some(vert);
        }
        (t, fix)
    }

    /// NAV-PVT → (epoch, fix): GPS time from its iTOW in the week of its UTC date when the
    /// date and time are valid ([`nav_pvt_gps_s`]).
    fn nav_pvt_fix(&mut self, p: &landfix_proto::ubx::NavPvt, t_arrival_s: f64) -> (f64, GnssFix) {
        let t = match nav_pvt_gps_s(p) {
            Some(gps) => {
                self.ubx_week = Some(((gps / SECONDS_PER_WEEK).floor() as i64, p.gps_tow_ms));
                self.by_gps(t_arrival_s, gps)
            }
            None => self.by_arrival(t_arrival_s),
        };
        let mut fix = GnssFix::position(p.lat_deg, p.lon_deg, p.height_ellipsoid_m);
        fix.quality = ubx_fix_quality(p.fix_type, p.flags);
        fix.num_sats = p.num_sv;
        fix.pdop = Some(p.pdop);
        let s_h = p.h_acc_m / std::f64::consts::SQRT_2;
        fix.sigma_e_m = Some(s_h);
        fix.sigma_n_m = Some(s_h);
        fix.sigma_u_m = Some(p.v_acc_m);
        fix.speed_mps = Some(p.ground_speed_mps);
        fix.course_deg = Some(p.head_mot_deg);
        fix.sigma_speed_mps = Some(p.speed_acc_mps);
        fix.vel_up_mps = Some(-p.vel_down_mps);
        (t, fix)
    }

    /// The FOG angle after one KVH record (integrated from rate or increments, signed to
    /// counter-clockwise); `None` for an invalid or empty record.
    fn integrate_fog(&mut self, k: &landfix_proto::kvh::KvhSample) -> Option<f64> {
        if !k.valid {
            return None;
        }
        let sign = self.spec.gyro_sign;
        if let Some(a) = k.angle_rad {
            self.fog_angle_rad = sign * a;
        } else if let Some(d) = k.delta_angle_rad {
            self.fog_angle_rad += sign * d;
        } else if let Some(r) = k.rate_radps {
            self.fog_angle_rad += sign * r * self.spec.gyro_period_s;
        } else {
            return None;
        }
        Some(self.fog_angle_rad)
    }

    /// Convert one message that arrived at `t_arrival_s`; pushes 0, 1 or 2 samples.
    pub fn convert(&mut self, m: &Message, t_arrival_s: f64, out: &mut Vec<Sample>) {
        let sample = |t_meas_s: f64, data: SensorData| Sample {
            t_meas_s,
            t_arrival_s,
            data,
        };
        match m {
            Message::BestPos(p) => {
                let (t, fix) = self.bestpos_fix(p, t_arrival_s);
                out.push(sample(t, SensorData::Gnss(fix)));
            }
            Message::BestVel(v) => {
                if v.solution_status == SolutionStatus::SOL_COMPUTED {
                    let gps = f64::from(v.header.gps_week) * SECONDS_PER_WEEK + v.header.gps_tow_s;
                    self.last_vel = Some((gps, v.hor_speed_mps, v.trk_gnd_deg, v.vert_speed_mps));
                }
            }
            Message::PsrDop(d) => {
                let gps = f64::from(d.header.gps_week) * SECONDS_PER_WEEK + d.header.gps_tow_s;
                let t = self.by_gps(t_arrival_s, gps);
                out.push(sample(
                    t,
                    SensorData::Dop(GnssDop {
                        pdop: f64::from(d.pdop),
                        hdop: Some(f64::from(d.hdop)),
                    }),
                ));
            }
            Message::Gga(g) => {
                let (Some(lat), Some(lon)) = (g.lat_deg, g.lon_deg) else {
                    // An empty GGA (no fix yet): nothing to fuse.
                    self.unusable += 1;
                    return;
                };
                let h = g.height_msl_m.unwrap_or(0.0) + g.undulation_m.unwrap_or(0.0);
                let t = match (g.utc_time_s, self.nmea_date_days) {
                    (Some(sod), Some(days)) => self.by_gps(t_arrival_s, gps_of_utc(days, sod)),
                    _ => self.by_arrival(t_arrival_s),
                };
                let mut fix = GnssFix::position(lat, lon, h);
                fix.quality = gga_fix_quality(g.quality);
                fix.num_sats = g.num_sats.unwrap_or(0);
                if let (Some(sod), Some((s_sod, speed, course))) = (g.utc_time_s, self.nmea_speed)
                    && (sod - s_sod).abs() < 1e-3
                {
                    fix.speed_mps = Some(speed);
                    fix.course_deg = Some(course);
                }
                out.push(sample(t, SensorData::Gnss(fix)));
            }
            Message::Rmc(r) => {
                if let Some(d) = r.utc_date {
                    self.nmea_date_days = Some(days_from_civil(
                        i64::from(d.year),
                        u32::from(d.month),
                        u32::from(d.day),
                    ));
                }
                if let (true, Some(sod), Some(v), Some(c)) =
                    (r.valid, r.utc_time_s, r.speed_mps, r.course_deg)
                {
                    self.nmea_speed = Some((sod, v, c));
                }
                self.unusable += 1; // informs the next GGA; not a sample itself
            }
            Message::Hdt(h) => match h.heading_deg {
                Some(hd) => out.push(sample(
                    self.by_arrival(t_arrival_s),
                    SensorData::Heading(HeadingSample {
                        yaw_rad: heading_deg_to_yaw(hd),
                        sigma_rad: None,
                    }),
                )),
                None => self.unusable += 1,
            },
            Message::NavPvt(p) => {
                let (t, fix) = self.nav_pvt_fix(p, t_arrival_s);
                out.push(sample(t, SensorData::Gnss(fix)));
            }
            Message::NavDop(d) => out.push(sample(
                self.nav_dop_epoch(d.gps_tow_ms, t_arrival_s),
                SensorData::Dop(GnssDop {
                    pdop: d.pdop,
                    hdop: Some(d.hdop),
                }),
            )),
            Message::Kvh(k) => match self.integrate_fog(k) {
                Some(angle_rad) => out.push(sample(
                    self.fog_epoch(k.sync_counter, t_arrival_s),
                    SensorData::Fog(FogAngle { angle_rad }),
                )),
                None => self.unusable += 1,
            },
            Message::XsensData(x) => match imu_of(x) {
                Some(imu) => out.push(sample(
                    self.imu_epoch(x.sample_time_fine, t_arrival_s),
                    SensorData::Imu(imu),
                )),
                None => self.unusable += 1,
            },
            Message::Can(f) => self.convert_can(f, t_arrival_s, out),
            _ => self.unusable += 1,
        }
    }
}

/// Build the converter spec of a serial device or CAN source.
pub fn spec_for_serial(
    d: &crate::config::SerialDevice,
) -> Result<(ConverterSpec, landfix_proto::DecoderOptions), IoError> {
    let format: Format = d
        .format
        .parse()
        .map_err(|e: landfix_proto::UnknownFormat| {
            IoError::Source(d.name.clone(), e.to_string())
        })?;
    let mut opts = landfix_proto::DecoderOptions::default();
    if let Some(m) = &d.kvh_mode {
        use landfix_proto::kvh::KvhMode;
        opts.kvh_ascii_mode = match m.as_str() {
            "rate" => KvhMode::Rate,
            "incremental_angle" => KvhMode::IncrementalAngle,
            "integrated_angle" => KvhMode::IntegratedAngle,
            other => {
                return Err(IoError::Source(
                    d.name.clone(),
                    format!("unknown kvh_mode {other:?}"),
                ));
            }
        };
    }
    let period = d.sample_period_s.unwrap_or(match format {
        Format::KvhAscii => 0.01,
        _ => 0.001,
    });
    Ok((
        ConverterSpec {
            format,
            latency_s: d.latency_s,
            gyro_sign: d.gyro_sign,
            gyro_period_s: period,
            can_signal: None,
            use_log_time: false,
            device_time: d.device_time,
        },
        opts,
    ))
}

/// Build the converter spec of a CAN source from its DBC text.
pub fn spec_for_can(
    d: &crate::config::CanDevice,
    dbc_text: &str,
) -> Result<ConverterSpec, IoError> {
    use landfix_proto::can::dbc::{ChecksumKind, SignalDecoder};
    let mut dec = SignalDecoder::from_dbc_str(dbc_text, &d.message, &d.signal)
        .map_err(|e| IoError::Source(d.name.clone(), e.to_string()))?;
    if speed_to_mps(1.0, dec.unit()).is_none() {
        return Err(IoError::Source(
            d.name.clone(),
            format!("speed signal unit {:?} is not km/h, m/s or mph", dec.unit()),
        ));
    }
    if let Some(c) = &d.checksum {
        let kind = match c.as_str() {
            "toyota" => ChecksumKind::Toyota,
            "xor8" => ChecksumKind::Xor8,
            other => {
                return Err(IoError::Source(
                    d.name.clone(),
                    format!("unknown checksum {other:?}"),
                ));
            }
        };
        let cs =
            landfix_proto::can::dbc::SignalDecoder::from_dbc_str(dbc_text, &d.message, "CHECKSUM")
                .map_err(|e| IoError::Source(d.name.clone(), e.to_string()))?;
        dec = dec.with_checksum(Some(kind), Some(cs.spec.clone()));
    }
    let format = match d.source {
        crate::config::CanSource::Slcan => Format::Slcan,
        _ => Format::Candump,
    };
    Ok(ConverterSpec {
        format,
        latency_s: d.latency_s,
        gyro_sign: 1.0,
        gyro_period_s: 0.0,
        can_signal: Some(dec),
        use_log_time: d.use_log_time && d.source != crate::config::CanSource::Socketcan,
        device_time: false,
    })
}

#[cfg(test)]
mod tests;
