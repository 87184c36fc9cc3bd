//! ROS 2 bags in sqlite3 storage (`.db3`), through `rusqlite` with its bundled SQLite (no system
//! library). The schema rosbag2 writes: `topics(id, name, type, serialization_format, ...)` and
//! `messages(id, topic_id, timestamp, data)`. Opened read-only; SQLite reports a damaged file
//! as an error (`SQLITE_CORRUPT`, `SQLITE_NOTADB`), never a crash.
//!
//! The schema is checked before any query ([`check_schema`]): `topics` and `messages` must be
//! plain tables (`sqlite_master.type = 'table'`, not a view, not a virtual table) with the
//! expected columns of the expected declared types, none generated: a view named `messages` is
//! arbitrary SQL (an 8 KB file whose recursive view never ends). What a query may return is
//! bounded: at most [`MAX_TOPICS`] topics, at most one row per 4 bytes of the file, and no
//! message larger than [`crate::MAX_CHUNK_BYTES`]. And however the file got past that check,
//! no query runs unbounded: a progress handler interrupts SQLite past [`sql_time_limit`].

use crate::RosError;
use crate::bag::Collector;
use crate::wire::Encoding;
use rusqlite::{Connection, OpenFlags};
use std::collections::HashMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// The longest the queries on a `.db3` of `len` bytes may run: 30 s plus 1 s per MiB (rosbag2
/// files read at well over 50 MiB/s; a file past this is not data but a computation).
pub fn sql_time_limit(len: u64) -> Duration {
    Duration::from_secs(30 + len / (1 << 20))
}

/// Read the `cdr` messages of every topic of the `.db3` file at `path` into `c`, in
/// storage-time order.
pub(crate) fn read(path: &Path, c: &mut Collector) -> Result<(), RosError> {
    let mut conn = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| c.corrupt(format!("sqlite: {e}")))?;
    let len = std::fs::metadata(path)
        .map_err(|source| RosError::Io {
            path: c.path().to_string(),
            source,
        })?
        .len();
    read_conn(&mut conn, len, c, sql_time_limit(len))
}

/// [`read`] of a database image in memory (SQLite's `sqlite3_deserialize`, read-only: the
/// bytes are copied once into SQLite's own buffer; nothing touches the file system).
pub(crate) fn read_bytes(data: &[u8], c: &mut Collector) -> Result<(), RosError> {
    let db = |e: rusqlite::Error| c.corrupt(format!("sqlite: {e}"));
    let mut conn = Connection::open_in_memory().map_err(db)?;
    conn.deserialize_read_exact(rusqlite::MAIN_DB, data, data.len(), true)
        .map_err(db)?;
    let len = data.len() as u64;
    read_conn(&mut conn, len, c, sql_time_limit(len))
}

/// Most topics read from a `.db3`.
pub const MAX_TOPICS: i64 = 65_536;

/// The columns each table must have: (name, declared type).
const TOPICS_COLUMNS: [(&str, &str); 4] = [
    ("id", "INTEGER"),
    ("name", "TEXT"),
    ("type", "TEXT"),
    ("serialization_format", "TEXT"),
];
const MESSAGES_COLUMNS: [(&str, &str); 4] = [
    ("id", "INTEGER"),
    ("topic_id", "INTEGER"),
    ("timestamp", "INTEGER"),
    ("data", "BLOB"),
];

/// `table` is a plain table (not a view or a virtual table) with `columns` of their declared
/// types, none of them generated; only `sqlite_master` and `table_xinfo` are read for it.
fn check_table(conn: &Connection, table: &str, columns: &[(&str, &str)]) -> Result<(), String> {
    let entry: Option<(String, String)> = conn
        .query_row(
            "SELECT type, coalesce(sql, '') FROM sqlite_master WHERE name = ?1 LIMIT 1",
            [table],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .map(Some)
        .or_else(|e| match e {
            rusqlite::Error::QueryReturnedNoRows => Ok(None),
            e => Err(format!("sqlite: {e}")),
        })?;
    let Some((kind, sql)) = entry else {
        return Err(format!("no table `{table}` (not a rosbag2 sqlite3 bag)"));
    };
    let virtual_table = sql
        .trim_start()
        .get(..14)
        .is_some_and(|h| h.eq_ignore_ascii_case("CREATE VIRTUAL"));
    if kind != "table" || virtual_table {
        return Err(format!(
            "`{table}` is a {}{kind}, not a table: refused (it would run the file's own SQL)",
            if virtual_table { "virtual " } else { "" }
        ));
    }
    let mut st = conn
        .prepare("SELECT name, type, hidden FROM pragma_table_xinfo(?1) LIMIT 1000")
        .map_err(|e| format!("sqlite: {e}"))?;
    let rows = st
        .query_map([table], |r| {
            Ok((
                r.get::<_, String>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, i64>(2)?,
            ))
        })
        .map_err(|e| format!("sqlite: {e}"))?;
    let mut have = Vec::new();
    for r in rows {
        have.push(r.map_err(|e| format!("sqlite: {e}"))?);
    }
    for (name, ty) in columns {
        let Some((_, declared, hidden)) = have.iter().find(|c| c.0 == *name) else {
            return Err(format!("table `{table}` has no column `{name}`"));
        };
        if !declared.eq_ignore_ascii_case(ty) || *hidden != 0 {
            return Err(format!(
                "column `{table}.{name}` is {:?}{}, not {ty}",
                crate::cut(declared),
                if *hidden != 0 { " (generated)" } else { "" }
            ));
        }
    }
    Ok(())
}

/// The rosbag2 schema, checked before any query touches the tables ([`check_table`]).
fn check_schema(conn: &Connection) -> Result<(), String> {
    check_table(conn, "topics", &TOPICS_COLUMNS)?;
    check_table(conn, "messages", &MESSAGES_COLUMNS)
}

fn read_conn(
    conn: &mut Connection,
    len: u64,
    c: &mut Collector,
    limit: Duration,
) -> Result<(), RosError> {
    let deadline = Instant::now() + limit;
    // Checked every 10,000 virtual-machine steps (well under a millisecond).
    conn.progress_handler(10_000, Some(move || Instant::now() > deadline))
        .map_err(|e| c.corrupt(format!("sqlite: {e}")))?;
    let r = query_all(conn, len, c);
    if r.is_err() && Instant::now() > deadline {
        return Err(c.corrupt(format!(
            "sqlite: queries stopped after {limit:?} (the limit for a {len} B file)"
        )));
    }
    r
}

fn query_all(conn: &Connection, len: u64, c: &mut Collector) -> Result<(), RosError> {
    check_schema(conn).map_err(|e| c.corrupt(e))?;
    let db = |e: rusqlite::Error| c.corrupt(format!("sqlite: {e}"));
    let mut topics: Vec<(i64, String, String, String)> = Vec::new();
    {
        let mut st = conn
            .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id LIMIT ?1")
            .map_err(db)?;
        let rows = st
            .query_map([MAX_TOPICS + 1], |r| {
                Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
            })
            .map_err(db)?;
        for r in rows {
            topics.push(r.map_err(db)?);
        }
    }
    if topics.len() as i64 > MAX_TOPICS {
        return Err(c.corrupt(format!("more than {MAX_TOPICS} topics")));
    }
    let mut index: HashMap<i64, usize> = HashMap::new();
    for (id, name, ty, ser) in &topics {
        if ser == "cdr" {
            index.insert(*id, c.topic(name, ty)?);
        }
    }
    // A row takes more than 4 bytes of the file: more rows than that is not this file's data.
    let max_rows = i64::try_from(len / 4 + 1).unwrap_or(i64::MAX);
    let mut st = conn
        .prepare(
            "SELECT topic_id, timestamp, data, length(data) FROM messages \
             ORDER BY timestamp, id LIMIT ?1",
        )
        .map_err(|e| c.corrupt(format!("sqlite: {e}")))?;
    let mut rows = st
        .query([max_rows])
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
        let n: i64 = row.get(3).unwrap_or(i64::MAX);
        if n as u64 > crate::MAX_CHUNK_BYTES {
            return Err(c.corrupt(format!(
                "message of {n} bytes (beyond {})",
                crate::MAX_CHUNK_BYTES
            )));
        }
        let data = row
            .get_ref(2)
            .and_then(|v| v.as_blob().map_err(rusqlite::Error::from))
            .map_err(|e| c.corrupt(format!("sqlite message data: {e}")))?;
        c.message(i, t_ns, data, Encoding::Cdr);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// However a `.db3` got past the schema check, its queries end at the time limit: a
    /// well-formed bag of 200,000 messages with no time left is interrupted, with the limit
    /// named; with the real limit (30 s for it) it reads whole.
    #[test]
    fn queries_stop_at_the_time_limit() {
        let mut conn = Connection::open_in_memory().unwrap();
        conn.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             INSERT INTO topics VALUES (1, '/x', 'std_msgs/msg/String', 'cdr', '');
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
                timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             WITH RECURSIVE n(i) AS (SELECT 1 UNION ALL SELECT i + 1 FROM n WHERE i < 200000)
             INSERT INTO messages SELECT i, 1, 200000 - i, x'00010000' FROM n;",
        )
        .unwrap();
        let mut c = Collector::new(Path::new("t.db3"), 1 << 30);
        let e = read_conn(&mut conn, 1 << 30, &mut c, Duration::ZERO)
            .unwrap_err()
            .to_string();
        assert!(e.contains("queries stopped after 0ns"), "{e}");
        let mut c = Collector::new(Path::new("t.db3"), 1 << 30);
        read_conn(&mut conn, 1 << 30, &mut c, sql_time_limit(0)).unwrap();
        assert_eq!(sql_time_limit(0), Duration::from_secs(30));
    }
}
