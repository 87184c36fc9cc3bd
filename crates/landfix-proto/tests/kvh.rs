//! KVH DSP-3000: the synthetic words of protocols.md §2.3 (built from the manual's rules, not a
//! device capture), the driver-test ASCII record, phase acquisition, round trips, corruption.

mod common;
use common::*;
use landfix_proto::kvh::{self, KvhCommand, KvhMode, KvhSample};
use landfix_proto::{DecoderOptions, Format, Message};
use proptest::prelude::*;

fn samples(m: &[Message]) -> Vec<KvhSample> {
    m.iter()
        .map(|x| {
            if let Message::Kvh(s) = x {
                *s
            } else {
                panic!("{x:?}")
            }
        })
        .collect()
}

#[test]
fn manual_words_decode_to_documented_values() {
    // protocols.md table: words in wire order and their meaning.
    let table = [
        ([0x80, 0x00, 0x03, 0xE8], KvhMode::Rate, 0u8, 1000i32),
        ([0xA7, 0xFF, 0xFC, 0x18], KvhMode::Rate, 1, -1000),
        (
            [0xCF, 0xFF, 0xBE, 0xE5],
            KvhMode::IncrementalAngle,
            2,
            -16667,
        ),
        (
            [0xF0, 0x20, 0x00, 0x00],
            KvhMode::IntegratedAngle,
            3,
            0x20_0000,
        ),
    ];
    let mut stream = Vec::new();
    for (w, ..) in &table {
        stream.extend_from_slice(w);
    }
    let (m, st) = decode(Format::KvhBinary, &stream);
    assert_eq!(st.frames, 4, "{st:?}");
    let s = samples(&m);
    for (k, (w, mode, sync, raw)) in table.iter().enumerate() {
        assert_eq!(s[k], kvh::decode_binary_word(*w));
        assert_eq!(
            (s[k].mode, s[k].sync_counter, s[k].raw, s[k].valid),
            (*mode, Some(*sync), Some(*raw), true)
        );
        // Re-encoding yields the same word.
        let mut out = Vec::new();
        kvh::encode_binary(&s[k], &mut out);
        assert_eq!(out, w);
    }
    assert!((s[0].rate_radps.unwrap() - 0.060f64.to_radians()).abs() < 1e-15);
    assert!((s[1].rate_radps.unwrap() + 0.060f64.to_radians()).abs() < 1e-15);
    assert!((s[2].delta_angle_rad.unwrap() + 0.100_002f64.to_radians()).abs() < 1e-12);
    assert!((s[3].angle_rad.unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert_eq!(s[3].turn_counter, Some(0));
}

fn rate_stream(n: usize, start_sync: u8) -> Vec<u8> {
    let mut out = Vec::new();
    for i in 0..n {
        let s = KvhSample {
            mode: KvhMode::Rate,
            valid: true,
            sync_counter: Some(((i as u8).wrapping_add(start_sync)) & 3),
            rate_radps: Some(1e-3 * ((i * 37) % 101) as f64 - 0.05),
            ..KvhSample::default()
        };
        kvh::encode_binary(&s, &mut out);
    }
    out
}

#[test]
fn acquires_phase_after_a_partial_word_and_garbage() {
    let clean = rate_stream(200, 0);
    let mut s = vec![0x12, 0x34, 0x56]; // stream picked up mid-word
    s.extend_from_slice(&clean[4..]);
    let m = assert_chunking_invariant(Format::KvhBinary, DecoderOptions::default(), &s);
    let (good, _) = decode(Format::KvhBinary, &clean);
    assert_eq!(m[..], good[1..], "every word after the partial one");
    let (_, st) = decode(Format::KvhBinary, &s);
    assert_eq!(st.bytes_skipped, 3);
    assert_eq!(st.resyncs, 1);
}

#[test]
fn single_flipped_bit_loses_exactly_one_word() {
    let clean = rate_stream(100, 2);
    let (good, _) = decode(Format::KvhBinary, &clean);
    assert_eq!(good.len(), 100);
    for pos in (16..clean.len() - 16).step_by(5) {
        let mut c = clean.clone();
        c[pos] ^= 0x08;
        let (m, st) = decode(Format::KvhBinary, &c);
        let lost = pos / 4;
        let mut want = good.clone();
        want.remove(lost);
        assert_eq!(m, want, "flip at {pos}");
        assert_eq!(
            st.checksum_failures, 1,
            "parity catches any single-bit flip"
        );
        assert_eq!((st.bytes_skipped, st.resyncs), (4, 1));
    }
}

#[test]
fn dropped_byte_and_sequence_gap_resync() {
    let clean = rate_stream(120, 1);
    let mut c = clean.clone();
    c.remove(200); // a lost byte inside word 50
    c.drain(300..308); // and two whole words lost later (sync counter jumps)
    let m = assert_chunking_invariant(Format::KvhBinary, DecoderOptions::default(), &c);
    let (good, _) = decode(Format::KvhBinary, &clean);
    for x in &m {
        assert!(good.contains(x));
    }
    // At most the damaged word, the realignment words and the two dropped words are missing.
    assert!(m.len() >= 120 - 1 - 2 - 2, "{}", m.len());
}

#[test]
fn ascii_records_decode_per_commanded_mode() {
    let rec = b"       0.015733   1\r\n";
    assert_eq!(rec.len(), 21);
    let (m, st) = decode(Format::KvhAscii, rec);
    assert_eq!(st.bytes_skipped, 0);
    let s = samples(&m);
    assert_eq!(s[0].mode, KvhMode::Rate);
    assert!((s[0].rate_radps.unwrap() - 0.015733f64.to_radians()).abs() < 1e-15);
    assert!(s[0].valid);
    let opts = DecoderOptions {
        kvh_ascii_mode: KvhMode::IntegratedAngle,
        ..DecoderOptions::default()
    };
    let (m, _) = decode_opts(Format::KvhAscii, opts, b"     359.000000   0\r\n");
    let s = samples(&m);
    assert_eq!((s[0].mode, s[0].valid), (KvhMode::IntegratedAngle, false));
    assert!((s[0].angle_rad.unwrap() - 359f64.to_radians()).abs() < 1e-12);
    // Encoder reproduces the driver-test record exactly.
    let mut out = Vec::new();
    kvh::encode_ascii(0.015733, true, &mut out);
    assert_eq!(out, rec);
}

#[test]
fn ascii_garbage_lines_are_skipped() {
    let mut s = Vec::new();
    for i in 0..50 {
        kvh::encode_ascii(f64::from(i) * 0.1 - 2.0, true, &mut s);
        if i % 7 == 3 {
            s.extend_from_slice(b"  1.2.3 x\r\n\xff\xfe\r\n");
        }
    }
    s.extend_from_slice(&[b'9'; 200]); // a runaway line with no terminator
    s.extend_from_slice(b"\r\n");
    kvh::encode_ascii(-0.5, true, &mut s);
    let m = assert_chunking_invariant(Format::KvhAscii, DecoderOptions::default(), &s);
    assert_eq!(m.len(), 51);
}

#[test]
fn detect_tells_the_variants_apart() {
    let mut a = Vec::new();
    for i in 0..100 {
        kvh::encode_ascii(f64::from(i) * 0.01, true, &mut a);
    }
    assert_eq!(Format::detect_kvh(&a), Some(Format::KvhAscii));
    assert_eq!(
        Format::detect_kvh(&rate_stream(500, 0)),
        Some(Format::KvhBinary)
    );
}

#[test]
fn commands_are_letter_plus_lf() {
    let mut out = Vec::new();
    kvh::encode_command(KvhCommand::IntegratedAngle, 3, &mut out);
    kvh::encode_command(KvhCommand::ZeroIntegratedAngle, 1, &mut out);
    kvh::encode_command(KvhCommand::Rate, 1, &mut out);
    kvh::encode_command(KvhCommand::IncrementalAngle, 1, &mut out);
    assert_eq!(out, b"P\nP\nP\nZ\nR\nA\n");
}

proptest! {
    #[test]
    fn binary_round_trip(raws in prop::collection::vec((0u8..3, -(1i32 << 25)..(1i32 << 25), any::<bool>()), 4..60), start in 0u8..4) {
        let mut out = Vec::new();
        let mut want = Vec::new();
        for (i, (mode, raw, valid)) in raws.iter().enumerate() {
            let mode = [KvhMode::Rate, KvhMode::IncrementalAngle, KvhMode::IntegratedAngle][*mode as usize];
            let content = if mode == KvhMode::IntegratedAngle { (*raw as u32) & 0x3FF_FFFF } else { *raw as u32 };
            let w = kvh::binary_word(*valid, (start + i as u8) & 3, mode, content);
            out.extend_from_slice(&w);
            let s = kvh::decode_binary_word(w);
            // encode(decode(w)) == w
            let mut back = Vec::new();
            kvh::encode_binary(&s, &mut back);
            prop_assert_eq!(&back[..], &w[..]);
            want.push(Message::Kvh(s));
        }
        let (m, st) = decode(Format::KvhBinary, &out);
        prop_assert_eq!(st.bytes_skipped, 0);
        prop_assert_eq!(m, want);
    }
}
