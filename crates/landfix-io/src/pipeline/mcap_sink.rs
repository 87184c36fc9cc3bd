//! The MCAP sink (`landfix replay INPUT --mcap OUT.mcap`): the fused solutions as an MCAP file
//! that Foxglove and ROS 2 tools open (the channels of [`crate::viz`]), written through
//! [`OutFile`] (a failed replay leaves no half file).
//!
//! For an MCAP recording in, OUT is again a complete recording (config, raw reads, consumption
//! order in the current layout) that `landfix replay OUT.mcap` replays bit for bit; for the other
//! inputs it holds the solutions and views only.
//!
//! `log_time` is Unix time in ns: the origin (Unix time of t = 0 of the input's time axis) is the
//! recording's start for an MCAP recording, the bag's `t0` for a ROS bag, and
//! `--t0-unix-s` (default 0, i.e. the input's times are taken as Unix seconds) for JSON
//! Lines and raw captures.

use std::path::{Path, PathBuf};

use landfix_core::Solution;

use super::{BatchContext, PipelineError, Sink};
use crate::IoError;
use crate::outfile::OutFile;
use crate::record::{Chunk, McapRecorder, RecItem, RecordingHeader};

type Result<T> = std::result::Result<T, PipelineError>;

/// Largest number of read counters per order message when a recording is rewritten.
const ORDER_BATCH: usize = 1024;

/// The MCAP outputs being written: `--mcap` (Foxglove + ROS 2 channels, or a recording) and
/// `--ros2-mcap` (a pure ROS 2 bag), either or both.
pub struct McapOut {
    outs: Vec<(McapRecorder<OutFile>, std::path::PathBuf)>,
}

/// The error of writing `path`.
fn ctx(path: &Path) -> impl FnOnce(IoError) -> PipelineError + '_ {
    move |e| PipelineError::Input(format!("writing {}: {e}", path.display()))
}

/// Unix ns of `s` seconds (rounded; clamped to ≥ 0).
pub fn unix_s_to_ns(s: f64) -> u64 {
    crate::viz::unix_ns_at(0, s)
}

fn ros2(path: &Path, origin_unix_ns: u64) -> Result<(McapRecorder<OutFile>, PathBuf)> {
    let f = OutFile::create(path)?;
    let rec = McapRecorder::ros2_only(f, origin_unix_ns).map_err(ctx(path))?;
    Ok((rec, path.to_path_buf()))
}

impl McapOut {
    /// Solutions and views only (`mcap`) and/or a ROS 2 bag (`ros2_mcap`), `log_time` =
    /// `origin_unix_ns` + the solution epoch; None when neither is asked for.
    pub fn open(
        mcap: Option<&Path>,
        ros2_mcap: Option<&Path>,
        origin_unix_ns: u64,
    ) -> Result<Option<Self>> {
        let mut outs = Vec::new();
        if let Some(p) = mcap {
            let f = OutFile::create(p)?;
            let rec = McapRecorder::with_writer(f, None, &[], origin_unix_ns).map_err(ctx(p))?;
            outs.push((rec, p.to_path_buf()));
        }
        if let Some(p) = ros2_mcap {
            outs.push(ros2(p, origin_unix_ns)?);
        }
        Ok((!outs.is_empty()).then_some(Self { outs }))
    }

    /// Write solutions, each at its own epoch.
    pub fn solutions(&mut self, sols: &[Solution]) -> Result<()> {
        for s in sols {
            let t_ns = crate::viz::unix_ns_at(0, s.t_s);
            self.solution_at(t_ns, s)?;
        }
        Ok(())
    }

    fn solution_at(&mut self, t_ns: u64, s: &Solution) -> Result<()> {
        let item = RecItem::Solution {
            t_ns,
            solution: Box::new(*s),
        };
        for (rec, path) in &mut self.outs {
            rec.write(&item).map_err(ctx(path))?;
        }
        Ok(())
    }

    /// Rewrite a recording with the replayed solutions (`mcap`): header, every raw read in file
    /// order, the consumption order, the solutions at the arrival of the read that produced
    /// them; and/or the ROS 2 bag of the solutions (`ros2_mcap`).
    pub fn rewrite_recording(
        mcap: Option<&Path>,
        ros2_mcap: Option<&Path>,
        header: &RecordingHeader,
        rec: &crate::mcap_replay::Recording,
        replay: &crate::mcap_replay::ReplayOutcome,
    ) -> Result<Option<Self>> {
        let mut outs = Vec::new();
        if let Some(path) = mcap {
            outs.push((recording(path, header, rec)?, path.to_path_buf()));
        }
        if let Some(p) = ros2_mcap {
            outs.push(ros2(p, header.wall_start_unix_ns)?);
        }
        if outs.is_empty() {
            return Ok(None);
        }
        let mut out = Self { outs };
        for (s, t_ns) in replay.solutions.iter().zip(&replay.solution_t_ns) {
            out.solution_at(*t_ns, s)?;
        }
        Ok(Some(out))
    }

    /// Write the summaries and move the files into place.
    pub fn finish(self) -> Result<()> {
        for (rec, path) in self.outs {
            let (f, _) = rec.finish_into_inner().map_err(ctx(&path))?;
            f.commit()?;
        }
        Ok(())
    }
}

impl Sink for McapOut {
    fn write(&mut self, sols: &[Solution], _: &BatchContext<'_>) -> Result<()> {
        self.solutions(sols)
    }

    fn finish(self: Box<Self>) -> Result<()> {
        McapOut::finish(*self)
    }
}

/// A recording in the current layout with the raw reads and order of `rec`.
fn recording(
    path: &Path,
    header: &RecordingHeader,
    rec: &crate::mcap_replay::Recording,
) -> Result<McapRecorder<OutFile>> {
    let n_sources = header.sources.len() as u16;
    let formats: Vec<String> = (0..n_sources)
        .map(|i| rec.source_formats.get(&i).cloned().unwrap_or_default())
        .collect();
    let f = OutFile::create(path)?;
    let mut w = McapRecorder::with_writer(f, Some(header), &formats, header.wall_start_unix_ns)
        .map_err(ctx(path))?;
    for seq in &rec.read_order_in_file {
        if let Some(r) = rec.reads.get(seq) {
            let item = RecItem::Raw(Chunk {
                source: r.source,
                seq: *seq,
                t_arrival_ns: r.t_arrival_ns,
                bytes: r.bytes.as_slice().into(),
            });
            w.write(&item).map_err(ctx(path))?;
        }
    }
    for batch in rec.consumed.chunks(ORDER_BATCH) {
        let t_ns = batch
            .last()
            .and_then(|s| rec.reads.get(s))
            .map_or(0, |r| r.t_arrival_ns);
        let item = RecItem::Order {
            t_ns,
            seqs: batch.to_vec(),
        };
        w.write(&item).map_err(ctx(path))?;
    }
    Ok(w)
}
