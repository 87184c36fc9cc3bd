// The fuzz targets' bodies, one function per target, shared by the fuzz binaries (each
// `fuzz_targets/<target>.rs` calls `harness::<target>`) and by `crates/landfix/tests/fuzz_corpora.rs`,
// which replays every committed corpus, seed and regression input through the same checks on
// every `cargo test`: CI runs the corpora without building the instrumented fuzz binaries; the
// fuzzing itself is `.ci/fuzz-smoke` (seconds per target) and `.ci/fuzz-campaign` (minutes).
#![allow(dead_code)] // each fuzz binary uses one function

use landfix_core::Sample;
use landfix_core::config::Config;
use landfix_io::config::DaemonConfig;
use landfix_proto::can::CanFrame;
use landfix_proto::can::dbc::{SignalDecoder, SignalEncoder};
use landfix_proto::detect::{detect_among, evidence};
use landfix_proto::xsens::LegacyConfig;
use landfix_proto::{DecoderOptions, Format, FormatChoice, Message, StreamDecoder};
use landfix_ros::msgs::{MsgType, decode};
use landfix_ros::wire::Encoding;
use landfix_ros::{RosConfig, read_bag_bytes};

/// One fuzz target's body.
pub type Body = fn(&[u8]);

/// Every target, by name (the folder names under corpus/, seeds/, regressions/).
pub const TARGETS: [(&str, Body); 21] = [
    ("novatel", novatel),
    ("nmea", nmea),
    ("ubx", ubx),
    ("kvh_ascii", kvh_ascii),
    ("kvh_binary", kvh_binary),
    ("xsens", xsens),
    ("candump", candump),
    ("slcan", slcan),
    ("jsonl_sample", jsonl_sample),
    ("config_core", config_core),
    ("config_daemon", config_daemon),
    ("sidecar", sidecar),
    ("dbc", dbc),
    ("detect", detect),
    ("mcap_replay", mcap_replay),
    ("ros1_bag", ros1_bag),
    ("ros2_mcap_bag", ros2_mcap_bag),
    ("ros2_sqlite_bag", ros2_sqlite_bag),
    ("ros_msgs", ros_msgs),
    ("ros2_bag_dir", ros2_bag_dir),
    ("capture", capture),
];

/// Byte-stream framers: decode the input whole and in chunks chosen by the input itself, and
/// check the framer's promises — no panic, identical messages and statistics whatever the
/// chunking, and every byte accounted for as frame, skipped, terminator or pending.
pub fn byte_stream(format: Format, opts: DecoderOptions, data: &[u8]) {
    let mut whole = StreamDecoder::with_options(format, opts);
    let mut a: Vec<Message> = Vec::new();
    whole.feed(data, &mut |m| a.push(m));
    let pending_whole = whole.pending_bytes();

    // Chunk sizes 1..=64 taken from the data bytes themselves.
    let mut chunked = StreamDecoder::with_options(format, opts);
    let mut b: Vec<Message> = Vec::new();
    let mut i = 0;
    let mut k = 0;
    while i < data.len() {
        let n = (usize::from(data[k % data.len()]) % 64 + 1).min(data.len() - i);
        chunked.feed(&data[i..i + n], &mut |m| b.push(m));
        i += n;
        k += 1;
    }
    // Compare as text: a CRC-valid frame may carry NaN floats, and NaN != NaN.
    assert_eq!(
        format!("{a:?}"),
        format!("{b:?}"),
        "chunking changed the messages"
    );
    assert_eq!(
        whole.stats(),
        chunked.stats(),
        "chunking changed the statistics"
    );
    assert_eq!(pending_whole, chunked.pending_bytes());
    let s = whole.stats();
    assert!(s.bytes_skipped as usize + pending_whole <= data.len());
    // End of stream: recovering the held-back tail must also be chunking-independent.
    whole.finish(&mut |m| a.push(m));
    chunked.finish(&mut |m| b.push(m));
    assert_eq!(
        format!("{a:?}"),
        format!("{b:?}"),
        "finish changed differently"
    );
    let (sa, sb) = (whole.stats(), chunked.stats());
    assert_eq!(sa, sb);
    assert_eq!(whole.pending_bytes(), 0);
    assert!(sa.bytes_skipped as usize <= data.len());
    assert!(
        a.len() as u64 >= sa.frames,
        "every frame yields at least one message"
    );
    // Serialising every message must work (the CLI prints them as JSON).
    for m in &a {
        let _ = format!("{m:?}");
        let _ = m.type_name();
    }
}

/// The Novatel framer + decoder.
pub fn novatel(data: &[u8]) {
    byte_stream(Format::Novatel, DecoderOptions::default(), data);
}

/// The Nmea framer + decoder.
pub fn nmea(data: &[u8]) {
    byte_stream(Format::Nmea, DecoderOptions::default(), data);
}

/// The Ubx framer + decoder.
pub fn ubx(data: &[u8]) {
    byte_stream(Format::Ubx, DecoderOptions::default(), data);
}

/// The KvhAscii framer + decoder.
pub fn kvh_ascii(data: &[u8]) {
    byte_stream(Format::KvhAscii, DecoderOptions::default(), data);
}

/// The KvhBinary framer + decoder.
pub fn kvh_binary(data: &[u8]) {
    byte_stream(Format::KvhBinary, DecoderOptions::default(), data);
}

/// The Candump framer + decoder.
pub fn candump(data: &[u8]) {
    byte_stream(Format::Candump, DecoderOptions::default(), data);
}

/// The Slcan framer + decoder.
pub fn slcan(data: &[u8]) {
    byte_stream(Format::Slcan, DecoderOptions::default(), data);
}

/// Fuzz the Xsens Xbus framer and decoders (MTData2, and legacy MTData with a layout taken
/// from the first 6 input bytes).
pub fn xsens(data: &[u8]) {
    byte_stream(Format::Xsens, DecoderOptions::default(), data);
    if data.len() >= 6 {
        let cfg = LegacyConfig {
            output_mode: u16::from_be_bytes([data[0], data[1]]),
            output_settings: u32::from_be_bytes([data[2], data[3], data[4], data[5]]),
        };
        let opts = DecoderOptions {
            xsens_legacy: cfg,
            ..DecoderOptions::default()
        };
        byte_stream(Format::Xsens, opts, &data[6..]);
    }
}

/// Fuzz the JSON Lines sample parser (`replay` input): every line of the input through
/// `serde_json` into `landfix_core::Sample`; no panic, the checks run, a finite sample
/// round-trips.
pub fn jsonl_sample(data: &[u8]) {
    for line in data.split(|&b| b == b'\n') {
        let Ok(text) = std::str::from_utf8(line) else {
            continue;
        };
        let Ok(s) = serde_json::from_str::<Sample>(text) else {
            continue;
        };
        let finite = s.is_finite();
        let _ = s.is_plausible();
        let _ = s.data.kind();
        if finite {
            let back = serde_json::to_string(&s).expect("a finite sample serialises");
            let again: Sample = serde_json::from_str(&back).expect("and parses back");
            assert_eq!(
                format!("{again:?}"),
                format!("{s:?}"),
                "round trip changed it"
            );
        }
    }
}

/// Fuzz the estimator configuration: TOML → `landfix_core::config::Config` → `validate`, and a
/// validated config builds an engine. No panic.
pub fn config_core(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = Config::from_toml_str(text)
        && c.validate().is_ok()
    {
        let _ = landfix_core::engine::Engine::new(&c);
    }
}

/// Fuzz the daemon configuration: TOML → `landfix_io::config::DaemonConfig` → `validate`, and
/// the estimator table of a valid one. No panic.
///
/// A file that validates is one `landfix run` can start from: every period converts to a
/// `Duration` (a 1e300 s heartbeat panics that conversion), every queue is within
/// [`landfix_io::config::MAX_QUEUE`] (allocated up front), every serial format parses and every
/// gyro sign is ±1; the files it names ([`DaemonConfig::input_files`]) are listed without panic.
pub fn config_daemon(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(c) = DaemonConfig::from_toml_str(text) else {
        return;
    };
    assert!(c.validate().is_ok(), "from_toml_str validates");
    let _ = landfix_io::pipeline::estimator_config(&c);
    let _ = c.input_files(std::path::Path::new("base"));
    let period = |what: &str, s: f64| {
        assert!(
            std::time::Duration::try_from_secs_f64(s).is_ok(),
            "{what} = {s} passed validation but is no duration"
        );
    };
    period("udp.heartbeat_s", c.udp.heartbeat_s);
    c.record
        .iter()
        .for_each(|r| period("record.flush_s", r.flush_s));
    c.state
        .iter()
        .for_each(|s| period("state.save_every_s", s.save_every_s));
    for d in &c.serial {
        period("serial.timeout_s", d.timeout_s);
        period("serial.latency_s", d.latency_s);
        period("serial.batch_s", d.batch_s);
        d.sample_period_s
            .iter()
            .for_each(|&p| period("serial.sample_period_s", p));
        assert!(d.format.parse::<Format>().is_ok(), "format {:?}", d.format);
        assert!(
            d.gyro_sign == 1.0 || d.gyro_sign == -1.0,
            "gyro_sign {}",
            d.gyro_sign
        );
        assert!(d.baud > 0);
    }
    for d in &c.can {
        period("can.timeout_s", d.timeout_s);
        period("can.latency_s", d.latency_s);
        assert!(d.log_rate.is_finite() && d.log_rate >= 0.0);
    }
    let max = landfix_io::config::MAX_QUEUE as usize;
    assert!((1..=max).contains(&c.queues.estimator) && (1..=max).contains(&c.queues.recorder));
    assert!(c.udp.rate_hz.is_finite() && c.udp.rate_hz > 0.0);
}

/// Fuzz the arrival sidecar parser: the first 4 bytes (LE, modulo 2²⁰) are the capture's length,
/// the rest the sidecar's text. A sidecar that parses covers the capture exactly — reads in file
/// order, contiguous, non-empty, from byte 0 to the end — with arrival times that never step
/// back; anything else is an error. No panic.
pub fn sidecar(data: &[u8]) {
    if data.len() < 4 {
        return;
    }
    let file_len = (u32::from_le_bytes([data[0], data[1], data[2], data[3]]) % (1 << 20)) as usize;
    let Ok(text) = std::str::from_utf8(&data[4..]) else {
        return;
    };
    let Ok(s) = landfix_io::sidecar::parse(text, file_len, "fuzz") else {
        return;
    };
    if file_len == 0 {
        assert!(s.reads.is_empty(), "an empty capture has no reads");
        return;
    }
    assert!(!s.reads.is_empty(), "a {file_len} B capture with no reads");
    assert_eq!(s.reads[0].start, 0, "the first read starts at byte 0");
    assert_eq!(
        s.reads.last().unwrap().end,
        file_len,
        "the last read ends the file"
    );
    for r in &s.reads {
        assert!(r.start < r.end, "empty read {r:?}");
    }
    for w in s.reads.windows(2) {
        assert_eq!(w[0].end, w[1].start, "contiguous: {w:?}");
        assert!(
            w[0].t_arrival_ns <= w[1].t_arrival_ns,
            "time steps back: {w:?}"
        );
    }
}

/// Fuzz the DBC loader: every (message, signal) of a parsed DBC (at most 32) through
/// `SignalDecoder` / `SignalEncoder`; frames made of the input bytes decode to finite values or
/// to an error — never a non-finite value, never a panic.
pub fn dbc(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(dbc) = can_dbc::Dbc::try_from(text) else {
        return;
    };
    let mut payload = [0u8; 8];
    for (i, b) in data.iter().rev().take(8).enumerate() {
        payload[i] = *b;
    }
    let pairs = dbc
        .messages
        .iter()
        .flat_map(|m| {
            m.signals
                .iter()
                .map(move |s| (m.name.clone(), s.name.clone()))
        })
        .take(32);
    for (m, s) in pairs {
        if let Ok(mut d) = SignalDecoder::from_dbc_str(text, &m, &s) {
            let f = CanFrame::new(d.message_id(), false, &payload);
            if let Some(v) = d.decode(&f) {
                assert!(v.is_finite(), "{m}.{s}: decode gave {v}");
            }
            if let Ok(v) = d.decode_checked(&f) {
                assert!(v.is_finite(), "{m}.{s}: decode_checked gave {v}");
            }
        }
        if let Ok(mut e) = SignalEncoder::from_dbc_str(text, &m, &s) {
            let _ = e.encode(f64::from(payload[0]));
        }
    }
}

/// Fuzz `landfix decode --format auto` detection: no panic; a detected format has the evidence
/// the rule asks for; detection is deterministic.
pub fn detect(data: &[u8]) {
    let r = FormatChoice::Auto.resolve_checked(data);
    assert_eq!(r, detect_among(data, &Format::ALL));
    if let Ok(f) = r {
        let n = data.len().min(landfix_proto::detect::DETECT_PREFIX_BYTES);
        let e = evidence(&data[..n], f);
        assert!(e.qualifies(), "{f} detected without evidence: {e:?}");
    } else {
        let _ = r.unwrap_err().to_string();
    }
    let _ = FormatChoice::Kvh.resolve_checked(data);
}

/// Fuzz the MCAP replay reader (hardened in landfix-io/src/mcap_replay.rs): the input bytes as a
/// recording; a readable one is replayed. No panic, no runaway allocation (run with -rss_limit_mb).
pub fn mcap_replay(data: &[u8]) {
    if let Ok(rec) = landfix_io::mcap_replay::read_recording_bytes(data) {
        let _ = landfix_io::mcap_replay::replay_recording(&rec);
    }
}

/// A ROS bag from bytes (`landfix_ros::read_bag_bytes`, the readers `landfix replay BAG` uses)
/// and, when it reads, its samples as `replay` makes them (default `[ros]` table) and the
/// estimator configuration for them. No panic; every error is a typed `RosError` with a message;
/// the bag's bookkeeping is consistent and the samples come sorted by arrival.
fn ros_bag(data: &[u8], name: &str) {
    check_bag(read_bag_bytes(name, data));
}

/// The checks of [`ros_bag`] on a bag read any way.
fn check_bag(bag: Result<landfix_ros::Bag, landfix_ros::RosError>) {
    let bag = match bag {
        Ok(b) => b,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            // Values echoed in errors are cut (README: to 80 characters); the paths and the
            // fixed text around them stay short.
            assert!(
                e.to_string().len() < 2048,
                "{} characters",
                e.to_string().len()
            );
            return;
        }
    };
    let counted: u64 = bag.topics.iter().map(|t| t.count).sum();
    assert!(bag.messages.len() as u64 + bag.undecodable <= counted);
    assert_eq!(bag.undecodable > 0, bag.first_undecodable.is_some());
    for m in &bag.messages {
        let t = &bag.topics[m.topic];
        assert!(t.msg_type.is_some(), "decoded a message of {}", t.type_name);
    }
    let _ = bag.topic_list();
    let Ok(rs) = landfix_ros::to_samples(&bag, &RosConfig::default()) else {
        return;
    };
    assert!(
        rs.samples
            .windows(2)
            .all(|w| { w[0].t_arrival_s.total_cmp(&w[1].t_arrival_s).is_le() }),
        "samples not sorted by arrival"
    );
    // At most two samples per message, and the one start heading of a bag without GNSS and
    // IMU orientation (said in a note).
    let start = rs.notes.iter().any(|n| n.contains("starts at yaw 0"));
    assert!(rs.samples.len() <= 2 * bag.messages.len() + usize::from(start));
    let cfg = landfix_ros::engine_config(&landfix_core::config::Config::default(), &rs);
    // A datum from a garbage fix is refused by validation, not used.
    let _ = landfix_core::engine::Engine::new(&cfg);
}

/// Fuzz the ROS 1 bag reader (`landfix-ros/src/ros1.rs`) from bytes to samples.
pub fn ros1_bag(data: &[u8]) {
    ros_bag(data, "fuzz.bag");
}

/// Fuzz the rosbag2 MCAP reader (`landfix-ros/src/ros2_mcap.rs`) from bytes to samples.
pub fn ros2_mcap_bag(data: &[u8]) {
    ros_bag(data, "fuzz.mcap");
}

/// Fuzz the rosbag2 sqlite reader (`landfix-ros/src/ros2_sqlite.rs`, the database image
/// deserialised in memory) from bytes to samples.
pub fn ros2_sqlite_bag(data: &[u8]) {
    ros_bag(data, "fuzz.db3");
}

/// Fuzz ROS 2 bag directories (`landfix_ros::read_bag` of a directory: `metadata.yaml`, its
/// storage file list, split bags): the input is `metadata.yaml`, a NUL byte, then storage
/// bytes; the byte after the NUL picks the storage file's name (`bag_0.db3`, `bag_0.mcap`,
/// `bag_0.bag`, or no file) and the rest is its content. Written to a fresh directory of this
/// process under the temporary directory, then read as `landfix replay DIR` does, with the
/// checks of [`ros_bag`].
pub fn ros2_bag_dir(data: &[u8]) {
    let (meta, storage) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let dir = std::env::temp_dir().join(format!("landfix-fuzz-bag-dir-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temporary bag directory");
    std::fs::write(dir.join("metadata.yaml"), meta).expect("metadata.yaml");
    if let Some((&pick, content)) = storage.split_first() {
        let names = ["bag_0.db3", "bag_0.mcap", "bag_0.bag"];
        if let Some(n) = names.get(usize::from(pick % 4)) {
            std::fs::write(dir.join(n), content).expect("storage file");
        }
    }
    check_bag(landfix_ros::read_bag(&dir));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Fuzz the ROS message decoders (`landfix-ros/src/msgs.rs` over `wire.rs`): the first byte
/// picks the type (6) and the serialisation (ROS 1 or CDR), the rest is the message. No panic,
/// an error is a typed `RosError::Message`, and a message that decodes does not decode with
/// bytes appended (a message is consumed exactly: trailing bytes mean another type).
pub fn ros_msgs(data: &[u8]) {
    const TYPES: [MsgType; 6] = MsgType::ALL;
    let Some((&sel, msg)) = data.split_first() else {
        return;
    };
    let ty = TYPES[usize::from(sel % 6)];
    let enc = if sel % 12 < 6 {
        Encoding::Ros1
    } else {
        Encoding::Cdr
    };
    match decode(ty, msg, enc) {
        Ok(m) => {
            let longer = [msg, &[0xA5; 8][..]].concat();
            let again = decode(ty, &longer, enc);
            assert!(again.is_err(), "{m:?} decoded with 8 bytes appended");
        }
        Err(e) => assert!(
            matches!(e, landfix_ros::RosError::Message(_)),
            "not a message error: {e:?}"
        ),
    }
}

/// Fuzz raw captures through the device source (`landfix_io::capture`, what `replay --devices`
/// runs): byte 0 picks the format (six serial formats, a candump log), byte 1 the read size and
/// whether the part before the first NUL is the capture's arrival sidecar; the rest is the
/// capture. No panic; a replay that succeeds gives bit-identical solutions however the capture
/// is cut into reads when the devices' own time dates it (no sidecar); with a sidecar, the
/// capture and the sidecar replay the same twice (deterministic).
pub fn capture(data: &[u8]) {
    use landfix_io::capture::{CaptureOptions, replay_captures};
    const FORMATS: [&str; 7] = [
        "novatel",
        "nmea",
        "ubx",
        "kvh-binary",
        "kvh-ascii",
        "xsens",
        "candump",
    ];
    let [sel, flags, rest @ ..] = data else {
        return;
    };
    let format = FORMATS[usize::from(sel % 7)];
    let with_sidecar = flags & 1 == 1;
    let (side, bytes) = match (with_sidecar, rest.iter().position(|&b| b == 0)) {
        (true, Some(i)) => (Some(&rest[..i]), &rest[i + 1..]),
        _ => (None, rest),
    };
    let dir = std::env::temp_dir().join(format!("landfix-fuzz-capture-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temporary capture directory");
    let toml = if format == "candump" {
        std::fs::write(
            dir.join("v.dbc"),
            landfix_proto::can::dbc::LANDFIX_VEHICLE_DBC,
        )
        .expect("dbc");
        "[[can]]\nname = \"odo\"\nsource = \"candump_log\"\nfile = \"c.log\"\ndbc = \"v.dbc\"\n\
         message = \"VEHICLE_SPEED\"\nsignal = \"SPEED\"\n"
            .to_string()
    } else {
        format!("[[serial]]\nname = \"x\"\nfile = \"c.log\"\nformat = \"{format}\"\n")
    };
    std::fs::write(dir.join("c.log"), bytes).expect("capture");
    if let Some(s) = side {
        std::fs::write(dir.join("c.arrivals.csv"), s).expect("sidecar");
    }
    let cfg = DaemonConfig::from_toml_str(&toml).expect("the harness's own config");
    let run = |read_bytes: usize| {
        let opts = CaptureOptions {
            read_bytes,
            split_rows_bytes: 0,
        };
        let mut sols = Vec::new();
        let r = replay_captures(&cfg, &dir, &opts, &mut |s| {
            sols.push(*s);
            Ok(())
        });
        r.map(|r| (r.samples, sols)).map_err(|e| e.to_string())
    };
    let a = run(0);
    let b = run(if side.is_some() {
        0
    } else {
        usize::from(flags >> 1) + 1
    });
    match (&a, &b) {
        (Ok((na, sa)), Ok((nb, sb))) => {
            assert_eq!(na, nb, "samples differ with the read size");
            assert_eq!(
                sa.len(),
                sb.len(),
                "solution counts differ with the read size"
            );
            for (x, y) in sa.iter().zip(sb) {
                assert!(
                    landfix_io::mcap_replay::solutions_bit_equal(x, y),
                    "solutions differ with the read size"
                );
            }
        }
        (Err(x), Err(y)) => assert_eq!(x, y),
        _ => panic!(
            "one cut replays, the other not: {:?} / {:?}",
            a.is_ok(),
            b.is_ok()
        ),
    }
    let _ = std::fs::remove_dir_all(&dir);
}
