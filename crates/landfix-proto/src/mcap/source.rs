//! The byte sources the tolerant walker ([`super::walk_source`]) reads: bytes in memory, or a
//! reader streamed front to back through one bounded window ([`ReadSource`]).

use std::io::Read;

/// An input of known length, read front to back: the walker asks for a few bytes at a time (a
/// record header, a resynchronisation scan window) and one record's body at most at once.
pub trait ByteSource {
    /// The input's length, bytes.
    fn len(&self) -> u64;

    /// True for an empty input.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Up to `n` bytes at offset `at`: fewer only where the input ends. Offsets never go back
    /// before the `at` of an earlier call (a reader may drop what lies before it).
    fn get(&mut self, at: u64, n: usize) -> std::io::Result<&[u8]>;
}

impl ByteSource for &[u8] {
    fn len(&self) -> u64 {
        <[u8]>::len(self) as u64
    }

    fn get(&mut self, at: u64, n: usize) -> std::io::Result<&[u8]> {
        let s = usize::try_from(at)
            .unwrap_or(usize::MAX)
            .min(<[u8]>::len(self));
        let e = s.saturating_add(n).min(<[u8]>::len(self));
        Ok(&self[s..e])
    }
}

/// Bytes read ahead of what the walker asks for (one read call's worth).
pub const READ_AHEAD: usize = 64 << 10;

/// A reader of `len` bytes (e.g. a file of the size `stat` gave) as a [`ByteSource`]: one window
/// holds the bytes from the last offset asked for to what was read ahead, so memory stays at
/// the largest record asked for plus [`READ_AHEAD`] whatever the input's length. An input that
/// ends before `len` bytes (a file that shrank while read) is an
/// [`std::io::ErrorKind::UnexpectedEof`] error; bytes past `len` are never read.
#[derive(Debug)]
pub struct ReadSource<R> {
    src: R,
    len: u64,
    /// Offset of `buf[0]`.
    base: u64,
    buf: Vec<u8>,
}

impl<R: Read> ReadSource<R> {
    /// `src`, `len` bytes long, read from its start.
    pub fn new(src: R, len: u64) -> Self {
        Self {
            src,
            len,
            base: 0,
            buf: Vec::new(),
        }
    }

    /// Bytes held now (the window's capacity), for tests of the bound.
    pub fn held(&self) -> usize {
        self.buf.capacity()
    }

    /// Read into the window until it reaches offset `to` or the reader ends.
    fn fill(&mut self, to: u64) -> std::io::Result<()> {
        let have = self.buf.len();
        let want = (to - self.base) as usize;
        if want > self.buf.capacity() {
            self.buf.reserve_exact(want - have);
        }
        self.buf.resize(want, 0);
        let mut filled = have;
        while filled < want {
            match self.src.read(&mut self.buf[filled..]) {
                Ok(0) => break,
                Ok(k) => filled += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        self.buf.truncate(filled);
        Ok(())
    }
}

impl<R: Read> ByteSource for ReadSource<R> {
    fn len(&self) -> u64 {
        self.len
    }

    fn get(&mut self, at: u64, n: usize) -> std::io::Result<&[u8]> {
        if at < self.base {
            return Err(std::io::Error::other(format!(
                "byte {at} asked for after byte {}",
                self.base
            )));
        }
        let at = at.min(self.len);
        let end = at.saturating_add(n as u64).min(self.len);
        let have_end = self.base + self.buf.len() as u64;
        if end > have_end {
            if at >= have_end {
                // Skip to `at` without holding the bytes in between.
                let skip = at - have_end;
                let skipped = std::io::copy(&mut (&mut self.src).take(skip), &mut std::io::sink())?;
                self.buf.clear();
                self.base = have_end + skipped;
                if skipped < skip {
                    return Err(shrank(self.base, self.len));
                }
            } else {
                self.buf.drain(..(at - self.base) as usize);
                self.base = at;
            }
            // A window that grew for a large record is given back once it is not needed.
            if self.buf.capacity() > 4 * READ_AHEAD && ((end - at) as usize) < READ_AHEAD {
                self.buf.shrink_to(2 * READ_AHEAD);
            }
            let ahead = at.saturating_add(READ_AHEAD as u64).min(self.len);
            self.fill(end.max(ahead))?;
            if self.base + (self.buf.len() as u64) < end {
                return Err(shrank(self.base + self.buf.len() as u64, self.len));
            }
        }
        let s = (at - self.base) as usize;
        Ok(&self.buf[s..s + (end - at) as usize])
    }
}

fn shrank(at: u64, len: u64) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::UnexpectedEof,
        format!("the input ends at byte {at}, not at the {len} bytes it had when opened"),
    )
}
