//! Replays every fuzz seed and every input the fuzzers once failed on (`fuzz/regressions/<target>/`)
//! through the same checks as the fuzz harness, so fixed findings stay fixed without cargo-fuzz.

mod common;
use common::*;
use landfix_proto::{DecoderOptions, Format};

/// Fuzz targets whose inputs are not one device byte stream (files, configs, detection): their
/// harnesses live in `fuzz/` and their checks are not the chunking invariant.
const NOT_BYTE_STREAMS: [&str; 6] = [
    "jsonl_sample",
    "config_core",
    "config_daemon",
    "dbc",
    "detect",
    "mcap_replay",
];

fn format_of(target: &str) -> Option<Format> {
    match target {
        "kvh_ascii" => Some(Format::KvhAscii),
        "kvh_binary" => Some(Format::KvhBinary),
        t if NOT_BYTE_STREAMS.contains(&t) => None,
        t => Some(
            t.parse()
                .unwrap_or_else(|_| panic!("unknown fuzz target dir {t}")),
        ),
    }
}

#[test]
fn seeds_and_regressions_pass_the_harness_checks() {
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz"));
    let mut n = 0;
    for kind in ["seeds", "regressions"] {
        let Ok(dirs) = std::fs::read_dir(root.join(kind)) else {
            continue;
        };
        for d in dirs.flatten() {
            let target = d.file_name().to_string_lossy().to_string();
            let Some(format) = format_of(&target) else {
                continue;
            };
            for f in std::fs::read_dir(d.path()).expect("dir").flatten() {
                let data = std::fs::read(f.path()).expect("read");
                assert_chunking_invariant(format, DecoderOptions::default(), &data);
                n += 1;
            }
        }
    }
    assert!(n >= 9, "expected the committed seeds, found {n} files");
}
