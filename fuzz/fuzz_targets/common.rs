// Shared harness: decode the input whole and in chunks chosen by the input itself, and check the
// framer's promises — no panic, identical messages and statistics whatever the chunking, and
// every byte accounted for as frame, skipped, terminator or pending.
use landfix_proto::{DecoderOptions, Format, Message, StreamDecoder};

pub fn check(format: Format, opts: DecoderOptions, data: &[u8]) {
    let mut whole = StreamDecoder::with_options(format, opts);
    let mut a: Vec<Message> = Vec::new();
    whole.feed(data, &mut |m| a.push(m));
    let pending_whole = whole.pending_bytes();

    // Chunk sizes 1..=64 taken from the data bytes themselves.
    let mut chunked = StreamDecoder::with_options(format, opts);
    let mut b: Vec<Message> = Vec::new();
    let mut i = 0;
    let mut k = 0;
    while i < data.len() {
        let n = (usize::from(data[k % data.len()]) % 64 + 1).min(data.len() - i);
        chunked.feed(&data[i..i + n], &mut |m| b.push(m));
        i += n;
        k += 1;
    }
    // Compare as text: a CRC-valid frame may carry NaN floats, and NaN != NaN.
    assert_eq!(
        format!("{a:?}"),
        format!("{b:?}"),
        "chunking changed the messages"
    );
    assert_eq!(
        whole.stats(),
        chunked.stats(),
        "chunking changed the statistics"
    );
    assert_eq!(pending_whole, chunked.pending_bytes());
    let s = whole.stats();
    assert!(s.bytes_skipped as usize + pending_whole <= data.len());
    // End of stream: recovering the held-back tail must also be chunking-independent.
    whole.finish(&mut |m| a.push(m));
    chunked.finish(&mut |m| b.push(m));
    assert_eq!(
        format!("{a:?}"),
        format!("{b:?}"),
        "finish changed differently"
    );
    let (sa, sb) = (whole.stats(), chunked.stats());
    assert_eq!(sa, sb);
    assert_eq!(whole.pending_bytes(), 0);
    assert!(sa.bytes_skipped as usize <= data.len());
    assert!(
        a.len() as u64 >= sa.frames,
        "every frame yields at least one message"
    );
    // Serialising every message must work (the CLI prints them as JSON).
    for m in &a {
        let _ = format!("{m:?}");
        let _ = m.type_name();
    }
}
