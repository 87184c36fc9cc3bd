//! The versioned binary UDP pose packet sent to the vehicle command platform (version 1).
//!
//! One datagram carries one [`PosePacket`]: a fixed 152-byte little-endian record that starts
//! with the magic `LFXP`, a version byte and its own length, and ends with a CRC-32 (the zlib /
//! IEEE 802.3 polynomial, so `zlib.crc32` in Python checks it). The byte table is in
//! `docs/udp-pose-protocol.md`; `examples/decode_pose.py` is a reference decoder that needs only
//! the Python standard library.
//!
//! Why this shape:
//! - **Fixed size, fixed offsets**: a C struct on the command platform can read it without a
//!   parser; a receiver rejects anything whose length, magic, version or CRC does not match.
//! - **f64 where f32 would lose precision** (latitude, longitude, times, ENU position),
//!   f32 elsewhere (a 1 mm/s speed or 1 µrad angle fits f32 easily).
//! - **Forward compatible**: a later version may only append fields before the CRC and must raise
//!   `length`; a v1 decoder reads the v1 prefix of a longer packet whose CRC is valid.
//!
//! ```
//! use landfix_io::pose_packet::{PosePacket, PACKET_LEN_V1};
//! let p = PosePacket { sequence: 7, lat_deg: 52.5, ..PosePacket::default() };
//! let bytes = p.encode();
//! assert_eq!(bytes.len(), PACKET_LEN_V1);
//! assert_eq!(PosePacket::decode(&bytes).unwrap(), p);
//! ```

use landfix_core::{Solution, Status};

/// First four bytes of every packet.
pub const MAGIC: [u8; 4] = *b"LFXP";
/// Version written by [`PosePacket::encode`].
pub const VERSION: u8 = 1;
/// Length of a version-1 packet in bytes, CRC included.
pub const PACKET_LEN_V1: usize = 152;

/// `flags` bit: `gps_week`/`tow_s` are GPS time (else `tow_s` repeats the monotonic time).
pub const FLAG_GPS_TIME_VALID: u8 = 1 << 0;
/// `flags` bit: the estimator input queue overflowed since the previous packet (samples lost).
pub const FLAG_INPUT_OVERFLOW: u8 = 1 << 1;
/// `flags` bit: the recorder reported an error or dropped data since start.
pub const FLAG_RECORDING_FAULT: u8 = 1 << 2;
/// `flags` bit: no new solution; this packet repeats the last one as a heartbeat (status invalid).
pub const FLAG_STALE: u8 = 1 << 3;
/// `flags` bit: the position was initialised from the stored state (garage start) and no GNSS fix
/// has been accepted since.
pub const FLAG_STORED_STATE: u8 = 1 << 4;

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// CRC-32 (IEEE 802.3 / zlib) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// Decoded pose packet. Field meanings and units follow [`Solution`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PosePacket {
    /// Solution status code ([`Status::code`]): 0 GPS-aided, 1 dead reckoning, 2 degraded,
    /// 3 invalid.
    pub status: u8,
    /// Packet counter, +1 per datagram per destination stream, wraps at 2³².
    pub sequence: u32,
    /// GPS week (0 while GPS time is unknown).
    pub gps_week: u16,
    /// Bit per sensor (bit 0 GNSS, 1 FOG, 2 IMU, 3 odometer, 4 heading): 1 = healthy.
    pub health_mask: u8,
    /// `FLAG_*` bits.
    pub flags: u8,
    /// GPS time of week of the solution epoch, s (monotonic time when GPS time is unknown).
    pub tow_s: f64,
    /// Solution epoch on the daemon's monotonic axis, s since daemon start.
    pub t_mono_s: f64,
    /// WGS-84 latitude, degrees.
    pub lat_deg: f64,
    /// WGS-84 longitude, degrees, east positive.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
    /// East of the datum, m.
    pub east_m: f64,
    /// North of the datum, m.
    pub north_m: f64,
    /// Up of the datum, m.
    pub up_m: f64,
    /// Forward speed, m/s.
    pub speed_mps: f32,
    /// Forward acceleration, m/s².
    pub accel_mps2: f32,
    /// Heading from true North, clockwise, degrees [0, 360).
    pub heading_deg: f32,
    /// Yaw rate, rad/s, counter-clockwise positive.
    pub yaw_rate_radps: f32,
    /// Pitch from the IMU, rad, nose up positive.
    pub pitch_rad: f32,
    /// Roll from the IMU, rad, right side down positive.
    pub roll_rad: f32,
    /// 1σ east, m.
    pub sigma_east_m: f32,
    /// 1σ north, m.
    pub sigma_north_m: f32,
    /// 1σ up, m.
    pub sigma_up_m: f32,
    /// 1σ speed, m/s.
    pub sigma_speed_mps: f32,
    /// 1σ acceleration, m/s².
    pub sigma_accel_mps2: f32,
    /// 1σ heading (= 1σ yaw), rad.
    pub sigma_heading_rad: f32,
    /// 1σ yaw rate, rad/s.
    pub sigma_yaw_rate_radps: f32,
    /// 1σ pitch, rad (NaN: not provided by the IMU).
    pub sigma_pitch_rad: f32,
    /// 1σ roll, rad (NaN: not provided by the IMU).
    pub sigma_roll_rad: f32,
    /// Seconds since the last accepted GNSS fix (0 when GPS-aided).
    pub outage_s: f32,
    /// East-north position covariance, m².
    pub cov_en_m2: f32,
}

/// Why a datagram is not a valid pose packet.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    /// Fewer bytes than a version-1 packet or than its own length field.
    #[error("packet too short: {got} bytes, need {need}")]
    TooShort {
        /// Bytes received.
        got: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Does not start with `LFXP`.
    #[error("bad magic {0:02x?}")]
    BadMagic([u8; 4]),
    /// Version 0 (reserved) or a length field below the v1 size.
    #[error("unsupported version {version} with length {length}")]
    Unsupported {
        /// Version byte.
        version: u8,
        /// Length field.
        length: u16,
    },
    /// CRC mismatch.
    #[error("CRC mismatch: packet says {stored:08x}, computed {computed:08x}")]
    BadCrc {
        /// CRC in the packet.
        stored: u32,
        /// CRC of the bytes.
        computed: u32,
    },
}

/// Time context for turning a [`Solution`] into a packet.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PacketTime {
    /// GPS week and time of week of the solution epoch, when GPS time is known.
    pub gps: Option<(u16, f64)>,
}

impl PosePacket {
    /// Build a packet from a solution (sequence, flags and health are the caller's).
    pub fn from_solution(s: &Solution, time: PacketTime, sequence: u32, health_mask: u8) -> Self {
        let (gps_week, tow_s, mut flags) = match time.gps {
            Some((w, tow)) => (w, tow, FLAG_GPS_TIME_VALID),
            None => (0, s.t_s, 0),
        };
        flags &= !FLAG_STALE;
        Self {
            status: s.status.code(),
            sequence,
            gps_week,
            health_mask,
            flags,
            tow_s,
            t_mono_s: s.t_s,
            lat_deg: s.lat_deg,
            lon_deg: s.lon_deg,
            height_m: s.height_m,
            east_m: s.east_m,
            north_m: s.north_m,
            up_m: s.up_m,
            speed_mps: s.speed_mps as f32,
            accel_mps2: s.accel_mps2 as f32,
            heading_deg: s.heading_deg as f32,
            yaw_rate_radps: s.yaw_rate_radps as f32,
            pitch_rad: s.pitch_rad as f32,
            roll_rad: s.roll_rad as f32,
            sigma_east_m: s.sigma_east_m as f32,
            sigma_north_m: s.sigma_north_m as f32,
            sigma_up_m: s.sigma_up_m as f32,
            sigma_speed_mps: s.sigma_speed_mps as f32,
            sigma_accel_mps2: s.sigma_accel_mps2 as f32,
            sigma_heading_rad: s.sigma_yaw_rad as f32,
            sigma_yaw_rate_radps: s.sigma_yaw_rate_radps as f32,
            // The Solution carries no pitch/roll uncertainty: say so rather than invent one.
            sigma_pitch_rad: f32::NAN,
            sigma_roll_rad: f32::NAN,
            outage_s: s.outage_s as f32,
            cov_en_m2: s.cov_en_m2 as f32,
        }
    }

    /// Status as the core enum (codes above 3 read as invalid).
    pub fn status(&self) -> Status {
        match self.status {
            0 => Status::GpsAided,
            1 => Status::DeadReckoning,
            2 => Status::Degraded,
            _ => Status::Invalid,
        }
    }

    /// Serialise to the version-1 wire form (152 bytes, CRC last).
    pub fn encode(&self) -> [u8; PACKET_LEN_V1] {
        let mut b = [0u8; PACKET_LEN_V1];
        b[0..4].copy_from_slice(&MAGIC);
        b[4] = VERSION;
        b[5] = self.status;
        b[6..8].copy_from_slice(&(PACKET_LEN_V1 as u16).to_le_bytes());
        b[8..12].copy_from_slice(&self.sequence.to_le_bytes());
        b[12..14].copy_from_slice(&self.gps_week.to_le_bytes());
        b[14] = self.health_mask;
        b[15] = self.flags;
        let f64s = [
            self.tow_s,
            self.t_mono_s,
            self.lat_deg,
            self.lon_deg,
            self.height_m,
            self.east_m,
            self.north_m,
            self.up_m,
        ];
        for (i, v) in f64s.iter().enumerate() {
            let o = 16 + 8 * i;
            b[o..o + 8].copy_from_slice(&v.to_le_bytes());
        }
        for (i, v) in self.f32_fields().iter().enumerate() {
            let o = F32_START + 4 * i;
            b[o..o + 4].copy_from_slice(&v.to_le_bytes());
        }
        let crc = crc32(&b[..PACKET_LEN_V1 - 4]);
        b[PACKET_LEN_V1 - 4..].copy_from_slice(&crc.to_le_bytes());
        b
    }

    fn f32_fields(&self) -> [f32; N_F32] {
        [
            self.speed_mps,
            self.accel_mps2,
            self.heading_deg,
            self.yaw_rate_radps,
            self.pitch_rad,
            self.roll_rad,
            self.sigma_east_m,
            self.sigma_north_m,
            self.sigma_up_m,
            self.sigma_speed_mps,
            self.sigma_accel_mps2,
            self.sigma_heading_rad,
            self.sigma_yaw_rate_radps,
            self.sigma_pitch_rad,
            self.sigma_roll_rad,
            self.outage_s,
            self.cov_en_m2,
        ]
    }

    /// Parse and verify a datagram. Accepts longer packets of a later version (reads the v1
    /// prefix) as long as their own length and CRC are consistent.
    pub fn decode(b: &[u8]) -> Result<Self, PacketError> {
        if b.len() < PACKET_LEN_V1 {
            return Err(PacketError::TooShort {
                got: b.len(),
                need: PACKET_LEN_V1,
            });
        }
        let magic = [b[0], b[1], b[2], b[3]];
        if magic != MAGIC {
            return Err(PacketError::BadMagic(magic));
        }
        let version = b[4];
        let length = u16::from_le_bytes([b[6], b[7]]);
        if version == 0 || (length as usize) < PACKET_LEN_V1 {
            return Err(PacketError::Unsupported { version, length });
        }
        let n = length as usize;
        if b.len() < n {
            return Err(PacketError::TooShort {
                got: b.len(),
                need: n,
            });
        }
        let stored = u32::from_le_bytes([b[n - 4], b[n - 3], b[n - 2], b[n - 1]]);
        let computed = crc32(&b[..n - 4]);
        if stored != computed {
            return Err(PacketError::BadCrc { stored, computed });
        }
        let f64_at = |o: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[o..o + 8]);
            f64::from_le_bytes(a)
        };
        let f32_at = |i: usize| {
            let o = F32_START + 4 * i;
            f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
        };
        Ok(Self {
            status: b[5],
            sequence: u32::from_le_bytes([b[8], b[9], b[10], b[11]]),
            gps_week: u16::from_le_bytes([b[12], b[13]]),
            health_mask: b[14],
            flags: b[15],
            tow_s: f64_at(16),
            t_mono_s: f64_at(24),
            lat_deg: f64_at(32),
            lon_deg: f64_at(40),
            height_m: f64_at(48),
            east_m: f64_at(56),
            north_m: f64_at(64),
            up_m: f64_at(72),
            speed_mps: f32_at(0),
            accel_mps2: f32_at(1),
            heading_deg: f32_at(2),
            yaw_rate_radps: f32_at(3),
            pitch_rad: f32_at(4),
            roll_rad: f32_at(5),
            sigma_east_m: f32_at(6),
            sigma_north_m: f32_at(7),
            sigma_up_m: f32_at(8),
            sigma_speed_mps: f32_at(9),
            sigma_accel_mps2: f32_at(10),
            sigma_heading_rad: f32_at(11),
            sigma_yaw_rate_radps: f32_at(12),
            sigma_pitch_rad: f32_at(13),
            sigma_roll_rad: f32_at(14),
            outage_s: f32_at(15),
            cov_en_m2: f32_at(16),
        })
    }
}

/// Byte offset of the first f32 field.
const F32_START: usize = 80;
/// Number of f32 fields (80 + 17·4 = 148 = CRC offset).
const N_F32: usize = 17;
const _: () = assert!(F32_START + 4 * N_F32 + 4 == PACKET_LEN_V1);

/// Counts sequence gaps and reorderings of a received packet stream (`landfix listen`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SequenceTracker {
    last: Option<u32>,
    /// Packets received.
    pub received: u64,
    /// Packets missing between received ones (sum of positive gaps − 1).
    pub missing: u64,
    /// Packets whose sequence did not advance (duplicates or late arrivals).
    pub out_of_order: u64,
}

impl SequenceTracker {
    /// Account for one packet; returns the number of packets missing just before it.
    pub fn observe(&mut self, seq: u32) -> u32 {
        self.received += 1;
        let gap = match self.last {
            None => 0,
            Some(last) => {
                let d = seq.wrapping_sub(last);
                if d == 0 || d > u32::MAX / 2 {
                    self.out_of_order += 1;
                    return 0;
                }
                d - 1
            }
        };
        self.missing += u64::from(gap);
        self.last = Some(seq);
        gap
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> PosePacket {
        PosePacket {
            status: 1,
            sequence: 0xDEAD_BEEF,
            gps_week: 2209,
            health_mask: 0b01101,
            flags: FLAG_GPS_TIME_VALID,
            tow_s: 511_740.25,
            t_mono_s: 12.5,
            lat_deg: 52.509_123_456_789,
            lon_deg: 13.376_987_654_321,
            height_m: 74.25,
            east_m: -12.5,
            north_m: 300.125,
            up_m: 0.5,
            speed_mps: 8.25,
            accel_mps2: -0.5,
            heading_deg: 271.5,
            yaw_rate_radps: 0.01,
            pitch_rad: 0.02,
            roll_rad: -0.03,
            sigma_east_m: 0.4,
            sigma_north_m: 0.5,
            sigma_up_m: 1.5,
            sigma_speed_mps: 0.05,
            sigma_accel_mps2: 0.1,
            sigma_heading_rad: 0.004,
            sigma_yaw_rate_radps: 0.001,
            sigma_pitch_rad: f32::NAN,
            sigma_roll_rad: f32::NAN,
            outage_s: 3.5,
            cov_en_m2: 0.01,
        }
    }

    #[test]
    fn round_trip_is_exact() {
        let p = sample();
        let b = p.encode();
        let q = PosePacket::decode(&b).unwrap();
        // NaN != NaN, so compare the bytes of a re-encode.
        assert_eq!(q.encode(), b);
        assert_eq!(q.lat_deg.to_bits(), p.lat_deg.to_bits());
        assert_eq!(q.sequence, 0xDEAD_BEEF);
        assert_eq!(q.status(), Status::DeadReckoning);
    }

    #[test]
    fn fixed_offsets() {
        let b = sample().encode();
        assert_eq!(&b[0..4], b"LFXP");
        assert_eq!(b[4], 1);
        assert_eq!(u16::from_le_bytes([b[6], b[7]]), 152);
        assert_eq!(
            f64::from_le_bytes(b[32..40].try_into().unwrap()),
            52.509_123_456_789
        );
        assert_eq!(f32::from_le_bytes(b[88..92].try_into().unwrap()), 271.5);
        assert_eq!(f32::from_le_bytes(b[144..148].try_into().unwrap()), 0.01);
    }

    #[test]
    fn crc_is_zlib_crc32() {
        // The standard check value of CRC-32/ISO-HDLC (zlib.crc32(b"123456789")).
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let b = sample().encode();
        for i in 0..b.len() * 8 {
            let mut c = b;
            c[i / 8] ^= 1 << (i % 8);
            assert!(PosePacket::decode(&c).is_err(), "bit {i} flip accepted");
        }
    }

    #[test]
    fn truncated_and_foreign_rejected() {
        let b = sample().encode();
        for n in 0..b.len() {
            assert!(matches!(
                PosePacket::decode(&b[..n]),
                Err(PacketError::TooShort { .. })
            ));
        }
        let mut c = b;
        c[0] = b'X';
        assert!(matches!(
            PosePacket::decode(&c),
            Err(PacketError::BadMagic(_))
        ));
    }

    #[test]
    fn longer_future_version_reads_v1_prefix() {
        let p = sample();
        let v1 = p.encode();
        let mut v2 = v1[..PACKET_LEN_V1 - 4].to_vec();
        v2[4] = 2;
        v2[6..8].copy_from_slice(&160u16.to_le_bytes());
        v2.extend_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8]);
        let crc = crc32(&v2);
        v2.extend_from_slice(&crc.to_le_bytes());
        let q = PosePacket::decode(&v2).unwrap();
        assert_eq!(q.lat_deg, p.lat_deg);
        assert_eq!(q.outage_s, p.outage_s);
    }

    /// The Python reference decoder must read exactly what the Rust encoder wrote.
    #[test]
    fn python_reference_decoder_agrees() {
        let py = std::process::Command::new("python3")
            .arg("--version")
            .output();
        if py.is_err() {
            eprintln!("python3 not found: skipping the cross-language check");
            return;
        }
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/decode_pose.py");
        let p = sample();
        let hex: String = p.encode().iter().map(|b| format!("{b:02x}")).collect();
        let out = std::process::Command::new("python3")
            .args([script, "--hex", &hex])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["sequence"], p.sequence);
        assert_eq!(v["status"], "dead_reckoning");
        assert_eq!(v["gps_week"], 2209);
        assert_eq!(v["healthy"], serde_json::json!(["gnss", "imu", "odometer"]));
        assert_eq!(v["flag_names"], serde_json::json!(["gps_time_valid"]));
        // f64 fields survive exactly (Python floats are IEEE doubles, JSON repr round-trips).
        assert_eq!(
            v["lat_deg"].as_f64().unwrap().to_bits(),
            p.lat_deg.to_bits()
        );
        assert_eq!(v["tow_s"].as_f64().unwrap(), p.tow_s);
        // f32 fields widen exactly to f64.
        assert_eq!(v["heading_deg"].as_f64().unwrap(), f64::from(p.heading_deg));
        assert_eq!(v["cov_en_m2"].as_f64().unwrap(), f64::from(p.cov_en_m2));
        assert!(v["sigma_pitch_rad"].is_null());
        // A corrupted packet must be refused by the Python side too.
        let mut bad = p.encode();
        bad[40] ^= 0x10;
        let hex: String = bad.iter().map(|b| format!("{b:02x}")).collect();
        let out = std::process::Command::new("python3")
            .args([script, "--hex", &hex])
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("CRC mismatch"));
    }

    #[test]
    fn sequence_tracker_counts_gaps_and_wrap() {
        let mut t = SequenceTracker::default();
        for s in [u32::MAX - 1, u32::MAX, 0, 1, 4, 4, 3, 5] {
            t.observe(s);
        }
        assert_eq!(t.received, 8);
        assert_eq!(t.missing, 2); // 2 and 3 missing when 4 arrived
        assert_eq!(t.out_of_order, 2); // duplicate 4, late 3
    }
}
