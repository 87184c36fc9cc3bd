//! The `--export` files (GeoJSON / KML / GPX) as a sink: it collects the fused track, thinned
//! per batch, and writes the files, staged, when the run succeeded ([`Sink::finish`]).

use std::path::{Path, PathBuf};

use landfix_core::Solution;

use super::jsonl::Warn;
use super::{BatchContext, PipelineError, Sink};
use crate::export::{Track, TrackTime};

/// Export rate of the fused track, Hz.
pub const EXPORT_RATE_HZ: f64 = 10.0;

/// Write the export files (`STEM.geojson`, `.kml`, `.gpx`) of `tracks` into `dir`, staged; say
/// through `note` (one line each) which tracks were left out (fewer than 2 valid points), what
/// the time axis is, and which files were written.
pub fn write_export(
    dir: &Path,
    stem: &str,
    tracks: &[Track],
    time: &TrackTime,
    note: &mut dyn FnMut(&str),
) -> Result<(), PipelineError> {
    let written = crate::outfile::staged::<_, PipelineError>(dir, |d| {
        crate::export::write_all(d, stem, tracks, time)
            .map_err(|e| PipelineError::Export(dir.to_path_buf(), e))
    })?;
    for name in &written.omitted {
        note(&format!(
            "export: track `{name}` left out: fewer than 2 valid positions"
        ));
    }
    if written.omitted.len() == tracks.len() {
        note("export: no track has valid positions; the files hold no track");
    }
    note(&format!("export times: {}", time.note));
    for f in written.files {
        note(&format!(
            "wrote {}",
            dir.join(f.file_name().unwrap_or_default()).display()
        ));
    }
    Ok(())
}

/// The fused track of a replay, valid solutions thinned to [`EXPORT_RATE_HZ`] (memory grows at
/// 10 points/s, not at the output rate), written as `replay.*` into `dir` on finish.
pub struct ExportSink {
    dir: PathBuf,
    track: Track,
    time: TrackTime,
    note: Warn,
}

impl ExportSink {
    /// Export into `dir` with the time base `time`; what was written is said through `note`.
    pub fn new(dir: &Path, time: TrackTime, note: Warn) -> Self {
        Self {
            dir: dir.to_path_buf(),
            track: Track {
                name: "landfix replay".into(),
                points: Vec::new(),
            },
            time,
            note,
        }
    }

    /// Append valid solutions to the track at ≤ EXPORT_RATE_HZ, thinned against the last point
    /// kept (batch after batch, the same track as thinning the whole run at once).
    pub fn collect(&mut self, sols: &[Solution]) {
        let valid = Track::from_solutions("", sols, 0.0).points;
        for p in valid {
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
}

impl Sink for ExportSink {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<(), PipelineError> {
        self.collect(sols);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), PipelineError> {
        let mut s = *self;
        let tracks = std::slice::from_ref(&s.track);
        write_export(&s.dir, "replay", tracks, &s.time, &mut *s.note)
    }
}
