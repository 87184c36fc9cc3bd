//! ROS 2 bags in MCAP storage, through the `mcap` crate's sans-IO [`LinearReader`] (the
//! Foxglove reference implementation) for the top-level records, streamed from the file (or
//! bytes: [`read_from`]), every record bounded by [`record_limit`]. Chunks are taken apart
//! here ([`chunk_records`]): decompressed (lz4 or zstd, as rosbag2 writes) no further than their
//! claimed size, CRC checked, and their records walked with every length checked against the
//! chunk — `mcap` 0.26's own walk of an uncompressed chunk subtracts a record's claimed length
//! from the bytes left unchecked (an overflow panic in debug builds, a runaway walk past the
//! chunk in release; found by fuzzing `ros2_mcap_bag`). Channels with `cdr` message encoding
//! and a schema name (the ROS type, `ros2msg`/`ros2idl` schema text not needed) are read.

use crate::bag::Collector;
use crate::wire::Encoding;
use crate::{MAX_CHUNK_BYTES, RosError};
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::borrow::Cow;
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Largest record, and decompressed chunk, accepted from a source of `len` bytes:
/// [`MAX_CHUNK_BYTES`], and at most 255 × `len` (lz4's largest ratio; a zstd chunk of ROS
/// messages inflating more is refused). The `mcap` reader allocates a record's or chunk's
/// claimed length before reading it, so without the second bound a 100-byte file claiming a
/// 256 MiB chunk would allocate 256 MiB.
pub fn record_limit(len: u64) -> usize {
    MAX_CHUNK_BYTES.min(len.saturating_mul(255)) as usize
}

fn reader(len: u64) -> LinearReader {
    LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(record_limit(len))
            .with_emit_chunks(true),
    )
}

/// Feed the records read from `src` (`len` bytes, named `name` in errors) to `f` until it
/// returns `false` or the source ends.
fn each_record(
    name: &str,
    (mut src, len): (impl Read, u64),
    mut f: impl FnMut(Record<'_>) -> Result<bool, RosError>,
) -> Result<(), RosError> {
    let io = |source| RosError::Io {
        path: name.to_string(),
        source,
    };
    let corrupt = |what: String| RosError::Corrupt {
        path: name.to_string(),
        what,
    };
    let limit = record_limit(len);
    let mut rd = reader(len);
    let mut records = 0u64;
    while let Some(ev) = rd.next_event() {
        match ev.map_err(|e| corrupt(format!("after record {records}: {e}")))? {
            LinearReadEvent::ReadRequest(need) => {
                let n = src.read(rd.insert(need)).map_err(io)?;
                rd.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                records += 1;
                if opcode != op::CHUNK {
                    if !one_record(opcode, data, &mut f).map_err(|e| {
                        e.unwrap_or_else(|what| corrupt(format!("record {records}: {what}")))
                    })? {
                        return Ok(());
                    }
                    continue;
                }
                let in_chunk = |what: String| corrupt(format!("chunk (record {records}): {what}"));
                let recs = chunk_records(data, limit).map_err(in_chunk)?;
                let mut p = 0usize;
                while p < recs.len() {
                    let at = p;
                    let Some((opcode, body)) = next_record(&recs, &mut p) else {
                        return Err(in_chunk(format!(
                            "record at chunk byte {at} runs past the chunk's {} bytes",
                            recs.len()
                        )));
                    };
                    let go = one_record(opcode, body, &mut f).map_err(|e| {
                        e.unwrap_or_else(|what| in_chunk(format!("record at byte {at}: {what}")))
                    })?;
                    if !go {
                        return Ok(());
                    }
                }
            }
        }
    }
    Ok(())
}

/// Parse one record and hand it to `f`: `Ok(false)` to stop; `Err(Ok(e))` is `f`'s error,
/// `Err(Err(what))` a record that does not parse.
fn one_record(
    opcode: u8,
    body: &[u8],
    f: &mut impl FnMut(Record<'_>) -> Result<bool, RosError>,
) -> Result<bool, Result<RosError, String>> {
    if opcode == op::ATTACHMENT {
        // Not part of a bag's messages, and mcap 0.26's attachment parser panics on a record
        // shorter than its header + CRC (found by fuzzing ros2_mcap_bag; the same in
        // landfix-io's mcap_replay): skipped unparsed.
        return Ok(true);
    }
    let rec =
        mcap::parse_record(opcode, body).map_err(|e| Err(format!("op 0x{opcode:02x}: {e}")))?;
    f(rec).map_err(Ok)
}

/// `(opcode, body)` of the record at `*p` in `b` (then `*p` is past it); `None` when its
/// claimed length runs past `b`.
fn next_record<'a>(b: &'a [u8], p: &mut usize) -> Option<(u8, &'a [u8])> {
    let opcode = *b.get(*p)?;
    let len = u64::from_le_bytes(b.get(*p + 1..*p + 9)?.try_into().ok()?);
    let start = *p + 9;
    let end = start.checked_add(usize::try_from(len).ok()?)?;
    let body = b.get(start..end)?;
    *p = end;
    Some((opcode, body))
}

/// The records of a chunk record's `body`: decompressed to exactly the claimed
/// `uncompressed_size` (at most `limit`, and never further: a bomb is refused, not inflated),
/// CRC checked when the chunk has one.
pub fn chunk_records(body: &[u8], limit: usize) -> Result<Cow<'_, [u8]>, String> {
    let Record::Chunk { header, data } =
        mcap::parse_record(op::CHUNK, body).map_err(|e| e.to_string())?
    else {
        return Err("not a chunk".into());
    };
    let size = header.uncompressed_size;
    if size > limit as u64 {
        return Err(format!(
            "uncompressed size {size} beyond the limit of {limit} bytes"
        ));
    }
    let inflate = |r: std::io::Result<Box<dyn Read + '_>>| -> Result<Vec<u8>, String> {
        let mut out = Vec::new();
        r.and_then(|r| r.take(size + 1).read_to_end(&mut out))
            .map_err(|e| format!("{} chunk does not decompress: {e}", header.compression))?;
        Ok(out)
    };
    let out: Cow<'_, [u8]> = match header.compression.as_str() {
        "" => data,
        "zstd" => Cow::Owned(inflate(
            zstd::stream::read::Decoder::new(&data[..]).map(|d| Box::new(d) as Box<dyn Read>),
        )?),
        "lz4" => Cow::Owned(inflate(
            lz4::Decoder::new(&data[..]).map(|d| Box::new(d) as Box<dyn Read>),
        )?),
        other => return Err(format!("chunk compression {other:?} (none, zstd or lz4)")),
    };
    if out.len() as u64 != size {
        return Err(format!(
            "chunk records are {}{} bytes, its header says {size}",
            out.len(),
            if out.len() as u64 > size { "+" } else { "" }
        ));
    }
    if header.uncompressed_crc != 0 {
        let calculated = crc32fast::hash(&out);
        if calculated != header.uncompressed_crc {
            return Err(format!(
                "chunk CRC {calculated:08x}, its header says {:08x}",
                header.uncompressed_crc
            ));
        }
    }
    Ok(out)
}

/// The file and its length.
fn open(path: &Path) -> Result<(std::io::BufReader<std::fs::File>, u64), RosError> {
    let io = |source| RosError::Io {
        path: path.display().to_string(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    Ok((std::io::BufReader::new(f), len))
}

/// True when the MCAP file is a ROS 2 bag: profile `ros2`, or (no profile) its first channel
/// carries `cdr`. landfix's own recordings have profile `landfix`.
pub fn is_ros2(path: &Path) -> Result<bool, RosError> {
    Ok(is_ros2_from(&path.display().to_string(), open(path)?))
}

/// [`is_ros2`] of MCAP bytes from `src` (`len` bytes).
pub(crate) fn is_ros2_from(name: &str, src: (impl Read, u64)) -> bool {
    let mut verdict = None;
    // A damaged file before any verdict is not claimed here; the MCAP recording reader
    // reports its damage.
    let _ = each_record(name, src, |rec| {
        match rec {
            Record::Header(h) if !h.profile.is_empty() => verdict = Some(h.profile == "ros2"),
            Record::Channel(ch) => verdict = Some(ch.message_encoding == "cdr"),
            _ => {}
        }
        Ok(verdict.is_none())
    });
    verdict.unwrap_or(false)
}

/// Read every `cdr` message of a known type of the MCAP file at `path` into `c`.
pub(crate) fn read(path: &Path, c: &mut Collector) -> Result<(), RosError> {
    read_from(open(path)?, c)
}

/// Read every `cdr` message of a known type from MCAP bytes in `src` (`len` bytes) into `c`.
pub(crate) fn read_from(src: (impl Read, u64), c: &mut Collector) -> Result<(), RosError> {
    let name = c.path().to_string();
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels: HashMap<u16, Option<usize>> = HashMap::new();
    each_record(&name, src, |rec| {
        match rec {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(ch) => {
                let topic = if ch.message_encoding == "cdr" {
                    let Some(ty) = schemas.get(&ch.schema_id) else {
                        return Err(c.corrupt(format!(
                            "channel {} ({}) refers to schema {}, not declared before it",
                            ch.id, ch.topic, ch.schema_id
                        )));
                    };
                    Some(c.topic(&ch.topic, ty)?)
                } else {
                    None
                };
                channels.insert(ch.id, topic);
            }
            Record::Message { header, data } => match channels.get(&header.channel_id) {
                Some(Some(i)) => {
                    let t = i64::try_from(header.log_time).unwrap_or(i64::MAX);
                    c.message(*i, t, &data, Encoding::Cdr);
                }
                Some(None) => {}
                None => {
                    return Err(c.corrupt(format!(
                        "message on channel {}, not declared before it",
                        header.channel_id
                    )));
                }
            },
            _ => {}
        }
        Ok(true)
    })
}
