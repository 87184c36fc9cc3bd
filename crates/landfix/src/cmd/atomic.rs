//! Output files are never clobbered by a failed run: [`AtomicFile`] writes to a temporary file
//! beside the target and renames it over the target only on [`AtomicFile::commit`]; dropped
//! without commit (an error, bad input), the temporary file is removed and the target is untouched.
//! [`refuse_same_file`] stops an output from overwriting an input.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// A file being written; becomes `target` on [`AtomicFile::commit`].
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    file: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Start writing `target` (through a temporary file in the same directory).
    pub fn create(target: &Path) -> Result<Self> {
        if target.is_dir() {
            bail!("writing {}: is a directory", target.display());
        }
        let name = target
            .file_name()
            .with_context(|| format!("writing {}: not a file name", target.display()))?;
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp-{}", std::process::id()));
        let tmp = target.with_file_name(tmp_name);
        let f = File::create(&tmp).with_context(|| format!("creating {}", target.display()))?;
        Ok(Self {
            target: target.to_path_buf(),
            tmp,
            file: Some(BufWriter::new(f)),
        })
    }

    /// Flush, sync and rename over the target.
    pub fn commit(mut self) -> Result<()> {
        let ctx = || format!("writing {}", self.target.display());
        if let Some(f) = self.file.take() {
            let f = f
                .into_inner()
                .map_err(|e| e.into_error())
                .with_context(ctx)?;
            f.sync_all().with_context(ctx)?;
        }
        std::fs::rename(&self.tmp, &self.target).with_context(ctx)
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.file {
            Some(f) => f.write(buf),
            None => Err(std::io::Error::other("file already committed")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.file {
            Some(f) => f.flush(),
            None => Ok(()),
        }
    }
}

/// Seekable, so an MCAP writer can patch its header (`replay --mcap`).
impl std::io::Seek for AtomicFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        match &mut self.file {
            Some(f) => f.seek(pos),
            None => Err(std::io::Error::other("file already committed")),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `bytes` to `path` atomically.
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes.as_ref())
        .with_context(|| format!("writing {}", path.display()))?;
    f.commit()
}

/// Error when `output` names the same file as any of `inputs` (same canonical path or, for hard
/// links, the same device and inode).
pub fn refuse_same_file(output: &Path, inputs: &[&Path]) -> Result<()> {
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
            bail!(
                "output {} is the input {}: refusing to overwrite it",
                output.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// Error when an input lies in the output folder `dir` under a name the command writes there
/// (`writes(file_name)`): the atomic rename at the end would replace it.
pub fn refuse_inputs_in(dir: &Path, writes: impl Fn(&str) -> bool, inputs: &[&Path]) -> Result<()> {
    let Ok(dir) = dir.canonicalize() else {
        return Ok(()); // not there yet: holds no input
    };
    for input in inputs {
        let (Ok(c), Some(name)) = (input.canonicalize(), input.file_name()) else {
            continue;
        };
        if c.parent() == Some(dir.as_path()) && writes(&name.to_string_lossy()) {
            bail!(
                "input {} would be overwritten by this command's output in {}: choose another --out",
                input.display(),
                dir.display()
            );
        }
    }
    Ok(())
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

/// Standard output, or a file written atomically.
pub enum Output {
    /// Standard output.
    Stdout(BufWriter<std::io::Stdout>),
    /// A file, renamed into place by [`Output::finish`].
    File(AtomicFile),
}

impl Output {
    /// `path`, or standard output when `None`.
    pub fn open(path: Option<&Path>) -> Result<Self> {
        Ok(match path {
            Some(p) => Self::File(AtomicFile::create(p)?),
            None => Self::Stdout(BufWriter::new(std::io::stdout())),
        })
    }

    /// Flush (and for a file, rename into place).
    pub fn finish(self) -> Result<()> {
        match self {
            Self::Stdout(mut s) => s.flush().context("writing standard output"),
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
    tmp: PathBuf,
    committed: bool,
}

impl StagingDir {
    /// Stage outputs for the folder `target` (created at commit if missing).
    pub fn create(target: &Path) -> Result<Self> {
        if target.exists() && !target.is_dir() {
            bail!(
                "writing {}: exists and is not a directory",
                target.display()
            );
        }
        let name = target
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_else(|| "out".into());
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp-{}", std::process::id()));
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
        let tmp = parent.join(tmp_name);
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        Ok(Self {
            target: target.to_path_buf(),
            tmp,
            committed: false,
        })
    }

    /// Where the library writes.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Move every staged file (recursively) over its namesake in the target folder.
    pub fn commit(mut self) -> Result<()> {
        std::fs::create_dir_all(&self.target)
            .with_context(|| format!("creating {}", self.target.display()))?;
        move_tree(&self.tmp, &self.target)?;
        self.committed = true;
        let _ = std::fs::remove_dir_all(&self.tmp);
        Ok(())
    }
}

/// Run `write` on a staging folder for `dir`, then move what it wrote into `dir`
/// ([`StagingDir`]); on error nothing in `dir` changes. Returns `write`'s result.
pub fn staged<T>(dir: &Path, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
    let stage = StagingDir::create(dir)?;
    let t = write(stage.path())?;
    stage.commit()?;
    Ok(t)
}

/// Write the `--export` files (`STEM.geojson`, `.kml`, `.gpx`) of `tracks` into `dir`, staged;
/// say on stderr which tracks were left out (fewer than 2 valid points), what the time axis is,
/// and which files were written.
pub fn write_export(
    dir: &Path,
    stem: &str,
    tracks: &[landfix_io::export::Track],
    time: &landfix_io::export::TrackTime,
) -> Result<()> {
    let written = staged(dir, |d| {
        landfix_io::export::write_all(d, stem, tracks, time)
            .with_context(|| format!("exporting to {}", dir.display()))
    })?;
    for name in &written.omitted {
        eprintln!("export: track `{name}` left out: fewer than 2 valid positions");
    }
    if written.omitted.len() == tracks.len() {
        eprintln!("export: no track has valid positions; the files hold no track");
    }
    eprintln!("export times: {}", time.note);
    for f in written.files {
        eprintln!(
            "wrote {}",
            dir.join(f.file_name().unwrap_or_default()).display()
        );
    }
    Ok(())
}

fn move_tree(from: &Path, to: &Path) -> Result<()> {
    let entries = std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))?;
    for e in entries {
        let e = e.with_context(|| format!("reading {}", from.display()))?;
        let dest = to.join(e.file_name());
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            std::fs::create_dir_all(&dest)
                .with_context(|| format!("creating {}", dest.display()))?;
            move_tree(&e.path(), &dest)?;
        } else {
            if let Ok(f) = File::open(e.path()) {
                let _ = f.sync_all();
            }
            std::fs::rename(e.path(), &dest)
                .with_context(|| format!("writing {}", dest.display()))?;
        }
    }
    Ok(())
}

impl Drop for StagingDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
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
}
