#![no_main]
//! Fuzz the MCAP replay reader (landfix-io/src/mcap_replay.rs over the hardened walker in
//! landfix-proto/src/mcap.rs): the input bytes as a recording; a readable one is replayed. No
//! panic, no runaway allocation (run with -rss_limit_mb).
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::mcap_replay(data));
