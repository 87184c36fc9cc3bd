//! Corruption tests for every framer on encoder-built streams (seeded ChaCha8, deterministic):
//! garbage inserted between frames, flipped bits, truncated frames. Checksum-protected formats
//! must never deliver a frame that is not in the clean stream; all must keep every frame that
//! the garbage did not touch, resynchronise, and give chunking-independent results.

mod common;
use common::*;
use landfix_proto::can::CanFrame;
use landfix_proto::novatel::{self, BestPos, BestVel, Header};
use landfix_proto::{DecoderOptions, Format, Message, ShortStr, can, kvh, nmea, ubx, xsens};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Clean frames (each a separate byte string) for a format.
fn frames(format: Format) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut scratch = Vec::new();
    for i in 0..60u32 {
        let mut f = Vec::new();
        match format {
            Format::Novatel => {
                let p = BestPos {
                    header: Header::new(42, 2300, 1000 * i),
                    lat_deg: 52.0 + f64::from(i) * 1e-6,
                    ..BestPos::default()
                };
                if i % 2 == 0 {
                    novatel::encode_bestpos_binary(&p, 2300, 1000 * i, &mut f);
                } else {
                    let v = BestVel {
                        header: Header::new(99, 2300, 1000 * i),
                        hor_speed_mps: f64::from(i),
                        ..BestVel::default()
                    };
                    novatel::encode_bestvel_ascii(&v, &mut f, &mut scratch);
                }
            }
            Format::Nmea => {
                let g = nmea::Gga {
                    talker: ShortStr::new(b"GN"),
                    utc_time_s: Some(f64::from(i)),
                    lat_deg: Some(10.0),
                    lon_deg: Some(-20.0),
                    quality: 1,
                    ..nmea::Gga::default()
                };
                nmea::encode_gga(&g, &mut f, &mut scratch);
            }
            Format::Ubx => {
                let p = ubx::NavPvt {
                    gps_tow_ms: 1000 * i,
                    lat_deg: 48.0,
                    fix_type: 3,
                    flags: 1,
                    ..ubx::NavPvt::default()
                };
                ubx::encode_nav_pvt(&p, &mut f);
            }
            Format::KvhAscii => kvh::encode_ascii(f64::from(i) * 0.01, true, &mut f),
            Format::KvhBinary => {
                let s = kvh::KvhSample {
                    mode: kvh::KvhMode::Rate,
                    valid: true,
                    sync_counter: Some((i % 4) as u8),
                    rate_radps: Some(f64::from(i) * 1e-4),
                    ..kvh::KvhSample::default()
                };
                kvh::encode_binary(&s, &mut f);
            }
            Format::Xsens => {
                let m = xsens::MtData {
                    mid: 0x36,
                    packet_counter: Some(i as u16),
                    rate_of_turn_radps: Some([0.0, 0.0, f64::from(i)]),
                    ..xsens::MtData::default()
                };
                xsens::encode_mtdata2(&m, &mut f, &mut scratch);
            }
            Format::Candump => can::candump::write_line(
                &CanFrame::new(0x100 + i, false, &[i as u8; 8]),
                1_000_000_000 * u64::from(i),
                "can0",
                &mut f,
            ),
            Format::Slcan => can::slcan::encode_frame(
                &CanFrame::new(0x100 + i, false, &[i as u8; 8]),
                Some(i as u16),
                &mut f,
            ),
        }
        out.push(f);
    }
    out
}

fn has_checksum(f: Format) -> bool {
    !matches!(f, Format::KvhAscii | Format::Candump | Format::Slcan)
}

/// Garbage that cannot complete a frame of any format by accident: random bytes without line
/// terminators for text formats (a terminator could end a line early), any bytes for binary.
fn garbage(rng: &mut ChaCha8Rng, format: Format) -> Vec<u8> {
    let n = rng.random_range(1..40);
    (0..n)
        .map(|_| {
            loop {
                let b: u8 = rng.random();
                if matches!(format, Format::KvhBinary) || (b != b'\n' && b != b'\r') {
                    break b;
                }
            }
        })
        .collect()
}

#[test]
fn inserted_garbage_never_hides_a_frame_that_follows_a_terminator() {
    for format in Format::ALL {
        if format == Format::KvhBinary {
            continue; // no sync byte: covered by tests/kvh.rs (phase re-acquisition)
        }
        let fr = frames(format);
        let clean: Vec<u8> = fr.concat();
        let (good, _) = decode(format, &clean);
        assert_eq!(good.len(), fr.len(), "{format}");
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut s = Vec::new();
        for f in &fr {
            s.extend(garbage(&mut rng, format));
            // Line formats need a terminator after garbage so the next line starts clean.
            if !matches!(format, Format::Novatel | Format::Ubx | Format::Xsens) {
                s.push(if format == Format::Slcan {
                    b'\r'
                } else {
                    b'\n'
                });
            }
            s.extend_from_slice(f);
        }
        let m = assert_chunking_invariant(format, DecoderOptions::default(), &s);
        // Every clean frame comes through, in order; garbage may add `Other` lines (slcan
        // replies look like any printable line) but never a typed message that was not sent.
        let typed: Vec<&Message> = m
            .iter()
            .filter(|x| !matches!(x, Message::Other { .. } | Message::Malformed { .. }))
            .collect();
        let want: Vec<&Message> = good.iter().collect();
        assert_eq!(typed, want, "{format}");
        let (_, st) = decode(format, &s);
        assert!(st.bytes_skipped > 0 && st.resyncs > 0, "{format}: {st:?}");
    }
}

#[test]
fn flipped_bits_never_deliver_a_corrupt_frame() {
    for format in Format::ALL.into_iter().filter(|f| has_checksum(*f)) {
        let clean: Vec<u8> = frames(format).concat();
        let (good, _) = decode(format, &clean);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..300 {
            let mut c = clean.clone();
            // Parity (KVH) only detects an odd number of flipped bits in a word: one flip there.
            let flips = if format == Format::KvhBinary {
                1
            } else {
                rng.random_range(1..4)
            };
            for _ in 0..flips {
                let i = rng.random_range(0..c.len());
                c[i] ^= 1 << rng.random_range(0..8);
            }
            let (m, st) = decode(format, &c);
            for x in &m {
                assert!(good.contains(x), "{format}: corrupt stream delivered {x:?}");
            }
            assert!(m.len() <= good.len(), "{format}");
            let _ = st;
        }
    }
}

#[test]
fn truncated_frames_resync_at_the_next_one() {
    for format in Format::ALL {
        let fr = frames(format);
        let (good, _) = decode(format, &fr.concat());
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mut s = Vec::new();
        let mut kept = Vec::new();
        for (k, f) in fr.iter().enumerate() {
            if k % 3 == 1 && format != Format::KvhBinary {
                // Cut this frame short, keeping at least its first byte.
                let cut = rng.random_range(1..f.len() - 1);
                s.extend_from_slice(&f[..cut]);
                if !matches!(format, Format::Novatel | Format::Ubx | Format::Xsens) {
                    s.push(if format == Format::Slcan {
                        b'\r'
                    } else {
                        b'\n'
                    });
                }
            } else {
                s.extend_from_slice(f);
                kept.push(good[k]);
            }
        }
        let m = assert_chunking_invariant(format, DecoderOptions::default(), &s);
        let typed: Vec<Message> = m
            .into_iter()
            .filter(|x| !matches!(x, Message::Other { .. } | Message::Malformed { .. }))
            .collect();
        if has_checksum(format) {
            // Binary formats: a truncated frame's length field swallows the start of the next
            // frame, which then fails its checksum; the framer drops only the sync byte, so the
            // next frame is found again. At most the frame right after each cut may be lost.
            for x in &typed {
                assert!(kept.contains(x), "{format}: {x:?}");
            }
            let (_, st) = decode(format, &s);
            assert!(
                typed.len() + fr.len() / 3 + 1 >= kept.len(),
                "{format}: {} of {} {st:?} {:?}",
                typed.len(),
                kept.len(),
                typed.iter().map(Message::type_name).collect::<Vec<_>>()
            );
        } else {
            // No checksum: a line cut at a field boundary is itself a valid (shorter) record, so
            // extra messages are possible — but every intact record must come through, in order.
            let mut it = typed.iter();
            for k in &kept {
                assert!(it.any(|x| x == k), "{format}: intact record {k:?} lost");
            }
            assert!(typed.len() <= kept.len() + fr.len() / 3 + 1, "{format}");
        }
    }
}

#[test]
fn auto_detect_picks_each_format_from_its_stream() {
    for format in Format::ALL {
        let mut s: Vec<u8> = frames(format).concat();
        if format == Format::KvhBinary {
            s = s.repeat(10);
        }
        assert_eq!(Format::detect(&s), Some(format), "{format}");
        assert_eq!(format.name().parse::<Format>(), Ok(format));
    }
    assert_eq!(Format::detect(&[0u8; 1000]), None);
    let real = std::fs::read(shared_data("gpsd-ublox-m8l/ublox-neo-m8l.log")).unwrap();
    assert_eq!(Format::detect(&real), Some(Format::Ubx));
}
