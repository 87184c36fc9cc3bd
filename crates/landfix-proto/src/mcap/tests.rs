use super::*;
use std::io::Read;

fn rec(op: u8, body: &[u8]) -> Vec<u8> {
    let mut v = vec![op];
    v.extend((body.len() as u64).to_le_bytes());
    v.extend(body);
    v
}

/// A chunk record of `records`, compressed with `compression`, CRC `crc` (None: computed).
fn chunk(records: &[u8], compression: &str, crc: Option<u32>) -> Vec<u8> {
    let data = match compression {
        "" => records.to_vec(),
        "zstd" => zstd::encode_all(records, 3).unwrap(),
        "lz4" => {
            let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
            std::io::Write::write_all(&mut e, records).unwrap();
            let (out, r) = e.finish();
            r.unwrap();
            out
        }
        _ => unreachable!(),
    };
    let mut b = Vec::new();
    b.extend(1u64.to_le_bytes());
    b.extend(2u64.to_le_bytes());
    b.extend((records.len() as u64).to_le_bytes());
    b.extend(crc.unwrap_or_else(|| CRC32.checksum(records)).to_le_bytes());
    b.extend((compression.len() as u32).to_le_bytes());
    b.extend(compression.as_bytes());
    b.extend((data.len() as u64).to_le_bytes());
    b.extend(data);
    rec(op::CHUNK, &b)
}

fn file(records: &[Vec<u8>]) -> Vec<u8> {
    let mut v = MAGIC.to_vec();
    v.extend(rec(op::HEADER, b"\x04\0\0\0ros2\0\0\0\0"));
    for r in records {
        v.extend(r);
    }
    v.extend(rec(op::DATA_END, &[0; 4]));
    v.extend(rec(op::FOOTER, &[0; 20]));
    v.extend(MAGIC);
    v
}

fn messages() -> Vec<u8> {
    let mut m = Vec::new();
    for i in 0..50u8 {
        m.extend(rec(op::MESSAGE, &[i; 30]));
    }
    m
}

/// (op, first body byte) of every record a walk hands on, and its corruptions.
fn walk_all(b: &[u8]) -> (Vec<(u8, u8)>, Vec<String>, Walked) {
    let (mut recs, mut bad) = (Vec::new(), Vec::new());
    let w = walk_bytes::<()>(b, &Limits::for_input(b.len() as u64), |ev| {
        match ev {
            Event::Record { op, body, .. } => recs.push((op, body.first().copied().unwrap_or(0))),
            Event::Corrupt { why, .. } => bad.push(why),
        }
        Ok(true)
    })
    .unwrap();
    (recs, bad, w)
}

fn stream_all(b: &[u8]) -> Result<Vec<(u8, u8)>, String> {
    let mut recs = Vec::new();
    walk_stream::<()>(b, b.len() as u64, &Limits::streamed(b.len() as u64), |ev| {
        if let Event::Record { op, body, .. } = ev {
            recs.push((op, body.first().copied().unwrap_or(0)));
        }
        Ok(true)
    })
    .map_err(|e| match e {
        Stop::Mcap(e) => e.to_string(),
        Stop::Caller(()) => "caller".into(),
    })?;
    Ok(recs)
}

#[test]
fn chunks_of_each_compression_walk_like_plain_records() {
    let plain = file(&[messages()]);
    let (want, bad, w) = walk_all(&plain);
    assert!(bad.is_empty() && w.footer_seen && w.truncated.is_none());
    assert_eq!(want.len(), 1 + 50 + 2);
    assert_eq!(stream_all(&plain).unwrap(), want);
    for c in ["", "lz4", "zstd"] {
        let b = file(&[chunk(&messages(), c, None)]);
        let (got, bad, w) = walk_all(&b);
        assert!(bad.is_empty() && w.footer_seen, "{c}: {bad:?}");
        assert_eq!(got, want, "{c}");
        assert_eq!(stream_all(&b).unwrap(), want, "{c}");
    }
}

#[test]
fn bad_crc_is_corrupt_and_later_chunks_still_read() {
    let b = file(&[
        chunk(&messages(), "lz4", Some(0xdead_beef)),
        chunk(&messages(), "zstd", None),
    ]);
    let (got, bad, _) = walk_all(&b);
    assert_eq!(bad.len(), 1);
    assert!(bad[0].contains("CRC"), "{bad:?}");
    assert_eq!(got.len(), 1 + 50 + 2);
    assert!(stream_all(&b).unwrap_err().contains("CRC"));
}

#[test]
fn record_longer_than_its_chunk_is_refused() {
    let mut inner = messages();
    inner[1..9].copy_from_slice(&(1u64 << 40).to_le_bytes());
    let b = file(&[chunk(&inner, "", Some(0))]);
    let (_, bad, _) = walk_all(&b);
    assert!(
        bad.iter().any(|w| w.contains("runs past the chunk")),
        "{bad:?}"
    );
    let mut inner = messages();
    inner[1..9].copy_from_slice(&10_000u64.to_le_bytes());
    let b = file(&[chunk(&inner, "", Some(0))]);
    let (_, bad, _) = walk_all(&b);
    assert!(
        bad.iter().any(|w| w.contains("runs past the chunk")),
        "{bad:?}"
    );
    assert!(stream_all(&b).unwrap_err().contains("runs past the chunk"));
}

#[test]
fn bombs_and_the_total_cap_are_refused_before_inflating() {
    // A chunk claiming far more than 255 × its compressed bytes.
    let mut c = chunk(&messages(), "zstd", Some(0));
    c[9 + 16..9 + 24].copy_from_slice(&(100u64 << 20).to_le_bytes());
    let (_, bad, _) = walk_all(&file(&[c]));
    assert!(bad[0].contains("chunk header"), "{bad:?}");
    // Two honest zstd chunks against a cap that holds one.
    let m = messages();
    let b = file(&[chunk(&m, "zstd", None), chunk(&m, "zstd", None)]);
    let limits = Limits {
        max_inflated_total: m.len() as u64 + 10,
        ..Limits::for_input(b.len() as u64)
    };
    let mut bad = Vec::new();
    walk_bytes::<()>(&b, &limits, |ev| {
        if let Event::Corrupt { why, .. } = ev {
            bad.push(why);
        }
        Ok(true)
    })
    .unwrap();
    assert_eq!(bad.len(), 1);
    assert!(bad[0].contains("remaining cap"), "{bad:?}");
}

#[test]
fn streamed_records_are_bounded_by_the_input() {
    assert_eq!(Limits::streamed(60).max_record, 60 * 255);
    assert_eq!(Limits::streamed(u64::MAX).max_record, MAX_RECORD_BYTES);
    let mut b = MAGIC.to_vec();
    b.extend(rec(op::HEADER, b"\x04\0\0\0ros2\0\0\0\0"));
    b.push(op::MESSAGE);
    b.extend(200_000_000u64.to_le_bytes());
    b.extend([0u8; 24]);
    let e = stream_all(&b).unwrap_err();
    assert!(e.contains("length exceeds limit: `200000000`"), "{e}");
}

#[test]
fn cut_off_files_are_truncated_or_an_error_never_a_panic() {
    let b = file(&[chunk(&messages(), "lz4", None)]);
    for cut in 0..b.len() {
        let s = &b[..cut];
        let _ = stream_all(s).unwrap_err();
        if cut < 8 {
            assert!(walk_bytes::<()>(s, &Limits::for_input(0), |_| Ok(true)).is_err());
            continue;
        }
        let (_, _, w) = walk_all(s);
        // Cut at or inside the closing magic: every record was read (as the reader always had it).
        let in_magic = cut >= b.len() - MAGIC.len();
        assert!(
            w.truncated.is_some() || !w.footer_seen || in_magic,
            "cut {cut}"
        );
    }
}

#[test]
fn attachments_and_unknown_opcodes_never_reach_the_callback() {
    let b = file(&[
        rec(op::ATTACHMENT, &[0; 32]),
        chunk(&rec(op::ATTACHMENT, &[1; 3]), "", None),
    ]);
    let (got, bad, _) = walk_all(&b);
    assert!(bad.is_empty());
    assert!(got.iter().all(|&(op, _)| op != op::ATTACHMENT));
    let b = file(&[rec(0x42, &[0; 4])]);
    let (_, bad, _) = walk_all(&b);
    assert!(bad[0].contains("unknown opcode 0x42"), "{bad:?}");
    assert!(stream_all(&b).unwrap_err().contains("unknown opcode"));
}

/// A reader handing out at most `step` bytes per call (a pipe, a slow disk).
struct Dribble<'a> {
    b: &'a [u8],
    step: usize,
}

impl Read for Dribble<'_> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let n = out.len().min(self.step).min(self.b.len());
        out[..n].copy_from_slice(&self.b[..n]);
        self.b = &self.b[n..];
        Ok(n)
    }
}

/// Everything a tolerant walk reports: each record whole with its offset, each corruption,
/// and how it ended (or its error).
type Trace = (
    Vec<(u8, u64, Vec<u8>)>,
    Vec<(u64, String)>,
    Result<Walked, String>,
);

fn trace(
    walk: impl FnOnce(&mut dyn FnMut(Event<'_>) -> Result<bool, ()>) -> Result<Walked, Stop<()>>,
) -> Trace {
    let (mut recs, mut bad) = (Vec::new(), Vec::new());
    let end = walk(&mut |ev| {
        match ev {
            Event::Record { op, body, at } => recs.push((op, at, body.to_vec())),
            Event::Corrupt { at, why } => bad.push((at, why)),
        }
        Ok(true)
    })
    .map_err(|e| match e {
        Stop::Mcap(e) => e.to_string(),
        Stop::Caller(()) => "caller".into(),
    });
    (recs, bad, end)
}

/// The reader walk equals the in-memory walk on `b`, whatever the reader's read sizes.
fn same_walks(b: &[u8], limits: &Limits) {
    let want = trace(|f| walk_bytes(b, limits, f));
    for step in [1, 7, 4096, usize::MAX] {
        let src = Dribble { b, step };
        let got = trace(|f| walk_read(src, b.len() as u64, limits, f));
        assert_eq!(got, want, "read {step} bytes at a time, {} bytes", b.len());
    }
}

#[test]
fn the_reader_walk_equals_the_walk_in_memory_on_damaged_and_fuzzed_inputs() {
    let m = messages();
    let mut inputs = vec![
        file(std::slice::from_ref(&m)),
        file(&[chunk(&m, "lz4", Some(0xdead_beef)), chunk(&m, "zstd", None)]),
        file(&[rec(op::ATTACHMENT, &[0; 32]), rec(0x42, &[0; 4])]),
    ];
    let base = file(&[
        chunk(&m, "lz4", None),
        chunk(&m, "", None),
        chunk(&m, "zstd", None),
    ]);
    for cut in (0..base.len()).step_by(13) {
        inputs.push(base[..cut].to_vec());
    }
    for at in (8..base.len()).step_by(29) {
        let mut b = base.clone();
        b[at] ^= 0x5a;
        inputs.push(b);
    }
    let seeds = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz/seeds/mcap_replay");
    let mut n_seeds = 0;
    for e in std::fs::read_dir(seeds).unwrap() {
        inputs.push(std::fs::read(e.unwrap().path()).unwrap());
        n_seeds += 1;
    }
    assert!(n_seeds >= 20, "{n_seeds} seeds");
    for b in &inputs {
        same_walks(b, &Limits::for_input(b.len() as u64));
        // Records capped lower (the recording replay's file limit): still the same walks.
        same_walks(
            b,
            &Limits {
                max_record: 1000,
                ..Limits::for_input(b.len() as u64)
            },
        );
    }
}

#[test]
fn the_reader_walk_holds_a_window_not_the_input() {
    // Valid magic, then 64 MiB of zeros (a sparse file): one corrupt record, a scan to the end.
    let len = 64u64 << 20;
    let body = std::io::repeat(0).take(len - 8);
    let mut src = ReadSource::new(std::io::Read::chain(&MAGIC[..], body), len);
    let (_, bad, end) = trace(|f| walk_source(&mut src, &Limits::for_input(len), f));
    assert_eq!(bad.len(), 1, "{bad:?}");
    assert!(bad[0].1.contains("unknown opcode 0x00"), "{bad:?}");
    assert!(end.unwrap().truncated.is_none());
    // Two read-ahead windows at most (64 KiB each), not the 64 MiB.
    assert!(src.held() <= 2 * READ_AHEAD, "{} bytes held", src.held());
    // A file that shrank under the walk is an error, not a short walk.
    let b = file(&[messages()]);
    let (_, _, end) = trace(|f| walk_read(&b[..], b.len() as u64 + 100, &Limits::for_input(0), f));
    assert!(end.unwrap_err().contains("not at the"), "shrunk");
}
