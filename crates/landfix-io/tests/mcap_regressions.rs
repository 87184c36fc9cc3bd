//! Inputs the `mcap_replay` fuzz target once failed on (`fuzz/regressions/mcap_replay/`), and
//! its seeds: read and replayed without a panic, whatever the bytes.

#[test]
fn fuzz_regressions_and_seeds_read_without_panic() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz");
    let mut n = 0;
    for dir in ["regressions/mcap_replay", "seeds/mcap_replay"] {
        for e in std::fs::read_dir(format!("{root}/{dir}")).unwrap() {
            let bytes = std::fs::read(e.unwrap().path()).unwrap();
            if let Ok(rec) = landfix_io::mcap_replay::read_recording_bytes(&bytes) {
                let _ = landfix_io::mcap_replay::replay_recording(&rec);
            }
            n += 1;
        }
    }
    // The attachment crash (mcap 0.26 slices past a short attachment record) and the seed.
    assert!(n >= 2, "{n} inputs");
}
