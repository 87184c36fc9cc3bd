#![no_main]
//! Fuzz raw captures (and an optional arrival sidecar) through the device source
//! (`landfix_io::capture`): no panic, and the solutions do not depend on how the capture is cut
//! into reads.
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::capture(data));
