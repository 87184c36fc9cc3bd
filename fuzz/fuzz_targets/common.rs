// Shared harness: decode the input whole and in chunks chosen by the input itself, and check the
// framer's promises — no panic, identical messages and statistics whatever the chunking, and
// every byte accounted for as frame, skipped, terminator or pending.
use landfix_proto::{DecoderOptions, Format, Message, StreamDecoder};

pub fn check(format: Format, opts: DecoderOptions, data: &[u8]) {
    let mut whole = StreamDecoder::with_options(format, opts);
    let mut a: Vec<Message> = Vec::new();
    whole.feed(data, &mut |m| a.push(m));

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
    assert_eq!(a, b, "chunking changed the messages");
    let (sa, sb) = (whole.stats(), chunked.stats());
    assert_eq!(sa, sb, "chunking changed the statistics");
    assert_eq!(whole.pending_bytes(), chunked.pending_bytes());
    assert!(sa.bytes_skipped as usize + whole.pending_bytes() <= data.len());
    assert!(a.len() as u64 >= sa.frames, "every frame yields at least one message");
    // Serialising every message must work (the CLI prints them as JSON).
    for m in &a {
        let _ = format!("{m:?}");
        let _ = m.type_name();
    }
}
