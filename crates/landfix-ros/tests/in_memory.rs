//! Bags written here (a minimal ROS 1 bag writer, `mcap`'s writer, SQLite through `rusqlite`,
//! ROS 1 and CDR message encoders) read from memory with `read_bag_bytes`, equal to the file
//! readers; the length-field and decompression-bomb cases of the ROS 1 reader; and the fuzz
//! seeds (`fuzz/seeds/{ros1_bag,ros2_mcap_bag,ros2_sqlite_bag,ros_msgs}/`), which are these
//! bags: `LANDFIX_WRITE_FUZZ_SEEDS=1 cargo test --release -p landfix-ros --test in_memory`
//! rewrites them, every run checks the committed ones still decode to what is written here.

use landfix_ros::msgs::{Msg, MsgType, decode};
use landfix_ros::wire::Encoding;
use landfix_ros::{Bag, BagFormat, RosConfig, read_bag, read_bag_bytes, to_samples};
use std::path::{Path, PathBuf};

mod common;
use common::*;

/// What a bag must hold: every written message, decoded, on its topic.
fn check_bag(bag: &Bag, format: BagFormat, cdr: bool) {
    assert_eq!(bag.format, format);
    assert_eq!(bag.undecodable, 0, "{:?}", bag.first_undecodable);
    let want = messages(cdr);
    assert_eq!(bag.messages.len(), want.len());
    for (m, (i, t_ns, data)) in bag.messages.iter().zip(&want) {
        let topic = &bag.topics[m.topic];
        assert_eq!(topic.name, TOPICS[*i].0);
        assert_eq!(m.t_record_ns, *t_ns);
        let enc = if cdr { Encoding::Cdr } else { Encoding::Ros1 };
        assert_eq!(m.msg, decode(TOPICS[*i].2, data, enc).unwrap());
    }
    let rs = to_samples(bag, &RosConfig::default()).unwrap();
    // 6 IMU (+6 headings from the orientation), 3 odometer, 2 GNSS.
    assert_eq!(rs.samples.len(), 6 * 2 + 3 + 2, "{:?}", rs.notes);
}

fn read_file(bytes: &[u8], ext: &str) -> Bag {
    let p = temp(ext);
    std::fs::write(&p, bytes).unwrap();
    let b = read_bag(&p);
    let _ = std::fs::remove_file(&p);
    b.unwrap()
}

#[test]
fn ros1_bags_read_from_memory_equal_the_file_reader_for_every_compression() {
    for comp in ["none", "bz2", "lz4"] {
        let b = ros1_bag(comp);
        let mem = read_bag_bytes("mem.bag", &b).unwrap();
        check_bag(&mem, BagFormat::Ros1, false);
        let file = read_file(&b, "bag");
        assert_eq!(file.messages, mem.messages, "{comp}");
        assert_eq!(file.topics, mem.topics, "{comp}");
    }
}

#[test]
fn ros2_mcap_and_db3_read_from_memory_equal_the_file_readers() {
    let chunked = |c| ros2_mcap_with(c, true);
    for (b, ext, fmt) in [
        (ros2_mcap(), "mcap", BagFormat::Ros2Mcap),
        (chunked(None), "mcap", BagFormat::Ros2Mcap),
        (
            chunked(Some(mcap::Compression::Lz4)),
            "mcap",
            BagFormat::Ros2Mcap,
        ),
        (
            chunked(Some(mcap::Compression::Zstd)),
            "mcap",
            BagFormat::Ros2Mcap,
        ),
        (ros2_db3(), "db3", BagFormat::Ros2Sqlite),
    ] {
        let mem = read_bag_bytes("mem", &b).unwrap();
        check_bag(&mem, fmt, true);
        let file = read_file(&b, ext);
        assert_eq!(file.messages, mem.messages, "{ext}");
    }
}

fn ros1_err(b: &[u8]) -> String {
    read_bag_bytes("mem.bag", b).unwrap_err().to_string()
}

/// The `rosbag` crate (used until 2026-12-18) inflated an lz4 chunk to whatever it held and
/// only then compared the length with the chunk's `size`: a small hostile bag could allocate
/// ~250× its own size. Decompression now stops one byte past the claimed size.
#[test]
fn bug_compression_bomb_beyond_the_chunk_size_is_refused() {
    let big = vec![0u8; 4 << 20]; // 4 MiB of zeros: a few KiB compressed
    for comp in ["lz4", "bz2"] {
        let b = ros1_bag_of(comp, &big, Some(100));
        assert!(b.len() < 64 << 10, "{comp}: {} bytes", b.len());
        let e = ros1_err(&b);
        assert!(
            e.contains("decompresses to 101+ bytes, its header says 100"),
            "{e}"
        );
    }
}

/// Length fields of 4 GB are refused by the bytes actually there, not allocated.
#[test]
fn huge_length_fields_are_refused_not_allocated() {
    let good = ros1_bag("none");
    // A chunk claiming 4 GiB uncompressed.
    let e = ros1_err(&ros1_bag_of("none", &ros1_chunk(), Some(u32::MAX)));
    assert!(e.contains("chunk size Some(4294967295)"), "{e}");
    // The bag header record's header length (right after the 13-byte version line).
    let mut b = good.clone();
    b[13..17].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = ros1_err(&b);
    assert!(e.contains("header of 4294967295 bytes"), "{e}");
    // The chunk record's data length.
    let hlen = u32::from_le_bytes(good[13..17].try_into().unwrap()) as usize;
    let chunk_at = 13 + 4 + hlen + 4;
    let chunk_hlen = u32::from_le_bytes(good[chunk_at..chunk_at + 4].try_into().unwrap()) as usize;
    let dlen_at = chunk_at + 4 + chunk_hlen;
    let mut b = good.clone();
    b[dlen_at..dlen_at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = ros1_err(&b);
    assert!(e.contains("data of 4294967295 bytes"), "{e}");
    // A record inside the chunk claiming 4 GiB of data.
    let mut b = good;
    let first = dlen_at + 4;
    let h = u32::from_le_bytes(b[first..first + 4].try_into().unwrap()) as usize;
    b[first + 4 + h..first + 8 + h].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = ros1_err(&b);
    assert!(e.contains("chunk 0") && e.contains("cut off"), "{e}");
}

const MSG_TYPES: [MsgType; 6] = MsgType::ALL;

/// The fuzz seeds of the four targets, by (target, file name).
fn seeds() -> Vec<(&'static str, String, Vec<u8>)> {
    let mut v = vec![
        ("ros1_bag", "none.bag".to_string(), ros1_bag("none")),
        ("ros1_bag", "bz2.bag".to_string(), ros1_bag("bz2")),
        ("ros1_bag", "lz4.bag".to_string(), ros1_bag("lz4")),
        ("ros2_mcap_bag", "unchunked.mcap".to_string(), ros2_mcap()),
        ("ros2_sqlite_bag", "small.db3".to_string(), ros2_db3()),
    ];
    // ros_msgs: selector byte (type index, +6 for CDR) and the message.
    for (k, ty) in MSG_TYPES.iter().enumerate() {
        for cdr in [false, true] {
            let sel = k as u8 + if cdr { 6 } else { 0 };
            let mut b = vec![sel];
            b.extend(encode(*ty, T0_NS, 1.0, cdr));
            let name = format!("{ty:?}-{}", if cdr { "cdr" } else { "ros1" });
            v.push(("ros_msgs", name, b));
        }
    }
    v
}

fn seed_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/seeds")
        .join(target)
}

/// The committed seeds are these bags and messages (compared decoded: compressed bytes may
/// differ between compression library versions).
#[test]
fn committed_fuzz_seeds_decode_to_the_written_bags() {
    let write = std::env::var_os("LANDFIX_WRITE_FUZZ_SEEDS").is_some();
    for (target, name, bytes) in seeds() {
        let p = seed_dir(target).join(&name);
        if write {
            std::fs::create_dir_all(seed_dir(target)).unwrap();
            std::fs::write(&p, &bytes).unwrap();
        }
        let committed = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        if target == "ros_msgs" {
            assert_eq!(committed, bytes, "{name}");
            let k = usize::from(bytes[0] % 6);
            let enc = if bytes[0] < 6 {
                Encoding::Ros1
            } else {
                Encoding::Cdr
            };
            assert!(decode(MSG_TYPES[k], &bytes[1..], enc).is_ok(), "{name}");
        } else {
            let a = read_bag_bytes(&name, &committed).unwrap();
            let b = read_bag_bytes(&name, &bytes).unwrap();
            assert_eq!(a.messages, b.messages, "{}", p.display());
            assert!(!a.messages.is_empty());
            assert!(
                committed.len() < 16 << 10,
                "{name}: {} bytes",
                committed.len()
            );
        }
    }
    // The seed from `landfix replay --ros2-mcap` (lz4 chunks, the schema texts) reads too.
    let r = std::fs::read(seed_dir("ros2_mcap_bag").join("replay-ros2-mcap.mcap")).unwrap();
    let bag = read_bag_bytes("replay", &r).unwrap();
    assert!(bag.messages.iter().any(|m| matches!(m.msg, Msg::Twist(_))));
}

/// The `mcap` reader allocates a record's claimed length before reading it; the limit was
/// 256 MiB whatever the input (a 60-byte file claiming a 200 MB record allocated 200 MB, seen as
/// a 178 MB RSS in the first seconds of fuzzing ros2_mcap_bag). It is now also 255 × the input
/// length (`ros2_mcap::record_limit`).
#[test]
fn bug_mcap_record_length_is_bounded_by_the_input_size() {
    assert_eq!(landfix_ros::ros2_mcap::record_limit(60), 60 * 255);
    assert_eq!(
        landfix_ros::ros2_mcap::record_limit(u64::MAX),
        landfix_ros::MAX_CHUNK_BYTES as usize
    );
    // Header record (op 0x01) with profile "ros2", then a message record claiming 200 MB.
    let mut b = b"\x89MCAP0\r\n\x01\x0c\0\0\0\0\0\0\0\x04\0\0\0ros2\0\0\0\0".to_vec();
    b.push(0x05);
    b.extend(200_000_000u64.to_le_bytes());
    b.extend([0u8; 24]);
    let e = read_bag_bytes("tiny.mcap", &b).unwrap_err().to_string();
    assert!(e.contains("length exceeds limit: `200000000`"), "{e}");
    // The same through the file reader.
    let p = temp("mcap");
    std::fs::write(&p, &b).unwrap();
    let e = read_bag(&p).unwrap_err().to_string();
    let _ = std::fs::remove_file(&p);
    assert!(e.contains("length exceeds limit: `200000000`"), "{e}");
}

/// `/tf_static` chains are followed by a lookup per step (was a linear search per step:
/// quadratic in a long hostile `/tf_static`). A chain of 50,000 unit translations, listed root
/// first so a search would scan the whole list per step, ends at the root 50,000 m away; the
/// first transform of a child frame wins, with or without a leading `/`.
#[test]
fn long_tf_static_chain_reaches_its_root() {
    use landfix_ros::mount::Mount;
    use landfix_ros::msgs::Transform;
    let n = 50_000;
    let mut tf: Vec<Transform> = (0..n)
        .map(|i| Transform {
            parent: format!("f{i}"),
            child: format!("/f{}", i + 1),
            translation_m: [1.0, 0.0, 0.0],
            rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        })
        .collect();
    // A later transform of the same child is ignored.
    tf.push(Transform {
        parent: "elsewhere".into(),
        child: format!("f{n}"),
        translation_m: [0.0, 5.0, 0.0],
        rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
    });
    let (m, root) = Mount::from_tf(&tf, &format!("f{n}"), None).unwrap();
    assert_eq!(root, "f0");
    assert_eq!(m.lever_arm_m, [n as f64, 0.0, 0.0]);
    let (m, reached) = Mount::from_tf(&tf, &format!("f{n}"), Some("/f10")).unwrap();
    assert_eq!(reached, "f10");
    assert_eq!(m.lever_arm_m, [(n - 10) as f64, 0.0, 0.0]);
}

/// Found by fuzzing `ros2_mcap_bag` (2026-12-18, after 32,338 executions;
/// `fuzz/regressions/ros2_mcap_bag/attachment-shorter-than-its-crc`): `mcap` 0.26's attachment
/// parser slices past a record shorter than its header + CRC and panics. Attachments are now
/// skipped unparsed (a bag's messages never need them).
#[test]
fn bug_short_attachment_record_is_skipped_not_parsed() {
    let mut b = b"\x89MCAP0\r\n\x01\x0c\0\0\0\0\0\0\0\x04\0\0\0ros2\0\0\0\0".to_vec();
    // Attachment (op 0x09) of 32 bytes: log and create time, empty name and media type, data
    // length 0, and no room left for the CRC (the parser sliced body[32..28]).
    b.push(0x09);
    b.extend(32u64.to_le_bytes());
    b.extend([0u8; 32]);
    // Data end (op 0x0f, CRC 0 = not checked), footer (op 0x02, no summary), magic.
    b.push(0x0f);
    b.extend(4u64.to_le_bytes());
    b.extend([0u8; 4]);
    b.push(0x02);
    b.extend(20u64.to_le_bytes());
    b.extend([0u8; 20]);
    b.extend(b"\x89MCAP0\r\n");
    let bag = read_bag_bytes("attachment.mcap", &b).unwrap();
    assert!(bag.topics.is_empty() && bag.messages.is_empty());
    // The fuzzer's own input reads without a panic too (Ok or a typed error).
    let found = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/regressions/ros2_mcap_bag/attachment-shorter-than-its-crc"),
    )
    .unwrap();
    if let Err(e) = read_bag_bytes("found.mcap", &found) {
        assert!(!e.to_string().is_empty());
    }
}

/// Found by fuzzing `ros2_mcap_bag` (2026-12-18, after 399,248 executions;
/// `fuzz/regressions/ros2_mcap_bag/chunk-record-longer-than-its-chunk`): in an uncompressed
/// chunk, `mcap` 0.26 subtracted a record's claimed length from the chunk's bytes left without
/// a check (overflow panic in debug builds, a walk past the chunk in release). Chunks are now
/// taken apart by the shared walker (`landfix_proto::mcap`) and walked with every length checked.
#[test]
fn bug_record_longer_than_its_uncompressed_chunk_is_refused() {
    let good = ros2_mcap_with(None, true);
    // The first chunk (op 0x06) after the magic and the header record.
    let hdr_len = u64::from_le_bytes(good[9..17].try_into().unwrap()) as usize;
    let chunk_at = 8 + 9 + hdr_len;
    assert_eq!(good[chunk_at], 0x06);
    // Chunk body: start, end time, uncompressed size, CRC, compression "" (u32 0), records
    // length, then the records; the first inner record's length is 9 bytes into them.
    let body = chunk_at + 9;
    let records = body + 8 + 8 + 8 + 4 + 4 + 8;
    let mut b = good.clone();
    b[records + 1..records + 9].copy_from_slice(&(1u64 << 40).to_le_bytes());
    // The CRC would catch it first: 0 = not checked, as the fuzzer's input has it.
    b[body + 24..body + 28].fill(0);
    let e = read_bag_bytes("chunk.mcap", &b).unwrap_err().to_string();
    assert!(e.contains("runs past the chunk"), "{e}");
    let found = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/regressions/ros2_mcap_bag/chunk-record-longer-than-its-chunk"),
    )
    .unwrap();
    if let Err(e) = read_bag_bytes("found.mcap", &found) {
        assert!(!e.to_string().is_empty());
    }
}
