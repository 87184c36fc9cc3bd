//! Shared test helpers: decode a byte stream under different chunkings, read real data files,
//! a tiny `.npy` reader for the comma2k19 arrays.
#![allow(dead_code)]

use landfix_proto::{DecoderOptions, Format, FramingStats, Message, StreamDecoder};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn shared_data(rel: &str) -> std::path::PathBuf {
    let p = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        .join(rel);
    assert!(
        p.exists(),
        "test data missing: {} (CI keeps shared/data next to the repo)",
        p.display()
    );
    p
}

/// Decodes `data` fed in chunks given by `sizes` (cycled).
pub fn decode_chunks(
    format: Format,
    opts: DecoderOptions,
    data: &[u8],
    sizes: &mut dyn FnMut() -> usize,
) -> (Vec<Message>, FramingStats) {
    let mut dec = StreamDecoder::with_options(format, opts);
    let mut out = Vec::new();
    let mut i = 0;
    while i < data.len() {
        let n = sizes().clamp(1, data.len() - i);
        dec.feed(&data[i..i + n], &mut |m| out.push(m));
        i += n;
    }
    dec.finish(&mut |m| out.push(m));
    (out, dec.stats())
}

pub fn decode(format: Format, data: &[u8]) -> (Vec<Message>, FramingStats) {
    decode_opts(format, DecoderOptions::default(), data)
}

pub fn decode_opts(
    format: Format,
    opts: DecoderOptions,
    data: &[u8],
) -> (Vec<Message>, FramingStats) {
    let mut dec = StreamDecoder::with_options(format, opts);
    let mut out = Vec::new();
    dec.feed(data, &mut |m| out.push(m));
    dec.finish(&mut |m| out.push(m));
    (out, dec.stats())
}

/// Messages compared as text: a checksum-valid frame may carry NaN floats (NaN != NaN).
fn dbg(m: &[Message]) -> String {
    format!("{m:?}")
}

/// Asserts that whole-buffer, byte-by-byte, random 1–99-byte chunks and a split in the middle of
/// every frame give identical messages and statistics. Returns the messages.
pub fn assert_chunking_invariant(
    format: Format,
    opts: DecoderOptions,
    data: &[u8],
) -> Vec<Message> {
    let (whole, s_whole) = decode_opts(format, opts, data);
    let (bytewise, s_b) = decode_chunks(format, opts, data, &mut || 1);
    assert_eq!(
        dbg(&whole),
        dbg(&bytewise),
        "{format}: byte-by-byte differs"
    );
    assert_eq!(s_whole, s_b, "{format}: byte-by-byte stats differ");
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED);
    let (random, s_r) = decode_chunks(format, opts, data, &mut || rng.random_range(1..=99));
    assert_eq!(dbg(&whole), dbg(&random), "{format}: random chunks differ");
    assert_eq!(s_whole, s_r, "{format}: random chunk stats differ");
    // Every split point of the first 600 bytes: two reads, prefix and rest.
    for cut in 1..data.len().min(600) {
        let mut dec = StreamDecoder::with_options(format, opts);
        let mut out = Vec::new();
        dec.feed(&data[..cut], &mut |m| out.push(m));
        dec.feed(&data[cut..], &mut |m| out.push(m));
        dec.finish(&mut |m| out.push(m));
        assert_eq!(dbg(&whole), dbg(&out), "{format}: split at {cut} differs");
        assert_eq!(
            s_whole,
            dec.stats(),
            "{format}: split at {cut} stats differ"
        );
    }
    whole
}

pub fn hex(s: &str) -> Vec<u8> {
    let s: String = s.chars().filter(|c| c.is_ascii_hexdigit()).collect();
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).expect("hex"))
        .collect()
}

/// A minimal `.npy` reader (version 1/2/3 headers, C order, little-endian).
pub struct Npy {
    pub descr: String,
    pub shape: Vec<usize>,
    pub data: Vec<u8>,
}

impl Npy {
    pub fn read(path: &std::path::Path) -> Npy {
        let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(&b[..6], b"\x93NUMPY", "{}: not an npy file", path.display());
        let (hlen, start) = if b[6] == 1 {
            (u16::from_le_bytes([b[8], b[9]]) as usize, 10)
        } else {
            (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12)
        };
        let header = std::str::from_utf8(&b[start..start + hlen]).expect("npy header utf8");
        let field = |key: &str| -> String {
            let i = header
                .find(key)
                .unwrap_or_else(|| panic!("npy header lacks {key}: {header}"));
            header[i + key.len()..]
                .trim_start_matches([' ', ':'])
                .to_string()
        };
        let descr = field("'descr'");
        let descr = descr[1..descr[1..].find('\'').expect("descr") + 1].to_string();
        assert!(
            field("'fortran_order'").starts_with("False"),
            "Fortran order not supported"
        );
        let shape_txt = field("'shape'");
        let shape_txt = &shape_txt[1..shape_txt.find(')').expect("shape")];
        let shape = shape_txt
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().expect("shape int"))
            .collect();
        Npy {
            descr,
            shape,
            data: b[start + hlen..].to_vec(),
        }
    }
    pub fn f64s(&self) -> Vec<f64> {
        assert_eq!(self.descr, "<f8");
        self.data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }
    pub fn i64s(&self) -> Vec<i64> {
        assert_eq!(self.descr, "<i8");
        self.data
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }
    /// Fixed-width byte strings (`|S8`).
    pub fn bytes_n(&self, n: usize) -> Vec<&[u8]> {
        assert_eq!(self.descr, format!("|S{n}"));
        self.data.chunks_exact(n).collect()
    }
}
