//! ROS 1 bags (format 2.0) through the `rosbag` crate (newpavlov/rosbag-rs: the maintained Rust
//! reader, memory-mapped, bz2 and lz4 chunks).
//!
//! `rosbag` trusts the file in two places: it slices the chunk section by the header's
//! `index_pos` (a bag that was never closed has 0 there, a cut-off one a position past the end:
//! both would panic), and it reserves a chunk's claimed uncompressed `size` before
//! decompressing. [`prescan`] therefore walks the record framing first, reading only headers,
//! and refuses such files with the byte offset, before `rosbag` sees them.

use crate::bag::Collector;
use crate::wire::Encoding;
use crate::{MAX_CHUNK_BYTES, RosError};
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
/// Largest record header accepted (a connection header carries the full message definition).
const MAX_HEADER_BYTES: u32 = 16 << 20;
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;

/// One record's header fields (name → value).
type Fields = HashMap<String, Vec<u8>>;

fn parse_fields(h: &[u8]) -> Option<Fields> {
    let mut out = Fields::new();
    let mut p = 0usize;
    while p < h.len() {
        let n = u32::from_le_bytes(h.get(p..p + 4)?.try_into().ok()?) as usize;
        let f = h.get(p + 4..(p + 4).checked_add(n)?)?;
        let eq = f.iter().position(|&b| b == b'=')?;
        out.insert(
            String::from_utf8_lossy(&f[..eq]).into_owned(),
            f[eq + 1..].to_vec(),
        );
        p += 4 + n;
    }
    Some(out)
}

fn le_u32(b: &[u8]) -> Option<u32> {
    Some(u32::from_le_bytes(b.try_into().ok()?))
}

/// Check the framing from the bag header to `index_pos` (every record's lengths inside the
/// file, every chunk's `size` bounded) without reading record data.
fn prescan(path: &Path, c: &Collector) -> Result<(), RosError> {
    let io = |source| RosError::Io {
        path: c.path().to_string(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    let mut r = BufReader::new(f);
    let mut magic = [0u8; 13];
    if r.read_exact(&mut magic).is_err() || magic != MAGIC {
        return Err(c.corrupt("not a ROS 1 bag v2.0 (bad version line)"));
    }
    let mut pos = MAGIC.len() as u64;
    let mut index_pos = None;
    let mut end = len;
    while pos < end {
        let at = pos;
        let cut = |what: &str| c.corrupt(format!("record at byte {at}: {what}"));
        let mut b4 = [0u8; 4];
        r.read_exact(&mut b4)
            .map_err(|_| cut("header length cut off"))?;
        let hlen = u32::from_le_bytes(b4);
        if hlen > MAX_HEADER_BYTES || u64::from(hlen) + 8 > end - pos {
            return Err(cut(&format!("header of {hlen} bytes, {} left", end - pos)));
        }
        let mut h = vec![0u8; hlen as usize];
        r.read_exact(&mut h).map_err(|_| cut("header cut off"))?;
        let fields = parse_fields(&h).ok_or_else(|| cut("malformed header fields"))?;
        r.read_exact(&mut b4)
            .map_err(|_| cut("data length cut off"))?;
        let dlen = u64::from(u32::from_le_bytes(b4));
        pos += 8 + u64::from(hlen);
        if dlen > end - pos {
            return Err(cut(&format!(
                "data of {dlen} bytes, {} left (file cut off?)",
                end - pos
            )));
        }
        let op = fields.get("op").and_then(|v| v.first().copied());
        match op {
            Some(OP_BAG_HEADER) if index_pos.is_none() => {
                let ip = fields
                    .get("index_pos")
                    .and_then(|v| Some(u64::from_le_bytes(v.as_slice().try_into().ok()?)))
                    .ok_or_else(|| cut("bag header without index_pos"))?;
                if ip == 0 {
                    return Err(c.corrupt(
                        "the bag was never closed (no index; `rosbag reindex` repairs it)",
                    ));
                }
                if ip < pos + dlen || ip > len {
                    return Err(c.corrupt(format!(
                        "index position {ip} outside the file's {len} bytes (file cut off?)"
                    )));
                }
                index_pos = Some(ip);
                end = ip;
            }
            Some(OP_BAG_HEADER) => return Err(cut("second bag header")),
            None => return Err(cut("record without op")),
            _ if index_pos.is_none() => return Err(cut("first record is not the bag header")),
            Some(OP_CHUNK) => {
                let size = fields.get("size").and_then(|v| le_u32(v));
                if size.is_none_or(|s| u64::from(s) > MAX_CHUNK_BYTES) {
                    return Err(cut(&format!(
                        "chunk size {size:?} (missing or beyond {MAX_CHUNK_BYTES} bytes)"
                    )));
                }
            }
            _ => {}
        }
        r.seek(SeekFrom::Current(dlen as i64)).map_err(io)?;
        pos += dlen;
    }
    if index_pos.is_none() {
        return Err(c.corrupt("no bag header record"));
    }
    Ok(())
}

/// Read every chunk's connections and messages into `c`.
pub(crate) fn read(path: &Path, c: &mut Collector) -> Result<(), RosError> {
    prescan(path, c)?;
    let bag = rosbag::RosBag::new(path).map_err(|source| RosError::Io {
        path: c.path().to_string(),
        source,
    })?;
    let mut conn_topic: HashMap<u32, usize> = HashMap::new();
    for (k, rec) in bag.chunk_records().enumerate() {
        let rec = rec.map_err(|e| c.corrupt(format!("chunk-section record {k}: {e}")))?;
        let rosbag::ChunkRecord::Chunk(chunk) = rec else {
            continue;
        };
        for m in chunk.messages() {
            match m.map_err(|e| c.corrupt(format!("chunk {k}: {e}")))? {
                rosbag::MessageRecord::Connection(conn) => {
                    let i = c.topic(conn.topic, conn.tp)?;
                    conn_topic.insert(conn.id, i);
                }
                rosbag::MessageRecord::MessageData(msg) => {
                    let Some(&i) = conn_topic.get(&msg.conn_id) else {
                        return Err(c.corrupt(format!(
                            "chunk {k}: message on undeclared connection {}",
                            msg.conn_id
                        )));
                    };
                    // ≤ 2^32 s · 1e9 fits i64 only up to year 2262; later stamps saturate.
                    let t = i64::try_from(msg.time).unwrap_or(i64::MAX);
                    c.message(i, t, msg.data, Encoding::Ros1);
                }
            }
        }
    }
    Ok(())
}
