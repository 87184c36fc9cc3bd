//! The output-file policy of every command that writes files: an output is **staged** (written
//! to a temporary file or folder beside its target, through `tempfile`) and **committed** (renamed
//! into place) only when the whole run succeeded; a run that fails drops the stage, which
//! removes it, so nothing is left behind and no existing output is replaced. An output is never
//! an input: [`refuse_same_file`] (same path or same inode) and [`refuse_inputs_in`] (an input
//! inside the output folder under a name the command writes) refuse before anything is written.
//!
//! - [`OutFile`]: one file (seekable, so an MCAP writer can patch its header). A target that
//!   exists and is a character device (`/dev/null`, a terminal) or a FIFO is written directly,
//!   not staged: there is no file to replace, and the node is never replaced by a regular file.
//!   Any other target that exists and is not a regular file (a block device, a socket) is refused.
//! - [`Output`]: standard output or an [`OutFile`].
//! - [`StagingDir`] / [`staged`]: a folder of outputs written by a library.
//! - [`RunFiles`]: the one registry of a run's inputs and outputs that every output is checked
//!   against before anything is written (canonical path, and device + inode).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Why an output could not be written, or was refused.
#[derive(Debug, thiserror::Error)]
pub enum OutFileError {
    /// A file system operation on `path` failed.
    #[error("{what} {}: {source}", path.display())]
    Io {
        /// What was being done ("creating", "writing", …).
        what: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The output is not writable as asked (a directory, an input, …).
    #[error("{0}")]
    Refused(String),
}

fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> OutFileError + 'a {
    move |source| OutFileError::Io {
        what,
        path: path.to_path_buf(),
        source,
    }
}

/// The folder a target lives in (`.` for a bare file name).
fn parent_of(target: &Path) -> &Path {
    target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// A file being written; becomes `target` on [`OutFile::commit`], vanishes when dropped before.
pub struct OutFile {
    target: PathBuf,
    file: Option<Sink>,
}

/// Where an [`OutFile`]'s bytes go.
enum Sink {
    /// A temporary file beside the target, renamed over it at commit.
    Staged(BufWriter<tempfile::NamedTempFile>),
    /// An existing character device or FIFO, written in place.
    Direct(BufWriter<File>),
}

/// What an existing non-regular target is: `Some(true)` written directly (character device,
/// FIFO), `Some(false)` refused (block device, socket), `None` a regular file, a directory or
/// nothing there.
#[cfg(unix)]
fn special_target(target: &Path) -> Option<bool> {
    use std::os::unix::fs::FileTypeExt;
    let t = std::fs::metadata(target).ok()?.file_type();
    if t.is_char_device() || t.is_fifo() {
        Some(true)
    } else if t.is_block_device() || t.is_socket() {
        Some(false)
    } else {
        None
    }
}

#[cfg(not(unix))]
fn special_target(_: &Path) -> Option<bool> {
    None
}

impl OutFile {
    /// Start writing `target` (through a temporary file in the same directory).
    pub fn create(target: &Path) -> Result<Self, OutFileError> {
        if target.is_dir() {
            return Err(OutFileError::Refused(format!(
                "writing {}: is a directory",
                target.display()
            )));
        }
        if target.file_name().is_none() {
            return Err(OutFileError::Refused(format!(
                "writing {}: not a file name",
                target.display()
            )));
        }
        match special_target(target) {
            Some(true) => {
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(target)
                    .map_err(io("opening", target))?;
                return Ok(Self {
                    target: target.to_path_buf(),
                    file: Some(Sink::Direct(BufWriter::new(f))),
                });
            }
            Some(false) => {
                return Err(OutFileError::Refused(format!(
                    "writing {}: a block device or socket, not a file",
                    target.display()
                )));
            }
            None => {}
        }
        let tmp = tempfile::Builder::new()
            .prefix(".landfix-")
            .tempfile_in(parent_of(target))
            .map_err(io("creating", target))?;
        Ok(Self {
            target: target.to_path_buf(),
            file: Some(Sink::Staged(BufWriter::new(tmp))),
        })
    }

    /// The file this becomes.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flush, sync and rename over the target.
    pub fn commit(mut self) -> Result<(), OutFileError> {
        let f = match self.file.take() {
            None => return Ok(()),
            Some(Sink::Direct(mut f)) => return f.flush().map_err(io("writing", &self.target)),
            Some(Sink::Staged(f)) => f,
        };
        let tmp = f
            .into_inner()
            .map_err(|e| e.into_error())
            .map_err(io("writing", &self.target))?;
        tmp.as_file()
            .sync_all()
            .map_err(io("writing", &self.target))?;
        tmp.persist(&self.target)
            .map_err(|e| e.error)
            .map_err(io("writing", &self.target))?;
        Ok(())
    }
}

impl Write for OutFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.file {
            Some(Sink::Staged(f)) => f.write(buf),
            Some(Sink::Direct(f)) => f.write(buf),
            None => Err(std::io::Error::other("file already committed")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.file {
            Some(Sink::Staged(f)) => f.flush(),
            Some(Sink::Direct(f)) => f.flush(),
            None => Ok(()),
        }
    }
}

/// Seekable, so an MCAP writer can patch its header (`replay --mcap`).
impl std::io::Seek for OutFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        match &mut self.file {
            Some(Sink::Staged(f)) => f.seek(pos),
            Some(Sink::Direct(f)) => f.seek(pos),
            None => Err(std::io::Error::other("file already committed")),
        }
    }
}

/// Write `bytes` to `path`, staged.
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> Result<(), OutFileError> {
    let mut f = OutFile::create(path)?;
    f.write_all(bytes.as_ref()).map_err(io("writing", path))?;
    f.commit()
}

/// Error when `output` names the same file as any of `inputs` (same canonical path or, for hard
/// links, the same device and inode).
pub fn refuse_same_file(output: &Path, inputs: &[&Path]) -> Result<(), OutFileError> {
    let Ok(out_meta) = std::fs::metadata(output) else {
        return Ok(()); // does not exist yet: cannot be an input
    };
    for input in inputs {
        let Ok(in_meta) = std::fs::metadata(input) else {
            continue;
        };
        let same_path = matches!(
            (output.canonicalize(), input.canonicalize()),
            (Ok(a), Ok(b)) if a == b
        );
        if same_path || same_inode(&out_meta, &in_meta) {
            return Err(OutFileError::Refused(format!(
                "output {} is the input {}: refusing to overwrite it",
                output.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// Error when an input lies in the output folder `dir` under a name the command writes there
/// (`writes(file_name)`): the rename at commit would replace it.
pub fn refuse_inputs_in(
    dir: &Path,
    writes: impl Fn(&str) -> bool,
    inputs: &[&Path],
) -> Result<(), OutFileError> {
    let Ok(dir) = dir.canonicalize() else {
        return Ok(()); // not there yet: holds no input
    };
    for input in inputs {
        let (Ok(c), Some(name)) = (input.canonicalize(), input.file_name()) else {
            continue;
        };
        if c.parent() == Some(dir.as_path()) && writes(&name.to_string_lossy()) {
            return Err(OutFileError::Refused(format!(
                "input {} would be overwritten by this command's output in {}: choose another --out",
                input.display(),
                dir.display()
            )));
        }
    }
    Ok(())
}

/// One file's identity: its canonical path (for a path that does not exist yet: its folder's
/// canonical path and its name) and, when it exists, its device and inode (hard links).
#[derive(Debug, Clone)]
struct FileId {
    path: PathBuf,
    node: Option<(u64, u64)>,
    /// An existing folder (every existing file inside it is an input).
    dir: bool,
    /// A character device (`/dev/null`): written in place, nothing to replace or mix.
    chardev: bool,
}

impl FileId {
    fn of(p: &Path) -> Self {
        let meta = std::fs::metadata(p).ok();
        let path = p
            .canonicalize()
            .ok()
            .or_else(|| Some(parent_of(p).canonicalize().ok()?.join(p.file_name()?)))
            .unwrap_or_else(|| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()));
        Self {
            path,
            node: meta.as_ref().and_then(node_of),
            dir: meta.as_ref().is_some_and(std::fs::Metadata::is_dir),
            chardev: meta.as_ref().is_some_and(is_chardev),
        }
    }

    fn same(&self, other: &Self) -> bool {
        self.path == other.path || (self.node.is_some() && self.node == other.node)
    }
}

#[cfg(unix)]
fn node_of(m: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn node_of(_: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}

#[cfg(unix)]
fn is_chardev(m: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::FileTypeExt;
    m.file_type().is_char_device()
}

#[cfg(not(unix))]
fn is_chardev(_: &std::fs::Metadata) -> bool {
    false
}

/// The one registry of a run's files: every file the run reads is declared an [`input`]
/// (a folder, such as a ROS 2 bag folder, declares every file inside it), and every output is
/// declared with [`output`] before anything is written, which refuses an output that is an input
/// (same canonical path, or same device and inode: hard links, symlinks) or the same file as an
/// earlier output (two writers mixed into one file). Character devices (`/dev/null`) are written
/// in place ([`OutFile`]) and never clash.
///
/// [`input`]: RunFiles::input
/// [`output`]: RunFiles::output
#[derive(Debug, Default)]
pub struct RunFiles {
    inputs: Vec<(PathBuf, FileId)>,
    outputs: Vec<(PathBuf, FileId)>,
}

impl RunFiles {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Declare a file (or folder) the run reads.
    pub fn input(&mut self, p: &Path) -> &mut Self {
        self.inputs.push((p.to_path_buf(), FileId::of(p)));
        self
    }

    /// Declare an output: an error when it is an input, lies inside an input folder and exists,
    /// or is the same file as an output declared before.
    pub fn output(&mut self, p: &Path) -> Result<&mut Self, OutFileError> {
        let id = FileId::of(p);
        if id.chardev {
            return Ok(self);
        }
        let exists = id.node.is_some();
        for (q, i) in &self.inputs {
            let inside = i.dir && exists && id.path.starts_with(&i.path) && id.path != i.path;
            if id.same(i) || inside {
                return Err(OutFileError::Refused(format!(
                    "output {} is the input {}{}: refusing to overwrite it",
                    p.display(),
                    q.display(),
                    if inside { " (a file inside it)" } else { "" }
                )));
            }
        }
        if let Some((q, _)) = self.outputs.iter().find(|(_, o)| id.same(o)) {
            return Err(OutFileError::Refused(format!(
                "output {} is also the output {}: two outputs would be mixed into one file; \
                 refusing to overwrite it",
                p.display(),
                q.display()
            )));
        }
        self.outputs.push((p.to_path_buf(), id));
        Ok(self)
    }
}

#[cfg(unix)]
fn same_inode(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_inode(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

/// Standard output, or a file written staged.
pub enum Output {
    /// Standard output.
    Stdout(BufWriter<std::io::Stdout>),
    /// A file, renamed into place by [`Output::finish`].
    File(OutFile),
}

impl Output {
    /// `path`, or standard output when `None`.
    pub fn open(path: Option<&Path>) -> Result<Self, OutFileError> {
        Ok(match path {
            Some(p) => Self::File(OutFile::create(p)?),
            None => Self::Stdout(BufWriter::new(std::io::stdout())),
        })
    }

    /// Flush (and for a file, rename into place).
    pub fn finish(self) -> Result<(), OutFileError> {
        match self {
            Self::Stdout(mut s) => s
                .flush()
                .map_err(io("writing", Path::new("standard output"))),
            Self::File(f) => f.commit(),
        }
    }
}

impl Write for Output {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Self::Stdout(s) => s.write(buf),
            Self::File(f) => f.write(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Self::Stdout(s) => s.flush(),
            Self::File(f) => f.flush(),
        }
    }
}

/// A folder of outputs written by a library (simulation files, plots, exports): the library
/// writes into [`StagingDir::path`], a temporary folder beside the target, and
/// [`StagingDir::commit`] moves each finished file over its namesake in the target. A failed run
/// (the staging folder dropped without commit) leaves the target folder as it was, and no file in
/// it is ever half-written. Files of the target that the run did not write are left alone.
pub struct StagingDir {
    target: PathBuf,
    tmp: tempfile::TempDir,
}

impl StagingDir {
    /// Stage outputs for the folder `target` (created at commit if missing).
    pub fn create(target: &Path) -> Result<Self, OutFileError> {
        if target.exists() && !target.is_dir() {
            return Err(OutFileError::Refused(format!(
                "writing {}: exists and is not a directory",
                target.display()
            )));
        }
        let parent = parent_of(target);
        std::fs::create_dir_all(parent).map_err(io("creating", parent))?;
        let tmp = tempfile::Builder::new()
            .prefix(".landfix-")
            .tempdir_in(parent)
            .map_err(io("creating", parent))?;
        Ok(Self {
            target: target.to_path_buf(),
            tmp,
        })
    }

    /// Where the library writes.
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// Move every staged file (recursively) over its namesake in the target folder.
    pub fn commit(self) -> Result<(), OutFileError> {
        std::fs::create_dir_all(&self.target).map_err(io("creating", &self.target))?;
        move_tree(self.tmp.path(), &self.target)
        // `self.tmp` (now empty folders) is removed on drop.
    }
}

/// Run `write` on a staging folder for `dir`, then move what it wrote into `dir`
/// ([`StagingDir`]); on error nothing in `dir` changes. Returns `write`'s result.
pub fn staged<T, E: From<OutFileError>>(
    dir: &Path,
    write: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<T, E> {
    let stage = StagingDir::create(dir)?;
    let t = write(stage.path())?;
    stage.commit()?;
    Ok(t)
}

fn move_tree(from: &Path, to: &Path) -> Result<(), OutFileError> {
    let entries = std::fs::read_dir(from).map_err(io("reading", from))?;
    for e in entries {
        let e = e.map_err(io("reading", from))?;
        let dest = to.join(e.file_name());
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            std::fs::create_dir_all(&dest).map_err(io("creating", &dest))?;
            move_tree(&e.path(), &dest)?;
        } else {
            if let Ok(f) = File::open(e.path()) {
                let _ = f.sync_all();
            }
            std::fs::rename(e.path(), &dest).map_err(io("writing", &dest))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_staged_folder_replaces_only_what_it_wrote_and_only_on_commit() {
        let base = std::env::temp_dir().join(format!("landfix-staging-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let target = base.join("out");
        std::fs::create_dir_all(target.join("plots")).unwrap();
        std::fs::write(target.join("keep.txt"), "mine").unwrap();
        std::fs::write(target.join("a.csv"), "old").unwrap();
        // A failed run: nothing changes.
        {
            let s = StagingDir::create(&target).unwrap();
            std::fs::write(s.path().join("a.csv"), "half").unwrap();
        }
        assert_eq!(
            std::fs::read_to_string(target.join("a.csv")).unwrap(),
            "old"
        );
        // A good run: its files replace their namesakes, others stay.
        let s = StagingDir::create(&target).unwrap();
        std::fs::create_dir_all(s.path().join("plots")).unwrap();
        std::fs::write(s.path().join("a.csv"), "new").unwrap();
        std::fs::write(s.path().join("plots").join("p.png"), "png").unwrap();
        let tmp = s.path().to_path_buf();
        s.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(target.join("a.csv")).unwrap(),
            "new"
        );
        assert_eq!(
            std::fs::read_to_string(target.join("keep.txt")).unwrap(),
            "mine"
        );
        assert!(target.join("plots").join("p.png").exists());
        assert!(!tmp.exists(), "staging folder removed");
        let _ = std::fs::remove_dir_all(&base);
    }

    #[test]
    fn a_file_appears_only_on_commit_and_nothing_is_left_on_drop() {
        let base = tempfile::tempdir().unwrap();
        let target = base.path().join("a.csv");
        std::fs::write(&target, "old").unwrap();
        {
            let mut f = OutFile::create(&target).unwrap();
            f.write_all(b"half").unwrap();
        }
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(std::fs::read_dir(base.path()).unwrap().count(), 1);
        write(&target, "new").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(std::fs::read_dir(base.path()).unwrap().count(), 1);
    }

    #[test]
    fn the_registry_refuses_inputs_folders_and_doubled_outputs() {
        let base = tempfile::tempdir().unwrap();
        let bag = base.path().join("bag");
        std::fs::create_dir_all(&bag).unwrap();
        std::fs::write(bag.join("metadata.yaml"), "x").unwrap();
        std::fs::write(base.path().join("in.jsonl"), "x").unwrap();
        let mut files = RunFiles::new();
        files.input(&bag).input(&base.path().join("in.jsonl"));
        // A file inside the input folder, the input itself through `..`, a symlink to it.
        let e = files.output(&bag.join("metadata.yaml")).unwrap_err();
        assert!(e.to_string().contains("refusing to overwrite"), "{e}");
        assert!(files.output(&bag.join("../in.jsonl")).is_err());
        #[cfg(unix)]
        {
            let link = base.path().join("link.csv");
            std::os::unix::fs::symlink(base.path().join("in.jsonl"), &link).unwrap();
            assert!(files.output(&link).is_err());
        }
        // A new file in the bag folder is no input; the same new path twice is refused.
        files.output(&bag.join("new.csv")).unwrap();
        let out = base.path().join("out.csv");
        files.output(&out).unwrap();
        let e = files
            .output(&base.path().join(".").join("out.csv"))
            .unwrap_err();
        assert!(e.to_string().contains("mixed into one file"), "{e}");
        // A character device is written in place, however often.
        files.output(Path::new("/dev/zero")).unwrap();
        files.output(Path::new("/dev/zero")).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn a_character_device_is_written_in_place_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        // `/dev/zero` discards writes like `/dev/null` (which some machines have lost to a
        // regular file already).
        let dev = Path::new("/dev/zero");
        if !std::fs::metadata(dev).is_ok_and(|m| m.file_type().is_char_device()) {
            return;
        }
        let mut f = OutFile::create(dev).unwrap();
        f.write_all(b"gone").unwrap();
        f.commit().unwrap();
        let t = std::fs::metadata(dev).unwrap().file_type();
        assert!(t.is_char_device(), "{} is still a device", dev.display());
    }
}
