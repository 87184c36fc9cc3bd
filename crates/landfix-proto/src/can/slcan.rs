//! slcan (Lawicel ASCII) framing used by USB-serial CAN adapters (CANable, CANUSB, …).
//!
//! Received frames: `tIIILDD…[TTTT]\r` (standard), `TIIIIIIIILDD…[TTTT]\r` (extended),
//! `rIIIL\r` / `RIIIIIIIIL\r` (remote). `L` is the DLC digit, `TTTT` an optional 16-bit hex
//! timestamp in ms (0–59 999, when enabled with `Z1`). Other lines (command replies such as
//! `z`, `Z`, `V1013`, or an empty `\r` = OK) are reported as [`Message::Other`] with the first
//! byte as id; the BELL byte (0x07, error reply) is skipped.

use super::CanFrame;
use crate::Message;
use crate::framing::{Scan, parse_hex, push_hex};

/// Longest line accepted (`T` + 8 + 1 + 16 + 4 = 30).
pub const MAX_LINE_BYTES: usize = 32;

pub(crate) fn scan(d: &[u8]) -> Scan {
    match d[0] {
        b'\r' | b'\n' => return Scan::Ignore(1),
        0x07 => return Scan::skip(1),
        _ => {}
    }
    let limit = d.len().min(MAX_LINE_BYTES);
    match d[..limit]
        .iter()
        .position(|&b| b == b'\r' || b == b'\n' || b == 0x07)
    {
        None if d.len() >= MAX_LINE_BYTES => Scan::skip(MAX_LINE_BYTES),
        None => Scan::Need,
        Some(end) if d[end] == 0x07 => Scan::skip(end),
        Some(end) => {
            let line = &d[..end];
            let is_frame = matches!(line[0], b't' | b'T' | b'r' | b'R');
            if (is_frame && parse_frame(line).is_none())
                || !line.iter().all(|b| b.is_ascii_graphic())
            {
                Scan::skip(end)
            } else {
                Scan::Frame(end)
            }
        }
    }
}

/// Parses a frame line (without `\r`).
pub fn parse_frame(line: &[u8]) -> Option<CanFrame> {
    let (ext, rtr) = match line.first()? {
        b't' => (false, false),
        b'T' => (true, false),
        b'r' => (false, true),
        b'R' => (true, true),
        _ => return None,
    };
    let idn = if ext { 8 } else { 3 };
    let id = parse_hex(line.get(1..1 + idn)?)?;
    if (!ext && id > 0x7FF) || (ext && id > 0x1FFF_FFFF) {
        return None;
    }
    let dlc_c = *line.get(1 + idn)?;
    if !(b'0'..=b'8').contains(&dlc_c) {
        return None;
    }
    let len = dlc_c - b'0';
    let mut f = CanFrame {
        id,
        extended: ext,
        rtr,
        len,
        ..CanFrame::default()
    };
    let mut i = 2 + idn;
    if !rtr {
        for k in 0..usize::from(len) {
            f.data[k] = u8::try_from(parse_hex(line.get(i..i + 2)?)?).ok()?;
            i += 2;
        }
    }
    match line.len() - i {
        0 => {}
        4 => {
            let ms = parse_hex(&line[i..i + 4])?;
            f.timestamp_ns = Some(u64::from(ms) * 1_000_000);
        }
        _ => return None,
    }
    Some(f)
}

pub(crate) fn decode(frame: &[u8]) -> Message {
    match parse_frame(frame) {
        Some(f) => Message::Can(f),
        None => Message::Other {
            format: crate::Format::Slcan,
            id: u32::from(frame[0]),
            len_bytes: frame.len() as u32,
        },
    }
}

/// Appends a frame line; `timestamp_ms` (0–59 999) is appended when given.
pub fn encode_frame(f: &CanFrame, timestamp_ms: Option<u16>, out: &mut Vec<u8>) {
    let c = match (f.extended, f.rtr) {
        (false, false) => b't',
        (true, false) => b'T',
        (false, true) => b'r',
        (true, true) => b'R',
    };
    out.push(c);
    if f.extended {
        push_hex(out, f.id & 0x1FFF_FFFF, 8, true);
    } else {
        push_hex(out, f.id & 0x7FF, 3, true);
    }
    out.push(b'0' + f.len.min(8));
    if !f.rtr {
        for b in f.payload() {
            push_hex(out, u32::from(*b), 2, true);
        }
    }
    if let Some(t) = timestamp_ms {
        push_hex(out, u32::from(t), 4, true);
    }
    out.push(b'\r');
}

/// Adapter commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlcanCommand {
    /// `O`: open the channel.
    Open,
    /// `C`: close the channel.
    Close,
    /// `Sn`: standard bit rate, n = 0 (10 k) … 8 (1 M); 6 = 500 kbit/s.
    Bitrate(u8),
    /// `Z0` / `Z1`: timestamps off / on.
    Timestamps(bool),
}

/// Appends a command line.
pub fn encode_command(cmd: SlcanCommand, out: &mut Vec<u8>) {
    match cmd {
        SlcanCommand::Open => out.push(b'O'),
        SlcanCommand::Close => out.push(b'C'),
        SlcanCommand::Bitrate(n) => out.extend_from_slice(&[b'S', b'0' + n.min(8)]),
        SlcanCommand::Timestamps(on) => out.extend_from_slice(&[b'Z', b'0' + u8::from(on)]),
    }
    out.push(b'\r');
}
