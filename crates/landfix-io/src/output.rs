//! Outputs to the command platform: the binary pose packet, and optionally NMEA 0183 and JSON
//! Lines, all over UDP from one unbound-port (ephemeral) socket. Nothing here listens.
//!
//! - [`PoseSender`] sends one [`crate::pose_packet::PosePacket`] per solution to every
//!   destination, numbering them; [`PoseSender::heartbeat`] repeats the last one flagged stale
//!   with status invalid when the estimator has gone quiet (every input silent), so silence on
//!   the vehicle side always means a network problem, never a quietly dead daemon.
//! - [`nmea_sentences`] renders a solution as GGA, RMC, VTG and HDT (talker `GN`) with the
//!   landfix-proto encoders, so standard tools (gpsd, OpenCPN, QGIS) can consume it.
//!   GGA's altitude field carries the **ellipsoidal** height with a geoid separation of 0, so
//!   `altitude + separation` is the ellipsoidal height as it should be; no geoid model is assumed.
//! - JSON Lines: one [`landfix_core::Solution`] as JSON per datagram, for debugging.

use crate::pose_packet::{FLAG_STALE, PacketTime, PosePacket};
use landfix_core::{Solution, Status};
use std::net::{SocketAddr, UdpSocket};

/// Counters of one sender.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SendStats {
    /// Datagrams sent.
    pub sent: u64,
    /// Send calls that failed (e.g. no route); the packet is not retried.
    pub errors: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
}

/// Sends pose packets to a fixed set of destinations.
pub struct PoseSender {
    sock: UdpSocket,
    dests: Vec<SocketAddr>,
    seq: u32,
    last: Option<PosePacket>,
    /// Counters.
    pub stats: SendStats,
}

/// Bind the sending socket: ephemeral port, any address of the destinations' family.
pub fn sending_socket(
    bind: Option<SocketAddr>,
    dests: &[SocketAddr],
) -> std::io::Result<UdpSocket> {
    let addr = bind.unwrap_or_else(|| match dests.first() {
        Some(SocketAddr::V6(_)) => "[::]:0".parse().expect("literal"),
        _ => "0.0.0.0:0".parse().expect("literal"),
    });
    UdpSocket::bind(addr)
}

impl PoseSender {
    /// A sender to `dests`.
    pub fn new(sock: UdpSocket, dests: Vec<SocketAddr>) -> Self {
        Self {
            sock,
            dests,
            seq: 0,
            last: None,
            stats: SendStats::default(),
        }
    }

    fn send(&mut self, bytes: &[u8]) {
        for d in &self.dests {
            match self.sock.send_to(bytes, d) {
                Ok(_) => self.stats.sent += 1,
                Err(e) => {
                    self.stats.errors += 1;
                    if self.stats.errors.is_power_of_two() {
                        tracing::warn!(dest = %d, error = %e, errors = self.stats.errors, "pose send failed");
                    }
                }
            }
        }
    }

    /// Send a solution; returns the packet sent.
    pub fn send_solution(
        &mut self,
        s: &Solution,
        time: PacketTime,
        health_mask: u8,
        flags: u8,
    ) -> PosePacket {
        let mut p = PosePacket::from_solution(s, time, self.seq, health_mask);
        p.flags |= flags;
        self.seq = self.seq.wrapping_add(1);
        let b = p.encode();
        self.send(&b);
        self.last = Some(p);
        p
    }

    /// Resend the last packet as a stale heartbeat (status invalid, `FLAG_STALE`), with the
    /// current health. Does nothing before the first solution.
    pub fn heartbeat(&mut self, health_mask: u8, flags: u8) -> Option<PosePacket> {
        let mut p = self.last?;
        p.sequence = self.seq;
        p.status = Status::Invalid.code();
        p.health_mask = health_mask;
        p.flags = (p.flags & crate::pose_packet::FLAG_GPS_TIME_VALID) | flags | FLAG_STALE;
        self.seq = self.seq.wrapping_add(1);
        let b = p.encode();
        self.send(&b);
        self.stats.heartbeats += 1;
        Some(p)
    }
}

/// Sends text datagrams (NMEA or JSON Lines), every `decimate`-th solution.
pub struct TextSender {
    sock: UdpSocket,
    dests: Vec<SocketAddr>,
    decimate: u32,
    n: u32,
    /// Counters.
    pub stats: SendStats,
}

impl TextSender {
    /// A sender to `dests`.
    pub fn new(sock: UdpSocket, dests: Vec<SocketAddr>, decimate: u32) -> Self {
        Self {
            sock,
            dests,
            decimate: decimate.max(1),
            n: 0,
            stats: SendStats::default(),
        }
    }

    /// True when this solution should be sent (advances the decimation counter).
    pub fn due(&mut self) -> bool {
        let due = self.n.is_multiple_of(self.decimate);
        self.n = self.n.wrapping_add(1);
        due
    }

    /// Send one datagram to every destination.
    pub fn send(&mut self, bytes: &[u8]) {
        for d in &self.dests {
            match self.sock.send_to(bytes, d) {
                Ok(_) => self.stats.sent += 1,
                Err(_) => self.stats.errors += 1,
            }
        }
    }
}

/// GPS seconds since 1980-01-06 → (UTC date as NMEA carries it, UTC seconds of day).
pub fn gps_to_utc(gps_s: f64) -> (landfix_proto::nmea::UtcDate, f64) {
    let (d, sod) = landfix_core::gps_time::utc_of_gps(gps_s);
    (
        landfix_proto::nmea::UtcDate {
            year: d.year as u16,
            month: d.month as u8,
            day: d.day as u8,
        },
        sod,
    )
}

/// Render a solution as `$GNGGA`, `$GNRMC`, `$GNVTG`, `$GNHDT` (CR LF each) into `out`.
/// `gps_s` is the GPS time of the solution (seconds since the GPS epoch), when known; without it
/// the time and date fields are empty.
pub fn nmea_sentences(s: &Solution, gps_s: Option<f64>, out: &mut Vec<u8>) {
    use landfix_proto::ShortStr;
    use landfix_proto::nmea::{Gga, Hdt, Rmc, Vtg, encode_gga, encode_hdt, encode_rmc, encode_vtg};
    let talker = ShortStr::<2>::new(b"GN");
    let (date, sod) = match gps_s {
        Some(g) => {
            let (d, t) = gps_to_utc(g);
            (Some(d), Some(t))
        }
        None => (None, None),
    };
    let valid = s.status != Status::Invalid;
    // GGA quality: 1 GPS fix, 6 estimated (dead reckoning), 0 invalid.
    let quality = match s.status {
        Status::GpsAided => 1,
        Status::DeadReckoning | Status::Degraded => 6,
        Status::Invalid => 0,
    };
    let mode = Some(match s.status {
        Status::GpsAided => 'A',
        Status::DeadReckoning | Status::Degraded => 'E',
        Status::Invalid => 'N',
    });
    let pos = |v: f64| if valid { Some(v) } else { None };
    // Course over ground: the heading when moving forward, reversed when backing up.
    let cog = if s.speed_mps < 0.0 {
        (s.heading_deg + 180.0) % 360.0
    } else {
        s.heading_deg
    };
    let mut scratch = Vec::with_capacity(128);
    encode_gga(
        &Gga {
            talker,
            utc_time_s: sod,
            lat_deg: pos(s.lat_deg),
            lon_deg: pos(s.lon_deg),
            quality,
            num_sats: None,
            hdop: None,
            height_msl_m: pos(s.height_m),
            undulation_m: pos(0.0),
            ..Gga::default()
        },
        out,
        &mut scratch,
    );
    encode_rmc(
        &Rmc {
            talker,
            utc_time_s: sod,
            valid,
            lat_deg: pos(s.lat_deg),
            lon_deg: pos(s.lon_deg),
            speed_mps: pos(s.speed_mps.abs()),
            course_deg: pos(cog),
            utc_date: date,
            mag_var_deg: None,
            mode,
        },
        out,
        &mut scratch,
    );
    encode_vtg(
        &Vtg {
            talker,
            course_true_deg: pos(cog),
            course_mag_deg: None,
            speed_mps: pos(s.speed_mps.abs()),
            mode,
        },
        out,
        &mut scratch,
    );
    encode_hdt(
        &Hdt {
            talker,
            heading_deg: pos(s.heading_deg),
        },
        out,
        &mut scratch,
    );
}

/// One solution as a JSON line (newline-terminated).
pub fn jsonl_line(s: &Solution, out: &mut Vec<u8>) {
    if serde_json::to_writer(&mut *out, s).is_ok() {
        out.push(b'\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gps_epoch_date_as_nmea_date() {
        // The calendar arithmetic is tested in landfix_core::gps_time; this is the narrowing.
        let (d, sod) = gps_to_utc(2209.0 * 604_800.0 + 511_740.0);
        assert_eq!((d.year, d.month, d.day), (2022, 5, 13));
        assert!((sod - (22.0 * 3600.0 + 8.0 * 60.0 + 42.0)).abs() < 1e-6);
    }

    /// The NMEA we send must decode with the same framer that reads receivers.
    #[test]
    fn nmea_output_round_trips_through_the_decoder() {
        let sol = Solution {
            status: Status::GpsAided,
            lat_deg: 39.999_123_4,
            lon_deg: -116.326_543_2,
            height_m: 51.25,
            speed_mps: 5.5,
            heading_deg: 271.25,
            ..Solution::default()
        };
        let gps_s = 2300.0 * 604_800.0 + 100_000.5;
        let mut out = Vec::new();
        nmea_sentences(&sol, Some(gps_s), &mut out);
        let mut dec = landfix_proto::StreamDecoder::new(landfix_proto::Format::Nmea);
        let mut msgs = Vec::new();
        dec.feed(&out, &mut |m| msgs.push(m));
        assert_eq!(dec.stats().checksum_failures, 0);
        assert_eq!(msgs.len(), 4, "{}", String::from_utf8_lossy(&out));
        let (_, sod) = gps_to_utc(gps_s);
        for m in &msgs {
            match m {
                landfix_proto::Message::Gga(g) => {
                    assert!((g.lat_deg.unwrap() - sol.lat_deg).abs() < 1e-7);
                    assert!((g.lon_deg.unwrap() - sol.lon_deg).abs() < 1e-7);
                    assert_eq!(g.quality, 1);
                    let h = g.height_msl_m.unwrap() + g.undulation_m.unwrap();
                    assert!((h - 51.25).abs() < 1e-3);
                    assert!((g.utc_time_s.unwrap() - sod).abs() < 0.01);
                }
                landfix_proto::Message::Rmc(r) => {
                    assert!(r.valid);
                    assert!((r.speed_mps.unwrap() - 5.5).abs() < 1e-3);
                    assert!((r.course_deg.unwrap() - 271.25).abs() < 1e-3);
                }
                landfix_proto::Message::Vtg(v) => {
                    assert!((v.speed_mps.unwrap() - 5.5).abs() < 1e-3);
                }
                landfix_proto::Message::Hdt(h) => {
                    assert!((h.heading_deg.unwrap() - 271.25).abs() < 1e-3);
                }
                other => panic!("unexpected {other:?}"),
            }
        }
        // An invalid solution says so: RMC status V, GGA quality 0, no position.
        let mut out = Vec::new();
        nmea_sentences(&Solution::default(), None, &mut out);
        let mut msgs = Vec::new();
        landfix_proto::StreamDecoder::new(landfix_proto::Format::Nmea)
            .feed(&out, &mut |m| msgs.push(m));
        assert!(
            msgs.iter()
                .any(|m| matches!(m, landfix_proto::Message::Rmc(r) if !r.valid))
        );
        assert!(
            msgs.iter()
                .any(|m| matches!(m, landfix_proto::Message::Gga(g) if g.quality == 0))
        );
    }

    #[test]
    fn pose_sender_numbers_and_heartbeats() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(std::time::Duration::from_secs(2)))
            .unwrap();
        let dest = rx.local_addr().unwrap();
        let tx = sending_socket(None, &[dest]).unwrap();
        let mut s = PoseSender::new(tx, vec![dest]);
        let sol = Solution {
            status: Status::GpsAided,
            lat_deg: 52.0,
            ..Solution::default()
        };
        s.send_solution(
            &sol,
            PacketTime {
                gps: Some((2000, 1.5)),
            },
            0b1111,
            0,
        );
        s.heartbeat(0b0001, 0);
        let mut buf = [0u8; 512];
        let n = rx.recv(&mut buf).unwrap();
        let p0 = PosePacket::decode(&buf[..n]).unwrap();
        let n = rx.recv(&mut buf).unwrap();
        let p1 = PosePacket::decode(&buf[..n]).unwrap();
        assert_eq!((p0.sequence, p1.sequence), (0, 1));
        assert_eq!(p0.status(), Status::GpsAided);
        assert_eq!(p1.status(), Status::Invalid);
        assert_eq!(p1.flags & FLAG_STALE, FLAG_STALE);
        assert_eq!(p1.health_mask, 1);
        assert_eq!(p1.lat_deg, 52.0);
        assert_eq!(s.stats.sent, 2);
    }
}
