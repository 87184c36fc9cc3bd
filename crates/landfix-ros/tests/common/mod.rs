//! Bag writers shared by the integration tests (moved intact from `in_memory.rs`): a minimal
//! ROS 1 bag writer, `mcap`'s writer, SQLite through `rusqlite`, ROS 1 and CDR message
//! encoders.
#![allow(dead_code)]

use landfix_ros::msgs::MsgType;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

/// A message serialiser: ROS 1 (packed, little-endian) or CDR (little-endian, aligned from
/// the end of the 4-byte encapsulation header, strings with their NUL).
pub struct W {
    pub b: Vec<u8>,
    pub cdr: bool,
}

impl W {
    pub fn new(cdr: bool) -> Self {
        Self {
            b: if cdr { vec![0, 1, 0, 0] } else { Vec::new() },
            cdr,
        }
    }
    pub fn align(&mut self, n: usize) {
        if self.cdr {
            while !(self.b.len() - 4).is_multiple_of(n) {
                self.b.push(0);
            }
        }
    }
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.b.push(v);
        self
    }
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.align(2);
        self.b.extend(v.to_le_bytes());
        self
    }
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.b.extend(v.to_le_bytes());
        self
    }
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        for x in v {
            self.align(8);
            self.b.extend(x.to_le_bytes());
        }
        self
    }
    pub fn string(&mut self, s: &str) -> &mut Self {
        if self.cdr {
            self.u32(s.len() as u32 + 1);
            self.b.extend(s.as_bytes());
            self.b.push(0);
        } else {
            self.u32(s.len() as u32);
            self.b.extend(s.as_bytes());
        }
        self
    }
    pub fn header(&mut self, stamp_ns: i64, frame: &str) -> &mut Self {
        if !self.cdr {
            self.u32(7); // seq
        }
        self.u32((stamp_ns / 1_000_000_000) as u32)
            .u32((stamp_ns % 1_000_000_000) as u32)
            .string(frame)
    }
}

pub const T0_NS: i64 = 1_766_000_000_000_000_000;

/// One message of type `ty` at `stamp_ns`, `k` varying its values.
pub fn encode(ty: MsgType, stamp_ns: i64, k: f64, cdr: bool) -> Vec<u8> {
    let mut w = W::new(cdr);
    let cov9 = [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.04];
    match ty {
        MsgType::Imu => {
            w.header(stamp_ns, "imu_link")
                .f64s(&[0.0, 0.0, (0.1 * k).sin(), (0.1 * k).cos()])
                .f64s(&cov9)
                .f64s(&[0.001, -0.002, 0.05 + 0.01 * k])
                .f64s(&cov9)
                .f64s(&[0.2, 0.01, 9.81])
                .f64s(&cov9);
        }
        MsgType::NavSatFix => {
            w.header(stamp_ns, "gps")
                .u8(0) // status: fix
                .u16(1) // service: GPS
                .f64s(&[48.137 + 1e-6 * k, 11.575, 520.0])
                .f64s(&cov9)
                .u8(2);
        }
        MsgType::Odometry => {
            w.header(stamp_ns, "odom")
                .string("base_link")
                .f64s(&[k, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
                .f64s(&[0.0; 36])
                .f64s(&[1.5 + 0.1 * k, 0.0, 0.0, 0.0, 0.0, 0.05])
                .f64s(&[0.0; 36]);
        }
        MsgType::TwistStamped | MsgType::TwistWithCovarianceStamped => {
            w.header(stamp_ns, "base_link")
                .f64s(&[1.5, 0.0, 0.0, 0.0, 0.0, 0.05]);
            if ty == MsgType::TwistWithCovarianceStamped {
                w.f64s(&[0.0; 36]);
            }
        }
        MsgType::TfMessage => {
            w.u32(1)
                .header(stamp_ns, "base_link")
                .string("imu_link")
                .f64s(&[0.1, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0]);
        }
    }
    w.b
}

/// The topics of the written bags: (name, ROS 1 type, type, count).
pub const TOPICS: [(&str, &str, MsgType, usize); 4] = [
    ("/tf_static", "tf2_msgs/TFMessage", MsgType::TfMessage, 1),
    ("/imu/data", "sensor_msgs/Imu", MsgType::Imu, 6),
    ("/odom", "nav_msgs/Odometry", MsgType::Odometry, 3),
    ("/fix", "sensor_msgs/NavSatFix", MsgType::NavSatFix, 2),
];

/// Every message of the written bags, in record order: (topic index, record time, payload).
pub fn messages(cdr: bool) -> Vec<(usize, i64, Vec<u8>)> {
    let mut out = Vec::new();
    for (i, (_, _, ty, n)) in TOPICS.iter().enumerate() {
        for k in 0..*n {
            let stamp = T0_NS + (k as i64) * 100_000_000 + (i as i64) * 1_000_000;
            out.push((i, stamp + 2_000_000, encode(*ty, stamp, k as f64, cdr)));
        }
    }
    out.sort_by_key(|m| m.1);
    out
}

/// A ROS 1 record: header fields and data, both length-prefixed.
pub fn record(fields: &[(&str, &[u8])], data: &[u8]) -> Vec<u8> {
    let mut h = Vec::new();
    for (k, v) in fields {
        h.extend((k.len() as u32 + 1 + v.len() as u32).to_le_bytes());
        h.extend(k.as_bytes());
        h.push(b'=');
        h.extend(*v);
    }
    let mut r = (h.len() as u32).to_le_bytes().to_vec();
    r.extend(h);
    r.extend((data.len() as u32).to_le_bytes());
    r.extend(data);
    r
}

pub fn connection(id: u32, topic: &str, ty: &str) -> Vec<u8> {
    let conn = record(
        &[
            ("topic", topic.as_bytes()),
            ("type", ty.as_bytes()),
            ("md5sum", &[b'0'; 32]),
            ("message_definition", b"# see the .msg"),
        ],
        &[],
    );
    // The connection header is the record's data: drop the empty data's length prefix and
    // the header's own, keep the fields.
    let fields = conn[4..conn.len() - 4].to_vec();
    record(
        &[
            ("op", &[0x07]),
            ("conn", &id.to_le_bytes()),
            ("topic", topic.as_bytes()),
        ],
        &fields,
    )
}

pub fn compress(compression: &str, raw: &[u8]) -> Vec<u8> {
    match compression {
        "bz2" => {
            let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::best());
            e.write_all(raw).unwrap();
            e.finish().unwrap()
        }
        "lz4" => {
            let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
            e.write_all(raw).unwrap();
            let (v, r) = e.finish();
            r.unwrap();
            v
        }
        _ => raw.to_vec(),
    }
}

/// A ROS 1 bag v2.0 of one chunk with `chunk` as its (uncompressed) records, compressed with
/// `compression` and claiming uncompressed `size` (the true size when `None`).
pub fn ros1_bag_of(compression: &str, chunk: &[u8], size: Option<u32>) -> Vec<u8> {
    let data = compress(compression, chunk);
    let size = size.unwrap_or(chunk.len() as u32);
    let chunk_rec = record(
        &[
            ("op", &[0x05]),
            ("compression", compression.as_bytes()),
            ("size", &size.to_le_bytes()),
        ],
        &data,
    );
    let head_len = |ip: u64| {
        record(
            &[
                ("op", &[0x03]),
                ("index_pos", &ip.to_le_bytes()),
                ("conn_count", &4u32.to_le_bytes()),
                ("chunk_count", &1u32.to_le_bytes()),
            ],
            &[],
        )
    };
    let magic = b"#ROSBAG V2.0\n";
    let ip = (magic.len() + head_len(0).len() + chunk_rec.len()) as u64;
    let mut b = magic.to_vec();
    b.extend(head_len(ip));
    b.extend(chunk_rec);
    // Index section: the connections again (what rosbag tools read; landfix does not need it).
    for (i, (t, ty, _, _)) in TOPICS.iter().enumerate() {
        b.extend(connection(i as u32, t, ty));
    }
    b
}

/// The chunk records of the written ROS 1 bag: connections, then messages in record order.
pub fn ros1_chunk() -> Vec<u8> {
    let mut c = Vec::new();
    for (i, (t, ty, _, _)) in TOPICS.iter().enumerate() {
        c.extend(connection(i as u32, t, ty));
    }
    for (i, t_ns, data) in messages(false) {
        let time = [
            ((t_ns / 1_000_000_000) as u32).to_le_bytes(),
            ((t_ns % 1_000_000_000) as u32).to_le_bytes(),
        ]
        .concat();
        c.extend(record(
            &[
                ("op", &[0x02]),
                ("conn", &(i as u32).to_le_bytes()),
                ("time", &time),
            ],
            &data,
        ));
    }
    c
}

pub fn ros1_bag(compression: &str) -> Vec<u8> {
    ros1_bag_of(compression, &ros1_chunk(), None)
}

/// A ROS 2 MCAP (profile `ros2`, `cdr`), unchunked: every message visible to a fuzzer.
pub fn ros2_mcap() -> Vec<u8> {
    ros2_mcap_with(None, false)
}

/// A ROS 2 MCAP written with `compression`, in chunks or not.
pub fn ros2_mcap_with(compression: Option<mcap::Compression>, chunks: bool) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library("landfix-ros tests")
        .compression(compression)
        .use_chunks(chunks)
        .create(&mut out)
        .unwrap();
    let mut ch = Vec::new();
    for (t, ty, _, _) in TOPICS {
        let ros2 = ty.replacen('/', "/msg/", 1);
        let s = w.add_schema(&ros2, "ros2msg", b"").unwrap();
        ch.push(w.add_channel(s, t, "cdr", &BTreeMap::new()).unwrap());
    }
    for (seq, (i, t_ns, data)) in messages(true).into_iter().enumerate() {
        let h = mcap::records::MessageHeader {
            channel_id: ch[i],
            sequence: seq as u32,
            log_time: t_ns as u64,
            publish_time: t_ns as u64,
        };
        w.write_to_known_channel(&h, &data).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

/// A ROS 2 sqlite3 bag (rosbag2's two tables), 512-byte pages to keep it small.
pub fn ros2_db3() -> Vec<u8> {
    let p = temp("db3");
    let db = rusqlite::Connection::open(&p).unwrap();
    db.execute_batch(
        "PRAGMA page_size = 512;
         CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
           serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
           timestamp INTEGER NOT NULL, data BLOB NOT NULL);",
    )
    .unwrap();
    for (i, (t, ty, _, _)) in TOPICS.iter().enumerate() {
        db.execute(
            "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
            rusqlite::params![i as i64 + 1, t, ty.replacen('/', "/msg/", 1)],
        )
        .unwrap();
    }
    for (i, t_ns, data) in messages(true) {
        db.execute(
            "INSERT INTO messages(topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
            rusqlite::params![i as i64 + 1, t_ns, data],
        )
        .unwrap();
    }
    drop(db);
    let b = std::fs::read(&p).unwrap();
    let _ = std::fs::remove_file(&p);
    b
}

pub fn temp(ext: &str) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    std::env::temp_dir().join(format!(
        "landfix-ros-in-memory-{}-{}.{ext}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ))
}

/// A `TwistStamped` at `stamp_ns` with forward speed `v_mps` and yaw rate `w_radps`.
pub fn twist(stamp_ns: i64, v_mps: f64, w_radps: f64, cdr: bool) -> Vec<u8> {
    let mut w = W::new(cdr);
    w.header(stamp_ns, "base_link")
        .f64s(&[v_mps, 0.0, 0.0, 0.0, 0.0, w_radps]);
    w.b
}

/// A ROS 2 MCAP (profile `ros2`, `cdr`) of `topics` (name, ROS 2 type) and `msgs` (topic
/// index, log time, payload), chunked with `compression` when given.
pub fn mcap_of(
    topics: &[(&str, &str)],
    msgs: &[(usize, i64, Vec<u8>)],
    compression: Option<mcap::Compression>,
) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(compression)
        .use_chunks(compression.is_some())
        .create(&mut out)
        .unwrap();
    let mut ch = Vec::new();
    for (t, ty) in topics {
        let s = w.add_schema(ty, "ros2msg", b"").unwrap();
        ch.push(w.add_channel(s, t, "cdr", &BTreeMap::new()).unwrap());
    }
    for (seq, (i, t_ns, data)) in msgs.iter().enumerate() {
        let h = mcap::records::MessageHeader {
            channel_id: ch[*i],
            sequence: seq as u32,
            log_time: *t_ns as u64,
            publish_time: *t_ns as u64,
        };
        w.write_to_known_channel(&h, data).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

/// A ROS 1 bag of `topics` (name, type) and `msgs` (connection, record time, payload), `per`
/// messages per chunk compressed with `compression` (connections in the first chunk).
pub fn ros1_of(
    topics: &[(&str, &str)],
    msgs: &[(u32, i64, Vec<u8>)],
    compression: &str,
    per: usize,
) -> Vec<u8> {
    let mut chunks: Vec<Vec<u8>> = Vec::new();
    let mut first = Vec::new();
    for (i, (t, ty)) in topics.iter().enumerate() {
        first.extend(connection(i as u32, t, ty));
    }
    let mut cur = first;
    for (k, (conn, t_ns, data)) in msgs.iter().enumerate() {
        let time = [
            ((t_ns / 1_000_000_000) as u32).to_le_bytes(),
            ((t_ns % 1_000_000_000) as u32).to_le_bytes(),
        ]
        .concat();
        cur.extend(record(
            &[
                ("op", &[0x02]),
                ("conn", &conn.to_le_bytes()),
                ("time", &time),
            ],
            data,
        ));
        if (k + 1) % per == 0 {
            chunks.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        chunks.push(cur);
    }
    let mut body = Vec::new();
    for c in &chunks {
        body.extend(record(
            &[
                ("op", &[0x05]),
                ("compression", compression.as_bytes()),
                ("size", &(c.len() as u32).to_le_bytes()),
            ],
            &compress(compression, c),
        ));
    }
    let head = |ip: u64| {
        record(
            &[
                ("op", &[0x03]),
                ("index_pos", &ip.to_le_bytes()),
                ("conn_count", &(topics.len() as u32).to_le_bytes()),
                ("chunk_count", &(chunks.len() as u32).to_le_bytes()),
            ],
            &[],
        )
    };
    let magic = b"#ROSBAG V2.0\n";
    let ip = (magic.len() + head(0).len() + body.len()) as u64;
    let mut b = magic.to_vec();
    b.extend(head(ip));
    b.extend(body);
    for (i, (t, ty)) in topics.iter().enumerate() {
        b.extend(connection(i as u32, t, ty));
    }
    b
}
