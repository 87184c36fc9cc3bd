//! ROS 2 bags in MCAP storage, through the `mcap` crate's sans-IO [`LinearReader`] (the
//! Foxglove reference implementation): streamed from the file (or bytes: [`read_from`]), every
//! record and chunk (also decompressed: lz4 or zstd, as rosbag2 writes) bounded by
//! [`record_limit`] and chunk CRCs checked before their messages are used. Channels with `cdr` message encoding and a schema
//! name (the ROS type, `ros2msg`/`ros2idl` schema text not needed) are read.

use crate::bag::Collector;
use crate::wire::Encoding;
use crate::{MAX_CHUNK_BYTES, RosError};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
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
            .with_prevalidate_chunk_crcs(true),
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
                if opcode == mcap::records::op::ATTACHMENT {
                    // Not part of a bag's messages, and mcap 0.26's attachment parser panics
                    // on a record shorter than its header + CRC (found by fuzzing
                    // ros2_mcap_bag; the same in landfix-io's mcap_replay): skipped unparsed.
                    continue;
                }
                let rec = mcap::parse_record(opcode, data)
                    .map_err(|e| corrupt(format!("record {records} (op 0x{opcode:02x}): {e}")))?;
                if !f(rec)? {
                    return Ok(());
                }
            }
        }
    }
    Ok(())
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
