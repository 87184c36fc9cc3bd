//! The MCAP container's framing, hardened: the one walker under landfix's recording replay
//! (`landfix-io`'s `mcap_replay`, tolerant: [`walk_source`], over bytes in memory,
//! [`walk_bytes`], or a file streamed through a bounded window, [`walk_read`]) and ROS 2 MCAP
//! bags (`landfix-ros`'s `ros2_mcap`, strict and streamed: [`walk_stream`]).
//!
//! The input is hostile until proven otherwise. Every record's framing (opcode u8, length u64
//! LE) is checked against the bytes present and against [`Limits::max_record`] *before* anything
//! is allocated; a chunk's header must be self-consistent (compressed size + header = record
//! length, a known compression, a bounded uncompressed size and ratio); a chunk is decompressed
//! (none, lz4 or zstd) never past its claimed size, against a total cap over the whole input
//! ([`Limits::max_inflated_total`]), and its CRC checked; and the records inside it are walked
//! with every length checked against the chunk. Attachments are skipped unparsed (`mcap` 0.26's
//! attachment parser panics on a short one), so no caller hands one to it. Only record bodies
//! bounded this way reach the callback, which parses them (e.g. with `mcap::parse_record`).
//!
//! History: two walkers each found a hole by fuzzing — `mcap` 0.26's own chunk walk subtracts a
//! record's claimed length from the bytes left unchecked (`ros2_mcap_bag`), its attachment parser
//! slices past a short record (`mcap_replay`, `ros2_mcap_bag`), and its reader allocates a
//! record's claimed length before reading it. This module takes the stricter of each rule.

use std::borrow::Cow;
use std::io::Read;

/// MCAP magic bytes (file start and end).
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Largest record or (uncompressed) chunk accepted whatever the input; landfix writes 4 MiB
/// chunks, rosbag2 a few MiB.
pub const MAX_RECORD_BYTES: u64 = 256 << 20;
/// Largest expansion accepted: lz4 cannot expand more than ~255×; a chunk claiming more than
/// this × its compressed bytes (+ 64) is corrupt, and the input as a whole inflates at most this
/// × its length.
pub const MAX_INFLATE_RATIO: u64 = 255;
/// Largest MCAP opcode defined by the spec (Data End).
pub const MAX_OPCODE: u8 = 0x0F;
/// Longest chunk compression name accepted.
const MAX_COMPRESSION_NAME: u64 = 16;

/// Record opcodes used here and by the readers.
pub mod op {
    /// Header.
    pub const HEADER: u8 = 0x01;
    /// Footer.
    pub const FOOTER: u8 = 0x02;
    /// Schema.
    pub const SCHEMA: u8 = 0x03;
    /// Channel.
    pub const CHANNEL: u8 = 0x04;
    /// Message.
    pub const MESSAGE: u8 = 0x05;
    /// Chunk.
    pub const CHUNK: u8 = 0x06;
    /// Attachment (skipped unparsed).
    pub const ATTACHMENT: u8 = 0x09;
    /// Data end.
    pub const DATA_END: u8 = 0x0F;
}

/// Bounds of one walk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest record, and largest uncompressed chunk.
    pub max_record: u64,
    /// Largest sum of decompressed chunk bytes over the whole input.
    pub max_inflated_total: u64,
}

impl Limits {
    /// For an input of `len` bytes: records up to [`MAX_RECORD_BYTES`], decompression up to
    /// [`MAX_INFLATE_RATIO`] × `len` in all.
    pub fn for_input(len: u64) -> Self {
        Self {
            max_record: MAX_RECORD_BYTES,
            max_inflated_total: len.saturating_mul(MAX_INFLATE_RATIO),
        }
    }

    /// [`Limits::for_input`] with records (and chunks) also at most [`MAX_INFLATE_RATIO`] ×
    /// `len`: for a reader that allocates a record before it has read it ([`walk_stream`]).
    pub fn streamed(len: u64) -> Self {
        Self {
            max_record: MAX_RECORD_BYTES.min(len.saturating_mul(MAX_INFLATE_RATIO)),
            ..Self::for_input(len)
        }
    }
}

/// What a walk hands its callback.
#[derive(Debug)]
pub enum Event<'a> {
    /// A record (top level or inside a chunk; never a chunk or an attachment), framing checked.
    Record {
        /// Opcode.
        op: u8,
        /// Body, exactly the record's claimed length.
        body: &'a [u8],
        /// Byte offset of the top-level record (the chunk, for a record inside one).
        at: u64,
    },
    /// A corrupt record or chunk, skipped ([`walk_bytes`] only: [`walk_stream`] stops).
    Corrupt {
        /// Byte offset of the top-level record.
        at: u64,
        /// What was wrong.
        why: String,
    },
}

/// Why a walk stopped early.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    /// Not an MCAP file.
    #[error("not an MCAP file: bad or missing magic bytes")]
    NotMcap,
    /// Reading the source failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Corrupt or cut-off framing ([`walk_stream`]).
    #[error("{0}")]
    Corrupt(String),
}

/// The walk's error, or the callback's.
#[derive(Debug)]
pub enum Stop<E> {
    /// The walk's.
    Mcap(McapError),
    /// The callback's.
    Caller(E),
}

/// How a [`walk_bytes`] ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Walked {
    /// A footer record was read.
    pub footer_seen: bool,
    /// The input ends inside a record (and nothing valid follows): why.
    pub truncated: Option<String>,
}

/// The framing of the record at `pos` of `buf`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Frame {
    /// A complete record: opcode, body `body..end` of the buffer.
    Ok {
        /// Opcode.
        op: u8,
        /// Body start.
        body: usize,
        /// Body end (the next record's start).
        end: usize,
    },
    /// The record runs past the end of the bytes (truncation, unless something valid follows).
    Short(String),
    /// Corrupt framing.
    Corrupt(String),
}

fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        b.get(at..at.checked_add(8)?)?.try_into().ok()?,
    ))
}

fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(at..at.checked_add(4)?)?.try_into().ok()?,
    ))
}

/// The opcode and claimed length of a record header are acceptable.
fn check_header(op: u8, len: u64, max_record: u64) -> Result<(), String> {
    if op == 0 || op > MAX_OPCODE {
        return Err(format!("unknown opcode 0x{op:02x}"));
    }
    if len > max_record {
        return Err(format!(
            "record with opcode {op:02x} length exceeds limit: `{len}` (at most {max_record} bytes)"
        ));
    }
    Ok(())
}

/// Bytes of a record that [`frame_head`] looks at: its header and a chunk's header (with the
/// longest compression name accepted).
const HEAD_BYTES: usize = 9 + 32 + MAX_COMPRESSION_NAME as usize + 8;

/// Check the framing of the record at `pos` (and the header of a chunk) without allocating.
pub fn frame_at(buf: &[u8], pos: usize, limits: &Limits) -> Frame {
    let head = &buf[pos.min(buf.len())..pos.saturating_add(HEAD_BYTES).min(buf.len())];
    match frame_head(head, buf.len().saturating_sub(pos) as u64, limits) {
        Frame::Ok { op, body, end } => Frame::Ok {
            op,
            body: pos + body,
            end: pos + end,
        },
        other => other,
    }
}

/// [`frame_at`] from the first [`HEAD_BYTES`] of a record (fewer where the input ends) and the
/// `left` bytes from its start to the input's end; offsets relative to the record's start.
fn frame_head(head: &[u8], left: u64, limits: &Limits) -> Frame {
    let Some(&op) = head.first() else {
        return Frame::Short("no opcode".into());
    };
    let Some(len) = le_u64(head, 1) else {
        return Frame::Short("record length cut off".into());
    };
    if let Err(why) = check_header(op, len, limits.max_record) {
        return Frame::Corrupt(why);
    }
    let end = 9 + len as usize;
    if op == op::CHUNK
        && let Err(why) =
            check_chunk_header(&head[9.min(head.len())..end.min(head.len())], len, limits)
    {
        return why;
    }
    if end as u64 > left {
        return Frame::Short(format!(
            "record of {len} bytes, {} left",
            left.saturating_sub(9)
        ));
    }
    Frame::Ok { op, body: 9, end }
}

/// A chunk record's body, its header parsed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk<'a> {
    /// Earliest message log time, ns.
    pub message_start_time: u64,
    /// Latest message log time, ns.
    pub message_end_time: u64,
    /// Size of the records once decompressed.
    pub uncompressed_size: u64,
    /// CRC-32 of the decompressed records (0: not checked).
    pub uncompressed_crc: u32,
    /// "", "lz4" or "zstd".
    pub compression: &'a str,
    /// The (compressed) records.
    pub data: &'a [u8],
}

/// A chunk header must be self-consistent: its compressed size plus header equals the record
/// length `len`, the compression is one we know, and the uncompressed size is bounded (by
/// [`Limits::max_record`] and [`MAX_INFLATE_RATIO`] × the compressed size + 64). `body` may be
/// cut short (then the error is [`Frame::Short`]).
fn check_chunk_header(body: &[u8], len: u64, limits: &Limits) -> Result<(), Frame> {
    let short = || Frame::Short("chunk header cut off".into());
    let unc = le_u64(body, 16).ok_or_else(short)?;
    let name_len = u64::from(le_u32(body, 28).ok_or_else(short)?);
    if name_len > MAX_COMPRESSION_NAME {
        return Err(Frame::Corrupt(format!(
            "chunk compression name of {name_len} bytes"
        )));
    }
    let name_end = 32 + name_len as usize;
    let name = body.get(32..name_end).ok_or_else(short)?;
    let clen = le_u64(body, name_end).ok_or_else(short)?;
    if clen.checked_add(name_end as u64 + 8) != Some(len) {
        return Err(Frame::Corrupt(format!(
            "chunk of {clen} compressed bytes in a record of {len}"
        )));
    }
    let ok = match name {
        b"" => unc == clen,
        b"lz4" | b"zstd" => {
            unc <= limits.max_record && unc <= clen.saturating_mul(MAX_INFLATE_RATIO) + 64
        }
        _ => false,
    };
    if !ok {
        return Err(Frame::Corrupt(format!(
            "chunk header: compression {:?}, {unc} bytes from {clen} (none, lz4 or zstd; \
             at most {} bytes and {MAX_INFLATE_RATIO}× + 64)",
            String::from_utf8_lossy(name),
            limits.max_record
        )));
    }
    Ok(())
}

/// Parse a chunk record's `body` (`len` = its length), header checked as in [`frame_at`].
pub fn parse_chunk<'a>(body: &'a [u8], limits: &Limits) -> Result<Chunk<'a>, String> {
    check_chunk_header(body, body.len() as u64, limits).map_err(|f| match f {
        Frame::Short(w) | Frame::Corrupt(w) => w,
        Frame::Ok { .. } => unreachable!("check_chunk_header returns no Ok frame"),
    })?;
    // Every offset below was checked by check_chunk_header.
    let name_len = le_u32(body, 28).unwrap_or(0) as usize;
    let compression = std::str::from_utf8(&body[32..32 + name_len])
        .map_err(|_| "chunk compression name is not UTF-8".to_string())?;
    Ok(Chunk {
        message_start_time: le_u64(body, 0).unwrap_or(0),
        message_end_time: le_u64(body, 8).unwrap_or(0),
        uncompressed_size: le_u64(body, 16).unwrap_or(0),
        uncompressed_crc: le_u32(body, 24).unwrap_or(0),
        compression,
        data: &body[32 + name_len + 8..],
    })
}

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The records of a chunk: decompressed to exactly the claimed `uncompressed_size` and never
/// further (a bomb is refused, not inflated), charged against `budget` (decompressed bytes left
/// of the input's total cap), CRC checked when the chunk has one.
pub fn chunk_records<'a>(c: &Chunk<'a>, budget: &mut u64) -> Result<Cow<'a, [u8]>, String> {
    let size = c.uncompressed_size;
    let inflate = |r: std::io::Result<Box<dyn Read + 'a>>| -> Result<Vec<u8>, String> {
        if size > *budget {
            return Err(format!(
                "chunk of {size} uncompressed bytes beyond the input's remaining cap of {budget}"
            ));
        }
        let mut out = Vec::with_capacity(size as usize);
        r.and_then(|r| r.take(size + 1).read_to_end(&mut out))
            .map_err(|e| format!("{} chunk does not decompress: {e}", c.compression))?;
        Ok(out)
    };
    let out: Cow<'a, [u8]> = match c.compression {
        "" => Cow::Borrowed(c.data),
        "zstd" => Cow::Owned(inflate(
            zstd::stream::read::Decoder::new(c.data).map(|d| Box::new(d) as Box<dyn Read>),
        )?),
        "lz4" => Cow::Owned(inflate(
            lz4::Decoder::new(c.data).map(|d| Box::new(d) as Box<dyn Read>),
        )?),
        other => return Err(format!("chunk compression {other:?} (none, zstd or lz4)")),
    };
    if let Cow::Owned(_) = out {
        *budget -= size;
    }
    if out.len() as u64 != size {
        return Err(format!(
            "chunk records are {}{} bytes, its header says {size}",
            out.len(),
            if out.len() as u64 > size { "+" } else { "" }
        ));
    }
    if c.uncompressed_crc != 0 {
        let calculated = CRC32.checksum(&out);
        if calculated != c.uncompressed_crc {
            return Err(format!(
                "chunk CRC {calculated:08x}, its header says {:08x}",
                c.uncompressed_crc
            ));
        }
    }
    Ok(out)
}

/// Hand the records of the chunk record `body` (top-level record at `at`) to `f`, every inner
/// length checked against the chunk; a nested chunk is corrupt. `Err(Ok(why))`: the chunk is
/// corrupt (records before the damage were handed on).
fn walk_chunk<E>(
    body: &[u8],
    at: u64,
    limits: &Limits,
    budget: &mut u64,
    f: &mut impl FnMut(Event<'_>) -> Result<bool, E>,
) -> Result<bool, Result<String, E>> {
    let chunk = parse_chunk(body, limits).map_err(Ok)?;
    let recs = chunk_records(&chunk, budget).map_err(Ok)?;
    let mut p = 0usize;
    while p < recs.len() {
        let past = le_u64(&recs, p + 1).is_none_or(|n| n > (recs.len() - p - 9) as u64);
        let frame = if past {
            Frame::Short("its claimed length".into())
        } else {
            frame_at(&recs, p, limits)
        };
        let (op, b, end) = match frame {
            Frame::Ok { op, body, end } if op != op::CHUNK => (op, body, end),
            Frame::Ok { .. } => return Err(Ok(format!("chunk inside a chunk at byte {p}"))),
            Frame::Short(why) => {
                return Err(Ok(format!(
                    "record at chunk byte {p} runs past the chunk's {} bytes ({why})",
                    recs.len()
                )));
            }
            Frame::Corrupt(why) => return Err(Ok(format!("record at chunk byte {p}: {why}"))),
        };
        p = end;
        if op == op::ATTACHMENT {
            continue;
        }
        let go = f(Event::Record {
            op,
            body: &recs[b..end],
            at,
        })
        .map_err(Err)?;
        if !go {
            return Ok(false);
        }
    }
    Ok(true)
}

/// One framed top-level record: a chunk is walked, an attachment skipped, any other handed to
/// `f`. `Ok(false)`: `f` asked to stop.
fn top_record<E>(
    op: u8,
    body: &[u8],
    at: u64,
    limits: &Limits,
    budget: &mut u64,
    f: &mut impl FnMut(Event<'_>) -> Result<bool, E>,
) -> Result<bool, Result<String, E>> {
    match op {
        op::CHUNK => walk_chunk(body, at, limits, budget, f),
        op::ATTACHMENT => Ok(true),
        _ => f(Event::Record { op, body, at }).map_err(Err),
    }
}

/// The next position after `from` where a complete, consistent chunk or the data-end record
/// starts (resynchronisation after a corrupt record).
pub fn resync(buf: &[u8], from: usize, limits: &Limits) -> Option<usize> {
    let found = resync_in(&mut &buf[..], from as u64, limits);
    found.ok().flatten().map(|p| p as usize)
}

/// Bytes a resynchronisation scan looks at per step.
const SCAN_BYTES: usize = 64 << 10;

/// [`resync`] over a [`ByteSource`].
fn resync_in<S: ByteSource>(
    src: &mut S,
    from: u64,
    limits: &Limits,
) -> std::io::Result<Option<u64>> {
    let n = src.len();
    let stop = n.saturating_sub(8);
    let mut p = from;
    while p < stop {
        let win = src.get(p, SCAN_BYTES)?;
        let upto = win.len().min((stop - p) as usize);
        let Some(i) = win[..upto]
            .iter()
            .position(|&b| matches!(b, op::CHUNK | op::DATA_END))
        else {
            p += upto as u64;
            continue;
        };
        p += i as u64;
        let head = src.get(p, HEAD_BYTES)?;
        if matches!(frame_head(head, n - p, limits), Frame::Ok { op, body, end }
                if op == op::CHUNK || end - body == 4)
        {
            return Ok(Some(p));
        }
        p += 1;
    }
    Ok(None)
}

/// Walk an MCAP file in memory, tolerating damage: a corrupt record or chunk is reported as
/// [`Event::Corrupt`] and skipped, reading resynchronises on the next valid chunk; a file that
/// merely ends early is [`Walked::truncated`], not corrupt. `f` returns `Ok(false)` to stop.
pub fn walk_bytes<E>(
    buf: &[u8],
    limits: &Limits,
    f: impl FnMut(Event<'_>) -> Result<bool, E>,
) -> Result<Walked, Stop<E>> {
    walk_source(&mut &buf[..], limits, f)
}

/// [`walk_bytes`] over a reader of `len` bytes (a file of the size `stat` gave), in bounded
/// memory: the largest record [`Limits::max_record`] allows (and its chunk decompressed) plus
/// a read-ahead window, whatever the length. Same events, same result as [`walk_bytes`] on the
/// same bytes; a reader that ends before `len` is [`McapError::Io`].
pub fn walk_read<E>(
    src: impl Read,
    len: u64,
    limits: &Limits,
    f: impl FnMut(Event<'_>) -> Result<bool, E>,
) -> Result<Walked, Stop<E>> {
    walk_source(&mut ReadSource::new(src, len), limits, f)
}

/// The tolerant walk ([`walk_bytes`], [`walk_read`]) over any [`ByteSource`], read front to
/// back.
pub fn walk_source<S: ByteSource, E>(
    src: &mut S,
    limits: &Limits,
    mut f: impl FnMut(Event<'_>) -> Result<bool, E>,
) -> Result<Walked, Stop<E>> {
    let io = |e: std::io::Error| Stop::Mcap(McapError::Io(e));
    let n = src.len();
    if src.get(0, MAGIC.len()).map_err(io)? != MAGIC {
        return Err(Stop::Mcap(McapError::NotMcap));
    }
    let mut w = Walked::default();
    let mut budget = limits.max_inflated_total;
    let mut pos = MAGIC.len() as u64;
    while pos < n {
        if w.footer_seen && n - pos == 8 && src.get(pos, 8).map_err(io)? == MAGIC {
            break; // the closing magic after the footer
        }
        let corrupt = move |why: String| Event::Corrupt { at: pos, why };
        match frame_head(src.get(pos, HEAD_BYTES).map_err(io)?, n - pos, limits) {
            Frame::Ok { op, body, end } => {
                if op == op::FOOTER {
                    w.footer_seen = true;
                }
                let bytes = src.get(pos + body as u64, end - body).map_err(io)?;
                match top_record(op, bytes, pos, limits, &mut budget, &mut f) {
                    Ok(true) => {}
                    Ok(false) => return Ok(w),
                    Err(Ok(why)) => {
                        if !f(corrupt(why)).map_err(Stop::Caller)? {
                            return Ok(w);
                        }
                    }
                    Err(Err(e)) => return Err(Stop::Caller(e)),
                }
                pos += end as u64;
            }
            Frame::Short(why) => match resync_in(src, pos + 1, limits).map_err(io)? {
                Some(next) => {
                    if !f(corrupt(why)).map_err(Stop::Caller)? {
                        return Ok(w);
                    }
                    pos = next;
                }
                None => {
                    w.truncated = Some(format!(
                        "file ends inside a record at byte {pos} of {n} ({why})"
                    ));
                    break;
                }
            },
            Frame::Corrupt(why) => {
                if !f(corrupt(why)).map_err(Stop::Caller)? {
                    return Ok(w);
                }
                match resync_in(src, pos + 1, limits).map_err(io)? {
                    Some(next) => pos = next,
                    None => break,
                }
            }
        }
    }
    Ok(w)
}

/// Walk an MCAP file of `len` bytes streamed from `src`, strictly: the first damage ends the
/// walk with [`McapError::Corrupt`] naming the record; so does an input without its footer and
/// closing magic. A record is read into memory only once its length is checked against
/// [`Limits::max_record`] and the bytes left. `f` returns `Ok(false)` to stop; it never sees an
/// [`Event::Corrupt`].
pub fn walk_stream<E>(
    src: impl Read,
    len: u64,
    limits: &Limits,
    f: impl FnMut(Event<'_>) -> Result<bool, E>,
) -> Result<(), Stop<E>> {
    let mut budget = limits.max_inflated_total;
    walk_stream_budget(src, len, limits, &mut budget, f)
}

/// [`walk_stream`] charging every decompressed chunk against `budget` (bytes left, shared by
/// the caller across inputs: the storage files of one split bag inflate to at most `budget`
/// in all, not each to its own [`Limits::max_inflated_total`]); `budget` is left at what
/// remains. `limits.max_inflated_total` is not used.
pub fn walk_stream_budget<E>(
    mut src: impl Read,
    len: u64,
    limits: &Limits,
    budget: &mut u64,
    mut f: impl FnMut(Event<'_>) -> Result<bool, E>,
) -> Result<(), Stop<E>> {
    let mcap = |e: McapError| Stop::Mcap(e);
    let corrupt = |what: String| Stop::Mcap(McapError::Corrupt(what));
    let mut magic = [0u8; 8];
    if len < 8 || src.read_exact(&mut magic).is_err() || &magic != MAGIC {
        return Err(mcap(McapError::NotMcap));
    }
    let mut pos = 8u64;
    let mut records = 0u64;
    let mut footer_seen = false;
    let mut body = Vec::new();
    loop {
        let left = len - pos;
        if footer_seen {
            if left == 8 && src.read_exact(&mut magic).is_ok() && &magic == MAGIC {
                return Ok(());
            }
            return Err(corrupt(format!(
                "after the footer (record {records}): {left} bytes, not the closing magic"
            )));
        }
        if left < 9 {
            return Err(corrupt(format!(
                "after record {records}: the file ends at byte {len} without a footer (cut off)"
            )));
        }
        let mut head = [0u8; 9];
        src.read_exact(&mut head).map_err(|e| mcap(e.into()))?;
        let op = head[0];
        let n = u64::from_le_bytes(head[1..].try_into().unwrap_or([0; 8]));
        records += 1;
        check_header(op, n, limits.max_record)
            .map_err(|why| corrupt(format!("record {records} at byte {pos}: {why}")))?;
        if n > left - 9 {
            return Err(corrupt(format!(
                "record {records} at byte {pos}: {n} bytes, {} left (cut off)",
                left - 9
            )));
        }
        body.clear();
        body.resize(n as usize, 0);
        src.read_exact(&mut body).map_err(|e| mcap(e.into()))?;
        if op == op::FOOTER {
            footer_seen = true;
        }
        match top_record(op, &body, pos, limits, budget, &mut f) {
            Ok(true) => {}
            Ok(false) => return Ok(()),
            Err(Ok(why)) => return Err(corrupt(format!("chunk (record {records}): {why}"))),
            Err(Err(e)) => return Err(Stop::Caller(e)),
        }
        pos += 9 + n;
    }
}

mod source;
pub use source::{ByteSource, READ_AHEAD, ReadSource};

#[cfg(test)]
mod tests;
