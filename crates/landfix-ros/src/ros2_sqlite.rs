//! ROS 2 bags in sqlite3 storage (`.db3`), through `rusqlite` with its bundled SQLite (no system
//! library). The schema rosbag2 writes: `topics(id, name, type, serialization_format, ...)` and
//! `messages(id, topic_id, timestamp, data)`. Opened read-only; SQLite reports a damaged file
//! as an error (`SQLITE_CORRUPT`, `SQLITE_NOTADB`), never a crash.

use crate::RosError;
use crate::bag::Collector;
use crate::wire::Encoding;
use rusqlite::{Connection, OpenFlags};
use std::collections::HashMap;
use std::path::Path;

/// Read the `cdr` messages of every topic of the `.db3` file at `path` into `c`, in
/// storage-time order.
pub(crate) fn read(path: &Path, c: &mut Collector) -> Result<(), RosError> {
    let conn = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| c.corrupt(format!("sqlite: {e}")))?;
    read_conn(&conn, c)
}

/// [`read`] of a database image in memory (SQLite's `sqlite3_deserialize`, read-only: the
/// bytes are copied once into SQLite's own buffer; nothing touches the file system).
pub(crate) fn read_bytes(data: &[u8], c: &mut Collector) -> Result<(), RosError> {
    let db = |e: rusqlite::Error| c.corrupt(format!("sqlite: {e}"));
    let mut conn = Connection::open_in_memory().map_err(db)?;
    conn.deserialize_read_exact(rusqlite::MAIN_DB, data, data.len(), true)
        .map_err(db)?;
    read_conn(&conn, c)
}

fn read_conn(conn: &Connection, c: &mut Collector) -> Result<(), RosError> {
    let db = |e: rusqlite::Error| c.corrupt(format!("sqlite: {e}"));
    let mut topics: Vec<(i64, String, String, String)> = Vec::new();
    {
        let mut st = conn
            .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
            .map_err(db)?;
        let rows = st
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
            .map_err(db)?;
        for r in rows {
            topics.push(r.map_err(db)?);
        }
    }
    let mut index: HashMap<i64, usize> = HashMap::new();
    for (id, name, ty, ser) in &topics {
        if ser == "cdr" {
            index.insert(*id, c.topic(name, ty)?);
        }
    }
    let mut st = conn
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(|e| c.corrupt(format!("sqlite: {e}")))?;
    let mut rows = st
        .query([])
        .map_err(|e| c.corrupt(format!("sqlite: {e}")))?;
    loop {
        let row = match rows.next() {
            Ok(Some(r)) => r,
            Ok(None) => break,
            Err(e) => return Err(c.corrupt(format!("sqlite: {e}"))),
        };
        let get = |row: &rusqlite::Row<'_>| -> rusqlite::Result<(i64, i64)> {
            Ok((row.get(0)?, row.get(1)?))
        };
        let (tid, t_ns) = get(row).map_err(|e| c.corrupt(format!("sqlite row: {e}")))?;
        let Some(&i) = index.get(&tid) else {
            continue;
        };
        let data = row
            .get_ref(2)
            .and_then(|v| v.as_blob().map_err(rusqlite::Error::from))
            .map_err(|e| c.corrupt(format!("sqlite message data: {e}")))?;
        c.message(i, t_ns, data, Encoding::Cdr);
    }
    Ok(())
}
