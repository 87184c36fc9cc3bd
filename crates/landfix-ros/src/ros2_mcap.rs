//! ROS 2 bags in MCAP storage, walked by the one hardened MCAP walker,
//! [`landfix_proto::mcap::walk_stream`]: streamed from the file (or bytes: [`read_from`]), every
//! record bounded by [`record_limit`] and the bytes left before it is read, chunks decompressed
//! (lz4 or zstd, as rosbag2 writes) no further than their claimed size and the bag's
//! decompression budget ([`crate::inflate_budget`], shared by all its storage files), CRC
//! checked, and their records walked with every length checked against the chunk (`mcap` 0.26's
//! own walk of an uncompressed chunk subtracts a record's claimed length from the bytes left
//! unchecked: an overflow panic in debug builds, a runaway walk past the chunk in release; found
//! by fuzzing `ros2_mcap_bag`). Records are parsed by `mcap::parse_record`. Channels with `cdr`
//! message encoding and a schema name (the ROS type, `ros2msg`/`ros2idl` schema text not needed)
//! are read.

use crate::RosError;
use crate::bag::Collector;
use crate::wire::Encoding;
use landfix_proto::mcap::{Event, Limits, Stop, walk_stream_budget};
use mcap::records::Record;
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Largest record, and decompressed chunk, accepted from a source of `len` bytes:
/// [`crate::MAX_CHUNK_BYTES`], and at most 255 × `len` (lz4's largest ratio; a zstd chunk of ROS
/// messages inflating more is refused). A streamed record is allocated before it is read, so
/// without the second bound a 100-byte file claiming a 256 MiB chunk would allocate 256 MiB
/// (it is also refused when longer than the bytes left).
pub fn record_limit(len: u64) -> usize {
    Limits::streamed(len).max_record as usize
}

/// Feed the records read from `src` (`len` bytes, named `name` in errors) to `f` until it
/// returns `false` or the source ends; decompressed chunks are charged against `budget`.
fn each_record(
    name: &str,
    (src, len): (impl Read, u64),
    budget: &mut u64,
    mut f: impl FnMut(Record<'_>) -> Result<bool, RosError>,
) -> Result<(), RosError> {
    let corrupt = |what: String| RosError::Corrupt {
        path: name.to_string(),
        what,
    };
    walk_stream_budget(src, len, &Limits::streamed(len), budget, |ev| {
        let Event::Record { op, body, at } = ev else {
            return Ok(true); // a strict walk reports no skipped damage
        };
        let rec = mcap::parse_record(op, body)
            .map_err(|e| corrupt(format!("record at byte {at}: op 0x{op:02x}: {e}")))?;
        f(rec)
    })
    .map_err(|e| match e {
        Stop::Mcap(landfix_proto::mcap::McapError::Io(source)) => RosError::Io {
            path: name.to_string(),
            source,
        },
        Stop::Mcap(e) => corrupt(e.to_string()),
        Stop::Caller(e) => e,
    })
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
    let mut budget = crate::inflate_budget(src.1);
    let _ = each_record(name, src, &mut budget, |rec| {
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
    let mut budget = c.inflate_left;
    let r = each_record(&name, src, &mut budget, |rec| {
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
    });
    c.inflate_left = budget;
    r
}
