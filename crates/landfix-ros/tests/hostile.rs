//! Corrupt and cut-off bags give an error naming the file, never a panic: targeted cases
//! (a bag cut in half, a bag never closed, garbage behind each magic) and a property test that
//! flips bytes in and cuts the three real bags, and feeds random bytes to every message decoder.

use landfix_ros::msgs::{MsgType, decode};
use landfix_ros::wire::Encoding;
use landfix_ros::{RosError, read_bag};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

fn shared_test1() -> PathBuf {
    match std::env::var_os("LANDFIX_SHARED_DATA") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    }
    .join("rl-husky-test1/test1.bag")
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Write `bytes` to a fresh temporary file with extension `ext`.
fn temp(bytes: &[u8], ext: &str) -> PathBuf {
    static N: AtomicU64 = AtomicU64::new(0);
    let p = std::env::temp_dir().join(format!(
        "landfix-ros-hostile-{}-{}.{ext}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&p, bytes).unwrap();
    p
}

fn read_err(bytes: &[u8], ext: &str) -> String {
    let p = temp(bytes, ext);
    let r = read_bag(&p);
    let _ = std::fs::remove_file(&p);
    match r {
        Ok(b) => panic!("{} messages read from a damaged bag", b.messages.len()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn cut_and_unclosed_ros1_bags_say_so() {
    let bag = std::fs::read(shared_test1()).unwrap();
    let e = read_err(&bag[..bag.len() / 2], "bag");
    assert!(e.contains("cut off") && e.contains(".bag"), "{e}");
    // index_pos = 0: what a recorder killed before closing leaves.
    let mut unclosed = bag.clone();
    let at = bag.windows(10).position(|w| w == b"index_pos=").unwrap() + 10;
    unclosed[at..at + 8].fill(0);
    let e = read_err(&unclosed, "bag");
    assert!(e.contains("never closed"), "{e}");
}

#[test]
fn garbage_behind_each_magic_is_an_error() {
    let tail = [0xA5u8; 64];
    for (magic, ext) in [
        (&b"#ROSBAG V2.0\n"[..], "bag"),
        (&b"SQLite format 3\0"[..], "db3"),
        (
            &b"\x89MCAP0\r\n\x01\x40\0\0\0\0\0\0\0\x04\0\0\0ros2"[..],
            "mcap",
        ),
    ] {
        let e = read_err(&[magic, &tail].concat(), ext);
        assert!(e.contains("landfix-ros-hostile"), "{ext}: {e}");
    }
    let e = read_err(b"not a bag at all", "bag");
    assert!(e.contains("not a ROS bag"), "{e}");
}

#[test]
fn a_mcap_without_ros2_profile_is_not_claimed() {
    // landfix's own recordings have profile "landfix": `detect` leaves them to the MCAP replay.
    let p = temp(
        b"\x89MCAP0\r\n\x01\x17\0\0\0\0\0\0\0\x07\0\0\0landfix\x08\0\0\0landfix0",
        "mcap",
    );
    assert_eq!(landfix_ros::detect(&p).unwrap(), None);
    let _ = std::fs::remove_file(&p);
}

/// Flip `flips` bytes and cut at `cut` (a fraction of the length); reading must not panic.
fn damaged(src: &[u8], flips: &[(usize, u8)], cut: f64, ext: &str) -> Result<usize, RosError> {
    let mut b = src.to_vec();
    for &(i, x) in flips {
        let n = b.len();
        b[i % n] ^= x;
    }
    b.truncate(((b.len() as f64) * cut) as usize);
    let p = temp(&b, ext);
    let r = read_bag(&p).map(|bag| bag.messages.len());
    let _ = std::fs::remove_file(&p);
    r
}

fn sources() -> [(Vec<u8>, &'static str); 3] {
    [
        (std::fs::read(shared_test1()).unwrap(), "bag"),
        (
            std::fs::read(data("husky_db3/husky_db3.db3")).unwrap(),
            "db3",
        ),
        (
            std::fs::read(data("rover_mcap/rover_mcap.mcap")).unwrap(),
            "mcap",
        ),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn damaged_bags_never_panic(
        which in 0usize..3,
        flips in prop::collection::vec((any::<usize>(), 1u8..=255), 0..6),
        cut in prop_oneof![Just(1.0f64), 0.0f64..1.0],
    ) {
        let src = sources();
        let (bytes, ext) = &src[which];
        // Ok (a flip in a value) or an error; either way no panic and no abort.
        let _ = damaged(bytes, &flips, cut, ext);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, ..ProptestConfig::default() })]

    #[test]
    fn random_messages_never_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..400),
        ty in 0usize..6,
        cdr in any::<bool>(),
    ) {
        let t = MsgType::ALL[ty];
        let enc = if cdr { Encoding::Cdr } else { Encoding::Ros1 };
        let _ = decode(t, &bytes, enc);
    }
}
