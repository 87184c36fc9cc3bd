//! `--format auto` needs positive evidence: random bytes and foreign binary files are "unknown
//! format", real captures and encoder streams are still detected (issue 11).

use landfix_proto::detect::{self, Undetected};
use landfix_proto::{Format, FormatChoice, kvh};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn shared_data(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel)
}

fn random(seed: u64, n: usize) -> Vec<u8> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| r.random::<u8>()).collect()
}

/// Main reported 403 "valid" KVH messages on random bytes: every seed and size is now unknown.
#[test]
fn random_bytes_are_unknown_format() {
    for seed in 0..8u64 {
        for n in [16usize, 1000, 4096, 65_536, 300_000] {
            let b = random(seed, n);
            let r = FormatChoice::Auto.resolve_checked(&b);
            assert!(
                matches!(r, Err(Undetected { .. })),
                "seed {seed}, {n} bytes: {r:?}"
            );
            assert_eq!(Format::detect_kvh(&b), None, "seed {seed}, {n} bytes");
        }
    }
}

/// The random lock of the KVH binary framer is short: far below the run detection requires.
#[test]
fn random_bytes_give_kvh_binary_only_short_runs() {
    let b = random(7, 65_536);
    let e = detect::evidence(&b, Format::KvhBinary);
    assert!(e.frames > 0, "the framer does lock on random bytes: {e:?}");
    assert!(e.longest_run < detect::min_run(Format::KvhBinary), "{e:?}");
    assert!(!e.qualifies());
}

/// Main detected the Husky ROS bag as KVH (4,386 messages).
#[test]
fn ros_bag_is_unknown_format() {
    let bag = std::fs::read(shared_data("rl-husky-test1/test1.bag")).expect("ROS bag");
    let err = FormatChoice::Auto.resolve_checked(&bag).unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("unknown format"), "{msg}");
    // Also deeper into the file, not only its header.
    for off in [100_000usize, 700_000, 1_400_000] {
        assert_eq!(Format::detect(&bag[off..]), None, "offset {off}");
    }
}

#[test]
fn real_ubx_capture_is_still_detected() {
    let real = std::fs::read(shared_data("gpsd-ublox-m8l/ublox-neo-m8l.log")).unwrap();
    assert_eq!(Format::detect(&real), Some(Format::Ubx));
    let e = detect::evidence(&real[..real.len().min(65_536)], Format::Ubx);
    assert!(e.share_explained > 0.9, "{e:?}");
}

#[test]
fn kvh_streams_are_detected_and_a_few_words_are_not_enough() {
    let mut s = Vec::new();
    for k in 0..1000u32 {
        s.extend_from_slice(&kvh::binary_word(
            true,
            (k & 3) as u8,
            kvh::KvhMode::Rate,
            k,
        ));
    }
    assert_eq!(Format::detect(&s), Some(Format::KvhBinary));
    assert_eq!(Format::detect_kvh(&s), Some(Format::KvhBinary));
    // 8 words (a random lock's length) are not evidence.
    assert_eq!(Format::detect(&s[..32]), None);
    // A KVH stream embedded in 2/3 random bytes explains too little.
    let mut mixed = random(3, 8000);
    mixed.extend_from_slice(&s[..4000]);
    mixed.extend(random(4, 8000));
    assert_eq!(Format::detect(&mixed), None);
}

#[test]
fn unknown_format_message_names_the_closest_candidate() {
    let mut s = Vec::new();
    for k in 0..8u32 {
        s.extend_from_slice(&kvh::binary_word(
            true,
            (k & 3) as u8,
            kvh::KvhMode::Rate,
            k,
        ));
    }
    let msg = FormatChoice::Auto
        .resolve_checked(&s)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("kvh-binary") && msg.contains("in a row"),
        "{msg}"
    );
    let none = FormatChoice::Auto.resolve_checked(&[0u8; 100]).unwrap_err();
    assert!(none.to_string().contains("no frame"), "{none}");
}
