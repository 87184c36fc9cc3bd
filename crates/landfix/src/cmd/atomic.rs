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
