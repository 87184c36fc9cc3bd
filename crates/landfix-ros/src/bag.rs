//! A bag's topics and decoded messages, and which container a path is.

use crate::msgs::{Msg, MsgType, decode};
use crate::wire::Encoding;
use crate::{RosError, ros1, ros2_mcap, ros2_sqlite};
use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Container kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BagFormat {
    /// ROS 1 bag v2.0.
    Ros1,
    /// ROS 2 MCAP storage.
    Ros2Mcap,
    /// ROS 2 sqlite3 storage.
    Ros2Sqlite,
}

/// One topic of the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    /// Topic name.
    pub name: String,
    /// Type as stored (`sensor_msgs/Imu` or `sensor_msgs/msg/Imu`).
    pub type_name: String,
    /// The type, when landfix reads it.
    pub msg_type: Option<MsgType>,
    /// Messages on it (all, also of types landfix does not decode).
    pub count: u64,
}

/// One decoded message.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// Index into [`Bag::topics`].
    pub topic: usize,
    /// Record (ROS 1) / log (MCAP) / storage (sqlite) time, ns since the Unix epoch: the arrival.
    pub t_record_ns: i64,
    /// The message.
    pub msg: Msg,
}

/// A bag read into memory (only the messages of types landfix reads).
#[derive(Debug, Clone)]
pub struct Bag {
    /// The path given.
    pub path: PathBuf,
    /// Container kind.
    pub format: BagFormat,
    /// Every topic.
    pub topics: Vec<Topic>,
    /// Decoded messages in file order.
    pub messages: Vec<Message>,
    /// Messages that did not decode as their type (skipped).
    pub undecodable: u64,
    /// The first of them, with topic and message number.
    pub first_undecodable: Option<String>,
}

impl Bag {
    /// The topics of type `t`.
    pub fn topics_of(&self, t: MsgType) -> Vec<&Topic> {
        self.topics
            .iter()
            .filter(|x| x.msg_type == Some(t))
            .collect()
    }

    /// "name (type, n messages)" for every topic, for error messages (cut to
    /// [`crate::MAX_ECHOED_CHARS`]).
    pub fn topic_list(&self) -> String {
        let mut out = String::new();
        for t in &self.topics {
            if out.len() > 4 * crate::MAX_ECHOED_CHARS {
                break;
            }
            if !out.is_empty() {
                out.push_str(", ");
            }
            out.push_str(&format!("{} ({}, {})", t.name, t.type_name, t.count));
        }
        if self.topics.len() > 1 {
            out.push_str(&format!(" [{} topics]", self.topics.len()));
        }
        crate::cut(&out)
    }
}

/// What the container readers feed: topics as they are declared, messages as they come.
pub(crate) struct Collector {
    path: String,
    topics: Vec<Topic>,
    by_name: HashMap<String, usize>,
    messages: Vec<Message>,
    undecodable: u64,
    first_undecodable: Option<String>,
    /// Decompressed bytes left of the bag's [`crate::inflate_budget`] (all chunks of all
    /// storage files).
    pub(crate) inflate_left: u64,
}

impl Collector {
    /// A collector for a bag of `stored_bytes` (all its storage files).
    pub(crate) fn new(path: &Path, stored_bytes: u64) -> Self {
        Self {
            path: path.display().to_string(),
            topics: Vec::new(),
            by_name: HashMap::new(),
            messages: Vec::new(),
            undecodable: 0,
            first_undecodable: None,
            inflate_left: crate::inflate_budget(stored_bytes),
        }
    }

    /// The topic's index (declared once; a second declaration with another type is an error).
    pub(crate) fn topic(&mut self, name: &str, type_name: &str) -> Result<usize, RosError> {
        if let Some(&i) = self.by_name.get(name) {
            let known = &self.topics[i].type_name;
            if crate::msgs::normalise_type(known) != crate::msgs::normalise_type(type_name) {
                return Err(RosError::Corrupt {
                    path: self.path.clone(),
                    what: format!(
                        "topic {} declared as {} and as {}",
                        crate::cut(name),
                        crate::cut(known),
                        crate::cut(type_name)
                    ),
                });
            }
            return Ok(i);
        }
        self.topics.push(Topic {
            name: name.to_string(),
            type_name: type_name.to_string(),
            msg_type: MsgType::from_name(type_name),
            count: 0,
        });
        self.by_name.insert(name.to_string(), self.topics.len() - 1);
        Ok(self.topics.len() - 1)
    }

    /// One message on topic `i`; an undecodable one is counted and skipped.
    pub(crate) fn message(&mut self, i: usize, t_record_ns: i64, data: &[u8], enc: Encoding) {
        let Some(t) = self.topics.get_mut(i) else {
            return;
        };
        t.count += 1;
        let Some(ty) = t.msg_type else {
            return;
        };
        match decode(ty, data, enc) {
            Ok(msg) => self.messages.push(Message {
                topic: i,
                t_record_ns,
                msg,
            }),
            Err(e) => {
                self.undecodable += 1;
                if self.first_undecodable.is_none() {
                    self.first_undecodable = Some(format!(
                        "topic {}, message {}: {}",
                        crate::cut(&t.name),
                        t.count,
                        crate::cut(&e.to_string())
                    ));
                }
            }
        }
    }

    pub(crate) fn path(&self) -> &str {
        &self.path
    }

    pub(crate) fn corrupt(&self, what: impl Into<String>) -> RosError {
        RosError::Corrupt {
            path: self.path.clone(),
            what: what.into(),
        }
    }

    fn finish(self, path: &Path, format: BagFormat) -> Bag {
        Bag {
            path: path.to_path_buf(),
            format,
            topics: self.topics,
            messages: self.messages,
            undecodable: self.undecodable,
            first_undecodable: self.first_undecodable,
        }
    }
}

/// The container of a file from its first bytes; `None` when it is none of the three. A ROS 2
/// MCAP is told from landfix's own recordings by its profile (`ros2`) or, without one, by its
/// first channel's `cdr` encoding ([`ros2_mcap::is_ros2`]).
pub fn detect(path: &Path) -> Result<Option<BagFormat>, RosError> {
    let io = |source| RosError::Io {
        path: path.display().to_string(),
        source,
    };
    if path.is_dir() {
        return Ok(bag_files(path)?.first().map(|f| f.1));
    }
    let mut head = [0u8; 16];
    let mut f = std::fs::File::open(path).map_err(io)?;
    let n = read_up_to(&mut f, &mut head).map_err(io)?;
    Ok(match by_magic(&head[..n]) {
        Some(BagFormat::Ros2Mcap) if !ros2_mcap::is_ros2(path)? => None,
        f => f,
    })
}

/// The container a file's first bytes announce (an MCAP is not yet told apart from landfix's
/// own recordings).
fn by_magic(head: &[u8]) -> Option<BagFormat> {
    if head.starts_with(b"#ROSBAG V2.0\n") {
        Some(BagFormat::Ros1)
    } else if head.starts_with(b"SQLite format 3\0") {
        Some(BagFormat::Ros2Sqlite)
    } else if head.starts_with(b"\x89MCAP0\r\n") {
        Some(BagFormat::Ros2Mcap)
    } else {
        None
    }
}

fn read_up_to(f: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// Largest `metadata.yaml` read (rosbag2 writes a few KiB; it is stat-ed before it is read).
pub const MAX_METADATA_BYTES: u64 = 1 << 20;
/// Most storage files of one bag directory (a split bag of 1 GiB files: 4 TiB).
pub const MAX_STORAGE_FILES: usize = 4096;

/// The storage files of a ROS 2 bag directory: those `metadata.yaml` lists under
/// `relative_file_paths` (a plain line scan; nothing else in it is needed), else every `.mcap` /
/// `.db3` in the directory, in name order. `metadata.yaml` must be a regular file of at most
/// [`MAX_METADATA_BYTES`] (stat-ed first); each storage file must be listed once, be a regular
/// file in the directory itself (no path, no `..`, no symbolic link out of it), at most
/// [`MAX_STORAGE_FILES`] of them.
fn bag_files(dir: &Path) -> Result<Vec<(PathBuf, BagFormat)>, RosError> {
    let io = |source| RosError::Io {
        path: dir.display().to_string(),
        source,
    };
    let refuse = |what: String| RosError::Format(format!("{}: {what}", dir.display()));
    let meta = dir.join("metadata.yaml");
    let mut names: Vec<String> = Vec::new();
    if let Ok(m) = std::fs::metadata(&meta) {
        if !m.is_file() || m.len() > MAX_METADATA_BYTES {
            return Err(refuse(format!(
                "metadata.yaml is not a regular file of at most {MAX_METADATA_BYTES} bytes \
                 ({} bytes{})",
                m.len(),
                if m.is_file() {
                    ""
                } else {
                    ", not a regular file"
                }
            )));
        }
        let mut text = String::new();
        std::fs::File::open(&meta)
            .and_then(|f| f.take(MAX_METADATA_BYTES).read_to_string(&mut text))
            .map_err(|source| RosError::Io {
                path: meta.display().to_string(),
                source,
            })?;
        let mut in_list = false;
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("relative_file_paths:") {
                in_list = true;
            } else if in_list && let Some(name) = t.strip_prefix("- ") {
                names.push(name.trim().trim_matches(['"', '\'']).to_string());
            } else if in_list && !t.is_empty() {
                in_list = false;
            }
            if names.len() > MAX_STORAGE_FILES {
                return Err(refuse(format!(
                    "metadata.yaml lists more than {MAX_STORAGE_FILES} storage files"
                )));
            }
        }
    } else {
        for e in std::fs::read_dir(dir).map_err(io)? {
            let e = e.map_err(io)?;
            let n = e.file_name().to_string_lossy().into_owned();
            if n.ends_with(".mcap") || n.ends_with(".db3") || n.ends_with(".bag") {
                names.push(n);
            }
            if names.len() > MAX_STORAGE_FILES {
                return Err(refuse(format!(
                    "more than {MAX_STORAGE_FILES} storage files in the directory"
                )));
            }
        }
        names.sort();
    }
    let canon_dir = dir.canonicalize().map_err(io)?;
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for n in names {
        let shown = crate::cut(&n);
        if n.is_empty() || n.contains(['/', '\\', '\0']) || n.contains("..") {
            return Err(refuse(format!(
                "metadata.yaml lists {shown:?} outside the bag directory"
            )));
        }
        let p = dir.join(&n);
        if n.ends_with(".zstd") {
            return Err(refuse(format!(
                "{shown} is a compressed bag file; decompress it first (`ros2 bag decompress`)"
            )));
        }
        let f = match p.extension().and_then(|e| e.to_str()) {
            Some("mcap") => BagFormat::Ros2Mcap,
            Some("db3") => BagFormat::Ros2Sqlite,
            Some("bag") => BagFormat::Ros1,
            _ => continue,
        };
        let Ok(m) = std::fs::metadata(&p) else {
            return Err(refuse(format!(
                "metadata.yaml lists {shown}, which is missing"
            )));
        };
        if !m.is_file() {
            return Err(refuse(format!("{shown} is not a regular file")));
        }
        let canon = p.canonicalize().map_err(io)?;
        if canon.parent() != Some(canon_dir.as_path()) {
            return Err(refuse(format!(
                "{shown} leads outside the bag directory (to {})",
                crate::cut(&canon.display().to_string())
            )));
        }
        if !seen.insert(file_identity(&m, canon)) {
            return Err(refuse(format!(
                "metadata.yaml lists {shown} twice, or a link to a file it lists (each storage \
                 file is read once)"
            )));
        }
        out.push((p, f));
    }
    Ok(out)
}

/// What makes two directory entries one file: device and inode (a hard link or a symbolic link
/// is the file it names), else the canonical path.
#[cfg(unix)]
fn file_identity(m: &std::fs::Metadata, _canon: PathBuf) -> (u64, u64, PathBuf) {
    use std::os::unix::fs::MetadataExt;
    (m.dev(), m.ino(), PathBuf::new())
}

#[cfg(not(unix))]
fn file_identity(_m: &std::fs::Metadata, canon: PathBuf) -> (u64, u64, PathBuf) {
    (0, 0, canon)
}

/// Read a bag (file or ROS 2 bag directory; split bags are read file by file, in order).
pub fn read_bag(path: &Path) -> Result<Bag, RosError> {
    let files = if path.is_dir() {
        let f = bag_files(path)?;
        if f.is_empty() {
            return Err(RosError::Format(format!(
                "{}: no .mcap or .db3 storage file in the directory",
                path.display()
            )));
        }
        f
    } else {
        // A FIFO or a device would block or never end: only a regular file is a bag.
        let m = std::fs::metadata(path).map_err(|source| RosError::Io {
            path: path.display().to_string(),
            source,
        })?;
        if !m.is_file() {
            return Err(RosError::Format(format!(
                "{}: not a regular file (a bag is a file or a bag directory)",
                path.display()
            )));
        }
        let Some(fmt) = detect(path)? else {
            return Err(RosError::Format(format!(
                "{}: not a ROS bag (no `#ROSBAG V2.0`, SQLite or ROS 2 MCAP header)",
                path.display()
            )));
        };
        vec![(path.to_path_buf(), fmt)]
    };
    let mut stored = 0u64;
    for (f, _) in &files {
        let m = std::fs::metadata(f).map_err(|source| RosError::Io {
            path: f.display().to_string(),
            source,
        })?;
        stored = stored.saturating_add(m.len());
    }
    let mut c = Collector::new(path, stored);
    for (f, fmt) in &files {
        c.path = f.display().to_string();
        match fmt {
            BagFormat::Ros1 => ros1::read(f, &mut c)?,
            BagFormat::Ros2Mcap => ros2_mcap::read(f, &mut c)?,
            BagFormat::Ros2Sqlite => ros2_sqlite::read(f, &mut c)?,
        }
    }
    c.path = path.display().to_string();
    Ok(c.finish(path, files[0].1))
}

/// Read a single-file bag (ROS 1 `.bag`, ROS 2 MCAP or `.db3`) from bytes in memory; `name`
/// stands for the path in [`Bag::path`] and in errors. The same readers as [`read_bag`], over
/// the bytes instead of a file (what the fuzz targets `ros1_bag`, `ros2_mcap_bag` and
/// `ros2_sqlite_bag` drive).
pub fn read_bag_bytes(name: &str, data: &[u8]) -> Result<Bag, RosError> {
    let fmt = match by_magic(data) {
        Some(BagFormat::Ros2Mcap) if !ros2_mcap::is_ros2_from(name, (data, data.len() as u64)) => {
            None
        }
        f => f,
    };
    let Some(fmt) = fmt else {
        return Err(RosError::Format(format!(
            "{name}: not a ROS bag (no `#ROSBAG V2.0`, SQLite or ROS 2 MCAP header)"
        )));
    };
    let path = Path::new(name);
    let mut c = Collector::new(path, data.len() as u64);
    match fmt {
        BagFormat::Ros1 => {
            ros1::read_from(&mut std::io::Cursor::new(data), data.len() as u64, &mut c)?;
        }
        BagFormat::Ros2Mcap => ros2_mcap::read_from((data, data.len() as u64), &mut c)?,
        BagFormat::Ros2Sqlite => ros2_sqlite::read_bytes(data, &mut c)?,
    }
    Ok(c.finish(path, fmt))
}
