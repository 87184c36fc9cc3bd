#![no_main]
//! Fuzz the MCAP replay reader (hardened in landfix-io/src/mcap_replay.rs): the input bytes as a
//! recording; a readable one is replayed. No panic, no runaway allocation (run with -rss_limit_mb).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(rec) = landfix_io::mcap_replay::read_recording_bytes(data) {
        let _ = landfix_io::mcap_replay::replay_recording(&rec);
    }
});
