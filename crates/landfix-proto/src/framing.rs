//! The streaming driver shared by every framer.
//!
//! A serial port hands over bytes in arbitrary chunks: half a frame, three frames and a bit,
//! one byte at a time. Each protocol module therefore only writes a *scanner*: a pure function
//! that looks at the start of a byte slice and answers one of
//!
//! - [`Scan::Frame`]: a complete, checksum-valid frame of `n` bytes starts here;
//! - [`Scan::Need`]: the slice may be the start of a frame but more bytes are needed to decide;
//! - [`Scan::Skip`]: the first `n` bytes cannot start a valid frame (garbage, or a frame whose
//!   checksum failed: drop its first sync byte and search again).
//!
//! [`FrameBuffer::feed`] runs the scanner over the incoming bytes and keeps the undecided tail
//! in one reusable buffer. Because a scanner only decides once it has enough bytes, the sequence
//! of frames is the same whatever the chunking — the property the chunking tests and the fuzz
//! targets check.

use serde::Serialize;

/// Framing statistics, cumulative since the framer was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FramingStats {
    /// Valid frames delivered.
    pub frames: u64,
    /// Bytes discarded while searching for the next frame (garbage, comments, bad frames).
    pub bytes_skipped: u64,
    /// Frames that were complete but failed their checksum / CRC / parity.
    pub checksum_failures: u64,
    /// Times the framer found a valid frame again after skipping bytes.
    pub resyncs: u64,
}

impl FramingStats {
    /// Adds another framer's statistics (used when one stream carries two protocols).
    pub fn merge(&mut self, o: &FramingStats) {
        self.frames += o.frames;
        self.bytes_skipped += o.bytes_skipped;
        self.checksum_failures += o.checksum_failures;
        self.resyncs += o.resyncs;
    }
}

/// What a scanner found at the start of the slice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scan {
    /// A valid frame of this many bytes.
    Frame(usize),
    /// Undecidable yet: wait for more bytes.
    Need,
    /// Discard this many bytes (≥ 1); `bad_checksum` when a complete frame failed its check.
    Skip { n: usize, bad_checksum: bool },
    /// Consume this many bytes silently (line terminators between frames).
    Ignore(usize),
}

impl Scan {
    pub(crate) const fn skip(n: usize) -> Self {
        Scan::Skip {
            n,
            bad_checksum: false,
        }
    }
    pub(crate) const fn bad_checksum() -> Self {
        Scan::Skip {
            n: 1,
            bad_checksum: true,
        }
    }
}

/// The reusable tail buffer plus statistics. Allocates only when a partial frame is longer than
/// any seen before.
#[derive(Debug, Default, Clone)]
pub(crate) struct FrameBuffer {
    buf: Vec<u8>,
    skipping: bool,
    pub(crate) stats: FramingStats,
    pub(crate) runs: RunLength,
}

/// Consecutive valid frames (no skipped byte in between), for format detection.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct RunLength {
    current: u64,
    /// The longest run of consecutive valid frames so far.
    pub(crate) longest: u64,
}

impl RunLength {
    #[inline]
    fn frame(&mut self) {
        self.current += 1;
        self.longest = self.longest.max(self.current);
    }
    #[inline]
    fn skip(&mut self) {
        self.current = 0;
    }
}

impl FrameBuffer {
    pub(crate) fn new() -> Self {
        Self {
            buf: Vec::with_capacity(4096),
            ..Self::default()
        }
    }

    /// Bytes held back waiting for the rest of a frame.
    pub(crate) fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Runs `scan` over `bytes` (prefixed by the held-back tail) and calls `on_frame` for each
    /// valid frame.
    pub(crate) fn feed<S, F>(&mut self, bytes: &[u8], mut scan: S, mut on_frame: F)
    where
        S: FnMut(&[u8]) -> Scan,
        F: FnMut(&[u8]),
    {
        if self.buf.is_empty() {
            // Fast path: scan the caller's slice directly, keep only the undecided tail.
            let used = run(
                bytes,
                (&mut self.stats, &mut self.runs),
                &mut self.skipping,
                &mut scan,
                &mut on_frame,
            );
            self.buf.extend_from_slice(&bytes[used..]);
        } else {
            self.buf.extend_from_slice(bytes);
            let used = run(
                &self.buf,
                (&mut self.stats, &mut self.runs),
                &mut self.skipping,
                &mut scan,
                &mut on_frame,
            );
            self.buf.drain(..used);
        }
    }
}

impl FrameBuffer {
    /// End of stream: rescans the held-back tail treating "need more bytes" as "not a frame",
    /// so frames hidden behind a corrupt length field are recovered, then empties the buffer.
    pub(crate) fn finish<S, F>(&mut self, mut scan: S, mut on_frame: F)
    where
        S: FnMut(&[u8]) -> Scan,
        F: FnMut(&[u8]),
    {
        let mut eof_scan = |d: &[u8]| match scan(d) {
            Scan::Need => Scan::skip(1),
            other => other,
        };
        let used = run(
            &self.buf,
            (&mut self.stats, &mut self.runs),
            &mut self.skipping,
            &mut eof_scan,
            &mut on_frame,
        );
        debug_assert_eq!(used, self.buf.len());
        self.buf.clear();
    }
}

fn run<S, F>(
    data: &[u8],
    (stats, runs): (&mut FramingStats, &mut RunLength),
    skipping: &mut bool,
    scan: &mut S,
    on_frame: &mut F,
) -> usize
where
    S: FnMut(&[u8]) -> Scan,
    F: FnMut(&[u8]),
{
    let mut pos = 0;
    while pos < data.len() {
        match scan(&data[pos..]) {
            Scan::Frame(n) => {
                debug_assert!(n > 0 && pos + n <= data.len());
                let n = n.clamp(1, data.len() - pos);
                stats.frames += 1;
                runs.frame();
                if *skipping {
                    stats.resyncs += 1;
                    *skipping = false;
                }
                on_frame(&data[pos..pos + n]);
                pos += n;
            }
            Scan::Need => break,
            Scan::Ignore(n) => pos += n.clamp(1, data.len() - pos),
            Scan::Skip { n, bad_checksum } => {
                let n = n.clamp(1, data.len() - pos);
                stats.bytes_skipped += n as u64;
                runs.skip();
                if bad_checksum {
                    stats.checksum_failures += 1;
                }
                *skipping = true;
                pos += n;
            }
        }
    }
    pos
}

/// Parses `n` ASCII hex digits (either case).
#[inline]
pub(crate) fn parse_hex(digits: &[u8]) -> Option<u32> {
    if digits.is_empty() || digits.len() > 8 {
        return None;
    }
    let mut v: u32 = 0;
    for &d in digits {
        let x = match d {
            b'0'..=b'9' => d - b'0',
            b'a'..=b'f' => d - b'a' + 10,
            b'A'..=b'F' => d - b'A' + 10,
            _ => return None,
        };
        v = (v << 4) | u32::from(x);
    }
    Some(v)
}

/// Writes `v` as `width` upper- or lower-case hex digits.
pub(crate) fn push_hex(out: &mut Vec<u8>, v: u32, width: usize, upper: bool) {
    let digits: &[u8; 16] = if upper {
        b"0123456789ABCDEF"
    } else {
        b"0123456789abcdef"
    };
    for i in (0..width).rev() {
        out.push(digits[((v >> (4 * i)) & 0xF) as usize]);
    }
}
