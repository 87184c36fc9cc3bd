//! ROS 2 bags in MCAP storage, through the `mcap` crate's sans-IO [`LinearReader`] (the
//! Foxglove reference implementation): streamed from the file, every record and chunk (also
//! decompressed: lz4 or zstd, as rosbag2 writes) bounded by [`MAX_CHUNK_BYTES`] and chunk CRCs
//! checked before their messages are used. Channels with `cdr` message encoding and a schema
//! name (the ROS type, `ros2msg`/`ros2idl` schema text not needed) are read.

use crate::bag::Collector;
use crate::wire::Encoding;
use crate::{MAX_CHUNK_BYTES, RosError};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

fn reader() -> LinearReader {
    LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_CHUNK_BYTES as usize)
            .with_prevalidate_chunk_crcs(true),
    )
}

/// Feed the file's records to `f` until it returns `false` or the file ends.
fn each_record(
    path: &Path,
    mut f: impl FnMut(Record<'_>) -> Result<bool, RosError>,
) -> Result<(), RosError> {
    let name = path.display().to_string();
    let io = |source| RosError::Io {
        path: name.clone(),
        source,
    };
    let corrupt = |what: String| RosError::Corrupt {
        path: name.clone(),
        what,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut rd = reader();
    let mut records = 0u64;
    while let Some(ev) = rd.next_event() {
        match ev.map_err(|e| corrupt(format!("after record {records}: {e}")))? {
            LinearReadEvent::ReadRequest(need) => {
                let n = file.read(rd.insert(need)).map_err(io)?;
                rd.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                records += 1;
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

/// True when the MCAP file is a ROS 2 bag: profile `ros2`, or (no profile) its first channel
/// carries `cdr`. landfix's own recordings have profile `landfix`.
pub fn is_ros2(path: &Path) -> Result<bool, RosError> {
    let mut verdict = None;
    let r = each_record(path, |rec| {
        match rec {
            Record::Header(h) if !h.profile.is_empty() => verdict = Some(h.profile == "ros2"),
            Record::Channel(ch) => verdict = Some(ch.message_encoding == "cdr"),
            _ => {}
        }
        Ok(verdict.is_none())
    });
    match (r, verdict) {
        (_, Some(v)) => Ok(v),
        // A damaged file before any verdict is not claimed here; the MCAP recording reader
        // reports its damage.
        (Err(_), None) | (Ok(()), None) => Ok(false),
    }
}

/// Read every `cdr` message of a known type into `c`.
pub(crate) fn read(path: &Path, c: &mut Collector) -> Result<(), RosError> {
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels: HashMap<u16, Option<usize>> = HashMap::new();
    each_record(path, |rec| {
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
