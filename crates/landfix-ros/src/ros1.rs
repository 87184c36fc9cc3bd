//! ROS 1 bags (format 2.0), read in one pass over any `Read + Seek` source: a file
//! ([`read`]) or bytes in memory ([`read_from`], what the fuzz target `ros1_bag` drives).
//!
//! The chunk section (from the bag header to its `index_pos`) is walked record by record; only
//! chunks are read (one at a time, decompressed: none / bz2 / lz4), index records are skipped
//! and the index section after `index_pos` is not needed. Every length is checked before it is
//! used: a record header (≤ [`MAX_HEADER_BYTES`]) and its data must lie inside the file, a chunk
//! (compressed and claimed uncompressed `size`) within [`MAX_CHUNK_BYTES`], and decompression
//! stops at the claimed size (a bz2 / lz4 bomb is refused, not inflated). Nothing is allocated
//! by a length field alone: buffers grow with the bytes actually read. A bag that was never
//! closed (`index_pos` 0) or is cut off says so with the byte offset.
//!
//! (Until 2026-12-18 this went through the `rosbag` crate, which only memory-maps a path,
//! panicked on an unclosed or cut-off bag and inflated lz4 chunks without bound.)

use crate::bag::Collector;
use crate::wire::Encoding;
use crate::{MAX_CHUNK_BYTES, RosError};
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
/// Largest record header accepted (a connection header carries the full message definition).
pub const MAX_HEADER_BYTES: u32 = 16 << 20;
const OP_MESSAGE_DATA: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_INDEX_DATA: u8 = 0x04;
const OP_CHUNK: u8 = 0x05;
const OP_CONNECTION: u8 = 0x07;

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

fn field_u32(f: &Fields, name: &str) -> Option<u32> {
    f.get(name).and_then(|v| le_u32(v))
}

/// Read every chunk's connections and messages of the bag file at `path` into `c`.
pub(crate) fn read(path: &Path, c: &mut Collector) -> Result<(), RosError> {
    let io = |source| RosError::Io {
        path: c.path().to_string(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    read_from(&mut BufReader::new(f), len, c)
}

/// Read a ROS 1 bag of `len` bytes from `r` (positioned at its start) into `c`.
pub(crate) fn read_from<R: Read + Seek>(
    r: &mut R,
    len: u64,
    c: &mut Collector,
) -> Result<(), RosError> {
    let name = c.path().to_string();
    let io = |source| RosError::Io {
        path: name.clone(),
        source,
    };
    let mut magic = [0u8; 13];
    if r.read_exact(&mut magic).is_err() || magic != MAGIC {
        return Err(c.corrupt("not a ROS 1 bag v2.0 (bad version line)"));
    }
    let mut pos = MAGIC.len() as u64;
    let mut index_pos = None;
    let mut end = len;
    let mut conn_topic: HashMap<u32, usize> = HashMap::new();
    let mut chunks = 0u64;
    while pos < end {
        let at = pos;
        let cut = |c: &Collector, what: &str| c.corrupt(format!("record at byte {at}: {what}"));
        let mut b4 = [0u8; 4];
        r.read_exact(&mut b4)
            .map_err(|_| cut(c, "header length cut off"))?;
        let hlen = u32::from_le_bytes(b4);
        if hlen > MAX_HEADER_BYTES || u64::from(hlen) + 8 > end - pos {
            return Err(cut(
                c,
                &format!("header of {hlen} bytes, {} left (file cut off?)", end - pos),
            ));
        }
        let mut h = vec![0u8; hlen as usize];
        r.read_exact(&mut h).map_err(|_| cut(c, "header cut off"))?;
        let fields = parse_fields(&h).ok_or_else(|| cut(c, "malformed header fields"))?;
        r.read_exact(&mut b4)
            .map_err(|_| cut(c, "data length cut off"))?;
        let dlen = u64::from(u32::from_le_bytes(b4));
        pos += 8 + u64::from(hlen);
        if dlen > end - pos {
            return Err(cut(
                c,
                &format!("data of {dlen} bytes, {} left (file cut off?)", end - pos),
            ));
        }
        let op = fields.get("op").and_then(|v| v.first().copied());
        match op {
            Some(OP_BAG_HEADER) if index_pos.is_none() => {
                let ip = fields
                    .get("index_pos")
                    .and_then(|v| Some(u64::from_le_bytes(v.as_slice().try_into().ok()?)))
                    .ok_or_else(|| cut(c, "bag header without index_pos"))?;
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
            Some(OP_BAG_HEADER) => return Err(cut(c, "second bag header")),
            None => return Err(cut(c, "record without op")),
            _ if index_pos.is_none() => return Err(cut(c, "first record is not the bag header")),
            Some(OP_CHUNK) => {
                let raw = read_data(r, dlen).map_err(|_| cut(c, "chunk data cut off"))?;
                let data =
                    decompress(&fields, &raw, &mut c.inflate_left).map_err(|e| cut(c, &e))?;
                chunk_records(&data, &mut conn_topic, c)
                    .map_err(|e| c.corrupt(format!("chunk {chunks} (at byte {at}): {e}")))?;
                chunks += 1;
                pos += dlen;
                continue;
            }
            Some(OP_INDEX_DATA) => {}
            Some(op) => return Err(cut(c, &format!("op 0x{op:02x} in the chunk section"))),
        }
        r.seek(SeekFrom::Current(dlen as i64)).map_err(io)?;
        pos += dlen;
    }
    if index_pos.is_none() {
        return Err(c.corrupt(format!(
            "no bag header record (the file ends at byte {len}: cut off?)"
        )));
    }
    Ok(())
}

/// `n` bytes (checked by the caller against the bytes left in the source).
fn read_data<R: Read>(r: &mut R, n: u64) -> std::io::Result<Vec<u8>> {
    let mut v = Vec::new();
    r.take(n).read_to_end(&mut v)?;
    if v.len() as u64 != n {
        return Err(std::io::ErrorKind::UnexpectedEof.into());
    }
    Ok(v)
}

/// A chunk's data, decompressed to exactly its `size` (≤ [`MAX_CHUNK_BYTES`]), charged against
/// `budget`, the decompressed bytes left of the whole bag ([`crate::inflate_budget`]): a
/// compressed chunk claiming more than is left is refused before it is inflated.
fn decompress(fields: &Fields, raw: &[u8], budget: &mut u64) -> Result<Vec<u8>, String> {
    let size = field_u32(fields, "size");
    let Some(size) = size.filter(|&s| u64::from(s) <= MAX_CHUNK_BYTES) else {
        return Err(format!(
            "chunk size {size:?} (missing or beyond {MAX_CHUNK_BYTES} bytes)"
        ));
    };
    if raw.len() as u64 > MAX_CHUNK_BYTES {
        return Err(format!(
            "chunk of {} bytes (beyond {MAX_CHUNK_BYTES})",
            raw.len()
        ));
    }
    let compression = fields.get("compression").map(Vec::as_slice);
    if compression != Some(b"none") {
        if u64::from(size) > *budget {
            return Err(format!(
                "chunk of {size} decompressed bytes beyond the {budget} left of the bag's \
                 decompression budget ({}× its stored size, at least {} bytes; a bomb?)",
                crate::MAX_INFLATE_RATIO,
                crate::MIN_INFLATE_BUDGET_BYTES
            ));
        }
        *budget -= u64::from(size);
    }
    // Read one byte past the claimed size: more output than claimed is an error, not a bomb.
    let limit = u64::from(size) + 1;
    let mut out = Vec::new();
    let r = match compression {
        Some(b"none") => {
            out = raw.to_vec();
            Ok(out.len())
        }
        Some(b"bz2") => bzip2::read::BzDecoder::new(raw)
            .take(limit)
            .read_to_end(&mut out),
        Some(b"lz4") => lz4::Decoder::new(raw).and_then(|d| d.take(limit).read_to_end(&mut out)),
        other => {
            return Err(format!(
                "chunk compression {:?} (none, bz2 or lz4)",
                other.map(String::from_utf8_lossy)
            ));
        }
    };
    r.map_err(|e| format!("chunk does not decompress: {e}"))?;
    if out.len() != size as usize {
        return Err(format!(
            "chunk decompresses to {}{} bytes, its header says {size}",
            out.len(),
            if out.len() as u64 == limit { "+" } else { "" }
        ));
    }
    Ok(out)
}

/// Split `b` at `p` into a length-prefixed block; `None` when it does not fit.
fn block<'a>(b: &'a [u8], p: &mut usize) -> Option<&'a [u8]> {
    let n = le_u32(b.get(*p..p.checked_add(4)?)?)? as usize;
    let s = b.get(*p + 4..(*p + 4).checked_add(n)?)?;
    *p += 4 + n;
    Some(s)
}

/// The connection and message-data records of one decompressed chunk.
fn chunk_records(
    data: &[u8],
    conn_topic: &mut HashMap<u32, usize>,
    c: &mut Collector,
) -> Result<(), String> {
    let mut p = 0usize;
    let mut k = 0u64;
    while p < data.len() {
        let at = p;
        let err = |what: &str| format!("record {k} (at chunk byte {at}): {what}");
        let (Some(h), Some(d)) = (block(data, &mut p), block(data, &mut p)) else {
            return Err(err("cut off"));
        };
        let f = parse_fields(h).ok_or_else(|| err("malformed header fields"))?;
        match f.get("op").and_then(|v| v.first().copied()) {
            Some(OP_CONNECTION) => {
                let id = field_u32(&f, "conn").ok_or_else(|| err("connection without conn"))?;
                let conn = parse_fields(d).ok_or_else(|| err("malformed connection header"))?;
                let topic = conn
                    .get("topic")
                    .or_else(|| f.get("topic"))
                    .ok_or_else(|| err("connection without topic"))?;
                let ty = conn
                    .get("type")
                    .ok_or_else(|| err("connection without type"))?;
                let i = c
                    .topic(
                        &String::from_utf8_lossy(topic),
                        &String::from_utf8_lossy(ty),
                    )
                    .map_err(|e| match e {
                        RosError::Corrupt { what, .. } => what,
                        e => e.to_string(),
                    })?;
                conn_topic.insert(id, i);
            }
            Some(OP_MESSAGE_DATA) => {
                let id = field_u32(&f, "conn").ok_or_else(|| err("message without conn"))?;
                let time = f
                    .get("time")
                    .filter(|v| v.len() == 8)
                    .ok_or_else(|| err("message without time"))?;
                let Some(&i) = conn_topic.get(&id) else {
                    return Err(err(&format!("message on undeclared connection {id}")));
                };
                // sec · 1e9 + nsec of two u32: at most 4.3e18, inside i64.
                let sec = i64::from(le_u32(&time[..4]).unwrap_or(0));
                let nsec = i64::from(le_u32(&time[4..]).unwrap_or(0));
                c.message(i, sec * 1_000_000_000 + nsec, d, Encoding::Ros1);
            }
            Some(op) => return Err(err(&format!("op 0x{op:02x} inside a chunk"))),
            None => return Err(err("record without op")),
        }
        k += 1;
    }
    Ok(())
}
