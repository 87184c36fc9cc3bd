//! The receiving side of the pose packet, for `landfix listen ADDR` and for tests: bind, decode,
//! verify CRCs, count sequence gaps.

use crate::pose_packet::{PacketError, PosePacket, SequenceTracker};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Totals of a listening session.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ListenStats {
    /// Valid packets and their sequence accounting.
    pub seq: SequenceTracker,
    /// Datagrams that failed to decode (bad CRC, magic, length).
    pub invalid: u64,
    /// Of which CRC failures.
    pub crc_errors: u64,
}

/// What one received datagram turned out to be.
#[derive(Debug, Clone, PartialEq)]
pub enum Received {
    /// A valid packet and how many were missing just before it.
    Packet {
        /// The packet.
        packet: PosePacket,
        /// Sequence gap before it.
        gap: u32,
        /// Receive time since listening started.
        at: Duration,
    },
    /// A datagram that is not a valid packet.
    Invalid(PacketError),
}

/// When to stop listening.
#[derive(Debug, Clone, Copy, Default)]
pub struct ListenLimits<'a> {
    /// After this many valid packets.
    pub max_packets: Option<u64>,
    /// After this long without any datagram.
    pub idle: Option<Duration>,
    /// When this flag is set (checked at least every 100 ms).
    pub stop: Option<&'a AtomicBool>,
}

/// Listen on `addr` until a limit is reached or `on_datagram` returns false.
pub fn listen(
    addr: SocketAddr,
    limits: ListenLimits<'_>,
    mut on_datagram: impl FnMut(&Received) -> bool,
) -> std::io::Result<ListenStats> {
    let sock = UdpSocket::bind(addr)?;
    listen_on(&sock, limits, &mut on_datagram)
}

/// [`listen`] on an already bound socket.
pub fn listen_on(
    sock: &UdpSocket,
    limits: ListenLimits<'_>,
    on_datagram: &mut impl FnMut(&Received) -> bool,
) -> std::io::Result<ListenStats> {
    sock.set_read_timeout(Some(Duration::from_millis(100)))?;
    let start = Instant::now();
    let mut last_datagram = Instant::now();
    let mut stats = ListenStats::default();
    let mut buf = vec![0u8; 65_536];
    while limits.max_packets.is_none_or(|m| stats.seq.received < m) {
        if limits.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            break;
        }
        let n = match sock.recv(&mut buf) {
            Ok(n) => n,
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut =>
            {
                if limits.idle.is_some_and(|i| last_datagram.elapsed() >= i) {
                    break;
                }
                continue;
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        last_datagram = Instant::now();
        let r = match PosePacket::decode(&buf[..n]) {
            Ok(p) => {
                let gap = stats.seq.observe(p.sequence);
                Received::Packet {
                    packet: p,
                    gap,
                    at: start.elapsed(),
                }
            }
            Err(e) => {
                stats.invalid += 1;
                if matches!(e, PacketError::BadCrc { .. }) {
                    stats.crc_errors += 1;
                }
                Received::Invalid(e)
            }
        };
        if !on_datagram(&r) {
            break;
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_gaps_and_crc_errors() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let dest = rx.local_addr().unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        for seq in [0u32, 1, 2, 5, 6] {
            let p = PosePacket {
                sequence: seq,
                ..PosePacket::default()
            };
            let mut b = p.encode();
            if seq == 2 {
                b[20] ^= 1; // corrupt one
            }
            tx.send_to(&b, dest).unwrap();
        }
        tx.send_to(b"hello", dest).unwrap();
        let mut seen = 0;
        let limits = ListenLimits {
            idle: Some(Duration::from_millis(300)),
            ..ListenLimits::default()
        };
        let st = listen_on(&rx, limits, &mut |_| {
            seen += 1;
            true
        })
        .unwrap();
        assert_eq!(seen, 6);
        assert_eq!(st.seq.received, 4);
        assert_eq!(st.seq.missing, 3); // 2 (corrupt), 3, 4
        assert_eq!(st.invalid, 2);
        assert_eq!(st.crc_errors, 1);
    }
}
