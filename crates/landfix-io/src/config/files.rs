//! The files of a daemon configuration: reading the TOML text (bounded), resolving its relative
//! paths against its folder, what it makes a run read, and whether its sources exist.

use std::path::PathBuf;

use super::{CanSource, ConfigError, DaemonConfig};

/// Largest configuration file read, bytes (one with every key and comment is ≈ 10 KB).
pub const MAX_CONFIG_BYTES: u64 = 4 << 20;

/// The text of a configuration file (daemon or estimator), bounded: a file larger than
/// [`MAX_CONFIG_BYTES`] is refused after a `stat` (a sparse 1.5 GB file is not read), and a FIFO
/// or device is read up to the same cap. The error names the path.
pub fn read_config_text(path: &std::path::Path) -> Result<String, ConfigError> {
    use std::io::Read;
    let err = |why: String| ConfigError::Read(format!("reading {}: {why}", path.display()));
    let f = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let meta = f.metadata().map_err(|e| err(e.to_string()))?;
    if meta.is_dir() {
        return Err(err("is a directory".into()));
    }
    let too_big = || {
        err(format!(
            "larger than {MAX_CONFIG_BYTES} bytes: not a configuration file"
        ))
    };
    if meta.len() > MAX_CONFIG_BYTES {
        return Err(too_big());
    }
    let mut bytes = Vec::new();
    f.take(MAX_CONFIG_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| err(e.to_string()))?;
    if bytes.len() as u64 > MAX_CONFIG_BYTES {
        return Err(too_big());
    }
    String::from_utf8(bytes).map_err(|e| err(format!("not UTF-8 text ({e})")))
}

impl DaemonConfig {
    /// Resolve every relative path of the file against `base_dir`, the folder of the file:
    /// device paths, captures, arrival sidecars, DBC files, `[state] file` and `[record] path`
    /// (an empty path stays empty, an absolute one as it is). `run`, `config check` and
    /// `replay --devices` read the same files whatever the working directory.
    pub fn resolve_paths(&mut self, base_dir: &std::path::Path) {
        let fix = |p: &mut PathBuf| {
            if !p.as_os_str().is_empty() && p.is_relative() {
                *p = base_dir.join(&*p);
            }
        };
        for d in &mut self.serial {
            fix(&mut d.path);
            d.file.iter_mut().chain(d.arrivals.iter_mut()).for_each(fix);
        }
        for d in &mut self.can {
            fix(&mut d.dbc);
            d.path
                .iter_mut()
                .chain(&mut d.file)
                .chain(&mut d.arrivals)
                .for_each(fix);
        }
        self.state.iter_mut().for_each(|s| fix(&mut s.file));
        self.record.iter_mut().for_each(|r| fix(&mut r.path));
    }

    /// True when every source is a capture (a serial `file` or a regular file as `path`, a
    /// candump log): the run ends when they have been played.
    pub fn no_live_source(&self) -> bool {
        let file = |p: &std::path::Path| std::fs::metadata(p).is_ok_and(|m| m.is_file());
        self.n_sources() > 0
            && self.serial.iter().all(|d| file(d.source_path()))
            && self.can.iter().all(|d| d.source == CanSource::CandumpLog)
    }

    /// What would stop `run` from producing anything: no sources, device paths, log files or DBC
    /// files that do not exist. Empty when the sources look usable.
    pub fn source_problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        let ros2_in = self.ros2.as_ref().is_some_and(|r| r.subscribes());
        if self.n_sources() == 0 && !ros2_in {
            p.push(
                "no [[serial]] or [[can]] source and no [ros2] subscribe: nothing to read"
                    .to_string(),
            );
        }
        let mut missing = |what: String, path: &std::path::Path| {
            if !path.exists() {
                p.push(format!("{what}: {} does not exist", path.display()));
            }
        };
        for d in &self.serial {
            missing(format!("serial {:?} path", d.name), d.source_path());
        }
        for d in &self.can {
            match d.source {
                CanSource::Slcan => d
                    .path
                    .iter()
                    .for_each(|x| missing(format!("can {:?} path", d.name), x)),
                CanSource::CandumpLog => d
                    .file
                    .iter()
                    .for_each(|x| missing(format!("can {:?} file", d.name), x)),
                CanSource::Socketcan => {}
            }
            missing(format!("can {:?} dbc", d.name), &d.dbc);
        }
        p
    }

    /// True when no source can be opened now: every serial path, slcan path and candump log is
    /// missing and no SocketCAN interface exists (`/sys/class/net/IF`). `run` fails at once on
    /// such a file unless told to wait for devices.
    pub fn no_source_present(&self) -> bool {
        let serial = self.serial.iter().any(|d| d.path.exists());
        let can = self.can.iter().any(|d| match d.source {
            CanSource::Slcan => d.path.as_ref().is_some_and(|p| p.exists()),
            CanSource::CandumpLog => d.file.as_ref().is_some_and(|p| p.exists()),
            CanSource::Socketcan => d
                .interface
                .as_ref()
                .is_some_and(|i| std::path::Path::new("/sys/class/net").join(i).exists()),
        });
        !(serial || can)
    }

    /// Every file this configuration makes a run read, relative paths resolved against `base`
    /// (the TOML file's folder for `replay --devices`, `.` for `run`): captures and device
    /// paths, their arrival sidecars (given, or the default `<stem>.arrivals.csv`), candump logs,
    /// slcan devices, DBC files and the state file. Outputs are checked against these
    /// ([`crate::outfile::RunFiles`]).
    pub fn input_files(&self, base: &std::path::Path) -> Vec<PathBuf> {
        let mut v = Vec::new();
        let mut capture = |file: &std::path::Path, arrivals: Option<&PathBuf>| {
            let file = base.join(file);
            v.push(match arrivals {
                Some(a) => base.join(a),
                None => crate::sidecar::default_path(&file),
            });
            v.push(file);
        };
        for d in &self.serial {
            capture(d.source_path(), d.arrivals.as_ref());
        }
        for d in &self.can {
            if let Some(f) = &d.file {
                capture(f, d.arrivals.as_ref());
            }
        }
        for d in &self.can {
            v.extend(d.path.iter().chain([&d.dbc]).map(|p| base.join(p)));
        }
        v.extend(self.state.iter().map(|s| base.join(&s.file)));
        v
    }
}
