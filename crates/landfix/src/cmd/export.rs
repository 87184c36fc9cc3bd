//! The `--export` files (GeoJSON / KML / GPX) of `replay` and `eval-dataset`: a sink that
//! collects the fused track, and the staged write of the files.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use landfix_core::Solution;
use landfix_io::export::{Track, TrackTime};
use landfix_io::pipeline::{PipelineError, Sink};

/// Export rate of the fused track, Hz.
const EXPORT_RATE_HZ: f64 = 10.0;

/// Write the `--export` files (`STEM.geojson`, `.kml`, `.gpx`) of `tracks` into `dir`, staged;
/// say on stderr which tracks were left out (fewer than 2 valid points), what the time axis is,
/// and which files were written.
pub fn write_export(dir: &Path, stem: &str, tracks: &[Track], time: &TrackTime) -> Result<()> {
    let written = landfix_io::outfile::staged::<_, anyhow::Error>(dir, |d| {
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

/// The fused track of a replay, valid solutions thinned to [`EXPORT_RATE_HZ`] (memory grows at
/// 10 points/s, not at the output rate), written as `replay.*` into `dir` on finish.
pub struct ExportSink {
    dir: PathBuf,
    track: Track,
    time: TrackTime,
}

impl ExportSink {
    /// Export into `dir` with the time base `time`.
    pub fn new(dir: &Path, time: TrackTime) -> Self {
        Self {
            dir: dir.to_path_buf(),
            track: Track {
                name: "landfix replay".into(),
                points: Vec::new(),
            },
            time,
        }
    }

    /// Append valid solutions to the track at ≤ EXPORT_RATE_HZ.
    pub fn collect(&mut self, sols: &[Solution]) {
        let thinned = Track::from_solutions("", sols, EXPORT_RATE_HZ).points;
        for p in thinned {
            if self
                .track
                .points
                .last()
                .is_none_or(|q| p.t_s - q.t_s >= 1.0 / EXPORT_RATE_HZ - 1e-9)
            {
                self.track.points.push(p);
            }
        }
    }

    /// Write the files.
    pub fn write(self) -> Result<()> {
        write_export(&self.dir, "replay", &[self.track], &self.time)
    }
}

impl Sink for ExportSink {
    fn write(&mut self, sols: &[Solution]) -> Result<(), PipelineError> {
        self.collect(sols);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        ExportSink::write(*self).map_err(|e| PipelineError::Other(e.into()))
    }
}
