//! Format auto-detection (`landfix decode --format auto`) on positive evidence.
//!
//! Every candidate decoder runs over the prefix. A candidate qualifies only when
//!
//! - it delivered at least [`min_run`] valid frames **in a row** (no skipped byte between them;
//!   for the KVH binary variant, whose 4-byte words have no sync byte, that is a long run of words
//!   with odd parity and the sync counter stepping 0,1,2,3,0,…), and
//! - its frames explain at least [`MIN_SHARE_EXPLAINED`] of the prefix's bytes.
//!
//! Among qualified candidates the one explaining the most bytes wins (messages native to it break
//! ties: NMEA decodes as well under NovAtel or UBX, which pass it through). Random bytes, an
//! archive or a ROS bag with a few frame-like islands therefore give [`Undetected`], not a guess.

use crate::{Format, Message, StreamDecoder};

/// Share of the prefix's bytes that the winning candidate's frames must explain.
pub const MIN_SHARE_EXPLAINED: f64 = 0.5;

/// Bytes of the stream that detection looks at.
pub const DETECT_PREFIX_BYTES: usize = 64 * 1024;

/// Valid frames in a row a candidate needs: frames with a strong checksum (CRC-32, Fletcher,
/// XOR over a sentence) need few; lines without checksum more; KVH binary words (parity + a
/// 2-bit counter, so 1 in 8 random words passes) many.
pub fn min_run(f: Format) -> u64 {
    match f {
        Format::Novatel | Format::Nmea | Format::Ubx | Format::Xsens => 4,
        Format::KvhAscii | Format::Candump | Format::Slcan => 8,
        Format::KvhBinary => 64,
    }
}

/// What one candidate decoder made of the prefix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evidence {
    /// The candidate.
    pub format: Format,
    /// Valid frames.
    pub frames: u64,
    /// Longest run of consecutive valid frames.
    pub longest_run: u64,
    /// Share of the prefix's bytes inside valid frames (or terminators between them), 0–1.
    pub share_explained: f64,
    /// Messages native to the candidate (tie-break).
    pub native: u64,
}

impl Evidence {
    /// Enough evidence for this format.
    pub fn qualifies(&self) -> bool {
        self.longest_run >= min_run(self.format) && self.share_explained >= MIN_SHARE_EXPLAINED
    }
}

/// No format had enough evidence.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown format: {}", describe(*bytes, best))]
pub struct Undetected {
    /// Bytes examined.
    pub bytes: usize,
    /// The candidate that came closest, if any decoded a frame at all.
    pub best: Option<Evidence>,
}

fn describe(bytes: usize, best: &Option<Evidence>) -> String {
    match best {
        None => format!("no frame of any known format in the first {bytes} bytes"),
        Some(e) => format!(
            "no format has enough evidence in the first {bytes} bytes (closest: {}, {} frames, \
             at most {} in a row, {:.1} % of bytes explained; needs {} in a row and {:.0} %); \
             give --format if you know it",
            e.format,
            e.frames,
            e.longest_run,
            100.0 * e.share_explained,
            min_run(e.format),
            100.0 * MIN_SHARE_EXPLAINED
        ),
    }
}

/// Runs one candidate decoder over `prefix`.
pub fn evidence(prefix: &[u8], f: Format) -> Evidence {
    let mut d = StreamDecoder::new(f);
    let mut native = 0u64;
    d.feed(prefix, &mut |m: Message| {
        if m.native_format() == Some(f)
            || (f == Format::KvhAscii && m.native_format() == Some(Format::KvhBinary))
        {
            native += 1;
        }
    });
    let s = d.stats();
    let covered = (prefix.len() as u64)
        .saturating_sub(s.bytes_skipped)
        .saturating_sub(d.pending_bytes() as u64);
    Evidence {
        format: f,
        frames: s.frames,
        longest_run: d.longest_run(),
        share_explained: if prefix.is_empty() {
            0.0
        } else {
            covered as f64 / prefix.len() as f64
        },
        native,
    }
}

/// Detects the format of `prefix` (first [`DETECT_PREFIX_BYTES`] used) among `candidates`.
pub fn detect_among(prefix: &[u8], candidates: &[Format]) -> Result<Format, Undetected> {
    let prefix = &prefix[..prefix.len().min(DETECT_PREFIX_BYTES)];
    let all: Vec<Evidence> = candidates.iter().map(|&f| evidence(prefix, f)).collect();
    let key = |e: &Evidence| (e.share_explained, e.native);
    let best_of = |it: &mut dyn Iterator<Item = &Evidence>| {
        it.fold(None::<Evidence>, |b, e| match b {
            Some(b) if key(&b) >= key(e) => Some(b),
            _ => Some(*e),
        })
    };
    if let Some(e) = best_of(&mut all.iter().filter(|e| e.qualifies())) {
        return Ok(e.format);
    }
    // The closest: the longest run relative to what its format needs.
    let closest = all
        .iter()
        .filter(|e| e.frames > 0)
        .max_by(|a, b| {
            let r = |e: &Evidence| e.longest_run as f64 / min_run(e.format) as f64;
            r(a).total_cmp(&r(b))
        })
        .copied();
    Err(Undetected {
        bytes: prefix.len(),
        best: closest,
    })
}
