//! candump `-L` log lines: `(<sec>.<frac>) <iface> <id>#<data>[ R|T]`.
//!
//! `<frac>` may have 6 (µs) or 9 (ns) digits — the reader counts them. Lines that do not start with
//! `(` are comments (canplayer skips them; they are counted as skipped bytes). CAN FD lines
//! (`id##…`) are framed and reported as [`Message::Other`](crate::Message) with their id, since
//! [`CanFrame`] is classical CAN.

use std::io::Write;

use super::CanFrame;
use crate::Message;
use crate::framing::{Scan, parse_hex, push_hex};
use crate::text::ShortStr;

/// Longest line accepted.
pub const MAX_LINE_BYTES: usize = 256;

/// Scanner that also leaves the parsed line in `cache` for [`decode_cached`] (parse once).
pub(crate) fn scan_cached(d: &[u8], cache: &std::cell::Cell<Option<Line>>) -> Scan {
    if d[0] == b'\n' || d[0] == b'\r' {
        return Scan::Ignore(1);
    }
    let limit = d.len().min(MAX_LINE_BYTES);
    match d[..limit].iter().position(|&b| b == b'\n') {
        None if d.len() >= MAX_LINE_BYTES => Scan::skip(MAX_LINE_BYTES),
        None => Scan::Need,
        Some(end) => {
            let line = &d[..end];
            let line = line.strip_suffix(b"\r").unwrap_or(line);
            match parse_line(line) {
                Some(l) => {
                    cache.set(Some(l));
                    Scan::Frame(end)
                }
                None => Scan::skip(end),
            }
        }
    }
}

/// Decodes the line [`scan_cached`] just accepted (re-parses if the cache is empty).
pub(crate) fn decode_cached(frame: &[u8], cache: &std::cell::Cell<Option<Line>>) -> Message {
    match cache.take() {
        Some(l) => line_message(l),
        None => decode(frame),
    }
}

fn line_message(l: Line) -> Message {
    match l {
        Line::Classic(f) => Message::Can(f),
        Line::Fd { id, len } => Message::Other {
            format: crate::Format::Candump,
            id,
            len_bytes: len as u32,
        },
    }
}

/// What a line holds.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Line {
    Classic(CanFrame),
    Fd { id: u32, len: usize },
}

/// Parses one line (without the newline).
pub(crate) fn parse_line(line: &[u8]) -> Option<Line> {
    let rest = line.strip_prefix(b"(")?;
    let close = rest.iter().position(|&b| b == b')')?;
    let ts = &rest[..close];
    let dot = ts.iter().position(|&b| b == b'.')?;
    let sec = u64::from(crate::text::u32_field(&ts[..dot])?);
    let frac = &ts[dot + 1..];
    if frac.is_empty() || frac.len() > 9 || !frac.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let f = u64::from(crate::text::u32_field(frac)?) * 10u64.pow(9 - frac.len() as u32);
    let t_ns = sec.checked_mul(1_000_000_000)?.checked_add(f)?;
    let mut parts = rest[close + 1..]
        .split(|&b| b == b' ')
        .filter(|p| !p.is_empty());
    let iface = parts.next()?;
    let fr = parts.next()?;
    if let Some(dir) = parts.next()
        && dir != b"R"
        && dir != b"T"
    {
        return None;
    }
    if parts.next().is_some() {
        return None;
    }
    let hash = fr.iter().position(|&b| b == b'#')?;
    let id_txt = &fr[..hash];
    let raw_id = parse_hex(id_txt)?;
    let extended = id_txt.len() == 8;
    if id_txt.len() != 3 && !extended {
        return None;
    }
    let body = &fr[hash + 1..];
    if let Some(fd) = body.strip_prefix(b"#") {
        // CAN FD: one flags nibble, then up to 64 data bytes.
        if fd.is_empty() || (fd.len() - 1) % 2 != 0 || fd.len() > 129 {
            return None;
        }
        parse_hex(&fd[..1])?;
        for c in fd[1..].chunks(2) {
            parse_hex(c)?;
        }
        return Some(Line::Fd {
            id: raw_id & 0x1FFF_FFFF,
            len: (fd.len() - 1) / 2,
        });
    }
    let mut frame = CanFrame {
        id: if extended {
            raw_id & 0x1FFF_FFFF
        } else {
            raw_id
        },
        extended,
        error: extended && raw_id & 0x2000_0000 != 0,
        timestamp_ns: Some(t_ns),
        iface: ShortStr::new(iface),
        ..CanFrame::default()
    };
    if !extended && raw_id > 0x7FF {
        return None;
    }
    if let Some(r) = body.strip_prefix(b"R") {
        frame.rtr = true;
        frame.len = match r {
            [] => 0,
            [d] if (b'0'..=b'8').contains(d) => d - b'0',
            _ => return None,
        };
        return Some(Line::Classic(frame));
    }
    // Data bytes, optionally separated by '.', optionally followed by `_<len8_dlc>`.
    let data = body.split(|&b| b == b'_').next()?;
    let mut n = 0usize;
    let mut i = 0usize;
    while i < data.len() {
        if data[i] == b'.' {
            i += 1;
            continue;
        }
        if n == 8 || i + 2 > data.len() {
            return None;
        }
        frame.data[n] = u8::try_from(parse_hex(&data[i..i + 2])?).ok()?;
        n += 1;
        i += 2;
    }
    frame.len = n as u8;
    Some(Line::Classic(frame))
}

pub(crate) fn decode(frame: &[u8]) -> Message {
    let line = frame.strip_suffix(b"\r").unwrap_or(frame);
    match parse_line(line) {
        Some(l) => line_message(l),
        None => Message::Malformed {
            format: crate::Format::Candump,
            id: 0,
            reason: "unparsable candump line",
        },
    }
}

/// Appends one candump `-L` line (`(%010u.%06u) iface id#data\n`, microsecond timestamp like
/// candump itself). `t_ns` is the log time in ns; `iface` e.g. `"can0"`.
pub fn write_line(frame: &CanFrame, t_ns: u64, iface: &str, out: &mut Vec<u8>) {
    let _ = write!(
        out,
        "({:010}.{:06}) {} ",
        t_ns / 1_000_000_000,
        (t_ns % 1_000_000_000) / 1000,
        iface
    );
    let mut id = frame.id;
    if frame.extended {
        if frame.error {
            id |= 0x2000_0000;
        }
        push_hex(out, id, 8, true);
    } else {
        push_hex(out, id & 0x7FF, 3, true);
    }
    out.push(b'#');
    if frame.rtr {
        out.push(b'R');
        if frame.len > 0 {
            out.push(b'0' + frame.len.min(8));
        }
    } else {
        for b in frame.payload() {
            push_hex(out, u32::from(*b), 2, true);
        }
    }
    out.push(b'\n');
}
